!> The lumped-parameter net (paper §3, SPEC §2) as an ODE system: the type
!> the integrators and the session see, its procedures bound to the modules
!> of the model's concerns (the data and its building, the right-hand-side
!> kernels, energies and tensions, events, step bounds, contact).
!>
!> State layout, length 6 n + 3: positions (n, 3) [m], velocities (n, 3) [m/s]
!> (structure of arrays: every node's x, then every y, then every z, so that
!> the element pass gathers consecutive nodes in unit-stride streams;
!> docs/performance.md, section 1d), then three quadratures that close the energy budget: the energy dissipated
!> by damping [J], the work done by air on the system [J], and the work done
!> by the orbit frame's tidal field [J] (zero off orbit).
module pynet_net_model
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_mesh, only : mesh_type
   use pynet_scene, only : scene_type, trigger_type
   use pynet_energy, only : energy_type
   use pynet_contact_law, only : contact_parameters
   use pynet_orbit_field, only : circular_orbit
   use pynet_net_data, only : net_data
   use pynet_net_build, only : build_net_data
   use pynet_net_kernels, only : net_derivative, net_hold_air => hold_air, crossflow_skin_friction, crossflow_normal
   use pynet_net_energies, only : net_tensions => tensions, net_energies => energies
   use pynet_net_events, only : net_trigger_value => trigger_value, net_fire_trigger => fire_trigger, &
      & net_release_pulled => release_pulled
   use pynet_net_stability, only : net_stable_step => stable_step, net_noise => derivative_noise
   use pynet_net_contact, only : net_enable_contact => enable_contact, net_watch_crossings => watch_crossings, &
      & net_count_crossings => count_crossings, net_observe_contacts => observe_contacts, &
      & net_crossing_fractions => crossing_fractions, &
      & net_entanglement => entanglement
   use pynet_contact, only : entanglement_type
   implicit none
   private
   public :: net_model, build_net_model, energy_type, entanglement_type
   public :: crossflow_skin_friction, crossflow_normal

   !> the net, its point masses and its scene (components: pynet_net_data)
   type, extends(net_data) :: net_model
   contains
      procedure :: rhs => net_rhs
      procedure :: linearise => net_linearise
      procedure :: solve_linearised => net_solve_linearised
      procedure :: derivative_noise => net_derivative_noise
      procedure :: error_layout => net_error_layout
      procedure :: n_state
      procedure :: initial_state
      procedure :: from_node_major
      procedure :: to_node_major
      procedure :: tensions
      procedure :: energies
      procedure :: trigger_value
      procedure :: fire_trigger
      procedure :: release_pulled
      procedure :: stable_step
      procedure :: reference_orbit
      procedure :: enable_contact
      procedure :: hold_air
      procedure :: watch_crossings
      procedure :: count_crossings
      procedure :: crossing_fractions
      procedure :: observe_contacts
      procedure :: entanglement
   end type net_model

contains

   !> build the model from a validated mesh, a scene and triggers
   subroutine build_net_model(mesh, scene, triggers, model, error)
      !> nodes and elements
      type(mesh_type), intent(in) :: mesh
      !> environment
      type(scene_type), intent(in) :: scene
      !> triggers that release held nodes
      type(trigger_type), intent(in) :: triggers(:)
      !> the model
      type(net_model), intent(out) :: model
      !> invalid mesh, scene or triggers
      type(error_type), allocatable, intent(out) :: error

      call build_net_data(mesh, scene, triggers, model, error)
   end subroutine build_net_model

   !> length of the state vector
   pure integer function n_state(self)
      class(net_model), intent(in) :: self

      n_state = 6*self%n_node + 3
   end function n_state

   !> state vector from initial positions and velocities; quadratures start at 0
   pure subroutine initial_state(self, position, velocity, y)
      class(net_model), intent(in) :: self
      !> node positions [m] and velocities [m/s], (3, n_node) (the mesh's layout)
      real(dp), intent(in) :: position(:, :), velocity(:, :)
      !> the state
      real(dp), intent(out) :: y(:)
      integer :: n

      n = self%n_node
      y(1:3*n) = reshape(transpose(position), [3*n])
      y(3*n + 1:6*n) = reshape(transpose(velocity), [3*n])
      y(6*n + 1:) = 0.0_dp
   end subroutine initial_state

   !> the state from its node-major form (each node's x, y, z together:
   !> positions (3, n) then velocities (3, n), the quadratures after them), the
   !> layout Python's flat arrays use ((n, 3) in C order)
   pure subroutine from_node_major(self, node_major, y)
      class(net_model), intent(in) :: self
      real(dp), intent(in) :: node_major(:)
      real(dp), intent(out) :: y(:)
      integer :: n

      n = self%n_node
      y(1:3*n) = reshape(transpose(reshape(node_major(1:3*n), [3, n])), [3*n])
      y(3*n + 1:6*n) = reshape(transpose(reshape(node_major(3*n + 1:6*n), [3, n])), [3*n])
      y(6*n + 1:) = node_major(6*n + 1:)
   end subroutine from_node_major

   !> the node-major form of the state y (or of its rates), as from_node_major reads it
   pure subroutine to_node_major(self, y, node_major)
      class(net_model), intent(in) :: self
      real(dp), intent(in) :: y(:)
      real(dp), intent(out) :: node_major(:)
      integer :: n

      n = self%n_node
      node_major(1:3*n) = reshape(transpose(reshape(y(1:3*n), [n, 3])), [3*n])
      node_major(3*n + 1:6*n) = reshape(transpose(reshape(y(3*n + 1:6*n), [n, 3])), [3*n])
      node_major(6*n + 1:) = y(6*n + 1:)
   end subroutine to_node_major

   !> dy/dt of the whole system (pynet_net_kernels)
   subroutine net_rhs(self, t, y, dydt)
      class(net_model), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> state
      real(dp), contiguous, intent(in) :: y(:)
      !> its time derivative
      real(dp), contiguous, intent(out) :: dydt(:)
      integer :: n

      n = self%n_node
      call net_derivative(self, t, n, y(1:3*n), y(3*n + 1:6*n), dydt(1:3*n), dydt(3*n + 1:6*n), &
         & dydt(6*n + 1), dydt(6*n + 2), dydt(6*n + 3))
   end subroutine net_rhs

   !> the stiff part J of df/dy for linearly implicit methods: the tethers'
   !> tangent stiffness and damping at (t, y) (pynet_tether_jacobian), for
   !> the shift g = gamma h. Gravity, air and the frame's field are left to
   !> the explicit part; the quadratures' rows of J are zero.
   subroutine net_linearise(self, t, y, shift)
      class(net_model), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> state
      real(dp), contiguous, intent(in) :: y(:)
      !> g = gamma h [s]
      real(dp), intent(in) :: shift
      integer :: n

      n = self%n_node
      call self%jacobian%linearise(self%element_node, self%rest_length, self%area, self%damping_coefficient, &
         & self%stress_coefficients, self%node_mass, self%inverse_mass_free, n, y(1:3*n), y(3*n + 1:6*n), shift)
   end subroutine net_linearise

   !> k = (I - g J)^-1 r for J = [[0, I], [-M^-1 K, -M^-1 C]] on (x, v) and 0 on
   !> the quadratures: with k = (kx, kv, kq) and r likewise,
   !> (M + g C + g^2 K) kv = M rv - g K rx, then kx = rx + g kv, kq = rq
   subroutine net_solve_linearised(self, r, k, tolerance, iterations, converged)
      class(net_model), intent(inout) :: self
      !> right-hand side, of the state's length
      real(dp), contiguous, intent(in) :: r(:)
      !> solution
      real(dp), contiguous, intent(out) :: k(:)
      !> relative tolerance of the conjugate gradients [-]
      real(dp), intent(in) :: tolerance
      !> its iterations (operator products)
      integer, intent(out) :: iterations
      !> the tolerance was met
      logical, intent(out) :: converged
      integer :: n

      n = self%n_node
      call self%jacobian%solve_velocity_form(self%element_node, n, r(1:3*n), r(3*n + 1:6*n), k(1:3*n), &
         & k(3*n + 1:6*n), tolerance, max(100, min(3*n, 5000)), iterations, converged)
      k(6*n + 1:) = r(6*n + 1:)
   end subroutine net_solve_linearised

   !> round-off bound of the accelerations (pynet_net_stability)
   subroutine net_derivative_noise(self, y, noise)
      class(net_model), intent(inout) :: self
      !> state
      real(dp), contiguous, intent(in) :: y(:)
      !> the bound, of the state's length
      real(dp), contiguous, intent(out) :: noise(:)

      call net_noise(self, y, noise)
   end subroutine net_derivative_noise

   !> tension of every element at state y [N]
   pure subroutine tensions(self, y, tension)
      class(net_model), intent(in) :: self
      !> state
      real(dp), intent(in) :: y(:)
      !> tension of each element [N]
      real(dp), intent(out) :: tension(:)

      call net_tensions(self, y, tension)
   end subroutine tensions

   !> energies of state y at time t [J] (pynet_net_energies)
   pure function energies(self, t, y) result(energy)
      class(net_model), intent(in) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> state
      real(dp), intent(in) :: y(:)
      type(energy_type) :: energy

      energy = net_energies(self, t, y)
   end function energies

   !> event function of trigger k [m]; it crosses zero upwards when the trigger fires
   pure function trigger_value(self, k, y) result(value)
      class(net_model), intent(in) :: self
      !> the trigger
      integer, intent(in) :: k
      !> state
      real(dp), intent(in) :: y(:)
      real(dp) :: value

      value = net_trigger_value(self, k, y)
   end function trigger_value

   !> release the nodes held by trigger k (pynet_net_events)
   pure subroutine fire_trigger(self, k, y)
      class(net_model), intent(inout) :: self
      !> the trigger
      integer, intent(in) :: k
      !> state, its held nodes' velocities set
      real(dp), intent(inout) :: y(:)

      call net_fire_trigger(self, k, y)
   end subroutine fire_trigger

   !> end the canister's support of the stowed nodes a taut element pulls;
   !> the number released (pynet_net_events)
   function release_pulled(self, y) result(released)
      class(net_model), intent(inout) :: self
      !> state
      real(dp), intent(in) :: y(:)
      integer :: released

      released = net_release_pulled(self, y)
   end function release_pulled

   !> a step that keeps velocity Verlet stable [s], 0 when nothing is stiff
   !> (pynet_net_stability)
   pure real(dp) function stable_step(self, safety) result(h)
      class(net_model), intent(in) :: self
      !> safety factor in (0, 1)
      real(dp), intent(in) :: safety

      h = net_stable_step(self, safety)
   end function stable_step

   !> position and velocity of the reference point on its circular orbit [m, m/s]
   !> (pynet_orbit_field)
   pure subroutine reference_orbit(self, t, position, velocity)
      class(net_model), intent(in) :: self
      !> time [s]
      real(dp), intent(in) :: t
      real(dp), intent(out) :: position(3), velocity(3)

      call circular_orbit(self%orbit_radius, self%mean_motion, t, position, velocity)
   end subroutine reference_orbit

   !> hold the air forces for interval calls of the right-hand side (pynet_net_kernels)
   subroutine hold_air(self, interval)
      class(net_model), intent(inout) :: self
      !> calls between evaluations, >= 1 (validated by the caller)
      integer, intent(in) :: interval

      call net_hold_air(self, interval)
   end subroutine hold_air

   !> switch self-contact on with the given law and Verlet skin (pynet_net_contact)
   subroutine enable_contact(self, law, skin, tangle_time)
      class(net_model), intent(inout) :: self
      !> the law (validated by the caller)
      type(contact_parameters), intent(in) :: law
      !> Verlet skin of the pair list [m], > 0
      real(dp), intent(in) :: skin
      !> an unbroken contact this long is a lasting tangle [s], > 0 (default 0.1 s)
      real(dp), intent(in), optional :: tangle_time

      call net_enable_contact(self, law, skin, tangle_time)
   end subroutine enable_contact

   !> the fraction of the step at each crossing count_crossings just counted (pynet_net_contact)
   subroutine crossing_fractions(self, fraction, n_found)
      class(net_model), intent(in) :: self
      !> fraction of the step at each crossing [-]
      real(dp), intent(out) :: fraction(:)
      !> crossings found
      integer, intent(out) :: n_found

      call net_crossing_fractions(self, fraction, n_found)
   end subroutine crossing_fractions

   !> note the pairs in contact in a state the run keeps (pynet_net_contact)
   subroutine observe_contacts(self, t, y)
      class(net_model), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> the state
      real(dp), contiguous, intent(in) :: y(:)

      call net_observe_contacts(self, t, y)
   end subroutine observe_contacts

   !> the entanglement indexes of state y at time t (pynet_net_contact)
   function entanglement(self, t, y) result(index)
      class(net_model), intent(in) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> the state
      real(dp), intent(in) :: y(:)
      type(entanglement_type) :: index

      index = net_entanglement(self, t, y)
   end function entanglement

   !> look for crossings of the chords after each step (pynet_net_contact)
   subroutine watch_crossings(self)
      class(net_model), intent(inout) :: self

      call net_watch_crossings(self)
   end subroutine watch_crossings

   !> pairs of chords that passed through each other over a step from
   !> y_start to y_end (positions moving linearly)
   function count_crossings(self, y_start, y_end, continues) result(crossings)
      class(net_model), intent(inout) :: self
      !> states at the step's start and end
      real(dp), intent(in) :: y_start(:), y_end(:)
      !> y_start is the y_end of the last call (its positions tested then)
      logical, intent(in) :: continues
      integer :: crossings

      crossings = net_count_crossings(self, y_start, y_end, continues)
   end function count_crossings

   !> the error layout of the net's state: positions and velocities
   !> (6 n_node, RMS norm), then the energy quadratures with the tolerance
   !> asked for or rtol times the kinetic + elastic energy at (t, y) (at least
   !> rtol x 1 J), so that the budget is resolved relative to the energy in play
   subroutine net_error_layout(self, t, y, rtol, quadrature_atol, n_error, atol_tail)
      class(net_model), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> initial state
      real(dp), contiguous, intent(in) :: y(:)
      !> the solver's relative tolerance [-]
      real(dp), intent(in) :: rtol
      !> the solver's energy_atol [J]; 0 = automatic
      real(dp), intent(in) :: quadrature_atol
      !> 6 n_node
      integer, intent(out) :: n_error
      !> absolute tolerance of the energy quadratures [J]
      real(dp), intent(out) :: atol_tail
      type(energy_type) :: energy

      n_error = 6*self%n_node
      if (quadrature_atol > 0.0_dp) then
         atol_tail = quadrature_atol
      else
         energy = self%energies(t, y)
         atol_tail = rtol*max(abs(energy%kinetic) + energy%elastic, 1.0_dp)
      end if
   end subroutine net_error_layout
end module pynet_net_model
