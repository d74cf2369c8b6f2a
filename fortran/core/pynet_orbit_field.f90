!> The orbit scene's field (SPEC §2): the reference point's circular orbit
!> and the tidal acceleration and potential of the non-rotating frame that
!> rides it, written so that the cancellation of their first-order parts
!> costs no digits.
module pynet_orbit_field
   use pynet_kinds, only : dp
   implicit none
   private
   public :: tidal_accelerations, tidal_potential, circular_orbit

contains

   !> the tidal acceleration of each of a block of nodes, -mu r/|r|^3 + mu R/|R|^3
   !> for r = R + rho, without the cancellation of the textbook difference
   !> (Battin's f(q)): a = -mu/|r|^3 (rho - f(q) R) [m/s^2]. A block at a time
   !> (explicit shapes, no temporaries): the node pass calls it once per
   !> block of nodes, and the law stays inlined in this loop.
   pure subroutine tidal_accelerations(mu, reference, count, relative, acceleration)
      !> gravitational parameter [m^3/s^2]
      real(dp), intent(in) :: mu
      !> the reference point R [m]
      real(dp), intent(in) :: reference(3)
      !> number of nodes
      integer, intent(in) :: count
      !> each node's position rho relative to R [m]
      real(dp), intent(in) :: relative(3, count)
      !> each node's tidal acceleration [m/s^2]
      real(dp), intent(out) :: acceleration(3, count)
      real(dp) :: q, f, ratio, r_norm
      integer :: k

      do k = 1, count
         q = dot_product(relative(:, k), 2.0_dp*reference + relative(:, k))/dot_product(reference, reference)
         ! |r|/|R| = sqrt(1 + q); sqrt is far cheaper than a real power
         ratio = sqrt(1.0_dp + q)
         f = q*(3.0_dp + q*(3.0_dp + q))/(1.0_dp + (1.0_dp + q)*ratio)
         r_norm = ratio*sqrt(dot_product(reference, reference))
         acceleration(:, k) = -mu/(r_norm*r_norm*r_norm)*(relative(:, k) - f*reference)
      end do
   end subroutine tidal_accelerations

   !> tidal potential per unit mass of the non-rotating frame riding the
   !> reference point: U = mu (1/R - 1/|r|) + g(R).rho, so that -grad U =
   !> g(r) - g(R) [m^2/s^2]. Both parts are first order in rho and cancel; the
   !> form below keeps only second-order terms: with q = rho.(2R + rho)/R^2,
   !> s = sqrt(1 + q), p = rho^2/R^2: U = (mu/R) (p/2 - q^2 (s + 2) / (2 s (1 + s)^2))
   pure function tidal_potential(mu, reference, relative) result(potential)
      !> gravitational parameter [m^3/s^2]
      real(dp), intent(in) :: mu
      !> the reference point R and the position rho relative to it [m]
      real(dp), intent(in) :: reference(3), relative(3)
      real(dp) :: potential
      real(dp) :: radius2, q, p, s

      radius2 = dot_product(reference, reference)
      q = dot_product(relative, 2.0_dp*reference + relative)/radius2
      p = dot_product(relative, relative)/radius2
      s = sqrt(1.0_dp + q)
      potential = mu/sqrt(radius2)*(0.5_dp*p - q*q*(s + 2.0_dp)/(2.0_dp*s*(1.0_dp + s)**2))
   end function tidal_potential

   !> position and velocity of the reference point on its circular orbit;
   !> non-rotating frame, x radial at t = 0, y along-track, z orbit normal
   pure subroutine circular_orbit(orbit_radius, mean_motion, t, position, velocity)
      !> radius of the orbit [m] and its mean motion [rad/s]
      real(dp), intent(in) :: orbit_radius, mean_motion
      !> time [s]
      real(dp), intent(in) :: t
      !> position [m] and velocity [m/s] of the reference point
      real(dp), intent(out) :: position(3), velocity(3)
      real(dp) :: angle

      angle = mean_motion*t
      position = orbit_radius*[cos(angle), sin(angle), 0.0_dp]
      velocity = orbit_radius*mean_motion*[-sin(angle), cos(angle), 0.0_dp]
   end subroutine circular_orbit
end module pynet_orbit_field
