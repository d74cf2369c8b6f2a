!> The one file f2py reads: flat arguments, C kinds, no derived types.
!>
!> Runs live in Fortran behind integer handles. Python opens a session from a
!> namelist file, advances it some records at a time (a progress bar and
!> Ctrl-C act between calls), and closes it. Every procedure returns a status
!> (0 = fine, else a pynet_error code) and a message; none stops.
module pynet_api
   use, intrinsic :: iso_c_binding, only : c_double, c_int
   use pynet_error, only : error_type
   use pynet_session, only : session_type, open_session, advance_session, close_session, check_case
   use pynet_version, only : pynet_version_string
   use pynet_error, only : code_internal
   use pynet_text, only : int_text
   use pynet_threads, only : openmp_enabled, max_threads, set_threads, proc_bind_name
   implicit none
   private
   public :: api_open, api_advance, api_close, api_progress, api_statistics, api_evaluate_rhs, &
      & api_state_size, api_version, api_threads, api_set_quadratures, api_energy_closure
   public :: api_check_case

   !> a slot for one run
   type :: slot_type
      type(session_type), allocatable :: session
   end type slot_type

   type(slot_type), allocatable, target, save :: slots(:)

   ! every errmsg is 16384 characters, written as a literal for f2py: room for
   ! any message, which may quote three paths of 4096 characters (1024 cut
   ! 'File name too long' off the message about a long output path)

contains

   !> open a run; handle > 0 on success
   subroutine api_open(namelist_path, output_path, overwrite, handle, n_records, stat, errmsg)
      !> the case's namelist file
      character(len=*), intent(in) :: namelist_path
      !> output file; "" = the namelist's
      character(len=*), intent(in) :: output_path
      !> replace an existing output file (1) or not (0)
      integer(c_int), intent(in) :: overwrite
      !> the run's handle
      integer(c_int), intent(out) :: handle
      !> output records the run will write
      integer(c_int), intent(out) :: n_records
      !> 0 or an error code
      integer(c_int), intent(out) :: stat
      !> the error message
      character(len=16384), intent(out) :: errmsg
      type(error_type), allocatable :: error, close_error
      type(slot_type), allocatable :: grown(:)
      integer :: k

      handle = 0
      n_records = 0
      stat = 0
      errmsg = ""
      if (.not. allocated(slots)) allocate(slots(4))
      k = findloc([(allocated(slots(k)%session), k = 1, size(slots))], .false., dim=1)
      if (k == 0) then
         allocate(grown(2*size(slots)))
         do k = 1, size(slots)
            call move_alloc(slots(k)%session, grown(k)%session)
         end do
         k = size(slots) + 1
         call move_alloc(grown, slots)
      end if
      allocate(slots(k)%session)
      call open_session(slots(k)%session, namelist_path, output_path, overwrite /= 0, error)
      if (allocated(error)) then
         stat = error%code
         errmsg = error%message
         ! the failure to open is the diagnosis; a close that fails after it adds nothing
         call close_session(slots(k)%session, error%message, close_error)
         deallocate(slots(k)%session)
         return
      end if
      handle = k
      n_records = slots(k)%session%n_records
   end subroutine api_open

   !> compute up to `max_records` records; done = 1 when the run has ended
   subroutine api_advance(handle, max_records, done, stat, errmsg)
      !f2py threadsafe
      integer(c_int), intent(in) :: handle, max_records
      integer(c_int), intent(out) :: done, stat
      character(len=16384), intent(out) :: errmsg
      type(error_type), allocatable :: error

      done = 1
      if (.not. valid(handle, stat, errmsg)) return
      call advance_session(slots(handle)%session, max_records, error)
      if (allocated(error)) then
         stat = error%code
         errmsg = error%message
         return
      end if
      done = merge(1, 0, slots(handle)%session%status /= "running")
   end subroutine api_advance

   !> close the run's file (as interrupted if not finished) and free the
   !> handle; stat /= 0 if the close failed (the handle is freed all the same)
   subroutine api_close(handle, stat, errmsg)
      integer(c_int), intent(in) :: handle
      integer(c_int), intent(out) :: stat
      character(len=16384), intent(out) :: errmsg
      type(error_type), allocatable :: error

      if (.not. valid(handle, stat, errmsg)) return
      call close_session(slots(handle)%session, "", error)
      deallocate(slots(handle)%session)
      if (allocated(error)) then
         stat = error%code
         errmsg = error%message
      end if
   end subroutine api_close

   !> records written, records in all, and the integrator's time [s]
   subroutine api_progress(handle, records_done, n_records, t, stat, errmsg)
      integer(c_int), intent(in) :: handle
      integer(c_int), intent(out) :: records_done, n_records
      real(c_double), intent(out) :: t
      integer(c_int), intent(out) :: stat
      character(len=16384), intent(out) :: errmsg

      records_done = 0
      n_records = 0
      t = 0.0_c_double
      if (.not. valid(handle, stat, errmsg)) return
      records_done = slots(handle)%session%records_done
      n_records = slots(handle)%session%n_records
      t = slots(handle)%session%simulation%integrator%t
   end subroutine api_progress

   !> accepted and rejected steps, right-hand-side evaluations
   subroutine api_statistics(handle, n_accepted, n_rejected, n_rhs, stat, errmsg)
      integer(c_int), intent(in) :: handle
      integer(c_int), intent(out) :: n_accepted, n_rejected, n_rhs
      integer(c_int), intent(out) :: stat
      character(len=16384), intent(out) :: errmsg

      n_accepted = 0
      n_rejected = 0
      n_rhs = 0
      if (.not. valid(handle, stat, errmsg)) return
      associate (s => slots(handle)%session%simulation%integrator%stats)
         n_accepted = s%n_accepted
         n_rejected = s%n_rejected
         n_rhs = s%n_rhs
      end associate
   end subroutine api_statistics

   !> the energy budget's worst drift over the records written, relative to
   !> the largest kinetic + elastic energy, and the warning it calls for ("")
   subroutine api_energy_closure(handle, closure, warning, stat, errmsg)
      integer(c_int), intent(in) :: handle
      real(c_double), intent(out) :: closure
      character(len=1024), intent(out) :: warning
      integer(c_int), intent(out) :: stat
      character(len=16384), intent(out) :: errmsg

      closure = 0.0_c_double
      warning = ""
      if (.not. valid(handle, stat, errmsg)) return
      closure = slots(handle)%session%budget%relative_closure()
      warning = slots(handle)%session%budget%warning()
   end subroutine api_energy_closure

   !> length of the state vector of a run: 6 n_node + 3 (positions,
   !> velocities, and the damping, air and orbit-frame energy quadratures)
   subroutine api_state_size(handle, n_state, stat, errmsg)
      integer(c_int), intent(in) :: handle
      integer(c_int), intent(out) :: n_state, stat
      character(len=16384), intent(out) :: errmsg

      n_state = 0
      if (.not. valid(handle, stat, errmsg)) return
      n_state = slots(handle)%session%simulation%model%n_state()
   end subroutine api_state_size

   !> the model's right-hand side at (t, y), for tests and benchmarks;
   !> `repeat` evaluations are made (for timing), the last one returned
   subroutine api_evaluate_rhs(handle, t, y, n, repeat, dydt, stat, errmsg)
      !f2py threadsafe
      integer(c_int), intent(in) :: handle
      real(c_double), intent(in) :: t
      integer(c_int), intent(in) :: n
      real(c_double), intent(in) :: y(n)
      !f2py integer(c_int), intent(hide), depend(y) :: n = len(y)
      integer(c_int), intent(in) :: repeat
      real(c_double), intent(out) :: dydt(n)
      integer(c_int), intent(out) :: stat
      character(len=16384), intent(out) :: errmsg
      real(c_double), allocatable :: y_state(:), rates(:)
      integer :: k

      dydt = 0.0_c_double
      if (.not. valid(handle, stat, errmsg)) return
      associate (model => slots(handle)%session%simulation%model)
         if (n /= model%n_state()) then
            stat = 1
            write(errmsg, '(a, i0, a, i0)') "y has length ", n, ", the state of this run has ", model%n_state()
            return
         end if
         ! Python's flat state is node-major; the core's is (n, 3) blocks
         allocate(y_state(n), rates(n))
         call model%from_node_major(y, y_state)
         do k = 1, max(repeat, 1)
            call model%rhs(t, y_state, rates)
         end do
         call model%to_node_major(rates, dydt)
      end associate
   end subroutine api_evaluate_rhs

   !> the version string
   subroutine api_version(version)
      character(len=64), intent(out) :: version

      version = pynet_version_string
   end subroutine api_version

   !> OpenMP threads of the core: requested >= 1 sets the count first (as
   !> omp_set_num_threads; 0 keeps OMP_NUM_THREADS' choice); then the count the
   !> next parallel region uses, 1 if the core was built with OpenMP, and the
   !> binding policy (OMP_PROC_BIND)
   subroutine api_threads(requested, threads, openmp, proc_bind)
      integer(c_int), intent(in) :: requested
      integer(c_int), intent(out) :: threads, openmp
      character(len=16), intent(out) :: proc_bind

      call set_threads(int(requested))
      threads = int(max_threads(), c_int)
      openmp = merge(1_c_int, 0_c_int, openmp_enabled())
      proc_bind = proc_bind_name()
   end subroutine api_threads

   !> switch the energy quadratures' powers off (0) or on (1) in the
   !> right-hand side of a run; off only to measure their cost (studies/scene_cost.py)
   subroutine api_set_quadratures(handle, on, stat, errmsg)
      integer(c_int), intent(in) :: handle, on
      integer(c_int), intent(out) :: stat
      character(len=16384), intent(out) :: errmsg

      if (.not. valid(handle, stat, errmsg)) return
      slots(handle)%session%simulation%model%quadratures = on /= 0
   end subroutine api_set_quadratures

   !> is `handle` an open run? sets stat/errmsg if not
   logical function valid(handle, stat, errmsg)
      integer(c_int), intent(in) :: handle
      integer(c_int), intent(out) :: stat
      character(len=16384), intent(out) :: errmsg

      stat = 0
      errmsg = ""
      valid = .false.
      if (allocated(slots)) then
         if (handle >= 1 .and. handle <= size(slots)) valid = allocated(slots(handle)%session)
      end if
      if (.not. valid) then
         stat = 1
         errmsg = "no open run with this handle (closed already, or never opened)"
      end if
   end function valid
   !> read and check a case as a run would (namelist, mesh; with `build` the
   !> model and the solver too), without running it; on success its effective namelist
   subroutine api_check_case(namelist_path, build, effective, stat, errmsg)
      !> the case's namelist file
      character(len=*), intent(in) :: namelist_path
      !> also build the model and check the solver (1), or read only (0)
      integer(c_int), intent(in) :: build
      !> every key in effect, as a namelist
      character(len=65536), intent(out) :: effective
      !> 0 or an error code
      integer(c_int), intent(out) :: stat
      !> the error message
      character(len=16384), intent(out) :: errmsg
      type(error_type), allocatable :: error
      character(len=:), allocatable :: text

      effective = ""
      stat = 0
      errmsg = ""
      call check_case(namelist_path, build /= 0, text, error)
      if (allocated(error)) then
         stat = error%code
         errmsg = error%message
         return
      end if
      if (len(text) > len(effective)) then
         stat = code_internal
         errmsg = "check_case: the effective namelist is longer than "//int_text(len(effective))//" characters"
         return
      end if
      effective = text
   end subroutine api_check_case
end module pynet_api
