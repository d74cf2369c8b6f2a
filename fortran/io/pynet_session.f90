!> A run from a case file to a trajectory file, one output record at a time.
!>
!> Both doors use this: the executable loops over records printing progress;
!> the Python API advances a handle so that Python can show a progress bar and
!> react to Ctrl-C between records. Whatever stops a run, `close_session`
!> leaves a valid file holding every record written.
module pynet_session
   use, intrinsic :: iso_fortran_env, only : int64
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_internal
   use pynet_case, only : case_type, read_case, case_namelist_text
   use pynet_net_model, only : net_model, build_net_model, energy_type, entanglement_type
   use pynet_simulation, only : simulation_type
   use pynet_output, only : output_file_type
   use pynet_contact_law, only : contact_parameters
   use pynet_integrator, only : validate_controller
   use pynet_budget, only : budget_watch_type
   implicit none
   private
   public :: session_type, open_session, advance_session, close_session, check_case

   !> a run in progress
   type :: session_type
      type(case_type) :: case
      type(simulation_type) :: simulation
      type(output_file_type) :: output
      !> output records in all, and written so far
      integer :: n_records = 0, records_done = 0
      !> the state and tensions at the last record
      real(dp), allocatable :: y(:), tension(:)
      !> wall-clock start [s] and the process's CPU time then [s]
      real(dp) :: wall_start = 0.0_dp, cpu_start = 0.0_dp
      !> 'running', 'completed' or 'failed'
      character(len=:), allocatable :: status
      !> diagnosis of a failed run
      character(len=:), allocatable :: message
      !> the energy budget's drift over the records written
      type(budget_watch_type) :: budget
   end type session_type

contains

   !> read the case, build the model, create the file and write the t = 0 record
   subroutine open_session(session, namelist_path, output_path, overwrite, error)
      !> the new session
      type(session_type), intent(out) :: session
      !> the case's namelist file
      character(len=*), intent(in) :: namelist_path
      !> output file; empty = the namelist's &output file
      character(len=*), intent(in) :: output_path
      !> replace an existing output file (or the namelist's overwrite is .true.)
      logical, intent(in) :: overwrite
      !> bad case, bad mesh, file not creatable
      type(error_type), allocatable, intent(out) :: error
      integer(int64) :: count, rate

      call system_clock(count, rate)
      session%wall_start = real(count, dp)/real(rate, dp)
      call cpu_time(session%cpu_start)
      session%status = "running"
      session%message = ""
      call read_case(namelist_path, session%case, error); if (allocated(error)) return
      if (len(output_path) > 0) session%case%output%file = output_path
      associate (c => session%case)
         ! the model is built where the simulation keeps it: no copy
         associate (model => session%simulation%model)
            call build_net_model(c%mesh, c%scene, c%trigger, model, error); if (allocated(error)) return
            call add_contact(c, model)
            allocate(session%y(model%n_state()), session%tension(model%n_element))
            call model%initial_state(c%mesh%position, c%mesh%velocity, session%y)
         end associate
         call session%simulation%start_built(c%controller, c%method, session%y, c%output%t_end, error)
         if (allocated(error)) return
         session%n_records = nint(c%output%t_end/c%output%interval) + 1
         if (c%output%interval*(session%n_records - 1) < c%output%t_end*(1.0_dp - 1.0e-12_dp)) &
            & session%n_records = session%n_records + 1
         call session%output%create(c%output%file, overwrite .or. c%output%overwrite, &
            & session%simulation%model, c%mesh, trim(c%keys%scene%kind), c%method, case_namelist_text(c), &
            & c%mesh_file, c%mesh_path, c%output%write_velocity, c%output%write_tension, error)
         if (allocated(error)) return
      end associate
      call write_current(session, 0.0_dp, error)
   end subroutine open_session

   !> read and check a case as a run would, without running it: the namelist,
   !> the mesh file, and (`build`) the model built from them and the solver's knobs
   subroutine check_case(namelist_path, build, text, error)
      !> the case's namelist file
      character(len=*), intent(in) :: namelist_path
      !> also build the model and check the solver's knobs against the method;
      !> .false.: the namelist and the mesh file as read
      logical, intent(in) :: build
      !> the effective namelist (every key in effect)
      character(len=:), allocatable, intent(out) :: text
      !> what a run would refuse
      type(error_type), allocatable, intent(out) :: error
      type(case_type) :: case
      type(net_model) :: model

      call read_case(namelist_path, case, error); if (allocated(error)) return
      if (build) then
         call build_net_model(case%mesh, case%scene, case%trigger, model, error); if (allocated(error)) return
         call validate_controller(case%controller, case%method, error); if (allocated(error)) return
      end if
      text = case_namelist_text(case)
   end subroutine check_case

   !> compute and write up to `max_records` more records; stop early at the end
   subroutine advance_session(session, max_records, error)
      type(session_type), intent(inout) :: session
      !> records to add at most
      integer, intent(in) :: max_records
      !> the run failed: the file is closed with the diagnosis
      type(error_type), allocatable, intent(out) :: error
      type(error_type), allocatable :: close_error
      integer :: k

      if (session%status /= "running") then
         call fatal_error(error, "session: the run has already "//session%status, code_internal); return
      end if
      do k = 1, max_records
         if (session%records_done >= session%n_records) exit
         call session%simulation%advance_to(record_time(session, session%records_done), session%y, error)
         if (allocated(error)) then
            ! the run's own failure is the diagnosis; a close that fails after it adds nothing
            call close_session(session, error%message, close_error)
            return
         end if
         call write_current(session, record_time(session, session%records_done), error)
         if (allocated(error)) then
            ! the run's own failure is the diagnosis; a close that fails after it adds nothing
            call close_session(session, error%message, close_error)
            return
         end if
      end do
      if (session%records_done >= session%n_records) call close_session(session, "", error)
   end subroutine advance_session

   !> close the file with the run's status; an empty message means success
   !> if every record was written, otherwise "interrupted"
   subroutine close_session(session, message, error)
      type(session_type), intent(inout) :: session
      !> diagnosis of a failure, or ""
      character(len=*), intent(in) :: message
      !> the trigger times or the closing attributes did not reach the file
      !> (the file is closed all the same)
      type(error_type), allocatable, intent(out) :: error
      type(error_type), allocatable :: trigger_error
      integer(int64) :: count, rate
      real(dp) :: cpu_now

      if (session%status /= "running") return
      if (len(message) > 0) then
         session%status = "failed"
         session%message = message
      else if (session%records_done >= session%n_records) then
         session%status = "completed"
      else
         session%status = "interrupted"
         session%message = "the run was stopped before t_end"
      end if
      call system_clock(count, rate)
      call cpu_time(cpu_now)
      ! the file is finished and closed even if the trigger times failed: the
      ! first failure is reported
      call session%output%write_trigger_times(session%simulation%fired_time, trigger_error)
      call session%output%finish(session%status, session%message, session%simulation%integrator%stats, &
         & real(count, dp)/real(rate, dp) - session%wall_start, cpu_now - session%cpu_start, &
         & session%simulation%integrator%t, &
         & session%budget%relative_closure(), session%budget%warning(), error)
      if (allocated(trigger_error)) call move_alloc(trigger_error, error)
   end subroutine close_session

   !> time of record k (0-based); the last record is at t_end
   pure real(dp) function record_time(session, k) result(t)
      type(session_type), intent(in) :: session
      integer, intent(in) :: k

      t = min(k*session%case%output%interval, session%case%output%t_end)
   end function record_time

   !> diagnostics of the current state, appended to the file
   subroutine write_current(session, t, error)
      type(session_type), intent(inout) :: session
      real(dp), intent(in) :: t
      type(error_type), allocatable, intent(out) :: error
      type(energy_type) :: energy
      type(entanglement_type) :: entanglement
      integer :: crossings

      associate (model => session%simulation%model)
         if (session%case%output%write_tension) call model%tensions(session%y, session%tension)
         energy = model%energies(t, session%y)
         entanglement = model%entanglement(t, session%y)
      end associate
      ! the file holds the crossings of each interval between records, by
      ! when they happened (a step may span several records)
      crossings = session%simulation%take_crossings(t)
      if (session%records_done + 1 >= session%n_records) &
         & crossings = crossings + session%simulation%take_crossings(huge(1.0_dp))
      call session%output%write_record(t, session%y, session%tension, energy, &
         & session%simulation%integrator%stats, error, entanglement, crossings)
      if (allocated(error)) return
      call session%budget%observe(t, energy)
      session%records_done = session%records_done + 1
      if (any(session%simulation%fired)) call session%output%write_trigger_times(session%simulation%fired_time, &
         & error)
   end subroutine write_current

   !> contact between the elements (&contact), and the watch for chords
   !> passing through each other: with contact it takes back a step through
   !> which chords passed; without, it counts them (&output crossings)
   subroutine add_contact(case, model)
      type(case_type), intent(in) :: case
      type(net_model), intent(inout) :: model
      type(contact_parameters) :: law

      associate (contact => case%keys%contact)
         if (contact%enabled) then
            law%thickness = contact%thickness
            ! one thickness for the law: 0 takes the thickest tether's diameter
            if (law%thickness == 0.0_dp .and. size(case%mesh%diameter) > 0) law%thickness = maxval(case%mesh%diameter)
            law%stiffness = contact%stiffness
            law%damping = contact%damping
            law%friction = contact%friction
            law%slip_speed = contact%slip_speed
            call model%enable_contact(law, contact%skin, contact%tangle_time)
         end if
         if (contact%enabled .or. case%keys%output%crossings) call model%watch_crossings()
      end associate
   end subroutine add_contact
end module pynet_session
