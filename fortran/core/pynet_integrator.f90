!> What every integrator shares: the step-size controller's knobs and the
!> step statistics.
module pynet_integrator
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_step_underflow, code_nonfinite
   use pynet_text, only : real_text
   use pynet_ode, only : ode_system
   implicit none
   private
   public :: controller_type, integrator_stats, validate_controller, integrator_type, starting_step
   public :: start_state, forget_step_history, trial_step, reject_unusable, accept_step, reject_step
   public :: hermite_dense, swap
   public :: method_names, is_method, beta_limit

   !> every value the &solver key `method` accepts, for validation messages
   character(len=*), parameter :: method_names = "'dopri5', 'dop853', 'rosenbrock' or 'verlet'"

   !> knobs of the error-per-step controller (Hairer, Norsett & Wanner, II.4)
   !>
   !> After a step with scaled error err, the next step is
   !> h_new = h * clamp(safety * err**(-alpha) * err_old**beta, fac_min, fac_max),
   !> alpha = 1/(q+1) - 0.75 beta, q the order of the error estimate.
   type :: controller_type
      !> relative tolerance per component [-]
      real(dp) :: rtol = 1.0e-6_dp
      !> absolute tolerance per component [m for positions, m/s for velocities]
      real(dp) :: atol = 1.0e-6_dp
      !> safety factor on the optimal step [-], in (0, 1)
      real(dp) :: safety = 0.9_dp
      !> smallest step-change factor [-], in (0, 1)
      real(dp) :: fac_min = 0.2_dp
      !> largest step-change factor [-], > 1
      real(dp) :: fac_max = 10.0_dp
      !> PI-control exponent on the previous error [-], in [0, beta_limit(method)]; 0 = plain I control
      real(dp) :: beta = 0.04_dp
      !> first step [s]; 0 = chosen automatically
      real(dp) :: h_init = 0.0_dp
      !> largest step [s]; 0 = no limit
      real(dp) :: h_max = 0.0_dp
      !> most steps (accepted + rejected) in one run
      integer :: max_steps = 10000000
      !> absolute tolerance on the energy quadratures [J]; 0 = automatic
      !> (rtol times the initial kinetic + elastic energy, at least rtol x 1 J)
      real(dp) :: energy_atol = 0.0_dp
   end type controller_type

   !> counters kept by every integrator
   type :: integrator_stats
      !> accepted steps
      integer :: n_accepted = 0
      !> rejected steps
      integer :: n_rejected = 0
      !> right-hand-side evaluations
      integer :: n_rhs = 0
      !> last accepted step size [s]
      real(dp) :: h_last = 0.0_dp
      !> iterations of the linear solver (products with its operator); implicit methods only
      integer :: n_linear = 0
   end type integrator_stats

   !> what the run driver needs of any integrator: one accepted step at a time,
   !> a state and an interpolant valid on [t_old, t] until the next step, and
   !> a restart after the state was changed from outside (an event)
   type, abstract :: integrator_type
      !> step-size controller knobs
      type(controller_type) :: controller
      !> counters
      type(integrator_stats) :: stats
      !> time at the end of the last accepted step, and at its start [s]
      real(dp) :: t = 0.0_dp, t_old = 0.0_dp
      !> size of the last accepted step [s]
      real(dp) :: h_done = 0.0_dp
      !> size of the next step to try [s]
      real(dp) :: h = 0.0_dp
      !> no step may end past this time [s]
      real(dp) :: t_stop = huge(1.0_dp)
      !> number of leading components that enter the RMS error norm; the rest
      !> (quadratures) are controlled in the max norm with atol_tail
      integer :: n_error = 0
      !> absolute tolerance of the trailing components
      real(dp) :: atol_tail = 1.0e-6_dp
      !> state at t and at t_old
      real(dp), allocatable :: y(:), y_old(:)
      !> adaptive methods: the last accepted error (for the PI term) and
      !> whether the last trial was rejected (no growth right after one)
      real(dp) :: err_old = 1.0e-4_dp
      logical :: last_rejected = .false.
      !> round-off bound of each component of f at the step's start (the
      !> system's derivative_noise): error estimates below what it alone
      !> produces are not asked of the step
      real(dp), allocatable :: noise(:)
   contains
      !> allocate workspace and set the initial state
      procedure(init_interface), deferred :: init
      !> attempt steps until one is accepted
      procedure(step_interface), deferred :: step
      !> state at a time in [t_old, t]
      procedure(dense_interface), deferred :: dense
      !> forget the derivative at the current point (after y was changed)
      procedure(restart_interface), deferred :: restart
      !> the method's name
      procedure(name_interface), deferred :: name
      !> make `dense` valid on the last step; a no-op for methods whose
      !> interpolant needs no extra evaluations. Call it after `step` and
      !> before the model is changed (a stowed node's release).
      procedure :: prepare_dense
   end type integrator_type

   abstract interface
      subroutine init_interface(self, controller, t0, y0, n_error, atol_tail)
         import :: integrator_type, controller_type, dp
         class(integrator_type), intent(inout) :: self
         type(controller_type), intent(in) :: controller
         real(dp), intent(in) :: t0
         real(dp), intent(in) :: y0(:)
         integer, intent(in) :: n_error
         real(dp), intent(in) :: atol_tail
      end subroutine init_interface

      subroutine step_interface(self, system, error)
         import :: integrator_type, ode_system, error_type
         class(integrator_type), intent(inout) :: self
         class(ode_system), intent(inout) :: system
         type(error_type), allocatable, intent(out) :: error
      end subroutine step_interface

      subroutine dense_interface(self, t_out, y_out)
         import :: integrator_type, dp
         class(integrator_type), intent(in) :: self
         real(dp), intent(in) :: t_out
         real(dp), intent(out) :: y_out(:)
      end subroutine dense_interface

      subroutine restart_interface(self)
         import :: integrator_type
         class(integrator_type), intent(inout) :: self
      end subroutine restart_interface

      pure function name_interface(self) result(name)
         import :: integrator_type
         class(integrator_type), intent(in) :: self
         character(len=:), allocatable :: name
      end function name_interface
   end interface

contains

   !> whether `method` names an integrator
   pure logical function is_method(method)
      character(len=*), intent(in) :: method

      is_method = method == "dopri5" .or. method == "dop853" .or. method == "rosenbrock" &
         & .or. method == "verlet"
   end function is_method

   !> largest PI exponent beta for which `method`'s step-size loop is stable.
   !> With alpha = 1/k - 0.75 beta (k = q + 1, q the order of the error
   !> estimate) and err ~ C h^k, log h obeys x' = (1 - k alpha) x + k beta x_old:
   !> its roots z^2 - 0.75 u z - u = 0 (u = k beta) leave the unit circle at
   !> u = 4/7, past which a small error shrinks the step (dopri5 at beta 0.2
   !> fell to 5e-17 s). The limit keeps u <= 1/2 (dopri5 0.1, Hairer's own
   !> advice); Verlet has no controller and keeps the widest bound.
   pure real(dp) function beta_limit(method)
      character(len=*), intent(in) :: method

      select case (method)
      case ("dopri5")
         beta_limit = 0.5_dp/5.0_dp
      case ("dop853")
         beta_limit = 0.5_dp/8.0_dp
      case ("rosenbrock")
         beta_limit = 0.5_dp/2.0_dp
      case default
         beta_limit = 0.2_dp
      end select
   end function beta_limit

   !> beta_limit as the short decimal the docs print
   pure function limit_text(method) result(text)
      character(len=*), intent(in) :: method
      character(len=:), allocatable :: text

      select case (method)
      case ("dopri5")
         text = "0.1"
      case ("dop853")
         text = "0.0625"
      case ("rosenbrock")
         text = "0.25"
      case default
         text = "0.2"
      end select
   end function limit_text

   !> nothing to do: the interpolant is complete when the step is
   subroutine prepare_dense(self, system)
      class(integrator_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
   end subroutine prepare_dense

   !> the state every method keeps, set for a new run (workspace is the method's)
   subroutine start_state(self, controller, t0, y0, n_error, atol_tail)
      class(integrator_type), intent(inout) :: self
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

      self%controller = controller
      self%stats = integrator_stats()
      self%n_error = n_error
      self%atol_tail = atol_tail
      self%y = y0
      self%y_old = y0
      if (allocated(self%noise)) deallocate(self%noise)
      allocate(self%noise(size(y0)))
      self%noise = 0.0_dp
      self%t = t0
      self%t_old = t0
      self%h_done = 0.0_dp
      self%h = controller%h_init
   end subroutine start_state

   !> the PI controller starts afresh (a new run, or after an event)
   subroutine forget_step_history(self)
      class(integrator_type), intent(inout) :: self

      self%err_old = 1.0e-4_dp
      self%last_rejected = .false.
   end subroutine forget_step_history

   !> a step that t can no longer resolve
   pure logical function below_resolution(self, h)
      class(integrator_type), intent(in) :: self
      real(dp), intent(in) :: h

      below_resolution = h <= 10.0_dp*epsilon(1.0_dp)*max(abs(self%t), tiny(1.0_dp))
   end function below_resolution

   !> the next trial step: self%h capped at h_max and stretched onto t_stop
   !> rather than leave a sliver before it (Hairer: 1 %); an error once it is
   !> below the resolution of t
   subroutine trial_step(self, h, error, cause)
      class(integrator_type), intent(in) :: self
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
      class(integrator_type), intent(inout) :: self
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
      class(integrator_type), intent(in) :: self
      real(dp), intent(in) :: order

      error_exponent = 1.0_dp/(order + 1.0_dp) - 0.75_dp*self%controller%beta
   end function error_exponent

   !> a step of scaled error err <= 1 is taken: advance t (the method moves
   !> its state), count it and choose the next step by the PI rule
   subroutine accept_step(self, h, err, order)
      class(integrator_type), intent(inout) :: self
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
      class(integrator_type), intent(inout) :: self
      !> the step tried [s], its scaled error and the order of the estimate
      real(dp), intent(in) :: h, err, order

      self%h = h*max(self%controller%fac_min, self%controller%safety*err**(-error_exponent(self, order)))
      self%stats%n_rejected = self%stats%n_rejected + 1
      self%last_rejected = .true.
   end subroutine reject_step

   !> the cubic Hermite interpolant of a step from its end values and
   !> derivatives (order 3; what a method without its own continuous
   !> extension offers); the end state while no step is taken yet
   subroutine hermite_dense(self, f_old, f, t_out, y_out)
      class(integrator_type), intent(in) :: self
      !> derivatives at t_old and t
      real(dp), intent(in) :: f_old(:), f(:)
      !> time in [t_old, t] [s]
      real(dp), intent(in) :: t_out
      !> the state there
      real(dp), intent(out) :: y_out(:)
      real(dp) :: h, s, h00, h10, h01, h11

      h = self%h_done
      if (h <= 0.0_dp) then
         y_out = self%y
         return
      end if
      s = (t_out - self%t_old)/h
      h00 = (1.0_dp + 2.0_dp*s)*(1.0_dp - s)**2
      h10 = s*(1.0_dp - s)**2
      h01 = s*s*(3.0_dp - 2.0_dp*s)
      h11 = s*s*(s - 1.0_dp)
      y_out = h00*self%y_old + (h10*h)*f_old + h01*self%y + (h11*h)*f
   end subroutine hermite_dense

   !> exchange two allocatable arrays without copying
   subroutine swap(a, b)
      real(dp), allocatable, intent(inout) :: a(:), b(:)
      real(dp), allocatable :: tmp(:)

      call move_alloc(a, tmp)
      call move_alloc(b, a)
      call move_alloc(tmp, b)
   end subroutine swap

   !> first step from the derivative and its change (Hairer, Norsett & Wanner
   !> I, II.4, "starting step size"): h0 = 0.01 |y|/|f|, one explicit Euler
   !> step to estimate |f'|, then h1 = (0.01/max(|f|, |f'|))**(1/(q+1))
   function starting_step(self, system, f0, order, y_work, f_work) result(h)
      class(integrator_type), intent(inout) :: self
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

   !> check every knob against its allowed range
   subroutine validate_controller(controller, method, error)
      !> the knobs to check
      type(controller_type), intent(in) :: controller
      !> the integrator they drive (the bound on beta depends on it)
      character(len=*), intent(in) :: method
      !> allocated when a knob is out of range
      type(error_type), allocatable, intent(out) :: error

      associate (c => controller)
         if (.not. (c%rtol > 0.0_dp .and. c%rtol < 1.0_dp)) then
            call fatal_error(error, "solver: rtol must be in (0, 1), got "//real_text(c%rtol)); return
         end if
         if (.not. (c%atol > 0.0_dp .and. c%atol <= huge(1.0_dp))) then
            call fatal_error(error, "solver: atol must be > 0 and finite, got "//real_text(c%atol)); return
         end if
         if (.not. (c%safety > 0.0_dp .and. c%safety < 1.0_dp)) then
            call fatal_error(error, "solver: safety must be in (0, 1), got "//real_text(c%safety)); return
         end if
         if (.not. (c%fac_min > 0.0_dp .and. c%fac_min < 1.0_dp)) then
            call fatal_error(error, "solver: fac_min must be in (0, 1), got "//real_text(c%fac_min)); return
         end if
         if (.not. (c%fac_max > 1.0_dp .and. c%fac_max <= huge(1.0_dp))) then
            call fatal_error(error, "solver: fac_max must be > 1 and finite, got "//real_text(c%fac_max)); return
         end if
         if (.not. (c%beta >= 0.0_dp .and. c%beta <= beta_limit(method))) then
            call fatal_error(error, "solver: beta must be in [0, "//limit_text(method)//"] for '"// &
               & method//"' (a larger beta makes its step-size control unstable), got "//real_text(c%beta)); return
         end if
         if (.not. (c%h_init >= 0.0_dp .and. c%h_init <= huge(1.0_dp))) then
            call fatal_error(error, "solver: h_init must be >= 0 (0 = automatic) and finite, got "// &
               & real_text(c%h_init)); return
         end if
         if (.not. (c%h_max >= 0.0_dp .and. c%h_max <= huge(1.0_dp))) then
            call fatal_error(error, "solver: h_max must be >= 0 (0 = no limit) and finite, got "// &
               & real_text(c%h_max)); return
         end if
         if (.not. (c%energy_atol >= 0.0_dp .and. c%energy_atol <= huge(1.0_dp))) then
            call fatal_error(error, "solver: energy_atol must be >= 0 (0 = automatic) and finite, got "// &
               & real_text(c%energy_atol)); return
         end if
         if (c%max_steps < 1) then
            call fatal_error(error, "solver: max_steps must be >= 1"); return
         end if
      end associate
   end subroutine validate_controller
end module pynet_integrator
