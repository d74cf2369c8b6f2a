!> OpenMP threads of the solver core, as seen by the caller.
!>
!> The thread count is OpenMP's: OMP_NUM_THREADS (default: one per core),
!> or set_threads from the API. Placement follows OMP_PROC_BIND / OMP_PLACES
!> (docs/performance.md recommends OMP_PROC_BIND=close OMP_PLACES=cores); the
!> core sets neither itself. Built without OpenMP, everything here reports
!> one thread and set_threads does nothing.
module pynet_threads
   use, intrinsic :: iso_fortran_env, only : int64
   !$ use omp_lib, only : omp_get_max_threads, omp_set_num_threads, omp_get_proc_bind, &
   !$    & omp_proc_bind_false, omp_proc_bind_true, omp_proc_bind_master, omp_proc_bind_close, &
   !$    & omp_proc_bind_spread, omp_get_thread_num, omp_get_num_threads
   implicit none
   private
   public :: openmp_enabled, max_threads, set_threads, proc_bind_name, team_share

   !> the count set through set_threads, 0 while none: OpenMP keeps
   !> omp_set_num_threads per calling thread, so the core's parallel regions
   !> name this count themselves (num_threads) for runs advanced from any thread
   integer, save :: requested_threads = 0

contains

   !> the core was compiled with OpenMP
   pure logical function openmp_enabled()

      openmp_enabled = .false.
      !$ openmp_enabled = .true.
   end function openmp_enabled

   !> threads that the next parallel region of the core will use
   integer function max_threads()

      max_threads = 1
      !$ max_threads = omp_get_max_threads()
      !$ if (requested_threads > 0) max_threads = requested_threads
   end function max_threads

   !> use `threads` (>= 1) threads in the core's parallel regions from now on
   subroutine set_threads(threads)
      integer, intent(in) :: threads

      if (threads < 1) return
      !$omp atomic write
      requested_threads = threads
      !$ call omp_set_num_threads(threads)
   end subroutine set_threads

   !> the calling thread's contiguous share first..last of the items 1..n:
   !> the team's threads split them in order, one share each (the whole
   !> range outside a parallel region). A fixed split by thread number, so a
   !> thread always owns the same items for a given team size.
   subroutine team_share(n, first, last)
      integer, intent(in) :: n
      integer, intent(out) :: first, last
      integer :: thread, team

      thread = 0
      team = 1
      !$ thread = omp_get_thread_num()
      !$ team = omp_get_num_threads()
      first = int(int(thread, int64)*n/team) + 1
      last = int(int(thread + 1, int64)*n/team)
   end subroutine team_share

   !> the thread-binding policy in force (OMP_PROC_BIND): false, true, master,
   !> close, spread; "none" without OpenMP
   function proc_bind_name() result(name)
      character(len=:), allocatable :: name

      name = "none"
      !$ select case (omp_get_proc_bind())
      !$ case (omp_proc_bind_false)
      !$    name = "false"
      !$ case (omp_proc_bind_true)
      !$    name = "true"
      !$ case (omp_proc_bind_master)
      !$    name = "master"
      !$ case (omp_proc_bind_close)
      !$    name = "close"
      !$ case (omp_proc_bind_spread)
      !$    name = "spread"
      !$ case default
      !$    name = "unknown"
      !$ end select
   end function proc_bind_name
end module pynet_threads
