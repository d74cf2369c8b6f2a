!> Unit tests of the tether law (paper eq. 2, SPEC §2) through the net model:
!> the tension of one element against the closed form of its quartic stress
!> law, the force as minus the derivative of the elastic energy, the
!> damping term and the clamp at zero, and the force along the element axis;
!> and pynet_tether_law's slope (the Jacobian's and the stable step's) as
!> the derivative of its elastic tension.
program test_tether_law
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_mesh, only : mesh_type
   use pynet_scene, only : scene_type, trigger_type, scene_vacuum
   use pynet_net_model, only : net_model, build_net_model, energy_type
   use pynet_tether_law, only : law_tension => elastic_tension, stress_slope
   use pynet_net_data, only : node_velocity
   use pynet_check, only : check, check_close, finish
   implicit none

   real(dp), parameter :: pi = acos(-1.0_dp)
   real(dp), parameter :: rest_length = 1.5_dp, diameter = 1.0e-3_dp, density = 1440.0_dp
   real(dp), parameter :: modulus = 2.0e11_dp
   !> a quartic fit with every term present, so each power is exercised [Pa]
   real(dp), parameter :: stress_coefficients(4) = [2.0e11_dp, -4.0e12_dp, 6.0e13_dp, -2.0e15_dp]
   real(dp), parameter :: area = 0.25_dp*pi*diameter**2
   !> a direction off the axes, so a wrong component shows [-]
   real(dp), parameter :: direction(3) = [2.0_dp, -1.0_dp, 2.0_dp]/3.0_dp
   real(dp), parameter :: strains(5) = [-1.0e-3_dp, 0.0_dp, 1.0e-5_dp, 1.0e-3_dp, 4.0e-3_dp]
   integer :: k

   do k = 1, size(strains)
      call check_tension_and_energy(strains(k))
   end do
   call check_damping_and_clamp()
   do k = 2, size(strains)
      call check_slope(strains(k))
   end do
   call check_slope(0.05_dp)
   call finish()

contains

   !> two free nodes of 1 kg point mass (so the element's own mass is a small
   !> known part) joined by one element along `direction`
   subroutine build(damping_ratio, model)
      real(dp), intent(in) :: damping_ratio
      type(net_model), intent(out) :: model
      type(mesh_type) :: mesh
      type(scene_type) :: scene
      type(trigger_type) :: triggers(0)
      type(error_type), allocatable :: error

      mesh%position = reshape([0.0_dp, 0.0_dp, 0.0_dp, rest_length*direction], [3, 2])
      mesh%velocity = reshape([(0.0_dp, k = 1, 6)], [3, 2])
      mesh%release_velocity = mesh%velocity
      mesh%point_mass = [1.0_dp, 1.0_dp]
      mesh%drag_area = [0.0_dp, 0.0_dp]
      mesh%hold_group = [0, 0]
      mesh%element_node = reshape([1, 2], [2, 1])
      mesh%rest_length = [rest_length]
      mesh%diameter = [diameter]
      mesh%density = [density]
      mesh%modulus = [modulus]
      mesh%stress_coefficients = reshape(stress_coefficients, [4, 1])
      mesh%damping_ratio = [damping_ratio]
      scene%kind = scene_vacuum
      call build_net_model(mesh, scene, triggers, model, error)
      call check(.not. allocated(error), "a one-element model builds")
   end subroutine build

   !> the state with node 2 at strain `strain` along the axis and relative speed `rate`
   function state_at(model, strain, rate) result(y)
      type(net_model), intent(in) :: model
      real(dp), intent(in) :: strain, rate
      real(dp), allocatable :: y(:)
      real(dp) :: position(3, 2), velocity(3, 2)

      allocate(y(model%n_state()))
      position(:, 1) = 0.0_dp
      position(:, 2) = (1.0_dp + strain)*rest_length*direction
      velocity(:, 1) = 0.0_dp
      velocity(:, 2) = rate*direction
      call model%initial_state(position, velocity, y)
   end function state_at

   pure real(dp) function stress(strain)
      real(dp), intent(in) :: strain
      real(dp) :: c(4)

      c = stress_coefficients
      stress = strain*(c(1) + strain*(c(2) + strain*(c(3) + strain*c(4))))
   end function stress

   !> l0 A times the integral of the stress from 0 to the strain [J]
   pure real(dp) function elastic_energy(strain)
      real(dp), intent(in) :: strain
      real(dp) :: c(4)

      c = stress_coefficients
      elastic_energy = rest_length*area*strain**2*(c(1)/2 + strain*(c(2)/3 + strain*(c(3)/4 + strain*c(4)/5)))
   end function elastic_energy

   subroutine check_tension_and_energy(strain)
      real(dp), intent(in) :: strain
      type(net_model) :: model
      real(dp), allocatable :: y(:), dydt(:), y_plus(:), y_minus(:)
      real(dp) :: tension(1), expected, force(3), step, derivative, relative
      type(energy_type) :: energy, plus, minus
      character(len=32) :: label
      integer :: n

      write(label, "('strain ', es9.2)") strain
      ! the strain comes from node positions: rounding of the length (a few
      ! ulps of l0) is a relative error of ~eps/strain in it and in T
      relative = 1.0e-12_dp + 8*epsilon(1.0_dp)/max(abs(strain), 1.0e-300_dp)
      call build(0.0_dp, model)
      n = model%n_node
      y = state_at(model, strain, 0.0_dp)
      allocate(dydt(size(y)))
      call model%tensions(y, tension)
      expected = merge(area*stress(strain), 0.0_dp, strain > 0.0_dp)
      call check_close(tension(1), expected, relative*max(abs(expected), 1.0_dp), &
         & "tension is A sigma(strain) when taut, 0 when slack, "//trim(label))
      energy = model%energies(0.0_dp, y)
      call check_close(energy%elastic, merge(elastic_energy(strain), 0.0_dp, strain > 0.0_dp), &
         & 2*relative*max(elastic_energy(abs(strain)), 1.0e-30_dp), "elastic energy is l0 A int sigma, "//trim(label))
      ! the force on node 2 is -T along the axis and equal and opposite on node 1
      call model%rhs(0.0_dp, y, dydt)
      force = node_velocity(n, dydt, 2)*model%node_mass(2)
      call check_close(norm2(force + expected*direction), 0.0_dp, relative*max(expected, 1.0_dp), &
         & "force on the far node is -T along the axis, "//trim(label))
      call check_close(norm2(node_velocity(n, dydt, 1)*model%node_mass(1) + force), 0.0_dp, &
         & relative*max(expected, 1.0_dp), "the forces on the two ends balance, "//trim(label))
      ! and it is minus the derivative of the elastic energy along the axis
      if (strain > 0.0_dp) then
         step = 1.0e-4_dp*strain*rest_length
         y_plus = y
         y_minus = y
         ! node 2's position: components 2, n + 2, 2 n + 2 of the state
         y_plus(2:2*n + 2:n) = y(2:2*n + 2:n) + step*direction
         y_minus(2:2*n + 2:n) = y(2:2*n + 2:n) - step*direction
         plus = model%energies(0.0_dp, y_plus)
         minus = model%energies(0.0_dp, y_minus)
         derivative = (plus%elastic - minus%elastic)/(2*step)
         call check_close(-derivative, dot_product(force, direction), 1.0e-6_dp*expected, &
            & "force is -dE/dl (central difference), "//trim(label))
      end if
   end subroutine check_tension_and_energy

   !> sigma'(e) = (A sigma(e + h) - A sigma(e - h)) / (2 h A): the central
   !> difference is exact for a cubic, and for the quartic its error
   !> h^2 sigma'''(e) / 6 is far below the tolerance at h = 1e-6
   subroutine check_slope(strain)
      real(dp), intent(in) :: strain
      real(dp), parameter :: h = 1.0e-6_dp
      real(dp) :: c(4), difference, slope
      character(len=32) :: label

      write(label, "('strain ', es9.2)") strain
      c = stress_coefficients
      difference = (law_tension(area, strain + h, c(1), c(2), c(3), c(4)) &
         & - law_tension(area, strain - h, c(1), c(2), c(3), c(4)))/(2*h*area)
      slope = stress_slope(strain, c(1), c(2), c(3), c(4))
      call check_close(slope, difference, 1.0e-7_dp*abs(difference), &
         & "stress_slope is d sigma / d strain (central difference), "//trim(label))
      if (strain == 0.0_dp) call check_close(slope, c(1), 0.0_dp, "stress_slope at strain 0 is c1")
   end subroutine check_slope

   !> T = A sigma + c ldot with c = 2 zeta sqrt(lambda E A), lambda = rho A;
   !> clamped at 0 when damping would make the tether push
   subroutine check_damping_and_clamp()
      real(dp), parameter :: zeta = 0.1_dp, strain = 1.0e-3_dp
      type(net_model) :: model
      real(dp), allocatable :: y(:), dydt(:)
      real(dp) :: c, rate, expected, force(3)
      integer :: n

      call build(zeta, model)
      n = model%n_node
      c = 2*zeta*sqrt(density*area*modulus*area)
      rate = 0.3_dp
      y = state_at(model, strain, rate)
      allocate(dydt(size(y)))
      call model%rhs(0.0_dp, y, dydt)
      expected = area*stress(strain) + c*rate
      force = node_velocity(n, dydt, 2)*model%node_mass(2)
      call check_close(-dot_product(force, direction), expected, 1.0e-12_dp*expected, &
         & "tension with damping is A sigma + 2 zeta sqrt(lambda E A) ldot")
      ! the damping power c ldot^2 enters the dissipation quadrature
      call check_close(dydt(6*n + 1), c*rate**2, 1.0e-12_dp*c*rate**2, &
         & "damping power (T - A sigma) ldot")
      rate = -2.0_dp*area*stress(strain)/c
      y = state_at(model, strain, rate)
      call model%rhs(0.0_dp, y, dydt)
      call check_close(norm2(node_velocity(n, dydt, 2)), 0.0_dp, 0.0_dp, "a tether never pushes: the clamp at T = 0")
      ! clamped: the applied force is 0, so the damping power is A sigma |ldot|,
      ! the power of the elastic part that the clamp removes
      call check_close(dydt(6*n + 1), -area*stress(strain)*rate, 1.0e-12_dp*abs(area*stress(strain)*rate), &
         & "damping power when clamped is -A sigma ldot")
   end subroutine check_damping_and_clamp
end program test_tether_law
