!> What every integrator shares: the step-size controller's knobs and the
!> step statistics.
module pynet_integrator
   use pynet_kinds, only : dp
   use pynet_case_defaults, only : solver_rtol_default, solver_atol_default, solver_safety_default, &
      & solver_fac_min_default, solver_fac_max_default, solver_beta_default, solver_h_init_default, &
      & solver_h_max_default, solver_max_steps_default, solver_energy_atol_default, solver_air_interval_default
   use pynet_error, only : error_type, fatal_error
   use pynet_text, only : real_text, int_text
   use pynet_ode, only : ode_system
   implicit none
   private
   public :: controller_type, integrator_stats, validate_controller, integrator_type
   public :: start_state, hermite_dense, swap
   public :: method_names, is_method, beta_limit

   !> every value the &solver key `method` accepts, for validation messages
   character(len=*), parameter :: method_names = "'dopri5', 'dop853', 'rosenbrock' or 'verlet'"

   !> knobs of the error-per-step controller (Hairer, Norsett & Wanner, II.4);
   !> their defaults are &solver's, from the case schema (pynet_case_defaults)
   !>
   !> After a step with scaled error err, the next step is
   !> h_new = h * clamp(safety * err**(-alpha) * err_old**beta, fac_min, fac_max),
   !> alpha = 1/(q+1) - 0.75 beta, q the order of the error estimate.
   type :: controller_type
      !> relative tolerance per component [-]
      real(dp) :: rtol = solver_rtol_default
      !> absolute tolerance per component [m for positions, m/s for velocities]
      real(dp) :: atol = solver_atol_default
      !> safety factor on the optimal step [-], in (0, 1)
      real(dp) :: safety = solver_safety_default
      !> smallest step-change factor [-], in (0, 1)
      real(dp) :: fac_min = solver_fac_min_default
      !> largest step-change factor [-], > 1
      real(dp) :: fac_max = solver_fac_max_default
      !> PI-control exponent on the previous error [-], in [0, beta_limit(method)]; 0 = plain I control
      real(dp) :: beta = solver_beta_default
      !> first step [s]; 0 = chosen automatically
      real(dp) :: h_init = solver_h_init_default
      !> largest step [s]; 0 = no limit
      real(dp) :: h_max = solver_h_max_default
      !> most steps (accepted + rejected) in one run
      integer :: max_steps = solver_max_steps_default
      !> absolute tolerance on the energy quadratures [J]; 0 = automatic
      !> (rtol times the initial kinetic + elastic energy, at least rtol x 1 J)
      real(dp) :: energy_atol = solver_energy_atol_default
      !> steps between evaluations of the air forces (held in between); 1 = every step, > 1 Verlet only
      integer :: air_interval = solver_air_interval_default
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
      self%t = t0
      self%t_old = t0
      self%h_done = 0.0_dp
      self%h = controller%h_init
   end subroutine start_state

   !> the cubic Hermite interpolant of a step from its end values and
   !> derivatives (order 3; what a method without its own continuous
   !> extension offers); the end state while no step is taken yet. With
   !> second_order, the first n_error/2 components' derivatives are taken
   !> from the state's next n_error/2 (positions' rates are the velocities),
   !> not from f, whose position half the method then need not fill.
   subroutine hermite_dense(self, f_old, f, t_out, y_out, second_order)
      class(integrator_type), intent(in) :: self
      !> derivatives at t_old and t
      real(dp), intent(in) :: f_old(:), f(:)
      !> time in [t_old, t] [s]
      real(dp), intent(in) :: t_out
      !> the state there
      real(dp), intent(out) :: y_out(:)
      !> the positions' rates are the state's velocities (default: from f)
      logical, intent(in), optional :: second_order
      real(dp) :: h, s, h00, h10, h01, h11
      integer :: n3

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
      n3 = 0
      if (present(second_order)) then
         if (second_order) n3 = self%n_error/2
      end if
      associate (y => self%y, yo => self%y_old)
         y_out(1:n3) = h00*yo(1:n3) + (h10*h)*yo(n3 + 1:2*n3) + h01*y(1:n3) + (h11*h)*y(n3 + 1:2*n3)
         y_out(n3 + 1:) = h00*yo(n3 + 1:) + (h10*h)*f_old(n3 + 1:) + h01*y(n3 + 1:) + (h11*h)*f(n3 + 1:)
      end associate
   end subroutine hermite_dense

   !> exchange two allocatable arrays without copying
   subroutine swap(a, b)
      real(dp), allocatable, intent(inout) :: a(:), b(:)
      real(dp), allocatable :: tmp(:)

      call move_alloc(a, tmp)
      call move_alloc(b, a)
      call move_alloc(tmp, b)
   end subroutine swap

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
         if (c%air_interval < 1) then
            call fatal_error(error, "solver: air_interval must be >= 1, got "//int_text(c%air_interval)); return
         end if
         if (c%air_interval > 1 .and. method /= "verlet") then
            call fatal_error(error, "solver: air_interval must be 1 with method '"//method//"' (got "// &
               & int_text(c%air_interval)//"): only 'verlet' may hold the air forces between steps, an "// &
               & "adaptive method's right-hand side must be a function of the state"); return
         end if
      end associate
   end subroutine validate_controller
end module pynet_integrator
