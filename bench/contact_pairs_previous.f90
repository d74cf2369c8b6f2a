!> The contact pair list build that pynet_contact_pairs used before branch
!> c17grid (commit 98e3376: midpoint cells through a hash table), kept
!> verbatim but for its names so that bench/contact_cost.f90 times the old
!> and the new build in the same run. Benchmark only: not part of the core.
!>
!> The broad phase of self-contact: a Verlet list of the element pairs that
!> may come within the contact reach before the list must be rebuilt.
!>
!> A pair enters the list when its two segments are closer than
!> reach + skin and share no node (SPEC §8). The list stays complete while
!> no node has moved more than skin/2 from where it was at the build: each
!> point of a segment then moved at most skin/2, so no pair outside the
!> list can have come within reach. Over a step whose ends move linearly the
!> same holds for every intermediate position, so the list serves the
!> crossing test too.
!>
!> A common translation of every node changes no distance, so the rebuild
!> test measures each node's displacement from the centre of the
!> displacements' bounding box (a net falling or pulled as a whole keeps
!> its list); see needs_rebuild.
!>
!> The build bins elements by their midpoints in a uniform grid addressed
!> through a hash table (no bounding box needed, memory follows the net).
!> Each pair is looked for from its longer element (ties: the lower
!> number), which searches the cells within its own length plus reach and
!> skin of its midpoint: two segments that close have midpoints at most
!> (l_e + l_f)/2 + reach + skin <= l_e + reach + skin apart. The cells are
!> sized by a typical element (twice the mean length, at most the longest),
!> so that a few long elements (a bullet's tethers pulled taut in a compact
!> net) search more cells themselves instead of coarsening the grid for
!> all. A bounding-box test rejects most candidates before the segments'
!> closest points are computed. Cost O(n) for an open net. The result is
!> the same for any order in which cells are visited: the pairs are sorted
!> into ascending (e, f) order, e < f. Arrays grow geometrically and are
!> kept; reserve sizes them from the mesh up front, so that a rebuild
!> allocates nothing unless the list outgrows 4 pairs per element.
module previous_contact_pairs
   use pynet_kinds, only : dp
   use pynet_segments, only : closest_points
   implicit none
   private
   public :: previous_pairs

   !> the candidate pairs and what is needed to rebuild them
   type :: previous_pairs
      !> distance below which two segments interact [m]
      real(dp) :: reach = 0.0_dp
      !> extra distance that lets the list outlive small motions [m]
      real(dp) :: skin = 0.0_dp
      !> pairs (e, f), e < f, 1-based element numbers; valid: 1:n_pairs
      integer, allocatable :: pair(:, :)
      integer :: n_pairs = 0
      !> node positions at the last build [m], (3, n_node)
      real(dp), allocatable :: position_at_build(:, :)
      !> the list holds for positions near position_at_build (false after
      !> invalidate, and before the first build)
      logical :: valid = .false.
      !> builds so far
      integer :: n_builds = 0
      !> elements that may be in a pair (set_active); all when not allocated
      logical, allocatable :: active(:)
      !> workspace: per element its cell and hash bucket; the buckets' CSR
      integer, allocatable, private :: cell(:, :), bucket(:), bucket_start(:), bucket_fill(:), bucket_item(:)
      !> workspace: pairs as found (unsorted), per element its first pair
      !> in the sorted list, its bounding box and length [m]; and the same
      !> (length, box low, box high) and cells in bucket order, so that the
      !> scan of a bucket reads memory in sequence
      integer, allocatable, private :: found(:, :), row_start(:), item_cell(:, :)
      real(dp), allocatable, private :: box_low(:, :), box_high(:, :), length(:), item_geometry(:, :)
   contains
      procedure :: reserve
      procedure :: build
      procedure :: build_swept
      procedure :: needs_rebuild
      procedure :: capacity
      procedure :: invalidate
      procedure :: set_active
   end type previous_pairs

contains

   !> allocate everything a build uses, for a mesh of n_node nodes and
   !> n_element elements, with room for 4 pairs per element (a net lying
   !> as a surface, even stowed, has fewer: bench/README.md "contact_cost");
   !> a build after it allocates nothing unless the list outgrows that
   pure subroutine reserve(self, n_node, n_element)
      class(previous_pairs), intent(inout) :: self
      !> number of nodes and of elements of the mesh
      integer, intent(in) :: n_node, n_element
      integer :: m

      m = max(n_element, 1)
      if (allocated(self%position_at_build)) then
         if (size(self%position_at_build, 2) /= n_node) deallocate(self%position_at_build)
      end if
      if (.not. allocated(self%position_at_build)) allocate(self%position_at_build(3, n_node))
      call ensure_workspace(self, m, bucket_count(m))
      call ensure_pairs(self, max(16, 4*m))
   end subroutine reserve

   !> room for this many pairs now (the list grows by doubling past it)
   pure integer function capacity(self)
      class(previous_pairs), intent(in) :: self

      capacity = 0
      if (allocated(self%pair)) capacity = size(self%pair, 2)
   end function capacity

   !> make the list from the current positions
   pure subroutine build(self, position, element_node, reach, skin)
      class(previous_pairs), intent(inout) :: self
      !> node positions [m], (3, n_node)
      real(dp), intent(in) :: position(:, :)
      !> end nodes of each element, (2, n_element)
      integer, intent(in) :: element_node(:, :)
      !> contact reach and Verlet skin [m], >= 0
      real(dp), intent(in) :: reach, skin
      real(dp) :: a0(3), a1(3)
      integer :: m, e

      m = size(element_node, 2)
      self%reach = reach
      self%skin = skin
      self%n_builds = self%n_builds + 1
      call self%reserve(size(position, 2), m)
      self%position_at_build = position
      self%valid = .true.
      self%n_pairs = 0
      if (m < 2) return
      do e = 1, m
         a0 = position(:, element_node(1, e))
         a1 = position(:, element_node(2, e))
         self%box_low(:, e) = min(a0, a1)
         self%box_high(:, e) = max(a0, a1)
         self%length(e) = norm2(a1 - a0)
      end do
      call search(self, position, element_node, reach + skin, .true.)
   end subroutine build

   !> the pairs whose elements' boxes over a step overlap: each element's
   !> box holds its chord at the step's start (position) and end
   !> (position_end), so it holds the chord at every moment of the step's
   !> linear motion, and two chords that meet in the step are in the list.
   !> For steps whose motion is large against the elements (where a skin of
   !> twice the motion would list every pair of a compact net): each box is
   !> as large as its own element's sweep. The list serves this step only
   !> (needs_rebuild is true after it).
   pure subroutine build_swept(self, position, position_end, element_node)
      class(previous_pairs), intent(inout) :: self
      !> node positions at the step's start and end [m], (3, n_node)
      real(dp), intent(in) :: position(:, :), position_end(:, :)
      !> end nodes of each element, (2, n_element)
      integer, intent(in) :: element_node(:, :)
      integer :: m, e

      m = size(element_node, 2)
      self%reach = 0.0_dp
      self%skin = 0.0_dp
      self%n_builds = self%n_builds + 1
      call self%reserve(size(position, 2), m)
      self%position_at_build = position
      self%valid = .false.
      self%n_pairs = 0
      if (m < 2) return
      do e = 1, m
         self%box_low(:, e) = min(position(:, element_node(1, e)), position(:, element_node(2, e)), &
            & position_end(:, element_node(1, e)), position_end(:, element_node(2, e)))
         self%box_high(:, e) = max(position(:, element_node(1, e)), position(:, element_node(2, e)), &
            & position_end(:, element_node(1, e)), position_end(:, element_node(2, e)))
         ! the box's diagonal: the element's extent, as a chord's length is
         self%length(e) = norm2(self%box_high(:, e) - self%box_low(:, e))
      end do
      ! boxes that touch count (a gap below the smallest normal number is none)
      call search(self, position, element_node, tiny(1.0_dp), .false.)
   end subroutine build_swept

   !> bin the elements' boxes (box_low, box_high, length: set by the caller)
   !> and list the pairs e < f sharing no node whose boxes are closer than
   !> cutoff and, when `exact`, whose chords at `position` are too
   pure subroutine search(self, position, element_node, cutoff, exact)
      type(previous_pairs), intent(inout) :: self
      real(dp), intent(in) :: position(:, :)
      integer, intent(in) :: element_node(:, :)
      real(dp), intent(in) :: cutoff
      logical, intent(in) :: exact
      real(dp) :: cell_size, longest, mean_length, span, length_e, low_e(3), high_e(3)
      integer :: m, e, f, k, n_buckets, slot, n_found, reach_cells, dx, dy, dz, neighbour(3)

      m = size(element_node, 2)
      longest = maxval(self%length(1:m))
      mean_length = sum(self%length(1:m))/m
      cell_size = max(min(longest, 2*mean_length) + cutoff, tiny(1.0_dp))

      n_buckets = bucket_count(m)
      do e = 1, m
         ! the box's centre is the midpoint, to the bit
         self%cell(:, e) = floor(0.5_dp*(self%box_low(:, e) + self%box_high(:, e))/cell_size)
         self%bucket(e) = hash(self%cell(:, e), n_buckets)
      end do
      ! counting sort of the elements into buckets (ascending within each):
      ! bucket b (0-based) holds bucket_item(bucket_start(b + 1):bucket_start(b + 2) - 1)
      self%bucket_start(1:n_buckets + 1) = 0
      self%bucket_start(1) = 1
      do e = 1, m
         self%bucket_start(self%bucket(e) + 2) = self%bucket_start(self%bucket(e) + 2) + 1
      end do
      do k = 2, n_buckets + 1
         self%bucket_start(k) = self%bucket_start(k) + self%bucket_start(k - 1)
      end do
      self%bucket_fill(1:n_buckets) = self%bucket_start(1:n_buckets)
      do e = 1, m
         slot = self%bucket(e) + 1
         self%bucket_item(self%bucket_fill(slot)) = e
         self%bucket_fill(slot) = self%bucket_fill(slot) + 1
      end do
      do k = 1, m
         f = self%bucket_item(k)
         self%item_geometry(1, k) = self%length(f)
         self%item_geometry(2:4, k) = self%box_low(:, f)
         self%item_geometry(5:7, k) = self%box_high(:, f)
         self%item_cell(:, k) = self%cell(:, f)
      end do

      n_found = 0
      do e = 1, m
         if (allocated(self%active)) then
            if (.not. self%active(e)) cycle
         end if
         ! cells within l_e + cutoff of the midpoint, per axis (at least 1:
         ! the floors of two coordinates d apart differ by at most ceiling(d/cell))
         span = max(1.0_dp, real(ceiling((self%length(e) + cutoff)/cell_size), dp))
         if ((2*span + 1)**3 > m) then
            ! an element far longer than the cells: fewer elements than cells to visit
            do f = 1, m
               if (f == e) cycle
               if (self%length(f) > self%length(e)) cycle
               if (self%length(f) == self%length(e) .and. f < e) cycle
               if (any(self%box_low(:, f) - self%box_high(:, e) >= cutoff) &
                  & .or. any(self%box_low(:, e) - self%box_high(:, f) >= cutoff)) cycle
               call consider(self, e, f, position, element_node, cutoff, exact, n_found)
            end do
            cycle
         end if
         reach_cells = nint(span)
         length_e = self%length(e)
         low_e = self%box_low(:, e)
         high_e = self%box_high(:, e)
         do dz = -reach_cells, reach_cells
            do dy = -reach_cells, reach_cells
               do dx = -reach_cells, reach_cells
                  neighbour = self%cell(:, e) + [dx, dy, dz]
                  slot = hash(neighbour, n_buckets)
                  do k = self%bucket_start(slot + 1), self%bucket_start(slot + 2) - 1
                     ! the cheap rejections here, inline, on the bucket-ordered copies:
                     ! most candidates end at one of them
                     ! the pair is e's to find when e is the longer (ties: the lower number)
                     if (self%item_geometry(1, k) > length_e) cycle
                     if (any(self%item_cell(:, k) /= neighbour)) cycle
                     if (any(self%item_geometry(2:4, k) - high_e >= cutoff) &
                        & .or. any(low_e - self%item_geometry(5:7, k) >= cutoff)) cycle
                     f = self%bucket_item(k)
                     if (f == e) cycle
                     if (self%item_geometry(1, k) == length_e .and. f < e) cycle
                     call consider(self, e, f, position, element_node, cutoff, exact, n_found)
                  end do
               end do
            end do
         end do
      end do
      call sort_found(self, m, n_found)
   end subroutine search

   !> f, which passed the cheap tests, as e's partner: listed in found when
   !> both take part, they share no node and (when exact) the segments are
   !> closer than cutoff
   pure subroutine consider(self, e, f, position, element_node, cutoff, exact, n_found)
      type(previous_pairs), intent(inout) :: self
      integer, intent(in) :: e, f
      real(dp), intent(in) :: position(:, :), cutoff
      logical, intent(in) :: exact
      integer, intent(in) :: element_node(:, :)
      integer, intent(inout) :: n_found
      real(dp) :: s, u, distance

      if (allocated(self%active)) then
         if (.not. self%active(f)) return
      end if
      if (shares_node(element_node(:, e), element_node(:, f))) return
      if (exact) then
         call closest_points(position(:, element_node(1, e)), position(:, element_node(2, e)), &
            & position(:, element_node(1, f)), position(:, element_node(2, f)), s, u, distance)
         if (distance >= cutoff) return
      end if
      n_found = n_found + 1
      if (n_found > size(self%found, 2)) call ensure_pairs(self, 2*size(self%found, 2))
      self%found(:, n_found) = [min(e, f), max(e, f)]
   end subroutine consider

   !> the found pairs into pair(:, 1:n_found) in ascending (e, f) order: a
   !> counting sort on e, then each e's short row sorted on f
   pure subroutine sort_found(self, m, n_found)
      type(previous_pairs), intent(inout) :: self
      integer, intent(in) :: m, n_found
      integer :: k, e

      self%row_start(1:m + 1) = 0
      do k = 1, n_found
         self%row_start(self%found(1, k) + 1) = self%row_start(self%found(1, k) + 1) + 1
      end do
      self%row_start(1) = 1
      do e = 2, m + 1
         self%row_start(e) = self%row_start(e) + self%row_start(e - 1)
      end do
      ! fill with row_start(e) as e's cursor, then shift back
      do k = 1, n_found
         e = self%found(1, k)
         self%pair(:, self%row_start(e)) = self%found(:, k)
         self%row_start(e) = self%row_start(e) + 1
      end do
      do e = m + 1, 2, -1
         self%row_start(e) = self%row_start(e - 1)
      end do
      self%row_start(1) = 1
      do e = 1, m
         if (self%row_start(e + 1) - self%row_start(e) > 1) &
            & call insertion_sort(self%pair(2, self%row_start(e):self%row_start(e + 1) - 1))
      end do
      self%n_pairs = n_found
   end subroutine sort_found

   !> whether the list may miss a pair: a node has moved more than skin/2
   !> since the build, not counting the motion all nodes share (always true
   !> before the first build and after invalidate). The shared part taken
   !> out is the centre of the displacements' bounding box; the largest
   !> displacement from it is at most the box's half-diagonal, which one
   !> pass of per-axis minima and maxima gives. A pair outside the list was
   !> reach + skin apart at the build and a common translation leaves that
   !> distance unchanged, so the list still holds every pair within reach.
   !> Between two positions that pass the test, every linear interpolation
   !> of them passes too (the bound is convex), as the crossing test needs.
   pure logical function needs_rebuild(self, position)
      class(previous_pairs), intent(in) :: self
      real(dp), intent(in) :: position(:, :)
      real(dp) :: limit, low(3), high(3), largest, d(3)
      integer :: i

      needs_rebuild = .true.
      if (.not. self%valid) return
      if (any(shape(self%position_at_build) /= shape(position))) return
      limit = (0.5_dp*self%skin)**2
      low = huge(1.0_dp)
      high = -huge(1.0_dp)
      largest = 0.0_dp
      do i = 1, size(position, 2)
         d = position(:, i) - self%position_at_build(:, i)
         low = min(low, d)
         high = max(high, d)
         largest = max(largest, d(1)**2 + d(2)**2 + d(3)**2)
      end do
      needs_rebuild = min(largest, sum((0.5_dp*(high - low))**2)) > limit
   end function needs_rebuild

   !> which elements may be in a pair (one per element); the list is rebuilt
   !> at its next use (elements still packed in the canister take no part)
   pure subroutine set_active(self, active)
      class(previous_pairs), intent(inout) :: self
      logical, intent(in) :: active(:)

      self%active = active
      call self%invalidate()
   end subroutine set_active

   !> the next needs_rebuild is true, whatever the positions
   pure subroutine invalidate(self)
      class(previous_pairs), intent(inout) :: self

      ! a flag, not a deallocation: a step that releases elements from the
      ! canister must not allocate the positions again
      self%valid = .false.
   end subroutine invalidate

   !> hash buckets for m elements: a power of two at least twice m
   pure integer function bucket_count(m)
      integer, intent(in) :: m

      bucket_count = 2**ceiling(log(real(2*max(m, 1), dp))/log(2.0_dp))
   end function bucket_count

   pure subroutine ensure_workspace(self, m, n_buckets)
      type(previous_pairs), intent(inout) :: self
      integer, intent(in) :: m, n_buckets

      if (allocated(self%cell)) then
         if (size(self%cell, 2) < m) deallocate(self%cell, self%bucket, self%bucket_item, self%row_start, &
            & self%box_low, self%box_high, self%length, self%item_geometry, self%item_cell)
      end if
      if (.not. allocated(self%cell)) allocate(self%cell(3, m), self%bucket(m), self%bucket_item(m), &
         & self%row_start(m + 1), self%box_low(3, m), self%box_high(3, m), self%length(m), &
         & self%item_geometry(7, m), self%item_cell(3, m))
      if (allocated(self%bucket_start)) then
         if (size(self%bucket_start) < n_buckets + 1) deallocate(self%bucket_start, self%bucket_fill)
      end if
      if (.not. allocated(self%bucket_start)) allocate(self%bucket_start(n_buckets + 1), self%bucket_fill(n_buckets))
   end subroutine ensure_workspace

   !> room for `capacity` pairs in the list and the found pairs, keeping what
   !> is found so far (the list is rewritten from them)
   pure subroutine ensure_pairs(self, room)
      type(previous_pairs), intent(inout) :: self
      integer, intent(in) :: room
      integer, allocatable :: larger(:, :)

      if (allocated(self%found)) then
         if (size(self%found, 2) >= room) return
         allocate(larger(2, room))
         larger(:, 1:size(self%found, 2)) = self%found
         call move_alloc(larger, self%found)
      else
         allocate(self%found(2, room))
      end if
      if (allocated(self%pair)) deallocate(self%pair)
      allocate(self%pair(2, room))
   end subroutine ensure_pairs

   !> bucket in [0, n_buckets) of a cell; n_buckets a power of two. The
   !> multipliers are the large primes of Teschner et al. (2003), the usual
   !> choice for spatial hashing; the arithmetic wraps in 64 bits.
   pure integer function hash(cell, n_buckets)
      integer, intent(in) :: cell(3), n_buckets
      integer, parameter :: i8 = selected_int_kind(18)
      integer(i8) :: h

      h = ieor(ieor(int(cell(1), i8)*73856093_i8, int(cell(2), i8)*19349663_i8), int(cell(3), i8)*83492791_i8)
      hash = int(iand(h, int(n_buckets - 1, i8)))
   end function hash

   pure logical function shares_node(a, b)
      integer, intent(in) :: a(2), b(2)

      shares_node = a(1) == b(1) .or. a(1) == b(2) .or. a(2) == b(1) .or. a(2) == b(2)
   end function shares_node

   !> ascending, for the short partner lists of one element
   pure subroutine insertion_sort(values)
      integer, intent(inout) :: values(:)
      integer :: i, j, key

      do i = 2, size(values)
         key = values(i)
         j = i - 1
         do while (j >= 1)
            if (values(j) <= key) exit
            values(j + 1) = values(j)
            j = j - 1
         end do
         values(j + 1) = key
      end do
   end subroutine insertion_sort

end module previous_contact_pairs
