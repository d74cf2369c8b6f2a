!> The contract between a model and the integrators: a first-order system
!> y' = f(t, y) whose right-hand side is a type-bound procedure, and, for
!> linearly implicit methods, solutions of (I - g J) k = r with J an
!> approximation of df/dy that the system chooses (its stiff part). A system
!> that declares no stiff part has J = 0: k = r.
module pynet_ode
   use pynet_kinds, only : dp
   implicit none
   private
   public :: ode_system

   !> a system of ODEs; extended by the net model
   type, abstract :: ode_system
      !> the rates of the state's first half are wanted. For a second-order
      !> system laid out as (positions, velocities, ...) they are the
      !> velocities; an integrator that takes them from the state (Verlet)
      !> turns this off and the system may leave that half of dydt unset.
      logical :: first_half_rates = .true.
   contains
      !> evaluate the right-hand side
      procedure(rhs_interface), deferred :: rhs
      !> take J at (t, y) for the shift g = gamma h
      procedure :: linearise
      !> k = (I - g J)^-1 r with the last linearisation
      procedure :: solve_linearised
      !> the round-off level of each component of f at y
      procedure :: derivative_noise
      !> how the adaptive methods measure an error of y: the leading
      !> components in the RMS norm, the trailing quadratures in the max norm
      procedure :: error_layout
   end type ode_system

   abstract interface
      !> dydt = f(t, y)
      subroutine rhs_interface(self, t, y, dydt)
         import :: ode_system, dp
         !> the system; inout only for its scratch arrays: f has no other side effect
         class(ode_system), intent(inout) :: self
         !> time [s]
         real(dp), intent(in) :: t
         !> state
         real(dp), contiguous, intent(in) :: y(:)
         !> its time derivative
         real(dp), contiguous, intent(out) :: dydt(:)
      end subroutine rhs_interface
   end interface

contains

   !> no stiff part: nothing to take
   subroutine linearise(self, t, y, shift)
      class(ode_system), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> state
      real(dp), contiguous, intent(in) :: y(:)
      !> g = gamma h [s]
      real(dp), intent(in) :: shift
   end subroutine linearise

   !> an absolute bound on the rounding error of each component of f(t, y)
   !> (what the stage states' own rounding puts into f); the adaptive methods
   !> do not ask their error estimate to resolve below it. A system that
   !> knows nothing of it says 0: the estimate is taken as it is.
   subroutine derivative_noise(self, y, noise)
      class(ode_system), intent(inout) :: self
      !> state
      real(dp), contiguous, intent(in) :: y(:)
      !> the bound, of the state's length
      real(dp), contiguous, intent(out) :: noise(:)

      noise = 0.0_dp
   end subroutine derivative_noise

   !> the layout of a system that declares no quadratures: every component
   !> is state, in the RMS norm (with the solver's atol)
   subroutine error_layout(self, t, y, rtol, quadrature_atol, n_error, atol_tail)
      class(ode_system), intent(inout) :: self
      !> time of the initial state [s]
      real(dp), intent(in) :: t
      !> initial state
      real(dp), contiguous, intent(in) :: y(:)
      !> the solver's relative tolerance [-]
      real(dp), intent(in) :: rtol
      !> the absolute tolerance asked for the quadratures; 0 = the system's choice
      real(dp), intent(in) :: quadrature_atol
      !> leading components that are state (RMS norm); the rest are quadratures
      integer, intent(out) :: n_error
      !> absolute tolerance of the quadratures (max norm)
      real(dp), intent(out) :: atol_tail

      n_error = size(y)
      atol_tail = quadrature_atol
   end subroutine error_layout

   !> no stiff part: J = 0, k = r
   subroutine solve_linearised(self, r, k, tolerance, iterations, converged)
      class(ode_system), intent(inout) :: self
      !> right-hand side, of the state's length
      real(dp), contiguous, intent(in) :: r(:)
      !> solution
      real(dp), contiguous, intent(out) :: k(:)
      !> relative tolerance of an iterative solver [-]
      real(dp), intent(in) :: tolerance
      !> its iterations (operator products)
      integer, intent(out) :: iterations
      !> the tolerance was met
      logical, intent(out) :: converged

      k = r
      iterations = 0
      converged = .true.
   end subroutine solve_linearised
end module pynet_ode
