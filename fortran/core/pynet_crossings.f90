!> The crossing detector of runs without contact (SPEC §8): after each
!> step, the element pairs (sharing no node) whose chords passed through
!> each other while the nodes moved linearly from the step's start to its
!> end. It tells the user of a contact-free run whether contact would have
!> mattered.
!>
!> Candidates come from a Verlet list of reach 0 built at a step's start
!> with a skin of several steps' motion: a pair can meet within a step only
!> if it is listed while no node is more than half the skin from where the
!> list was built, which is checked at each step's end.
module pynet_crossings
   use pynet_kinds, only : dp
   use pynet_segments, only : crossed_in_step
   use pynet_contact_pairs, only : contact_pairs
   implicit none
   private
   public :: crossing_detector

   !> the skin, in units of the largest node displacement of the step that
   !> asked for a rebuild: the list then lasts a few such steps
   real(dp), parameter :: skin_steps = 8.0_dp

   !> crossings of a net's elements, counted step by step
   type :: crossing_detector
      !> end nodes of each element, (2, n_element)
      integer, allocatable :: element_node(:, :)
      !> the candidate pairs
      type(contact_pairs) :: pairs
      !> crossings counted since the start of the run
      integer :: total = 0
   contains
      procedure :: setup
      procedure :: set_active
      procedure :: count_step
   end type crossing_detector

contains

   subroutine setup(self, element_node)
      class(crossing_detector), intent(inout) :: self
      !> end nodes of each element, (2, n_element)
      integer, intent(in) :: element_node(:, :)

      self%element_node = element_node
      self%pairs = contact_pairs()
      self%total = 0
   end subroutine setup

   !> which elements take part; the list is rebuilt at the next step
   subroutine set_active(self, active)
      class(crossing_detector), intent(inout) :: self
      !> one per element
      logical, intent(in) :: active(:)

      call self%pairs%set_active(active)
   end subroutine set_active

   !> the crossings of the step from x_start to x_end; added to the total
   function count_step(self, n, x_start, x_end) result(crossings)
      class(crossing_detector), intent(inout) :: self
      !> number of nodes
      integer, intent(in) :: n
      !> node positions at the step's start and end [m], (3, n) (the leading
      !> part of a state vector may be passed)
      real(dp), intent(in) :: x_start(3, n), x_end(3, n)
      integer :: crossings
      real(dp) :: tau, motion
      logical :: crossed
      integer :: p, i, a(2), b(2)

      if (self%pairs%needs_rebuild(x_end)) then
         motion = 0.0_dp
         do i = 1, n
            motion = max(motion, norm2(x_end(:, i) - x_start(:, i)))
         end do
         call self%pairs%build(x_start, self%element_node, 0.0_dp, max(skin_steps*motion, tiny(1.0_dp)))
      end if
      crossings = 0
      do p = 1, self%pairs%n_pairs
         a = self%element_node(:, self%pairs%pair(1, p))
         b = self%element_node(:, self%pairs%pair(2, p))
         call crossed_in_step(x_start(:, a(1)), x_start(:, a(2)), x_start(:, b(1)), x_start(:, b(2)), &
            & x_end(:, a(1)), x_end(:, a(2)), x_end(:, b(1)), x_end(:, b(2)), crossed, tau)
         if (crossed) crossings = crossings + 1
      end do
      self%total = self%total + crossings
   end function count_step
end module pynet_crossings
