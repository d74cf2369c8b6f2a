!> Unit tests of the contact model (pynet_contact) on four straight tethers
!> laid across one another: which pairs touch, the clusters they form, the
!> nodes in them, the potential, and the node forces against the pairs'
!> own forces added directly.
program test_contact
   use pynet_kinds, only : dp
   use pynet_contact_law, only : contact_parameters, pair_contact
   use pynet_contact, only : contact_model, entanglement_type
   use pynet_check, only : check, check_close, check_range, finish
   implicit none

   type(contact_model) :: contact
   type(contact_parameters) :: law
   type(entanglement_type) :: index
   real(dp) :: x(3, 9), v(3, 9), force(3, 9), expected(3, 9), pair_f(3, 4), energy, damping, friction
   real(dp) :: damping_power, friction_power
   integer :: element_node(2, 5)
   logical :: active
   integer :: p, k, nodes(4)

   ! A: two elements along x at z = 0; B crosses A's first 0.3 mm above,
   ! C crosses A's second 0.3 mm below, D lies 4 m away
   x = reshape([-1.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 1.0_dp, 0.0_dp, 0.0_dp, &
      & -0.5_dp, -1.0_dp, 3.0e-4_dp, -0.5_dp, 1.0_dp, 3.0e-4_dp, &
      & 0.5_dp, -1.0_dp, -3.0e-4_dp, 0.5_dp, 1.0_dp, -3.0e-4_dp, &
      & 5.0_dp, -1.0_dp, 0.0_dp, 5.0_dp, 1.0_dp, 0.0_dp], [3, 9])
   element_node = reshape([1, 2, 2, 3, 4, 5, 6, 7, 8, 9], [2, 5])
   v = 0.0_dp
   v(:, 4:5) = spread([0.0_dp, 0.0_dp, -0.2_dp], 2, 2)
   law%thickness = 5.0e-4_dp
   law%stiffness = 1.0e5_dp
   law%damping = 2.0_dp
   law%friction = 0.3_dp
   call contact%setup(element_node, law, skin=0.01_dp)

   force = 0.0_dp
   call contact%add_forces(x, v, force, damping_power, friction_power)
   call check(contact%pairs%n_pairs == 2, "two candidate pairs: (A1, B) and (A2, C)")
   index = contact%entanglement(x)
   call check(index%pairs_in_contact == 2, "two pairs in contact")
   call check(index%clusters == 2, "two clusters: a shared node is no contact")
   call check_close(index%node_share, 7.0_dp/9.0_dp, 1.0e-15_dp, "7 of the 9 nodes are in a cluster")
   call check_close(contact%potential(x), 2*0.5_dp*law%stiffness*(2.0e-4_dp)**2, 1.0e-15_dp, &
      & "the potential is the two overlaps' k delta^2 / 2")

   ! the gathered node forces are the pairs' own forces added node by node
   expected = 0.0_dp
   do p = 1, contact%pairs%n_pairs
      nodes = [element_node(:, contact%pairs%pair(1, p)), element_node(:, contact%pairs%pair(2, p))]
      call pair_contact(law, x(:, nodes), v(:, nodes), pair_f, energy, damping, friction, active)
      do k = 1, 4
         expected(:, nodes(k)) = expected(:, nodes(k)) + pair_f(:, k)
      end do
   end do
   call check(all(force == expected), "node forces = the pairs' forces added node by node, to the bit")
   call check_range(maxval(abs(sum(force, dim=2))), 0.0_dp, 8*epsilon(1.0_dp)*maxval(abs(force)), &
      & "the node forces sum to zero")
   call check_close(damping_power, law%damping*0.2_dp**2, 1.0e-12_dp, &
      & "damping power of B approaching A at 0.2 m/s: c d'^2")
   call check(all(force(:, 8:9) == 0.0_dp), "D feels nothing")

   ! B lifted clear of A: one pair in contact, one cluster, 4 of 9 nodes
   x(3, 4:5) = 1.0e-3_dp
   index = contact%entanglement(x)
   call check(index%pairs_in_contact == 1 .and. index%clusters == 1, "B lifted: one pair, one cluster")
   call check_close(index%node_share, 4.0_dp/9.0_dp, 1.0e-15_dp, "B lifted: 4 of the 9 nodes")
   call finish()
end program test_contact
