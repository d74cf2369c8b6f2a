!> Errors as values: a code and a message, no printing, no stop.
!>
!> Library procedures take `type(error_type), allocatable, intent(out) :: error`.
!> "No error" means not allocated; the caller (the API or the executable)
!> turns an allocated error into a status code, an exception or an exit code.
module pynet_error
   implicit none
   private
   public :: error_type, fatal_error
   public :: code_invalid_input, code_io, code_step_underflow, code_max_steps, &
      & code_nonfinite, code_internal

   !> bad input: a parameter out of range, an inconsistent mesh
   integer, parameter :: code_invalid_input = 1
   !> a file could not be read or written
   integer, parameter :: code_io = 2
   !> the step size fell below the resolution of the time variable
   integer, parameter :: code_step_underflow = 3
   !> the run needed more steps than the solver's max_steps
   integer, parameter :: code_max_steps = 4
   !> the state became NaN or infinite and could not be recovered
   integer, parameter :: code_nonfinite = 5
   !> a bug: an invariant of the code itself was broken
   integer, parameter :: code_internal = 9

   !> an error with a code from the table above and a message for the user
   type :: error_type
      !> one of the code_* parameters
      integer :: code = code_internal
      !> what went wrong, naming the parameter and the allowed range
      character(len=:), allocatable :: message
   end type error_type

contains

   !> allocate `error` with a message and an optional code
   pure subroutine fatal_error(error, message, code)
      !> the error to create
      type(error_type), allocatable, intent(out) :: error
      !> what went wrong
      character(len=*), intent(in) :: message
      !> error code, default code_invalid_input
      integer, intent(in), optional :: code

      allocate(error)
      error%message = message
      error%code = code_invalid_input
      if (present(code)) error%code = code
   end subroutine fatal_error
end module pynet_error
