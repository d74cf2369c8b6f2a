!> The net's data (paper §3, SPEC §2): nodes, elements, the constants of their laws,
!> the scene, the adjacency and the right-hand side's workspace,
!> as the abstract parent of net_model; and the few small facts that more
!> than one of the model's concerns need (the block size, which elements are
!> out of the canister, each end's share of the air force).
!>
!> Each concern of the model is a module of procedures on class(net_data):
!> pynet_net_build (building it), pynet_net_kernels (the right-hand side),
!> pynet_net_energies (tensions and energies), pynet_net_events (triggers,
!> stowed-node release), pynet_net_stability (the Verlet bound and the
!> round-off bound), pynet_net_contact (self-contact and the crossing watch);
!> pynet_net_model binds them to the type the integrators see.
module pynet_net_data
   use pynet_kinds, only : dp
   use pynet_ode, only : ode_system
   use pynet_mesh, only : hold_stowed
   use pynet_scene, only : trigger_type, scene_vacuum
   use pynet_tether_jacobian, only : tether_jacobian
   use pynet_contact, only : contact_model
   use pynet_crossings, only : crossing_detector
   use pynet_element_runs, only : element_runs
   implicit none
   private
   public :: net_data, block_size, share_air, mark_out_of_canister, length_of, node_position, node_velocity, &
      & set_node_velocity, to_columns

   !> elements (and nodes) per block in the vectorised loops; also the unit
   !> of the power partial sums, so results do not depend on the thread count
   integer, parameter :: block_size = 64

   !> the net, its point masses and its scene
   type, abstract, extends(ode_system) :: net_data
      !> number of nodes and elements
      integer :: n_node = 0, n_element = 0
      !> end nodes of each element, (2, n_element)
      integer, allocatable :: element_node(:, :)
      !> rest length [m] and its inverse [1/m]
      real(dp), allocatable :: rest_length(:), inverse_rest_length(:)
      !> cross-section area [m^2]
      real(dp), allocatable :: area(:)
      !> damping coefficient 2 zeta sqrt(lambda E A) [N s/m]
      real(dp), allocatable :: damping_coefficient(:)
      !> stress polynomial, (4, n_element) [Pa]
      real(dp), allocatable :: stress_coefficients(:, :)
      !> 1/2 rho_air d l0 of each element [kg/m]; only with air
      real(dp), allocatable :: air_factor(:)
      !> lumped node mass: half of each element's mass plus the point mass [kg]
      real(dp), allocatable :: node_mass(:)
      !> Gershgorin bound sum_j 2 k_ij / m_i of each node's axial stiffness per
      !> mass (0 for nodes held for the whole run) [1/s^2]
      real(dp), allocatable :: stiffness_per_mass(:)
      !> longest rest length [m]
      real(dp) :: longest_rest_length = 0.0_dp
      !> 1/mass for free nodes, 0 for held ones [1/kg]
      real(dp), allocatable :: inverse_mass_free(:)
      !> hold_free, k held until trigger k, hold_fixed (the whole run) or hold_stowed
      integer, allocatable :: hold_group(:)
      !> stowed nodes not yet pulled out
      integer :: n_stowed = 0
      !> 0 while the canister supports a stowed node against body forces, else 1
      real(dp), allocatable :: support(:)
      !> kinetic energy given by fired triggers so far [J]
      real(dp) :: released_energy = 0.0_dp
      !> velocity given to a node when its trigger fires [m/s], (3, n_node)
      real(dp), allocatable :: release_velocity(:, :)
      !> nodes with a bluff-body drag and their 1/2 rho_air Cd A [kg/m]
      integer, allocatable :: drag_node(:)
      real(dp), allocatable :: drag_factor(:)
      !> triggers and the initial position of each watched node [m]
      type(trigger_type), allocatable :: trigger(:)
      real(dp), allocatable :: trigger_origin(:, :)
      !> the scene's kind and constants
      integer :: scene = scene_vacuum
      logical :: has_air = .false.
      real(dp) :: gravity(3) = 0.0_dp, wind(3) = 0.0_dp
      real(dp) :: mu = 0.0_dp, orbit_radius = 1.0_dp, mean_motion = 0.0_dp
      !> the elements in the order the right-hand side visits them (runs of
      !> consecutive nodes), with their constants and the end-force workspace
      type(element_runs) :: runs
      !> index of each node in drag_node, 0 for a node without bluff drag
      integer, allocatable :: drag_slot(:)
      !> compute the energy quadratures' powers (off only to measure their cost)
      logical :: quadratures = .true.
      !> right-hand-side workspace, allocated at build (a step allocates nothing):
      !> the force on each node [N], (n_node, 3), one contiguous column per
      !> axis (the element pass adds along runs); power partial sums per chunk
      !> of elements and per block of nodes [W]
      real(dp), allocatable :: node_force(:, :)
      real(dp), allocatable :: block_damping_power(:), block_air_power(:), block_frame_power(:)
      real(dp), allocatable :: drag_power(:)
      !> multirate air (Verlet's solver air_interval): the air forces are
      !> evaluated on every air_interval-th call of the right-hand side and
      !> held in between; calls since the start
      integer :: air_interval = 1, air_calls = 0
      !> the held air force on each node: its elements' shares of their
      !> cross-flow forces plus its bluff drag [N], (n_node, 3); only when held
      real(dp), allocatable :: held_air(:, :)
      !> power of the held air force per block of nodes [W]; only when held
      real(dp), allocatable :: block_held_air_power(:)
      !> the tethers' Jacobian at the last linearisation (linearly implicit methods)
      type(tether_jacobian) :: jacobian
      !> self-contact between elements (off unless enable_contact was called)
      logical :: has_contact = .false.
      type(contact_model) :: contact
      !> contact forces on the nodes [N], (3, n_node); only with contact
      real(dp), allocatable :: contact_force(:, :)
      !> positions and velocities in the (3, n_node) layout of the contact
      !> and crossing codes (the state's is (n_node, 3)), and the positions
      !> at the start of a crossing-watch step; allocated with either
      real(dp), allocatable :: node_columns(:, :), velocity_columns(:, :), start_columns(:, :)
      !> chords passing through each other are looked for after each step
      logical :: watches_crossings = .false.
      type(crossing_detector) :: crossings
      !> the elements with neither end stowed, (n_element): those that take
      !> part in contact and the crossing watch (mark_out_of_canister)
      logical, allocatable :: element_out(:)
   end type net_data

contains

   !> each element end's share of the element's air force: half, none at a
   !> stowed end (the canister shields it); kept per slot of the run order so
   !> that the element pass needs no load through the node index for it
   pure subroutine share_air(model)
      !> the model
      class(net_data), intent(inout) :: model
      integer :: s, e

      associate (runs => model%runs)
         if (.not. allocated(runs%air_share)) allocate(runs%air_share(2, model%n_element))
         do s = 1, model%n_element
            e = runs%element(s)
            runs%air_share(1, s) = 0.5_dp*model%support(minval(model%element_node(:, e)))
            runs%air_share(2, s) = 0.5_dp*model%support(maxval(model%element_node(:, e)))
         end do
      end associate
   end subroutine share_air

   !> element_out: the elements with neither end stowed
   pure subroutine mark_out_of_canister(model)
      !> the model
      class(net_data), intent(inout) :: model
      integer :: e

      ! in place: a step that releases nodes must not allocate (a function's
      ! array result is a heap temporary)
      if (.not. allocated(model%element_out)) allocate(model%element_out(model%n_element))
      do e = 1, model%n_element
         model%element_out(e) = model%hold_group(model%element_node(1, e)) /= hold_stowed &
            & .and. model%hold_group(model%element_node(2, e)) /= hold_stowed
      end do
   end subroutine mark_out_of_canister

   !> Euclidean length of a 3-vector [same unit]; much cheaper than the
   !> intrinsic norm2 in gfortran, and lengths here are far from under/overflow
   pure real(dp) function length_of(vector)
      real(dp), intent(in) :: vector(3)

      length_of = sqrt(vector(1)**2 + vector(2)**2 + vector(3)**2)
   end function length_of

   !> node i's position in the state y of n nodes (positions (n, 3) first) [m]
   pure function node_position(n, y, i) result(position)
      integer, intent(in) :: n, i
      real(dp), intent(in) :: y(:)
      real(dp) :: position(3)

      position = [y(i), y(n + i), y(2*n + i)]
   end function node_position

   !> node i's velocity in the state y of n nodes (velocities (n, 3) after
   !> the positions) [m/s]
   pure function node_velocity(n, y, i) result(velocity)
      integer, intent(in) :: n, i
      real(dp), intent(in) :: y(:)
      real(dp) :: velocity(3)

      velocity = [y(3*n + i), y(4*n + i), y(5*n + i)]
   end function node_velocity

   !> a state's (n, 3) block (its positions or velocities) as (3, n)
   !> columns, the layout of the mesh, the file and the contact code
   pure subroutine to_columns(n, block, columns)
      integer, intent(in) :: n
      real(dp), intent(in) :: block(n, 3)
      real(dp), intent(out) :: columns(3, n)

      columns = transpose(block)
   end subroutine to_columns

   !> set node i's velocity in the state y of n nodes [m/s]
   pure subroutine set_node_velocity(n, y, i, velocity)
      integer, intent(in) :: n, i
      real(dp), intent(inout) :: y(:)
      real(dp), intent(in) :: velocity(3)

      y(3*n + i) = velocity(1)
      y(4*n + i) = velocity(2)
      y(5*n + i) = velocity(3)
   end subroutine set_node_velocity
end module pynet_net_data
