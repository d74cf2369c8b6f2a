!> The energy budget watched record by record: a run whose budget does not
!> close is wrong however stable it looks.
!>
!> The budget kinetic + elastic + gravity + damping - air - input - frame is
!> constant for the exact solution (docs/output.md), so its drift measures
!> the integration error of the whole system in one number. A fixed-step
!> method that steps over a snap (a taut phase shorter than a few steps)
!> creates or destroys energy of the order of the impact's; an adaptive
!> method meets its tolerance and keeps the drift small. The watch reports
!> the worst drift relative to the largest energy in play (kinetic +
!> elastic), and a warning above `closure_warning_level`.
module pynet_budget
   use pynet_kinds, only : dp
   use pynet_energy, only : energy_type
   use pynet_text, only : real_text
   implicit none
   private
   public :: budget_watch_type, closure_warning_level

   !> worst relative drift that passes without a warning: far above what any
   !> tolerance we recommend leaves (1e-6 to 1e-3), far below the O(1)
   !> drift of an unresolved snap
   real(dp), parameter :: closure_warning_level = 1.0e-2_dp

   !> the budget's drift so far
   type :: budget_watch_type
      logical :: started = .false.
      !> the budget at the first record [J]
      real(dp) :: total_start = 0.0_dp
      !> largest |drift| so far [J] and the time it was seen [s]
      real(dp) :: drift_max = 0.0_dp, time_of_max = 0.0_dp
      !> largest kinetic + elastic energy so far [J]
      real(dp) :: energy_in_play = 0.0_dp
   contains
      procedure :: observe
      procedure :: relative_closure
      procedure :: warning
   end type budget_watch_type

contains

   !> take in the energies of one record
   pure subroutine observe(self, t, energy)
      class(budget_watch_type), intent(inout) :: self
      !> time of the record [s]
      real(dp), intent(in) :: t
      !> its energies
      type(energy_type), intent(in) :: energy
      real(dp) :: total, drift

      total = energy%kinetic + energy%elastic + energy%gravity + energy%damping - energy%air &
         & - energy%input - energy%frame
      if (.not. self%started) then
         self%started = .true.
         self%total_start = total
      end if
      drift = abs(total - self%total_start)
      ! a NaN drift must not hide behind a comparison that is false
      if (drift > self%drift_max .or. drift /= drift) then
         self%drift_max = drift
         self%time_of_max = t
      end if
      if (energy%kinetic + energy%elastic /= energy%kinetic + energy%elastic) then
         self%energy_in_play = energy%kinetic + energy%elastic  ! NaN: keep it, max() may drop it
      else if (.not. self%energy_in_play /= self%energy_in_play) then
         self%energy_in_play = max(self%energy_in_play, energy%kinetic + energy%elastic)
      end if
   end subroutine observe

   !> worst drift / largest kinetic + elastic energy (0 while nothing moves)
   pure real(dp) function relative_closure(self)
      class(budget_watch_type), intent(in) :: self

      relative_closure = 0.0_dp
      if (self%energy_in_play > 0.0_dp) relative_closure = self%drift_max/self%energy_in_play
      ! a NaN anywhere is reported as NaN (and warned about), never as 0
      if (self%drift_max /= self%drift_max .or. self%energy_in_play /= self%energy_in_play) &
         & relative_closure = self%drift_max + self%energy_in_play
   end function relative_closure

   !> the warning to give, or "" if the budget closed well enough
   function warning(self) result(text)
      class(budget_watch_type), intent(in) :: self
      character(len=:), allocatable :: text

      text = ""
      if (.not. (self%relative_closure() <= closure_warning_level)) then
         text = "the energy budget is open by "//real_text(self%relative_closure())// &
            & " of the largest kinetic + elastic energy (at t = "//real_text(self%time_of_max)// &
            & " s): the integrator does not resolve the motion (a snap stepped over?); "// &
            & "use a smaller rtol (an adaptive method) or safety (the fixed step)"
      end if
   end function warning
end module pynet_budget
