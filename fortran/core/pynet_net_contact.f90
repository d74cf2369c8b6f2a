!> The model's side of self-contact (pynet_contact) and of the crossing
!> watch (pynet_crossings): switching them on, the contact forces added to
!> the accelerations, the crossings of a step.
module pynet_net_contact
   use pynet_kinds, only : dp
   use pynet_contact_law, only : contact_parameters
   use pynet_net_data, only : net_data, out_of_canister
   implicit none
   private
   public :: add_contact, enable_contact, watch_crossings, count_crossings

contains

   !> contact forces on the nodes, divided by their masses into the
   !> accelerations (held nodes get none); the contact's damping and friction
   !> power join the damping quadrature (both are dissipation, SPEC §8)
   subroutine add_contact(self, n, position, velocity, acceleration, dissipated_power)
      !> the model
      class(net_data), intent(inout) :: self
      !> number of nodes
      integer, intent(in) :: n
      !> node positions [m] and velocities [m/s]
      real(dp), intent(in) :: position(3, n), velocity(3, n)
      !> node accelerations, the contact's added [m/s^2]
      real(dp), intent(inout) :: acceleration(3, n)
      !> power dissipated by contact [W]
      real(dp), intent(out) :: dissipated_power
      real(dp) :: damping_power, friction_power
      integer :: i

      self%contact_force = 0.0_dp
      call self%contact%add_forces(position, velocity, self%contact_force, damping_power, friction_power)
      do i = 1, n
         acceleration(:, i) = acceleration(:, i) + self%contact_force(:, i)*self%inverse_mass_free(i)
      end do
      dissipated_power = damping_power + friction_power
   end subroutine add_contact

   !> switch self-contact on with the given law and Verlet skin; elements
   !> with a stowed end take no part until both ends are out of the canister
   subroutine enable_contact(self, law, skin)
      !> the model
      class(net_data), intent(inout) :: self
      !> the law (validated by the caller)
      type(contact_parameters), intent(in) :: law
      !> Verlet skin of the pair list [m], > 0
      real(dp), intent(in) :: skin

      call self%contact%setup(self%element_node, law, skin)
      call self%contact%set_active(out_of_canister(self))
      allocate(self%contact_force(3, self%n_node))
      self%contact_force = 0.0_dp
      self%has_contact = .true.
   end subroutine enable_contact

   !> look for crossings of the chords after each step (elements with a
   !> stowed end take no part, as in contact)
   subroutine watch_crossings(self)
      !> the model
      class(net_data), intent(inout) :: self

      call self%crossings%setup(self%element_node)
      call self%crossings%set_active(out_of_canister(self))
      self%watches_crossings = .true.
   end subroutine watch_crossings

   !> pairs of chords that passed through each other over a step from
   !> y_start to y_end (positions moving linearly)
   function count_crossings(self, y_start, y_end) result(crossings)
      !> the model
      class(net_data), intent(inout) :: self
      !> states at the step's start and end
      real(dp), intent(in) :: y_start(:), y_end(:)
      integer :: crossings

      crossings = self%crossings%count_step(self%n_node, y_start, y_end)
   end function count_crossings

end module pynet_net_contact
