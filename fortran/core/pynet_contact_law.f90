!> The contact law between two tether elements (SPEC §8): a compliant
!> normal force with damping between the closest points of the two chords,
!> and regularised Coulomb friction, shared among the four end nodes.
!>
!> Normal: with d the distance between the closest points p (on a) and q
!> (on b), n = (p - q)/d and the overlap delta = t_c - d > 0,
!>     F_n = max(0, k delta - c d'),
!> a Kelvin-Voigt spring-dashpot clamped at zero as the tether law is, so
!> that contact never pulls (Schwager & Poeschel, Phys. Rev. E 75, 2007,
!> give its restitution). Its potential k delta^2 / 2 is elastic energy;
!> the damping's dissipation is the power of the applied force minus its
!> elastic part, (F_n - k delta) d', which is what closes the budget when
!> the clamp acts.
!> Friction: against the relative tangential velocity w at the closest
!> points, F_t = -mu F_n w / sqrt(|w|^2 + v_slip^2): Coulomb's limit
!> mu F_n once sliding is much faster than v_slip, viscous below it (the
!> smoothing that IPC and most explicit codes use in place of a stick
!> state). It only dissipates: its power is F_t . w <= 0.
!> Sharing: a force F at p = (1 - s) a0 + s a1 goes (1 - s) F to a0 and
!> s F to a1, and -F to b's ends by u the same way. The four forces sum to
!> zero, and the normal force's torques too (it acts along p - q); the
!> friction pair, applied a distance d apart, has the couple (p - q) x F_t,
!> which a line model cannot keep as the tethers' spin.
module pynet_contact_law
   use pynet_kinds, only : dp
   use pynet_segments, only : closest_points
   implicit none
   private
   public :: contact_parameters, pair_contact

   !> the law's constants
   type :: contact_parameters
      !> contact thickness t_c: the distance of the chords at first touch [m]
      real(dp) :: thickness = 0.0_dp
      !> normal stiffness k [N/m]
      real(dp) :: stiffness = 0.0_dp
      !> normal damping c [N s/m]
      real(dp) :: damping = 0.0_dp
      !> friction coefficient mu [-]; 0 = none
      real(dp) :: friction = 0.0_dp
      !> sliding speed below which friction is viscous [m/s]
      real(dp) :: slip_speed = 1.0e-3_dp
   end type contact_parameters

contains

   !> the forces of one pair on its four end nodes, and the energies they
   !> carry; zero forces when the chords are at least t_c apart
   pure subroutine pair_contact(law, x, v, force, potential, damping_power, friction_power, active)
      !> the law
      type(contact_parameters), intent(in) :: law
      !> positions [m] and velocities [m/s] of a0, a1, b0, b1, (3, 4)
      real(dp), intent(in) :: x(3, 4), v(3, 4)
      !> force on each of the four nodes [N], (3, 4)
      real(dp), intent(out) :: force(3, 4)
      !> elastic energy of the overlap [J]
      real(dp), intent(out) :: potential
      !> power dissipated by the normal damping, >= 0 [W]
      real(dp), intent(out) :: damping_power
      !> power dissipated by friction, >= 0 [W]
      real(dp), intent(out) :: friction_power
      !> the pair is in contact
      logical, intent(out) :: active
      real(dp) :: s, u, distance, normal(3), overlap, rate, relative(3), tangential(3), elastic
      real(dp) :: normal_force, pair_force(3), friction_force(3), weight(4)

      force = 0.0_dp
      potential = 0.0_dp
      damping_power = 0.0_dp
      friction_power = 0.0_dp
      call closest_points(x(:, 1), x(:, 2), x(:, 3), x(:, 4), s, u, distance)
      active = distance < law%thickness .and. distance > 0.0_dp
      if (.not. active) return
      weight = [1.0_dp - s, s, 1.0_dp - u, u]
      normal = ((x(:, 1) + s*(x(:, 2) - x(:, 1))) - (x(:, 3) + u*(x(:, 4) - x(:, 3))))/distance
      ! velocity of p relative to q, at the closest points' fixed parameters
      relative = weight(1)*v(:, 1) + weight(2)*v(:, 2) - weight(3)*v(:, 3) - weight(4)*v(:, 4)
      rate = dot_product(relative, normal)
      overlap = law%thickness - distance
      elastic = law%stiffness*overlap
      normal_force = max(0.0_dp, elastic - law%damping*rate)
      potential = 0.5_dp*law%stiffness*overlap**2
      ! F_n acts on a along +n; d' = rate, so the applied power on the pair
      ! is F_n rate, and the elastic part's is elastic * rate
      damping_power = -(normal_force - elastic)*rate
      pair_force = normal_force*normal
      if (law%friction > 0.0_dp) then
         tangential = relative - rate*normal
         friction_force = -law%friction*normal_force*tangential/sqrt(dot_product(tangential, tangential) &
            & + law%slip_speed**2)
         friction_power = -dot_product(friction_force, tangential)
         pair_force = pair_force + friction_force
      end if
      force(:, 1) = weight(1)*pair_force
      force(:, 2) = weight(2)*pair_force
      force(:, 3) = -weight(3)*pair_force
      force(:, 4) = -weight(4)*pair_force
   end subroutine pair_contact
end module pynet_contact_law
