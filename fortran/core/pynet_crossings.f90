!> The crossing detector of runs without contact (SPEC §8): after each
!> step, the element pairs (sharing no node) whose chords passed through
!> each other while the nodes moved linearly from the step's start to its
!> end. It tells the user of a contact-free run whether contact would have
!> mattered.
!>
!> Candidates come from a Verlet list of reach 0 built at a step's start
!> with a skin of several steps' motion: a pair can meet within a step only
!> if it is listed while no node is more than half the skin from where the
!> list was built (the motion all nodes share left out), which is checked
!> at each step's end.
!>
!> Cost: a build costs about as much as 150 steps' test of a sparse list
!> (bench/contact_cost.py), so the skin, in steps of motion, adapts:
!> it doubles after a build that listed few pairs and halves after one
!> that listed many. The count is exact for any skin; only the cost
!> changes, and the skin follows the states alone, so runs stay
!> deterministic. A step whose motion exceeds a tenth of the mean chord
!> length (2.5 motions above a quarter chord) gets a list of its own from
!> the elements' swept boxes instead.
!> setup reserves the list for the mesh, so that steps do
!> not allocate unless the list outgrows 4 pairs per element.
!>
!> A run with contact keeps a pair list of its own (reach = thickness > 0):
!> count_step may be given it, and then tests that list's pairs, building
!> none of its own, whenever both ends of the step pass its rebuild test.
!> Every position between them passes it too (needs_rebuild), so every
!> pair that meets within the step came within the reach and is listed.
module pynet_crossings
   use pynet_kinds, only : dp
   use pynet_segments, only : crossed_in_step
   use pynet_contact_pairs, only : contact_pairs
   implicit none
   private
   public :: crossing_detector

   !> the skin, in units of the largest node displacement of the step that
   !> asked for a rebuild (the list then lasts about half as many such
   !> steps): its first value and its range
   real(dp), parameter :: first_skin_steps = 8.0_dp, least_skin_steps = 4.0_dp, most_skin_steps = 128.0_dp
   !> the largest skin, in units of the mean chord length: a skin that stays
   !> below the elements' spacing keeps a net's list short (a large step of an
   !> adaptive method would otherwise list every pair of a compact net and
   !> grow the list past its reserve). Half a chord: on bench_core's
   !> deployment at 0.05 s (41 mm chords) the list of 0.25 chord was rebuilt
   !> 32 times in 400 steps, of 0.5 chord 18 times, with 44 and 52 pairs
   !> (bench/README.md, contact_cost)
   real(dp), parameter :: most_skin_lengths = 0.5_dp
   !> a step moving nodes more than swept_lengths/2.5 of the mean chord
   !> length gets a list of its own from the swept boxes
   real(dp), parameter :: swept_lengths = 0.25_dp
   !> listed pairs per element below which the skin doubles, and above which it halves
   real(dp), parameter :: sparse_pairs = 0.125_dp, dense_pairs = 0.5_dp

   !> crossings of a net's elements, counted step by step
   type :: crossing_detector
      !> end nodes of each element, (2, n_element)
      integer, allocatable :: element_node(:, :)
      !> the candidate pairs
      type(contact_pairs) :: pairs
      !> crossings counted since the start of the run
      integer :: total = 0
      !> the current skin, in steps of motion
      real(dp) :: skin_steps = first_skin_steps
      !> whether the last count_step tested the list it was given rather
      !> than its own (a caller that tests the step's pairs again must test
      !> that list)
      logical :: counted_listed = .false.
   contains
      procedure :: setup
      procedure :: set_active
      procedure :: count_step
   end type crossing_detector

contains

   subroutine setup(self, element_node, n_node)
      class(crossing_detector), intent(inout) :: self
      !> end nodes of each element, (2, n_element)
      integer, intent(in) :: element_node(:, :)
      !> number of nodes; default: the largest node number of an element
      integer, intent(in), optional :: n_node
      integer :: nodes

      self%element_node = element_node
      self%pairs = contact_pairs()
      self%total = 0
      self%skin_steps = first_skin_steps
      nodes = 0
      if (present(n_node)) then
         nodes = n_node
      else if (size(element_node) > 0) then
         nodes = maxval(element_node)
      end if
      ! everything the steps' builds use, now
      call self%pairs%reserve(nodes, size(element_node, 2))
   end subroutine setup

   !> which elements take part; the list is rebuilt at the next step
   subroutine set_active(self, active)
      class(crossing_detector), intent(inout) :: self
      !> one per element
      logical, intent(in) :: active(:)

      call self%pairs%set_active(active)
   end subroutine set_active

   !> the crossings of the step from x_start to x_end; added to the total
   function count_step(self, n, x_start, x_end, listed) result(crossings)
      class(crossing_detector), intent(inout) :: self
      !> number of nodes
      integer, intent(in) :: n
      !> node positions at the step's start and end [m], (3, n) (the leading
      !> part of a state vector may be passed)
      real(dp), intent(in) :: x_start(3, n), x_end(3, n)
      !> a pair list of the same elements, with the same ones taking part
      !> (contact's), used instead of the detector's own when it holds for
      !> both ends of the step
      type(contact_pairs), intent(in), optional :: listed
      integer :: crossings
      real(dp) :: motion, low(3), high(3), d(3), largest, pairs_per_element, mean_length, skin
      integer :: p, i

      if (present(listed)) then
         if (.not. (listed%needs_rebuild(x_start) .or. listed%needs_rebuild(x_end))) then
            crossings = crossings_listed(self, listed, x_start, x_end)
            self%total = self%total + crossings
            self%counted_listed = .true.
            return
         end if
      end if
      if (self%pairs%needs_rebuild(x_end)) then
         ! the step's motion as needs_rebuild measures it (the shared part left out)
         low = huge(1.0_dp)
         high = -huge(1.0_dp)
         largest = 0.0_dp
         do i = 1, n
            d = x_end(:, i) - x_start(:, i)
            low = min(low, d)
            high = max(high, d)
            largest = max(largest, d(1)**2 + d(2)**2 + d(3)**2)
         end do
         motion = sqrt(min(largest, sum((0.5_dp*(high - low))**2)))
         mean_length = 0.0_dp
         do p = 1, size(self%element_node, 2)
            mean_length = mean_length + norm2(x_start(:, self%element_node(2, p)) - x_start(:, self%element_node(1, p)))
         end do
         mean_length = mean_length/max(size(self%element_node, 2), 1)
         if (2.5_dp*motion > swept_lengths*mean_length) then
            ! a step that moves nodes this far (an adaptive method's step
            ! over a slack net): a skin of the motion would list nearly every
            ! pair; each element's own sweep lists far fewer, for this step
            call self%pairs%build_swept(x_start, x_end, self%element_node)
         else
            ! at least twice this step's motion, or the list would not hold to its end
            skin = max(min(self%skin_steps*motion, most_skin_lengths*mean_length), 2.5_dp*motion, tiny(1.0_dp))
            call self%pairs%build(x_start, self%element_node, 0.0_dp, skin)
            pairs_per_element = real(self%pairs%n_pairs, dp)/max(size(self%element_node, 2), 1)
            if (pairs_per_element < sparse_pairs) then
               self%skin_steps = min(most_skin_steps, 2*self%skin_steps)
            else if (pairs_per_element > dense_pairs) then
               self%skin_steps = max(least_skin_steps, 0.5_dp*self%skin_steps)
            end if
         end if
      end if
      crossings = crossings_listed(self, self%pairs, x_start, x_end)
      self%total = self%total + crossings
      self%counted_listed = .false.
   end function count_step

   !> the pairs of `list` whose chords passed through each other in the step
   integer function crossings_listed(self, list, x_start, x_end) result(crossings)
      class(crossing_detector), intent(in) :: self
      type(contact_pairs), intent(in) :: list
      real(dp), intent(in) :: x_start(:, :), x_end(:, :)
      real(dp) :: tau
      logical :: crossed
      integer :: p, a(2), b(2)

      crossings = 0
      do p = 1, list%n_pairs
         a = self%element_node(:, list%pair(1, p))
         b = self%element_node(:, list%pair(2, p))
         call crossed_in_step(x_start(:, a(1)), x_start(:, a(2)), x_start(:, b(1)), x_start(:, b(2)), &
            & x_end(:, a(1)), x_end(:, a(2)), x_end(:, b(1)), x_end(:, b(2)), crossed, tau)
         if (crossed) crossings = crossings + 1
      end do
   end function crossings_listed
end module pynet_crossings
