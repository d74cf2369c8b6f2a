!> Unit test of the crossing detector (pynet_crossings): a tether dropped
!> through another in many small steps is counted exactly once, one
!> stopping short is not, and a tether swept back through counts again;
!> the same drop while both tethers fall fast together counts once too;
!> setup reserves the pair list, and steps keep it; in a moving tangle the
!> detector counts what a test of every pair at every step counts, also
!> when given a contact pair list to use, and then builds no list itself;
!> a tether thrown through a resting net is counted as every pair counts,
!> its elements tested apart as movers, the list rarely rebuilt, the same
!> when told that each step continues the last; nets of no and of one
!> element count none.
program test_crossings
   use pynet_kinds, only : dp
   use pynet_crossings, only : crossing_detector
   use pynet_contact_pairs, only : contact_pairs
   use pynet_segments, only : crossed_in_step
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
   call tangle()
   call thrown_through_net()
   call no_pairs()
   call finish()

contains

   !> a random walk of 150 chords of 50 mm in a 0.2 m box, every node moving
   !> at up to 2 m/s (0.1 to 2 mm a step, some 30 chords' motion in all):
   !> the detector's count (its skin adapting, its lists rebuilt) against
   !> every pair sharing no node tested at every step
   subroutine tangle()
      integer, parameter :: n_chord = 150, n_step = 300
      real(dp), parameter :: dt = 1.0e-3_dp
      real(dp) :: at(3, n_chord + 1), velocity(3, n_chord + 1), before(3, n_chord + 1), direction(3), tau
      integer :: links(2, n_chord), i, e, f, step, brute, counted, counted_listed, contact_builds
      logical :: crossed
      type(crossing_detector) :: tangled, borrowing
      type(contact_pairs) :: contact
      character(len=80) :: line

      at(:, 1) = 0.1_dp
      do i = 2, n_chord + 1
         call random_number(direction)
         direction = 2*direction - 1
         at(:, i) = at(:, i - 1) + 0.05_dp*direction/norm2(direction)
         at(:, i) = 0.2_dp - abs(0.2_dp - abs(at(:, i)))
         links(:, i - 1) = [i - 1, i]
      end do
      call random_number(velocity)
      velocity = 2*(2*velocity - 1)/sqrt(3.0_dp)
      call tangled%setup(links)
      call borrowing%setup(links)
      brute = 0
      counted = 0
      counted_listed = 0
      contact_builds = 0
      do step = 1, n_step
         before = at
         at = at + dt*velocity
         counted = counted + tangled%count_step(n_chord + 1, before, at)
         ! as a run with contact does: its list checked (and rebuilt) at the step's end
         if (contact%needs_rebuild(at)) then
            call contact%build(at, links, 0.5e-3_dp, 10.0e-3_dp)
            contact_builds = contact_builds + 1
         end if
         counted_listed = counted_listed + borrowing%count_step(n_chord + 1, before, at, contact)
         do e = 1, n_chord
            do f = e + 2, n_chord
               call crossed_in_step(before(:, links(1, e)), before(:, links(2, e)), before(:, links(1, f)), &
                  & before(:, links(2, f)), at(:, links(1, e)), at(:, links(2, e)), at(:, links(1, f)), &
                  & at(:, links(2, f)), crossed, tau)
               if (crossed) brute = brute + 1
            end do
         end do
      end do
      write(line, "('(', i0, ' crossings, ', i0, ' builds)')") brute, tangled%pairs%n_builds
      call check(brute > 5 .and. counted == brute .and. tangled%total == brute, &
         & "a moving tangle: the detector counts every crossing of all pairs "//trim(line))
      write(line, "('(', i0, ' builds of its own, ', i0, ' of the contact list)')") borrowing%pairs%n_builds, &
         & contact_builds
      call check(counted_listed == brute .and. borrowing%counted_listed, &
         & "given the contact list, the same count, and it says it used it "//trim(line))
      call check(borrowing%pairs%n_builds < contact_builds, "building its own list only where the contact list "// &
         & "does not hold for the step's start")
   end subroutine tangle
   !> a 10 x 10 net at rest (nodes 4 cm apart, 1 mm of jitter off its
   !> plane) and a 10 cm tether thrown down through it at 2.2 m/s: only
   !> the tether's nodes leave the skin, so they are movers and the list of
   !> the net's pairs stands; the count is every pair's, also told that
   !> each step continues the last
   subroutine thrown_through_net()
      integer, parameter :: side = 10, n_net = side*side, n_step = 200
      integer, parameter :: n_link = 2*side*(side - 1) + 1
      real(dp), parameter :: dt = 1.0e-3_dp, velocity(3) = [1.0_dp, 0.3_dp, -2.0_dp]
      real(dp) :: at(3, n_net + 2), before(3, n_net + 2), jitter, tau
      integer :: links(2, n_link), i, j, e, f, step, brute, counted, counted_continuing, n_links
      logical :: crossed
      type(crossing_detector) :: plain, continuing
      character(len=80) :: line

      n_links = 0
      do j = 1, side
         do i = 1, side
            call random_number(jitter)
            at(:, i + side*(j - 1)) = [0.04_dp*i, 0.04_dp*j, 1.0e-3_dp*(jitter - 0.5_dp)]
            if (i < side) then
               n_links = n_links + 1
               links(:, n_links) = [i + side*(j - 1), i + 1 + side*(j - 1)]
            end if
            if (j < side) then
               n_links = n_links + 1
               links(:, n_links) = [i + side*(j - 1), i + side*j]
            end if
         end do
      end do
      at(:, n_net + 1) = [0.1_dp, 0.15_dp, 0.05_dp]
      at(:, n_net + 2) = [0.17_dp, 0.22_dp, 0.06_dp]
      n_links = n_links + 1
      links(:, n_links) = [n_net + 1, n_net + 2]
      call plain%setup(links)
      call continuing%setup(links)
      brute = 0
      counted = 0
      counted_continuing = 0
      do step = 1, n_step
         before = at
         at(:, n_net + 1:) = at(:, n_net + 1:) + dt*spread(velocity, 2, 2)
         counted = counted + plain%count_step(n_net + 2, before, at)
         counted_continuing = counted_continuing + continuing%count_step(n_net + 2, before, at, continues=step > 1)
         do e = 1, n_links
            do f = e + 1, n_links
               if (any(links(:, e) == links(1, f)) .or. any(links(:, e) == links(2, f))) cycle
               call crossed_in_step(before(:, links(1, e)), before(:, links(2, e)), before(:, links(1, f)), &
                  & before(:, links(2, f)), at(:, links(1, e)), at(:, links(2, e)), at(:, links(1, f)), &
                  & at(:, links(2, f)), crossed, tau)
               if (crossed) brute = brute + 1
            end do
         end do
      end do
      write(line, "('(', i0, ' crossings, ', i0, ' builds, ', i0, ' steps with movers)')") brute, &
         & plain%pairs%n_builds, plain%n_mover_steps
      call check(brute >= 1 .and. counted == brute .and. counted_continuing == brute, &
         & "a tether thrown through a resting net: every crossing of all pairs "//trim(line))
      call check(plain%n_mover_steps > n_step/2 .and. plain%pairs%n_builds < n_step/10, &
         & "its nodes are movers and the net's list is rarely rebuilt")
      call check(continuing%pairs%n_builds == plain%pairs%n_builds, "continuing steps build the same lists")
   end subroutine thrown_through_net

   !> nets with no element and with one: nothing to pair, nothing counted
   subroutine no_pairs()
      type(crossing_detector) :: empty, single
      integer :: none(2, 0)
      real(dp) :: x0(3, 2), x1(3, 2)
      integer :: counts(2)

      x0 = reshape([0.0_dp, 0.0_dp, 0.0_dp, 1.0_dp, 0.0_dp, 0.0_dp], [3, 2])
      x1 = x0 + 0.5_dp
      call empty%setup(none, 2)
      counts(1) = empty%count_step(2, x0, x1)
      counts(2) = empty%count_step(2, x1, x0, continues=.true.)
      call check(all(counts == 0), "a net of no element counts none")
      call single%setup(reshape([1, 2], [2, 1]))
      counts(1) = single%count_step(2, x0, x1)
      counts(2) = single%count_step(2, x1, x0, continues=.true.)
      call check(all(counts == 0), "a net of one element counts none")
   end subroutine no_pairs
end program test_crossings
