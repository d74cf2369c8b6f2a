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
   implicit none
   private
   public :: read_mesh_file, material_type

   !> material of the elements a mesh file leaves unset
   type :: material_type
      !> density [kg/m^3]
      real(dp) :: density = 1440.0_dp
      !> modulus in the damping term [Pa]
      real(dp) :: modulus = 200.0e9_dp
      !> damping ratio [-]
      real(dp) :: damping_ratio = 0.1_dp
      !> stress polynomial [Pa]
      real(dp) :: stress_coefficients(4) = [200.0e9_dp, 0.0_dp, 0.0_dp, 0.0_dp]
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
end module pynet_mesh_file
