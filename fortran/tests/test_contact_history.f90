!> Unit tests of the memory behind the lasting-tangle index
!> (pynet_contact_history) and of the index itself (pynet_contact): how long
!> a pair has been in contact without a break, on sequences of observations
!> whose answer is known by counting: a contact that goes on, one that
!> breaks and starts again, one that ends between two observations, a run
!> that goes back to an event, a table that must grow.
program test_contact_history
   use pynet_kinds, only : dp
   use pynet_contact_history, only : contact_history
   use pynet_contact_law, only : contact_parameters
   use pynet_contact, only : contact_model, entanglement_type
   use pynet_check, only : check, check_close, finish
   implicit none

   type(contact_history) :: history
   type(contact_model) :: contact
   type(contact_parameters) :: law
   type(entanglement_type) :: index
   integer :: many(2, 300), k
   real(dp) :: x(3, 4)

   call history%observe(0.0_dp, reshape([1, 2, 3, 4], [2, 2]), 2)
   call history%observe(1.0_dp, reshape([1, 2, 2, 5], [2, 2]), 2)
   call history%observe(2.0_dp, reshape([1, 2], [2, 1]), 1)
   call check_close(history%duration(1, 2, 2.0_dp), 2.0_dp, 0.0_dp, "(1, 2) seen at 0, 1, 2: 2 s at t = 2")
   call check_close(history%duration(2, 5, 1.5_dp), 0.5_dp, 0.0_dp, &
      & "(2, 5) seen at 1, gone at 2: 0.5 s at t = 1.5, between the two")
   call check_close(history%duration(3, 4, 2.0_dp), 0.0_dp, 0.0_dp, "(3, 4) gone since t = 1: forgotten")
   call check_close(history%duration(1, 3, 2.0_dp), 0.0_dp, 0.0_dp, "a pair never seen: 0")
   call check(history%n == 2, "the table holds (1, 2) and (2, 5), which left contact just now")

   ! a break: (1, 2) not seen at 3, seen again at 4: its contact starts at 4
   call history%observe(3.0_dp, many, 0)
   call history%observe(4.0_dp, reshape([1, 2], [2, 1]), 1)
   call check_close(history%duration(1, 2, 4.0_dp), 0.0_dp, 0.0_dp, "(1, 2) broke at 3: 0 s at t = 4")

   ! back to an event at 4.5 after observing 5: what started at 5 is forgotten
   call history%observe(5.0_dp, reshape([1, 2, 7, 9], [2, 2]), 2)
   call history%observe(4.5_dp, reshape([1, 2], [2, 1]), 1)
   call check_close(history%duration(1, 2, 4.5_dp), 0.5_dp, 0.0_dp, "after going back: (1, 2) since 4")
   call check_close(history%duration(7, 9, 4.5_dp), 0.0_dp, 0.0_dp, "after going back: (7, 9) of t = 5 forgotten")

   ! a table larger than its first allocation, kept in (e, f) order
   do k = 1, 300
      many(:, k) = [k, 1000 + k]
   end do
   call history%observe(6.0_dp, many, 300)
   call history%observe(7.0_dp, many, 300)
   call check(history%n == 300, "300 pairs in the table")
   call check_close(history%duration(150, 1150, 7.0_dp), 1.0_dp, 0.0_dp, "pair 150 of 300: 1 s")
   call check_close(history%duration(1, 1001, 7.0_dp), 1.0_dp, 0.0_dp, "pair 1 of 300 (was (1, 2) before): 1 s")

   ! the index: B lies across A 0.3 mm above it (in contact at t_c = 0.5 mm),
   ! observed every 20 ms with a tangle time of 50 ms
   x = reshape([-1.0_dp, 0.0_dp, 0.0_dp, 1.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, -1.0_dp, 3.0e-4_dp, 0.0_dp, 1.0_dp, 3.0e-4_dp], [3, 4])
   law%thickness = 5.0e-4_dp
   law%stiffness = 1.0e5_dp
   call contact%setup(reshape([1, 2, 3, 4], [2, 2]), law, skin=0.01_dp, tangle_time=0.05_dp)
   do k = 0, 2
      call contact%observe(x, 0.02_dp*k)
   end do
   index = contact%entanglement(x, 0.04_dp)
   call check(index%pairs_in_contact == 1 .and. index%lasting_pairs == 0, "at 40 ms: in contact, not lasting")
   call check_close(index%longest_contact, 0.04_dp, 0.0_dp, "at 40 ms: in contact for 40 ms")
   call contact%observe(x, 0.06_dp)
   index = contact%entanglement(x, 0.06_dp)
   call check(index%lasting_pairs == 1, "at 60 ms: lasting (>= 50 ms)")
   index = contact%entanglement(x)
   call check(index%lasting_pairs == 0 .and. index%pairs_in_contact == 1, "no time given: no lasting count")
   ! B lifted clear at 80 ms, back at 100 ms: the contact starts again
   x(3, 3:4) = 1.0e-3_dp
   call contact%observe(x, 0.08_dp)
   x(3, 3:4) = 3.0e-4_dp
   call contact%observe(x, 0.1_dp)
   index = contact%entanglement(x, 0.1_dp)
   call check(index%lasting_pairs == 0 .and. index%longest_contact == 0.0_dp, "after a break: a new contact")
   call finish()
end program test_contact_history
