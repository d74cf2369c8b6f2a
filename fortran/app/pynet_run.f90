!> pynet-run: run a case from a namelist file and write its NetCDF trajectory.
!>
!>   pynet-run [--output FILE] [--overwrite] [--quiet] CASE.nml
!>
!> Prints a progress line per output interval with an ETA (unless --quiet),
!> a summary at the end, and on failure "error: ..." on stderr with exit code 1.
program pynet_run
   use, intrinsic :: iso_fortran_env, only : output_unit, error_unit, int64
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_session, only : session_type, open_session, advance_session
   use pynet_version, only : pynet_version_string
   implicit none

   type(session_type) :: session
   type(error_type), allocatable :: error
   character(len=:), allocatable :: namelist_path, output_path
   logical :: quiet, overwrite
   real(dp) :: elapsed, eta, t_record

   call parse_arguments(namelist_path, output_path, quiet, overwrite)
   call open_session(session, namelist_path, output_path, overwrite, error)
   if (allocated(error)) call fail(error%message)
   if (.not. quiet) write(output_unit, '(a)') "pynet-run: "//namelist_path//" -> "//session%case%output%file// &
      & " ("//trim(itoa(session%simulation%model%n_node))//" nodes, "// &
      & trim(itoa(session%simulation%model%n_element))//" elements, "//trim(itoa(session%n_records))//" records)"
   do while (session%records_done < session%n_records)
      call advance_session(session, 1, error)
      if (allocated(error)) call fail(error%message)
      if (.not. quiet) then
         elapsed = wall_now() - session%wall_start
         t_record = min((session%records_done - 1)*session%case%output%interval, session%case%output%t_end)
         eta = elapsed/max(t_record, 1.0e-300_dp)*(session%case%output%t_end - t_record)
         write(output_unit, '(a, f10.4, a, i0, a, i0, a, i0, a, i0, a, f9.2, a, f9.2, a)') &
            & "t = ", t_record, " s  record ", &
            & session%records_done, "/", session%n_records, "  steps ", &
            & session%simulation%integrator%stats%n_accepted, "  rejected ", &
            & session%simulation%integrator%stats%n_rejected, "  elapsed ", elapsed, " s  eta ", eta, " s"
         flush(output_unit)
      end if
   end do
   if (.not. quiet) then
      associate (stats => session%simulation%integrator%stats)
         write(output_unit, '(a)') "pynet-run: "//session%status//": "//session%case%output%file
         write(output_unit, '(a, i0, a, i0, a, i0, a, f0.3, a)') "  steps accepted ", stats%n_accepted, &
            & ", rejected ", stats%n_rejected, ", rhs evaluations ", stats%n_rhs, ", wall time ", &
            & wall_now() - session%wall_start, " s"
      end associate
   end if

contains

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
            write(output_unit, '(a)') "pynet-run "//pynet_version_string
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

   function itoa(value) result(text)
      integer, intent(in) :: value
      character(len=16) :: text

      write(text, '(i0)') value
   end function itoa
end program pynet_run
