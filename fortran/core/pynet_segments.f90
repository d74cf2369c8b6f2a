!> Geometry of two straight segments, the tether elements' chords (SPEC §8):
!> their closest points, their oriented volume, and whether they passed
!> through each other while their ends moved linearly over a step.
!>
!> Segment a runs from a0 to a1, segment b from b0 to b1; a point on a is
!> a0 + s (a1 - a0), s in [0, 1], on b b0 + u (b1 - b0). The closest points
!> follow Lumelsky (Inf. Proc. Letters 21, 1985) with the clamping order of
!> Ericson (Real-Time Collision Detection, 5.1.9); the crossing test is the
!> coplanarity cubic of Provot (1997) and Bridson, Fedkiw & Anderson
!> (SIGGRAPH 2002) with the interior rule of SPEC §8: a crossing is a sign
!> change of the oriented volume V = (a1 - a0) x (b1 - b0) . (b0 - a0) at a
!> moment when the closest points are interior to both segments.
module pynet_segments
   use pynet_kinds, only : dp
   implicit none
   private
   public :: closest_points, oriented_volume, crossed_in_step

   !> bisection steps on a bracketed root of the volume cubic: 2^-52 of the step
   integer, parameter :: bisection_steps = 52

contains

   !> the closest points of two segments: parameters s on a, u on b, and the
   !> distance between the points. Parallel segments have a segment of
   !> closest pairs; the one taken is the first of the four end-to-segment
   !> candidates that attains the minimum, so the result is deterministic.
   !> A segment of zero length is a point.
   pure subroutine closest_points(a0, a1, b0, b1, s, u, distance)
      !> ends of segment a and of segment b [m]
      real(dp), intent(in) :: a0(3), a1(3), b0(3), b1(3)
      !> parameters of the closest points on a and b [-], in [0, 1]
      real(dp), intent(out) :: s, u
      !> distance between them [m]
      real(dp), intent(out) :: distance
      real(dp) :: d1(3), d2(3), r(3), aa, ee, ff, cc, bb, denominator, scale

      d1 = a1 - a0
      d2 = b1 - b0
      r = a0 - b0
      aa = dot_product(d1, d1)
      ee = dot_product(d2, d2)
      ff = dot_product(d2, r)
      ! lengths below rounding of the coordinates count as points
      scale = epsilon(1.0_dp)**2*max(aa, ee, dot_product(r, r), tiny(1.0_dp))
      if (aa <= scale .and. ee <= scale) then
         s = 0.0_dp
         u = 0.0_dp
      else if (aa <= scale) then
         s = 0.0_dp
         u = clamp01(ff/ee)
      else
         cc = dot_product(d1, r)
         if (ee <= scale) then
            u = 0.0_dp
            s = clamp01(-cc/aa)
         else
            bb = dot_product(d1, d2)
            denominator = aa*ee - bb*bb
            ! (nearly) parallel: sin^2 of the angle below rounding, where the
            ! line formula loses every digit; the nearest pair then has an
            ! end of one segment in it (exactly so when parallel)
            if (.not. denominator > epsilon(1.0_dp)*aa*ee) then
               call nearest_end_pair(a0, a1, b0, b1, s, u, distance)
               return
            end if
            s = clamp01((bb*ff - cc*ee)/denominator)
            u = (bb*s + ff)/ee
            ! u outside [0, 1]: clamp it and recompute s for the clamped u
            if (u < 0.0_dp) then
               u = 0.0_dp
               s = clamp01(-cc/aa)
            else if (u > 1.0_dp) then
               u = 1.0_dp
               s = clamp01((bb - cc)/aa)
            end if
         end if
      end if
      distance = norm2((a0 + s*d1) - (b0 + u*d2))
   end subroutine closest_points

   !> the nearest of the four pairs (an end of one segment, its nearest point
   !> on the other), in the order a0, a1, b0, b1; for parallel segments
   pure subroutine nearest_end_pair(a0, a1, b0, b1, s, u, distance)
      real(dp), intent(in) :: a0(3), a1(3), b0(3), b1(3)
      real(dp), intent(out) :: s, u, distance
      real(dp) :: candidate, along

      s = 0.0_dp
      u = projection(a0, b0, b1)
      distance = norm2(a0 - (b0 + u*(b1 - b0)))
      along = projection(a1, b0, b1)
      candidate = norm2(a1 - (b0 + along*(b1 - b0)))
      if (candidate < distance) then
         s = 1.0_dp; u = along; distance = candidate
      end if
      along = projection(b0, a0, a1)
      candidate = norm2(b0 - (a0 + along*(a1 - a0)))
      if (candidate < distance) then
         s = along; u = 0.0_dp; distance = candidate
      end if
      along = projection(b1, a0, a1)
      candidate = norm2(b1 - (a0 + along*(a1 - a0)))
      if (candidate < distance) then
         s = along; u = 1.0_dp; distance = candidate
      end if
   end subroutine nearest_end_pair

   !> parameter of the point of segment p0-p1 nearest to x, in [0, 1]
   pure real(dp) function projection(x, p0, p1)
      real(dp), intent(in) :: x(3), p0(3), p1(3)

      projection = clamp01(dot_product(x - p0, p1 - p0)/dot_product(p1 - p0, p1 - p0))
   end function projection

   pure real(dp) function clamp01(x)
      real(dp), intent(in) :: x

      clamp01 = min(1.0_dp, max(0.0_dp, x))
   end function clamp01

   !> V = (a1 - a0) x (b1 - b0) . (b0 - a0): six times the signed volume of
   !> the tetrahedron of the four ends; zero when the segments are coplanar [m^3]
   pure real(dp) function oriented_volume(a0, a1, b0, b1)
      real(dp), intent(in) :: a0(3), a1(3), b0(3), b1(3)

      oriented_volume = triple(a1 - a0, b1 - b0, b0 - a0)
   end function oriented_volume

   pure real(dp) function triple(x, y, z)
      real(dp), intent(in) :: x(3), y(3), z(3)

      triple = (x(2)*y(3) - x(3)*y(2))*z(1) + (x(3)*y(1) - x(1)*y(3))*z(2) + (x(1)*y(2) - x(2)*y(1))*z(3)
   end function triple

   !> whether segments a and b passed through each other while every end
   !> moved linearly from its start (suffix _start) to its end position
   !> over the step, and at which fraction tau of the step. Each sign change
   !> of V(tau), a cubic in tau, is located by bisection; it counts when
   !> the closest points there are interior to both segments. |V| below its
   !> rounding bound counts as zero: a step that ends at zero has the
   !> crossing (if the segments meet there), the step that starts at zero
   !> has none, so a crossing on a step boundary counts once; motion that
   !> stays coplanar has none by this rule.
   pure subroutine crossed_in_step(a0_start, a1_start, b0_start, b1_start, a0_end, a1_end, b0_end, b1_end, &
         & crossed, tau)
      !> ends at the start of the step [m]
      real(dp), intent(in) :: a0_start(3), a1_start(3), b0_start(3), b1_start(3)
      !> ends at the end of the step [m]
      real(dp), intent(in) :: a0_end(3), a1_end(3), b0_end(3), b1_end(3)
      !> a crossing happened in the step
      logical, intent(out) :: crossed
      !> the fraction of the step at the first crossing [-]; 1 when none
      real(dp), intent(out) :: tau
      real(dp) :: c(0:3), breaks(4), low, high, v_low, v_high, noise, root, coordinate
      real(dp), dimension(3) :: x0, x1, y0, y1, z0, z1
      integer :: n_breaks, k

      crossed = .false.
      tau = 1.0_dp
      call step_vectors(a0_start, a1_start, b0_start, b1_start, a0_end, a1_end, b0_end, b1_end, x0, x1, y0, y1, &
         & z0, z1)
      call volume_cubic(x0, x1, y0, y1, z0, z1, c)
      ! most pairs a step tests stay apart: V keeps one sign, clear of its
      ! rounding, over the whole step. On [0, 1] the cubic lies within the
      ! range of its Bernstein coefficients, and volume_noise_bound bounds
      ! the rounding bound from above without square roots, so this exits
      ! exactly when the full test below would find nothing (it spent most
      ! of its time in the rounding bound's seven norms)
      coordinate = largest_coordinate(a0_start, a1_start, b0_start, b1_start, a0_end, a1_end, b0_end, b1_end)
      if (clear_of_zero(c, volume_noise_bound(x0, x1, y0, y1, z0, z1, a0_start - a1_start, b0_start - b1_start, &
         & coordinate))) return
      noise = volume_noise(x0, x1, y0, y1, z0, z1, a0_start - a1_start, b0_start - b1_start, coordinate)
      ! the cubic is monotone between the roots of its derivative
      call monotone_breaks(c, breaks, n_breaks)
      do k = 1, n_breaks - 1
         low = breaks(k)
         high = breaks(k + 1)
         v_low = cubic(c, low)
         v_high = cubic(c, high)
         ! a bracket that starts at zero (within rounding) is the previous
         ! step's crossing, or a touch at an extremum: not this one's
         if (abs(v_low) <= noise) cycle
         if (abs(v_high) <= noise) then
            ! zero at an extremum inside the step is a touch; at the step's
            ! end it is this step's crossing if the segments meet there
            if (high < 1.0_dp) cycle
            root = 1.0_dp
         else
            if ((v_low < 0.0_dp) .eqv. (v_high < 0.0_dp)) cycle
            call bisect(c, low, high, v_low)
            root = 0.5_dp*(low + high)
         end if
         if (interior_at(root)) then
            crossed = .true.
            tau = root
            return
         end if
      end do

   contains

      pure logical function interior_at(fraction)
         real(dp), intent(in) :: fraction
         real(dp) :: s, u, distance

         call closest_points(lerp(a0_start, a0_end, fraction), lerp(a1_start, a1_end, fraction), &
            & lerp(b0_start, b0_end, fraction), lerp(b1_start, b1_end, fraction), s, u, distance)
         interior_at = s > 0.0_dp .and. s < 1.0_dp .and. u > 0.0_dp .and. u < 1.0_dp
      end function interior_at
   end subroutine crossed_in_step

   pure function lerp(x_start, x_end, fraction) result(x)
      real(dp), intent(in) :: x_start(3), x_end(3), fraction
      real(dp) :: x(3)

      x = x_start + fraction*(x_end - x_start)
   end function lerp

   !> coefficients of V(tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 with every
   !> end moving linearly, from the step's vectors (step_vectors) [m^3].
   !> V is a product of three vectors each linear in tau: the coefficients
   !> come from expanding the triple product term by term.
   pure subroutine volume_cubic(x0, x1, y0, y1, z0, z1, c)
      real(dp), intent(in), dimension(3) :: x0, x1, y0, y1, z0, z1
      real(dp), intent(out) :: c(0:3)

      c(0) = triple(x0, y0, z0)
      c(1) = triple(x1, y0, z0) + triple(x0, y1, z0) + triple(x0, y0, z1)
      c(2) = triple(x1, y1, z0) + triple(x1, y0, z1) + triple(x0, y1, z1)
      c(3) = triple(x1, y1, z1)
   end subroutine volume_cubic

   !> a bound on the rounding error of V's coefficients [m^3]: the triple
   !> product of vectors of the segments' and their offset's sizes, each
   !> known to a few ulps of the coordinates (the largest: coordinate [m]);
   !> chord_a, chord_b: a0 - a1 and b0 - b1 at the step's start
   pure real(dp) function volume_noise(x0, x1, y0, y1, z0, z1, chord_a, chord_b, coordinate) result(noise)
      real(dp), intent(in), dimension(3) :: x0, x1, y0, y1, z0, z1, chord_a, chord_b
      real(dp), intent(in) :: coordinate
      real(dp) :: size_x, size_y, size_z

      size_x = max(norm2(x0), norm2(x0 + x1))
      size_y = max(norm2(y0), norm2(y0 + y1))
      size_z = max(norm2(z0), norm2(z0 + z1), norm2(chord_a) + norm2(chord_b))
      noise = noise_of(size_x, size_y, size_z, coordinate)
   end function volume_noise

   !> volume_noise or more, without square roots: each norm replaced by
   !> sqrt(3) times the largest component, never less (volume_noise grows
   !> with every size), with a margin for the rounding of both [m^3]
   pure real(dp) function volume_noise_bound(x0, x1, y0, y1, z0, z1, chord_a, chord_b, coordinate) result(noise)
      real(dp), intent(in), dimension(3) :: x0, x1, y0, y1, z0, z1, chord_a, chord_b
      real(dp), intent(in) :: coordinate
      real(dp), parameter :: root3 = 1.7320508075688774_dp
      real(dp) :: size_x, size_y, size_z

      size_x = root3*max(maxval(abs(x0)), maxval(abs(x0 + x1)))
      size_y = root3*max(maxval(abs(y0)), maxval(abs(y0 + y1)))
      size_z = root3*max(maxval(abs(z0)), maxval(abs(z0 + z1)), maxval(abs(chord_a)) + maxval(abs(chord_b)))
      noise = (1.0_dp + 64*epsilon(1.0_dp))*noise_of(size_x, size_y, size_z, coordinate)
   end function volume_noise_bound

   !> x = a1 - a0, y = b1 - b0, z = b0 - a0 over the step, each x0 + tau x1
   pure subroutine step_vectors(a0s, a1s, b0s, b1s, a0e, a1e, b0e, b1e, x0, x1, y0, y1, z0, z1)
      real(dp), intent(in) :: a0s(3), a1s(3), b0s(3), b1s(3), a0e(3), a1e(3), b0e(3), b1e(3)
      real(dp), intent(out), dimension(3) :: x0, x1, y0, y1, z0, z1

      x0 = a1s - a0s
      x1 = (a1e - a0e) - x0
      y0 = b1s - b0s
      y1 = (b1e - b0e) - y0
      z0 = b0s - a0s
      z1 = (b0e - a0e) - z0
   end subroutine step_vectors

   pure real(dp) function largest_coordinate(a0s, a1s, b0s, b1s, a0e, a1e, b0e, b1e)
      real(dp), intent(in) :: a0s(3), a1s(3), b0s(3), b1s(3), a0e(3), a1e(3), b0e(3), b1e(3)

      largest_coordinate = max(maxval(abs(a0s)), maxval(abs(a1s)), maxval(abs(b0s)), maxval(abs(b1s)), &
         & maxval(abs(a0e)), maxval(abs(a1e)), maxval(abs(b0e)), maxval(abs(b1e)))
   end function largest_coordinate

   pure real(dp) function noise_of(size_x, size_y, size_z, coordinate)
      real(dp), intent(in) :: size_x, size_y, size_z, coordinate

      noise_of = 64*epsilon(1.0_dp)*(size_x*size_y*size_z + coordinate*(size_x*size_y + size_y*size_z &
         & + size_x*size_z))
   end function noise_of

   !> V(tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 stays beyond +-noise on all of
   !> [0, 1]: its Bernstein coefficients (whose range holds the cubic there)
   !> are all above noise or all below -noise
   pure logical function clear_of_zero(c, noise)
      real(dp), intent(in) :: c(0:3), noise
      real(dp) :: b(0:3), margin

      b(0) = c(0)
      b(1) = c(0) + c(1)/3
      b(2) = c(0) + (2*c(1) + c(2))/3
      b(3) = c(0) + c(1) + c(2) + c(3)
      ! margin: the rounding of the Bernstein coefficients and of the full
      ! test's Horner evaluations, each a few ulps of sum |c_k| on [0, 1]
      margin = noise + 32*epsilon(1.0_dp)*sum(abs(c))
      clear_of_zero = minval(b) > margin .or. maxval(b) < -margin
   end function clear_of_zero

   pure real(dp) function cubic(c, x)
      real(dp), intent(in) :: c(0:3), x

      cubic = c(0) + x*(c(1) + x*(c(2) + x*c(3)))
   end function cubic

   !> 0, the roots of V' inside (0, 1) in ascending order, and 1
   pure subroutine monotone_breaks(c, breaks, n_breaks)
      real(dp), intent(in) :: c(0:3)
      real(dp), intent(out) :: breaks(4)
      integer, intent(out) :: n_breaks
      real(dp) :: qa, qb, qc, discriminant, root(2), q
      integer :: k, n_roots

      ! V' = c1 + 2 c2 tau + 3 c3 tau^2
      qa = 3*c(3)
      qb = 2*c(2)
      qc = c(1)
      n_roots = 0
      if (qa /= 0.0_dp) then
         discriminant = qb*qb - 4*qa*qc
         if (discriminant > 0.0_dp) then
            ! the cancellation-free pair (Numerical Recipes 5.6)
            q = -0.5_dp*(qb + sign(sqrt(discriminant), qb))
            root = [q/qa, merge(qc/q, q/qa, q /= 0.0_dp)]
            n_roots = 2
         end if
      else if (qb /= 0.0_dp) then
         root(1) = -qc/qb
         n_roots = 1
      end if
      n_breaks = 1
      breaks(1) = 0.0_dp
      if (n_roots == 2 .and. root(2) < root(1)) root = root([2, 1])
      do k = 1, n_roots
         if (root(k) > 0.0_dp .and. root(k) < 1.0_dp .and. root(k) > breaks(n_breaks)) then
            n_breaks = n_breaks + 1
            breaks(n_breaks) = root(k)
         end if
      end do
      n_breaks = n_breaks + 1
      breaks(n_breaks) = 1.0_dp
   end subroutine monotone_breaks

   !> narrow [low, high], where the cubic changes sign, onto its root
   pure subroutine bisect(c, low, high, v_low)
      real(dp), intent(in) :: c(0:3)
      real(dp), intent(inout) :: low, high
      real(dp), intent(in) :: v_low
      real(dp) :: middle, v_middle
      integer :: k
      logical :: low_negative

      low_negative = v_low < 0.0_dp
      do k = 1, bisection_steps
         middle = 0.5_dp*(low + high)
         v_middle = cubic(c, middle)
         if ((v_middle < 0.0_dp) .eqv. low_negative) then
            low = middle
         else
            high = middle
         end if
      end do
   end subroutine bisect
end module pynet_segments
