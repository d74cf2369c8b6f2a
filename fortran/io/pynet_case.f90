!> A case: everything a run needs, read from a namelist file and the mesh
!> file it names. The groups and keys, their defaults and their own ranges
!> are the case schema's (pynet/schema.py, turned into pynet_case_keys at
!> build time); this module reads them, checks what depends on several keys
!> or on the mesh, and builds the case.
module pynet_case
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_io
   use pynet_text, only : real_text, int_text
   use pynet_scene, only : scene_type, trigger_type, scene_kind_id
   use pynet_integrator, only : controller_type
   use pynet_mesh, only : mesh_type
   use pynet_mesh_file, only : read_mesh_file, material_type
   use pynet_case_keys, only : case_keys, max_triggers, group_names, group_list, known_keys, read_group, &
      & check_keys, keys_text
   implicit none
   private
   public :: case_type, output_options, read_case, case_namelist_text, max_triggers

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
      !> every key in effect, as read and checked (the groups the case has no
      !> field for, such as &contact, are used from here)
      type(case_keys) :: keys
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
      character(len=512) :: message
      integer :: unit, stat, k, n_trigger

      open(newunit=unit, file=path, status="old", action="read", iostat=stat, iomsg=message)
      if (stat /= 0) then
         call fatal_error(error, "cannot open namelist file '"//path//"': "//trim(message), code_io); return
      end if
      call check_groups(unit, error)
      if (allocated(error)) then
         close(unit); return
      end if
      ! a missing group keeps its defaults; each read starts from the top
      do k = 1, size(group_names)
         rewind(unit)
         call read_group(case%keys, trim(group_names(k)), stat, message, unit=unit)
         if (failed(trim(group_names(k)))) return
      end do
      close(unit)
      call check_keys(case%keys, error); if (allocated(error)) return

      associate (scene => case%keys%scene, launch => case%keys%launch, solver => case%keys%solver, &
         & output => case%keys%output, tether => case%keys%tether)
         ! scene (the schema checked the kind's name)
         case%scene%kind = scene_kind_id(scene%kind)
         case%scene%gravity = scene%gravity
         case%scene%air_density = scene%air_density
         case%scene%wind = scene%wind
         case%scene%mu = scene%mu
         case%scene%orbit_radius = scene%orbit_radius

         ! triggers: the leading entries with trigger_node >= 0; -1 is unset
         do k = 1, max_triggers
            if (launch%trigger_node(k) < -1) then
               call fatal_error(error, "launch: trigger_node("//int_text(k)//") must be a node index >= 0 or -1 "// &
                  & "(unset), got "//int_text(launch%trigger_node(k)))
               return
            end if
         end do
         n_trigger = 0
         do k = 1, max_triggers
            if (launch%trigger_node(k) < 0) exit
            n_trigger = k
         end do
         if (any(launch%trigger_node(n_trigger + 1:) >= 0)) then
            call fatal_error(error, "launch: triggers must be numbered 1, 2, ... without gaps: trigger_node("// &
               & int_text(n_trigger + 1)//") is unset but a later one is set")
            return
         end if
         allocate(case%trigger(n_trigger))
         do k = 1, n_trigger
            case%trigger(k)%node = launch%trigger_node(k) + 1
            case%trigger(k)%axis = launch%trigger_axis(:, k)
            case%trigger(k)%distance = launch%trigger_distance(k)
         end do

         ! solver (the schema checked the method's name and the knobs' own ranges;
         ! the core checks beta, whose bound depends on the method)
         case%method = trim(solver%method)
         case%controller%rtol = solver%rtol
         case%controller%atol = solver%atol
         case%controller%safety = solver%safety
         case%controller%fac_min = solver%fac_min
         case%controller%fac_max = solver%fac_max
         case%controller%beta = solver%beta
         case%controller%h_init = solver%h_init
         case%controller%h_max = solver%h_max
         case%controller%max_steps = solver%max_steps
         case%controller%energy_atol = solver%energy_atol
         case%controller%air_interval = solver%air_interval

         ! output
         case%output%file = trim(output%file)
         case%output%t_end = output%t_end
         case%output%interval = output%interval
         case%output%write_velocity = output%write_velocity
         case%output%write_tension = output%write_tension
         case%output%overwrite = output%overwrite
         if (len(case%output%file) == 0) then
            call fatal_error(error, "output: file must not be empty"); return
         end if
         if (.not. (output%interval > 0.0_dp .and. output%interval <= output%t_end)) then
            call fatal_error(error, "output: interval must be in (0, t_end] [s], got "//real_text(output%interval))
            return
         end if
         if (output%t_end/output%interval > 1.0e7_dp) then
            call fatal_error(error, "output: t_end/interval must be at most 1e7 records, got "// &
               & real_text(output%t_end/output%interval)); return
         end if

         ! tether material, for the elements whose mesh file does not set it
         case%material%density = tether%density
         case%material%modulus = tether%modulus
         case%material%damping_ratio = tether%damping_ratio
         ! all zero, or written out as the same law (Case.write does): linear in the
         ! modulus, so an element's own modulus in the mesh file is its own c1
         case%material%linear_from_modulus = all(tether%stress_coefficients == 0.0_dp) .or. &
            & (tether%stress_coefficients(1) == tether%modulus .and. all(tether%stress_coefficients(2:) == 0.0_dp))
         if (case%material%linear_from_modulus) tether%stress_coefficients = [tether%modulus, 0.0_dp, 0.0_dp, 0.0_dp]
         case%material%stress_coefficients = tether%stress_coefficients

         ! mesh, relative to the namelist's folder
         case%mesh_file = trim(case%keys%mesh%file)
      end associate
      if (len(case%mesh_file) == 0) then
         call fatal_error(error, "mesh: file must name the mesh NetCDF file (written by pynet)"); return
      end if
      case%mesh_path = relative_to(path, case%mesh_file)
      call read_mesh_file(case%mesh_path, case%material, case%mesh, error)
      if (allocated(error)) return


   contains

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
         type(case_keys) :: scratch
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
            single_message = ""
            call read_group(scratch, group, single_stat, single_message, text="&"//group//" "//trim(pairs(k))//" /")
            if (single_stat /= 0) then
               text = "cannot read the value of '"//trim(key)//"' ("//trim(adjustl(pairs(k)))// &
                  & "): wrong type or malformed"
               ! gfortran's "cannot match" names the stray value, not the key: drop it
               if (index(single_message, "Cannot match") == 0) text = text//" ("//trim(single_message)//")"
               return
            end if
         end do
      end function diagnosis

      !> every group in the file must be one of ours, and appear once
      subroutine check_groups(unit, error)
         integer, intent(in) :: unit
         type(error_type), allocatable, intent(out) :: error
         character(len=1024) :: line
         character(len=64) :: name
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
            if (len(known_keys(trim(name))) == 0) then
               call fatal_error(error, "namelist file '"//path//"': unknown group &"//trim(name)// &
                  & "; groups are "//group_list)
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
      type(case_keys) :: keys

      ! the output file in effect: the caller's override (-o) if any
      keys = case%keys
      keys%output%file = case%output%file
      text = keys_text(keys, size(case%trigger))
   end function case_namelist_text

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
