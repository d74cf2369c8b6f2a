!> Unit tests of the contact law (pynet_contact_law) on one pair of chords:
!> the force is minus the gradient of its potential, keeps linear momentum
!> and (without friction) angular momentum to rounding, its damping power
!> follows the clamp, friction reaches Coulomb's limit and only dissipates;
!> inside the barrier gap (half the thickness) the same holds, the force
!> joins the spring's smoothly and grows without bound as the axes meet.
program test_contact_law
   use pynet_kinds, only : dp
   use pynet_contact_law, only : contact_parameters, pair_contact, barrier_gap, normal_stiffness
   use pynet_check, only : check, check_close, check_range, finish
   implicit none

   type(contact_parameters) :: law
   real(dp) :: x(3, 4), v(3, 4), force(3, 4), potential, damping_power, friction_power
   logical :: active

   law%thickness = 5.0e-4_dp
   law%stiffness = 2.0e5_dp
   law%damping = 3.0_dp
   ! a crossing pair 0.3 mm apart at interior points (s = 0.3, u = 0.6)
   x(:, 1) = [-0.3_dp, 0.0_dp, 0.0_dp]
   x(:, 2) = [0.7_dp, 0.0_dp, 0.0_dp]
   x(:, 3) = [0.1_dp, -0.6_dp, -3.0e-4_dp]
   x(:, 4) = [-0.1_dp, 0.4_dp, -3.0e-4_dp]
   v = 0.0_dp

   call pair_contact(law, x, v, force, potential, damping_power, friction_power, active)
   call check(active, "chords 0.3 mm apart touch at t_c = 0.5 mm")
   call check_close(potential, 0.5_dp*law%stiffness*(2.0e-4_dp)**2, 1.0e-12_dp*potential, &
      & "potential k delta^2 / 2 with delta = 0.2 mm")
   call check_momentum(force, x, "at rest")
   call check_gradient()
   call check_damping()
   call check_friction()

   call check_barrier()

   x(:, 3:4) = x(:, 3:4) - spread([0.0_dp, 0.0_dp, 1.0e-3_dp], 2, 2)
   call pair_contact(law, x, v, force, potential, damping_power, friction_power, active)
   call check(.not. active .and. all(force == 0.0_dp), "chords 1.3 mm apart: no contact, no force")
   call finish()

contains

   subroutine check_momentum(force, x, label, ulps)
      real(dp), intent(in) :: force(3, 4), x(3, 4)
      character(len=*), intent(in) :: label
      !> the torque's rounding allowance in units of eps |F| |x| (default 16)
      real(dp), intent(in), optional :: ulps
      real(dp) :: torque(3), scale, allowance
      integer :: k

      scale = maxval(abs(force))
      call check_range(maxval(abs(sum(force, dim=2))), 0.0_dp, 4*epsilon(1.0_dp)*scale, &
         & "the four forces sum to zero, "//label)
      torque = 0.0_dp
      do k = 1, 4
         torque = torque + cross(x(:, k), force(:, k))
      end do
      allowance = 16.0_dp
      if (present(ulps)) allowance = ulps
      call check_range(norm2(torque), 0.0_dp, allowance*epsilon(1.0_dp)*scale*maxval(abs(x)), &
         & "and their torques, "//label)
   end subroutine check_momentum

   pure function cross(a, b)
      real(dp), intent(in) :: a(3), b(3)
      real(dp) :: cross(3)

      cross = [a(2)*b(3) - a(3)*b(2), a(3)*b(1) - a(1)*b(3), a(1)*b(2) - a(2)*b(1)]
   end function cross

   !> F_i = -dU/dx_i for every coordinate of the four nodes (central differences)
   subroutine check_gradient()
      real(dp) :: shifted(3, 4), f(3, 4), plus, minus, h, worst, dummy(2)
      logical :: on
      integer :: i, k

      h = 1.0e-9_dp
      worst = 0.0_dp
      do k = 1, 4
         do i = 1, 3
            shifted = x
            shifted(i, k) = x(i, k) + h
            call pair_contact(law, shifted, v, f, plus, dummy(1), dummy(2), on)
            shifted(i, k) = x(i, k) - h
            call pair_contact(law, shifted, v, f, minus, dummy(1), dummy(2), on)
            worst = max(worst, abs(-(plus - minus)/(2*h) - force(i, k)))
         end do
      end do
      call check_range(worst/maxval(abs(force)), 0.0_dp, 1.0e-6_dp, "force = -grad U (relative, central differences)")
   end subroutine check_gradient

   !> approaching: F_n = k delta - c d' and the damping dissipates c d'^2;
   !> separating fast: the clamp, F_n = 0, and the dissipation k delta d'
   subroutine check_damping()
      real(dp) :: approach(3, 4), f(3, 4), u_el, p_damp, p_fric, rate, elastic, normal(3)
      logical :: on

      normal = [0.0_dp, 0.0_dp, 1.0_dp]  ! from b's closest point to a's
      elastic = law%stiffness*2.0e-4_dp
      rate = -0.5_dp
      approach = 0.0_dp
      approach(:, 1:2) = spread(0.5_dp*rate*normal, 2, 2)
      approach(:, 3:4) = spread(-0.5_dp*rate*normal, 2, 2)
      call pair_contact(law, x, approach, f, u_el, p_damp, p_fric, on)
      call check_close(f(3, 1) + f(3, 2), elastic - law%damping*rate, 1.0e-12_dp*elastic, &
         & "approaching at 0.5 m/s: F_n = k delta - c d'")
      call check_close(p_damp, law%damping*rate**2, 1.0e-12_dp*law%damping*rate**2, "damping power c d'^2")
      call check_momentum(f, x, "approaching")
      rate = 2.0_dp*elastic/law%damping
      approach(:, 1:2) = spread(0.5_dp*rate*normal, 2, 2)
      approach(:, 3:4) = spread(-0.5_dp*rate*normal, 2, 2)
      call pair_contact(law, x, approach, f, u_el, p_damp, p_fric, on)
      call check(all(f == 0.0_dp), "separating faster than k delta / c: the clamp, no pull")
      call check_close(p_damp, elastic*rate, 1.0e-12_dp*elastic*rate, "clamped dissipation k delta d'")
   end subroutine check_damping

   !> sliding at 2 m/s along a with v_slip = 1 mm/s: |F_t| = mu F_n to 1e-7,
   !> against the sliding, and its power is dissipated
   subroutine check_friction()
      type(contact_parameters) :: rough
      real(dp) :: sliding(3, 4), f(3, 4), u_el, p_damp, p_fric, normal_force, tangential(3)
      logical :: on

      rough = law
      rough%friction = 0.4_dp
      sliding = 0.0_dp
      sliding(:, 1:2) = spread([2.0_dp, 0.0_dp, 0.0_dp], 2, 2)
      call pair_contact(rough, x, sliding, f, u_el, p_damp, p_fric, on)
      normal_force = f(3, 1) + f(3, 2)
      tangential = [f(1, 1) + f(1, 2), f(2, 1) + f(2, 2), 0.0_dp]
      call check_close(normal_force, law%stiffness*2.0e-4_dp, 1.0e-12_dp*normal_force, &
         & "sliding: the normal force is the spring's")
      call check_close(norm2(tangential)/normal_force, 0.4_dp, 1.0e-7_dp, "sliding fast: |F_t| = mu F_n")
      call check(tangential(1) < 0.0_dp .and. abs(tangential(2)) < 1.0e-12_dp*normal_force, &
         & "friction opposes the sliding")
      call check_close(p_fric, -2.0_dp*tangential(1), 1.0e-12_dp*p_fric, "friction power -F_t . w, dissipated")
      call check_range(maxval(abs(sum(f, dim=2))), 0.0_dp, 4*epsilon(1.0_dp)*normal_force, &
         & "with friction the forces still sum to zero")
   end subroutine check_friction

   !> the crossing pair at distance d (b moved along z), at rest
   subroutine at_distance(d, f, energy)
      real(dp), intent(in) :: d
      real(dp), intent(out) :: f(3, 4), energy
      real(dp) :: y(3, 4), p_damp, p_fric
      logical :: on

      y = x
      y(3, 3:4) = -d
      call pair_contact(law, y, v, f, energy, p_damp, p_fric, on)
   end subroutine at_distance

   !> inside d_b = t_c / 2: F = -dU/dd (central differences) at x = d/d_b
   !> = 0.4 and 0.01; at d_b the force and stiffness are the spring's from
   !> both sides (the barrier starts with zero force and slope); the
   !> analytic values k d_b (1/x^2 - 3 + 2x) and k d_b^2 (1 - x)^3 / x
   !> on top of the spring's; the force passes the spring's bound k t_c at
   !> once and grows as 1/d^2, the energy as 1/d
   subroutine check_barrier()
      real(dp) :: f(3, 4), energy, plus, minus, h, gap, d, ratio, expected, spring
      integer :: k
      real(dp), parameter :: ratios(2) = [0.4_dp, 0.01_dp]

      gap = barrier_gap(law)
      call check_close(gap, 0.5_dp*law%thickness, 0.0_dp, "barrier gap: half the thickness")
      do k = 1, 2
         ratio = ratios(k)
         d = ratio*gap
         h = 1.0e-4_dp*d
         call at_distance(d + h, f, plus)
         call at_distance(d - h, f, minus)
         call at_distance(d, f, energy)
         ! forces of 1e6 N on lever arms of 0.7 m: the torques cancel to
         ! rounding of those products (measured 1.2e2 eps |F| |x| at x = 0.01)
         call check_momentum(f, x, "in the barrier", ulps=512.0_dp)
         call check_close(f(3, 1) + f(3, 2), -(plus - minus)/(2*h), 1.0e-6_dp*(f(3, 1) + f(3, 2)), &
            & "barrier: F = -dU/dd (central differences)")
         spring = law%stiffness*(law%thickness - d)
         expected = spring + law%stiffness*gap*(1.0_dp/ratio**2 - 3.0_dp + 2.0_dp*ratio)
         call check_close(f(3, 1) + f(3, 2), expected, 1.0e-12_dp*expected, "barrier force k d_b (1/x^2 - 3 + 2x)")
         expected = 0.5_dp*law%stiffness*(law%thickness - d)**2 + law%stiffness*gap**2*(1.0_dp - ratio)**3/ratio
         call check_close(energy, expected, 1.0e-12_dp*expected, "barrier energy k d_b^2 (1 - x)^3 / x")
      end do
      call check_range(f(3, 1) + f(3, 2), 2.0e3_dp*law%stiffness*law%thickness, huge(1.0_dp), &
         & "at d = d_b / 100 the force is > 2000 times the spring's bound k t_c")
      call at_distance(gap*(1.0_dp + 1.0e-9_dp), f, plus)
      call at_distance(gap*(1.0_dp - 1.0e-9_dp), f, minus)
      call check_close(f(3, 1) + f(3, 2), law%stiffness*(law%thickness - gap), 1.0e-6_dp*law%stiffness*gap, &
         & "at d_b the force is the spring's (continuous)")
      call check_close(normal_stiffness(law, gap*(1.0_dp - 1.0e-6_dp)), law%stiffness, 1.0e-4_dp*law%stiffness, &
         & "at d_b the stiffness is the spring's (continuous)")
      call check_close(normal_stiffness(law, 0.5_dp*gap), law%stiffness*(1.0_dp + 2.0_dp*(8.0_dp - 1.0_dp)), &
         & 1.0e-12_dp*law%stiffness, "stiffness k + 2k (1/x^3 - 1) at x = 1/2")
      call check(normal_stiffness(law, 2.0_dp*law%thickness) == 0.0_dp, "no stiffness out of contact")
   end subroutine check_barrier
end program test_contact_law
