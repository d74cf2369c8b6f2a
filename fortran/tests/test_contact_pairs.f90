!> Unit tests of the contact broad phase (pynet_contact_pairs): the Verlet
!> list equals the brute-force list of close pairs, stays complete for
!> motions within half the skin, knows when it is not, and is the same on
!> a rebuild; that a common translation needs no rebuild; that a net with a
!> few long elements gets the brute-force list too; that structured nets
!> (flat, lying diagonally to the axes, folded in layers as when stowed,
!> with one element far away, moved far from the origin) and the swept
!> boxes of a step get the brute-force lists; and that reserve sizes the
!> arrays so a build allocates nothing.
program test_contact_pairs
   use pynet_kinds, only : dp
   use pynet_segments, only : closest_points
   use pynet_contact_pairs, only : contact_pairs
   use pynet_check, only : check, finish
   implicit none

   integer, parameter :: n_element = 600
   real(dp), parameter :: reach = 0.05_dp, skin = 0.04_dp
   real(dp), allocatable :: position(:, :), moved(:, :), step(:, :)
   integer, allocatable :: element_node(:, :), brute(:, :)
   type(contact_pairs) :: pairs
   integer :: n_brute, k, seed_size
   integer, allocatable :: seed(:), first_list(:, :)
   logical, allocatable :: active(:)
   character(len=80) :: line

   call random_seed(size=seed_size)
   seed = [(104729*k, k = 1, seed_size)]
   call random_seed(put=seed)
   call random_chain(position, element_node)

   call pairs%build(position, element_node, reach, skin)
   call brute_force(position, element_node, reach + skin, brute, n_brute)
   write(line, "('(', i0, ' pairs within reach + skin)')") n_brute
   call check(n_brute > 50, "the random chain has many close pairs "//trim(line))
   call check(pairs%n_pairs == n_brute, "the list has as many pairs as the brute-force search")
   call check(same_pairs(pairs%pair(:, 1:pairs%n_pairs), brute(:, 1:n_brute)), &
      & "the list is the brute-force list, in ascending (e, f) order")
   call check(all(pairs%pair(1, 1:pairs%n_pairs) < pairs%pair(2, 1:pairs%n_pairs)), "every pair has e < f")
   call check(.not. any(shares(pairs%pair(:, 1:pairs%n_pairs))), "no pair shares a node")

   ! every node moved by less than skin / 2: the list still holds every pair within reach
   allocate(step, mold=position)
   call random_number(step)
   step = (2*step - 1)
   do k = 1, size(step, 2)
      step(:, k) = 0.49_dp*skin*step(:, k)/max(norm2(step(:, k)), 1.0_dp)
   end do
   moved = position + step
   call check(.not. pairs%needs_rebuild(moved), "motions below skin / 2 need no rebuild")
   call brute_force(moved, element_node, reach, brute, n_brute)
   call check(all_listed(brute(:, 1:n_brute), pairs), "after them, every pair within reach is listed")
   moved(:, 17) = position(:, 17) + [0.0_dp, 0.0_dp, 0.51_dp*skin]
   call check(pairs%needs_rebuild(moved), "a node moved by more than skin / 2 asks for a rebuild")

   ! a rebuild from the same positions gives the same list, and allocates nothing new
   first_list = pairs%pair(:, 1:pairs%n_pairs)
   call pairs%build(position, element_node, reach, skin)
   call check(same_pairs(pairs%pair(:, 1:pairs%n_pairs), first_list), "a rebuild gives the same list")
   call check(pairs%n_builds == 2, "builds are counted")

   ! elements left out (still packed in the canister) are in no pair
   allocate(active(n_element))
   active = .true.
   active(1:n_element:2) = .false.
   call pairs%set_active(active)
   call check(pairs%needs_rebuild(position), "a new set of active elements asks for a rebuild")
   call pairs%build(position, element_node, reach, skin)
   call check(pairs%n_pairs > 0 .and. all(mod(pairs%pair(:, 1:pairs%n_pairs), 2) == 0), &
      & "with the odd elements left out, every pair is of even elements")
   call check(pairs%n_pairs == count(mod(first_list(1, :), 2) == 0 .and. mod(first_list(2, :), 2) == 0), &
      & "and they are the full list's pairs of even elements")
   call check(allocated(pairs%position_at_build), "set_active keeps the build positions' array (no new allocation)")

   ! a common translation far beyond skin / 2, plus small motions: no rebuild, and the list is complete
   active = .true.
   call pairs%set_active(active)
   call pairs%build(position, element_node, reach, skin)
   ! (each motion below skin / 4, so that the motions' box has a half-diagonal below skin / 2)
   moved = position + 0.5_dp*step
   do k = 1, size(moved, 2)
      moved(:, k) = moved(:, k) + [3.0_dp, -2.0_dp, 7.0_dp]*skin
   end do
   call check(.not. pairs%needs_rebuild(moved), "a shared translation of 8 skins plus motions below skin / 4: no rebuild")
   call brute_force(moved, element_node, reach, brute, n_brute)
   call check(all_listed(brute(:, 1:n_brute), pairs), "and every pair within reach is listed")
   moved(:, 5) = moved(:, 5) + [0.0_dp, 1.02_dp*skin, 0.0_dp]
   call check(pairs%needs_rebuild(moved), "one node 0.51 skin further than the others asks for a rebuild")

   ! a few elements 20 times longer than the rest: the cells follow the typical element
   call stretch_a_few(position)
   call pairs%build(position, element_node, reach, skin)
   call brute_force(position, element_node, reach + skin, brute, n_brute)
   write(line, "('(', i0, ' pairs)')") n_brute
   call check(same_pairs(pairs%pair(:, 1:pairs%n_pairs), brute(:, 1:n_brute)), &
      & "with 3 long elements the list is still the brute-force list "//trim(line))

   ! structured nets against the brute force
   call net_cases()

   ! reserve: room for 4 pairs per element before any build, kept by builds that fit
   block
      type(contact_pairs) :: fresh
      call fresh%reserve(size(position, 2), n_element)
      call check(fresh%capacity() == 4*n_element, "reserve makes room for 4 pairs per element")
      call fresh%build(position, element_node, 0.0_dp, 1.0e-3_dp)
      call brute_force(position, element_node, 1.0e-3_dp, brute, n_brute)
      write(line, "('(', i0, ' pairs)')") fresh%n_pairs
      call check(fresh%n_pairs == n_brute .and. n_brute > 0 .and. n_brute <= 4*n_element, &
         & "a list within 1 mm fits the reserve "//trim(line))
      call check(fresh%capacity() == 4*n_element, "a build that fits keeps the reserved arrays")
      call fresh%build(position, element_node, reach + 0.6_dp, skin)
      write(line, "('(', i0, ' pairs, capacity ', i0, ')')") fresh%n_pairs, fresh%capacity()
      call check(fresh%n_pairs > 4*n_element .and. fresh%capacity() >= fresh%n_pairs, &
         & "a list past the reserve grows "//trim(line))
   end block
   call finish()

contains

   !> square nets of 30 x 30 nodes (1,740 elements, 0.1 m): flat with
   !> jitter, turned 45 degrees about z and tilted, folded in layers 2 mm
   !> apart (every element has close neighbours, as in the canister), the
   !> folded one with one element 10 km away, and all of it 1e4 m from
   !> the origin; each list is the brute-force one
   subroutine net_cases()
      integer, parameter :: side = 30
      real(dp), allocatable :: net(:, :), jitter(:, :)
      integer, allocatable :: links(:, :), list(:, :)
      type(contact_pairs) :: grid
      real(dp) :: turn(3, 3), c, s
      integer :: n_list, i, j, n_node
      character(len=80) :: label

      n_node = side*side
      allocate(net(3, n_node), jitter(3, n_node), links(2, 2*side*(side - 1)))
      call random_number(jitter)
      n_list = 0
      do j = 1, side
         do i = 1, side
            net(:, i + side*(j - 1)) = [0.1_dp*i, 0.1_dp*j, 0.0_dp]
            if (i < side) then
               n_list = n_list + 1
               links(:, n_list) = [i + side*(j - 1), i + 1 + side*(j - 1)]
            end if
            if (j < side) then
               n_list = n_list + 1
               links(:, n_list) = [i + side*(j - 1), i + side*j]
            end if
         end do
      end do
      net = net + 2.0e-3_dp*(jitter - 0.5_dp)
      call compare(grid, net, links, 2.5e-3_dp, 0.0_dp, "flat net with 2 mm jitter")
      call compare(grid, net, links, 2.5e-3_dp, 0.2_dp, "flat net, skin 2 elements")
      c = cos(atan(1.0_dp))
      s = sin(atan(1.0_dp))
      turn = reshape([c, s, 0.0_dp, -s, c, 0.0_dp, 0.0_dp, 0.0_dp, 1.0_dp], [3, 3])
      net = matmul(turn, net)
      call compare(grid, net, links, 2.5e-3_dp, 0.0_dp, "net turned 45 degrees")
      call compare(grid, net, links, 0.1_dp, 0.0_dp, "turned, reach of the spacing")
      turn = reshape([1.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, c, s, 0.0_dp, -s, c], [3, 3])
      net = matmul(turn, net)
      call compare(grid, net, links, 2.5e-3_dp, 0.0_dp, "and tilted 45 degrees")
      call compare(grid, net, links, 0.1_dp, 0.0_dp, "tilted, reach of the spacing")
      ! an accordion fold: every 3 rows of nodes one layer, 2 mm above the last
      do j = 1, side
         do i = 1, side
            net(:, i + side*(j - 1)) = [0.1_dp*i, 0.1_dp*modulo(j - 1, 3), 2.0e-3_dp*((j - 1)/3)] &
               & + 1.0e-3_dp*(jitter(:, i + side*(j - 1)) - 0.5_dp)
            if (modulo((j - 1)/3, 2) == 1) net(2, i + side*(j - 1)) = 0.2_dp - net(2, i + side*(j - 1))
         end do
      end do
      call compare(grid, net, links, 2.5e-3_dp, 0.0_dp, "net folded in layers 2 mm apart")
      net(:, 1) = net(:, 2) + [1.0e4_dp, 0.0_dp, 0.0_dp]
      call compare(grid, net, links, 2.5e-3_dp, 0.0_dp, "folded, one element 10 km long")
      net(:, 1) = [1.0e4_dp, 1.0e4_dp, 0.0_dp]
      net(:, side*side) = net(:, 1) + [0.05_dp, 0.0_dp, 0.0_dp]
      net(:, side*side - side) = net(:, 1) + [0.05_dp, 1.0e-3_dp, 0.0_dp]
      call compare(grid, net, links, 2.5e-3_dp, 0.0_dp, "folded, three elements 10 km away")
      do i = 1, n_node
         net(:, i) = net(:, i) + [1.0e4_dp, -2.0e4_dp, 3.0e4_dp]
      end do
      call compare(grid, net, links, 2.5e-3_dp, 0.0_dp, "and all of it 3e4 m from the origin")

      ! the swept boxes of a step: every pair whose boxes over the step touch
      jitter = net + 5.0e-3_dp*(jitter - 0.5_dp)
      call grid%build_swept(net, jitter, links)
      call brute_swept(net, jitter, links, list, n_list)
      write(label, "('(', i0, ' pairs)')") n_list
      call check(n_list > 0 .and. same_pairs(grid%pair(:, 1:grid%n_pairs), list(:, 1:n_list)), &
         & "the swept boxes of a 5 mm step: the brute-force list "//trim(label))
   end subroutine net_cases

   !> the list of `grid` built at (net, links, reach, skin) against the brute force
   subroutine compare(grid, net, links, reach, skin, what)
      type(contact_pairs), intent(inout) :: grid
      real(dp), intent(in) :: net(:, :), reach, skin
      integer, intent(in) :: links(:, :)
      character(len=*), intent(in) :: what
      integer, allocatable :: list(:, :)
      integer :: n_list
      character(len=80) :: label

      call grid%build(net, links, reach, skin)
      call brute_force(net, links, reach + skin, list, n_list)
      write(label, "('(', i0, ' pairs)')") n_list
      call check(same_pairs(grid%pair(:, 1:grid%n_pairs), list(:, 1:n_list)), &
         & what//": the brute-force list "//trim(label))
   end subroutine compare

   !> every pair e < f, sharing no node, whose boxes over the step touch
   subroutine brute_swept(start, finish, links, list, n)
      real(dp), intent(in) :: start(:, :), finish(:, :)
      integer, intent(in) :: links(:, :)
      integer, allocatable, intent(out) :: list(:, :)
      integer, intent(out) :: n
      real(dp) :: low(3, size(links, 2)), high(3, size(links, 2))
      integer :: e, f, m

      m = size(links, 2)
      do e = 1, m
         low(:, e) = min(start(:, links(1, e)), start(:, links(2, e)), finish(:, links(1, e)), finish(:, links(2, e)))
         high(:, e) = max(start(:, links(1, e)), start(:, links(2, e)), finish(:, links(1, e)), finish(:, links(2, e)))
      end do
      allocate(list(2, m*(m - 1)/2))
      n = 0
      do e = 1, m
         do f = e + 1, m
            if (any(links(:, e) == links(1, f)) .or. any(links(:, e) == links(2, f))) cycle
            if (any(low(:, f) > high(:, e)) .or. any(low(:, e) > high(:, f))) cycle
            n = n + 1
            list(:, n) = [e, f]
         end do
      end do
   end subroutine brute_swept

   !> a random walk of n_element + 1 nodes with steps of 0.1 m, folded into a
   !> 0.6 m box: a tangle in which many non-adjacent elements are close
   subroutine random_chain(position, element_node)
      real(dp), allocatable, intent(out) :: position(:, :)
      integer, allocatable, intent(out) :: element_node(:, :)
      real(dp) :: direction(3)
      integer :: i

      allocate(position(3, n_element + 1), element_node(2, n_element))
      position(:, 1) = 0.3_dp
      do i = 2, n_element + 1
         call random_number(direction)
         direction = 2*direction - 1
         position(:, i) = position(:, i - 1) + 0.1_dp*direction/norm2(direction)
         ! reflect into the box [0, 0.6]^3
         position(:, i) = 0.6_dp - abs(0.6_dp - abs(position(:, i)))
         element_node(:, i - 1) = [i - 1, i]
      end do
   end subroutine random_chain

   !> three elements of the chain stretched to 2 m (their far end moved)
   subroutine stretch_a_few(position)
      real(dp), intent(inout) :: position(:, :)

      position(:, 101) = position(:, 100) + [2.0_dp, 0.0_dp, 0.0_dp]
      position(:, 301) = position(:, 300) + [0.0_dp, 2.0_dp, 0.0_dp]
      position(:, 501) = position(:, 500) + [0.0_dp, 0.0_dp, -2.0_dp]
   end subroutine stretch_a_few

   !> every pair e < f, sharing no node, closer than cutoff, in ascending order
   subroutine brute_force(position, element_node, cutoff, list, n)
      real(dp), intent(in) :: position(:, :), cutoff
      integer, intent(in) :: element_node(:, :)
      integer, allocatable, intent(out) :: list(:, :)
      integer, intent(out) :: n
      real(dp) :: s, u, distance
      integer :: e, f, m

      m = size(element_node, 2)
      allocate(list(2, m*(m - 1)/2))
      n = 0
      do e = 1, m
         do f = e + 1, m
            if (any(element_node(:, e) == element_node(1, f)) .or. any(element_node(:, e) == element_node(2, f))) cycle
            call closest_points(position(:, element_node(1, e)), position(:, element_node(2, e)), &
               & position(:, element_node(1, f)), position(:, element_node(2, f)), s, u, distance)
            if (distance < cutoff) then
               n = n + 1
               list(:, n) = [e, f]
            end if
         end do
      end do
   end subroutine brute_force

   logical function same_pairs(a, b)
      integer, intent(in) :: a(:, :), b(:, :)

      same_pairs = size(a, 2) == size(b, 2)
      if (same_pairs) same_pairs = all(a == b)
   end function same_pairs

   function shares(list) result(shared)
      integer, intent(in) :: list(:, :)
      logical :: shared(size(list, 2))
      integer :: k

      do k = 1, size(list, 2)
         shared(k) = any(element_node(:, list(1, k)) == element_node(1, list(2, k))) &
            & .or. any(element_node(:, list(1, k)) == element_node(2, list(2, k)))
      end do
   end function shares

   logical function all_listed(needed, pairs)
      integer, intent(in) :: needed(:, :)
      type(contact_pairs), intent(in) :: pairs
      integer :: k, j

      all_listed = .true.
      do k = 1, size(needed, 2)
         if (.not. any([(all(pairs%pair(:, j) == needed(:, k)), j = 1, pairs%n_pairs)])) then
            all_listed = .false.
            return
         end if
      end do
   end function all_listed
end program test_contact_pairs
