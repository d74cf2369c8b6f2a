!> Writing namelist text by hand: lower-case keys, trimmed strings, reals with
!> 17 significant digits (they read back to the same double), one key a line.
!> gfortran's own namelist output pads strings to their declared length and
!> upper-cases keys, which makes poor records and long lines.
module pynet_namelist_text
   use pynet_kinds, only : dp
   use pynet_text, only : int_text
   implicit none
   private
   public :: group_start, group_end, key_real, key_reals, key_int, key_ints, key_logical, key_string

contains

   function group_start(name) result(text)
      character(len=*), intent(in) :: name
      character(len=:), allocatable :: text

      text = "&"//name//new_line("a")
   end function group_start

   function group_end() result(text)
      character(len=:), allocatable :: text

      text = "/"//new_line("a")//new_line("a")
   end function group_end

   function key_real(key, value) result(text)
      character(len=*), intent(in) :: key
      real(dp), intent(in) :: value
      character(len=:), allocatable :: text

      text = "    "//key//" = "//real_word(value)//new_line("a")
   end function key_real

   function key_reals(key, values) result(text)
      character(len=*), intent(in) :: key
      real(dp), intent(in) :: values(:)
      character(len=:), allocatable :: text
      integer :: k

      text = "    "//key//" ="
      do k = 1, size(values)
         text = text//" "//real_word(values(k))
         if (k < size(values)) text = text//","
      end do
      text = text//new_line("a")
   end function key_reals

   function key_int(key, value) result(text)
      character(len=*), intent(in) :: key
      integer, intent(in) :: value
      character(len=:), allocatable :: text

      text = "    "//key//" = "//int_text(value)//new_line("a")
   end function key_int

   function key_ints(key, values) result(text)
      character(len=*), intent(in) :: key
      integer, intent(in) :: values(:)
      character(len=:), allocatable :: text
      integer :: k

      text = "    "//key//" ="
      do k = 1, size(values)
         text = text//" "//int_text(values(k))
         if (k < size(values)) text = text//","
      end do
      text = text//new_line("a")
   end function key_ints

   function key_logical(key, value) result(text)
      character(len=*), intent(in) :: key
      logical, intent(in) :: value
      character(len=:), allocatable :: text

      text = "    "//key//" = "//merge(".true. ", ".false.", value)
      text = trim(text)//new_line("a")
   end function key_logical

   !> a quoted string; embedded apostrophes doubled
   function key_string(key, value) result(text)
      character(len=*), intent(in) :: key, value
      character(len=:), allocatable :: text
      integer :: k

      text = "    "//key//" = '"
      do k = 1, len(value)
         text = text//value(k:k)
         if (value(k:k) == "'") text = text//"'"
      end do
      text = text//"'"//new_line("a")
   end function key_string

   pure function real_word(value) result(word)
      real(dp), intent(in) :: value
      character(len=:), allocatable :: word
      character(len=32) :: buffer

      write(buffer, '(es24.16e3)') value
      word = trim(adjustl(buffer))
   end function real_word
end module pynet_namelist_text
