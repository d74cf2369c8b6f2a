!> Unit test of the crossing detector (pynet_crossings): a tether dropped
!> through another in many small steps is counted exactly once, one
!> stopping short is not, and a tether swept back through counts again;
!> the same drop while both tethers fall fast together counts once too;
!> setup reserves the pair list, and steps keep it.
program test_crossings
   use pynet_kinds, only : dp
   use pynet_crossings, only : crossing_detector
   use pynet_check, only : check, finish
   implicit none

   type(crossing_detector) :: detector
   real(dp) :: x(3, 6), x_old(3, 6), x_first(3, 6)
   integer :: element_node(2, 3), k, n_steps
   real(dp) :: drop

   ! A along x (nodes 1-2-3, two elements), B along y above A's first element
   x = reshape([-1.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 1.0_dp, 0.0_dp, 0.0_dp, &
      & -0.5_dp, -1.0_dp, 0.01_dp, -0.5_dp, 1.0_dp, 0.01_dp, 9.0_dp, 9.0_dp, 9.0_dp], [3, 6])
   element_node = reshape([1, 2, 2, 3, 4, 5], [2, 3])
   x_first = x
   call detector%setup(element_node)
   call check(detector%pairs%capacity() == 16, "setup reserves the pair list (16 pairs, at least 4 per element)")

   ! 20 m/s for 1 ms in steps of 2e-5 s (0.4 mm a step): B drops through A
   n_steps = 50
   drop = 20.0_dp*2.0e-5_dp
   do k = 1, n_steps
      x_old = x
      x(3, 4:5) = x(3, 4:5) - drop
      if (detector%count_step(6, x_old, x) > 1) call check(.false., "at most one crossing in a step")
   end do
   call check(detector%total == 1, "B dropped through A in 50 steps: one crossing")
   ! B's end swept back up through A beside its end: no crossing (outside A)
   do k = 1, n_steps
      x_old = x
      x(1, 4:5) = x(1, 4:5) - 0.05_dp
      if (k == 25) x(3, 4:5) = x(3, 4:5) + 0.04_dp
      if (detector%count_step(6, x_old, x) > 0) call check(.false., "no crossing when passing beside A")
   end do
   call check(detector%total == 1, "passing beside A's end adds none")
   ! back over A and down through it again: a second crossing
   x(1, 4:5) = 0.5_dp
   x(3, 4:5) = 0.005_dp
   do k = 1, n_steps
      x_old = x
      x(3, 4:5) = x(3, 4:5) - 0.0004_dp
      if (detector%count_step(6, x_old, x) > 1) call check(.false., "at most one crossing in a step")
   end do
   call check(detector%total == 2, "down through A's second element: two in all")
   call check(detector%pairs%capacity() == 16, "the steps kept the reserved list")

   ! both tethers falling at 50 m/s (2.5 skins of the relative motion a step), B through A at 20 m/s
   x = x_first
   call detector%setup(element_node)
   do k = 1, n_steps
      x_old = x
      x(3, :) = x(3, :) - 50.0_dp*2.0e-5_dp
      x(3, 4:5) = x(3, 4:5) - drop
      if (detector%count_step(6, x_old, x) > 1) call check(.false., "at most one crossing in a step")
   end do
   call check(detector%total == 1, "falling together, B dropped through A: one crossing")

   ! one large step (B moves 40 mm, 0.4 of the chords' mean length, as an adaptive
   ! method's step over a slack net): the step's own swept list finds the crossing
   x = x_first
   call detector%setup(element_node)
   x_old = x
   x(3, 4:5) = x(3, 4:5) - 0.04_dp
   call check(detector%count_step(6, x_old, x) == 1, "one 40 mm step through A: one crossing")
   x_old = x
   x(1, 4:5) = x(1, 4:5) + 0.3_dp
   call check(detector%count_step(6, x_old, x) == 0, "a 0.3 m step sideways below A: none")
   call check(detector%pairs%capacity() == 16, "large steps kept the reserved list")
   call finish()
end program test_crossings
