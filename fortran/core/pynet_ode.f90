!> The contract between a model and the integrators: a first-order system
!> y' = f(t, y) whose right-hand side is a type-bound procedure.
module pynet_ode
   use pynet_kinds, only : dp
   implicit none
   private
   public :: ode_system

   !> a system of ODEs; extended by the net model
   type, abstract :: ode_system
   contains
      !> evaluate the right-hand side
      procedure(rhs_interface), deferred :: rhs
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
end module pynet_ode
