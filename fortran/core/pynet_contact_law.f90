!> The contact law between two tether elements (SPEC §8): a compliant
!> normal force with damping between the closest points of the two chords,
!> a barrier that keeps the chords' axes apart whatever the load, and
!> regularised Coulomb friction, shared among the four end nodes.
!>
!> Normal: with d the distance between the closest points p (on a) and q
!> (on b), n = (p - q)/d and the overlap delta = t_c - d > 0,
!>     F_n = max(0, k delta + F_b(d) - c d'),
!> a Kelvin-Voigt spring-dashpot clamped at zero as the tether law is, so
!> that contact never pulls (Schwager & Poeschel, Phys. Rev. E 75, 2007,
!> give its restitution), plus, inside the barrier gap d < d_b = t_c / 2,
!> a barrier in the manner of incremental potential contact (Li et al.,
!> ACM TOG 39(4) 2020; codimensional IPC for rods and shells, Li et al.,
!> ACM TOG 40(4) 2021): a potential that vanishes with its first two
!> derivatives at d_b and diverges as d -> 0,
!>     b(d) = k d_b^2 (1 - x)^3 / x,  x = d / d_b,  F_b = -b'(d),
!> Why a barrier: the spring alone holds at most k t_c (500 N at the
!> defaults); a tether driven harder reaches d = 0 and from there passes
!> through in any step, however short (docs/contact.md, "Why a
!> barrier"). Why inverse and not IPC's log, -k (d - d_b)^2 ln(d / d_b):
!> IPC minimises an incremental potential, where the barrier is only a
!> constraint; here it must absorb the approach's kinetic energy as
!> physics. The log stores k d_b^2 ln(d_b / d), so 26 J (two 1.5 kg
!> bullets' chords meeting at 8 m/s, measured) needs d = d_b e^-400,
!> below rounding; the inverse barrier stores k d_b^2 d_b / d and takes
!> it at d = d_b / 400. The outer half of the thickness keeps the linear
!> spring alone: a brushing contact (the tests' bounce) sees the old law.
!> Its potential k delta^2 / 2 + b(d) is elastic energy; the damping's
!> dissipation is the power of the applied force minus its elastic part,
!> (F_n - k delta - F_b) d', which is what closes the budget when the
!> clamp acts.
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
   public :: contact_parameters, pair_contact, barrier_gap, normal_stiffness

   !> the barrier acts inside this fraction of the thickness: the chords'
   !> axes closer than half a diameter (the cores of two round tethers
   !> pressed flat against each other)
   real(dp), parameter :: barrier_fraction = 0.5_dp

   !> the law's constants
   type :: contact_parameters
      !> contact thickness t_c: the distance of the chords at first touch [m]
      real(dp) :: thickness = 0.0_dp
      !> normal stiffness k [N/m] of the spring, and the barrier's scale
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
      call barrier(law, distance, potential, elastic)
      elastic = elastic + law%stiffness*overlap
      normal_force = max(0.0_dp, elastic - law%damping*rate)
      potential = potential + 0.5_dp*law%stiffness*overlap**2
      ! F_n acts on a along +n; d' = rate, so the applied power on the pair
      ! is F_n rate, and the elastic part's (spring and barrier) is elastic * rate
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

   !> the gap below which the barrier acts, d_b = t_c / 2 [m]
   elemental real(dp) function barrier_gap(law)
      !> the law
      type(contact_parameters), intent(in) :: law

      barrier_gap = barrier_fraction*law%thickness
   end function barrier_gap

   !> the barrier's energy b(d) [J] and its repulsive force -b'(d) [N] at
   !> distance d > 0; both zero from d_b on. With x = d / d_b in (0, 1):
   !> b = k d_b^2 (1 - x)^3 / x, -b' = k d_b (1/x^2 - 3 + 2 x).
   elemental subroutine barrier(law, distance, energy, force)
      !> the law
      type(contact_parameters), intent(in) :: law
      !> distance of the closest points [m], > 0
      real(dp), intent(in) :: distance
      !> barrier energy [J]
      real(dp), intent(out) :: energy
      !> barrier force along the normal, >= 0 [N]
      real(dp), intent(out) :: force
      real(dp) :: gap, x

      energy = 0.0_dp
      force = 0.0_dp
      gap = barrier_gap(law)
      if (.not. distance < gap) return
      x = distance/gap
      energy = law%stiffness*gap**2*(1.0_dp - x)**3/x
      force = law%stiffness*gap*(1.0_dp/x**2 - 3.0_dp + 2.0_dp*x)
   end subroutine barrier

   !> the normal stiffness of a pair at distance d: -dF/dd of the spring
   !> and the barrier, k + 2 k (1/x^3 - 1) inside d_b [N/m]; 0 out of
   !> contact. The step limit of pairs deep in contact uses it.
   elemental real(dp) function normal_stiffness(law, distance) result(stiffness)
      !> the law
      type(contact_parameters), intent(in) :: law
      !> distance of the closest points [m], > 0
      real(dp), intent(in) :: distance
      real(dp) :: x

      stiffness = 0.0_dp
      if (.not. (distance < law%thickness .and. distance > 0.0_dp)) return
      stiffness = law%stiffness
      x = distance/barrier_gap(law)
      if (x < 1.0_dp) stiffness = stiffness + 2.0_dp*law%stiffness*(1.0_dp/x**3 - 1.0_dp)
   end function normal_stiffness
end module pynet_contact_law
