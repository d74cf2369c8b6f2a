!> Reading a mesh NetCDF file (written by pynet.mesh.write_mesh) into a mesh.
!>
!> Required: node_position(node, spatial), element_node(element, end) with
!> 0-based node indices, element_rest_length(element), element_diameter(element).
!> Optional, with defaults: node_velocity (0), node_point_mass (0),
!> node_drag_area (0), node_hold_group (0), node_release_velocity (0), and the
!> per-element material element_density, element_modulus,
!> element_stress_coefficients(element, coefficient), element_damping_ratio,
!> which default to the &tether group's values.
module pynet_mesh_file
   use netcdf
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_io
   use pynet_mesh, only : mesh_type
   use pynet_text, only : int_text, real_text
   use pynet_case_keys, only : tether_keys
   implicit none
   private
   public :: read_mesh_file, material_type

   !> &tether's defaults, from the case schema (pynet/schema.py)
   type(tether_keys), parameter :: tether_defaults = tether_keys()

   !> material of the elements a mesh file leaves unset
   type :: material_type
      !> density [kg/m^3]
      real(dp) :: density = tether_defaults%density
      !> modulus in the damping term [Pa]
      real(dp) :: modulus = tether_defaults%modulus
      !> damping ratio [-]
      real(dp) :: damping_ratio = tether_defaults%damping_ratio
      !> stress polynomial [Pa]; the linear law c1 = modulus (the table's all-zero default)
      real(dp) :: stress_coefficients(4) = [tether_defaults%modulus, 0.0_dp, 0.0_dp, 0.0_dp]
      !> the polynomial is the linear law c1 = modulus (&tether gave none): an
      !> element's own modulus is then its own c1 too
      logical :: linear_from_modulus = .true.
   end type material_type

contains

   !> read the file at `path`; elements without material data get `material`
   subroutine read_mesh_file(path, material, mesh, error)
      !> mesh NetCDF file
      character(len=*), intent(in) :: path
      !> default material
      type(material_type), intent(in) :: material
      !> the mesh (not yet validated beyond shapes)
      type(mesh_type), intent(out) :: mesh
      !> missing or corrupt file, missing variable, wrong shape
      type(error_type), allocatable, intent(out) :: error
      integer :: ncid, stat, n, m, k
      logical :: exists

      inquire(file=path, exist=exists)
      if (.not. exists) then
         call fatal_error(error, "mesh: file '"//path//"' does not exist", code_io); return
      end if
      call check_classic_size(path, error); if (allocated(error)) return
      stat = nf90_open(path, nf90_nowrite, ncid)
      if (stat /= nf90_noerr) then
         call fatal_error(error, "mesh: cannot read '"//path//"' as NetCDF: "//trim(nf90_strerror(stat)), code_io)
         return
      end if
      n = dimension_length("node"); if (allocated(error)) goto 90
      m = dimension_length("element"); if (allocated(error)) goto 90

      allocate(mesh%position(3, n), mesh%velocity(3, n), mesh%point_mass(n), mesh%drag_area(n), &
         & mesh%hold_group(n), mesh%release_velocity(3, n), mesh%element_node(2, m), &
         & mesh%rest_length(m), mesh%diameter(m), mesh%density(m), mesh%modulus(m), &
         & mesh%stress_coefficients(4, m), mesh%damping_ratio(m))
      mesh%velocity = 0.0_dp
      mesh%point_mass = 0.0_dp
      mesh%drag_area = 0.0_dp
      mesh%hold_group = 0
      mesh%release_velocity = 0.0_dp
      mesh%density = material%density
      mesh%modulus = material%modulus
      mesh%damping_ratio = material%damping_ratio
      do k = 1, m
         mesh%stress_coefficients(:, k) = material%stress_coefficients
      end do

      call get_real2("node_position", mesh%position, .true.); if (allocated(error)) goto 90
      call get_int2("element_node", mesh%element_node, .true.); if (allocated(error)) goto 90
      call get_real1("element_rest_length", mesh%rest_length, .true.); if (allocated(error)) goto 90
      call get_real1("element_diameter", mesh%diameter, .true.); if (allocated(error)) goto 90
      call get_real2("node_velocity", mesh%velocity, .false.); if (allocated(error)) goto 90
      call get_real1("node_point_mass", mesh%point_mass, .false.); if (allocated(error)) goto 90
      call get_real1("node_drag_area", mesh%drag_area, .false.); if (allocated(error)) goto 90
      call get_int1("node_hold_group", mesh%hold_group, .false.); if (allocated(error)) goto 90
      call get_real2("node_release_velocity", mesh%release_velocity, .false.); if (allocated(error)) goto 90
      call get_real1("element_density", mesh%density, .false.); if (allocated(error)) goto 90
      call get_real1("element_modulus", mesh%modulus, .false.); if (allocated(error)) goto 90
      ! the linear law's c1 is the modulus: an element with its own modulus and
      ! no polynomial of its own is that stiff (before, only its damping was)
      if (material%linear_from_modulus) mesh%stress_coefficients(1, :) = mesh%modulus
      call get_real2("element_stress_coefficients", mesh%stress_coefficients, .false.)
      if (allocated(error)) goto 90
      call get_real1("element_damping_ratio", mesh%damping_ratio, .false.); if (allocated(error)) goto 90
      ! files count nodes from 0 (as Python does); Fortran from 1
      mesh%element_node = mesh%element_node + 1
90    stat = nf90_close(ncid)

   contains

      integer function dimension_length(name) result(length)
         character(len=*), intent(in) :: name
         integer :: dimid

         length = 0
         stat = nf90_inq_dimid(ncid, name, dimid)
         if (stat /= nf90_noerr) then
            call fatal_error(error, "mesh: file '"//path//"' has no dimension '"//name//"'", code_io); return
         end if
         stat = nf90_inquire_dimension(ncid, dimid, len=length)
      end function dimension_length

      !> variable id, shape check; varid = -1 when absent and optional
      integer function find(name, expected, required) result(varid)
         character(len=*), intent(in) :: name
         integer, intent(in) :: expected(:)
         logical, intent(in) :: required
         integer :: ndims, dimids(nf90_max_var_dims), d, length

         stat = nf90_inq_varid(ncid, name, varid)
         if (stat /= nf90_noerr) then
            varid = -1
            if (required) call fatal_error(error, "mesh: file '"//path//"' has no variable '"//name//"'", code_io)
            return
         end if
         stat = nf90_inquire_variable(ncid, varid, ndims=ndims, dimids=dimids)
         if (ndims /= size(expected)) then
            call fatal_error(error, "mesh: variable '"//name//"' has "//int_text(ndims)// &
               & " dimensions, expected "//int_text(size(expected)), code_io)
            return
         end if
         do d = 1, ndims
            stat = nf90_inquire_dimension(ncid, dimids(d), len=length)
            if (length /= expected(d)) then
               call fatal_error(error, "mesh: variable '"//name//"' has length "//int_text(length)// &
                  & " along dimension "//int_text(ndims - d + 1)//", expected "//int_text(expected(d)), code_io)
               return
            end if
         end do
      end function find

      !> file-order (row-major, 0-based) index of flat entry k of an array whose
      !> Fortran shape is `shape_`, as text: "3" or "(3, 1)"
      function entry_text(k, shape_) result(text)
         integer, intent(in) :: k, shape_(:)
         character(len=:), allocatable :: text

         if (size(shape_) == 1) then
            text = int_text(k - 1)
         else
            text = "("//int_text((k - 1)/shape_(1))//", "//int_text(mod(k - 1, shape_(1)))//")"
         end if
      end function entry_text

      !> a value equal to the variable's fill value (its _FillValue, or
      !> netCDF's default for its type) was never written: a mesh whose
      !> node_position was never written ran with every node at 9.97e36 m
      subroutine refuse_fill(name, varid, values, shape_)
         character(len=*), intent(in) :: name
         integer, intent(in) :: varid
         real(dp), intent(in) :: values(:)
         integer, intent(in) :: shape_(:)
         integer :: xtype, k
         real(dp) :: fill

         stat = nf90_inquire_variable(ncid, varid, xtype=xtype)
         if (nf90_get_att(ncid, varid, "_FillValue", fill) /= nf90_noerr) then
            select case (xtype)
            case (nf90_double)
               fill = nf90_fill_double
            case (nf90_float)
               fill = real(nf90_fill_real, dp)
            case (nf90_int)
               fill = real(nf90_fill_int, dp)
            case (nf90_short)
               fill = real(nf90_fill_short, dp)
            case (nf90_byte)
               fill = real(nf90_fill_byte, dp)
            case default
               return
            end select
         end if
         k = findloc(values == fill, .true., dim=1)
         if (k > 0) call fatal_error(error, "mesh: variable '"//name//"' holds its fill value ("// &
            & real_text(fill)//") at entry "//entry_text(k, shape_)//": that part was never written")
      end subroutine refuse_fill

      !> an integer variable must hold integers (in the int range)
      subroutine refuse_fraction(name, values, shape_)
         character(len=*), intent(in) :: name
         real(dp), intent(in) :: values(:)
         integer, intent(in) :: shape_(:)
         integer :: k

         k = findloc(values /= aint(values) .or. abs(values) > real(huge(1), dp), .true., dim=1)
         if (k > 0) call fatal_error(error, "mesh: variable '"//name//"' must hold integers, got "// &
            & real_text(values(k))//" at entry "//entry_text(k, shape_))
      end subroutine refuse_fraction

      subroutine report(name)
         character(len=*), intent(in) :: name

         if (stat /= nf90_noerr) call fatal_error(error, "mesh: cannot read variable '"//name//"': "// &
            & trim(nf90_strerror(stat)), code_io)
      end subroutine report

      subroutine get_real1(name, values, required)
         character(len=*), intent(in) :: name
         real(dp), intent(inout) :: values(:)
         logical, intent(in) :: required
         integer :: varid

         varid = find(name, [size(values)], required)
         if (varid < 0 .or. allocated(error)) return
         stat = nf90_get_var(ncid, varid, values)
         call report(name)
         if (.not. allocated(error)) call refuse_fill(name, varid, reshape(values, [size(values)]), &
            & [size(values)])
      end subroutine get_real1

      subroutine get_real2(name, values, required)
         character(len=*), intent(in) :: name
         real(dp), intent(inout) :: values(:, :)
         logical, intent(in) :: required
         integer :: varid

         varid = find(name, shape(values), required)
         if (varid < 0 .or. allocated(error)) return
         stat = nf90_get_var(ncid, varid, values)
         call report(name)
         if (.not. allocated(error)) call refuse_fill(name, varid, reshape(values, [size(values)]), &
            & shape(values))
      end subroutine get_real2

      subroutine get_int1(name, values, required)
         character(len=*), intent(in) :: name
         integer, intent(inout) :: values(:)
         logical, intent(in) :: required
         integer :: varid
         real(dp), allocatable :: exact(:)

         varid = find(name, [size(values)], required)
         if (varid < 0 .or. allocated(error)) return
         ! read as doubles: netCDF converts reals to integers by truncation
         ! (element_node 1.7 became 1, hold_group 0.5 became 0)
         allocate(exact(size(values)))
         stat = nf90_get_var(ncid, varid, exact, start=spread(1, 1, size([size(values)])), count=[size(values)])
         call report(name)
         if (allocated(error)) return
         call refuse_fill(name, varid, exact, [size(values)])
         if (allocated(error)) return
         call refuse_fraction(name, exact, [size(values)])
         if (allocated(error)) return
         values = reshape(nint(exact), shape(values))
      end subroutine get_int1

      subroutine get_int2(name, values, required)
         character(len=*), intent(in) :: name
         integer, intent(inout) :: values(:, :)
         logical, intent(in) :: required
         integer :: varid
         real(dp), allocatable :: exact(:)

         varid = find(name, shape(values), required)
         if (varid < 0 .or. allocated(error)) return
         ! read as doubles: netCDF converts reals to integers by truncation
         ! (element_node 1.7 became 1, hold_group 0.5 became 0)
         allocate(exact(size(values)))
         stat = nf90_get_var(ncid, varid, exact, start=spread(1, 1, size(shape(values))), count=shape(values))
         call report(name)
         if (allocated(error)) return
         call refuse_fill(name, varid, exact, shape(values))
         if (allocated(error)) return
         call refuse_fraction(name, exact, shape(values))
         if (allocated(error)) return
         values = reshape(nint(exact), shape(values))
      end subroutine get_int2
   end subroutine read_mesh_file

   !> A classic (CDF-1, -2, -5) file whose data was cut short reads the missing
   !> bytes as zeros: a mesh cut in node_velocity ran with those nodes at rest
   !> (0.107 m off at the end), and elsewhere the message blamed a value
   !> ("element_rest_length ... got 0"). The header says where each variable
   !> begins and how long it is; the file must reach the end of the last one.
   !> Other formats (netCDF-4/HDF5) check themselves; so does a cut header.
   subroutine check_classic_size(path, error)
      character(len=*), intent(in) :: path
      type(error_type), allocatable, intent(out) :: error
      integer, parameter :: i8 = selected_int_kind(18)
      integer :: unit, ios, version, k, n_dims, n_vars, d, rank, xtype, record_dim
      integer(i8) :: pos, file_size, numrecs, expected, begin, values, record_size, n_items
      integer(i8), allocatable :: dim_length(:), var_begin(:), var_vsize(:), var_values(:)
      logical, allocatable :: is_record(:)
      character(len=4) :: magic

      open(newunit=unit, file=path, access="stream", form="unformatted", action="read", status="old", &
         & iostat=ios)
      if (ios /= 0) return
      inquire(unit=unit, size=file_size)
      read(unit, pos=1, iostat=ios) magic
      if (ios /= 0 .or. magic(1:3) /= "CDF") then
         close(unit); return
      end if
      version = ichar(magic(4:4))
      if (version /= 1 .and. version /= 2 .and. version /= 5) then
         close(unit); return
      end if
      pos = 5
      numrecs = word()
      ! dimensions
      k = int(tag())
      n_items = word()
      allocate(dim_length(max(n_items, 0_i8)))
      record_dim = -1
      do d = 1, int(n_items)
         call skip_name()
         dim_length(d) = word()
         if (dim_length(d) == 0) record_dim = d - 1
      end do
      call skip_attributes()
      ! variables
      k = int(tag())
      n_vars = int(word())
      allocate(var_begin(n_vars), var_vsize(n_vars), var_values(n_vars), is_record(n_vars))
      n_dims = size(dim_length)
      do k = 1, n_vars
         call skip_name()
         rank = int(word())
         values = 1
         is_record(k) = .false.
         do d = 1, rank
            begin = word()
            if (begin < 0 .or. begin >= n_dims) goto 90
            if (d == 1 .and. int(begin) == record_dim) then
               is_record(k) = .true.
            else
               values = values*dim_length(begin + 1)
            end if
         end do
         call skip_attributes()
         xtype = int(tag())
         var_vsize(k) = word()
         if (version == 1) then
            var_begin(k) = tag()
         else
            var_begin(k) = u64()
         end if
         var_values(k) = values*type_size(xtype)
      end do
      if (ios /= 0) goto 90
      record_size = sum(var_vsize, mask=is_record)
      if (count(is_record) == 1) record_size = sum(var_values, mask=is_record)
      expected = 0
      do k = 1, n_vars
         if (is_record(k)) then
            if (numrecs > 0) expected = max(expected, var_begin(k) + (numrecs - 1)*record_size + var_values(k))
         else
            expected = max(expected, var_begin(k) + var_values(k))
         end if
      end do
      if (file_size < expected) call fatal_error(error, "mesh: file '"//path//"' is truncated: its header "// &
         & "implies "//i8_text(expected)//" bytes, found "//i8_text(file_size), code_io)
90    close(unit)

   contains

      !> a big-endian 4-byte unsigned integer at pos
      integer(i8) function tag() result(value)
         character(len=4) :: bytes
         integer :: b

         value = 0
         read(unit, pos=pos, iostat=ios) bytes
         pos = pos + 4
         if (ios /= 0) return
         do b = 1, 4
            value = value*256 + ichar(bytes(b:b))
         end do
      end function tag

      !> a big-endian 8-byte integer at pos
      integer(i8) function u64() result(value)
         value = tag()
         value = value*4294967296_i8 + tag()
      end function u64

      !> a count or length: 4 bytes, 8 in CDF-5
      integer(i8) function word() result(value)
         if (version == 5) then
            value = u64()
         else
            value = tag()
         end if
      end function word

      subroutine skip_name()
         integer(i8) :: length

         length = word()
         pos = pos + 4*((length + 3)/4)
      end subroutine skip_name

      subroutine skip_attributes()
         integer(i8) :: n, a, length
         integer :: kind_of_value

         kind_of_value = int(tag())
         n = word()
         do a = 1, n
            call skip_name()
            kind_of_value = int(tag())
            length = word()*type_size(kind_of_value)
            pos = pos + 4*((length + 3)/4)
         end do
      end subroutine skip_attributes

      integer(i8) function type_size(kind_of_value)
         integer, intent(in) :: kind_of_value

         select case (kind_of_value)
         case (1, 2, 7)
            type_size = 1
         case (3, 8)
            type_size = 2
         case (4, 5, 9)
            type_size = 4
         case default
            type_size = 8
         end select
      end function type_size

      function i8_text(value) result(text)
         integer(i8), intent(in) :: value
         character(len=:), allocatable :: text
         character(len=24) :: buffer

         write(buffer, '(i0)') value
         text = trim(buffer)
      end function i8_text
   end subroutine check_classic_size
end module pynet_mesh_file
