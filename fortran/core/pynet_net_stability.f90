!> The model's step bounds: the step that keeps velocity Verlet stable on the
!> axial springs (and contact), and the round-off bound of the accelerations
!> that the adaptive methods do not ask their error estimates to resolve.
module pynet_net_stability
   use pynet_kinds, only : dp
   use pynet_mesh, only : hold_fixed
   use pynet_tether_law, only : stress_slope
   use pynet_net_data, only : net_data, node_position
   implicit none
   private
   public :: stable_step, node_stiffness_per_mass, derivative_noise

contains

   !> a step that keeps velocity Verlet (its damping evaluated at the predicted
   !> velocity v + h a, pynet_verlet) stable on the axial springs [s]:
   !> h = safety 2 / (sqrt(w^2 + g^2) + g). That is the exact limit of the
   !> scheme on x'' = -w^2 x - g x' (spectral radius of its (x, v, a) map = 1);
   !> the textbook 2 / (sqrt(w^2 + g^2/4) + g/2) is that of a different damping
   !> treatment and is 21 % too long at g/w = 0.4, a net's value with zeta 0.1. With the
   !> Gershgorin bounds w^2 <= max_i sum_j 2 k_ij / m_i on the stiffness
   !> (k the tangent stiffness A sigma'(e)/l0, its largest over strains 0 to
   !> 5 %) and g <= max_i sum_j 2 c_ij / m_i on the damping. Nodes held for
   !> the whole run do not count. Returns 0 when nothing is stiff (no elements).
   pure real(dp) function stable_step(self, safety) result(h)
      !> the model
      class(net_data), intent(in) :: self
      !> safety factor in (0, 1)
      real(dp), intent(in) :: safety
      real(dp), allocatable :: damping(:), stiffness(:)
      real(dp) :: omega, gamma
      integer :: e, s, node

      allocate(damping(self%n_node))
      damping = 0.0_dp
      do e = 1, self%n_element
         do s = 1, 2
            node = self%element_node(s, e)
            damping(node) = damping(node) + 2.0_dp*self%damping_coefficient(e)
         end do
      end do
      where (self%hold_group == hold_fixed) damping = 0.0_dp
      stiffness = node_stiffness_per_mass(self)
      ! contact: a node in up to two contacts at full weight (an end, or
      ! where two chords cross it); more at once is left to the safety factor
      if (self%has_contact) then
         where (self%hold_group /= hold_fixed)
            stiffness = stiffness + 2.0_dp*self%contact%law%stiffness/self%node_mass
            damping = damping + 2.0_dp*self%contact%law%damping
         end where
      end if
      omega = sqrt(max(0.0_dp, maxval(stiffness)))
      gamma = max(0.0_dp, maxval(damping/self%node_mass))
      h = 0.0_dp
      if (omega + gamma > 0.0_dp) h = safety*2.0_dp/(sqrt(omega**2 + gamma**2) + gamma)
   end function stable_step

   !> sum_j 2 k_ij / m_i for each node (k the tangent stiffness A sigma'(e)/l0,
   !> its largest over strains 0 to 5 %), 0 for nodes held for the whole run
   pure function node_stiffness_per_mass(self) result(stiffness)
      !> the model
      class(net_data), intent(in) :: self
      real(dp), allocatable :: stiffness(:)
      real(dp) :: tangent, strain, c(4), k
      integer :: e, s, node

      allocate(stiffness(self%n_node))
      stiffness = 0.0_dp
      do e = 1, self%n_element
         c = self%stress_coefficients(:, e)
         tangent = c(1)
         do s = 1, 5
            strain = 0.01_dp*s
            tangent = max(tangent, stress_slope(strain, c(1), c(2), c(3), c(4)))
         end do
         k = self%area(e)*tangent*self%inverse_rest_length(e)
         do s = 1, 2
            node = self%element_node(s, e)
            stiffness(node) = stiffness(node) + 2.0_dp*k
         end do
      end do
      where (self%hold_group == hold_fixed) stiffness = 0.0_dp
      stiffness = stiffness/self%node_mass
   end function node_stiffness_per_mass

   !> round-off bound of the accelerations: a stage state's positions are
   !> rounded to eps |x| / 2, so an element's length, and its tension k dl,
   !> carry that much noise from stage to stage: eps (|x_i| + l_max) sum_j k_ij / m_i
   !> on node i (half the Gershgorin sum; measured on a hanging tether with
   !> half-ulp position changes: 0.6 to 1.2 times this). A straight tether at rest length under gravity switches its
   !> tension law on and off with such strains; an order-8 estimate amplifies
   !> the noise enough that DOP853 at rtol 1e-12 shrank its step to 1e-8 s
   !> (it falls as 1/E) to resolve it. Positions and quadratures: 0.
   pure subroutine derivative_noise(self, y, noise)
      !> the model
      class(net_data), intent(in) :: self
      !> state
      real(dp), contiguous, intent(in) :: y(:)
      !> the bound, of the state's length
      real(dp), contiguous, intent(out) :: noise(:)
      integer :: i, n
      real(dp) :: level

      n = self%n_node
      noise = 0.0_dp
      do i = 1, n
         level = 0.5_dp*epsilon(1.0_dp)*(maxval(abs(node_position(n, y, i))) + self%longest_rest_length) &
            & *self%stiffness_per_mass(i)
         noise(3*n + i) = level
         noise(4*n + i) = level
         noise(5*n + i) = level
      end do
   end subroutine derivative_noise

end module pynet_net_stability
