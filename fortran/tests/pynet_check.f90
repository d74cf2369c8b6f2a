!> A minimal check collector for the core's unit tests: each check prints one
!> line (PASS or FAIL with the numbers), and a program with a failed check
!> ends with a non-zero exit status, which `meson test` reads.
module pynet_check
   use pynet_kinds, only : dp
   implicit none
   private
   public :: check, check_close, check_range, finish

   !> checks run and failed so far
   integer :: n_checks = 0, n_failed = 0

contains

   !> a condition that must hold
   subroutine check(condition, name)
      logical, intent(in) :: condition
      character(len=*), intent(in) :: name

      call record(condition, name, "")
   end subroutine check

   !> |actual - expected| <= tolerance
   subroutine check_close(actual, expected, tolerance, name)
      real(dp), intent(in) :: actual, expected, tolerance
      character(len=*), intent(in) :: name
      character(len=120) :: detail

      write(detail, "('got ', es22.15, ', expected ', es22.15, ' +- ', es9.2)") actual, expected, tolerance
      call record(abs(actual - expected) <= tolerance, name, trim(detail))
   end subroutine check_close

   !> low <= value <= high
   subroutine check_range(value, low, high, name)
      real(dp), intent(in) :: value, low, high
      character(len=*), intent(in) :: name
      character(len=120) :: detail

      write(detail, "('got ', es12.5, ', allowed [', es12.5, ', ', es12.5, ']')") value, low, high
      call record(value >= low .and. value <= high, name, trim(detail))
   end subroutine check_range

   subroutine record(passed, name, detail)
      logical, intent(in) :: passed
      character(len=*), intent(in) :: name, detail

      n_checks = n_checks + 1
      if (passed) then
         write(*, "('PASS ', a, 2x, a)") name, detail
      else
         n_failed = n_failed + 1
         write(*, "('FAIL ', a, 2x, a)") name, detail
      end if
   end subroutine record

   !> print the tally and end the program with the failure count as status
   subroutine finish()
      write(*, "(i0, ' passed, ', i0, ' failed')") n_checks - n_failed, n_failed
      if (n_failed > 0) error stop 1
   end subroutine finish
end module pynet_check
