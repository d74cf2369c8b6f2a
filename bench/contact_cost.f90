!> Unit-level timings of pynet's self-contact and crossing detection on one
!> net state (bench/contact_cost.py writes the state and reads the lines
!> printed here). It links the core's own contact modules (compiled from
!> fortran/core by contact_cost.py), so what is timed is the code a run
!> executes, split into the parts a run cannot report on its own:
!>
!>   build        the contact pair list (broad phase), reach = thickness
!>   build_previous  the same list by the previous build (hash table,
!>                bench/contact_pairs_previous.f90), for before/after in one run
!>   check        needs_rebuild: has a node moved more than skin/2
!>   forces       contact_model%add_forces with the list valid: the law of
!>                every listed pair (narrow phase) and the per-node gather
!>   cross_build  the crossing detector's list (reach 0, skin 8 steps' motion)
!>   cross_step   the crossing detector's step test with its list valid
!>   cross_build_previous  the crossing detector's list by the previous build
!>
!> "same" lines say whether the two builds gave identical lists (1) or not (0).
!>
!> With SWEEP_STEPS and a list of skins, it then replays SWEEP_STEPS steps
!> of the state's linear motion (x + k dt v) per skin, and prints per step:
!>   sweep contact  contact_model%add_forces at that skin (its own rebuild
!>                  checks and builds, the forces of the listed pairs)
!>   sweep cross    the crossing test with that skin fixed (count_step's
!>                  rebuild rule, reach 0)
!>   sweep cross_adaptive  crossing_detector%count_step (its own skin)
!>   sweep base     the replay alone (updating the positions, the clock)
!> each with the CPU seconds per step (the replay's included), the builds
!> and the pairs at the end, and the steps; a sweep stops after 2 CPU
!> seconds (a skin that lists too much).
!> Usage: contact_cost STATE_FILE TARGET_SECONDS [SWEEP_STEPS SKIN[,SKIN...]]
!>
!> Each time is process CPU seconds per call (cpu_time), the calls repeated
!> until one timing lasts about the target. One thread (no OpenMP here).
program contact_cost
   use pynet_kinds, only : dp
   use pynet_contact_law, only : contact_parameters
   use pynet_contact_pairs, only : contact_pairs
   use pynet_contact, only : contact_model
   use pynet_crossings, only : crossing_detector
   use previous_contact_pairs, only : previous_pairs
   use pynet_segments, only : crossed_in_step
   implicit none

   integer :: n, m, unit, first_capacity, k, sweep_steps, n_skins
   real(dp), allocatable :: skins(:)
   real(dp) :: skin, dt, target, checksum
   integer, allocatable :: element_node(:, :)
   real(dp), allocatable :: x(:, :), v(:, :), x_end(:, :), force(:, :)
   type(contact_parameters) :: law
   type(contact_pairs) :: pairs
   type(contact_model) :: contact
   type(crossing_detector) :: detector
   type(previous_pairs) :: previous
   character(len=4096) :: path, text

   call get_command_argument(1, path)
   call get_command_argument(2, text)
   read(text, *) target
   open(newunit=unit, file=trim(path), access="stream", form="unformatted", status="old", action="read")
   read(unit) n, m
   read(unit) law%thickness, skin, law%stiffness, law%damping, dt
   allocate(element_node(2, m), x(3, n), v(3, n), force(3, n))
   read(unit) element_node, x, v
   close(unit)
   x_end = x + dt*v
   checksum = 0.0_dp

   ! the capacity a fresh list starts with, then what one build makes of it
   call pairs%build(x, element_node, law%thickness, skin)
   first_capacity = max(16, 4*m)
   write(*, "(a, 4(1x, i0))") "pairs", pairs%n_pairs, size(pairs%pair, 2), first_capacity, m
   call previous%build(x, element_node, law%thickness, skin)
   write(*, "(a, 1x, i0)") "same", merge(1, 0, same_list())
   call time_it("build")
   call time_it("build_previous")
   call time_it("check")

   call contact%setup(element_node, law, skin)
   force = 0.0_dp
   call work("forces")
   write(*, "(a, 1x, es12.5)") "force_norm", sqrt(sum(force**2))
   call time_it("forces")

   call detector%setup(element_node)
   k = detector%count_step(n, x, x_end)
   write(*, "(a, 3(1x, i0), 1x, es12.5)") "cross_pairs", detector%pairs%n_pairs, size(detector%pairs%pair, 2), &
      & k, detector%pairs%skin
   call previous%build(x, element_node, 0.0_dp, detector%pairs%skin)
   write(*, "(a, 1x, i0)") "cross_same", merge(1, 0, same_list(detector%pairs))
   call time_it("cross_build")
   call time_it("cross_build_previous")
   call time_it("cross_step")
   if (command_argument_count() >= 4) then
      call get_command_argument(3, text)
      read(text, *) sweep_steps
      call get_command_argument(4, text)
      n_skins = count([(text(k:k) == ",", k = 1, len_trim(text))]) + 1
      allocate(skins(n_skins))
      read(text, *) skins
      do k = 1, n_skins
         call sweep(skins(k))
      end do
   end if
   write(*, "(a, 1x, es12.5)") "checksum", checksum

contains

   !> the sweep lines of one skin (see the header)
   subroutine sweep(skin_now)
      real(dp), intent(in) :: skin_now
      type(contact_model) :: model
      type(contact_pairs) :: list
      type(crossing_detector) :: adaptive
      real(dp), allocatable :: x_now(:, :), x_next(:, :)
      real(dp) :: damping_power, friction_power
      real :: start, finish
      integer :: step, p, steps, builds, crossings
      integer :: a(2), b(2)
      logical :: crossed
      real(dp) :: tau

      ! the replay's own cost (the motion's updates, the clock): subtracted
      ! from the lines below by contact_cost.py
      if (skin_now == skins(1)) then
         x_next = x
         call cpu_time(start)
         do step = 1, sweep_steps
            x_now = x_next
            x_next = x + (step*dt)*v
            checksum = checksum + x_now(1, 1)
            call cpu_time(finish)
         end do
         write(*, "(a, 1x, a, 1x, es12.5, 1x, es12.5, 3(1x, i0))") "sweep", "base", 0.0_dp, &
            & (finish - start)/sweep_steps, 0, 0, sweep_steps
      end if

      call model%setup(element_node, law, skin_now)
      x_next = x
      call cpu_time(start)
      do step = 1, sweep_steps
         x_now = x_next
         x_next = x + (step*dt)*v
         force = 0.0_dp
         call model%add_forces(x_now, v, force, damping_power, friction_power)
         checksum = checksum + damping_power
         call cpu_time(finish)
         if (finish - start > 2.0) exit
      end do
      steps = min(step, sweep_steps)
      write(*, "(a, 1x, a, 1x, es12.5, 1x, es12.5, 3(1x, i0))") "sweep", "contact", skin_now, &
         & (finish - start)/steps, model%pairs%n_builds, model%pairs%n_pairs, steps

      call list%reserve(n, m)
      crossings = 0
      call cpu_time(start)
      x_next = x
      do step = 1, sweep_steps
         x_now = x_next
         x_next = x + (step*dt)*v
         if (list%needs_rebuild(x_next)) call list%build(x_now, element_node, 0.0_dp, skin_now)
         do p = 1, list%n_pairs
            a = element_node(:, list%pair(1, p))
            b = element_node(:, list%pair(2, p))
            call crossed_in_step(x_now(:, a(1)), x_now(:, a(2)), x_now(:, b(1)), x_now(:, b(2)), &
               & x_next(:, a(1)), x_next(:, a(2)), x_next(:, b(1)), x_next(:, b(2)), crossed, tau)
            if (crossed) crossings = crossings + 1
         end do
         call cpu_time(finish)
         if (finish - start > 2.0) exit
      end do
      steps = min(step, sweep_steps)
      checksum = checksum + crossings
      write(*, "(a, 1x, a, 1x, es12.5, 1x, es12.5, 3(1x, i0))") "sweep", "cross", skin_now, &
         & (finish - start)/steps, list%n_builds, list%n_pairs, steps

      ! the detector's own skin: once per sweep is enough (it does not depend on skin_now)
      if (skin_now /= skins(1)) return
      call adaptive%setup(element_node, n)
      builds = 0
      call cpu_time(start)
      x_next = x
      do step = 1, sweep_steps
         x_now = x_next
         x_next = x + (step*dt)*v
         checksum = checksum + adaptive%count_step(n, x_now, x_next)
         call cpu_time(finish)
         if (finish - start > 2.0) exit
      end do
      steps = min(step, sweep_steps)
      write(*, "(a, 1x, a, 1x, es12.5, 1x, es12.5, 3(1x, i0))") "sweep", "cross_adaptive", adaptive%pairs%skin, &
         & (finish - start)/steps, adaptive%pairs%n_builds, adaptive%pairs%n_pairs, steps
   end subroutine sweep

   !> whether `previous` holds the same pairs as `list` (default: pairs)
   logical function same_list(list)
      type(contact_pairs), intent(in), optional :: list

      if (present(list)) then
         same_list = list%n_pairs == previous%n_pairs
         if (same_list) same_list = all(list%pair(:, 1:list%n_pairs) == previous%pair(:, 1:previous%n_pairs))
      else
         same_list = pairs%n_pairs == previous%n_pairs
         if (same_list) same_list = all(pairs%pair(:, 1:pairs%n_pairs) == previous%pair(:, 1:previous%n_pairs))
      end if
   end function same_list

   !> CPU seconds per call of work(name), repeated to last about `target`
   subroutine time_it(name)
      character(len=*), intent(in) :: name
      real :: start, finish
      integer :: count, i

      call work(name)
      count = 1
      do
         call cpu_time(start)
         do i = 1, count
            call work(name)
         end do
         call cpu_time(finish)
         if (finish - start >= target .or. count >= 2**24) exit
         ! aim straight at the target from what this try took
         count = max(2*count, int(count*1.2*target/max(finish - start, 1.0e-6)))
      end do
      write(*, "(a, 1x, a, 1x, es12.5, 1x, i0)") "time", name, (finish - start)/count, count
   end subroutine time_it

   !> one call of the timed part `name`
   subroutine work(name)
      character(len=*), intent(in) :: name
      real(dp) :: damping_power, friction_power

      select case (name)
      case ("build")
         call pairs%build(x, element_node, law%thickness, skin)
         checksum = checksum + pairs%n_pairs
      case ("build_previous")
         call previous%build(x, element_node, law%thickness, skin)
         checksum = checksum + previous%n_pairs
      case ("cross_build_previous")
         call previous%build(x, element_node, 0.0_dp, detector%pairs%skin)
         checksum = checksum + previous%n_pairs
      case ("check")
         if (pairs%needs_rebuild(x_end)) checksum = checksum + 1
      case ("forces")
         call contact%add_forces(x, v, force, damping_power, friction_power)
         checksum = checksum + damping_power
      case ("cross_build")
         call detector%pairs%build(x, element_node, 0.0_dp, detector%pairs%skin)
         checksum = checksum + detector%pairs%n_pairs
      case ("cross_step")
         checksum = checksum + detector%count_step(n, x, x_end)
      end select
   end subroutine work
end program contact_cost
