!> Unit tests of contact in a run (pynet_simulation with the net model):
!> two straight tethers thrown across each other at 20 m/s in vacuum.
!> With contact they bounce as the clamped spring-dashpot predicts (the
!> restitution of its analytic solution), never come closer than half the
!> thickness, cross nowhere, keep linear momentum and close the energy
!> budget; without damping they keep their energy. Verlet's error on an
!> impact falls with its step. Without contact the detector counts the one
!> crossing. A tether carrying two 1.5 kg bullets thrown onto a held one
!> with 48 times the energy the spring alone can store (and forces of
!> 1e6 N at the turn, 2000 times the spring's bound) does not pass: the
!> barrier turns it where the law's energy says, and it bounces back.
program test_contact_dynamics
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_mesh, only : mesh_type
   use pynet_scene, only : scene_type, trigger_type, scene_vacuum
   use pynet_net_model, only : net_model, build_net_model, energy_type
   use pynet_net_data, only : node_position, node_velocity
   use pynet_integrator, only : controller_type
   use pynet_simulation, only : simulation_type
   use pynet_contact_law, only : contact_parameters, pair_contact, barrier_gap
   use pynet_check, only : check, check_close, check_range, finish
   implicit none

   real(dp), parameter :: pi = acos(-1.0_dp)
   real(dp), parameter :: thickness = 5.0e-4_dp, stiffness = 4.0e6_dp, speed = 20.0_dp
   real(dp), parameter :: diameter = 5.0e-4_dp, density = 1440.0_dp
   real(dp), parameter :: tether_mass = density*0.25_dp*pi*diameter**2
   real(dp), parameter :: t_end = 5.0e-4_dp

   !> what one bounce gave
   type :: bounce_result
      !> the restitution's error against the analytic [-]
      real(dp) :: restitution_error = huge(1.0_dp)
      !> |kinetic + elastic + dissipated - initial kinetic| / initial kinetic [-]
      real(dp) :: budget_error = huge(1.0_dp)
      !> |kinetic - initial kinetic| / initial kinetic [-]
      real(dp) :: kinetic_error = huge(1.0_dp)
      !> smallest distance of the chords [m]
      real(dp) :: closest = 0.0_dp
      !> largest error of the total momentum [kg m/s]
      real(dp) :: momentum_error = huge(1.0_dp)
      integer :: crossings = -1
   end type bounce_result

   type(bounce_result) :: damped, elastic, coarse, fine

   damped = bounce("dopri5", 0.3_dp, 0.5_dp)
   call check_range(damped%restitution_error, 0.0_dp, 1.0e-6_dp, "dopri5, zeta = 0.3: restitution, against the analytic")
   call check_range(damped%closest, 0.5_dp*thickness, huge(1.0_dp), "dopri5, zeta = 0.3: never closer than t_c / 2")
   call check(damped%crossings == 0, "dopri5, zeta = 0.3: no crossing")
   call check_range(damped%momentum_error, 0.0_dp, 1.0e-12_dp*tether_mass*speed, "dopri5, zeta = 0.3: momentum kept")
   call check_range(damped%budget_error, 0.0_dp, 1.0e-6_dp, &
      & "dopri5, zeta = 0.3: budget closes (kinetic + elastic + dissipated)")
   elastic = bounce("dopri5", 0.0_dp, 0.5_dp)
   call check_range(elastic%restitution_error, 0.0_dp, 1.0e-6_dp, "dopri5, elastic: restitution 1")
   call check_range(elastic%kinetic_error, 0.0_dp, 1.0e-6_dp, "dopri5, elastic: kinetic energy kept")
   call check(elastic%crossings == 0, "dopri5, elastic: no crossing")

   ! Verlet: the contact switches on between steps, an O(h) error per impact
   ! (the force has a kink at the onset); at safety 0.5 of the stable step a
   ! contact lasts ~4 steps and the restitution is off by ~4 % (measured
   ! 0.422 against 0.451). Its error falls with the step:
   coarse = bounce("verlet", 0.3_dp, 0.5_dp)
   fine = bounce("verlet", 0.3_dp, 0.5_dp/8)
   call check_range(coarse%restitution_error/fine%restitution_error, 4.0_dp, huge(1.0_dp), &
      & "verlet, zeta = 0.3: restitution error falls at least 4x when the step falls 8x")
   call check_range(fine%restitution_error, 0.0_dp, 1.0e-2_dp, "verlet, zeta = 0.3: restitution within 0.01 at 1/8 step")
   call check(coarse%crossings == 0 .and. fine%crossings == 0, "verlet: no crossing")
   call check_range(coarse%closest, 0.5_dp*thickness, huge(1.0_dp), "verlet: never closer than t_c / 2")
   call check_range(fine%momentum_error, 0.0_dp, 1.0e-12_dp*tether_mass*speed, "verlet: momentum kept")
   coarse = bounce("verlet", 0.0_dp, 0.5_dp)
   fine = bounce("verlet", 0.0_dp, 0.5_dp/8)
   call check_range(coarse%kinetic_error/fine%kinetic_error, 4.0_dp, huge(1.0_dp), &
      & "verlet, elastic: energy error falls at least 4x when the step falls 8x")
   call check_crossing_without_contact()
   call check_pull_through("dopri5", 1.0e-3_dp, 1.0e-6_dp)
   ! Verlet: the steps the barrier shortens (h omega <= 1/2, a quarter of
   ! the gap per step: pynet_contact's barrier_step) resolve the turn to
   ! about 1 % and keep the energy to a few 1e-3 (measured 1.2e-2 and
   ! 2.1e-3): second order, but a varying step is not symplectic
   call check_pull_through("verlet", 2.0e-2_dp, 5.0e-3_dp)
   call finish()

contains

   !> node k's height z in a state of the four-node scenes below [m]
   pure real(dp) function height(y, k)
      real(dp), intent(in) :: y(:)
      integer, intent(in) :: k
      real(dp) :: position(3)

      position = node_position(4, y, k)
      height = position(3)
   end function height

   !> node k's vertical velocity in a state of the four-node scenes [m/s]
   pure real(dp) function sink(y, k)
      real(dp), intent(in) :: y(:)
      integer, intent(in) :: k
      real(dp) :: velocity(3)

      velocity = node_velocity(4, y, k)
      sink = velocity(3)
   end function sink

   !> tether A along x at z = 0, tether B along y 2 mm above, both 1 m
   !> single elements at rest length; B moves down at `speed`
   subroutine throw(model, y0)
      type(net_model), intent(out) :: model
      real(dp), allocatable, intent(out) :: y0(:)
      type(mesh_type) :: mesh
      type(scene_type) :: scene
      type(trigger_type) :: triggers(0)
      type(error_type), allocatable :: error

      mesh%position = reshape([-0.5_dp, 0.0_dp, 0.0_dp, 0.5_dp, 0.0_dp, 0.0_dp, &
         & 0.0_dp, -0.5_dp, 2.0e-3_dp, 0.0_dp, 0.5_dp, 2.0e-3_dp], [3, 4])
      mesh%velocity = reshape([0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, &
         & 0.0_dp, 0.0_dp, -speed, 0.0_dp, 0.0_dp, -speed], [3, 4])
      mesh%release_velocity = 0.0_dp*mesh%velocity
      mesh%point_mass = [0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp]
      mesh%drag_area = mesh%point_mass
      mesh%hold_group = [0, 0, 0, 0]
      mesh%element_node = reshape([1, 2, 3, 4], [2, 2])
      mesh%rest_length = [1.0_dp, 1.0_dp]
      mesh%diameter = [diameter, diameter]
      mesh%density = [density, density]
      mesh%modulus = [2.0e11_dp, 2.0e11_dp]
      mesh%stress_coefficients = reshape([2.0e11_dp, 0.0_dp, 0.0_dp, 0.0_dp, 2.0e11_dp, 0.0_dp, 0.0_dp, 0.0_dp], &
         & [4, 2])
      mesh%damping_ratio = [0.0_dp, 0.0_dp]
      scene%kind = scene_vacuum
      call build_net_model(mesh, scene, triggers, model, error)
      call check(.not. allocated(error), "the two tethers build")
      allocate(y0(model%n_state()))
      call model%initial_state(mesh%position, mesh%velocity, y0)
   end subroutine throw

   !> the rebound speed over the approach speed of the spring-dashpot
   !> m x'' = -k x - c x' from x = 0, x' = v, ended where its force k x + c x'
   !> first falls to zero (the clamp: it never pulls)
   real(dp) function analytic_restitution(mass, damping)
      real(dp), intent(in) :: mass, damping
      real(dp) :: omega, zeta, omega_d, t_release, decay

      omega = sqrt(stiffness/mass)
      zeta = damping/(2*sqrt(stiffness*mass))
      if (zeta == 0.0_dp) then
         analytic_restitution = 1.0_dp
         return
      end if
      omega_d = omega*sqrt(1 - zeta**2)
      decay = zeta*omega
      ! k x + c x' = 0 with x = (v/wd) e^-at sin(wd t): tan(wd t) = -c wd / (k - c a)
      t_release = atan2(-damping*omega_d, stiffness - damping*decay)
      if (t_release < 0.0_dp) t_release = t_release + pi
      t_release = t_release/omega_d
      analytic_restitution = -exp(-decay*t_release)*(cos(omega_d*t_release) &
         & - decay/omega_d*sin(omega_d*t_release))
   end function analytic_restitution

   !> throw B through A with contact of damping ratio zeta (of the reduced
   !> mass) and measure the bounce, sampling the gap every microsecond
   function bounce(method, zeta, safety) result(measured)
      character(len=*), intent(in) :: method
      real(dp), intent(in) :: zeta, safety
      type(bounce_result) :: measured
      type(net_model) :: model
      type(simulation_type) :: run
      type(controller_type) :: controller
      type(contact_parameters) :: law
      type(error_type), allocatable :: error
      type(energy_type) :: start, now
      real(dp), allocatable :: y0(:), y(:)
      real(dp) :: reduced_mass, t, momentum(3)
      integer :: k

      call throw(model, y0)
      ! each tether moves as a rigid bar (forces at mid-chord, half to each end)
      reduced_mass = 0.5_dp*tether_mass
      law%thickness = thickness
      law%stiffness = stiffness
      law%damping = 2*zeta*sqrt(stiffness*reduced_mass)
      controller%rtol = 1.0e-9_dp
      controller%atol = 1.0e-12_dp
      controller%safety = safety
      call model%enable_contact(law, skin=2.0e-3_dp)
      call model%watch_crossings()
      start = model%energies(0.0_dp, y0)
      call run%start(model, controller, method, y0, t_end, error)
      if (allocated(error)) then
         call check(.false., method//": the run starts: "//error%message)
         return
      end if
      allocate(y(size(y0)))
      measured%closest = huge(1.0_dp)
      do k = 1, 500
         t = k*(t_end/500)
         call run%advance_to(t, y, error)
         if (allocated(error)) then
            call check(.false., method//": the run goes on: "//error%message)
            return
         end if
         measured%closest = min(measured%closest, height(y, 3) - height(y, 1))
      end do
      measured%restitution_error = abs((sink(y, 3) - sink(y, 1))/speed - analytic_restitution(reduced_mass, law%damping))
      now = run%model%energies(t, y)
      measured%budget_error = abs(now%kinetic + now%elastic + now%damping - start%kinetic)/start%kinetic
      measured%kinetic_error = abs(now%kinetic - start%kinetic)/start%kinetic
      momentum = 0.0_dp
      do k = 1, 4
         momentum = momentum + run%model%node_mass(k)*node_velocity(4, y, k)
      end do
      measured%momentum_error = norm2(momentum - [0.0_dp, 0.0_dp, -tether_mass*speed])
      measured%crossings = run%crossings
   end function bounce

   subroutine check_crossing_without_contact()
      type(net_model) :: model
      type(simulation_type) :: run
      type(controller_type) :: controller
      type(error_type), allocatable :: error
      real(dp), allocatable :: y0(:), y(:)

      call throw(model, y0)
      call model%watch_crossings()
      controller%rtol = 1.0e-6_dp
      call run%start(model, controller, "dopri5", y0, t_end, error)
      allocate(y(size(y0)))
      call run%advance_to(t_end, y, error)
      call check(.not. allocated(error), "without contact: the run completes")
      call check(height(y, 3) < height(y, 1), "without contact: B ends below A")
      call check(run%crossings == 1, "without contact: the detector counts the one crossing")
   end subroutine check_crossing_without_contact

   !> tether A along x held at both ends; tether B along y, 0.6 mm above,
   !> each end a 1.5 kg bullet, thrown down at 2 m/s, default contact law
   !> (t_c = 0.5 mm, k = 1e6 N/m, no damping). The energy equation of the
   !> law gives where B turns: k (t_c - d)^2 / 2 + k d_b^2 (1 - x)^3 / x
   !> = M v^2 / 2 (x = d / d_b, M = B's mass); B then leaves at +v (A is
   !> immovable, the contact elastic and at mid-chord: no rotation).
   subroutine check_pull_through(method, turn_tolerance, rebound_tolerance)
      character(len=*), intent(in) :: method
      !> relative tolerance of the turning distance and of the rebound speed
      real(dp), intent(in) :: turn_tolerance, rebound_tolerance
      real(dp), parameter :: approach = 2.0_dp, bullet = 1.5_dp, t_pull = 1.0e-3_dp
      integer, parameter :: samples = 10000
      type(mesh_type) :: mesh
      type(scene_type) :: scene
      type(trigger_type) :: triggers(0)
      type(net_model) :: model
      type(simulation_type) :: run
      type(controller_type) :: controller
      type(contact_parameters) :: law
      type(error_type), allocatable :: error
      real(dp), allocatable :: y0(:), y(:)
      real(dp) :: closest, mass, kinetic, low, high, turn, ends(3, 4), f(3, 4), energy, powers(2)
      logical :: on
      integer :: k

      mesh%position = reshape([-0.5_dp, 0.0_dp, 0.0_dp, 0.5_dp, 0.0_dp, 0.0_dp, &
         & 0.0_dp, -0.5_dp, 6.0e-4_dp, 0.0_dp, 0.5_dp, 6.0e-4_dp], [3, 4])
      mesh%velocity = reshape([0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, &
         & 0.0_dp, 0.0_dp, -approach, 0.0_dp, 0.0_dp, -approach], [3, 4])
      mesh%release_velocity = 0.0_dp*mesh%velocity
      mesh%point_mass = [0.0_dp, 0.0_dp, bullet, bullet]
      mesh%drag_area = [0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp]
      mesh%hold_group = [-1, -1, 0, 0]
      mesh%element_node = reshape([1, 2, 3, 4], [2, 2])
      mesh%rest_length = [1.0_dp, 1.0_dp]
      mesh%diameter = [diameter, diameter]
      mesh%density = [density, density]
      mesh%modulus = [2.0e11_dp, 2.0e11_dp]
      mesh%stress_coefficients = reshape([2.0e11_dp, 0.0_dp, 0.0_dp, 0.0_dp, 2.0e11_dp, 0.0_dp, 0.0_dp, 0.0_dp], &
         & [4, 2])
      mesh%damping_ratio = [0.0_dp, 0.0_dp]
      scene%kind = scene_vacuum
      call build_net_model(mesh, scene, triggers, model, error)
      call check(.not. allocated(error), method//", pull-through: the tethers build")
      if (allocated(error)) return
      allocate(y0(model%n_state()), y(model%n_state()))
      call model%initial_state(mesh%position, mesh%velocity, y0)
      law%thickness = thickness
      law%stiffness = 1.0e6_dp
      call model%enable_contact(law, skin=2.0e-3_dp)
      call model%watch_crossings()
      mass = model%node_mass(3) + model%node_mass(4)
      kinetic = 0.5_dp*mass*approach**2
      call check_range(kinetic/(0.5_dp*law%stiffness*thickness**2), 40.0_dp, huge(1.0_dp), &
         & method//", pull-through: B carries > 40 times what the spring alone can store")
      ! where B turns: the law's energy equation, solved by bisection on d in (0, d_b)
      low = 0.0_dp
      high = barrier_gap(law)
      do k = 1, 200
         turn = 0.5_dp*(low + high)
         if (spring_and_barrier(turn) > kinetic) then
            low = turn
         else
            high = turn
         end if
      end do
      controller%rtol = 1.0e-10_dp
      controller%atol = 1.0e-13_dp
      controller%safety = 0.5_dp
      call run%start(model, controller, method, y0, t_pull, error)
      if (allocated(error)) then
         call check(.false., method//", pull-through: the run starts: "//error%message)
         return
      end if
      closest = huge(1.0_dp)
      do k = 1, samples
         call run%advance_to(k*(t_pull/samples), y, error)
         if (allocated(error)) then
            call check(.false., method//", pull-through: the run goes on: "//error%message)
            return
         end if
         closest = min(closest, height(y, 3) - height(y, 1))
      end do
      call check_range(closest, 0.0_dp, huge(1.0_dp), method//", pull-through: B never reaches A's axis")
      call check_close(closest, turn, turn_tolerance*turn, method//", pull-through: B turns where the law's energy says")
      ends = mesh%position
      ends(3, 3:4) = turn
      call pair_contact(law, ends, 0.0_dp*ends, f, energy, powers(1), powers(2), on)
      call check_range(-sum(f(3, 1:2)), 2.0e3_dp*law%stiffness*thickness, huge(1.0_dp), &
         & method//", pull-through: the force at the turn is > 2000 times the spring's bound k t_c")
      call check_close(sink(y, 3)/approach, 1.0_dp, rebound_tolerance, method//", pull-through: B leaves at +v")
      call check(height(y, 3) - height(y, 1) > thickness, method//", pull-through: B has left the contact")
      print '(a, i0, a, i0)', method//", pull-through: crossings prevented ", run%crossings, ", steps ", &
         & run%integrator%stats%n_accepted
   end subroutine check_pull_through

   !> the law's potential at distance d of two chords [J] (its two parts,
   !> as the law states them; not the code's)
   pure real(dp) function spring_and_barrier(d) result(energy)
      real(dp), intent(in) :: d
      real(dp) :: gap, ratio

      gap = 0.5_dp*thickness
      ratio = d/gap
      energy = 0.5_dp*1.0e6_dp*(thickness - d)**2
      if (ratio < 1.0_dp) energy = energy + 1.0e6_dp*gap**2*(1.0_dp - ratio)**3/ratio
   end function spring_and_barrier
end program test_contact_dynamics
