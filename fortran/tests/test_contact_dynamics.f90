!> Unit tests of contact in a run (pynet_simulation with the net model):
!> two straight tethers thrown across each other at 20 m/s in vacuum.
!> With contact they bounce as the clamped spring-dashpot predicts (the
!> restitution of its analytic solution), never come closer than half the
!> thickness, cross nowhere, keep linear momentum and close the energy
!> budget; without damping they keep their energy. Verlet's error on an
!> impact falls with its step. Without contact the detector counts the one
!> crossing.
program test_contact_dynamics
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_mesh, only : mesh_type
   use pynet_scene, only : scene_type, trigger_type, scene_vacuum
   use pynet_net_model, only : net_model, build_net_model, energy_type
   use pynet_integrator, only : controller_type
   use pynet_simulation, only : simulation_type
   use pynet_contact_law, only : contact_parameters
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
   call finish()

contains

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
         measured%closest = min(measured%closest, y(9) - y(3))
      end do
      measured%restitution_error = abs((y(12 + 9) - y(12 + 3))/speed - analytic_restitution(reduced_mass, law%damping))
      now = run%model%energies(t, y)
      measured%budget_error = abs(now%kinetic + now%elastic + now%damping - start%kinetic)/start%kinetic
      measured%kinetic_error = abs(now%kinetic - start%kinetic)/start%kinetic
      momentum = 0.0_dp
      do k = 1, 4
         momentum = momentum + run%model%node_mass(k)*y(12 + 3*k - 2:12 + 3*k)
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
      call check(y(9) < y(3), "without contact: B ends below A")
      call check(run%crossings == 1, "without contact: the detector counts the one crossing")
   end subroutine check_crossing_without_contact
end program test_contact_dynamics
