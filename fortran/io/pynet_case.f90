!> A case: everything a run needs, read from a namelist file and the mesh
!> file it names. The namelist groups and their keys are documented in
!> docs/namelist.md; the defaults are those of the declarations below.
module pynet_case
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_io
   use pynet_text, only : real_text, int_text
   use pynet_scene, only : scene_type, trigger_type, scene_kind_id, standard_gravity, earth_mu, &
      & default_orbit_radius
   use pynet_integrator, only : controller_type, is_method, method_names
   use pynet_mesh, only : mesh_type
   use pynet_mesh_file, only : read_mesh_file, material_type
   use pynet_namelist_text, only : group_start, group_end, key_real, key_reals, key_int, key_ints, &
      & key_logical, key_string
   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite
   implicit none
   private
   public :: case_type, output_options, read_case, case_namelist_text, max_triggers

   !> most triggers a namelist can define
   integer, parameter :: max_triggers = 16
   integer, parameter :: path_length = 4096
   !> a vector element the namelist did not set (no one writes -huge as a value)
   real(dp), parameter :: unset = -huge(1.0_dp)

   !> what is written and when
   type :: output_options
      !> NetCDF file to write
      character(len=:), allocatable :: file
      !> end time of the run [s]
      real(dp) :: t_end = 1.0_dp
      !> time between output records [s]
      real(dp) :: interval = 0.01_dp
      !> write node velocities
      logical :: write_velocity = .true.
      !> write element tensions
      logical :: write_tension = .true.
      !> replace an existing output file
      logical :: overwrite = .false.
   end type output_options

   !> a whole case
   type :: case_type
      type(scene_type) :: scene
      type(mesh_type) :: mesh
      type(trigger_type), allocatable :: trigger(:)
      type(controller_type) :: controller
      !> integrator name
      character(len=:), allocatable :: method
      type(output_options) :: output
      !> the mesh file as given and as opened
      character(len=:), allocatable :: mesh_file, mesh_path
      !> the &tether material (elements the mesh file leaves unset)
      type(material_type) :: material
   end type case_type

contains

   !> read a namelist file and its mesh file into a validated case
   subroutine read_case(path, case, error)
      !> namelist file
      character(len=*), intent(in) :: path
      !> the case
      type(case_type), intent(out) :: case
      !> unreadable file, unknown key, bad value, bad mesh
      type(error_type), allocatable, intent(out) :: error

      ! &scene (strings in buffers as long as a path: a value is checked whole,
      ! where a 16-character buffer cut 'orbit           junk' to 'orbit')
      character(len=path_length) :: kind
      real(dp) :: gravity(3), air_density, wind(3), mu, orbit_radius
      ! &mesh
      character(len=path_length) :: file
      ! &tether
      real(dp) :: density, modulus, damping_ratio, stress_coefficients(4)
      ! &launch
      integer :: trigger_node(max_triggers)
      real(dp) :: trigger_axis(3, max_triggers), trigger_distance(max_triggers)
      ! &solver
      character(len=path_length) :: method
      real(dp) :: rtol, atol, safety, fac_min, fac_max, beta, h_init, h_max, energy_atol
      integer :: max_steps
      ! &output
      real(dp) :: t_end, interval
      logical :: write_velocity, write_tension, overwrite

      namelist /scene/ kind, gravity, air_density, wind, mu, orbit_radius
      namelist /mesh/ file
      namelist /tether/ density, modulus, damping_ratio, stress_coefficients
      namelist /launch/ trigger_node, trigger_axis, trigger_distance
      namelist /solver/ method, rtol, atol, safety, fac_min, fac_max, beta, h_init, h_max, max_steps, energy_atol
      namelist /output/ file, t_end, interval, write_velocity, write_tension, overwrite

      type(material_type) :: material
      type(controller_type) :: defaults
      character(len=path_length) :: mesh_file
      character(len=512) :: message
      integer :: unit, stat, k, n_trigger

      ! vectors start as `unset` so that one given with too few values is
      ! caught (the namelist read pads it silently); unset ones take their defaults
      kind = "vacuum"
      gravity = unset
      air_density = 1.225_dp
      wind = unset
      mu = earth_mu
      orbit_radius = default_orbit_radius
      density = 1440.0_dp
      modulus = 200.0e9_dp
      damping_ratio = 0.1_dp
      stress_coefficients = unset
      trigger_node = -1
      trigger_axis = unset
      trigger_distance = 0.0_dp
      method = "dopri5"
      rtol = defaults%rtol
      atol = defaults%atol
      safety = defaults%safety
      fac_min = defaults%fac_min
      fac_max = defaults%fac_max
      beta = defaults%beta
      h_init = defaults%h_init
      h_max = defaults%h_max
      max_steps = defaults%max_steps
      energy_atol = defaults%energy_atol
      t_end = 1.0_dp
      interval = 0.01_dp
      write_velocity = .true.
      write_tension = .true.
      overwrite = .false.

      open(newunit=unit, file=path, status="old", action="read", iostat=stat, iomsg=message)
      if (stat /= 0) then
         call fatal_error(error, "cannot open namelist file '"//path//"': "//trim(message), code_io); return
      end if
      call check_groups(unit, error)
      if (allocated(error)) then
         close(unit); return
      end if
      ! a missing group keeps its defaults; each read starts from the top
      rewind(unit); read(unit, nml=scene, iostat=stat, iomsg=message)
      if (failed("scene")) return
      file = ""
      rewind(unit); read(unit, nml=mesh, iostat=stat, iomsg=message)
      if (failed("mesh")) return
      mesh_file = file
      rewind(unit); read(unit, nml=tether, iostat=stat, iomsg=message)
      if (failed("tether")) return
      rewind(unit); read(unit, nml=launch, iostat=stat, iomsg=message)
      if (failed("launch")) return
      rewind(unit); read(unit, nml=solver, iostat=stat, iomsg=message)
      if (failed("solver")) return
      file = "pynet.nc"
      rewind(unit); read(unit, nml=output, iostat=stat, iomsg=message)
      if (failed("output")) return
      close(unit)

      call whole_vector("scene", "gravity", gravity, [0.0_dp, 0.0_dp, -standard_gravity])
      if (allocated(error)) return
      call whole_vector("scene", "wind", wind, [0.0_dp, 0.0_dp, 0.0_dp]); if (allocated(error)) return
      call whole_vector("tether", "stress_coefficients", stress_coefficients, [0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp])
      if (allocated(error)) return
      do k = 1, max_triggers
         call whole_vector("launch", "trigger_axis", trigger_axis(:, k), [0.0_dp, 0.0_dp, 1.0_dp], k)
         if (allocated(error)) return
      end do
      if (too_long(kind, "scene", "kind") .or. too_long(method, "solver", "method")) return
      if (too_long(mesh_file, "mesh", "file") .or. too_long(file, "output", "file")) return

      ! scene
      case%scene%kind = scene_kind_id(kind)
      if (case%scene%kind < 0) then
         call fatal_error(error, "scene: kind must be 'vacuum', 'ground' or 'orbit', got '"//trim(kind)//"'")
         return
      end if
      case%scene%gravity = gravity
      case%scene%air_density = air_density
      case%scene%wind = wind
      case%scene%mu = mu
      case%scene%orbit_radius = orbit_radius

      ! triggers: the leading entries with trigger_node >= 0; -1 is unset
      do k = 1, max_triggers
         if (trigger_node(k) < -1) then
            call fatal_error(error, "launch: trigger_node("//int_text(k)//") must be a node index >= 0 or -1 "// &
               & "(unset), got "//int_text(trigger_node(k)))
            return
         end if
      end do
      n_trigger = 0
      do k = 1, max_triggers
         if (trigger_node(k) < 0) exit
         n_trigger = k
      end do
      if (any(trigger_node(n_trigger + 1:) >= 0)) then
         call fatal_error(error, "launch: triggers must be numbered 1, 2, ... without gaps: trigger_node("// &
            & int_text(n_trigger + 1)//") is unset but a later one is set")
         return
      end if
      allocate(case%trigger(n_trigger))
      do k = 1, n_trigger
         case%trigger(k)%node = trigger_node(k) + 1
         case%trigger(k)%axis = trigger_axis(:, k)
         case%trigger(k)%distance = trigger_distance(k)
      end do

      ! solver
      case%method = trim(method)
      if (.not. is_method(case%method)) then
         call fatal_error(error, "solver: method must be "//method_names//", got '"//case%method//"'"); return
      end if
      case%controller%rtol = rtol
      case%controller%atol = atol
      case%controller%safety = safety
      case%controller%fac_min = fac_min
      case%controller%fac_max = fac_max
      case%controller%beta = beta
      case%controller%h_init = h_init
      case%controller%h_max = h_max
      case%controller%max_steps = max_steps
      case%controller%energy_atol = energy_atol

      ! output
      case%output%file = trim(file)
      case%output%t_end = t_end
      case%output%interval = interval
      case%output%write_velocity = write_velocity
      case%output%write_tension = write_tension
      case%output%overwrite = overwrite
      if (len(case%output%file) == 0) then
         call fatal_error(error, "output: file must not be empty"); return
      end if
      if (.not. (t_end > 0.0_dp .and. ieee_is_finite(t_end))) then
         call fatal_error(error, "output: t_end must be > 0 and finite, got "//real_text(t_end)); return
      end if
      if (.not. (interval > 0.0_dp .and. interval <= t_end)) then
         call fatal_error(error, "output: interval must be in (0, t_end], got "//real_text(interval)); return
      end if
      if (t_end/interval > 1.0e7_dp) then
         call fatal_error(error, "output: t_end/interval must be at most 1e7 records, got "// &
            & real_text(t_end/interval)); return
      end if

      ! tether material, for the elements whose mesh file does not set it
      material%density = density
      material%modulus = modulus
      material%damping_ratio = damping_ratio
      material%stress_coefficients = stress_coefficients
      ! all zero, or written out as the same law (Case.write does): linear in the
      ! modulus, so an element's own modulus in the mesh file is its own c1
      material%linear_from_modulus = all(stress_coefficients == 0.0_dp) .or. &
         & (stress_coefficients(1) == modulus .and. all(stress_coefficients(2:) == 0.0_dp))
      if (material%linear_from_modulus) material%stress_coefficients = [modulus, 0.0_dp, 0.0_dp, 0.0_dp]
      if (.not. (density > 0.0_dp .and. ieee_is_finite(density))) then
         call fatal_error(error, "tether: density must be > 0 and finite [kg/m^3], got "//real_text(density))
         return
      end if
      if (.not. (modulus > 0.0_dp .and. ieee_is_finite(modulus))) then
         call fatal_error(error, "tether: modulus must be > 0 and finite [Pa], got "//real_text(modulus)); return
      end if
      if (.not. (damping_ratio >= 0.0_dp .and. ieee_is_finite(damping_ratio))) then
         call fatal_error(error, "tether: damping_ratio must be >= 0 and finite, got "//real_text(damping_ratio))
         return
      end if
      if (.not. all(ieee_is_finite(stress_coefficients))) then
         call fatal_error(error, "tether: stress_coefficients must be finite"); return
      end if

      ! mesh, relative to the namelist's folder
      case%mesh_file = trim(mesh_file)
      if (len(case%mesh_file) == 0) then
         call fatal_error(error, "mesh: file must name the mesh NetCDF file (written by pynet)"); return
      end if
      case%mesh_path = relative_to(path, case%mesh_file)
      case%material = material
      call read_mesh_file(case%mesh_path, material, case%mesh, error)
      if (allocated(error)) return


   contains

      !> a vector key given whole (the namelist read fills only what is
      !> written), or not at all (its default); `trigger`: the column's trigger
      subroutine whole_vector(group, key, values, default, trigger)
         character(len=*), intent(in) :: group, key
         real(dp), intent(inout) :: values(:)
         real(dp), intent(in) :: default(:)
         integer, intent(in), optional :: trigger
         integer :: given
         character(len=:), allocatable :: which

         given = count(values /= unset)
         if (given == 0) then
            values = default
         else if (given < size(values)) then
            which = ""
            if (present(trigger)) which = " of trigger "//int_text(trigger)
            call fatal_error(error, group//": "//key//which//" needs "//int_text(size(values))//" values, got "// &
               & int_text(given))
         end if
      end subroutine whole_vector

      !> a string value that filled its whole buffer may have been cut
      logical function too_long(value, group, key)
         character(len=*), intent(in) :: value, group, key

         too_long = value(len(value):len(value)) /= " "
         if (too_long) call fatal_error(error, group//": "//key//" is longer than "//int_text(len(value))// &
            & " characters")
      end function too_long

      !> turn a namelist read status into an error naming the group
      logical function failed(group)
         character(len=*), intent(in) :: group

         failed = .false.
         if (is_iostat_end(stat)) then
            ! the group is absent: keep the defaults
            stat = 0
            return
         end if
         if (stat /= 0) then
            call fatal_error(error, "namelist file '"//path//"', group &"//group//": "//diagnosis(group))
            close(unit)
            failed = .true.
         end if
      end function failed

      !> which key of a group failed to read, and why: each `key = value` pair of
      !> the group is read alone, so the message names the key (gfortran's own
      !> message names the token where it lost track, often the value)
      function diagnosis(group) result(text)
         character(len=*), intent(in) :: group
         character(len=:), allocatable :: text, body, key
         character(len=:), allocatable :: pairs(:)
         character(len=512) :: single_message
         integer :: k, single_stat

         text = trim(message)
         body = group_body(unit, group)
         call split_pairs(body, pairs)
         do k = 1, size(pairs)
            key = to_lower(trim(adjustl(pairs(k)(1:index(pairs(k), "=") - 1))))
            if (index(key, "(") > 0) key = key(1:index(key, "(") - 1)
            if (index(" "//known_keys(group)//" ", " "//trim(key)//" ") == 0) then
               text = "unknown key '"//trim(key)//"'; the keys of &"//group//" are: "//known_keys(group)
               return
            end if
            single_stat = read_single(group, "&"//group//" "//trim(pairs(k))//" /", single_message)
            if (single_stat /= 0) then
               text = "cannot read the value of '"//trim(key)//"' ("//trim(adjustl(pairs(k)))// &
                  & "): wrong type or malformed"
               ! gfortran's "cannot match" names the stray value, not the key: drop it
               if (index(single_message, "Cannot match") == 0) text = text//" ("//trim(single_message)//")"
               return
            end if
         end do
      end function diagnosis

      !> read one pair into the group's variables; iostat
      integer function read_single(group, text, single_message) result(single_stat)
         character(len=*), intent(in) :: group, text
         character(len=*), intent(out) :: single_message

         single_message = ""
         select case (group)
         case ("scene")
            read(text, nml=scene, iostat=single_stat, iomsg=single_message)
         case ("mesh")
            read(text, nml=mesh, iostat=single_stat, iomsg=single_message)
         case ("tether")
            read(text, nml=tether, iostat=single_stat, iomsg=single_message)
         case ("launch")
            read(text, nml=launch, iostat=single_stat, iomsg=single_message)
         case ("solver")
            read(text, nml=solver, iostat=single_stat, iomsg=single_message)
         case default
            read(text, nml=output, iostat=single_stat, iomsg=single_message)
         end select
      end function read_single

      !> every group in the file must be one of ours, and appear once
      subroutine check_groups(unit, error)
         integer, intent(in) :: unit
         type(error_type), allocatable, intent(out) :: error
         character(len=1024) :: line
         character(len=64) :: name
         character(len=*), parameter :: known = " scene mesh tether launch solver output "
         character(len=512) :: seen
         integer :: ios, start, finish
         logical :: any_group

         seen = " "
         any_group = .false.
         do
            read(unit, '(a)', iostat=ios) line
            if (ios /= 0) exit
            ! a NUL byte is no text: a binary or UTF-16 file (every other byte
            ! 0) would otherwise read as a namelist without groups
            if (index(line, achar(0)) > 0) then
               call fatal_error(error, "'"//path//"' is not a namelist (binary content)"); return
            end if
            line = adjustl(line)
            ! `$group ... $end` is the older spelling of `&group ... /`: a group
            ! repeated that way must be counted too
            if (line(1:1) /= "&" .and. line(1:1) /= "$") cycle
            start = 2
            finish = scan(line(start:), " ,/!") + start - 2
            if (finish < start) finish = len_trim(line)
            name = to_lower(line(start:finish))
            if (len_trim(name) == 0 .or. name == "end") cycle
            if (index(known, " "//trim(name)//" ") == 0) then
               call fatal_error(error, "namelist file '"//path//"': unknown group &"//trim(name)// &
                  & "; groups are &scene, &mesh, &tether, &launch, &solver, &output")
               return
            end if
            if (index(seen, " "//trim(name)//" ") > 0) then
               call fatal_error(error, "namelist file '"//path//"': group &"//trim(name)//" appears twice")
               return
            end if
            seen = trim(seen)//" "//trim(name)//" "
            any_group = .true.
         end do
         if (.not. any_group) call fatal_error(error, "'"//path//"' is not a namelist (no &group found)")
      end subroutine check_groups

   end subroutine read_case

   !> the namelist of a case with every value in effect, recorded in output files
   function case_namelist_text(case) result(text)
      type(case_type), intent(in) :: case
      character(len=:), allocatable :: text
      character(len=8), parameter :: kinds(0:2) = [character(len=8) :: "vacuum", "ground", "orbit"]
      integer :: k

      text = group_start("scene")//key_string("kind", trim(kinds(case%scene%kind))) &
         & //key_reals("gravity", case%scene%gravity)//key_real("air_density", case%scene%air_density) &
         & //key_reals("wind", case%scene%wind)//key_real("mu", case%scene%mu) &
         & //key_real("orbit_radius", case%scene%orbit_radius)//group_end()
      text = text//group_start("mesh")//key_string("file", case%mesh_file)//group_end()
      text = text//group_start("tether")//key_real("density", case%material%density) &
         & //key_real("modulus", case%material%modulus)//key_real("damping_ratio", case%material%damping_ratio) &
         & //key_reals("stress_coefficients", case%material%stress_coefficients)//group_end()
      text = text//group_start("launch")
      if (size(case%trigger) > 0) then
         text = text//key_ints("trigger_node", [(case%trigger(k)%node - 1, k = 1, size(case%trigger))]) &
            & //key_reals("trigger_axis", [(case%trigger(k)%axis, k = 1, size(case%trigger))]) &
            & //key_reals("trigger_distance", [(case%trigger(k)%distance, k = 1, size(case%trigger))])
      end if
      text = text//group_end()
      associate (c => case%controller)
         text = text//group_start("solver")//key_string("method", case%method)//key_real("rtol", c%rtol) &
            & //key_real("atol", c%atol)//key_real("safety", c%safety)//key_real("fac_min", c%fac_min) &
            & //key_real("fac_max", c%fac_max)//key_real("beta", c%beta)//key_real("h_init", c%h_init) &
            & //key_real("h_max", c%h_max)//key_int("max_steps", c%max_steps) &
            & //key_real("energy_atol", c%energy_atol)//group_end()
      end associate
      associate (o => case%output)
         text = text//group_start("output")//key_string("file", o%file)//key_real("t_end", o%t_end) &
            & //key_real("interval", o%interval)//key_logical("write_velocity", o%write_velocity) &
            & //key_logical("write_tension", o%write_tension)//key_logical("overwrite", o%overwrite)
         text = text//group_end()
      end associate
   end function case_namelist_text

   !> the keys each group accepts, space-separated
   pure function known_keys(group) result(keys)
      character(len=*), intent(in) :: group
      character(len=:), allocatable :: keys

      select case (group)
      case ("scene")
         keys = "kind gravity air_density wind mu orbit_radius"
      case ("mesh")
         keys = "file"
      case ("tether")
         keys = "density modulus damping_ratio stress_coefficients"
      case ("launch")
         keys = "trigger_node trigger_axis trigger_distance"
      case ("solver")
         keys = "method rtol atol safety fac_min fac_max beta h_init h_max max_steps energy_atol"
      case default
         keys = "file t_end interval write_velocity write_tension overwrite"
      end select
   end function known_keys

   !> the text between `&group` and its closing `/`, comments removed, on one line
   function group_body(unit, group) result(body)
      integer, intent(in) :: unit
      character(len=*), intent(in) :: group
      character(len=:), allocatable :: body
      character(len=4096) :: line
      logical :: inside, quoted
      character(len=1) :: quote
      integer :: ios, k, start

      body = ""
      inside = .false.
      quoted = .false.
      quote = " "
      rewind(unit)
      do
         read(unit, '(a)', iostat=ios) line
         if (ios /= 0) exit
         start = 1
         if (.not. inside) then
            line = adjustl(line)
            if (to_lower(line(1:len(group) + 1)) /= "&"//group) cycle
            if (len_trim(line) > len(group) + 1) then
               if (scan(line(len(group) + 2:len(group) + 2), " ,/!") == 0) cycle
            end if
            inside = .true.
            start = len(group) + 2
         end if
         do k = start, len_trim(line)
            if (quoted) then
               if (line(k:k) == quote) quoted = .false.
            else if (line(k:k) == "'" .or. line(k:k) == '"') then
               quoted = .true.
               quote = line(k:k)
            else if (line(k:k) == "!") then
               exit
            else if (line(k:k) == "/") then
               return
            end if
            body = body//line(k:k)
         end do
         body = body//" "
      end do
   end function group_body

   !> split `key = value, key = value ...` at each unquoted name followed by '='
   subroutine split_pairs(body, pairs)
      character(len=*), intent(in) :: body
      character(len=:), allocatable, intent(out) :: pairs(:)
      integer :: starts(512), count, k, equal, name_start
      logical :: quoted
      character(len=1) :: quote

      count = 0
      quoted = .false.
      quote = " "
      do k = 1, len(body)
         if (quoted) then
            if (body(k:k) == quote) quoted = .false.
            cycle
         end if
         if (body(k:k) == "'" .or. body(k:k) == '"') then
            quoted = .true.
            quote = body(k:k)
         else if (body(k:k) == "=") then
            ! walk back over blanks, an optional (index), and the name
            equal = k - 1
            do while (equal > 0)
               if (body(equal:equal) /= " ") exit
               equal = equal - 1
            end do
            if (equal > 0) then
               if (body(equal:equal) == ")") then
                  do while (equal > 1)
                     if (body(equal:equal) == "(") exit
                     equal = equal - 1
                  end do
                  equal = equal - 1
               end if
            end if
            name_start = equal
            do while (name_start > 1)
               if (verify(body(name_start - 1:name_start - 1), &
                  & "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_%") /= 0) exit
               name_start = name_start - 1
            end do
            if (name_start >= 1 .and. name_start <= equal .and. count < size(starts)) then
               count = count + 1
               starts(count) = name_start
            end if
         end if
      end do
      allocate(character(len=len(body)) :: pairs(count))
      do k = 1, count
         if (k < count) then
            pairs(k) = body(starts(k):starts(k + 1) - 1)
         else
            pairs(k) = body(starts(k):)
         end if
      end do
   end subroutine split_pairs

   !> path of `file` relative to the folder of `anchor`, unless absolute
   pure function relative_to(anchor, file) result(path)
      character(len=*), intent(in) :: anchor, file
      character(len=:), allocatable :: path
      integer :: slash

      if (file(1:1) == "/") then
         path = file
         return
      end if
      slash = index(anchor, "/", back=.true.)
      if (slash == 0) then
         path = file
      else
         path = anchor(1:slash)//file
      end if
   end function relative_to

   !> lower-case copy of ASCII text
   pure function to_lower(text) result(lower)
      character(len=*), intent(in) :: text
      character(len=len(text)) :: lower
      integer :: i, code

      lower = text
      do i = 1, len(text)
         code = iachar(text(i:i))
         if (code >= iachar("A") .and. code <= iachar("Z")) lower(i:i) = achar(code + 32)
      end do
   end function to_lower
end module pynet_case
