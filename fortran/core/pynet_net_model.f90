!> The lumped-parameter net (paper §3, SPEC §2) as an ODE system.
!>
!> State layout, length 6 n + 3: positions (3, n) [m], velocities (3, n) [m/s],
!> then three quadratures that close the energy budget: the energy dissipated
!> by damping [J], the work done by air on the system [J], and the work done
!> by the orbit frame's time-varying tidal field [J] (zero off orbit).
!>
!> Which force terms exist is decided once, when the model is built; the hot
!> loops carry no branch on the scene.
module pynet_net_model
   use pynet_kinds, only : dp
   use pynet_threads, only : max_threads
   use pynet_error, only : error_type, fatal_error
   use pynet_ode, only : ode_system
   use pynet_mesh, only : mesh_type, validate_mesh, hold_free, hold_stowed
   use pynet_scene, only : scene_type, trigger_type, validate_scene, validate_triggers, &
      & scene_vacuum, scene_ground, scene_orbit, unit_vector
   use pynet_text, only : int_text
   use pynet_tether_jacobian, only : tether_jacobian
   use pynet_contact_law, only : contact_parameters
   use pynet_contact, only : contact_model
   use pynet_crossings, only : crossing_detector
   implicit none
   private
   public :: net_model, build_net_model, energy_type
   public :: crossflow_skin_friction, crossflow_normal

   real(dp), parameter :: pi = acos(-1.0_dp)
   !> elements (and nodes) per block in the vectorised loops; also the unit
   !> of the power partial sums, so results do not depend on the thread count
   integer, parameter :: block_size = 64
   !> smallest net (elements) whose right-hand side runs in an OpenMP team:
   !> below it, starting the team costs more than the second thread gains
   integer, parameter :: parallel_min_elements = 2048
   !> skin-friction coefficient of the cross-flow principle (paper eq. 4) [-]
   real(dp), parameter :: crossflow_skin_friction = 0.022_dp
   !> cross-flow drag coefficient of a cylinder (paper eq. 4) [-]
   real(dp), parameter :: crossflow_normal = 1.1_dp

   !> energies of one state [J]
   type :: energy_type
      !> kinetic, relative to the frame
      real(dp) :: kinetic = 0.0_dp
      !> elastic, stored in taut elements
      real(dp) :: elastic = 0.0_dp
      !> gravitational potential (ground: -m g.r; orbit: the tidal potential of the frame)
      real(dp) :: gravity = 0.0_dp
      !> dissipated by damping since t = 0
      real(dp) :: damping = 0.0_dp
      !> work done by air on the system since t = 0
      real(dp) :: air = 0.0_dp
      !> kinetic energy given to nodes released by triggers since t = 0 (the launch's input)
      real(dp) :: input = 0.0_dp
      !> work done by the time dependence of the orbit frame's tidal field since t = 0
      real(dp) :: frame = 0.0_dp
   end type energy_type

   !> the net, its point masses and its scene
   type, extends(ode_system) :: net_model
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
      !> 0 free, k held until trigger k, -1 held for the whole run, -2 stowed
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
      !> node -> incident element ends, built once (CSR, ascending element order):
      !> node i's ends are node_end(node_end_start(i):node_end_start(i + 1) - 1),
      !> each the column 2 (e - 1) + k of end_force for end k of element e.
      !> Each node sums its own ends' forces (a gather): no two threads write
      !> the same node, and the order of the sum is fixed (no atomics, deterministic).
      integer, allocatable :: node_end_start(:), node_end(:)
      !> share of an element's air force that each end receives, (2, n_element):
      !> 1/2, or 0 at a stowed end, which the canister shields [-]
      real(dp), allocatable :: air_share(:, :)
      !> index of each node in drag_node, 0 for a node without bluff drag
      integer, allocatable :: drag_slot(:)
      !> compute the energy quadratures' powers (off only to measure their cost)
      logical :: quadratures = .true.
      !> right-hand-side workspace, allocated at build (a step allocates nothing):
      !> the tension and air force on each end of each element [N], (3, 2 n_element)
      !> (columns 2 e - 1 and 2 e); power partial sums per block [W]
      real(dp), allocatable :: end_force(:, :)
      real(dp), allocatable :: block_damping_power(:), block_air_power(:), block_frame_power(:)
      real(dp), allocatable :: drag_power(:)
      !> the tethers' Jacobian at the last linearisation (linearly implicit methods)
      type(tether_jacobian) :: jacobian
      !> self-contact between elements (off unless enable_contact was called)
      logical :: has_contact = .false.
      type(contact_model) :: contact
      !> contact forces on the nodes [N], (3, n_node); only with contact
      real(dp), allocatable :: contact_force(:, :)
      !> chords passing through each other are looked for after each step
      logical :: watches_crossings = .false.
      type(crossing_detector) :: crossings
   contains
      procedure :: rhs => net_rhs
      procedure :: linearise => net_linearise
      procedure :: solve_linearised => net_solve_linearised
      procedure :: n_state
      procedure :: initial_state
      procedure :: tensions
      procedure :: energies
      procedure :: trigger_value
      procedure :: fire_trigger
      procedure :: release_pulled
      procedure :: stable_step
      procedure :: derivative_noise => net_derivative_noise
      procedure :: error_layout => net_error_layout
      procedure :: reference_orbit
      procedure :: enable_contact
      procedure :: watch_crossings
      procedure :: count_crossings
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
      real(dp), allocatable :: linear_density(:), element_mass(:)
      integer :: e, i, k, n, m

      call validate_mesh(mesh, error); if (allocated(error)) return
      call validate_scene(scene, error); if (allocated(error)) return
      n = size(mesh%position, 2)
      m = size(mesh%element_node, 2)
      call validate_triggers(triggers, n, error); if (allocated(error)) return
      do i = 1, n
         if (mesh%hold_group(i) > size(triggers)) then
            call fatal_error(error, "mesh: node_hold_group of node "//int_text(i - 1)//" is "// &
               & int_text(mesh%hold_group(i))//", but only "//int_text(size(triggers))// &
               & " triggers are defined in &launch")
            return
         end if
      end do

      model%n_node = n
      model%n_element = m
      model%element_node = mesh%element_node
      model%rest_length = mesh%rest_length
      model%inverse_rest_length = 1.0_dp/mesh%rest_length
      model%area = 0.25_dp*pi*mesh%diameter**2
      linear_density = mesh%density*model%area
      model%damping_coefficient = 2.0_dp*mesh%damping_ratio*sqrt(linear_density*mesh%modulus*model%area)
      model%stress_coefficients = mesh%stress_coefficients

      element_mass = linear_density*mesh%rest_length
      model%node_mass = mesh%point_mass
      do e = 1, m
         do k = 1, 2
            model%node_mass(mesh%element_node(k, e)) = model%node_mass(mesh%element_node(k, e)) &
               & + 0.5_dp*element_mass(e)
         end do
      end do
      do i = 1, n
         if (.not. model%node_mass(i) > 0.0_dp) then
            call fatal_error(error, "mesh: node "//int_text(i - 1)//" has no mass: it joins no element "// &
               & "and node_point_mass is 0")
            return
         end if
      end do
      model%hold_group = mesh%hold_group
      model%release_velocity = mesh%release_velocity
      ! stowed nodes are free: the canister only supports them against body forces
      model%inverse_mass_free = merge(1.0_dp/model%node_mass, 0.0_dp, &
         & mesh%hold_group == hold_free .or. mesh%hold_group == hold_stowed)
      model%n_stowed = count(mesh%hold_group == hold_stowed)
      model%support = merge(0.0_dp, 1.0_dp, mesh%hold_group == hold_stowed)

      model%scene = scene%kind
      model%gravity = 0.0_dp
      model%wind = 0.0_dp
      model%has_air = scene%kind == scene_ground .and. scene%air_density > 0.0_dp
      if (scene%kind == scene_ground) model%gravity = scene%gravity
      if (model%has_air) then
         model%wind = scene%wind
         model%air_factor = 0.5_dp*scene%air_density*mesh%diameter*mesh%rest_length
         model%drag_node = pack([(i, i = 1, n)], mesh%drag_area > 0.0_dp)
         model%drag_factor = 0.5_dp*scene%air_density*mesh%drag_area(model%drag_node)
      else
         allocate(model%air_factor(0), model%drag_node(0), model%drag_factor(0))
      end if
      model%mu = scene%mu
      model%orbit_radius = scene%orbit_radius
      model%mean_motion = sqrt(scene%mu/scene%orbit_radius**3)

      call build_adjacency(model)
      allocate(model%drag_slot(n))
      model%drag_slot = 0
      do k = 1, size(model%drag_node)
         model%drag_slot(model%drag_node(k)) = k
      end do
      call share_air(model)
      allocate(model%end_force(3, 2*m), &
         & model%block_damping_power((m + block_size - 1)/block_size), &
         & model%block_air_power((m + block_size - 1)/block_size), &
         & model%block_frame_power((n + block_size - 1)/block_size), &
         & model%drag_power(size(model%drag_node)))
      model%end_force = 0.0_dp
      model%block_damping_power = 0.0_dp
      model%block_air_power = 0.0_dp
      model%block_frame_power = 0.0_dp
      model%drag_power = 0.0_dp

      model%stiffness_per_mass = node_stiffness_per_mass(model)
      model%longest_rest_length = 0.0_dp
      if (m > 0) model%longest_rest_length = maxval(mesh%rest_length)

      model%trigger = triggers
      allocate(model%trigger_origin(3, size(triggers)))
      do k = 1, size(triggers)
         model%trigger(k)%axis = unit_vector(triggers(k)%axis)
         model%trigger_origin(:, k) = mesh%position(:, triggers(k)%node)
      end do
   end subroutine build_net_model

   !> the node -> element-end adjacency (CSR), each node's ends in ascending
   !> element order: a node adds its forces in the order the former serial
   !> scatter did, so the sum does not depend on the thread count
   pure subroutine build_adjacency(model)
      type(net_model), intent(inout) :: model
      integer, allocatable :: fill(:)
      integer :: e, k, i

      allocate(model%node_end_start(model%n_node + 1), fill(model%n_node))
      fill = 0
      do e = 1, model%n_element
         do k = 1, 2
            i = model%element_node(k, e)
            fill(i) = fill(i) + 1
         end do
      end do
      model%node_end_start(1) = 1
      do i = 1, model%n_node
         model%node_end_start(i + 1) = model%node_end_start(i) + fill(i)
      end do
      allocate(model%node_end(2*model%n_element))
      fill = model%node_end_start(1:model%n_node)
      do e = 1, model%n_element
         do k = 1, 2
            i = model%element_node(k, e)
            model%node_end(fill(i)) = 2*(e - 1) + k
            fill(i) = fill(i) + 1
         end do
      end do
   end subroutine build_adjacency

   !> each element end's share of the element's air force: half, none at a
   !> stowed end (the canister shields it); kept per element so that the
   !> element pass needs no load through the node index for it
   pure subroutine share_air(model)
      type(net_model), intent(inout) :: model
      integer :: e, k

      if (.not. allocated(model%air_share)) allocate(model%air_share(2, model%n_element))
      do e = 1, model%n_element
         do k = 1, 2
            model%air_share(k, e) = 0.5_dp*model%support(model%element_node(k, e))
         end do
      end do
   end subroutine share_air

   !> length of the state vector
   pure integer function n_state(self)
      class(net_model), intent(in) :: self

      n_state = 6*self%n_node + 3
   end function n_state

   !> state vector from initial positions and velocities; quadratures start at 0
   pure subroutine initial_state(self, position, velocity, y)
      class(net_model), intent(in) :: self
      !> node positions [m] and velocities [m/s], (3, n_node)
      real(dp), intent(in) :: position(:, :), velocity(:, :)
      !> the state
      real(dp), intent(out) :: y(:)
      integer :: n

      n = self%n_node
      y(1:3*n) = reshape(position, [3*n])
      y(3*n + 1:6*n) = reshape(velocity, [3*n])
      y(6*n + 1:) = 0.0_dp
   end subroutine initial_state

   !> dy/dt of the whole system
   subroutine net_rhs(self, t, y, dydt)
      class(net_model), intent(inout) :: self
      real(dp), intent(in) :: t
      real(dp), contiguous, intent(in) :: y(:)
      real(dp), contiguous, intent(out) :: dydt(:)
      integer :: n

      n = self%n_node
      call net_derivative(self, t, n, y(1:3*n), y(3*n + 1:6*n), dydt(1:3*n), dydt(3*n + 1:6*n), &
         & dydt(6*n + 1), dydt(6*n + 2), dydt(6*n + 3))
   end subroutine net_rhs

   !> forces on every node, then accelerations; held nodes get zero.
   !>
   !> Two passes in one OpenMP team, each conflict-free: the element pass
   !> (tension and air together) writes the force on each end of each element,
   !> then the node pass gathers each node's body force, its element ends'
   !> forces (in the CSR's fixed order) and its bluff drag. Powers are summed
   !> per block of 64 inside the passes and the block sums in order after
   !> them, so the result is the same to the bit for every thread count.
   subroutine net_derivative(self, t, n, position, velocity, dposition, acceleration, &
         & damping_power, air_power, frame_power)
      type(net_model), intent(inout) :: self
      real(dp), intent(in) :: t
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n)
      real(dp), intent(out) :: dposition(3, n), acceleration(3, n)
      !> power dissipated by damping, of air on the system, of the frame's field [W]
      real(dp), intent(out) :: damping_power, air_power, frame_power
      real(dp) :: reference(3), velocity_ref(3)
      integer :: b, k

      reference = 0.0_dp
      velocity_ref = 0.0_dp
      if (self%scene == scene_orbit) call self%reference_orbit(t, reference, velocity_ref)
      ! a small net runs the passes without entering OpenMP at all: even an
      ! inactive (if-false) region costs a team set-up and futex calls, which
      ! on a 50-element tether was a fifth of the step
      if (self%n_element >= parallel_min_elements) then
         !$omp parallel default(shared) num_threads(max_threads())
         call both_passes(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
         !$omp end parallel
      else
         call both_passes(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
      end if

      damping_power = 0.0_dp
      air_power = 0.0_dp
      frame_power = 0.0_dp
      if (self%has_contact) call add_contact(self, n, position, velocity, acceleration, damping_power)
      if (.not. self%quadratures) return
      do b = 1, size(self%block_damping_power)
         damping_power = damping_power + self%block_damping_power(b)
      end do
      if (self%has_air) then
         do b = 1, size(self%block_air_power)
            air_power = air_power + self%block_air_power(b)
         end do
         do k = 1, size(self%drag_power)
            air_power = air_power + self%drag_power(k)
         end do
      end if
      if (self%scene == scene_orbit) then
         do b = 1, size(self%block_frame_power)
            frame_power = frame_power + self%block_frame_power(b)
         end do
      end if
   end subroutine net_derivative

   !> contact forces on the nodes, divided by their masses into the
   !> accelerations (held nodes get none); the contact's damping and friction
   !> power join the damping quadrature (both are dissipation, SPEC §8)
   subroutine add_contact(self, n, position, velocity, acceleration, dissipated_power)
      type(net_model), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n)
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
      class(net_model), intent(inout) :: self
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
      class(net_model), intent(inout) :: self

      call self%crossings%setup(self%element_node)
      call self%crossings%set_active(out_of_canister(self))
      self%watches_crossings = .true.
   end subroutine watch_crossings

   !> pairs of chords that passed through each other over a step from
   !> y_start to y_end (positions moving linearly)
   function count_crossings(self, y_start, y_end) result(crossings)
      class(net_model), intent(inout) :: self
      !> states at the step's start and end
      real(dp), intent(in) :: y_start(:), y_end(:)
      integer :: crossings

      crossings = self%crossings%count_step(self%n_node, y_start, y_end)
   end function count_crossings

   !> elements with neither end stowed
   pure function out_of_canister(self) result(out)
      type(net_model), intent(in) :: self
      logical :: out(self%n_element)

      out = self%hold_group(self%element_node(1, :)) /= hold_stowed &
         & .and. self%hold_group(self%element_node(2, :)) /= hold_stowed
   end function out_of_canister

   !> the element pass, then the node pass; inside a parallel region or not
   !> (orphaned worksharing: outside one, a single thread does all blocks)
   subroutine both_passes(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
      type(net_model), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n), reference(3), velocity_ref(3)
      real(dp), intent(out) :: dposition(3, n), acceleration(3, n)

      call element_forces(self, n, position, velocity)
      ! every element force is stored before any node gathers it
      !$omp barrier
      call gather_forces(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
   end subroutine both_passes

   !> the node pass: per block of nodes, the body forces (gravity on every
   !> node's whole mass, the sum of half element weights, eq. 1); then each
   !> node adds its element ends' tension and air forces and its bluff drag, and
   !> divides by its mass. In orbit also the power of the tidal field's time
   !> dependence: at fixed rho, dU/dt = m (-(g(r) - g(R)).V - mu (V.rho)/R^3)
   !> (first orders cancel). Called inside a parallel region (orphaned loop).
   subroutine gather_forces(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
      type(net_model), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n)
      !> the orbit's reference point and its velocity [m, m/s]
      real(dp), intent(in) :: reference(3), velocity_ref(3)
      real(dp), intent(out) :: dposition(3, n), acceleration(3, n)
      real(dp) :: body(3, block_size), tidal(3, block_size), f(3), relative(3), r3, s
      integer :: b, first, last, count, i, k, p, slot

      r3 = self%orbit_radius**3
      !$omp do schedule(static)
      do b = 1, (n + block_size - 1)/block_size
         first = (b - 1)*block_size + 1
         last = min(first + block_size - 1, n)
         count = last - first + 1
         select case (self%scene)
         case (scene_ground)
            do k = 1, count
               i = first + k - 1
               body(:, k) = (self%node_mass(i)*self%support(i))*self%gravity
            end do
         case (scene_orbit)
            do k = 1, count
               i = first + k - 1
               tidal(:, k) = tidal_acceleration(self%mu, reference, position(:, i))
               body(:, k) = (self%node_mass(i)*self%support(i))*tidal(:, k)
            end do
            if (self%quadratures) then
               s = 0.0_dp
               do k = 1, count
                  i = first + k - 1
                  s = s - self%node_mass(i)*(dot_product(tidal(:, k), velocity_ref) &
                     & + self%mu*dot_product(velocity_ref, position(:, i))/r3)
               end do
               self%block_frame_power(b) = s
            end if
         case default
            body(:, 1:count) = 0.0_dp
         end select
         do k = 1, count
            i = first + k - 1
            dposition(:, i) = velocity(:, i)
            f = body(:, k)
            do p = self%node_end_start(i), self%node_end_start(i + 1) - 1
               f = f + self%end_force(:, self%node_end(p))
            end do
            if (self%has_air) then
               slot = self%drag_slot(i)
               if (slot > 0) then
                  ! bluff-body drag 1/2 rho Cd A |w - v| (w - v) on a point mass that has one
                  relative = self%wind - velocity(:, i)
                  relative = (self%drag_factor(slot)*self%support(i))*length_of(relative)*relative
                  self%drag_power(slot) = dot_product(relative, velocity(:, i))
                  f = f + relative
               end if
            end if
            acceleration(:, i) = f*self%inverse_mass_free(i)
         end do
      end do
      !$omp end do nowait
   end subroutine gather_forces

   !> -mu r/|r|^3 + mu R/|R|^3 for r = R + rho, without the cancellation of the
   !> textbook difference (Battin's f(q)): a = -mu/|r|^3 (rho - f(q) R)
   pure function tidal_acceleration(mu, reference, relative) result(acceleration)
      real(dp), intent(in) :: mu, reference(3), relative(3)
      real(dp) :: acceleration(3)
      real(dp) :: q, f, ratio, r_norm

      q = dot_product(relative, 2.0_dp*reference + relative)/dot_product(reference, reference)
      ! |r|/|R| = sqrt(1 + q); sqrt is far cheaper than a real power
      ratio = sqrt(1.0_dp + q)
      f = q*(3.0_dp + q*(3.0_dp + q))/(1.0_dp + (1.0_dp + q)*ratio)
      r_norm = ratio*sqrt(dot_product(reference, reference))
      acceleration = -mu/(r_norm*r_norm*r_norm)*(relative - f*reference)
   end function tidal_acceleration

   !> tidal potential per unit mass of the non-rotating frame riding the
   !> reference point: U = mu (1/R - 1/|r|) + g(R).rho, so that -grad U =
   !> g(r) - g(R) [m^2/s^2]. Both parts are first order in rho and cancel; the
   !> form below keeps only second-order terms: with q = rho.(2R + rho)/R^2,
   !> s = sqrt(1 + q), p = rho^2/R^2: U = (mu/R) (p/2 - q^2 (s + 2) / (2 s (1 + s)^2))
   pure function tidal_potential(mu, reference, relative) result(potential)
      real(dp), intent(in) :: mu, reference(3), relative(3)
      real(dp) :: potential
      real(dp) :: radius2, q, p, s

      radius2 = dot_product(reference, reference)
      q = dot_product(relative, 2.0_dp*reference + relative)/radius2
      p = dot_product(relative, relative)/radius2
      s = sqrt(1.0_dp + q)
      potential = mu/sqrt(radius2)*(0.5_dp*p - q*q*(s + 2.0_dp)/(2.0_dp*s*(1.0_dp + s)**2))
   end function tidal_potential

   !> position and velocity of the reference point on its circular orbit [m, m/s];
   !> non-rotating frame, x radial at t = 0, y along-track, z orbit normal
   pure subroutine reference_orbit(self, t, position, velocity)
      class(net_model), intent(in) :: self
      real(dp), intent(in) :: t
      real(dp), intent(out) :: position(3), velocity(3)
      real(dp) :: angle

      angle = self%mean_motion*t
      position = self%orbit_radius*[cos(angle), sin(angle), 0.0_dp]
      velocity = self%orbit_radius*self%mean_motion*[-sin(angle), cos(angle), 0.0_dp]
   end subroutine reference_orbit

   !> tension of one element (eq. 2), clamped at >= 0, and its elastic part [N]
   elemental subroutine element_tension(length, length_rate, rest_length, inverse_rest_length, &
         & area, damping_coefficient, c1, c2, c3, c4, tension, elastic_tension)
      !> current length [m] and its rate [m/s]
      real(dp), intent(in) :: length, length_rate
      !> rest length [m], its inverse [1/m], area [m^2], damping coefficient [N s/m]
      real(dp), intent(in) :: rest_length, inverse_rest_length, area, damping_coefficient
      !> stress polynomial [Pa]
      real(dp), intent(in) :: c1, c2, c3, c4
      !> total tension and its elastic part A sigma(eps) [N]; both 0 when slack
      real(dp), intent(out) :: tension, elastic_tension
      real(dp) :: strain
      logical :: taut

      taut = length > rest_length
      strain = (length - rest_length)*inverse_rest_length
      elastic_tension = merge(area*strain*(c1 + strain*(c2 + strain*(c3 + strain*c4))), 0.0_dp, taut)
      ! a tether never pushes: clamp also when damping would make T negative
      tension = merge(max(0.0_dp, elastic_tension + damping_coefficient*length_rate), 0.0_dp, taut)
   end subroutine element_tension

   !> the element pass: per block of elements, gather the ends' relative
   !> positions and velocities into short structure-of-arrays buffers, evaluate
   !> the tension law (and, with air, the cross-flow force) on the whole block
   !> in loops the compiler vectorises, then store the force on each end.
   !> One gather serves both laws: the air force needs the same axis and the
   !> mean velocity, and its power needs the end velocities, which the
   !> buffers give back as mean -/+ half the difference (no second load).
   !> Called inside a parallel region (orphaned loop).
   subroutine element_forces(self, n, position, velocity)
      type(net_model), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n)
      real(dp), dimension(block_size) :: dx, dy, dz, du, dv, dw, mx, my, mz, tx, ty, tz, fx, fy, fz
      real(dp) :: damping_power, air_power
      integer :: b, first, last, count, k, e, i, j, c1, c2

      !$omp do schedule(static)
      do b = 1, (self%n_element + block_size - 1)/block_size
         first = (b - 1)*block_size + 1
         last = min(first + block_size - 1, self%n_element)
         count = last - first + 1
         do k = 1, count
            e = first + k - 1
            i = self%element_node(1, e)
            j = self%element_node(2, e)
            dx(k) = position(1, j) - position(1, i)
            dy(k) = position(2, j) - position(2, i)
            dz(k) = position(3, j) - position(3, i)
            du(k) = velocity(1, j) - velocity(1, i)
            dv(k) = velocity(2, j) - velocity(2, i)
            dw(k) = velocity(3, j) - velocity(3, i)
         end do
         if (self%has_air) then
            do k = 1, count
               e = first + k - 1
               i = self%element_node(1, e)
               j = self%element_node(2, e)
               mx(k) = 0.5_dp*(velocity(1, i) + velocity(1, j))
               my(k) = 0.5_dp*(velocity(2, i) + velocity(2, j))
               mz(k) = 0.5_dp*(velocity(3, i) + velocity(3, j))
            end do
         end if
         ! the block's powers go through locals: self is intent(in) in the block laws
         call tension_block(self, first, count, dx, dy, dz, du, dv, dw, tx, ty, tz, damping_power)
         self%block_damping_power(b) = damping_power
         if (self%has_air) then
            call air_block(self, first, count, dx, dy, dz, du, dv, dw, mx, my, mz, fx, fy, fz, air_power)
            self%block_air_power(b) = air_power
            do k = 1, count
               e = first + k - 1
               c1 = 2*e - 1
               c2 = 2*e
               self%end_force(1, c1) = tx(k) + self%air_share(1, e)*fx(k)
               self%end_force(2, c1) = ty(k) + self%air_share(1, e)*fy(k)
               self%end_force(3, c1) = tz(k) + self%air_share(1, e)*fz(k)
               self%end_force(1, c2) = self%air_share(2, e)*fx(k) - tx(k)
               self%end_force(2, c2) = self%air_share(2, e)*fy(k) - ty(k)
               self%end_force(3, c2) = self%air_share(2, e)*fz(k) - tz(k)
            end do
         else
            do k = 1, count
               e = first + k - 1
               c1 = 2*e - 1
               c2 = 2*e
               self%end_force(1, c1) = tx(k)
               self%end_force(2, c1) = ty(k)
               self%end_force(3, c1) = tz(k)
               self%end_force(1, c2) = -tx(k)
               self%end_force(2, c2) = -ty(k)
               self%end_force(3, c2) = -tz(k)
            end do
         end if
      end do
      !$omp end do nowait
   end subroutine element_forces

   !> the tension law (eq. 2) on one block: the tension force on each
   !> element's first end (the second gets its opposite) [N] and the block's
   !> power dissipated by damping [W]
   subroutine tension_block(self, first, count, dx, dy, dz, du, dv, dw, tx, ty, tz, damping_power)
      type(net_model), intent(in) :: self
      !> first element of the block and the block's size
      integer, intent(in) :: first, count
      !> second end minus first: position [m] and velocity [m/s]
      real(dp), intent(in) :: dx(count), dy(count), dz(count), du(count), dv(count), dw(count)
      real(dp), intent(out) :: tx(count), ty(count), tz(count)
      !> 0 when the quadratures are off
      real(dp), intent(out) :: damping_power
      real(dp), dimension(block_size) :: tension, elastic, rate, power
      real(dp) :: length, inverse_length, strain, scale
      integer :: e, k

      do k = 1, count
         e = first + k - 1
         length = sqrt(dx(k)**2 + dy(k)**2 + dz(k)**2)
         inverse_length = 1.0_dp/merge(length, tiny(1.0_dp), length > tiny(1.0_dp))
         rate(k) = (du(k)*dx(k) + dv(k)*dy(k) + dw(k)*dz(k))*inverse_length
         strain = (length - self%rest_length(e))*self%inverse_rest_length(e)
         elastic(k) = self%area(e)*strain*(self%stress_coefficients(1, e) + strain &
            & *(self%stress_coefficients(2, e) + strain*(self%stress_coefficients(3, e) &
            & + strain*self%stress_coefficients(4, e))))
         ! a tether never pushes: clamp also when damping would make T negative
         tension(k) = elastic(k) + self%damping_coefficient(e)*rate(k)
         tension(k) = merge(tension(k), 0.0_dp, tension(k) > 0.0_dp .and. strain > 0.0_dp)
         elastic(k) = merge(elastic(k), 0.0_dp, strain > 0.0_dp)
         scale = tension(k)*inverse_length
         tx(k) = scale*dx(k)
         ty(k) = scale*dy(k)
         tz(k) = scale*dz(k)
      end do
      if (self%quadratures) then
         ! power of the force actually applied minus its elastic part (SPEC §2)
         do k = 1, count
            power(k) = (tension(k) - elastic(k))*rate(k)
         end do
         damping_power = sum(power(1:count))
      else
         damping_power = 0.0_dp
      end if
   end subroutine tension_block

   !> the cross-flow air force (eqs. 4-5) of each element of one block [N], in
   !> the form F = 1/2 rho d l0 (0.022 |v_r| v_r + 1.1 |v_n| v_n), v_r = wind
   !> minus the element's mean velocity and v_n its part normal to the element;
   !> it equals CD along v_r plus CL across it with a in [0, 90 deg]. Each end
   !> receives its air_share of it (the element pass applies the shares). A
   !> zero-length element has no axis: it is taken as fully cross-flow
   !> (a = 90 deg). Also the block's power of the applied shares [W].
   subroutine air_block(self, first, count, dx, dy, dz, du, dv, dw, mx, my, mz, fx, fy, fz, air_power)
      type(net_model), intent(in) :: self
      integer, intent(in) :: first, count
      !> second end minus first: position [m] and velocity [m/s]
      real(dp), intent(in) :: dx(count), dy(count), dz(count), du(count), dv(count), dw(count)
      !> mean velocity of the two ends [m/s]
      real(dp), intent(in) :: mx(count), my(count), mz(count)
      real(dp), intent(out) :: fx(count), fy(count), fz(count)
      !> 0 when the quadratures are off
      real(dp), intent(out) :: air_power
      real(dp), dimension(block_size) :: power
      real(dp) :: rx, ry, rz, nx, ny, nz, length2, along, speed, normal_speed, q
      integer :: e, k

      do k = 1, count
         e = first + k - 1
         rx = self%wind(1) - mx(k)
         ry = self%wind(2) - my(k)
         rz = self%wind(3) - mz(k)
         length2 = dx(k)**2 + dy(k)**2 + dz(k)**2
         ! zero length: no axis, so no axial part (fully cross-flow)
         along = merge((rx*dx(k) + ry*dy(k) + rz*dz(k))/merge(length2, 1.0_dp, length2 > 0.0_dp), &
            & 0.0_dp, length2 > 0.0_dp)
         nx = rx - along*dx(k)
         ny = ry - along*dy(k)
         nz = rz - along*dz(k)
         speed = sqrt(rx**2 + ry**2 + rz**2)
         normal_speed = sqrt(nx**2 + ny**2 + nz**2)
         q = self%air_factor(e)
         fx(k) = q*(crossflow_skin_friction*speed*rx + crossflow_normal*normal_speed*nx)
         fy(k) = q*(crossflow_skin_friction*speed*ry + crossflow_normal*normal_speed*ny)
         fz(k) = q*(crossflow_skin_friction*speed*rz + crossflow_normal*normal_speed*nz)
      end do
      if (self%quadratures) then
         ! power of the shares applied: end velocities v_i = m - dv/2, v_j = m + dv/2
         do k = 1, count
            e = first + k - 1
            power(k) = self%air_share(1, e)*(fx(k)*(mx(k) - 0.5_dp*du(k)) + fy(k)*(my(k) - 0.5_dp*dv(k)) &
               & + fz(k)*(mz(k) - 0.5_dp*dw(k))) &
               & + self%air_share(2, e)*(fx(k)*(mx(k) + 0.5_dp*du(k)) + fy(k)*(my(k) + 0.5_dp*dv(k)) &
               & + fz(k)*(mz(k) + 0.5_dp*dw(k)))
         end do
         air_power = sum(power(1:count))
      else
         air_power = 0.0_dp
      end if
   end subroutine air_block

   !> tension of every element at state y [N]
   pure subroutine tensions(self, y, tension)
      class(net_model), intent(in) :: self
      real(dp), intent(in) :: y(:)
      real(dp), intent(out) :: tension(:)
      real(dp) :: axis(3), length, length_rate, elastic
      integer :: e, i, j, n

      n = self%n_node
      do e = 1, self%n_element
         i = self%element_node(1, e)
         j = self%element_node(2, e)
         axis = y(3*j - 2:3*j) - y(3*i - 2:3*i)
         length = length_of(axis)
         length_rate = dot_product(y(3*n + 3*j - 2:3*n + 3*j) - y(3*n + 3*i - 2:3*n + 3*i), axis) &
            & /max(length, tiny(1.0_dp))
         call element_tension(length, length_rate, self%rest_length(e), self%inverse_rest_length(e), &
            & self%area(e), self%damping_coefficient(e), self%stress_coefficients(1, e), &
            & self%stress_coefficients(2, e), self%stress_coefficients(3, e), &
            & self%stress_coefficients(4, e), tension(e), elastic)
      end do
   end subroutine tensions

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

   !> kinetic, elastic and gravitational energy of state y at time t, and the
   !> two quadratures (damping, air) carried in the state [J]
   pure function energies(self, t, y) result(energy)
      class(net_model), intent(in) :: self
      real(dp), intent(in) :: t
      real(dp), intent(in) :: y(:)
      type(energy_type) :: energy
      real(dp) :: r(3), v(3), axis(3), strain, reference(3), velocity_ref(3)
      integer :: i, e, n, a, b
      real(dp) :: c(4)

      n = self%n_node
      call self%reference_orbit(t, reference, velocity_ref)
      do i = 1, n
         r = y(3*i - 2:3*i)
         v = y(3*n + 3*i - 2:3*n + 3*i)
         select case (self%scene)
         case (scene_orbit)
            energy%kinetic = energy%kinetic + 0.5_dp*self%node_mass(i)*dot_product(v, v)
            energy%gravity = energy%gravity + self%node_mass(i)*tidal_potential(self%mu, reference, r)
         case (scene_ground)
            energy%kinetic = energy%kinetic + 0.5_dp*self%node_mass(i)*dot_product(v, v)
            energy%gravity = energy%gravity - self%node_mass(i)*dot_product(self%gravity, r)
         case default
            energy%kinetic = energy%kinetic + 0.5_dp*self%node_mass(i)*dot_product(v, v)
         end select
      end do
      do e = 1, self%n_element
         a = self%element_node(1, e)
         b = self%element_node(2, e)
         axis = y(3*b - 2:3*b) - y(3*a - 2:3*a)
         strain = (length_of(axis) - self%rest_length(e))*self%inverse_rest_length(e)
         if (strain > 0.0_dp) then
            c = self%stress_coefficients(:, e)
            energy%elastic = energy%elastic + self%rest_length(e)*self%area(e)*strain**2 &
               & *(c(1)/2 + strain*(c(2)/3 + strain*(c(3)/4 + strain*c(4)/5)))
         end if
      end do
      if (self%has_contact) energy%elastic = energy%elastic + &
         & self%contact%potential(reshape(y(1:3*n), [3, n]))
      energy%damping = y(6*n + 1)
      energy%air = y(6*n + 2)
      energy%input = self%released_energy
      energy%frame = y(6*n + 3)
   end function energies

   !> event function of trigger k: distance travelled along the axis minus the
   !> firing distance [m]; it crosses zero upwards when the trigger fires
   pure function trigger_value(self, k, y) result(value)
      class(net_model), intent(in) :: self
      integer, intent(in) :: k
      real(dp), intent(in) :: y(:)
      real(dp) :: value
      integer :: i

      i = self%trigger(k)%node
      value = dot_product(self%trigger(k)%axis, y(3*i - 2:3*i) - self%trigger_origin(:, k)) &
         & - self%trigger(k)%distance
   end function trigger_value

   !> release the nodes held by trigger k: their velocity is set (not added);
   !> the kinetic energy this gives (held nodes are at rest) is booked as input
   pure subroutine fire_trigger(self, k, y)
      class(net_model), intent(inout) :: self
      integer, intent(in) :: k
      real(dp), intent(inout) :: y(:)
      real(dp) :: v(3)
      integer :: i, n

      n = self%n_node
      do i = 1, n
         if (self%hold_group(i) == k) then
            self%hold_group(i) = hold_free
            self%inverse_mass_free(i) = 1.0_dp/self%node_mass(i)
            v = self%release_velocity(:, i)
            self%released_energy = self%released_energy + 0.5_dp*self%node_mass(i)*dot_product(v, v)
            y(3*n + 3*i - 2:3*n + 3*i) = v
         end if
      end do
   end subroutine fire_trigger
   !> Euclidean length of a 3-vector [same unit]; much cheaper than the
   !> intrinsic norm2 in gfortran, and lengths here are far from under/overflow
   pure real(dp) function length_of(vector)
      real(dp), intent(in) :: vector(3)

      length_of = sqrt(vector(1)**2 + vector(2)**2 + vector(3)**2)
   end function length_of
   !> end the canister's support of every stowed node that a taut element now
   !> pulls; the number released. Stowed nodes are free from t = 0, but the
   !> canister cancels their body force (gravity) until they are pulled, so the
   !> net leaves the canister only when pulled. Called between steps: a release
   !> is a latch (a node once out stays out), applied at the end of the step
   !> in which its element went taut; the error is one step of gravity.
   function release_pulled(self, y) result(released)
      class(net_model), intent(inout) :: self
      real(dp), intent(in) :: y(:)
      integer :: released
      integer :: e, k, node(2)
      real(dp) :: axis(3)

      released = 0
      if (self%n_stowed == 0) return
      do e = 1, self%n_element
         node = self%element_node(:, e)
         if (self%hold_group(node(1)) /= hold_stowed .and. self%hold_group(node(2)) /= hold_stowed) cycle
         axis = y(3*node(2) - 2:3*node(2)) - y(3*node(1) - 2:3*node(1))
         if (length_of(axis) <= self%rest_length(e)) cycle
         do k = 1, 2
            if (self%hold_group(node(k)) == hold_stowed) then
               self%hold_group(node(k)) = hold_free
               self%support(node(k)) = 1.0_dp
               released = released + 1
            end if
         end do
      end do
      self%n_stowed = self%n_stowed - released
      if (released > 0) call share_air(self)
      if (released > 0 .and. self%has_contact) call self%contact%set_active(out_of_canister(self))
      if (released > 0 .and. self%watches_crossings) call self%crossings%set_active(out_of_canister(self))
   end function release_pulled
   !> a step that keeps velocity Verlet (its damping evaluated at the predicted
   !> velocity v + h a, pynet_verlet) stable on the axial springs [s]:
   !> h = safety 2 / (sqrt(w^2 + g^2) + g). That is the exact limit of the
   !> scheme on x'' = -w^2 x - g x' (spectral radius of its (x, v, a) map = 1);
   !> the textbook 2 / (sqrt(w^2 + g^2/4) + g/2) is that of a different damping
   !> treatment and is 21 % too long at g/w = 0.4, a net's value with zeta 0.1. With the
   !> Gershgorin bounds w^2 <= max_i sum_j 2 k_ij / m_i on the stiffness
   !> (k the tangent stiffness A sigma'(e)/l0, its largest over strains 0 to
   !> 5 %) and g <= max_i sum_j 2 c_ij / m_i on the damping. Nodes held for
   !> the whole run do not count. Returns 0 when nothing is stiff (no elements).
   pure real(dp) function stable_step(self, safety) result(h)
      class(net_model), intent(in) :: self
      !> safety factor in (0, 1)
      real(dp), intent(in) :: safety
      real(dp), allocatable :: damping(:), stiffness(:)
      real(dp) :: omega, gamma
      integer :: e, s, node

      allocate(damping(self%n_node))
      damping = 0.0_dp
      do e = 1, self%n_element
         do s = 1, 2
            node = self%element_node(s, e)
            damping(node) = damping(node) + 2.0_dp*self%damping_coefficient(e)
         end do
      end do
      where (self%hold_group == -1) damping = 0.0_dp
      stiffness = node_stiffness_per_mass(self)
      ! contact: a node in up to two contacts at full weight (an end, or
      ! where two chords cross it); more at once is left to the safety factor
      if (self%has_contact) then
         where (self%hold_group /= -1)
            stiffness = stiffness + 2.0_dp*self%contact%law%stiffness/self%node_mass
            damping = damping + 2.0_dp*self%contact%law%damping
         end where
      end if
      omega = sqrt(max(0.0_dp, maxval(stiffness)))
      gamma = max(0.0_dp, maxval(damping/self%node_mass))
      h = 0.0_dp
      if (omega + gamma > 0.0_dp) h = safety*2.0_dp/(sqrt(omega**2 + gamma**2) + gamma)
   end function stable_step

   !> sum_j 2 k_ij / m_i for each node (k the tangent stiffness A sigma'(e)/l0,
   !> its largest over strains 0 to 5 %), 0 for nodes held for the whole run
   pure function node_stiffness_per_mass(self) result(stiffness)
      class(net_model), intent(in) :: self
      real(dp), allocatable :: stiffness(:)
      real(dp) :: tangent, strain, c(4), k
      integer :: e, s, node

      allocate(stiffness(self%n_node))
      stiffness = 0.0_dp
      do e = 1, self%n_element
         c = self%stress_coefficients(:, e)
         tangent = c(1)
         do s = 1, 5
            strain = 0.01_dp*s
            tangent = max(tangent, c(1) + strain*(2*c(2) + strain*(3*c(3) + strain*4*c(4))))
         end do
         k = self%area(e)*tangent*self%inverse_rest_length(e)
         do s = 1, 2
            node = self%element_node(s, e)
            stiffness(node) = stiffness(node) + 2.0_dp*k
         end do
      end do
      where (self%hold_group == -1) stiffness = 0.0_dp
      stiffness = stiffness/self%node_mass
   end function node_stiffness_per_mass

   !> round-off bound of the accelerations: a stage state's positions are
   !> rounded to eps |x| / 2, so an element's length, and its tension k dl,
   !> carry that much noise from stage to stage: eps (|x_i| + l_max) sum_j k_ij / m_i
   !> on node i (half the Gershgorin sum; measured on a hanging tether with
   !> half-ulp position changes: 0.6 to 1.2 times this). A straight tether at rest length under gravity switches its
   !> tension law on and off with such strains; an order-8 estimate amplifies
   !> the noise enough that DOP853 at rtol 1e-12 shrank its step to 1e-8 s
   !> (it falls as 1/E) to resolve it. Positions and quadratures: 0.
   subroutine net_derivative_noise(self, y, noise)
      class(net_model), intent(inout) :: self
      !> state
      real(dp), contiguous, intent(in) :: y(:)
      !> the bound, of the state's length
      real(dp), contiguous, intent(out) :: noise(:)
      integer :: i, n
      real(dp) :: level

      n = self%n_node
      noise = 0.0_dp
      do i = 1, n
         level = 0.5_dp*epsilon(1.0_dp)*(maxval(abs(y(3*i - 2:3*i))) + self%longest_rest_length) &
            & *self%stiffness_per_mass(i)
         noise(3*n + 3*i - 2:3*n + 3*i) = level
      end do
   end subroutine net_derivative_noise

   !> the stiff part J of df/dy for linearly implicit methods: the tethers'
   !> tangent stiffness and damping at (t, y) (pynet_tether_jacobian), for
   !> the shift g = gamma h. Gravity, air and the frame's field are left to
   !> the explicit part; the quadratures' rows of J are zero.
   subroutine net_linearise(self, t, y, shift)
      class(net_model), intent(inout) :: self
      real(dp), intent(in) :: t
      real(dp), contiguous, intent(in) :: y(:)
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
      real(dp), contiguous, intent(in) :: r(:)
      real(dp), contiguous, intent(out) :: k(:)
      real(dp), intent(in) :: tolerance
      integer, intent(out) :: iterations
      logical, intent(out) :: converged
      integer :: n

      n = self%n_node
      call self%jacobian%solve_velocity_form(self%element_node, n, r(1:3*n), r(3*n + 1:6*n), k(1:3*n), &
         & k(3*n + 1:6*n), tolerance, max(100, min(3*n, 5000)), iterations, converged)
      k(6*n + 1:) = r(6*n + 1:)
   end subroutine net_solve_linearised
end module pynet_net_model
