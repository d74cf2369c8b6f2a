!> pynet-run: run a case from a namelist file and write its NetCDF trajectory.
!>
!>   pynet-run [--output FILE] [--overwrite] [--quiet] CASE.nml
!>
!> Prints a progress line per output interval with an ETA (unless --quiet),
!> a summary at the end, and on failure "error: ..." on stderr with exit code 1.
!> Ctrl-C (SIGINT) or SIGTERM ends the run after the record being computed:
!> the file is closed with status 'interrupted' and the exit code is 130 or
!> 143, as a shell reports a death by that signal. A second signal kills at
!> once (the file then keeps every record written, with status 'running').
!> A write that fails (disk full, a file-size limit) ends the run with
!> status 'failed' and the diagnosis in the file, and exit code 1; so does
!> a close that fails (the file keeps what the last sync put there).

!> the executable's signal handling: a flag that the run loop polls
module pynet_run_signals
   use, intrinsic :: iso_c_binding, only : c_int, c_funptr, c_funloc, c_null_funptr, c_intptr_t
   implicit none
   private
   public :: catch_stop_signals, stop_signal

   integer(c_int), parameter :: sigint = 2, sigterm = 15, sigxfsz = 25

   !> the signal received, 0 while none
   integer(c_int), volatile :: received = 0

   interface
      !> C's signal(2); SIG_DFL is the null function pointer
      type(c_funptr) function c_signal(signum, handler) bind(c, name="signal")
         import :: c_int, c_funptr
         integer(c_int), value :: signum
         type(c_funptr), value :: handler
      end function c_signal
   end interface

contains

   !> route SIGINT and SIGTERM to the flag
   subroutine catch_stop_signals()
      type(c_funptr) :: previous

      previous = c_signal(sigint, c_funloc(on_stop_signal))
      previous = c_signal(sigterm, c_funloc(on_stop_signal))
      ! a file-size limit (ulimit -f) must fail the write with EFBIG, as a
      ! full disk fails it with ENOSPC, so the file is closed as 'failed':
      ! SIGXFSZ (gfortran's runtime turns it into a backtrace) killed the run
      ! and left it 'running'. SIG_IGN is the handler (void (*)(int)) 1.
      previous = c_signal(sigxfsz, transfer(1_c_intptr_t, c_null_funptr))
   end subroutine catch_stop_signals

   !> the signal received so far (0: none)
   integer function stop_signal()
      stop_signal = int(received)
   end function stop_signal

   !> async-signal-safe: set the flag, and let a second signal kill at once
   subroutine on_stop_signal(signum) bind(c)
      integer(c_int), value :: signum
      type(c_funptr) :: previous

      received = signum
      previous = c_signal(signum, c_null_funptr)
   end subroutine on_stop_signal
end module pynet_run_signals

program pynet_run
   use, intrinsic :: iso_fortran_env, only : output_unit, error_unit, int64
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_session, only : session_type, open_session, advance_session, close_session
   use pynet_version, only : pynet_version_string
   use pynet_run_signals, only : catch_stop_signals, stop_signal
   use pynet_threads, only : openmp_enabled, max_threads, proc_bind_name
   use pynet_text, only : int_text, real_text
   implicit none

   type(session_type) :: session
   type(error_type), allocatable :: error, close_error
   character(len=:), allocatable :: namelist_path, output_path
   logical :: quiet, overwrite
   real(dp) :: elapsed, eta, t_record, wall_last, seconds_per_record
   !> weight of the newest record in the ETA's moving average (tqdm's default):
   !> a net slows down as it unfolds, so the mean rate since the start
   !> promises too early an end
   real(dp), parameter :: eta_smoothing = 0.3_dp

   call parse_arguments(namelist_path, output_path, quiet, overwrite)
   call catch_stop_signals()
   call open_session(session, namelist_path, output_path, overwrite, error)
   if (allocated(error)) then
      ! a file already created (record 0 failed) is closed as 'failed', as the
      ! API does; the failure to open is the diagnosis, not a close failing after it
      call close_session(session, error%message, close_error)
      call fail(error%message)
   end if
   if (.not. quiet) write(output_unit, '(a)') "pynet-run: "//namelist_path//" -> "//session%case%output%file// &
      & " ("//int_text(session%simulation%model%n_node)//" nodes, "// &
      & int_text(session%simulation%model%n_element)//" elements, "//int_text(session%n_records)// &
      & " records, "//threads_text()//")"
   wall_last = wall_now()
   seconds_per_record = -1
   do while (session%records_done < session%n_records)
      if (stop_signal() /= 0) call interrupt()
      call advance_session(session, 1, error)
      if (allocated(error)) call fail(error%message)
      if (.not. quiet) then
         elapsed = wall_now() - session%wall_start
         t_record = min((session%records_done - 1)*session%case%output%interval, session%case%output%t_end)
         if (seconds_per_record < 0) then
            seconds_per_record = wall_now() - wall_last
         else
            seconds_per_record = eta_smoothing*(wall_now() - wall_last) + (1 - eta_smoothing)*seconds_per_record
         end if
         wall_last = wall_now()
         eta = seconds_per_record*(session%n_records - session%records_done)
         write(output_unit, '(a, f10.4, a, i0, a, i0, a, i0, a, i0, a, f9.2, a, f9.2, a)') &
            & "t = ", t_record, " s  record ", &
            & session%records_done, "/", session%n_records, "  steps ", &
            & session%simulation%integrator%stats%n_accepted, "  rejected ", &
            & session%simulation%integrator%stats%n_rejected, "  elapsed ", elapsed, " s  eta ", eta, " s"
         flush(output_unit)
      end if
   end do
   ! even with --quiet: a completed run whose energy budget is open is wrong
   if (len(session%budget%warning()) > 0) write(error_unit, '(a)') "warning: "//session%budget%warning()
   if (.not. quiet) then
      associate (stats => session%simulation%integrator%stats)
         write(output_unit, '(a)') "pynet-run: "//session%status//": "//session%case%output%file
         write(output_unit, '(a, i0, a, i0, a, i0, a)') "  steps accepted ", stats%n_accepted, &
            & ", rejected ", stats%n_rejected, ", rhs evaluations ", stats%n_rhs, ", wall time "// &
            & trim(seconds(wall_now() - session%wall_start))//" s"
      end associate
   end if

contains

   !> close the file as 'interrupted' and exit as the shell reports a signal
   subroutine interrupt()
      integer :: signum

      signum = stop_signal()
      call close_session(session, "", error)
      ! a file that could not be closed is a failure, not an interruption
      if (allocated(error)) call fail(error%message)
      write(error_unit, '(a, i0, a)') "pynet-run: interrupted by signal ", signum, " at t = "// &
         & real_text(session%simulation%integrator%t)//" s; "//int_text(session%records_done)// &
         & " records kept in "//session%case%output%file
      if (signum == 15) stop 143, quiet=.true.
      stop 130, quiet=.true.
   end subroutine interrupt

   !> "OpenMP, 2 threads, bind close" (OMP_NUM_THREADS, OMP_PROC_BIND), or "no OpenMP"
   function threads_text() result(text)
      character(len=:), allocatable :: text

      if (openmp_enabled()) then
         text = "OpenMP, "//int_text(max_threads())//" threads, bind "//proc_bind_name()
      else
         text = "no OpenMP"
      end if
   end function threads_text

   subroutine parse_arguments(namelist_path, output_path, quiet, overwrite)
      character(len=:), allocatable, intent(out) :: namelist_path, output_path
      logical, intent(out) :: quiet, overwrite
      character(len=4096) :: argument
      integer :: i, n

      quiet = .false.
      overwrite = .false.
      output_path = ""
      namelist_path = ""
      n = command_argument_count()
      i = 0
      do while (i < n)
         i = i + 1
         call get_command_argument(i, argument)
         select case (trim(argument))
         case ("-h", "--help")
            call print_help()
            stop
         case ("-V", "--version")
            write(output_unit, '(a)') "pynet-run "//pynet_version_string//" ("//threads_text()//")"
            stop
         case ("-q", "--quiet")
            quiet = .true.
         case ("--overwrite")
            overwrite = .true.
         case ("-o", "--output")
            if (i == n) call fail("--output needs a file name")
            i = i + 1
            call get_command_argument(i, argument)
            output_path = trim(argument)
         case default
            if (argument(1:1) == "-") call fail("unknown option '"//trim(argument)//"' (see --help)")
            if (len(namelist_path) > 0) call fail("only one case file can be given (see --help)")
            namelist_path = trim(argument)
         end select
      end do
      if (len(namelist_path) == 0) call fail("no case file given; usage: pynet-run [options] CASE.nml")
   end subroutine parse_arguments

   subroutine print_help()
      write(output_unit, '(a)') &
         & "usage: pynet-run [options] CASE.nml", &
         & "", &
         & "Run a space-net deployment case from a namelist file and write a NetCDF", &
         & "trajectory (groups &scene, &mesh, &tether, &launch, &solver, &output;", &
         & "see docs/namelist.md).", &
         & "", &
         & "options:", &
         & "  -o, --output FILE  write to FILE instead of &output file", &
         & "  --overwrite        replace an existing output file", &
         & "  -q, --quiet        no progress lines", &
         & "  -V, --version      print the version and exit", &
         & "  -h, --help         print this help and exit"
   end subroutine print_help

   subroutine fail(message)
      character(len=*), intent(in) :: message

      write(error_unit, '(a)') "error: "//message
      ! quiet: no "ERROR STOP" line and no backtrace after the message (Fortran 2018)
      stop 1, quiet=.true.
   end subroutine fail

   real(dp) function wall_now()
      integer(int64) :: count, rate

      call system_clock(count, rate)
      wall_now = real(count, dp)/real(rate, dp)
   end function wall_now

   !> a duration with three decimals and its leading zero ("0.040", not ".040")
   function seconds(value) result(text)
      real(dp), intent(in) :: value
      character(len=24) :: text

      write(text, '(f24.3)') value
      text = adjustl(text)
   end function seconds
end program pynet_run
