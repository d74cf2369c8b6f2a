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
!> The build bins elements by their midpoints in a uniform grid of cells
!> at least as large as the longest element plus reach and skin (two
!> segments within that reach have midpoints in neighbouring cells),
!> addressed through a hash table (no bounding box needed, memory follows
!> the net). Its cost is O(n) for an open net. The result is the same for
!> any order in which cells are visited: each element's partners are
!> sorted, the list is in ascending (e, f) order, e < f. Arrays grow
!> geometrically and are kept: a rebuild allocates nothing once they fit.
module pynet_contact_pairs
   use pynet_kinds, only : dp
   use pynet_segments, only : closest_points
   implicit none
   private
   public :: contact_pairs

   !> the candidate pairs and what is needed to rebuild them
   type :: contact_pairs
      !> distance below which two segments interact [m]
      real(dp) :: reach = 0.0_dp
      !> extra distance that lets the list outlive small motions [m]
      real(dp) :: skin = 0.0_dp
      !> pairs (e, f), e < f, 1-based element numbers; valid: 1:n_pairs
      integer, allocatable :: pair(:, :)
      integer :: n_pairs = 0
      !> node positions at the last build [m], (3, n_node)
      real(dp), allocatable :: position_at_build(:, :)
      !> builds so far
      integer :: n_builds = 0
      !> elements that may be in a pair (set_active); all when not allocated
      logical, allocatable :: active(:)
      !> workspace: per element its cell and hash bucket; the buckets' CSR
      integer, allocatable, private :: cell(:, :), bucket(:), bucket_start(:), bucket_fill(:), bucket_item(:)
      !> workspace: one element's partners
      integer, allocatable, private :: partner(:)
   contains
      procedure :: build
      procedure :: needs_rebuild
      procedure :: invalidate
      procedure :: set_active
   end type contact_pairs

contains

   !> make the list from the current positions
   pure subroutine build(self, position, element_node, reach, skin)
      class(contact_pairs), intent(inout) :: self
      !> node positions [m], (3, n_node)
      real(dp), intent(in) :: position(:, :)
      !> end nodes of each element, (2, n_element)
      integer, intent(in) :: element_node(:, :)
      !> contact reach and Verlet skin [m], >= 0
      real(dp), intent(in) :: reach, skin
      real(dp) :: cell_size, cutoff, longest, midpoint(3), s, u, distance
      integer :: m, e, f, k, i, n_buckets, offset(3), neighbour(3), slot, n_partner

      m = size(element_node, 2)
      self%reach = reach
      self%skin = skin
      self%n_builds = self%n_builds + 1
      if (allocated(self%position_at_build)) then
         if (any(shape(self%position_at_build) /= shape(position))) deallocate(self%position_at_build)
      end if
      if (.not. allocated(self%position_at_build)) allocate(self%position_at_build, mold=position)
      self%position_at_build = position
      self%n_pairs = 0
      if (.not. allocated(self%pair)) allocate(self%pair(2, max(16, 4*m)))
      if (m < 2) return

      cutoff = reach + skin
      longest = 0.0_dp
      do e = 1, m
         longest = max(longest, norm2(position(:, element_node(2, e)) - position(:, element_node(1, e))))
      end do
      cell_size = max(longest + cutoff, tiny(1.0_dp))

      ! the hash table: a power of two at least twice the element count
      n_buckets = 2**ceiling(log(real(2*m, dp))/log(2.0_dp))
      call ensure_workspace(self, m, n_buckets)
      do e = 1, m
         midpoint = 0.5_dp*(position(:, element_node(1, e)) + position(:, element_node(2, e)))
         self%cell(:, e) = floor(midpoint/cell_size)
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

      do e = 1, m
         n_partner = 0
         do i = 0, 26
            offset = [mod(i, 3), mod(i/3, 3), i/9] - 1
            neighbour = self%cell(:, e) + offset
            slot = hash(neighbour, n_buckets)
            do k = self%bucket_start(slot + 1), self%bucket_start(slot + 2) - 1
               f = self%bucket_item(k)
               if (f <= e) cycle
               if (any(self%cell(:, f) /= neighbour)) cycle
               if (allocated(self%active)) then
                  if (.not. (self%active(e) .and. self%active(f))) cycle
               end if
               if (shares_node(element_node(:, e), element_node(:, f))) cycle
               call closest_points(position(:, element_node(1, e)), position(:, element_node(2, e)), &
                  & position(:, element_node(1, f)), position(:, element_node(2, f)), s, u, distance)
               if (distance >= cutoff) cycle
               n_partner = n_partner + 1
               if (n_partner > size(self%partner)) call grow_vector(self%partner)
               self%partner(n_partner) = f
            end do
         end do
         call insertion_sort(self%partner(1:n_partner))
         do k = 1, n_partner
            self%n_pairs = self%n_pairs + 1
            if (self%n_pairs > size(self%pair, 2)) call grow_pairs(self%pair)
            self%pair(:, self%n_pairs) = [e, self%partner(k)]
         end do
      end do
   end subroutine build

   !> whether a node has moved more than skin/2 since the build, so that
   !> the list may miss a pair (always true before the first build)
   pure logical function needs_rebuild(self, position)
      class(contact_pairs), intent(in) :: self
      real(dp), intent(in) :: position(:, :)
      real(dp) :: limit
      integer :: i

      needs_rebuild = .true.
      if (.not. allocated(self%position_at_build)) return
      if (any(shape(self%position_at_build) /= shape(position))) return
      limit = (0.5_dp*self%skin)**2
      do i = 1, size(position, 2)
         if (sum((position(:, i) - self%position_at_build(:, i))**2) > limit) return
      end do
      needs_rebuild = .false.
   end function needs_rebuild

   !> which elements may be in a pair (one per element); the list is rebuilt
   !> at its next use (elements still packed in the canister take no part)
   pure subroutine set_active(self, active)
      class(contact_pairs), intent(inout) :: self
      logical, intent(in) :: active(:)

      self%active = active
      call self%invalidate()
   end subroutine set_active

   !> the next needs_rebuild is true, whatever the positions
   pure subroutine invalidate(self)
      class(contact_pairs), intent(inout) :: self

      if (allocated(self%position_at_build)) deallocate(self%position_at_build)
   end subroutine invalidate

   pure subroutine ensure_workspace(self, m, n_buckets)
      type(contact_pairs), intent(inout) :: self
      integer, intent(in) :: m, n_buckets

      if (allocated(self%cell)) then
         if (size(self%cell, 2) < m) deallocate(self%cell, self%bucket, self%bucket_item)
      end if
      if (.not. allocated(self%cell)) allocate(self%cell(3, m), self%bucket(m), self%bucket_item(m))
      if (allocated(self%bucket_start)) then
         if (size(self%bucket_start) < n_buckets + 1) deallocate(self%bucket_start, self%bucket_fill)
      end if
      if (.not. allocated(self%bucket_start)) allocate(self%bucket_start(n_buckets + 1), self%bucket_fill(n_buckets))
      if (.not. allocated(self%partner)) allocate(self%partner(64))
   end subroutine ensure_workspace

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

   !> double the capacity, keeping the contents
   pure subroutine grow_vector(values)
      integer, allocatable, intent(inout) :: values(:)
      integer, allocatable :: larger(:)

      allocate(larger(2*size(values)))
      larger(1:size(values)) = values
      call move_alloc(larger, values)
   end subroutine grow_vector

   pure subroutine grow_pairs(values)
      integer, allocatable, intent(inout) :: values(:, :)
      integer, allocatable :: larger(:, :)

      allocate(larger(2, 2*size(values, 2)))
      larger(:, 1:size(values, 2)) = values
      call move_alloc(larger, values)
   end subroutine grow_pairs
end module pynet_contact_pairs
