!> ROS2: the two-stage linearly implicit (Rosenbrock-W) method of Verwer,
!> Spee, Blom and Hundsdorfer (SIAM J. Sci. Comput. 20, 1999), adaptive:
!>     (I - g J) k1 = f(t, y),
!>     (I - g J) k2 = f(t + h, y + h k1) - 2 k1,       g = gamma h,
!>     y_new = y + 3/2 h k1 + 1/2 h k2,                 gamma = 1 + 1/sqrt(2).
!> Second order for any matrix J (a W-method): J is the system's stiff part
!> only (for the net: the taut tethers' stiffness and damping; gravity, air
!> and the frame's field stay explicit, an IMEX split), and non-autonomous
!> terms need no time derivative. Its stability function
!>     R(z) = (1 + (1 - 2 gamma) z + (gamma^2 - 2 gamma + 1/2) z^2) / (1 - gamma z)^2
!> is L-stable: |R| < 1 on the whole left half-plane and the imaginary axis
!> (z /= 0), R(z) -> 0 as |z| -> infinity. So axial modes with h omega >> 1
!> are damped out within a few steps (they are not resolved, and their
!> energy goes; the budget books it as numerical loss, not as damping),
!> while resolved motion loses 1 - |R(i h omega)| = 4.2 (h omega)^4 per step
!> (phase error 1.4 (h omega)^3). The step is set by accuracy, not by the
!> axial frequencies.
!>
!> Error estimate: y_new minus the first-order y + h k1, i.e. h (k1 + k2)/2,
!> with the shared PI controller (exponent 1/2 - 0.75 beta). The linear
!> systems are solved by the system (`solve_linearised`; for the net,
!> conjugate gradients) to 1e-3 rtol relative (in [1e-12, 1e-6]); a solve
!> that does not converge rejects the step. Two RHS per accepted step (f at
!> the new point is the next step's first); dense output: cubic Hermite.
module pynet_rosenbrock
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_ode, only : ode_system
   use pynet_integrator, only : controller_type, hermite_dense, swap
   use pynet_adaptive, only : adaptive_type, start_adaptive, forget_step_history, starting_step, whole_sum
   implicit none
   private
   public :: rosenbrock_type, ros2_gamma

   !> the diagonal coefficient 1 + 1/sqrt(2)
   real(dp), parameter :: ros2_gamma = 1.0_dp + 1.0_dp/sqrt(2.0_dp)

   !> the integrator's state between steps
   type, extends(adaptive_type) :: rosenbrock_type
      !> f at (t, y) and at (t_old, y_old)
      real(dp), allocatable :: f(:), f_old(:)
      !> stage slopes, a right-hand side
      real(dp), allocatable :: k1(:), k2(:), r(:)
      !> f(t, y) must be evaluated before the next step
      logical, private :: need_f = .true.
   contains
      procedure :: init
      procedure :: restart
      procedure :: begin_step
      procedure :: attempt
      procedure :: end_step
      procedure, nopass :: estimate_order
      procedure :: dense
      procedure :: name
   end type rosenbrock_type

contains

   pure function name(self)
      class(rosenbrock_type), intent(in) :: self
      character(len=:), allocatable :: name

      name = "rosenbrock"
   end function name

   !> allocate workspace and set the initial state
   subroutine init(self, controller, t0, y0, n_error, atol_tail)
      class(rosenbrock_type), intent(inout) :: self
      type(controller_type), intent(in) :: controller
      real(dp), intent(in) :: t0
      real(dp), intent(in) :: y0(:)
      !> leading components of y that enter the RMS error norm (the rest are quadratures)
      integer, intent(in) :: n_error
      !> absolute tolerance of the trailing components
      real(dp), intent(in) :: atol_tail
      integer :: n

      n = size(y0)
      call start_adaptive(self, controller, t0, y0, n_error, atol_tail)
      self%solves_linear_systems = .true.
      if (allocated(self%f)) deallocate(self%f, self%f_old, self%k1, self%k2, self%r)
      allocate(self%f(n), self%f_old(n), self%k1(n), self%k2(n), self%r(n))
      self%f = 0.0_dp
      self%f_old = 0.0_dp
      call self%restart()
   end subroutine init

   !> forget the derivative at the current point: call after changing y
   subroutine restart(self)
      class(rosenbrock_type), intent(inout) :: self

      self%need_f = .true.
      call forget_step_history(self)
   end subroutine restart

   !> relative tolerance of the linear solves [-]
   pure real(dp) function solve_tolerance(self)
      type(rosenbrock_type), intent(in) :: self

      solve_tolerance = min(1.0e-6_dp, max(1.0e-12_dp, 1.0e-3_dp*self%controller%rtol))
   end function solve_tolerance

   !> order of the error estimate, sets the controller exponent
   pure real(dp) function estimate_order()
      estimate_order = 1.0_dp
   end function estimate_order

   !> f(t, y) after a start or a restart (else the last step made it), and the first step size
   subroutine begin_step(self, system)
      class(rosenbrock_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system

      if (.not. self%need_f) return
      call system%rhs(self%t, self%y, self%f)
      self%stats%n_rhs = self%stats%n_rhs + 1
      if (self%h <= 0.0_dp) self%h = starting_step(self, system, self%f, estimate_order(), self%y_stage, self%k1)
      self%need_f = .false.
   end subroutine begin_step

   !> f at the new point: the dense output's right end and the next step's
   !> k1 source; the old one moves to f_old by exchange
   subroutine end_step(self, system)
      class(rosenbrock_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system

      call swap(self%f_old, self%f)
      call system%rhs(self%t, self%y, self%f)
      self%stats%n_rhs = self%stats%n_rhs + 1
   end subroutine end_step

   !> one trial step of size h; leaves y_new in y_stage
   subroutine attempt(self, system, h, err, finite, solved)
      class(rosenbrock_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
      real(dp), intent(in) :: h
      !> scaled error estimate [-]; <= 1 accepts
      real(dp), intent(out) :: err
      !> the trial state is finite; both linear solves converged
      logical, intent(out) :: finite, solved
      integer :: iterations, i
      logical :: converged

      call system%linearise(self%t, self%y, ros2_gamma*h)
      call system%solve_linearised(self%f, self%k1, solve_tolerance(self), iterations, solved)
      self%stats%n_linear = self%stats%n_linear + iterations
      finite = .true.
      err = huge(1.0_dp)
      if (.not. solved) return
      self%y_stage = self%y + h*self%k1
      call system%rhs(self%t + h, self%y_stage, self%r)
      self%stats%n_rhs = self%stats%n_rhs + 1
      self%r = self%r - 2.0_dp*self%k1
      call system%solve_linearised(self%r, self%k2, solve_tolerance(self), iterations, converged)
      self%stats%n_linear = self%stats%n_linear + iterations
      solved = converged
      self%y_stage = self%y + (1.5_dp*h)*self%k1 + (0.5_dp*h)*self%k2
      associate (e => self%estimate)
         ! y_new minus the first-order y + h k1
         do i = 1, size(e)
            e(i) = 0.5_dp*h*(self%k1(i) + self%k2(i))
         end do
         err = self%error_norm(e, h, whole_sum)
         finite = self%trial_is_finite(e)
      end associate
   end subroutine attempt

   !> cubic Hermite interpolation on [t_old, t] (order 3, above the method's 2)
   subroutine dense(self, t_out, y_out)
      class(rosenbrock_type), intent(in) :: self
      real(dp), intent(in) :: t_out
      real(dp), intent(out) :: y_out(:)

      call hermite_dense(self, self%f_old, self%f, t_out, y_out)
   end subroutine dense
end module pynet_rosenbrock
