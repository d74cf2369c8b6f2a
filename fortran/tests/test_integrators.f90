!> Unit tests of the integrators on systems with exact solutions: the order
!> of convergence of each method at fixed steps, the stability functions of
!> DOPRI5 and ROS2, adaptive error control on x' = -x, a stiff linear
!> problem (Prothero-Robinson), the leapfrog stability limit of Verlet, and
!> the adaptive methods' shared pieces: the scaled error norm against a hand
!> computation, the default error layout, and the rule that no non-finite
!> trial is accepted.
module test_integrator_systems
   use pynet_kinds, only : dp
   use pynet_ode, only : ode_system
   use, intrinsic :: ieee_arithmetic, only : ieee_value, ieee_quiet_nan
   implicit none
   private
   public :: oscillator_system, linear_system, blow_up_system

   !> x'' = -x in three dimensions plus the quadrature q' = x_1^2, laid out
   !> as the net's state: positions, velocities, quadrature
   type, extends(ode_system) :: oscillator_system
   contains
      procedure :: rhs => oscillator_rhs
   end type oscillator_system

   !> y' = lambda (y - g(t)) + g'(t) with g = cos (Prothero-Robinson; g = 0 and
   !> y' = lambda y when `forced` is false); J = lambda is its stiff part
   type, extends(ode_system) :: linear_system
      real(dp) :: lambda = -1.0_dp
      logical :: forced = .false.
      !> the shift g = gamma h of the last linearisation [s]
      real(dp) :: shift = 0.0_dp
   contains
      procedure :: rhs => linear_rhs
      procedure :: linearise => linear_linearise
      procedure :: solve_linearised => linear_solve
   end type linear_system

   !> y' = y until t = 1/2, NaN after: a divergence that no step avoids
   type, extends(ode_system) :: blow_up_system
   contains
      procedure :: rhs => blow_up_rhs
   end type blow_up_system

contains

   subroutine blow_up_rhs(self, t, y, dydt)
      class(blow_up_system), intent(inout) :: self
      real(dp), intent(in) :: t
      real(dp), contiguous, intent(in) :: y(:)
      real(dp), contiguous, intent(out) :: dydt(:)

      dydt = y
      if (t > 0.5_dp) dydt = ieee_value(1.0_dp, ieee_quiet_nan)
   end subroutine blow_up_rhs

   subroutine oscillator_rhs(self, t, y, dydt)
      class(oscillator_system), intent(inout) :: self
      real(dp), intent(in) :: t
      real(dp), contiguous, intent(in) :: y(:)
      real(dp), contiguous, intent(out) :: dydt(:)

      dydt(1:3) = y(4:6)
      dydt(4:6) = -y(1:3)
      dydt(7) = y(1)**2
   end subroutine oscillator_rhs

   subroutine linear_rhs(self, t, y, dydt)
      class(linear_system), intent(inout) :: self
      real(dp), intent(in) :: t
      real(dp), contiguous, intent(in) :: y(:)
      real(dp), contiguous, intent(out) :: dydt(:)

      if (self%forced) then
         dydt = self%lambda*(y - cos(t)) - sin(t)
      else
         dydt = self%lambda*y
      end if
   end subroutine linear_rhs

   subroutine linear_linearise(self, t, y, shift)
      class(linear_system), intent(inout) :: self
      real(dp), intent(in) :: t
      real(dp), contiguous, intent(in) :: y(:)
      real(dp), intent(in) :: shift

      self%shift = shift
   end subroutine linear_linearise

   subroutine linear_solve(self, r, k, tolerance, iterations, converged)
      class(linear_system), intent(inout) :: self
      real(dp), contiguous, intent(in) :: r(:)
      real(dp), contiguous, intent(out) :: k(:)
      real(dp), intent(in) :: tolerance
      integer, intent(out) :: iterations
      logical, intent(out) :: converged

      k = r/(1.0_dp - self%shift*self%lambda)
      iterations = 1
      converged = .true.
   end subroutine linear_solve
end module test_integrator_systems

program test_integrators
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_ode, only : ode_system
   use pynet_integrator, only : integrator_type, controller_type
   use pynet_adaptive, only : adaptive_type, whole_sum
   use pynet_dopri5, only : dopri5_type
   use pynet_dop853, only : dop853_type
   use pynet_rosenbrock, only : rosenbrock_type, ros2_gamma
   use pynet_verlet, only : verlet_type
   use pynet_check, only : check, check_close, check_range, finish
   use test_integrator_systems, only : oscillator_system, linear_system, blow_up_system
   use, intrinsic :: ieee_arithmetic, only : ieee_value, ieee_quiet_nan, ieee_positive_inf
   implicit none

   character(len=*), parameter :: methods(4) = [character(len=10) :: "dopri5", "dop853", "rosenbrock", "verlet"]
   !> the order each method is built for, and the two fixed steps that measure it
   !> (large enough that rounding stays far below the error at the smaller one)
   real(dp), parameter :: orders(4) = [5.0_dp, 8.0_dp, 2.0_dp, 2.0_dp]
   real(dp), parameter :: coarse_steps(4) = [0.1_dp, 0.4_dp, 0.02_dp, 0.02_dp]
   integer :: m

   do m = 1, size(methods)
      call check_order(trim(methods(m)), orders(m), coarse_steps(m))
   end do
   call check_dopri5_dense_output()
   call check_stability_functions()
   call check_adaptive_decay("dopri5")
   call check_adaptive_decay("dop853")
   call check_adaptive_decay("rosenbrock")
   call check_stiff_problem()
   call check_leapfrog_limit()
   call check_error_norm()
   call check_default_error_layout()
   call check_divergence_rejected("dopri5")
   call check_divergence_rejected("dop853")
   call check_divergence_rejected("rosenbrock")
   call finish()

contains

   !> a new integrator of the named method
   subroutine make(method, integrator)
      character(len=*), intent(in) :: method
      class(integrator_type), allocatable, intent(out) :: integrator

      select case (method)
      case ("dopri5"); allocate(dopri5_type :: integrator)
      case ("dop853"); allocate(dop853_type :: integrator)
      case ("rosenbrock"); allocate(rosenbrock_type :: integrator)
      case ("verlet"); allocate(verlet_type :: integrator)
      end select
   end subroutine make

   !> knobs that make an adaptive method take steps of exactly h: a tolerance
   !> no error reaches, and h as the first and the largest step
   pure function fixed_step_controller(h) result(controller)
      real(dp), intent(in) :: h
      type(controller_type) :: controller

      controller%rtol = 0.5_dp
      controller%atol = 1.0e3_dp
      controller%h_init = h
      controller%h_max = h
   end function fixed_step_controller

   !> integrate from t = 0 to t_end; y holds the start and then the end state
   subroutine integrate(integrator, system, controller, y, n_error, t_end)
      class(integrator_type), intent(inout) :: integrator
      class(ode_system), intent(inout) :: system
      type(controller_type), intent(in) :: controller
      real(dp), intent(inout) :: y(:)
      integer, intent(in) :: n_error
      real(dp), intent(in) :: t_end
      type(error_type), allocatable :: error

      call integrator%init(controller, 0.0_dp, y, n_error, 1.0e-12_dp)
      integrator%t_stop = t_end
      do while (integrator%t < t_end)
         call integrator%step(system, error)
         if (allocated(error)) then
            call check(.false., integrator%name()//" stepped without error: "//error%message)
            exit
         end if
      end do
      y = integrator%y
   end subroutine integrate

   !> the oscillator's exact state at t from x(0) = (1, 0, 0.5), v(0) = (0, 1, 0)
   pure function oscillator_exact(t) result(y)
      real(dp), intent(in) :: t
      real(dp) :: y(7)

      y(1:3) = [cos(t), sin(t), 0.5_dp*cos(t)]
      y(4:6) = [-sin(t), cos(t), -0.5_dp*sin(t)]
      y(7) = t/2 + sin(2*t)/4
   end function oscillator_exact

   !> largest error at t_end over the state after fixed steps of h
   real(dp) function oscillator_error(method, h, t_end)
      character(len=*), intent(in) :: method
      real(dp), intent(in) :: h, t_end
      class(integrator_type), allocatable :: integrator
      type(oscillator_system) :: system
      real(dp) :: y(7)

      call make(method, integrator)
      y = oscillator_exact(0.0_dp)
      call integrate(integrator, system, fixed_step_controller(h), y, 6, t_end)
      oscillator_error = maxval(abs(y - oscillator_exact(t_end)))
   end function oscillator_error

   !> halving the step divides the error by 2^order
   subroutine check_order(method, order, h)
      character(len=*), intent(in) :: method
      real(dp), intent(in) :: order, h
      real(dp), parameter :: t_end = 2.0_dp
      real(dp) :: coarse, fine

      coarse = oscillator_error(method, h, t_end)
      fine = oscillator_error(method, h/2, t_end)
      ! above the order is allowed: before the asymptotic range the ratio can be larger
      call check_range(log(coarse/fine)/log(2.0_dp), order - 0.3_dp, order + 1.0_dp, &
         & method//": order of convergence at fixed steps")
   end subroutine check_order

   !> DOPRI5's continuous extension is of order 4: its error at mid-step falls
   !> as h^5 locally, and the global error it carries is of order 5
   subroutine check_dopri5_dense_output()
      real(dp) :: coarse, fine

      coarse = midpoint_error(0.1_dp)
      fine = midpoint_error(0.05_dp)
      call check_range(log(coarse/fine)/log(2.0_dp), 3.7_dp, 5.6_dp, "dopri5: order of dense output at mid-step")
   end subroutine check_dopri5_dense_output

   real(dp) function midpoint_error(h)
      real(dp), intent(in) :: h
      type(dopri5_type) :: integrator
      type(oscillator_system) :: system
      type(error_type), allocatable :: error
      real(dp) :: y(7), t_mid

      y = oscillator_exact(0.0_dp)
      call integrator%init(fixed_step_controller(h), 0.0_dp, y, 6, 1.0e-12_dp)
      integrator%t_stop = 2.0_dp
      midpoint_error = 0.0_dp
      do while (integrator%t < integrator%t_stop)
         call integrator%step(system, error)
         if (allocated(error)) exit
         t_mid = 0.5_dp*(integrator%t_old + integrator%t)
         call integrator%dense(t_mid, y)
         midpoint_error = max(midpoint_error, maxval(abs(y - oscillator_exact(t_mid))))
      end do
   end function midpoint_error

   !> one step of y' = lambda y multiplies y by the method's stability
   !> function R(h lambda): DOPRI5's 5th-order polynomial with its z^6/600
   !> term (Hairer & Wanner IV.2), and ROS2's rational L-stable one
   subroutine check_stability_functions()
      real(dp), parameter :: z_values(3) = [-0.5_dp, -2.0_dp, -3.0_dp]
      real(dp) :: z, expected, g
      integer :: i
      character(len=40) :: label

      do i = 1, size(z_values)
         z = z_values(i)
         write(label, "('z = ', f5.2)") z
         expected = 1 + z + z**2/2 + z**3/6 + z**4/24 + z**5/120 + z**6/600
         call check_close(one_step_ratio("dopri5", z), expected, 1.0e-14_dp, &
            & "dopri5: one step of y' = lambda y is R(z), "//trim(label))
         g = ros2_gamma
         expected = (1 + (1 - 2*g)*z + (g**2 - 2*g + 0.5_dp)*z**2)/(1 - g*z)**2
         call check_close(one_step_ratio("rosenbrock", z), expected, 1.0e-14_dp, &
            & "rosenbrock: one step of y' = lambda y is R(z), "//trim(label))
      end do
      ! L-stability: R -> 0 as z -> -infinity (an unresolved stiff mode is damped out)
      call check_range(abs(one_step_ratio("rosenbrock", -1.0e8_dp)), 0.0_dp, 1.0e-7_dp, &
         & "rosenbrock: |R(-1e8)| (L-stable)")
   end subroutine check_stability_functions

   !> y(h)/y(0) after one step of h = 1 on y' = z y
   real(dp) function one_step_ratio(method, z)
      character(len=*), intent(in) :: method
      real(dp), intent(in) :: z
      class(integrator_type), allocatable :: integrator
      type(linear_system) :: system
      real(dp) :: y(1)

      call make(method, integrator)
      system%lambda = z
      y = 1.0_dp
      call integrate(integrator, system, fixed_step_controller(1.0_dp), y, 1, 1.0_dp)
      one_step_ratio = y(1)
   end function one_step_ratio

   !> error control: on x' = -x the global error follows the tolerance
   !> (within a decade of rtol |x|, and ten times smaller for rtol ten times
   !> smaller, give or take the controller's slack)
   subroutine check_adaptive_decay(method)
      character(len=*), intent(in) :: method
      real(dp) :: loose, tight

      loose = decay_error(method, 1.0e-6_dp)
      tight = decay_error(method, 1.0e-8_dp)
      call check_range(loose, 0.0_dp, 10*1.0e-6_dp, method//": error on x' = -x at rtol 1e-6, over x(0) = 1")
      call check_range(loose/max(tight, tiny(1.0_dp)), 10.0_dp, 1.0e4_dp, &
         & method//": error ratio of rtol 1e-6 to rtol 1e-8")
   end subroutine check_adaptive_decay

   real(dp) function decay_error(method, rtol)
      character(len=*), intent(in) :: method
      real(dp), intent(in) :: rtol
      class(integrator_type), allocatable :: integrator
      type(linear_system) :: system
      type(controller_type) :: controller
      real(dp) :: y(1), worst
      type(error_type), allocatable :: error

      call make(method, integrator)
      controller%rtol = rtol
      controller%atol = rtol*1.0e-3_dp
      y = 1.0_dp
      call integrator%init(controller, 0.0_dp, y, 1, 1.0e-12_dp)
      integrator%t_stop = 5.0_dp
      worst = 0.0_dp
      do while (integrator%t < integrator%t_stop)
         call integrator%step(system, error)
         if (allocated(error)) then
            worst = huge(1.0_dp); exit
         end if
         worst = max(worst, abs(integrator%y(1) - exp(-integrator%t)))
      end do
      decay_error = worst
   end function decay_error

   !> Prothero-Robinson with lambda = -1e4 over 1 s at rtol 1e-6: DOPRI5 is
   !> held to its stability interval (|h lambda| <= 3.3) and stays accurate;
   !> ROS2 stays accurate too. ROS2 is not checked for few steps: on this
   !> problem it suffers order reduction (its stages are not stiffly
   !> accurate), and its error estimate rightly says so. Measured: 966, 7,386
   !> and 94,062 accepted steps at lambda = -1, -1e2 and -1e4, while a step
   !> of h |lambda| >> 1 with an estimate filtered by (I - gamma h J)^-1
   !> was accepted with an error of 0.12 at lambda = -1e6.
   subroutine check_stiff_problem()
      type(linear_system) :: system
      type(controller_type) :: controller
      type(dopri5_type) :: explicit
      type(rosenbrock_type) :: implicit
      real(dp) :: y(1), bound

      system%lambda = -1.0e4_dp
      system%forced = .true.
      controller%rtol = 1.0e-6_dp
      controller%atol = 1.0e-9_dp
      y = 1.0_dp
      call integrate(explicit, system, controller, y, 1, 1.0_dp)
      call check_close(y(1), cos(1.0_dp), 1.0e-5_dp, "dopri5: Prothero-Robinson y(1) = cos 1")
      bound = 1.0e4_dp/3.3_dp
      call check_range(real(explicit%stats%n_accepted, dp), 0.7_dp*bound, 2.0_dp*bound, &
         & "dopri5: accepted steps on the stiff problem, against the stability bound |lambda| T / 3.3")
      y = 1.0_dp
      call integrate(implicit, system, controller, y, 1, 1.0_dp)
      call check_close(y(1), cos(1.0_dp), 1.0e-5_dp, "rosenbrock: Prothero-Robinson y(1) = cos 1")
   end subroutine check_stiff_problem

   !> leapfrog on x'' = -x is stable for h < 2 and not beyond
   subroutine check_leapfrog_limit()
      call check_range(verlet_amplitude(1.99_dp), 0.0_dp, 20.0_dp, "verlet: bounded below the limit, h = 1.99")
      call check_range(verlet_amplitude(2.01_dp), 1.0e6_dp, huge(1.0_dp), "verlet: grows above the limit, h = 2.01")
   end subroutine check_leapfrog_limit

   real(dp) function verlet_amplitude(h)
      real(dp), intent(in) :: h
      type(verlet_type) :: integrator
      type(oscillator_system) :: system
      type(error_type), allocatable :: error
      real(dp) :: y(7)
      integer :: k

      y = oscillator_exact(0.0_dp)
      call integrator%init(fixed_step_controller(h), 0.0_dp, y, 6, 1.0e-12_dp)
      integrator%t_stop = 200*h
      verlet_amplitude = 0.0_dp
      do k = 1, 200
         call integrator%step(system, error)
         if (allocated(error)) exit
         verlet_amplitude = max(verlet_amplitude, maxval(abs(integrator%y(1:3))))
      end do
   end function verlet_amplitude
   !> the shared scaled error norm against a hand computation: scales
   !> atol + rtol max(|y|, |y_new|) on the state and atol_tail + rtol ... on the
   !> quadratures, the round-off floor taken off the state's estimate only,
   !> RMS over the state, max over the quadratures; the block sums agree with
   !> one running sum; a NaN or Inf in the estimate makes the trial unusable
   subroutine check_error_norm()
      class(integrator_type), allocatable :: integrator
      type(controller_type) :: controller
      real(dp) :: estimate(5)

      controller%rtol = 0.1_dp
      controller%atol = 1.0_dp
      call make("dopri5", integrator)
      call integrator%init(controller, 0.0_dp, [1.0_dp, -2.0_dp, 3.0_dp, 10.0_dp, -20.0_dp], 3, 5.0_dp)
      select type (adaptive => integrator)
      class is (adaptive_type)
         adaptive%y_stage = [2.0_dp, -1.0_dp, 3.0_dp, 12.0_dp, -10.0_dp]
         adaptive%noise = [0.1_dp, 0.0_dp, 0.5_dp, 9.0_dp, 9.0_dp]
         ! scales 1.2, 1.2, 1.3 | 6.2, 7; floor 2 x noise: 0.3, 0.6, 0 over the scales
         estimate = [0.5_dp, -0.6_dp, 0.4_dp, 1.24_dp, -2.1_dp]
         call check_close(adaptive%state_error_sum(estimate, 2.0_dp, whole_sum), 0.3125_dp, 1.0e-15_dp, &
            & "error norm: sum of squares over the state, noise floor taken off")
         call check_close(adaptive%state_error_sum(estimate, 2.0_dp, 2), &
            & adaptive%state_error_sum(estimate, 2.0_dp, whole_sum), 1.0e-15_dp, &
            & "error norm: blocks of 2 sum as one running sum")
         call check_close(adaptive%tail_error(estimate), 0.3_dp, 1.0e-15_dp, &
            & "error norm: max over the quadratures with atol_tail, no noise floor")
         call check_close(adaptive%error_norm(estimate, 2.0_dp, whole_sum), sqrt(0.3125_dp/3), 1.0e-15_dp, &
            & "error norm: RMS over the state when above the quadratures' max")
         estimate(5) = -7.0_dp
         call check_close(adaptive%error_norm(estimate, 2.0_dp, whole_sum), 1.0_dp, 1.0e-15_dp, &
            & "error norm: the quadratures' max when above the state's RMS")
         call check(adaptive%trial_is_finite(estimate), "error norm: a finite trial is usable")
         estimate(4) = ieee_value(1.0_dp, ieee_quiet_nan)
         call check(.not. adaptive%trial_is_finite(estimate), "error norm: a NaN in a quadrature's estimate is not")
         estimate(4) = 0.0_dp
         estimate(2) = ieee_value(1.0_dp, ieee_positive_inf)
         call check(.not. adaptive%trial_is_finite(estimate), "error norm: an Inf in the state's estimate is not")
      class default
         call check(.false., "dopri5 is an adaptive_type")
      end select
   end subroutine check_error_norm

   !> a system that declares no quadratures puts every component in the RMS norm
   subroutine check_default_error_layout()
      type(linear_system) :: system
      integer :: n_error
      real(dp) :: atol_tail

      call system%error_layout(0.0_dp, [1.0_dp, 2.0_dp, 3.0_dp], 1.0e-6_dp, 0.25_dp, n_error, atol_tail)
      call check(n_error == 3, "error layout: by default every component is state")
      call check_close(atol_tail, 0.25_dp, 0.0_dp, "error layout: by default the quadrature tolerance asked for")
   end subroutine check_default_error_layout

   !> a right-hand side that turns NaN at t = 1/2: the shared step loop never
   !> accepts a non-finite trial, and ends with an error instead of a state
   subroutine check_divergence_rejected(method)
      character(len=*), intent(in) :: method
      class(integrator_type), allocatable :: integrator
      type(blow_up_system) :: system
      type(controller_type) :: controller
      type(error_type), allocatable :: error
      integer :: steps

      controller%h_init = 0.1_dp
      call make(method, integrator)
      call integrator%init(controller, 0.0_dp, [1.0_dp, 2.0_dp], 2, 1.0_dp)
      integrator%t_stop = 2.0_dp
      do steps = 1, 100000
         call integrator%step(system, error)
         if (allocated(error)) exit
      end do
      call check(allocated(error), method//": a divergence no step avoids ends in an error")
      call check(integrator%t <= 0.5_dp .and. all(integrator%y == integrator%y), &
         & method//": no non-finite trial was accepted")
   end subroutine check_divergence_rejected
end program test_integrators
