!> Unit-level timings of pynet's self-contact and crossing detection on one
!> net state (bench/contact_cost.py writes the state and reads the lines
!> printed here). It links the core's own contact modules (compiled from
!> fortran/core by contact_cost.py), so what is timed is the code a run
!> executes, split into the parts a run cannot report on its own:
!>
!>   build        the contact pair list (broad phase), reach = thickness
!>   check        needs_rebuild: has a node moved more than skin/2
!>   forces       contact_model%add_forces with the list valid: the law of
!>                every listed pair (narrow phase) and the per-node gather
!>   cross_build  the crossing detector's list (reach 0, skin 8 steps' motion)
!>   cross_step   the crossing detector's step test with its list valid
!>
!> Each time is process CPU seconds per call (cpu_time), the calls repeated
!> until one timing lasts about the target. One thread (no OpenMP here).
!> Usage: contact_cost STATE_FILE TARGET_SECONDS
program contact_cost
   use pynet_kinds, only : dp
   use pynet_contact_law, only : contact_parameters
   use pynet_contact_pairs, only : contact_pairs
   use pynet_contact, only : contact_model
   use pynet_crossings, only : crossing_detector
   implicit none

   integer :: n, m, unit, first_capacity, k
   real(dp) :: skin, dt, target, checksum
   integer, allocatable :: element_node(:, :)
   real(dp), allocatable :: x(:, :), v(:, :), x_end(:, :), force(:, :)
   type(contact_parameters) :: law
   type(contact_pairs) :: pairs
   type(contact_model) :: contact
   type(crossing_detector) :: detector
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
   call time_it("build")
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
   call time_it("cross_build")
   call time_it("cross_step")
   write(*, "(a, 1x, es12.5)") "checksum", checksum

contains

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
