!> The model's side of self-contact (pynet_contact) and of the crossing
!> watch (pynet_crossings): switching them on, the contact forces added to
!> the accelerations, the crossings of a step, the contacts a kept state
!> shows (the memory of the lasting-tangle index) and the entanglement
!> indexes of a state.
module pynet_net_contact
   use pynet_kinds, only : dp
   use pynet_contact_law, only : contact_parameters
   use pynet_contact, only : entanglement_type
   use pynet_net_data, only : net_data, mark_out_of_canister, to_columns
   implicit none
   private
   public :: add_contact, enable_contact, watch_crossings, count_crossings, crossing_fractions, observe_contacts, &
      & entanglement, contact_step_limit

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
      real(dp), intent(in) :: position(n, 3), velocity(n, 3)
      !> node accelerations, the contact's added [m/s^2]
      real(dp), intent(inout) :: acceleration(n, 3)
      !> power dissipated by contact [W]
      real(dp), intent(out) :: dissipated_power
      real(dp) :: damping_power, friction_power
      integer :: i

      self%contact_force = 0.0_dp
      ! the contact code works on (3, n) columns
      self%node_columns = transpose(position)
      self%velocity_columns = transpose(velocity)
      call self%contact%add_forces(self%node_columns, self%velocity_columns, self%contact_force, damping_power, &
         & friction_power)
      do i = 1, n
         acceleration(i, :) = acceleration(i, :) + self%contact_force(:, i)*self%inverse_mass_free(i)
      end do
      dissipated_power = damping_power + friction_power
   end subroutine add_contact

   !> switch self-contact on with the given law and Verlet skin; elements
   !> with a stowed end take no part until both ends are out of the canister
   subroutine enable_contact(self, law, skin, tangle_time)
      !> the model
      class(net_data), intent(inout) :: self
      !> the law (validated by the caller)
      type(contact_parameters), intent(in) :: law
      !> Verlet skin of the pair list [m], > 0
      real(dp), intent(in) :: skin
      !> an unbroken contact this long is a lasting tangle [s], > 0 (default 0.1 s)
      real(dp), intent(in), optional :: tangle_time

      call self%contact%setup(self%element_node, law, skin, tangle_time)
      call mark_out_of_canister(self)
      call self%contact%set_active(self%element_out)
      allocate(self%contact_force(3, self%n_node))
      self%contact_force = 0.0_dp
      call allocate_columns(self)
      self%has_contact = .true.
   end subroutine enable_contact

   !> look for crossings of the chords after each step (elements with a
   !> stowed end take no part, as in contact)
   subroutine watch_crossings(self)
      !> the model
      class(net_data), intent(inout) :: self

      call self%crossings%setup(self%element_node, self%n_node)
      call mark_out_of_canister(self)
      call self%crossings%set_active(self%element_out)
      call allocate_columns(self)
      self%watches_crossings = .true.
   end subroutine watch_crossings

   !> the (3, n_node) workspaces of the contact and crossing codes (the
   !> state's positions are (n_node, 3)); allocated once, at setup
   subroutine allocate_columns(self)
      class(net_data), intent(inout) :: self

      if (allocated(self%node_columns)) return
      allocate(self%node_columns(3, self%n_node), self%velocity_columns(3, self%n_node), &
         & self%start_columns(3, self%n_node))
      self%node_columns = 0.0_dp
      self%velocity_columns = 0.0_dp
      self%start_columns = 0.0_dp
   end subroutine allocate_columns


   !> pairs of chords that passed through each other over a step from
   !> y_start to y_end (positions moving linearly)
   function count_crossings(self, y_start, y_end, continues) result(crossings)
      !> the model
      class(net_data), intent(inout) :: self
      !> states at the step's start and end
      real(dp), intent(in) :: y_start(:), y_end(:)
      !> y_start is the y_end of the last call
      logical, intent(in) :: continues
      integer :: crossings

      call to_columns(self%n_node, y_start, self%start_columns)
      call to_columns(self%n_node, y_end, self%node_columns)
      if (self%has_contact) then
         ! contact's own list holds every pair within its reach (the
         ! thickness): where it holds over the step, the detector tests it
         ! and builds no list of its own
         crossings = self%crossings%count_step(self%n_node, self%start_columns, self%node_columns, &
            & listed=self%contact%pairs, continues=continues)
      else
         crossings = self%crossings%count_step(self%n_node, self%start_columns, self%node_columns, &
            & continues=continues)
      end if
   end function count_crossings

   !> when in the step each crossing that count_crossings just counted
   !> happened: the fraction of the step [-], one per crossing, in the
   !> order the detector found them (it notes them as it counts)
   subroutine crossing_fractions(self, fraction, n_found)
      !> the model
      class(net_data), intent(in) :: self
      !> fraction of the step at each crossing [-], (>= the count)
      real(dp), intent(out) :: fraction(:)
      !> crossings found (the count, unless fraction is too short)
      integer, intent(out) :: n_found

      n_found = min(self%crossings%n_fractions, size(fraction))
      fraction(1:n_found) = self%crossings%fraction(1:n_found)
   end subroutine crossing_fractions

   !> note the pairs in contact in state y at time t, a state the run keeps
   !> (pynet_contact_history); nothing without contact
   subroutine observe_contacts(self, t, y)
      !> the model
      class(net_data), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> the state (its positions are read)
      real(dp), contiguous, intent(in) :: y(:)

      if (.not. self%has_contact) return
      call observe_positions(self, self%n_node, y, t)
   end subroutine observe_contacts

   !> observe_contacts on the leading (3, n) positions of a state, without a copy
   subroutine observe_positions(self, n, position, t)
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(n, 3)
      real(dp), intent(in) :: t

      self%node_columns = transpose(position)
      call self%contact%observe(self%node_columns, t)
   end subroutine observe_positions

   !> the longest next step that keeps the close pairs of state y resolved
   !> (pynet_contact's barrier_step) [s]; huge when none limits it or
   !> without contact
   function contact_step_limit(self, y) result(h)
      !> the model
      class(net_data), intent(inout) :: self
      !> the state
      real(dp), contiguous, intent(in) :: y(:)
      real(dp) :: h

      h = huge(1.0_dp)
      if (.not. self%has_contact) return
      h = limit_of(self, self%n_node, y)
   end function contact_step_limit

   real(dp) function limit_of(self, n, state) result(h)
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: state(n, 6)

      self%node_columns = transpose(state(:, 1:3))
      self%velocity_columns = transpose(state(:, 4:6))
      h = self%contact%barrier_step(self%node_columns, self%velocity_columns, self%inverse_mass_free)
   end function limit_of

   !> the entanglement indexes of state y at time t (zeros without contact)
   function entanglement(self, t, y) result(index)
      !> the model
      class(net_data), intent(in) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> the state (its positions are read)
      real(dp), intent(in) :: y(:)
      type(entanglement_type) :: index

      if (.not. self%has_contact) return
      index = self%contact%entanglement(transpose(reshape(y(1:3*self%n_node), [self%n_node, 3])), t)
   end function entanglement
end module pynet_net_contact
