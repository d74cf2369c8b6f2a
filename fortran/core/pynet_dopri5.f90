!> Dormand–Prince 5(4): explicit Runge–Kutta of order 5 with an embedded
!> order-4 error estimate, FSAL, and the order-4 continuous extension of
!> Hairer, Norsett & Wanner (Solving ODEs I, II.5 and II.6).
!>
!> The integrator owns its stage vectors (allocated once in `init`): a step
!> allocates nothing. It advances one accepted step at a time; dense output
!> is valid on [t_old, t] until the next call to `step`.
module pynet_dopri5
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_ode, only : ode_system
   use pynet_integrator, only : controller_type, swap
   use pynet_adaptive, only : adaptive_type, start_adaptive, forget_step_history, starting_step
   implicit none
   private
   public :: dopri5_type

   ! Butcher tableau
   real(dp), parameter :: c2 = 1.0_dp/5, c3 = 3.0_dp/10, c4 = 4.0_dp/5, c5 = 8.0_dp/9
   real(dp), parameter :: a21 = 1.0_dp/5
   real(dp), parameter :: a31 = 3.0_dp/40, a32 = 9.0_dp/40
   real(dp), parameter :: a41 = 44.0_dp/45, a42 = -56.0_dp/15, a43 = 32.0_dp/9
   real(dp), parameter :: a51 = 19372.0_dp/6561, a52 = -25360.0_dp/2187, &
      & a53 = 64448.0_dp/6561, a54 = -212.0_dp/729
   real(dp), parameter :: a61 = 9017.0_dp/3168, a62 = -355.0_dp/33, a63 = 46732.0_dp/5247, &
      & a64 = 49.0_dp/176, a65 = -5103.0_dp/18656
   real(dp), parameter :: a71 = 35.0_dp/384, a73 = 500.0_dp/1113, a74 = 125.0_dp/192, &
      & a75 = -2187.0_dp/6784, a76 = 11.0_dp/84
   ! difference between the 5th- and 4th-order weights
   real(dp), parameter :: e1 = 71.0_dp/57600, e3 = -71.0_dp/16695, e4 = 71.0_dp/1920, &
      & e5 = -17253.0_dp/339200, e6 = 22.0_dp/525, e7 = -1.0_dp/40
   ! what rounding of size 1 in every stage can put into the estimate
   real(dp), parameter :: noise_weight = abs(e1) + abs(e3) + abs(e4) + abs(e5) + abs(e6) + abs(e7)
   ! continuous extension
   real(dp), parameter :: d1 = -12715105075.0_dp/11282082432.0_dp, &
      & d3 = 87487479700.0_dp/32700410799.0_dp, d4 = -10690763975.0_dp/1880347072.0_dp, &
      & d5 = 701980252875.0_dp/199316789632.0_dp, d6 = -1453857185.0_dp/822651844.0_dp, &
      & d7 = 69997945.0_dp/29380423.0_dp
   !> components per partial sum of the error norm (its summation order)
   integer, parameter :: norm_block = 1024

   !> the integrator's state between steps
   type, extends(adaptive_type) :: dopri5_type
      !> stage derivatives; k1 = f(t, y) once a step is accepted (FSAL)
      real(dp), allocatable :: k1(:), k2(:), k3(:), k4(:), k5(:), k6(:), k7(:)
      !> k1 must be recomputed before the next step (start, or the state was changed)
      logical, private :: need_k1 = .true.
   contains
      procedure :: init
      procedure :: restart
      procedure :: begin_step
      procedure :: attempt
      procedure :: end_step
      procedure, nopass :: estimate_order
      procedure :: dense
      procedure :: dense_component
      procedure :: name
   end type dopri5_type

contains

   pure function name(self)
      class(dopri5_type), intent(in) :: self
      character(len=:), allocatable :: name

      name = "dopri5"
   end function name

   !> allocate workspace and set the initial state
   subroutine init(self, controller, t0, y0, n_error, atol_tail)
      class(dopri5_type), intent(inout) :: self
      !> step-size controller knobs (already validated)
      type(controller_type), intent(in) :: controller
      !> initial time [s]
      real(dp), intent(in) :: t0
      !> initial state
      real(dp), intent(in) :: y0(:)
      !> leading components of y that enter the RMS error norm (the rest are quadratures)
      integer, intent(in) :: n_error
      !> absolute tolerance of the trailing components (e.g. [J] for energies)
      real(dp), intent(in) :: atol_tail
      integer :: n

      n = size(y0)
      call start_adaptive(self, controller, t0, y0, n_error, atol_tail)
      if (allocated(self%k1)) deallocate(self%k1, self%k2, self%k3, self%k4, self%k5, self%k6, self%k7)
      allocate(self%k1(n), self%k2(n), self%k3(n), self%k4(n), self%k5(n), self%k6(n), self%k7(n))
      self%k7 = 0.0_dp
      call self%restart()
   end subroutine init

   !> forget the derivative at the current point: call after changing y
   !> (an event that releases nodes makes the right-hand side jump)
   subroutine restart(self)
      class(dopri5_type), intent(inout) :: self

      self%need_k1 = .true.
      call forget_step_history(self)
   end subroutine restart

   !> order of the error estimate, sets the controller exponent
   pure real(dp) function estimate_order()
      estimate_order = 4.0_dp
   end function estimate_order

   !> f(t, y) after a start or a restart (else k1 holds it: FSAL), and the first step size
   subroutine begin_step(self, system)
      class(dopri5_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system

      if (.not. self%need_k1) return
      call system%rhs(self%t, self%y, self%k1)
      self%stats%n_rhs = self%stats%n_rhs + 1
      if (self%h <= 0.0_dp) self%h = starting_step(self, system, self%k1, estimate_order(), self%y_stage, self%k2)
      self%need_k1 = .false.
   end subroutine begin_step

   !> FSAL: k1 of the next step is k7 of this one, by exchange (no copy)
   subroutine end_step(self, system)
      class(dopri5_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system

      call swap(self%k1, self%k7)
   end subroutine end_step

   !> one trial step of size h from (t, y); leaves y_new in y_stage, f(t+h, y_new) in k7
   subroutine attempt(self, system, h, err, finite, solved)
      class(dopri5_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
      !> step [s]
      real(dp), intent(in) :: h
      !> scaled RMS error estimate [-]; <= 1 accepts
      real(dp), intent(out) :: err
      !> the trial state and its estimate are finite
      logical, intent(out) :: finite
      !> always: no linear system to solve
      logical, intent(out) :: solved
      real(dp) :: t
      integer :: i, n

      t = self%t
      n = size(self%y)
      associate (y => self%y, ys => self%y_stage, k1 => self%k1, k2 => self%k2, k3 => self%k3, &
         & k4 => self%k4, k5 => self%k5, k6 => self%k6, k7 => self%k7)
         ! stage updates: one vectorised loop each, on one thread. An OpenMP
         ! team here buys nothing on a large net (memory-bound loops) and
         ! costs much of the step on a small one (team set-up, allocation
         ! and futex calls even when inactive); the right-hand side is where
         ! threads pay (measured: docs/performance.md, section 1, "Small
         ! nets stay out of OpenMP")
         !$omp simd
         do i = 1, n
            ys(i) = y(i) + h*(a21*k1(i))
         end do
         call system%rhs(t + c2*h, ys, k2)
         !$omp simd
         do i = 1, n
            ys(i) = y(i) + h*(a31*k1(i) + a32*k2(i))
         end do
         call system%rhs(t + c3*h, ys, k3)
         !$omp simd
         do i = 1, n
            ys(i) = y(i) + h*(a41*k1(i) + a42*k2(i) + a43*k3(i))
         end do
         call system%rhs(t + c4*h, ys, k4)
         !$omp simd
         do i = 1, n
            ys(i) = y(i) + h*(a51*k1(i) + a52*k2(i) + a53*k3(i) + a54*k4(i))
         end do
         call system%rhs(t + c5*h, ys, k5)
         !$omp simd
         do i = 1, n
            ys(i) = y(i) + h*(a61*k1(i) + a62*k2(i) + a63*k3(i) + a64*k4(i) + a65*k5(i))
         end do
         call system%rhs(t + h, ys, k6)
         !$omp simd
         do i = 1, n
            ys(i) = y(i) + h*(a71*k1(i) + a73*k3(i) + a74*k4(i) + a75*k5(i) + a76*k6(i))
         end do
         call system%rhs(t + h, ys, k7)
         self%stats%n_rhs = self%stats%n_rhs + 6
         associate (e => self%estimate)
            !$omp simd
            do i = 1, n
               e(i) = h*(e1*k1(i) + e3*k3(i) + e4*k4(i) + e5*k5(i) + e6*k6(i) + e7*k7(i))
            end do
            err = self%error_norm(e, h*noise_weight, norm_block)
            finite = self%trial_is_finite(e)
         end associate
      end associate
      solved = .true.
   end subroutine attempt

   !> state at time t_out in [t_old, t] from the continuous extension (order 4)
   subroutine dense(self, t_out, y_out)
      class(dopri5_type), intent(in) :: self
      !> output time [s]
      real(dp), intent(in) :: t_out
      !> interpolated state
      real(dp), intent(out) :: y_out(:)
      integer :: i

      do i = 1, size(y_out)
         y_out(i) = self%dense_component(i, t_out)
      end do
   end subroutine dense

   !> one component of the continuous extension at t_out in [t_old, t]
   pure function dense_component(self, i, t_out) result(value)
      class(dopri5_type), intent(in) :: self
      !> component index
      integer, intent(in) :: i
      !> output time [s]
      real(dp), intent(in) :: t_out
      real(dp) :: value
      real(dp) :: h, theta, theta1, diff, bspl, r4, r5

      h = self%h_done
      if (h <= 0.0_dp) then
         value = self%y(i)
         return
      end if
      theta = (t_out - self%t_old)/h
      theta1 = 1.0_dp - theta
      ! after the FSAL swap, k7 holds f(t_old, y_old) and k1 holds f(t, y)
      diff = self%y(i) - self%y_old(i)
      bspl = h*self%k7(i) - diff
      r4 = diff - h*self%k1(i) - bspl
      r5 = h*(d1*self%k7(i) + d3*self%k3(i) + d4*self%k4(i) + d5*self%k5(i) + d6*self%k6(i) &
         & + d7*self%k1(i))
      value = self%y_old(i) + theta*(diff + theta1*(bspl + theta*(r4 + theta1*r5)))
   end function dense_component
end module pynet_dopri5
