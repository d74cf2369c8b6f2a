!> The model's diagnostics of a state: the tension of every element and the
!> energies of the budget (kinetic, elastic, gravitational, and the
!> quadratures the state carries).
module pynet_net_energies
   use pynet_kinds, only : dp
   use pynet_scene, only : scene_ground, scene_orbit
   use pynet_energy, only : energy_type
   use pynet_tether_law, only : element_tension, elastic_energy
   use pynet_orbit_field, only : tidal_potential, circular_orbit
   use pynet_net_data, only : net_data, length_of, node_position, node_velocity
   implicit none
   private
   public :: tensions, energies

contains

   !> tension of every element at state y [N]
   pure subroutine tensions(self, y, tension)
      !> the model
      class(net_data), intent(in) :: self
      !> state
      real(dp), intent(in) :: y(:)
      !> tension of each element [N]
      real(dp), intent(out) :: tension(:)
      real(dp) :: axis(3), length, length_rate, elastic
      integer :: e, i, j, n

      n = self%n_node
      do e = 1, self%n_element
         i = self%element_node(1, e)
         j = self%element_node(2, e)
         axis = node_position(n, y, j) - node_position(n, y, i)
         length = length_of(axis)
         length_rate = dot_product(node_velocity(n, y, j) - node_velocity(n, y, i), axis) &
            & /max(length, tiny(1.0_dp))
         call element_tension(length, length_rate, self%rest_length(e), self%inverse_rest_length(e), &
            & self%area(e), self%damping_coefficient(e), self%stress_coefficients(1, e), &
            & self%stress_coefficients(2, e), self%stress_coefficients(3, e), &
            & self%stress_coefficients(4, e), tension(e), elastic)
      end do
   end subroutine tensions

   !> kinetic, elastic and gravitational energy of state y at time t, and the
   !> two quadratures (damping, air) carried in the state [J]
   pure function energies(self, t, y) result(energy)
      !> the model
      class(net_data), intent(in) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> state
      real(dp), intent(in) :: y(:)
      type(energy_type) :: energy
      real(dp) :: r(3), v(3), axis(3), strain, reference(3), velocity_ref(3)
      integer :: i, e, n, a, b
      real(dp) :: c(4)

      n = self%n_node
      call circular_orbit(self%orbit_radius, self%mean_motion, t, reference, velocity_ref)
      do i = 1, n
         r = node_position(n, y, i)
         v = node_velocity(n, y, i)
         select case (self%scene)
         case (scene_orbit)
            energy%kinetic = energy%kinetic + 0.5_dp*self%node_mass(i)*dot_product(v, v)
            energy%gravity = energy%gravity + self%node_mass(i)*tidal_potential(self%mu, reference, r)
         case (scene_ground)
            energy%kinetic = energy%kinetic + 0.5_dp*self%node_mass(i)*dot_product(v, v)
            energy%gravity = energy%gravity - self%node_mass(i)*dot_product(self%gravity, r)
         case default
            energy%kinetic = energy%kinetic + 0.5_dp*self%node_mass(i)*dot_product(v, v)
         end select
      end do
      do e = 1, self%n_element
         a = self%element_node(1, e)
         b = self%element_node(2, e)
         axis = node_position(n, y, b) - node_position(n, y, a)
         strain = (length_of(axis) - self%rest_length(e))*self%inverse_rest_length(e)
         if (strain > 0.0_dp) then
            c = self%stress_coefficients(:, e)
            energy%elastic = energy%elastic + elastic_energy(self%rest_length(e), self%area(e), strain, &
               & c(1), c(2), c(3), c(4))
         end if
      end do
      if (self%has_contact) energy%elastic = energy%elastic + &
         & self%contact%potential(transpose(reshape(y(1:3*n), [n, 3])))
      energy%damping = y(6*n + 1)
      energy%air = y(6*n + 2)
      energy%input = self%released_energy
      energy%frame = y(6*n + 3)
   end function energies

end module pynet_net_energies
