!> Numbers as short text, for error messages and progress lines.
module pynet_text
   use pynet_kinds, only : dp
   implicit none
   private
   public :: real_text, int_text

contains

   !> a real in scientific notation, trimmed
   pure function real_text(value) result(text)
      !> the number
      real(dp), intent(in) :: value
      character(len=:), allocatable :: text
      character(len=32) :: buffer

      ! es13.6 drops the E of a three-digit exponent (1.797693+308): widen it there
      if (abs(value) >= 1.0e100_dp .or. (value /= 0.0_dp .and. abs(value) < 1.0e-99_dp)) then
         write(buffer, '(es15.6e3)') value
      else
         write(buffer, '(es13.6)') value
      end if
      text = trim(adjustl(buffer))
   end function real_text

   !> an integer, trimmed
   pure function int_text(value) result(text)
      !> the number
      integer, intent(in) :: value
      character(len=:), allocatable :: text
      character(len=16) :: buffer

      write(buffer, '(i0)') value
      text = trim(buffer)
   end function int_text
end module pynet_text
