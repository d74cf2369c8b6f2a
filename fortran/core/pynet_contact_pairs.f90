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
!> The build sorts the elements into a uniform grid of cells by their
!> midpoints, the usual cell list of particle codes made for segments: each
!> element gets the key x + nx (y + ny z) of its cell in a grid over the
!> midpoints' bounding box (nx, ny, nz cells per axis, one spare cell on
!> each side), an LSD radix sort orders the elements by key (stable, so
!> within a cell by number), and the boxes and lengths are copied in that
!> order into contiguous arrays. The cells of one row of constant (y, z)
!> are then consecutive in the sorted arrays, so the 3 cells x - 1 .. x + 1
!> of a neighbour row are one contiguous range, found by moving cursors:
!> the keys that bound each row's range grow with the searching element's
!> key, so a cursor per row only moves forward over the whole build, O(n)
!> in all and read in sequence (the hash table this replaces cost a
!> scattered read per cell and per element, bench/README.md).
!> Cells are sized by a typical element (the least of 1, 9/8, ..., 2 times
!> the mean length that 99 % of the elements do not exceed, at most the
!> longest) plus the cutoff. Two elements no longer than that
!> ("short") whose segments come within the cutoff have midpoints less
!> than a cell apart on each axis, so their cells are neighbours: each
!> such pair is found once, from the element that comes first in key
!> order, by a half stencil (the rest of its own cell and the next cell of
!> its row, and the three cells of the 4 rows ahead of it: 13 of the 26
!> neighbours). A longer element (a bullet's tether pulled taut in a
!> compact net) searches the cells within its own length plus the cutoff
!> of its midpoint itself, each row by binary search on the keys (or all
!> elements when that is cheaper), for the pairs in which it is the longer
!> (ties: the lower number); two segments that close have midpoints at
!> most (l_e + l_f)/2 + cutoff <= l_e + cutoff apart on each axis. The box
!> test, a shared node, and the box test on the six diagonal axes reject
!> most candidates before the segments' closest points are computed.
!> Elements left out by set_active are not binned at all. A net spread
!> over more than 2^20 cells on an axis gets coarser cells (keys stay in
!> 63 bits); the lists do not depend on the cell size. Cost O(n) for an
!> open net. The result is the same for any order in which the
!> cells are visited: the pairs are sorted into ascending (e, f) order,
!> e < f. Arrays grow geometrically and are kept; reserve sizes them from
!> the mesh up front, so that a rebuild allocates nothing unless the list
!> outgrows 4 pairs per element (a net of up to 2^16 pairs: all of them).
!> The grid stays after a build: near lists the elements whose boxes at
!> the build come within a distance of a given box.
module pynet_contact_pairs
   use pynet_kinds, only : dp
   use pynet_segments, only : closest_points
   implicit none
   private
   public :: contact_pairs

   integer, parameter :: i8 = selected_int_kind(18)
   !> bits of the radix sort's digit: 2048 counts, two passes for up to
   !> 4 million cells
   integer, parameter :: digit_bits = 11
   !> the most cells per axis: the product of three stays below 2^63
   integer(i8), parameter :: most_cells = 2_i8**20
   !> a net with no more pairs than this reserves them all (1 MB with the
   !> found pairs' copy): its lists never grow
   integer(i8), parameter :: whole_net_pairs = 2_i8**16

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
      !> the list holds for positions near position_at_build (false after
      !> invalidate, and before the first build)
      logical :: valid = .false.
      !> builds so far
      integer :: n_builds = 0
      !> elements that may be in a pair (set_active); all when not allocated
      logical, allocatable :: active(:)
      !> workspace, per element: its bounding box and length [m] (set by
      !> build or build_swept), its first pair in the sorted list
      real(dp), allocatable, private :: box_low(:, :), box_high(:, :), length(:)
      integer, allocatable, private :: row_start(:)
      !> workspace: pairs as found (unsorted)
      integer, allocatable, private :: found(:, :)
      !> workspace of the radix sort: the binned elements' cell keys (in key
      !> order after it, key(n + 1) a sentinel above all) and numbers, their
      !> copies of the previous pass, the digit counts
      integer(i8), allocatable, private :: key(:), key_swap(:)
      integer, allocatable, private :: order(:), order_swap(:), digit_count(:)
      !> workspace in key order: the binned elements' numbers and end nodes
      !> (n, 2), lengths [m] and boxes (n, 6: low x, y, z, high x, y, z) [m],
      !> one contiguous column each, so that the scan of a range reads
      !> memory in sequence
      integer, allocatable, private :: sorted_element(:), sorted_node(:, :)
      real(dp), allocatable, private :: sorted_length(:), sorted_box(:, :)
      !> the grid of the last build, kept for near: its lowest midpoint,
      !> cell size, cells per axis, the longest element binned as short and
      !> the rounding margin [m]; the binned elements and, of them, the long
      !> ones' places in key order (1:n_long)
      real(dp), private :: grid_origin(3) = 0.0_dp, grid_cell = 0.0_dp, grid_short = 0.0_dp, grid_margin = 0.0_dp
      integer(i8), private :: grid_extent(3) = 0_i8
      integer, private :: n_binned = 0, n_long = 0
      integer, allocatable, private :: long_slot(:)
   contains
      procedure :: reserve
      procedure :: build
      procedure :: build_swept
      procedure :: needs_rebuild
      procedure :: capacity
      procedure :: invalidate
      procedure :: set_active
      procedure :: near
   end type contact_pairs

contains

   !> allocate everything a build uses, for a mesh of n_node nodes and
   !> n_element elements, with room for 4 pairs per element (a net lying
   !> as a surface, even stowed, has fewer: bench/README.md "contact_cost"),
   !> or for every pair of a net of at most whole_net_pairs pairs (a small
   !> slack net's swept list, tests/test_reliability.py's hexagon, lists
   !> more than 4 per element); a build after it allocates nothing unless
   !> the list outgrows that
   pure subroutine reserve(self, n_node, n_element)
      class(contact_pairs), intent(inout) :: self
      !> number of nodes and of elements of the mesh
      integer, intent(in) :: n_node, n_element
      integer :: m, room
      integer(i8) :: all_pairs

      m = max(n_element, 1)
      all_pairs = int(m, i8)*(m - 1)/2
      room = max(16, 4*m)
      if (all_pairs <= whole_net_pairs) room = max(16, int(all_pairs))
      if (allocated(self%position_at_build)) then
         if (size(self%position_at_build, 2) /= n_node) deallocate(self%position_at_build)
      end if
      if (.not. allocated(self%position_at_build)) allocate(self%position_at_build(3, n_node))
      call ensure_workspace(self, m)
      call ensure_pairs(self, room)
   end subroutine reserve

   !> room for this many pairs now (the list grows by doubling past it)
   pure integer function capacity(self)
      class(contact_pairs), intent(in) :: self

      capacity = 0
      if (allocated(self%pair)) capacity = size(self%pair, 2)
   end function capacity

   !> make the list from the current positions
   pure subroutine build(self, position, element_node, reach, skin)
      class(contact_pairs), intent(inout) :: self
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
      class(contact_pairs), intent(inout) :: self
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
      type(contact_pairs), intent(inout) :: self
      real(dp), intent(in) :: position(:, :)
      integer, intent(in) :: element_node(:, :)
      real(dp), intent(in) :: cutoff
      logical, intent(in) :: exact
      real(dp) :: origin(3), top(3), middle(3), cell_size, margin, short_limit, longest, total_length, typical, &
         & low_x, low_y, low_z, high_x, high_y, high_z
      integer(i8) :: extent(3), cell(3), row_offset(4), low_key
      integer :: m, n, e, i, k, r, j, node_1, node_2, own_past, first(4), past(4), range_start(5), range_end(5), n_found, &
         & shorter(0:9)

      m = size(element_node, 2)
      ! the elements that take part, in ascending order
      n = 0
      do e = 1, m
         if (allocated(self%active)) then
            if (.not. self%active(e)) cycle
         end if
         n = n + 1
         self%order(n) = e
      end do
      ! near finds nothing until a grid of two or more elements stands
      self%n_binned = 0
      self%n_long = 0
      if (n < 2) return
      origin = huge(1.0_dp)
      top = -huge(1.0_dp)
      longest = 0.0_dp
      total_length = 0.0_dp
      do i = 1, n
         e = self%order(i)
         ! the box's centre is the midpoint, to the bit
         middle = 0.5_dp*(self%box_low(:, e) + self%box_high(:, e))
         origin = min(origin, middle)
         top = max(top, middle)
         longest = max(longest, self%length(e))
         total_length = total_length + self%length(e)
      end do
      ! far above the rounding of the cell coordinates (middle - origin)/cell_size,
      ! so that two midpoints less than short_limit + cutoff apart on an axis
      ! are in the same or adjacent cells on it
      margin = 64*epsilon(1.0_dp)*max(maxval(abs(origin)), maxval(abs(top)))
      ! the typical length: the least of (1, 9/8, ..., 2) times the mean that
      ! 99 % of the elements do not exceed (2: when none), at most the
      ! longest. A stretched net's equal elements get cells of 9/8 of their
      ! length, with 1/4 of the candidates that cells of twice it have; a few
      ! long elements (bullet tethers) search more cells themselves.
      shorter = 0
      do i = 1, n
         j = min(9, max(0, ceiling(8*self%length(self%order(i))/(total_length/n)) - 8))
         shorter(j) = shorter(j) + 1
      end do
      typical = 2*total_length/n
      do j = 1, 8
         shorter(j) = shorter(j) + shorter(j - 1)
         if (real(shorter(j), dp) >= 0.99_dp*n) then
            typical = (8 + j)*(total_length/n)/8
            exit
         end if
      end do
      if (shorter(0) >= 0.99_dp*n) typical = total_length/n
      cell_size = min(longest, typical) + cutoff + margin
      ! at most most_cells per axis with the spare ones (only a net spread
      ! over a million elements' lengths coarsens its cells)
      cell_size = max(cell_size, maxval(top - origin)/real(most_cells - 4, dp), tiny(1.0_dp))
      short_limit = cell_size - cutoff - margin
      ! cells 1 .. extent - 2 on each axis hold midpoints; 0 and extent - 1
      ! are the spare ones, so that a neighbour's key never wraps into
      ! another row
      extent = int((top - origin)/cell_size, i8) + 3
      do i = 1, n
         e = self%order(i)
         middle = 0.5_dp*(self%box_low(:, e) + self%box_high(:, e))
         cell = min(max(floor((middle - origin)/cell_size, i8) + 1, 1_i8), extent - 2)
         self%key(i) = cell(1) + extent(1)*(cell(2) + extent(2)*cell(3))
      end do
      call radix_sort(self, n, extent(1)*extent(2)*extent(3))
      do k = 1, n
         e = self%order(k)
         self%sorted_element(k) = e
         self%sorted_node(k, 1) = element_node(1, e)
         self%sorted_node(k, 2) = element_node(2, e)
         self%sorted_length(k) = self%length(e)
         self%sorted_box(k, 1:3) = self%box_low(:, e)
         self%sorted_box(k, 4:6) = self%box_high(:, e)
      end do
      ! a sentinel above every key ends the cursors' runs
      self%key(n + 1) = huge(1_i8)
      self%grid_origin = origin
      self%grid_cell = cell_size
      self%grid_short = short_limit
      self%grid_margin = margin
      self%grid_extent = extent
      self%n_binned = n

      ! the rows ahead of a cell: (y + 1, z), (y - 1, z + 1), (y, z + 1), (y + 1, z + 1)
      row_offset = [extent(1), extent(1)*extent(2) - extent(1), extent(1)*extent(2), &
         & extent(1)*extent(2) + extent(1)]
      first = 1
      past = 1
      own_past = 1
      n_found = 0
      do i = 1, n
         if (self%sorted_length(i) > short_limit) then
            self%n_long = self%n_long + 1
            self%long_slot(self%n_long) = i
            call search_long(self, i, n, extent, cell_size, margin, cutoff, position, exact, n_found)
            cycle
         end if
         ! the rest of the own cell and the next cell of the row
         own_past = max(own_past, i + 1)
         do while (self%key(own_past) <= self%key(i) + 1)
            own_past = own_past + 1
         end do
         range_start(5) = i + 1
         range_end(5) = own_past - 1
         ! cells x - 1 .. x + 1 of each row ahead: keys low_key .. low_key + 2
         do r = 1, 4
            low_key = self%key(i) + row_offset(r) - 1
            do while (self%key(first(r)) < low_key)
               first(r) = first(r) + 1
            end do
            past(r) = max(past(r), first(r))
            do while (self%key(past(r)) <= low_key + 2)
               past(r) = past(r) + 1
            end do
            range_start(r) = first(r)
            range_end(r) = past(r) - 1
         end do
         low_x = self%sorted_box(i, 1)
         low_y = self%sorted_box(i, 2)
         low_z = self%sorted_box(i, 3)
         high_x = self%sorted_box(i, 4)
         high_y = self%sorted_box(i, 5)
         high_z = self%sorted_box(i, 6)
         node_1 = self%sorted_node(i, 1)
         node_2 = self%sorted_node(i, 2)
         do r = 1, 5
            do k = range_start(r), range_end(r)
               ! long ones find their pairs themselves; then the box test,
               ! where most candidates end
               if (self%sorted_length(k) > short_limit) cycle
               if (self%sorted_box(k, 1) - high_x >= cutoff .or. self%sorted_box(k, 2) - high_y >= cutoff &
                  & .or. self%sorted_box(k, 3) - high_z >= cutoff .or. low_x - self%sorted_box(k, 4) >= cutoff &
                  & .or. low_y - self%sorted_box(k, 5) >= cutoff .or. low_z - self%sorted_box(k, 6) >= cutoff) cycle
               ! the elements sharing a node, whose boxes always touch: the
               ! most common candidate left in a net (consider tests again)
               if (node_1 == self%sorted_node(k, 1) .or. node_1 == self%sorted_node(k, 2) &
                  & .or. node_2 == self%sorted_node(k, 1) .or. node_2 == self%sorted_node(k, 2)) cycle
               call consider(self, i, k, position, cutoff, margin, exact, n_found)
            end do
         end do
      end do
      call sort_found(self, m, n_found)
   end subroutine search

   !> stable sort of key(1:n) < n_keys, carrying order(1:n): one counting
   !> sort when there are no more keys than counts (a net's grid holds
   !> fewer cells than twice its elements unless it is spread thin), else
   !> an LSD radix sort on digits of digit_bits
   pure subroutine radix_sort(self, n, n_keys)
      type(contact_pairs), intent(inout) :: self
      integer, intent(in) :: n
      integer(i8), intent(in) :: n_keys
      integer(i8) :: digit_mask
      integer :: shift, k, d, slot, n_digits, digits

      if (n_keys <= size(self%digit_count) - 1) then
         n_digits = int(n_keys)
         digits = 63
      else
         n_digits = 2**digit_bits
         digits = digit_bits
      end if
      digit_mask = 2_i8**digits - 1
      shift = 0
      ! only the digits that some key has
      do while (shiftr(n_keys - 1, shift) > 0)
         self%digit_count(0:n_digits) = 0
         do k = 1, n
            d = int(iand(shiftr(self%key(k), shift), digit_mask))
            self%digit_count(d + 1) = self%digit_count(d + 1) + 1
         end do
         ! digit_count(d): the keys of a lower digit
         do d = 1, n_digits
            self%digit_count(d) = self%digit_count(d) + self%digit_count(d - 1)
         end do
         do k = 1, n
            d = int(iand(shiftr(self%key(k), shift), digit_mask))
            slot = self%digit_count(d) + 1
            self%digit_count(d) = slot
            self%key_swap(slot) = self%key(k)
            self%order_swap(slot) = self%order(k)
         end do
         self%key(1:n) = self%key_swap(1:n)
         self%order(1:n) = self%order_swap(1:n)
         shift = shift + digits
      end do
   end subroutine radix_sort

   !> the pairs of the long element at i (key order) with the elements no
   !> longer than it (equal length: higher numbers) in the cells within its
   !> length plus cutoff (and the rounding margin) of its midpoint's cell
   pure subroutine search_long(self, i, n, extent, cell_size, margin, cutoff, position, exact, n_found)
      type(contact_pairs), intent(inout) :: self
      integer, intent(in) :: i, n
      integer(i8), intent(in) :: extent(3)
      real(dp), intent(in) :: cell_size, margin, cutoff, position(:, :)
      logical, intent(in) :: exact
      integer, intent(inout) :: n_found
      real(dp) :: cells
      integer(i8) :: span, cell(3), low_cell(3), high_cell(3), rows, y, z, low_key, high_key
      integer :: a, b

      cells = (self%sorted_length(i) + cutoff + margin)/cell_size
      span = sum(extent)
      if (cells < real(span, dp)) span = ceiling(cells, i8)
      cell = [mod(self%key(i), extent(1)), mod(self%key(i)/extent(1), extent(2)), self%key(i)/(extent(1)*extent(2))]
      low_cell = max(cell - span, 0_i8)
      high_cell = min(cell + span, extent - 1)
      rows = (high_cell(2) - low_cell(2) + 1)*(high_cell(3) - low_cell(3) + 1)
      ! a row costs two binary searches, every element a box test
      if (rows*(2*(bit_size(n) - leadz(n)) + 8) >= n) then
         call scan_long(self, i, 1, n, cutoff, margin, position, exact, n_found)
         return
      end if
      do z = low_cell(3), high_cell(3)
         do y = low_cell(2), high_cell(2)
            low_key = low_cell(1) + extent(1)*(y + extent(2)*z)
            high_key = high_cell(1) + extent(1)*(y + extent(2)*z)
            a = lower_bound(self%key, n, low_key)
            b = lower_bound(self%key, n, high_key + 1)
            call scan_long(self, i, a, b - 1, cutoff, margin, position, exact, n_found)
         end do
      end do
   end subroutine search_long

   !> the long element at i (key order) against those at a .. b
   pure subroutine scan_long(self, i, a, b, cutoff, margin, position, exact, n_found)
      type(contact_pairs), intent(inout) :: self
      integer, intent(in) :: i, a, b
      real(dp), intent(in) :: cutoff, margin, position(:, :)
      logical, intent(in) :: exact
      integer, intent(inout) :: n_found
      real(dp) :: length_i, low(3), high(3)
      integer :: k, e

      length_i = self%sorted_length(i)
      e = self%sorted_element(i)
      low = self%sorted_box(i, 1:3)
      high = self%sorted_box(i, 4:6)
      do k = a, b
         ! the pair is i's to find when i is the longer (ties: the lower number)
         if (self%sorted_length(k) > length_i) cycle
         if (self%sorted_length(k) == length_i .and. self%sorted_element(k) <= e) cycle
         if (any(self%sorted_box(k, 1:3) - high >= cutoff) .or. any(low - self%sorted_box(k, 4:6) >= cutoff)) cycle
         call consider(self, i, k, position, cutoff, margin, exact, n_found)
      end do
   end subroutine scan_long

   !> whether the intervals spanned by a0, a1 and by b0, b1 are `limit` or more apart
   pure logical function apart(a0, a1, b0, b1, limit)
      real(dp), intent(in) :: a0, a1, b0, b1, limit

      apart = min(b0, b1) - max(a0, a1) >= limit .or. min(a0, a1) - max(b0, b1) >= limit
   end function apart

   !> the first of keys(1:n) (ascending) that is at least `least`; n + 1 if none
   pure integer function lower_bound(keys, n, least)
      integer(i8), intent(in) :: keys(:), least
      integer, intent(in) :: n
      integer :: low, high, middle

      low = 1
      high = n + 1
      do while (low < high)
         middle = (low + high)/2
         if (keys(middle) < least) then
            low = middle + 1
         else
            high = middle
         end if
      end do
      lower_bound = low
   end function lower_bound

   !> the elements at i and k (key order), which passed the box test: listed
   !> in found when they share no node and (when exact) their segments are
   !> closer than cutoff. Before the closest points, the same test on the
   !> six diagonal axes (x +- y, x +- z, y +- z: the chords' 18-sided
   !> hull, "k-DOP"), which separates the corner-touching boxes of a net
   !> lying diagonally to the axes for a tenth of the cost; a gap on an axis
   !> of length sqrt(2) is sqrt(2) times a distance, and `margin` covers the
   !> rounding of the projections.
   pure subroutine consider(self, i, k, position, cutoff, margin, exact, n_found)
      type(contact_pairs), intent(inout) :: self
      integer, intent(in) :: i, k
      real(dp), intent(in) :: position(:, :), cutoff, margin
      logical, intent(in) :: exact
      integer, intent(inout) :: n_found
      real(dp), parameter :: root_two = 1.4142135623730951_dp
      real(dp) :: s, u, distance, a0(3), a1(3), b0(3), b1(3), limit
      integer :: e, f

      if (self%sorted_node(i, 1) == self%sorted_node(k, 1) .or. self%sorted_node(i, 1) == self%sorted_node(k, 2) &
         & .or. self%sorted_node(i, 2) == self%sorted_node(k, 1) .or. self%sorted_node(i, 2) == self%sorted_node(k, 2)) &
         & return
      if (exact) then
         a0 = position(:, self%sorted_node(i, 1))
         a1 = position(:, self%sorted_node(i, 2))
         b0 = position(:, self%sorted_node(k, 1))
         b1 = position(:, self%sorted_node(k, 2))
         limit = root_two*cutoff + margin
         if (apart(a0(1) + a0(2), a1(1) + a1(2), b0(1) + b0(2), b1(1) + b1(2), limit)) return
         if (apart(a0(1) - a0(2), a1(1) - a1(2), b0(1) - b0(2), b1(1) - b1(2), limit)) return
         if (apart(a0(1) + a0(3), a1(1) + a1(3), b0(1) + b0(3), b1(1) + b1(3), limit)) return
         if (apart(a0(1) - a0(3), a1(1) - a1(3), b0(1) - b0(3), b1(1) - b1(3), limit)) return
         if (apart(a0(2) + a0(3), a1(2) + a1(3), b0(2) + b0(3), b1(2) + b1(3), limit)) return
         if (apart(a0(2) - a0(3), a1(2) - a1(3), b0(2) - b0(3), b1(2) - b1(3), limit)) return
         call closest_points(a0, a1, b0, b1, s, u, distance)
         if (distance >= cutoff) return
      end if
      e = self%sorted_element(i)
      f = self%sorted_element(k)
      n_found = n_found + 1
      if (n_found > size(self%found, 2)) call ensure_pairs(self, 2*size(self%found, 2))
      self%found(:, n_found) = [min(e, f), max(e, f)]
   end subroutine consider

   !> the found pairs into pair(:, 1:n_found) in ascending (e, f) order: a
   !> counting sort on e, then each e's short row sorted on f
   pure subroutine sort_found(self, m, n_found)
      type(contact_pairs), intent(inout) :: self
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

   !> the elements binned by the last build (build or build_swept) whose
   !> boxes there came within `cutoff` of the box [low, high] on every axis
   !> (touching counts), in key order: a query of the build's grid, for the
   !> elements of a few nodes that moved too far for the list (pynet_crossings).
   !> A short element's midpoint lies within half the short limit of its
   !> box's edges, so the cells of midpoints within that and the cutoff of
   !> the box hold every short one; the long ones are tested one by one.
   !> Cost: per row of cells in range two binary searches, then a box test
   !> per element in the range.
   pure subroutine near(self, low, high, cutoff, element, n_element)
      class(contact_pairs), intent(in) :: self
      !> the box [m]
      real(dp), intent(in) :: low(3), high(3)
      !> distance [m], >= 0
      real(dp), intent(in) :: cutoff
      !> the elements found (1:n_element), room for every binned element
      integer, intent(out) :: element(:)
      integer, intent(out) :: n_element
      real(dp) :: reach
      integer(i8) :: low_cell(3), high_cell(3), y, z, low_key, high_key
      integer :: k, j, a, b

      n_element = 0
      if (self%n_binned < 2) return
      reach = cutoff + 0.5_dp*self%grid_short + self%grid_margin
      ! the cells' numbering of search (floor is monotone, so the range is whole)
      low_cell = min(max(floor((low - reach - self%grid_origin)/self%grid_cell, i8) + 1, 1_i8), &
         & self%grid_extent - 2)
      high_cell = min(max(floor((high + reach - self%grid_origin)/self%grid_cell, i8) + 1, 1_i8), &
         & self%grid_extent - 2)
      do z = low_cell(3), high_cell(3)
         do y = low_cell(2), high_cell(2)
            low_key = low_cell(1) + self%grid_extent(1)*(y + self%grid_extent(2)*z)
            high_key = high_cell(1) + self%grid_extent(1)*(y + self%grid_extent(2)*z)
            a = lower_bound(self%key, self%n_binned, low_key)
            b = lower_bound(self%key, self%n_binned, high_key + 1)
            do k = a, b - 1
               if (self%sorted_length(k) > self%grid_short) cycle
               if (.not. box_near(self, k, low, high, cutoff)) cycle
               n_element = n_element + 1
               element(n_element) = self%sorted_element(k)
            end do
         end do
      end do
      do j = 1, self%n_long
         k = self%long_slot(j)
         if (.not. box_near(self, k, low, high, cutoff)) cycle
         n_element = n_element + 1
         element(n_element) = self%sorted_element(k)
      end do
   end subroutine near

   !> whether the box of the element at `slot` (key order) is within cutoff of [low, high] on every axis
   pure logical function box_near(self, slot, low, high, cutoff)
      type(contact_pairs), intent(in) :: self
      integer, intent(in) :: slot
      real(dp), intent(in) :: low(3), high(3), cutoff

      box_near = .not. (any(self%sorted_box(slot, 1:3) - high > cutoff) .or. any(low - self%sorted_box(slot, 4:6) > cutoff))
   end function box_near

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
      class(contact_pairs), intent(in) :: self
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
      class(contact_pairs), intent(inout) :: self
      logical, intent(in) :: active(:)

      self%active = active
      call self%invalidate()
   end subroutine set_active

   !> the next needs_rebuild is true, whatever the positions
   pure subroutine invalidate(self)
      class(contact_pairs), intent(inout) :: self

      ! a flag, not a deallocation: a step that releases elements from the
      ! canister must not allocate the positions again
      self%valid = .false.
   end subroutine invalidate

   !> the per-element workspace for m elements (kept when large enough)
   pure subroutine ensure_workspace(self, m)
      type(contact_pairs), intent(inout) :: self
      integer, intent(in) :: m

      if (allocated(self%length)) then
         if (size(self%length) < m) deallocate(self%box_low, self%box_high, self%length, self%row_start, &
            & self%key, self%key_swap, self%order, self%order_swap, self%sorted_element, self%sorted_node, &
            & self%sorted_length, self%sorted_box, self%long_slot)
      end if
      if (.not. allocated(self%length)) allocate(self%box_low(3, m), self%box_high(3, m), self%length(m), &
         & self%row_start(m + 1), self%key(m + 1), self%key_swap(m), self%order(m), self%order_swap(m), &
         & self%sorted_element(m), self%sorted_node(m, 2), self%sorted_length(m), self%sorted_box(m, 6), &
         & self%long_slot(m))
      if (allocated(self%digit_count)) then
         if (size(self%digit_count) < 2*m + 1) deallocate(self%digit_count)
      end if
      if (.not. allocated(self%digit_count)) allocate(self%digit_count(0:max(2**digit_bits, 2*m)))
   end subroutine ensure_workspace

   !> room for `capacity` pairs in the list and the found pairs, keeping what
   !> is found so far (the list is rewritten from them)
   pure subroutine ensure_pairs(self, room)
      type(contact_pairs), intent(inout) :: self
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

end module pynet_contact_pairs
