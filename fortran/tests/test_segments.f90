!> Unit tests of the segment geometry (pynet_segments): closest points in
!> the configurations with known answers and against a brute-force search,
!> and the crossing test on motions whose crossing is known exactly.
program test_segments
   use pynet_kinds, only : dp
   use pynet_segments, only : closest_points, oriented_volume, crossed_in_step
   use pynet_check, only : check, check_close, check_range, finish
   implicit none

   call check_known_closest_points()
   call check_against_brute_force()
   call check_crossings()
   call finish()

contains

   subroutine expect_closest(a0, a1, b0, b1, s_expected, u_expected, d_expected, name)
      real(dp), intent(in) :: a0(3), a1(3), b0(3), b1(3), s_expected, u_expected, d_expected
      character(len=*), intent(in) :: name
      real(dp) :: s, u, d

      call closest_points(a0, a1, b0, b1, s, u, d)
      call check_close(s, s_expected, 1.0e-15_dp, name//": s")
      call check_close(u, u_expected, 1.0e-15_dp, name//": u")
      call check_close(d, d_expected, 1.0e-15_dp, name//": distance")
   end subroutine expect_closest

   subroutine check_known_closest_points()
      call expect_closest([0.0_dp, 0.0_dp, 0.0_dp], [2.0_dp, 0.0_dp, 0.0_dp], [1.0_dp, -1.0_dp, 1.0_dp], &
         & [1.0_dp, 1.0_dp, 1.0_dp], 0.5_dp, 0.5_dp, 1.0_dp, "skew, interior")
      call expect_closest([0.0_dp, 0.0_dp, 0.0_dp], [1.0_dp, 0.0_dp, 0.0_dp], [2.0_dp, -1.0_dp, 0.0_dp], &
         & [2.0_dp, 1.0_dp, 0.0_dp], 1.0_dp, 0.5_dp, 1.0_dp, "past the end of a")
      call expect_closest([0.0_dp, 0.0_dp, 0.0_dp], [1.0_dp, 0.0_dp, 0.0_dp], [0.5_dp, 1.0_dp, 0.0_dp], &
         & [1.5_dp, 1.0_dp, 0.0_dp], 1.0_dp, 0.5_dp, 1.0_dp, "parallel, overlapping (a1's pair, the first found)")
      call expect_closest([0.0_dp, 0.0_dp, 0.0_dp], [1.0_dp, 0.0_dp, 0.0_dp], [3.0_dp, 0.0_dp, 0.0_dp], &
         & [5.0_dp, 0.0_dp, 0.0_dp], 1.0_dp, 0.0_dp, 2.0_dp, "collinear, apart")
      call expect_closest([0.0_dp, 0.0_dp, 0.0_dp], [1.0_dp, 0.0_dp, 0.0_dp], [0.25_dp, 3.0_dp, 4.0_dp], &
         & [0.25_dp, 3.0_dp, 4.0_dp], 0.25_dp, 0.0_dp, 5.0_dp, "b a point")
      call expect_closest([0.0_dp, 0.0_dp, 0.0_dp], [0.0_dp, 0.0_dp, 0.0_dp], [1.0_dp, -1.0_dp, 0.0_dp], &
         & [1.0_dp, 1.0_dp, 0.0_dp], 0.0_dp, 0.5_dp, 1.0_dp, "a a point")
      call check_close(oriented_volume([0.0_dp, 0.0_dp, 0.0_dp], [1.0_dp, 0.0_dp, 0.0_dp], [0.0_dp, 0.0_dp, 2.0_dp], &
         & [0.0_dp, 3.0_dp, 2.0_dp]), 6.0_dp, 0.0_dp, "oriented volume: x cross 3y . 2z = 6")
   end subroutine check_known_closest_points

   !> 2,000 random pairs: the distance is never above the best of a 201 x 201
   !> grid of parameter pairs, and never below it by more than the grid can miss
   subroutine check_against_brute_force()
      integer, parameter :: n_pairs = 2000, n_grid = 200
      real(dp) :: ends(3, 4), s, u, d, best, lipschitz, worst_above, worst_below
      integer :: pair, i, j, seed_size
      integer, allocatable :: seed(:)

      call random_seed(size=seed_size)
      seed = [(7919*i, i = 1, seed_size)]
      call random_seed(put=seed)
      worst_above = -huge(1.0_dp)
      worst_below = -huge(1.0_dp)
      do pair = 1, n_pairs
         call random_number(ends)
         ends = 2*ends - 1
         ! every tenth pair nearly parallel, where the formulas are delicate
         if (mod(pair, 10) == 0) ends(:, 4) = ends(:, 3) + (ends(:, 2) - ends(:, 1)) + 1.0e-9_dp*ends(:, 4)
         call closest_points(ends(:, 1), ends(:, 2), ends(:, 3), ends(:, 4), s, u, d)
         best = huge(1.0_dp)
         do i = 0, n_grid
            do j = 0, n_grid
               best = min(best, norm2(ends(:, 1) + (real(i, dp)/n_grid)*(ends(:, 2) - ends(:, 1)) &
                  & - ends(:, 3) - (real(j, dp)/n_grid)*(ends(:, 4) - ends(:, 3))))
            end do
         end do
         ! the grid's best is within half a cell of the true minimum
         lipschitz = 0.5_dp*(norm2(ends(:, 2) - ends(:, 1)) + norm2(ends(:, 4) - ends(:, 3)))/n_grid
         worst_above = max(worst_above, d - best)
         worst_below = max(worst_below, best - lipschitz - d)
      end do
      call check_range(worst_above, -huge(1.0_dp), 1.0e-14_dp, "random pairs: distance - grid best <= 0")
      call check_range(worst_below, -huge(1.0_dp), 0.0_dp, "random pairs: distance >= grid best - half a cell")
   end subroutine check_against_brute_force

   subroutine check_crossings()
      real(dp), parameter :: a0(3) = [-1.0_dp, 0.0_dp, 0.0_dp], a1(3) = [1.0_dp, 0.0_dp, 0.0_dp]
      real(dp) :: tau, offset(3), angle, b0_end(3), b1_end(3)
      logical :: crossed
      integer :: k, count_crossed

      ! b across a, moving down from z = 0.5 to z = -0.5: V is linear, zero at tau = 1/2
      call crossed_in_step(a0, a1, [0.0_dp, -1.0_dp, 0.5_dp], [0.0_dp, 1.0_dp, 0.5_dp], &
         & a0, a1, [0.0_dp, -1.0_dp, -0.5_dp], [0.0_dp, 1.0_dp, -0.5_dp], crossed, tau)
      call check(crossed, "b drops through a: crossed")
      call check_close(tau, 0.5_dp, 1.0e-14_dp, "b drops through a: at mid-step")
      ! a crossing on the boundary of two steps counts in the first, not the second
      call crossed_in_step(a0, a1, [0.0_dp, -1.0_dp, 0.5_dp], [0.0_dp, 1.0_dp, 0.5_dp], &
         & a0, a1, [0.0_dp, -1.0_dp, 0.0_dp], [0.0_dp, 1.0_dp, 0.0_dp], crossed, tau)
      call check(crossed .and. tau == 1.0_dp, "a step that ends on a: crossed, at its end")
      call crossed_in_step(a0, a1, [0.0_dp, -1.0_dp, 0.0_dp], [0.0_dp, 1.0_dp, 0.0_dp], &
         & a0, a1, [0.0_dp, -1.0_dp, -0.5_dp], [0.0_dp, 1.0_dp, -0.5_dp], crossed, tau)
      call check(.not. crossed, "the step that starts on a: not counted again")
      ! the same motion stopping short of a
      call crossed_in_step(a0, a1, [0.0_dp, -1.0_dp, 0.5_dp], [0.0_dp, 1.0_dp, 0.5_dp], &
         & a0, a1, [0.0_dp, -1.0_dp, 0.1_dp], [0.0_dp, 1.0_dp, 0.1_dp], crossed, tau)
      call check(.not. crossed, "b stops above a: no crossing")
      ! through a's line but past its end (closest point not interior to a)
      call crossed_in_step(a0, a1, [2.0_dp, -1.0_dp, 0.5_dp], [2.0_dp, 1.0_dp, 0.5_dp], &
         & a0, a1, [2.0_dp, -1.0_dp, -0.5_dp], [2.0_dp, 1.0_dp, -0.5_dp], crossed, tau)
      call check(.not. crossed, "b passes beside a's end: no crossing")
      ! a's end passes between b's ends only after the plane is crossed elsewhere:
      ! b slides along y so that a's plane is crossed with b's end off a
      call crossed_in_step(a0, a1, [0.0_dp, 1.5_dp, 0.5_dp], [0.0_dp, 3.5_dp, 0.5_dp], &
         & a0, a1, [0.0_dp, 0.5_dp, -0.5_dp], [0.0_dp, 2.5_dp, -0.5_dp], crossed, tau)
      call check(.not. crossed, "b's span misses a when it crosses the plane: no crossing")
      ! the same drop, far from the origin (an orbit frame's offset): no false verdict
      offset = [7.0e3_dp, -3.0e3_dp, 5.0e2_dp]
      call crossed_in_step(a0 + offset, a1 + offset, [0.0_dp, -1.0_dp, 1.0e-6_dp] + offset, &
         & [0.0_dp, 1.0_dp, 1.0e-6_dp] + offset, a0 + offset, a1 + offset, [0.0_dp, -1.0_dp, -1.0e-6_dp] + offset, &
         & [0.0_dp, 1.0_dp, -1.0e-6_dp] + offset, crossed, tau)
      call check(crossed, "a 2 um drop through a, 7 km from the origin: crossed")
      ! both in the plane z = 0 the whole step, b swept across a: V = 0, no crossing by SPEC §8
      call crossed_in_step(a0, a1, [-0.5_dp, 0.5_dp, 0.0_dp], [-0.5_dp, 1.5_dp, 0.0_dp], &
         & a0, a1, [-0.5_dp, -1.5_dp, 0.0_dp], [-0.5_dp, -0.5_dp, 0.0_dp], crossed, tau)
      call check(.not. crossed, "motion within a plane: no crossing counted")
      ! b turning about the z axis at height 0.5 while dropping, so V is cubic in
      ! tau: it crosses a once, before its end reaches x = 1; counted by
      ! sampling the closest points along the motion
      count_crossed = 0
      do k = 1, 8
         angle = 0.2_dp*k
         b0_end = [-sin(angle), -cos(angle), -0.5_dp]
         b1_end = [sin(angle), cos(angle), -0.5_dp]
         call crossed_in_step(a0, a1, [0.0_dp, -1.0_dp, 0.5_dp], [0.0_dp, 1.0_dp, 0.5_dp], &
            & a0, a1, b0_end, b1_end, crossed, tau)
         if (crossed) count_crossed = count_crossed + 1
         call check(crossed .eqv. sampled_crossing(a0, a1, [0.0_dp, -1.0_dp, 0.5_dp], [0.0_dp, 1.0_dp, 0.5_dp], &
            & b0_end, b1_end), "turning drop agrees with a sampled search")
      end do
      call check(count_crossed == 8, "the turning drop always crosses a (b's centre stays at x = 0)")
   end subroutine check_crossings

   !> a crossing by brute force: V changes sign between two of 10^5 samples
   !> and the closest points there are interior (a fixed, b moving)
   logical function sampled_crossing(a0, a1, b0s, b1s, b0e, b1e)
      real(dp), intent(in) :: a0(3), a1(3), b0s(3), b1s(3), b0e(3), b1e(3)
      integer, parameter :: n = 100000
      real(dp) :: v_old, v, f, s, u, d, b0(3), b1(3)
      integer :: k

      sampled_crossing = .false.
      v_old = oriented_volume(a0, a1, b0s, b1s)
      do k = 1, n
         f = real(k, dp)/n
         b0 = b0s + f*(b0e - b0s)
         b1 = b1s + f*(b1e - b1s)
         v = oriented_volume(a0, a1, b0, b1)
         if ((v < 0.0_dp) .neqv. (v_old < 0.0_dp)) then
            call closest_points(a0, a1, b0, b1, s, u, d)
            if (s > 0.0_dp .and. s < 1.0_dp .and. u > 0.0_dp .and. u < 1.0_dp) sampled_crossing = .true.
         end if
         v_old = v
      end do
   end function sampled_crossing
end program test_segments
