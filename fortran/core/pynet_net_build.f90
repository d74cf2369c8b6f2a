!> Building the net's data from a mesh, a scene and triggers: lumped masses,
!> damping coefficients, which force terms exist, the order in which the
!> right-hand side visits the elements, its workspace (a step allocates nothing).
module pynet_net_build
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error
   use pynet_mesh, only : mesh_type, validate_mesh, hold_free, hold_stowed
   use pynet_scene, only : scene_type, trigger_type, validate_scene, validate_triggers, &
      & scene_ground, unit_vector
   use pynet_text, only : int_text
   use pynet_net_data, only : net_data, block_size, share_air
   use pynet_net_stability, only : node_stiffness_per_mass
   use pynet_element_runs, only : build_runs, chunk_size
   implicit none
   private
   public :: build_net_data

   real(dp), parameter :: pi = acos(-1.0_dp)

contains

   !> build the model's data from a validated mesh, a scene and triggers
   subroutine build_net_data(mesh, scene, triggers, model, error)
      !> nodes and elements
      type(mesh_type), intent(in) :: mesh
      !> environment
      type(scene_type), intent(in) :: scene
      !> triggers that release held nodes
      type(trigger_type), intent(in) :: triggers(:)
      !> the model
      class(net_data), intent(out) :: model
      !> invalid mesh, scene or triggers
      type(error_type), allocatable, intent(out) :: error
      real(dp), allocatable :: linear_density(:), element_mass(:)
      integer :: e, i, k, n, m

      call validate_mesh(mesh, error); if (allocated(error)) return
      call validate_scene(scene, error); if (allocated(error)) return
      n = size(mesh%position, 2)
      m = size(mesh%element_node, 2)
      call validate_triggers(triggers, n, error); if (allocated(error)) return
      do i = 1, n
         if (mesh%hold_group(i) > size(triggers)) then
            call fatal_error(error, "mesh: node_hold_group of node "//int_text(i - 1)//" is "// &
               & int_text(mesh%hold_group(i))//", but only "//int_text(size(triggers))// &
               & " triggers are defined in &launch")
            return
         end if
      end do

      model%n_node = n
      model%n_element = m
      model%element_node = mesh%element_node
      model%rest_length = mesh%rest_length
      model%inverse_rest_length = 1.0_dp/mesh%rest_length
      model%area = 0.25_dp*pi*mesh%diameter**2
      linear_density = mesh%density*model%area
      model%damping_coefficient = 2.0_dp*mesh%damping_ratio*sqrt(linear_density*mesh%modulus*model%area)
      model%stress_coefficients = mesh%stress_coefficients

      element_mass = linear_density*mesh%rest_length
      model%node_mass = mesh%point_mass
      do e = 1, m
         do k = 1, 2
            model%node_mass(mesh%element_node(k, e)) = model%node_mass(mesh%element_node(k, e)) &
               & + 0.5_dp*element_mass(e)
         end do
      end do
      do i = 1, n
         if (.not. model%node_mass(i) > 0.0_dp) then
            call fatal_error(error, "mesh: node "//int_text(i - 1)//" has no mass: it joins no element "// &
               & "and node_point_mass is 0")
            return
         end if
      end do
      model%hold_group = mesh%hold_group
      model%release_velocity = mesh%release_velocity
      ! stowed nodes are free: the canister only supports them against body forces
      model%inverse_mass_free = merge(1.0_dp/model%node_mass, 0.0_dp, &
         & mesh%hold_group == hold_free .or. mesh%hold_group == hold_stowed)
      model%n_stowed = count(mesh%hold_group == hold_stowed)
      model%support = merge(0.0_dp, 1.0_dp, mesh%hold_group == hold_stowed)

      model%scene = scene%kind
      model%gravity = 0.0_dp
      model%wind = 0.0_dp
      model%has_air = scene%kind == scene_ground .and. scene%air_density > 0.0_dp
      if (scene%kind == scene_ground) model%gravity = scene%gravity
      if (model%has_air) then
         model%wind = scene%wind
         model%air_factor = 0.5_dp*scene%air_density*mesh%diameter*mesh%rest_length
         model%drag_node = pack([(i, i = 1, n)], mesh%drag_area > 0.0_dp)
         model%drag_factor = 0.5_dp*scene%air_density*mesh%drag_area(model%drag_node)
      else
         allocate(model%air_factor(0), model%drag_node(0), model%drag_factor(0))
      end if
      model%mu = scene%mu
      model%orbit_radius = scene%orbit_radius
      model%mean_motion = sqrt(scene%mu/scene%orbit_radius**3)

      call order_elements(model)
      allocate(model%drag_slot(n))
      model%drag_slot = 0
      do k = 1, size(model%drag_node)
         model%drag_slot(model%drag_node(k)) = k
      end do
      call share_air(model)
      allocate(model%node_force(n, 3), &
         & model%block_damping_power(model%runs%n_chunk), &
         & model%block_air_power(model%runs%n_chunk), &
         & model%block_frame_power((n + block_size - 1)/block_size), &
         & model%drag_power(size(model%drag_node)))
      model%node_force = 0.0_dp
      model%block_damping_power = 0.0_dp
      model%block_air_power = 0.0_dp
      model%block_frame_power = 0.0_dp
      model%drag_power = 0.0_dp

      model%stiffness_per_mass = node_stiffness_per_mass(model)
      model%longest_rest_length = 0.0_dp
      if (m > 0) model%longest_rest_length = maxval(mesh%rest_length)

      model%trigger = triggers
      allocate(model%trigger_origin(3, size(triggers)))
      do k = 1, size(triggers)
         model%trigger(k)%axis = unit_vector(triggers(k)%axis)
         model%trigger_origin(:, k) = mesh%position(:, triggers(k)%node)
      end do
   end subroutine build_net_data

   !> the run order of the elements (pynet_element_runs) and their constants
   !> in it; each slot's air shares follow with share_air
   pure subroutine order_elements(model)
      !> the model
      class(net_data), intent(inout) :: model

      call build_runs(model%n_node, model%element_node, chunk_size, model%runs)
      associate (runs => model%runs, slot_element => model%runs%element)
         runs%rest_length = model%rest_length(slot_element)
         runs%inverse_rest_length = model%inverse_rest_length(slot_element)
         runs%area = model%area(slot_element)
         runs%damping_coefficient = model%damping_coefficient(slot_element)
         runs%stress_coefficients = transpose(model%stress_coefficients(:, slot_element))
         if (model%has_air) then
            runs%air_factor = model%air_factor(slot_element)
         else
            allocate(runs%air_factor(0))
         end if
      end associate
   end subroutine order_elements

end module pynet_net_build
