!> A net as arrays: nodes with their initial state and point masses,
!> tether elements with their geometry and material. Any mesh fits here
!> (the builders in Python produce rhombic nets; users can bring their own).
module pynet_mesh
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error
   use pynet_text, only : int_text, real_text
   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite
   implicit none
   private
   public :: mesh_type, validate_mesh, hold_free, hold_fixed, hold_stowed

   !> hold_group value of a node that is free from t = 0
   integer, parameter :: hold_free = 0
   !> hold_group value of a node held for the whole run (an anchor)
   integer, parameter :: hold_fixed = -1
   !> hold_group value of a stowed node: free, but supported by the canister
   !> against body forces until one of its elements goes taut (the net leaves
   !> the canister only when pulled)
   integer, parameter :: hold_stowed = -2

   !> nodes (columns of (3, n) arrays) and elements
   type :: mesh_type
      !> initial node positions [m], (3, n_node)
      real(dp), allocatable :: position(:, :)
      !> initial node velocities [m/s], (3, n_node)
      real(dp), allocatable :: velocity(:, :)
      !> point mass added to each node (bullet, cap) [kg]
      real(dp), allocatable :: point_mass(:)
      !> bluff-body drag area Cd*A of each node's point mass [m^2]; 0 = none
      real(dp), allocatable :: drag_area(:)
      !> 0 free; k > 0 held until trigger k fires; -1 held for the whole run;
      !> -2 stowed, held until one of its elements goes taut
      integer, allocatable :: hold_group(:)
      !> velocity set on a held node when its trigger fires [m/s], (3, n_node)
      real(dp), allocatable :: release_velocity(:, :)
      !> end nodes of each element, 1-based, (2, n_element)
      integer, allocatable :: element_node(:, :)
      !> rest length [m]
      real(dp), allocatable :: rest_length(:)
      !> tether diameter [m]
      real(dp), allocatable :: diameter(:)
      !> material density [kg/m^3]
      real(dp), allocatable :: density(:)
      !> Young's modulus used in the damping term [Pa]
      real(dp), allocatable :: modulus(:)
      !> stress polynomial c1..c4 [Pa], (4, n_element)
      real(dp), allocatable :: stress_coefficients(:, :)
      !> damping ratio zeta [-]
      real(dp), allocatable :: damping_ratio(:)
   end type mesh_type

contains

   !> check sizes, index ranges, signs and finiteness of every array
   subroutine validate_mesh(mesh, error)
      !> the mesh to check
      type(mesh_type), intent(in) :: mesh
      !> names the first offending array and entry
      type(error_type), allocatable, intent(out) :: error
      integer :: n, m, e, i

      if (.not. allocated(mesh%position)) then
         call fatal_error(error, "mesh: node_position is missing"); return
      end if
      n = size(mesh%position, 2)
      if (n < 1) then
         call fatal_error(error, "mesh: the mesh needs at least one node"); return
      end if
      if (.not. allocated(mesh%element_node)) then
         call fatal_error(error, "mesh: element_node is missing"); return
      end if
      m = size(mesh%element_node, 2)
      call check_shape("node_velocity", size(mesh%velocity), 3*n); if (allocated(error)) return
      call check_shape("node_point_mass", size(mesh%point_mass), n); if (allocated(error)) return
      call check_shape("node_drag_area", size(mesh%drag_area), n); if (allocated(error)) return
      call check_shape("node_hold_group", size(mesh%hold_group), n); if (allocated(error)) return
      call check_shape("node_release_velocity", size(mesh%release_velocity), 3*n); if (allocated(error)) return
      call check_shape("element_rest_length", size(mesh%rest_length), m); if (allocated(error)) return
      call check_shape("element_diameter", size(mesh%diameter), m); if (allocated(error)) return
      call check_shape("element_density", size(mesh%density), m); if (allocated(error)) return
      call check_shape("element_modulus", size(mesh%modulus), m); if (allocated(error)) return
      call check_shape("element_stress_coefficients", size(mesh%stress_coefficients), 4*m)
      if (allocated(error)) return
      call check_shape("element_damping_ratio", size(mesh%damping_ratio), m); if (allocated(error)) return

      call check_finite("node_position", reshape(mesh%position, [3*n])); if (allocated(error)) return
      call check_finite("node_velocity", reshape(mesh%velocity, [3*n])); if (allocated(error)) return
      call check_finite("node_release_velocity", reshape(mesh%release_velocity, [3*n]))
      if (allocated(error)) return
      call check_finite("element_stress_coefficients", reshape(mesh%stress_coefficients, [4*m]))
      if (allocated(error)) return
      call check_at_least("node_point_mass", mesh%point_mass, 0.0_dp, .false.); if (allocated(error)) return
      call check_at_least("node_drag_area", mesh%drag_area, 0.0_dp, .false.); if (allocated(error)) return
      call check_at_least("element_rest_length", mesh%rest_length, 0.0_dp, .true.); if (allocated(error)) return
      call check_at_least("element_diameter", mesh%diameter, 0.0_dp, .true.); if (allocated(error)) return
      call check_at_least("element_density", mesh%density, 0.0_dp, .true.); if (allocated(error)) return
      call check_at_least("element_modulus", mesh%modulus, 0.0_dp, .true.); if (allocated(error)) return
      call check_at_least("element_damping_ratio", mesh%damping_ratio, 0.0_dp, .false.)
      if (allocated(error)) return

      do e = 1, m
         do i = 1, 2
            if (mesh%element_node(i, e) < 1 .or. mesh%element_node(i, e) > n) then
               call fatal_error(error, "mesh: element_node of element "//int_text(e - 1)// &
                  & " points to node "//int_text(mesh%element_node(i, e) - 1)// &
                  & ", which does not exist (nodes are 0 to "//int_text(n - 1)//")")
               return
            end if
         end do
         if (mesh%element_node(1, e) == mesh%element_node(2, e)) then
            call fatal_error(error, "mesh: element "//int_text(e - 1)//" joins node "// &
               & int_text(mesh%element_node(1, e) - 1)//" to itself")
            return
         end if
      end do
      do i = 1, n
         if (mesh%hold_group(i) < hold_stowed) then
            call fatal_error(error, "mesh: node_hold_group of node "//int_text(i - 1)// &
               & " must be >= -2 (-2 stowed, -1 fixed, 0 free, k > 0 held until trigger k), got "// &
               & int_text(mesh%hold_group(i)))
            return
         end if
         if (mesh%hold_group(i) /= hold_free .and. mesh%hold_group(i) /= hold_stowed &
            & .and. any(mesh%velocity(:, i) /= 0.0_dp)) then
            call fatal_error(error, "mesh: node "//int_text(i - 1)//" is held (node_hold_group = "// &
               & int_text(mesh%hold_group(i))//") so its node_velocity must be 0")
            return
         end if
      end do
      if (m == 0 .and. all(mesh%point_mass <= 0.0_dp)) then
         call fatal_error(error, "mesh: with no elements every node needs node_point_mass > 0")
         return
      end if

   contains

      subroutine check_shape(name, actual, expected)
         character(len=*), intent(in) :: name
         integer, intent(in) :: actual, expected

         if (actual /= expected) call fatal_error(error, "mesh: "//name//" has "//int_text(actual)// &
            & " values, expected "//int_text(expected))
      end subroutine check_shape

      subroutine check_finite(name, values)
         character(len=*), intent(in) :: name
         real(dp), intent(in) :: values(:)
         integer :: k

         do k = 1, size(values)
            if (.not. ieee_is_finite(values(k))) then
               call fatal_error(error, "mesh: "//name//" holds a NaN or infinite value at entry "// &
                  & int_text(k - 1))
               return
            end if
         end do
      end subroutine check_finite

      subroutine check_at_least(name, values, bound, strict)
         character(len=*), intent(in) :: name
         real(dp), intent(in) :: values(:)
         real(dp), intent(in) :: bound
         logical, intent(in) :: strict
         integer :: k
         logical :: bad

         do k = 1, size(values)
            if (strict) then
               bad = .not. (values(k) > bound)
            else
               bad = .not. (values(k) >= bound)
            end if
            bad = bad .or. .not. ieee_is_finite(values(k))
            if (bad) then
               if (strict) then
                  call fatal_error(error, "mesh: "//name//" must be > 0 and finite, got "// &
                     & real_text(values(k))//" at entry "//int_text(k - 1))
               else
                  call fatal_error(error, "mesh: "//name//" must be >= 0 and finite, got "// &
                     & real_text(values(k))//" at entry "//int_text(k - 1))
               end if
               return
            end if
         end do
      end subroutine check_at_least
   end subroutine validate_mesh
end module pynet_mesh
