!> The trajectory file: one writer for the executable and for Python.
!>
!> A netCDF file following CF-1.8 (cfchecks finds no error and no warning in
!> it: tests/test_cf.py): a `time` record dimension in seconds since the
!> launch, CF's trajectory feature type with one trajectory per node, every
!> variable with `units` and `long_name`, the input namelist and the
!> solver's statistics as global attributes. Records are written and synced as
!> the run goes, so a run that stops midway (error or kill) leaves a valid
!> file with every complete record; the `status` attribute says how it ended.
!>
!> Why the classic CDF-5 format and not netCDF-4/HDF5: a kill inside an HDF5
!> write can leave its metadata torn, and HDF5 locks a file being written
!> against readers. A classic file is a header and records appended after
!> it; the record count in the header is written only when a record's data
!> is on disk, so a kill at any moment leaves the records counted so far,
!> and readers may open a run in progress. The file is created under a
!> temporary name and renamed once its schema and static data are written,
!> so the final name never holds a half-made file.
module pynet_output
   use netcdf
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_io
   use pynet_net_model, only : net_model, energy_type, entanglement_type
   use pynet_net_data, only : to_columns
   use pynet_mesh, only : mesh_type
   use pynet_integrator, only : integrator_stats
   use pynet_version, only : pynet_version_string
   use, intrinsic :: iso_c_binding, only : c_int, c_char, c_null_char
   implicit none
   private
   public :: output_file_type

   interface
      !> C's rename(3): atomic replacement of the final name on POSIX
      integer(c_int) function c_rename(old_path, new_path) bind(c, name="rename")
         import :: c_int, c_char
         character(kind=c_char), intent(in) :: old_path(*), new_path(*)
      end function c_rename
      !> POSIX getpid(2)
      integer(c_int) function c_getpid() bind(c, name="getpid")
         import :: c_int
      end function c_getpid
      !> POSIX link(2): a second name for a file, refused if that name exists
      integer(c_int) function c_link(old_path, new_path) bind(c, name="link")
         import :: c_int, c_char
         character(kind=c_char), intent(in) :: old_path(*), new_path(*)
      end function c_link
      !> C's remove(3)
      integer(c_int) function c_remove(file_path) bind(c, name="remove")
         import :: c_int, c_char
         character(kind=c_char), intent(in) :: file_path(*)
      end function c_remove
   end interface

   !> header space kept free at creation, so that the statistics added when
   !> the run ends fit without moving the data (the header is then rewritten
   !> in place, in one write: see `io_buffer_bytes`)
   integer, parameter :: header_reserve_bytes = 65536
   !> netCDF-C's I/O page (256 KiB): larger than any header we write, so that a
   !> header rewrite reaches the disk in one write call, which a kill cannot
   !> tear. Not larger: netCDF-C writes a whole page (two at most) per sync,
   !> and at 4 MiB each record's sync rewrote the first 8 MiB of the file.
   integer, parameter :: io_buffer_bytes = 262144
   !> suffix of the file while it is being created, followed by the process id:
   !> two processes writing the same output (a restarted sweep while a
   !> cancelled task still runs) each write their own file, and the last
   !> rename wins with a complete one
   character(len=*), parameter :: partial_suffix = ".partial-"

   character(len=*), parameter :: paper_reference = "Study on launch scheme of space-net capturing "// &
      & "system, PLOS ONE 12(8): e0183770 (2017), doi:10.1371/journal.pone.0183770"

   !> CF time units: seconds since the launch, which CF can only say as seconds
   !> since a date. A simulated deployment has no calendar date, so the date is
   !> nominal: 2000-01-01 00:00:00 (the J2000 year, a date every calendar
   !> library holds). The values stay seconds from t = 0; a reader who knows
   !> the real launch date may change this attribute and nothing else.
   character(len=*), parameter :: time_units = "seconds since 2000-01-01 00:00:00"
   !> the calendar of `time_units`: CF's default, spelled out as CF asks
   character(len=*), parameter :: time_calendar = "standard"

   !> an open trajectory file
   type :: output_file_type
      integer :: ncid = -1
      integer :: record = 0
      !> the file's final name, once it has it
      character(len=:), allocatable :: path
      logical :: with_velocity = .true., with_tension = .true.
      integer, private :: time_id, position_id, velocity_id, tension_id
      !> one record's positions or velocities as the file's (3, n_node)
      real(dp), allocatable, private :: columns(:, :)
      integer, private :: kinetic_id, elastic_id, gravity_id, damping_id, air_id, input_id, frame_id
      integer, private :: accepted_id, rejected_id, rhs_id, trigger_time_id = -1
      !> the entanglement indexes (with contact) and the crossings (with
      !> contact or the crossing watch): only what the run models is written
      logical :: with_contact = .false., with_crossings = .false.
      integer, private :: pairs_id, clusters_id, share_id, lasting_id, longest_id, crossings_id
   contains
      procedure :: create
      procedure :: write_record
      procedure :: write_trigger_times
      procedure :: finish
   end type output_file_type

contains

   !> create the file, define the schema, write the static node and element data
   subroutine create(self, path, overwrite, model, mesh, scene_name, method, namelist_text, mesh_file, &
         & mesh_path, with_velocity, with_tension, error)
      class(output_file_type), intent(inout) :: self
      !> file to create
      character(len=*), intent(in) :: path
      !> replace an existing file
      logical, intent(in) :: overwrite
      !> the built model (masses, damping coefficients)
      type(net_model), intent(in) :: model
      !> the mesh as read (materials, hold groups)
      type(mesh_type), intent(in) :: mesh
      !> scene kind and integrator names
      character(len=*), intent(in) :: scene_name, method
      !> the effective input namelist, the mesh file name (as given and as opened)
      character(len=*), intent(in) :: namelist_text, mesh_file, mesh_path
      !> which optional variables to write
      logical, intent(in) :: with_velocity, with_tension
      !> the file cannot be created
      type(error_type), allocatable, intent(out) :: error
      integer :: stat, mode, time_dim, node_dim, element_dim, spatial_dim, end_dim, coefficient_dim
      integer :: trigger_dim, varid, static_id(15), old_fill, buffer_bytes, node_id
      logical :: exists
      character(len=:), allocatable :: partial
      character(len=16) :: pid_text

      inquire(file=path, exist=exists)
      if (exists .and. .not. overwrite) then
         call fatal_error(error, "output: file '"//path//"' exists; set overwrite = .true. in &output "// &
            & "(or pass --overwrite / overwrite=True) to replace it", code_io)
         return
      end if
      write(pid_text, '(i0)') c_getpid()
      partial = path//partial_suffix//trim(pid_text)
      mode = ior(nf90_64bit_data, nf90_clobber)
      buffer_bytes = io_buffer_bytes
      stat = nf90_create(partial, mode, self%ncid, chunksize=buffer_bytes)
      if (stat /= nf90_noerr) then
         call fatal_error(error, "output: cannot create '"//partial//"': "// &
            & trim(nf90_strerror(stat)), code_io)
         return
      end if
      self%with_velocity = with_velocity
      self%with_tension = with_tension .and. model%n_element > 0
      self%record = 0

      associate (ncid => self%ncid)
         call check(nf90_def_dim(ncid, "time", nf90_unlimited, time_dim))
         call check(nf90_def_dim(ncid, "node", model%n_node, node_dim))
         ! a classic file reads a zero-length dimension as a second record
         ! dimension: a net without elements has no element dimension at all
         if (model%n_element > 0) call check(nf90_def_dim(ncid, "element", model%n_element, element_dim))
         call check(nf90_def_dim(ncid, "spatial", 3, spatial_dim))
         call check(nf90_def_dim(ncid, "end", 2, end_dim))
         call check(nf90_def_dim(ncid, "coefficient", 4, coefficient_dim))

         call put_global("Conventions", "CF-1.8")
         call put_global("title", "pynet space-net deployment trajectory")
         call put_global("source", "pynet "//pynet_version_string)
         call put_global("references", paper_reference)
         call put_global("featureType", "trajectory")
         call put_global("scene", scene_name)
         call put_global("integrator", method)
         call put_global("mesh_file", mesh_file)
         call put_global("input_namelist", namelist_text)
         call put_global("node_index_base", "0")
         call put_global("status", "running")
         call copy_mesh_attributes()

         self%time_id = define("time", nf90_double, [time_dim], time_units, "time since the start of the launch")
         call check(nf90_put_att(ncid, self%time_id, "standard_name", "time"))
         call check(nf90_put_att(ncid, self%time_id, "calendar", time_calendar))
         call check(nf90_put_att(ncid, self%time_id, "axis", "T"))
         call check(nf90_put_att(ncid, self%time_id, "comment", "t = 0 is the launch; the reference date is "// &
            & "nominal (a simulated deployment has no calendar date)"))
         ! CF's trajectory feature type, orthogonal multidimensional form: one
         ! trajectory per node, all sampled at the shared `time`, this variable
         ! naming each (CF-1.8 section 9.3.1, H.4.1)
         node_id = define("node", nf90_int, [node_dim], "1", "node number, counted from 0: the trajectory of each node")
         call check(nf90_put_att(ncid, node_id, "cf_role", "trajectory_id"))
         self%position_id = define("position", nf90_double, [spatial_dim, node_dim, time_dim], "m", &
            & "node position (canister frame; orbit: relative to the reference point)")
         if (with_velocity) then
            self%velocity_id = define("velocity", nf90_double, [spatial_dim, node_dim, time_dim], "m s-1", &
               & "node velocity")
         end if
         if (self%with_tension) then
            self%tension_id = define("tension", nf90_double, [element_dim, time_dim], "N", &
               & "element tension (clamped at >= 0)")
         end if
         self%kinetic_id = define("energy_kinetic", nf90_double, [time_dim], "J", &
            & "kinetic energy relative to the frame")
         self%elastic_id = define("energy_elastic", nf90_double, [time_dim], "J", &
            & "elastic energy stored in taut elements")
         self%gravity_id = define("energy_gravity", nf90_double, [time_dim], "J", &
            & "gravitational potential energy (ground: -m g.r; orbit: tidal potential of the frame)")
         self%damping_id = define("energy_damping", nf90_double, [time_dim], "J", &
            & "energy dissipated by tether damping since t = 0")
         self%air_id = define("energy_air", nf90_double, [time_dim], "J", &
            & "work done by air on the system since t = 0 (negative when air takes energy)")
         self%input_id = define("energy_input", nf90_double, [time_dim], "J", &
            & "kinetic energy given by launch triggers since t = 0 (bullets fired)")
         self%frame_id = define("energy_frame", nf90_double, [time_dim], "J", &
            & "work done by the orbit frame's time-varying tidal field since t = 0 (0 off orbit)")
         self%accepted_id = define("steps_accepted", nf90_int, [time_dim], "1", &
            & "integrator steps accepted since t = 0")
         self%rejected_id = define("steps_rejected", nf90_int, [time_dim], "1", &
            & "integrator steps rejected since t = 0")
         self%rhs_id = define("rhs_evaluations", nf90_int, [time_dim], "1", &
            & "right-hand-side evaluations since t = 0")
         call define_entanglement(time_dim)

         static_id(1) = define("node_mass", nf90_double, [node_dim], "kg", &
            & "lumped node mass: half of each element's mass plus the point mass")
         static_id(2) = define("node_point_mass", nf90_double, [node_dim], "kg", "point mass on the node (bullet, cap)")
         static_id(3) = define("node_drag_area", nf90_double, [node_dim], "m2", "bluff-body drag area Cd*A of the node")
         static_id(4) = define("node_hold_group", nf90_int, [node_dim], "1", &
            & "0 free; k > 0 held until trigger k fires; -1 held for the whole run; -2 stowed until pulled")
         static_id(5) = define("node_release_velocity", nf90_double, [spatial_dim, node_dim], "m s-1", &
            & "velocity set on a held node when its trigger fires")
         if (model%n_element > 0) then
            static_id(6) = define("element_node", nf90_int, [end_dim, element_dim], "1", &
               & "end nodes of each element, counted from 0")
            static_id(7) = define("element_rest_length", nf90_double, [element_dim], "m", "element rest length")
            static_id(8) = define("element_diameter", nf90_double, [element_dim], "m", "tether diameter")
            static_id(9) = define("element_density", nf90_double, [element_dim], "kg m-3", "tether material density")
            static_id(10) = define("element_modulus", nf90_double, [element_dim], "Pa", &
               & "Young's modulus in the damping term")
            static_id(11) = define("element_stress_coefficients", nf90_double, [coefficient_dim, element_dim], "Pa", &
               & "stress polynomial sigma = c1 e + c2 e^2 + c3 e^3 + c4 e^4")
            static_id(12) = define("element_damping_ratio", nf90_double, [element_dim], "1", "damping ratio zeta")
            static_id(13) = define("element_damping_coefficient", nf90_double, [element_dim], "N s m-1", &
               & "damping coefficient 2 zeta sqrt(lambda E A)")
         end if
         if (size(model%trigger) > 0) then
            call check(nf90_def_dim(ncid, "trigger", size(model%trigger), trigger_dim))
            self%trigger_time_id = define("trigger_time", nf90_double, [trigger_dim], "s", &
               & "time at which each trigger fired; -1 if it has not")
         end if
         ! every value is written, so netCDF's prefill of each new record is wasted work
         call check(nf90_set_fill(ncid, nf90_nofill, old_fill))
         call check(nf90_enddef(ncid, h_minfree=header_reserve_bytes))
         call check(nf90_put_var(ncid, node_id, [(varid - 1, varid = 1, model%n_node)]))
         call check(nf90_put_var(ncid, static_id(1), model%node_mass))
         call check(nf90_put_var(ncid, static_id(2), mesh%point_mass))
         call check(nf90_put_var(ncid, static_id(3), mesh%drag_area))
         call check(nf90_put_var(ncid, static_id(4), mesh%hold_group))
         call check(nf90_put_var(ncid, static_id(5), mesh%release_velocity))
         if (model%n_element > 0) then
            call check(nf90_put_var(ncid, static_id(6), mesh%element_node - 1))
            call check(nf90_put_var(ncid, static_id(7), mesh%rest_length))
            call check(nf90_put_var(ncid, static_id(8), mesh%diameter))
            call check(nf90_put_var(ncid, static_id(9), mesh%density))
            call check(nf90_put_var(ncid, static_id(10), mesh%modulus))
            call check(nf90_put_var(ncid, static_id(11), mesh%stress_coefficients))
            call check(nf90_put_var(ncid, static_id(12), mesh%damping_ratio))
            call check(nf90_put_var(ncid, static_id(13), model%damping_coefficient))
         end if
         if (self%trigger_time_id >= 0) call check(nf90_put_var(ncid, self%trigger_time_id, &
            & [(-1.0_dp, varid = 1, size(model%trigger))]))
         call check(nf90_sync(ncid))
      end associate
      if (.not. allocated(error)) call claim(error)
      if (.not. allocated(error)) self%path = path
      if (allocated(error)) then
         ! a file that never got its final name holds nothing of value
         stat = nf90_close(self%ncid)
         stat = c_remove(partial//c_null_char)
         self%ncid = -1
      end if

   contains

      !> give the complete file its final name. Replacing: rename, atomic. Not
      !> replacing: link, which refuses an existing name, then drop the partial
      !> name: the existence check above and a rename raced, and two runs
      !> started together on one new name both 'won', one replacing the other.
      subroutine claim(error)
         type(error_type), allocatable, intent(out) :: error
         logical :: taken

         if (overwrite) then
            if (c_rename(partial//c_null_char, path//c_null_char) /= 0) &
               & call fatal_error(error, "output: cannot rename '"//partial//"' to '"//path//"'", code_io)
            return
         end if
         if (c_link(partial//c_null_char, path//c_null_char) == 0) then
            stat = c_remove(partial//c_null_char)
            return
         end if
         inquire(file=path, exist=taken)
         if (taken) then
            call fatal_error(error, "output: file '"//path//"' exists; set overwrite = .true. in &output "// &
               & "(or pass --overwrite / overwrite=True) to replace it", code_io)
         else if (c_rename(partial//c_null_char, path//c_null_char) /= 0) then
            ! a file system without hard links: the rename, as before
            call fatal_error(error, "output: cannot rename '"//partial//"' to '"//path//"'", code_io)
         end if
      end subroutine claim

      !> the entanglement indexes (docs/contact.md), with contact, and the
      !> crossings, with contact (prevented) or the crossing watch (occurred)
      subroutine define_entanglement(time_dim)
         integer, intent(in) :: time_dim
         character(len=32) :: tau_text

         self%with_contact = model%has_contact
         self%with_crossings = model%watches_crossings
         if (self%with_contact) then
            self%pairs_id = define("pairs_in_contact", nf90_int, [time_dim], "1", &
               & "element pairs sharing no node whose chords are closer than the contact thickness")
            self%clusters_id = define("contact_clusters", nf90_int, [time_dim], "1", &
               & "contact clusters: connected groups of elements joined by pairs in contact")
            self%share_id = define("contact_node_share", nf90_double, [time_dim], "1", &
               & "share of the nodes that are an end of an element in a contact cluster")
            tau_text = short_decimal(model%contact%tangle_time)
            self%lasting_id = define("lasting_contacts", nf90_int, [time_dim], "1", &
               & "element pairs in contact without a break for at least the tangle time (lasting tangles)")
            call check(nf90_put_att(self%ncid, self%lasting_id, "comment", "tangle time "//trim(adjustl(tau_text))// &
               & " s (&contact tangle_time); without a break: in contact at every integrator step kept"))
            self%longest_id = define("longest_contact", nf90_double, [time_dim], "s", &
               & "longest unbroken contact among the pairs in contact")
         end if
         if (self%with_crossings) then
            if (self%with_contact) then
               self%crossings_id = define("crossings_prevented", nf90_int, [time_dim], "1", &
                  & "element pairs whose chords would have passed through each other in a step, "// &
                  & "which was taken again shorter (contact on), since the previous record")
            else
               self%crossings_id = define("crossings_occurred", nf90_int, [time_dim], "1", &
                  & "element pairs whose chords passed through each other (contact off), since the previous record")
            end if
            call check(nf90_put_att(self%ncid, self%crossings_id, "comment", "a count over the interval from the "// &
               & "previous record to this one (0 at t = 0); the run's total is the sum over the records"))
         end if
      end subroutine define_entanglement

      !> the mesh file's own global attributes (net construction, launch
      !> parameters) travel into the trajectory file, except the generic ones
      subroutine copy_mesh_attributes()
         integer :: mesh_id, n_attributes, k, status
         character(len=nf90_max_name) :: name

         if (nf90_open(mesh_path, nf90_nowrite, mesh_id) /= nf90_noerr) return
         status = nf90_inquire(mesh_id, nAttributes=n_attributes)
         do k = 1, n_attributes
            status = nf90_inq_attname(mesh_id, nf90_global, k, name)
            select case (trim(name))
            case ("Conventions", "title", "node_index_base", "source", "history", "references")
               cycle
            end select
            status = nf90_copy_att(mesh_id, nf90_global, trim(name), self%ncid, nf90_global)
         end do
         status = nf90_close(mesh_id)
      end subroutine copy_mesh_attributes

      integer function define(name, xtype, dims, units, long_name) result(id)
         character(len=*), intent(in) :: name, units, long_name
         integer, intent(in) :: xtype, dims(:)

         id = -1
         if (allocated(error)) return
         call check(nf90_def_var(self%ncid, name, xtype, dims, id))
         call check(nf90_put_att(self%ncid, id, "units", units))
         call check(nf90_put_att(self%ncid, id, "long_name", long_name))
      end function define

      subroutine put_global(name, text)
         character(len=*), intent(in) :: name, text

         call check(nf90_put_att(self%ncid, nf90_global, name, text))
      end subroutine put_global

      subroutine check(status)
         integer, intent(in) :: status

         if (status /= nf90_noerr .and. .not. allocated(error)) then
            call fatal_error(error, "output: writing '"//path//"' failed: "//trim(nf90_strerror(status)), code_io)
         end if
      end subroutine check
   end subroutine create

   !> a positive number as a short decimal for a description: 0.1, 0.045,
   !> 2.5; scientific notation outside [1e-4, 1e6)
   pure function short_decimal(value) result(text)
      real(dp), intent(in) :: value
      character(len=32) :: text
      integer :: last

      if (value >= 1.0e-4_dp .and. value < 1.0e6_dp) then
         write(text, '(f0.8)') value
         text = adjustl(text)
         if (text(1:1) == ".") text = "0"//text
         last = len_trim(text)
         do while (text(last:last) == "0")
            text(last:last) = " "
            last = last - 1
         end do
         if (text(last:last) == ".") text(last + 1:last + 1) = "0"
      else
         write(text, '(es12.5)') value
         text = adjustl(text)
      end if
   end function short_decimal

   !> append one record and flush it to disk
   subroutine write_record(self, t, y, tension, energy, stats, error, entanglement, crossings)
      class(output_file_type), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> state (positions, velocities, quadratures)
      real(dp), intent(in) :: y(:)
      !> element tensions [N]
      real(dp), intent(in) :: tension(:)
      !> energies [J]
      type(energy_type), intent(in) :: energy
      !> solver counters so far
      type(integrator_stats), intent(in) :: stats
      !> the write failed
      type(error_type), allocatable, intent(out) :: error
      !> the entanglement indexes at t (written with contact)
      type(entanglement_type), intent(in), optional :: entanglement
      !> crossings since the previous record (written with contact or the crossing watch)
      integer, intent(in), optional :: crossings
      integer :: n, r

      n = (size(y) - 3)/6
      r = self%record + 1
      if (.not. allocated(self%columns)) allocate(self%columns(3, n))
      associate (ncid => self%ncid)
         ! the state's blocks are (n, 3); the file's are (3, n) per record
         call to_columns(n, y(1:3*n), self%columns)
         call check(nf90_put_var(ncid, self%position_id, self%columns, start=[1, 1, r], count=[3, n, 1]))
         if (self%with_velocity) then
            call to_columns(n, y(3*n + 1:6*n), self%columns)
            call check(nf90_put_var(ncid, self%velocity_id, self%columns, start=[1, 1, r], count=[3, n, 1]))
         end if
         if (self%with_tension .and. size(tension) > 0) call check(nf90_put_var(ncid, self%tension_id, &
            & tension, start=[1, r], count=[size(tension), 1]))
         call check(nf90_put_var(ncid, self%kinetic_id, energy%kinetic, start=[r]))
         call check(nf90_put_var(ncid, self%elastic_id, energy%elastic, start=[r]))
         call check(nf90_put_var(ncid, self%gravity_id, energy%gravity, start=[r]))
         call check(nf90_put_var(ncid, self%damping_id, energy%damping, start=[r]))
         call check(nf90_put_var(ncid, self%air_id, energy%air, start=[r]))
         call check(nf90_put_var(ncid, self%input_id, energy%input, start=[r]))
         call check(nf90_put_var(ncid, self%frame_id, energy%frame, start=[r]))
         call check(nf90_put_var(ncid, self%accepted_id, stats%n_accepted, start=[r]))
         call check(nf90_put_var(ncid, self%rejected_id, stats%n_rejected, start=[r]))
         call check(nf90_put_var(ncid, self%rhs_id, stats%n_rhs, start=[r]))
         if (self%with_contact) then
            if (present(entanglement)) then
               call check(nf90_put_var(ncid, self%pairs_id, entanglement%pairs_in_contact, start=[r]))
               call check(nf90_put_var(ncid, self%clusters_id, entanglement%clusters, start=[r]))
               call check(nf90_put_var(ncid, self%share_id, entanglement%node_share, start=[r]))
               call check(nf90_put_var(ncid, self%lasting_id, entanglement%lasting_pairs, start=[r]))
               call check(nf90_put_var(ncid, self%longest_id, entanglement%longest_contact, start=[r]))
            else
               call fatal_error(error, "output: a record of a run with contact needs its entanglement indexes", &
                  & code_io)
            end if
         end if
         if (self%with_crossings) then
            if (present(crossings)) then
               call check(nf90_put_var(ncid, self%crossings_id, crossings, start=[r]))
            else if (.not. allocated(error)) then
               call fatal_error(error, "output: a record of a run watching crossings needs its crossing count", &
                  & code_io)
            end if
         end if
         ! time last: a reader that sees the time sees the whole record
         call check(nf90_put_var(ncid, self%time_id, t, start=[r]))
         call check(nf90_sync(ncid))
      end associate
      if (.not. allocated(error)) self%record = r

   contains

      subroutine check(status)
         integer, intent(in) :: status

         if (status /= nf90_noerr .and. .not. allocated(error)) then
            call fatal_error(error, "output: writing record failed: "//trim(nf90_strerror(status)), code_io)
         end if
      end subroutine check
   end subroutine write_record

   !> record the times at which the triggers fired (-1: not fired)
   subroutine write_trigger_times(self, times, error)
      class(output_file_type), intent(inout) :: self
      !> time each trigger fired [s], -1 if it has not
      real(dp), intent(in) :: times(:)
      !> the write failed
      type(error_type), allocatable, intent(out) :: error

      if (self%trigger_time_id < 0 .or. size(times) == 0) return
      call check(nf90_put_var(self%ncid, self%trigger_time_id, times))
      if (allocated(error)) return
      call check(nf90_sync(self%ncid))

   contains

      subroutine check(status)
         integer, intent(in) :: status

         if (status /= nf90_noerr .and. .not. allocated(error)) then
            call fatal_error(error, "output: writing the trigger times failed: "//trim(nf90_strerror(status)), &
               & code_io)
         end if
      end subroutine check
   end subroutine write_trigger_times

   !> write how the run ended and its statistics, then close
   subroutine finish(self, status, message, stats, wall_time, cpu_time, t_reached, energy_closure, warning, error)
      class(output_file_type), intent(inout) :: self
      !> 'completed' or 'failed'
      character(len=*), intent(in) :: status
      !> diagnosis when failed, else empty
      character(len=*), intent(in) :: message
      !> solver counters
      type(integrator_stats), intent(in) :: stats
      !> wall time of the run [s]
      real(dp), intent(in) :: wall_time
      !> CPU time of the process (all its threads) while the run was open [s]
      real(dp), intent(in) :: cpu_time
      !> time reached by the integrator [s]
      real(dp), intent(in) :: t_reached
      !> worst energy-budget drift relative to the largest kinetic + elastic energy
      real(dp), intent(in) :: energy_closure
      !> what the reader should know about a completed run, or ""
      character(len=*), intent(in) :: warning
      !> the first nf90 call that failed; the file is closed all the same
      type(error_type), allocatable, intent(out) :: error
      integer :: stat, ncid
      logical :: failed

      if (self%ncid < 0) return
      ! every call is made even after one failed: the file must be closed,
      ! and the later attributes may still reach it
      call check(nf90_redef(self%ncid))
      call check(nf90_put_att(self%ncid, nf90_global, "status", status))
      call check(nf90_put_att(self%ncid, nf90_global, "status_message", message))
      call check(nf90_put_att(self%ncid, nf90_global, "steps_accepted", stats%n_accepted))
      call check(nf90_put_att(self%ncid, nf90_global, "steps_rejected", stats%n_rejected))
      call check(nf90_put_att(self%ncid, nf90_global, "rhs_evaluations", stats%n_rhs))
      call check(nf90_put_att(self%ncid, nf90_global, "linear_iterations", stats%n_linear))
      call check(nf90_put_att(self%ncid, nf90_global, "last_step_s", stats%h_last))
      call check(nf90_put_att(self%ncid, nf90_global, "wall_time_s", wall_time))
      call check(nf90_put_att(self%ncid, nf90_global, "cpu_time_s", cpu_time))
      call check(nf90_put_att(self%ncid, nf90_global, "t_reached_s", t_reached))
      call check(nf90_put_att(self%ncid, nf90_global, "energy_closure", energy_closure))
      if (len(warning) > 0) call check(nf90_put_att(self%ncid, nf90_global, "warning", warning))
      stat = nf90_enddef(self%ncid)
      failed = stat /= nf90_noerr
      call check(stat)
      stat = nf90_close(self%ncid)
      failed = stat /= nf90_noerr .or. failed
      call check(stat)
      self%ncid = -1
      ! A write that failed (disk full, file-size limit) leaves a dirty page
      ! netCDF-C cannot flush, and the header with the status went down with
      ! it: the file said 'running'. The header as last synced is valid and
      ! has room (header_reserve_bytes), so open the file again and rewrite it
      ! in place: that needs no new blocks. The close is reported failed all
      ! the same: the statistics did not reach the file. This repair is best
      ! effort: its own statuses are not reported, the first failure is.
      if (failed .and. allocated(self%path)) then
         if (nf90_open(self%path, nf90_write, ncid) /= nf90_noerr) return
         stat = nf90_redef(ncid)
         stat = nf90_put_att(ncid, nf90_global, "status", status)
         stat = nf90_put_att(ncid, nf90_global, "status_message", message)
         stat = nf90_put_att(ncid, nf90_global, "t_reached_s", t_reached)
         stat = nf90_enddef(ncid)
         stat = nf90_close(ncid)
         ! the record being written when the write failed counts in the
         ! header's record count (its first variable raised it, and the header
         ! at the file's start could still be written) but its data is lost:
         ! count only the records that were complete
         call set_record_count(self%path, self%record)
      end if

   contains

      subroutine check(status)
         integer, intent(in) :: status

         if (status /= nf90_noerr .and. .not. allocated(error)) then
            call fatal_error(error, "output: closing '"//self%path//"' failed: "//trim(nf90_strerror(status)), &
               & code_io)
         end if
      end subroutine check
   end subroutine finish

   !> rewrite the record count of a closed classic-format file in place: the
   !> big-endian integer after the 4-byte magic, 8 bytes in CDF-5 (64-bit
   !> data) and 4 in CDF-1/2. netCDF has no call that lowers it.
   subroutine set_record_count(path, records)
      use, intrinsic :: iso_fortran_env, only : int8, int64
      !> the file, closed
      character(len=*), intent(in) :: path
      !> complete records
      integer, intent(in) :: records
      integer(int8) :: magic(4), bytes(8)
      integer :: unit, stat, width, k
      integer(int64) :: value, byte

      open(newunit=unit, file=path, access="stream", form="unformatted", status="old", action="readwrite", &
         & iostat=stat)
      if (stat /= 0) return
      read(unit, pos=1, iostat=stat) magic
      if (stat == 0 .and. magic(1) == ichar("C", int8) .and. magic(2) == ichar("D", int8) &
         & .and. magic(3) == ichar("F", int8)) then
         width = merge(8, 4, magic(4) == 5_int8)
         value = int(records, int64)
         do k = width, 1, -1
            byte = iand(value, 255_int64)
            if (byte > 127) byte = byte - 256  ! the byte's bits in a signed int8
            bytes(k) = int(byte, int8)
            value = ishft(value, -8)
         end do
         write(unit, pos=5, iostat=stat) bytes(1:width)
      end if
      close(unit, iostat=stat)
   end subroutine set_record_count
end module pynet_output
