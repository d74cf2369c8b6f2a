!> What the adaptive methods share (Hairer, Norsett & Wanner I, II.4): the
!> step loop (trial step, accept or reject, the PI rule), the scaled error
!> norm, the rule for unusable trials and the starting step. A method
!> supplies one trial step (`attempt`) and what to do at the start and the
!> end of an accepted step; the loop is written here once.
module pynet_adaptive
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_step_underflow, code_nonfinite
   use pynet_text, only : real_text
   use pynet_ode, only : ode_system
   use pynet_integrator, only : controller_type, integrator_type, start_state, swap
   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite
   implicit none
   private
   public :: adaptive_type, start_adaptive, forget_step_history, starting_step
   public :: whole_sum

   !> `block` of `state_error_sum` that sums the leading components in one
   !> running sum (no partial sums)
   integer, parameter :: whole_sum = 0

   !> an adaptive integrator: the step loop around a method's trial step
   type, abstract, extends(integrator_type) :: adaptive_type
      !> the last accepted error (for the PI term) and whether the last trial
      !> was rejected (no growth right after one)
      real(dp) :: err_old = 1.0e-4_dp
      logical :: last_rejected = .false.
      !> round-off bound of each component of f at the step's start (the
      !> system's derivative_noise): error estimates below what it alone
      !> produces are not asked of the step
      real(dp), allocatable :: noise(:)
      !> stage state; after `attempt`, the trial state at t + h (it becomes y
      !> by exchange when the step is accepted)
      real(dp), allocatable :: y_stage(:)
      !> the trial's local error estimate, one per component
      real(dp), allocatable :: estimate(:)
      !> the method solves linear systems in a trial (their failure is a cause
      !> of rejection and of a step-size underflow)
      logical :: solves_linear_systems = .false.
   contains
      !> attempt steps until one is accepted; on return [t_old, t] is the new step
      !> (the methods do not override it; it is not non_overridable because
      !> gfortran 12 then leaves the parent's deferred slot empty: a call
      !> through class(integrator_type) does nothing)
      procedure :: step
      !> one trial step of size h from (t, y) into y_stage, and its scaled error
      procedure(attempt_interface), deferred :: attempt
      !> make f(t, y) and the first step size ready (after init or restart)
      procedure(begin_interface), deferred :: begin_step
      !> after y_old <- y <- y_stage: the method's own derivatives move along
      procedure(begin_interface), deferred :: end_step
      !> order q of the error estimate (sets the controller exponent 1/(q+1))
      procedure(order_interface), deferred, nopass :: estimate_order
      !> the shared scaled error norm of `estimate`
      procedure, non_overridable :: error_norm
      !> its parts: the scale of a component, the leading sum, the trailing maximum
      procedure, non_overridable :: error_scale
      procedure, non_overridable :: state_error_sum
      procedure, non_overridable :: tail_error
      !> no NaN or Inf in the estimate
      procedure, non_overridable :: trial_is_finite
   end type adaptive_type

   abstract interface
      subroutine attempt_interface(self, system, h, err, finite, solved)
         import :: adaptive_type, ode_system, dp
         class(adaptive_type), intent(inout) :: self
         class(ode_system), intent(inout) :: system
         !> step [s]
         real(dp), intent(in) :: h
         !> scaled error estimate [-]; <= 1 accepts
         real(dp), intent(out) :: err
         !> the trial state and its estimate hold no NaN or Inf
         logical, intent(out) :: finite
         !> the trial's linear systems were solved (always, for an explicit method)
         logical, intent(out) :: solved
      end subroutine attempt_interface

      subroutine begin_interface(self, system)
         import :: adaptive_type, ode_system
         class(adaptive_type), intent(inout) :: self
         class(ode_system), intent(inout) :: system
      end subroutine begin_interface

      pure real(dp) function order_interface()
         import :: dp
      end function order_interface
   end interface

contains

   !> the state every adaptive method keeps, set for a new run (the stage
   !> vectors are the method's)
   subroutine start_adaptive(self, controller, t0, y0, n_error, atol_tail)
      class(adaptive_type), intent(inout) :: self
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
      call start_state(self, controller, t0, y0, n_error, atol_tail)
      if (allocated(self%noise)) deallocate(self%noise, self%y_stage, self%estimate)
      allocate(self%noise(n), self%y_stage(n), self%estimate(n))
      self%noise = 0.0_dp
      self%y_stage = y0
      self%estimate = 0.0_dp
   end subroutine start_adaptive

   !> attempt steps until one is accepted; on return [t_old, t] is the new
   !> step. A trial that is not finite (or whose linear systems were not
   !> solved) shrinks the step hard; one of error above 1 is refused by the
   !> PI rule; the accepted trial state becomes y by exchange (no copy).
   subroutine step(self, system, error)
      class(adaptive_type), intent(inout) :: self
      !> the right-hand side
      class(ode_system), intent(inout) :: system
      !> step-size underflow or a state that stays non-finite
      type(error_type), allocatable, intent(out) :: error
      real(dp) :: h, err
      logical :: finite, solved

      call self%begin_step(system)
      call system%derivative_noise(self%y, self%noise)
      do
         if (self%solves_linear_systems) then
            call trial_step(self, h, error, cause=", or its linear systems do not converge")
         else
            call trial_step(self, h, error)
         end if
         if (allocated(error)) return
         call self%attempt(system, h, err, finite, solved)
         if (.not. (finite .and. solved .and. ieee_is_finite(err))) then
            if (self%solves_linear_systems) then
               call reject_unusable(self, h, "non-finite state (NaN or Inf) or unsolvable linear system", error)
            else
               call reject_unusable(self, h, "non-finite state (NaN or Inf)", error)
            end if
            if (allocated(error)) return
            cycle
         end if
         if (err <= 1.0_dp) then
            call accept_step(self, h, err, self%estimate_order())
            ! y -> y_old and y_stage -> y by exchange; y_stage is scratch again
            call swap(self%y_old, self%y)
            call swap(self%y, self%y_stage)
            call self%end_step(system)
            return
         end if
         call reject_step(self, h, err, self%estimate_order())
      end do
   end subroutine step

   !> the scale of component i's error: atol + rtol max(|y|, |y_new|) for the
   !> state, atol_tail + rtol max(|y|, |y_new|) for a trailing quadrature
   pure real(dp) function error_scale(self, i)
      class(adaptive_type), intent(in) :: self
      !> component index
      integer, intent(in) :: i

      if (i <= self%n_error) then
         error_scale = self%controller%atol + self%controller%rtol*max(abs(self%y(i)), abs(self%y_stage(i)))
      else
         error_scale = self%atol_tail + self%controller%rtol*max(abs(self%y(i)), abs(self%y_stage(i)))
      end if
   end function error_scale

   !> sum over the state (the leading n_error components) of
   !> (max(0, |e_i| - noise_factor noise_i) / scale_i)^2: what the right-hand
   !> side's own rounding makes is not asked of the step. Summed in blocks of
   !> `block` components, then over the blocks in order (a two-level sum: its
   !> rounding grows like n / block + block terms, not n), or in one running
   !> sum if block is `whole_sum`: each method keeps its own order, which its
   !> results depend on to the last bit.
   pure real(dp) function state_error_sum(self, estimate, noise_factor, block) result(total)
      class(adaptive_type), intent(in) :: self
      !> the local error estimate, of the state's length
      real(dp), intent(in) :: estimate(:)
      !> what rounding of size 1 in f puts into the estimate (the method's
      !> weights, times h if the estimate carries it)
      real(dp), intent(in) :: noise_factor
      !> components per partial sum, or whole_sum
      integer, intent(in) :: block
      real(dp) :: partial, local, scale, atol, rtol
      integer :: first, last, i, width

      width = block
      if (width <= 0) width = max(self%n_error, 1)
      ! error_scale's formula, written out: a call per component costs a
      ! tenth of a small net's DOPRI5 run
      atol = self%controller%atol
      rtol = self%controller%rtol
      total = 0.0_dp
      associate (y => self%y, y_new => self%y_stage, noise => self%noise)
         do first = 1, self%n_error, width
            last = min(first + width - 1, self%n_error)
            partial = 0.0_dp
            do i = first, last
               local = max(0.0_dp, abs(estimate(i)) - noise_factor*noise(i))
               scale = atol + rtol*max(abs(y(i)), abs(y_new(i)))
               partial = partial + (local/scale)**2
            end do
            total = total + partial
         end do
      end associate
   end function state_error_sum

   !> the largest scaled |e_i| of a trailing quadrature (0 if there is none).
   !> The quadratures need their own check: where the state's error is tiny
   !> (a clamped element exerts no force) the dissipated power can still have
   !> a kink that a step must resolve.
   pure real(dp) function tail_error(self, estimate) result(largest)
      class(adaptive_type), intent(in) :: self
      !> the local error estimate, of the state's length
      real(dp), intent(in) :: estimate(:)
      integer :: i

      largest = 0.0_dp
      associate (y => self%y, y_new => self%y_stage)
         do i = self%n_error + 1, size(estimate)
            largest = max(largest, abs(estimate(i))/(self%atol_tail + self%controller%rtol*max(abs(y(i)), &
               & abs(y_new(i)))))
         end do
      end associate
   end function tail_error

   !> the scaled error of a trial: the RMS over the state, or the largest
   !> scaled error of a trailing quadrature if larger
   pure real(dp) function error_norm(self, estimate, noise_factor, block) result(err)
      class(adaptive_type), intent(in) :: self
      !> the local error estimate, of the state's length
      real(dp), intent(in) :: estimate(:)
      !> see state_error_sum
      real(dp), intent(in) :: noise_factor
      !> see state_error_sum
      integer, intent(in) :: block

      err = sqrt(self%state_error_sum(estimate, noise_factor, block)/max(self%n_error, 1))
      err = max(err, self%tail_error(estimate))
   end function error_norm

   !> the one rule for a usable trial: no NaN or Inf in any component of its
   !> estimate (a stage that overflowed must not pass as a zero error, as the
   !> floor's max(0, NaN) could make it). The trial state needs no pass of its
   !> own: every stage derivative that builds it is weighed by the estimate
   !> (DOPRI5, ROS2); a method whose estimate misses stages checks them itself
   !> (DOP853)
   pure logical function trial_is_finite(self, estimate)
      class(adaptive_type), intent(in) :: self
      !> the local error estimate, of the state's length
      real(dp), intent(in) :: estimate(:)

      trial_is_finite = all(ieee_is_finite(estimate))
   end function trial_is_finite

   !> the PI controller starts afresh (a new run, or after an event)
   subroutine forget_step_history(self)
      class(adaptive_type), intent(inout) :: self

      self%err_old = 1.0e-4_dp
      self%last_rejected = .false.
   end subroutine forget_step_history

   !> a step that t can no longer resolve
   pure logical function below_resolution(self, h)
      class(adaptive_type), intent(in) :: self
      real(dp), intent(in) :: h

      below_resolution = h <= 10.0_dp*epsilon(1.0_dp)*max(abs(self%t), tiny(1.0_dp))
   end function below_resolution

   !> the next trial step: self%h capped at h_max and stretched onto t_stop
   !> rather than leave a sliver before it (Hairer: 1 %); an error once it is
   !> below the resolution of t
   subroutine trial_step(self, h, error, cause)
      class(adaptive_type), intent(in) :: self
      !> the step to try [s]
      real(dp), intent(out) :: h
      !> step-size underflow
      type(error_type), allocatable, intent(out) :: error
      !> the method's further possible causes, appended to the diagnosis
      character(len=*), intent(in), optional :: cause
      real(dp) :: h_max

      h_max = self%controller%h_max
      if (h_max <= 0.0_dp) h_max = huge(1.0_dp)
      h = min(self%h, h_max)
      if (self%t + 1.01_dp*h >= self%t_stop) h = self%t_stop - self%t
      if (below_resolution(self, h)) then
         if (present(cause)) then
            call fatal_error(error, underflow_message(self%t, h)//cause, code_step_underflow)
         else
            call fatal_error(error, underflow_message(self%t, h), code_step_underflow)
         end if
      end if
   end subroutine trial_step

   function underflow_message(t, h) result(message)
      real(dp), intent(in) :: t, h
      character(len=:), allocatable :: message

      message = "step size underflow at t = "//real_text(t)//" s: h = "//real_text(h)// &
         & " s is below the resolution of t; the problem is too stiff or singular for this tolerance"
   end function underflow_message

   !> a trial step that gave no usable result (`what`: a NaN or Inf, an
   !> unsolved linear system): shrink hard and retry; an error once no
   !> smaller step is left
   subroutine reject_unusable(self, h, what, error)
      class(adaptive_type), intent(inout) :: self
      !> the step tried [s]
      real(dp), intent(in) :: h
      !> what went wrong, for the diagnosis
      character(len=*), intent(in) :: what
      !> the model diverged
      type(error_type), allocatable, intent(out) :: error

      self%stats%n_rejected = self%stats%n_rejected + 1
      self%h = h*self%controller%fac_min
      self%last_rejected = .true.
      if (below_resolution(self, self%h)) call fatal_error(error, what//" at t = "//real_text(self%t)// &
         & " s that no smaller step avoids: the model diverged", code_nonfinite)
   end subroutine reject_unusable

   !> exponent of the error in the step-change factor, alpha = 1/(q+1) - 0.75 beta
   pure real(dp) function error_exponent(self, order)
      class(adaptive_type), intent(in) :: self
      real(dp), intent(in) :: order

      error_exponent = 1.0_dp/(order + 1.0_dp) - 0.75_dp*self%controller%beta
   end function error_exponent

   !> a step of scaled error err <= 1 is taken: advance t (the method moves
   !> its state), count it and choose the next step by the PI rule
   subroutine accept_step(self, h, err, order)
      class(adaptive_type), intent(inout) :: self
      !> the step taken [s], its scaled error and the order of the estimate
      real(dp), intent(in) :: h, err, order
      real(dp) :: factor

      factor = self%controller%safety*err**(-error_exponent(self, order))*self%err_old**self%controller%beta
      factor = min(self%controller%fac_max, max(self%controller%fac_min, factor))
      if (self%last_rejected) factor = min(factor, 1.0_dp)
      self%err_old = max(err, 1.0e-4_dp)
      self%stats%n_accepted = self%stats%n_accepted + 1
      self%stats%h_last = h
      self%t_old = self%t
      self%t = self%t + h
      if (self%t_stop - self%t <= 4.0_dp*epsilon(1.0_dp)*abs(self%t_stop)) self%t = self%t_stop
      self%h_done = self%t - self%t_old
      self%h = h*factor
      self%last_rejected = .false.
   end subroutine accept_step

   !> a step of scaled error err > 1 is refused: a smaller one to try next
   subroutine reject_step(self, h, err, order)
      class(adaptive_type), intent(inout) :: self
      !> the step tried [s], its scaled error and the order of the estimate
      real(dp), intent(in) :: h, err, order

      self%h = h*max(self%controller%fac_min, self%controller%safety*err**(-error_exponent(self, order)))
      self%stats%n_rejected = self%stats%n_rejected + 1
      self%last_rejected = .true.
   end subroutine reject_step

   !> first step from the derivative and its change (Hairer, Norsett & Wanner
   !> I, II.4, "starting step size"): h0 = 0.01 |y|/|f|, one explicit Euler
   !> step to estimate |f'|, then h1 = (0.01/max(|f|, |f'|))**(1/(q+1))
   function starting_step(self, system, f0, order, y_work, f_work) result(h)
      class(adaptive_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
      !> f(t, y)
      real(dp), intent(in) :: f0(:)
      !> order q of the error estimate
      real(dp), intent(in) :: order
      !> workspace of the state's length
      real(dp), intent(inout) :: y_work(:), f_work(:)
      real(dp) :: h
      real(dp) :: norm_y, norm_f, norm_df, h0, h1, span, scale
      integer :: i, n

      n = self%n_error
      norm_y = 0.0_dp
      norm_f = 0.0_dp
      do i = 1, n
         scale = self%controller%atol + self%controller%rtol*abs(self%y(i))
         norm_y = norm_y + (self%y(i)/scale)**2
         norm_f = norm_f + (f0(i)/scale)**2
      end do
      norm_y = sqrt(norm_y/max(n, 1))
      norm_f = sqrt(norm_f/max(n, 1))
      span = self%t_stop - self%t
      if (norm_y <= 1.0e-5_dp .or. norm_f <= 1.0e-5_dp) then
         h0 = 1.0e-6_dp
      else
         h0 = 0.01_dp*norm_y/norm_f
      end if
      h0 = min(h0, span)
      if (self%controller%h_max > 0.0_dp) h0 = min(h0, self%controller%h_max)
      y_work = self%y + h0*f0
      call system%rhs(self%t + h0, y_work, f_work)
      self%stats%n_rhs = self%stats%n_rhs + 1
      norm_df = 0.0_dp
      do i = 1, n
         scale = self%controller%atol + self%controller%rtol*abs(self%y(i))
         norm_df = norm_df + ((f_work(i) - f0(i))/scale)**2
      end do
      norm_df = sqrt(norm_df/max(n, 1))/h0
      if (max(norm_f, norm_df) <= 1.0e-15_dp) then
         h1 = max(1.0e-6_dp, h0*1.0e-3_dp)
      else
         h1 = (0.01_dp/max(norm_f, norm_df))**(1.0_dp/(order + 1.0_dp))
      end if
      h = min(100.0_dp*h0, h1, span)
      if (.not. (h > 0.0_dp .and. h < huge(1.0_dp))) h = h0
   end function starting_step
end module pynet_adaptive
