!> The tethers' constitutive law (paper eq. 2, SPEC §2), one place for the
!> element pass, the tensions, the energies, the Jacobian and the stable
!> step: the elastic tension A sigma(e) of the stress polynomial, its slope
!> sigma'(e) and its energy, and the one-element tension with damping and the
!> clamp. The polynomial's procedures are in pynet_tether_law.inc (see there
!> why a file of their own).
module pynet_tether_law
   use pynet_kinds, only : dp
   implicit none
   private
   public :: elastic_tension, stress_slope, elastic_energy, element_tension

contains

   include 'pynet_tether_law.inc'

   !> tension of one element (eq. 2), clamped at >= 0, and its elastic part [N]
   elemental subroutine element_tension(length, length_rate, rest_length, inverse_rest_length, &
         & area, damping_coefficient, c1, c2, c3, c4, tension, elastic)
      !> current length [m] and its rate [m/s]
      real(dp), intent(in) :: length, length_rate
      !> rest length [m], its inverse [1/m], area [m^2], damping coefficient [N s/m]
      real(dp), intent(in) :: rest_length, inverse_rest_length, area, damping_coefficient
      !> stress polynomial [Pa]
      real(dp), intent(in) :: c1, c2, c3, c4
      !> total tension and its elastic part A sigma(eps) [N]; both 0 when slack
      real(dp), intent(out) :: tension, elastic
      real(dp) :: strain
      logical :: taut

      taut = length > rest_length
      strain = (length - rest_length)*inverse_rest_length
      elastic = merge(elastic_tension(area, strain, c1, c2, c3, c4), 0.0_dp, taut)
      ! a tether never pushes: clamp also when damping would make T negative
      tension = merge(max(0.0_dp, elastic + damping_coefficient*length_rate), 0.0_dp, taut)
   end subroutine element_tension
end module pynet_tether_law
