! The tether law's procedures, written once: pynet_tether_law makes them
! public, and pynet_net_kernels includes this file again so that the element
! pass, its hot loop, has them in its own compilation unit, where gfortran
! inlines and vectorises them (it inlines nothing across modules without LTO).
! The products keep the order every caller always had, (A e) times the
! polynomial, so results do not change to the bit. Meson does not see an
! include as a dependency: after editing this file, touch the two files that
! include it (or build in a fresh folder), else ninja keeps the old objects.

   !> elastic tension A sigma(e) of an element at strain e, with
   !> sigma(e) = e (c1 + e (c2 + e (c3 + e c4))) (paper eq. 2) [N]; any sign:
   !> the callers clamp (a tether never pushes)
   elemental real(dp) function elastic_tension(area, strain, c1, c2, c3, c4)
      !> cross-section area [m^2]
      real(dp), intent(in) :: area
      !> strain (length - rest length) / rest length [-]
      real(dp), intent(in) :: strain
      !> stress polynomial [Pa]
      real(dp), intent(in) :: c1, c2, c3, c4

      elastic_tension = area*strain*(c1 + strain*(c2 + strain*(c3 + strain*c4)))
   end function elastic_tension

   !> slope d sigma / d e of the stress polynomial at strain e [Pa]
   elemental real(dp) function stress_slope(strain, c1, c2, c3, c4)
      !> strain [-]
      real(dp), intent(in) :: strain
      !> stress polynomial [Pa]
      real(dp), intent(in) :: c1, c2, c3, c4

      stress_slope = c1 + strain*(2*c2 + strain*(3*c3 + strain*4*c4))
   end function stress_slope

   !> elastic energy l0 A (integral of sigma from 0 to e) of an element at
   !> strain e >= 0 [J]
   elemental real(dp) function elastic_energy(rest_length, area, strain, c1, c2, c3, c4)
      !> rest length [m] and cross-section area [m^2]
      real(dp), intent(in) :: rest_length, area
      !> strain [-]
      real(dp), intent(in) :: strain
      !> stress polynomial [Pa]
      real(dp), intent(in) :: c1, c2, c3, c4

      elastic_energy = rest_length*area*strain**2*(c1/2 + strain*(c2/3 + strain*(c3/4 + strain*c4/5)))
   end function elastic_energy
