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

      write(buffer, '(es15.6e3)') value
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
