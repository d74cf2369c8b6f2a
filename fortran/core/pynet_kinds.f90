!> Working precision for every real in pynet.
!>
!> Taken from iso_c_binding so that the kind is the C double that f2py and
!> numpy's float64 map to, whatever the compiler's default real is.
module pynet_kinds
   use, intrinsic :: iso_c_binding, only : c_double, c_int
   implicit none
   private
   public :: dp, ik

   !> double precision real kind [-]
   integer, parameter :: dp = c_double
   !> default integer kind, the C int that crosses f2py
   integer, parameter :: ik = c_int
end module pynet_kinds
