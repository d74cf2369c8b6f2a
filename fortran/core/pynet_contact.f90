!> Self-contact of a net's elements (SPEC §8) as one object the net model
!> calls: the Verlet list of candidate pairs (pynet_contact_pairs), the law
!> of each pair (pynet_contact_law), the sum of the pairs' forces on the
!> nodes, the contact potential, and the entanglement indexes of a state
!> (pairs in contact, their clusters, the nodes in them, and the pairs in
!> contact for longer than the tangle time, from pynet_contact_history).
!>
!> Determinism: each pair's four forces are computed on their own (in any
!> order, by any thread), then every node adds its own pair forces in
!> ascending pair order through a node -> pair-end adjacency rebuilt with
!> the list. No two threads write one node; the sum's order is fixed.
module pynet_contact
   use pynet_kinds, only : dp
   use pynet_threads, only : max_threads
   use pynet_contact_law, only : contact_parameters, pair_contact, barrier_gap, normal_stiffness
   use pynet_contact_pairs, only : contact_pairs
   use pynet_contact_history, only : contact_history
   use pynet_segments, only : closest_points
   implicit none
   private
   public :: contact_model, entanglement_type

   !> smallest pair list whose force pass runs in an OpenMP team
   integer, parameter :: parallel_min_pairs = 4096

   !> the entanglement indexes of one state
   type :: entanglement_type
      !> element pairs sharing no node whose chords are within t_c
      integer :: pairs_in_contact = 0
      !> connected components of the contact graph over elements
      !> (an edge per pair in contact) with at least one edge
      integer :: clusters = 0
      !> nodes of the elements in a cluster, over all nodes [-]
      real(dp) :: node_share = 0.0_dp
      !> pairs in contact without a break for at least the tangle time
      !> (only when the time of the state is given)
      integer :: lasting_pairs = 0
      !> the longest unbroken contact among the pairs in contact [s]
      real(dp) :: longest_contact = 0.0_dp
   end type entanglement_type

   !> contact between the elements of one net
   type :: contact_model
      !> the law of every pair
      type(contact_parameters) :: law
      !> Verlet skin of the pair list [m]
      real(dp) :: skin = 0.0_dp
      !> end nodes of each element, (2, n_element)
      integer, allocatable :: element_node(:, :)
      !> the candidate pairs
      type(contact_pairs) :: pairs
      !> each candidate pair's forces on its four ends [N], (3, 4, capacity)
      real(dp), allocatable :: pair_force(:, :, :)
      !> each candidate pair's damping and friction power [W] and potential [J]
      real(dp), allocatable :: pair_damping(:), pair_friction(:), pair_potential(:)
      !> node -> pair ends (CSR over nodes, ascending pair order): node i's
      !> ends are node_end(node_end_start(i):node_end_start(i + 1) - 1), each
      !> 4 (p - 1) + k for end k of pair p
      integer, allocatable :: node_end_start(:), node_end(:)
      !> the list the adjacency was made for
      integer, private :: adjacency_build = -1
      !> a contact unbroken for this long counts as a lasting tangle [s]
      real(dp) :: tangle_time = 0.1_dp
      !> since when each pair in contact has been (observe)
      type(contact_history) :: history
      !> workspace: the pairs touching at an observation, (2, capacity)
      integer, allocatable, private :: touching(:, :)
   contains
      procedure :: setup
      procedure :: observe
      procedure :: barrier_step
      procedure :: set_active
      procedure :: add_forces
      procedure :: potential
      procedure :: entanglement
   end type contact_model

contains

   !> a contact model for a net's elements with the given law and skin
   subroutine setup(self, element_node, law, skin, tangle_time)
      class(contact_model), intent(inout) :: self
      !> end nodes of each element, (2, n_element)
      integer, intent(in) :: element_node(:, :)
      !> the law (validated by the caller)
      type(contact_parameters), intent(in) :: law
      !> Verlet skin [m], > 0
      real(dp), intent(in) :: skin
      !> an unbroken contact this long is a lasting tangle [s], > 0 (default 0.1 s)
      real(dp), intent(in), optional :: tangle_time

      self%element_node = element_node
      self%law = law
      self%skin = skin
      if (present(tangle_time)) self%tangle_time = tangle_time
      self%pairs = contact_pairs()
      self%adjacency_build = -1
      call self%history%reset()
   end subroutine setup

   !> note which pairs touch at positions x, time t (a state the run keeps:
   !> the end of a step, the start): the memory of the lasting-tangle index.
   !> The pair list is rebuilt first if x has left it; a complete list gives
   !> the right-hand side the same forces to the bit whenever it is built
   !> (pairs apart add exact zeros), so observing changes no result.
   subroutine observe(self, x, t)
      class(contact_model), intent(inout) :: self
      !> node positions [m], (3, n_node)
      real(dp), intent(in) :: x(:, :)
      !> time of the state [s]
      real(dp), intent(in) :: t
      integer :: p, n_touching, nodes(4)
      real(dp) :: s, u, distance

      if (self%pairs%needs_rebuild(x)) &
         & call self%pairs%build(x, self%element_node, self%law%thickness, self%skin)
      if (allocated(self%touching)) then
         if (size(self%touching, 2) < self%pairs%n_pairs) deallocate(self%touching)
      end if
      if (.not. allocated(self%touching)) allocate(self%touching(2, max(size(self%pairs%pair, 2), 1)))
      n_touching = 0
      do p = 1, self%pairs%n_pairs
         nodes = pair_nodes(self, self%pairs, p)
         call closest_points(x(:, nodes(1)), x(:, nodes(2)), x(:, nodes(3)), x(:, nodes(4)), s, u, distance)
         ! the law's own test of contact (pair_contact)
         if (distance < self%law%thickness .and. distance > 0.0_dp) then
            n_touching = n_touching + 1
            self%touching(:, n_touching) = self%pairs%pair(:, p)
         end if
      end do
      call self%history%observe(t, self%touching, n_touching)
   end subroutine observe

   !> the longest next step that keeps the candidate pairs at positions x,
   !> velocities v resolved [s] (huge when no pair limits it): a pair that
   !> approaches (or leaves) changes its distance by at most a quarter in the step (the
   !> filter that IPC's line search takes from collision detection: the
   !> axes cannot meet within a step at the current speed), and a pair
   !> that can come inside the barrier gap has h omega <= 1/2 on its normal
   !> mode (omega^2 = K sum_k w_k^2 / m_k, K the law's stiffness at the
   !> closest distance the step allows, w the four ends' weights). The barrier's stiffness grows as 1/d^3, so no
   !> fixed step (Verlet's) and no error control loose against the
   !> thickness (rtol |x| is 1 mm at 8 m for rtol 1e-4) can follow it;
   !> outside the gap the spring alone acts, which Verlet's stable step
   !> already holds. Only pairs that are close and closing limit the step.
   function barrier_step(self, x, v, inverse_mass) result(h)
      class(contact_model), intent(inout) :: self
      !> node positions [m] and velocities [m/s], (3, n_node)
      real(dp), intent(in) :: x(:, :), v(:, :)
      !> 1 / mass of each node, 0 for held nodes [1/kg]
      real(dp), intent(in) :: inverse_mass(:)
      real(dp) :: h
      real(dp), parameter :: resolution = 0.5_dp, closing = 0.25_dp
      integer :: p, nodes(4)
      real(dp) :: s, u, distance, gap, weight(4), mobility, normal(3), relative(3), rate, nearest

      h = huge(1.0_dp)
      if (self%pairs%needs_rebuild(x)) &
         & call self%pairs%build(x, self%element_node, self%law%thickness, self%skin)
      gap = barrier_gap(self%law)
      do p = 1, self%pairs%n_pairs
         nodes = pair_nodes(self, self%pairs, p)
         call closest_points(x(:, nodes(1)), x(:, nodes(2)), x(:, nodes(3)), x(:, nodes(4)), s, u, distance)
         if (.not. distance > 0.0_dp) cycle
         weight = [1.0_dp - s, s, 1.0_dp - u, u]
         normal = ((x(:, nodes(1)) + s*(x(:, nodes(2)) - x(:, nodes(1)))) &
            & - (x(:, nodes(3)) + u*(x(:, nodes(4)) - x(:, nodes(3)))))/distance
         relative = weight(1)*v(:, nodes(1)) + weight(2)*v(:, nodes(2)) - weight(3)*v(:, nodes(3)) &
            & - weight(4)*v(:, nodes(4))
         rate = dot_product(relative, normal)
         ! the closest the pair can come within the step; the limit is the
         ! same for a pair leaving as for one arriving, so that the steps
         ! out of a contact mirror the steps into it (a variable step keeps
         ! Verlet's energy only when the sequence is reversible)
         nearest = distance
         if (rate /= 0.0_dp) then
            h = min(h, closing*distance/abs(rate))
            nearest = (1.0_dp - closing)*distance
         end if
         if (.not. nearest < gap) cycle
         mobility = sum(weight**2*inverse_mass(nodes))
         if (mobility > 0.0_dp) h = min(h, resolution/sqrt(normal_stiffness(self%law, nearest)*mobility))
      end do
   end function barrier_step

   !> which elements take part; the list is rebuilt at the next use
   subroutine set_active(self, active)
      class(contact_model), intent(inout) :: self
      !> one per element
      logical, intent(in) :: active(:)

      call self%pairs%set_active(active)
   end subroutine set_active

   !> add the contact forces at positions x, velocities v to force, and
   !> return the powers the pairs dissipate; the pair list is rebuilt first
   !> when a node has moved more than half the skin since its build
   subroutine add_forces(self, x, v, force, damping_power, friction_power)
      class(contact_model), intent(inout) :: self
      !> node positions [m] and velocities [m/s], (3, n_node)
      real(dp), intent(in) :: x(:, :), v(:, :)
      !> node forces to add to [N], (3, n_node)
      real(dp), intent(inout) :: force(:, :)
      !> power dissipated by contact damping and by friction [W]
      real(dp), intent(out) :: damping_power, friction_power
      integer :: p, k, i, n_pairs
      logical :: active
      real(dp) :: ends_x(3, 4), ends_v(3, 4)

      if (self%pairs%needs_rebuild(x)) &
         & call self%pairs%build(x, self%element_node, self%law%thickness, self%skin)
      n_pairs = self%pairs%n_pairs
      call ensure_capacity(self, size(self%pairs%pair, 2))
      if (self%adjacency_build /= self%pairs%n_builds) call build_adjacency(self, size(x, 2))
      !$omp parallel do default(shared) private(ends_x, ends_v, active) schedule(static) &
      !$omp& if(n_pairs >= parallel_min_pairs) num_threads(max_threads())
      do p = 1, n_pairs
         ends_x = x(:, pair_nodes(self, self%pairs, p))
         ends_v = v(:, pair_nodes(self, self%pairs, p))
         call pair_contact(self%law, ends_x, ends_v, self%pair_force(:, :, p), self%pair_potential(p), &
            & self%pair_damping(p), self%pair_friction(p), active)
      end do
      !$omp end parallel do
      !$omp parallel do default(shared) private(k) schedule(static) &
      !$omp& if(n_pairs >= parallel_min_pairs) num_threads(max_threads())
      do i = 1, size(x, 2)
         do k = self%node_end_start(i), self%node_end_start(i + 1) - 1
            force(:, i) = force(:, i) + self%pair_force(:, mod(self%node_end(k) - 1, 4) + 1, &
               & (self%node_end(k) - 1)/4 + 1)
         end do
      end do
      !$omp end parallel do
      ! sums in pair order: the same for any thread count
      damping_power = 0.0_dp
      friction_power = 0.0_dp
      do p = 1, n_pairs
         damping_power = damping_power + self%pair_damping(p)
         friction_power = friction_power + self%pair_friction(p)
      end do
   end subroutine add_forces

   !> the elastic energy of the overlaps at positions x [J]
   pure real(dp) function potential(self, x)
      class(contact_model), intent(in) :: self
      !> node positions [m], (3, n_node)
      real(dp), intent(in) :: x(:, :)
      type(contact_pairs) :: pairs
      real(dp) :: ends_x(3, 4), ends_v(3, 4), force(3, 4), energy, damping, friction
      logical :: active
      integer :: p

      call current_pairs(self, x, pairs)
      potential = 0.0_dp
      ends_v = 0.0_dp
      do p = 1, pairs%n_pairs
         ends_x = x(:, pair_nodes(self, pairs, p))
         call pair_contact(self%law, ends_x, ends_v, force, energy, damping, friction, active)
         potential = potential + energy
      end do
   end function potential

   !> pairs in contact at x, the clusters they form and the share of nodes
   !> in them (union-find over elements, in pair order); given the state's
   !> time t, also the pairs in contact without a break for at least the
   !> tangle time and the longest such contact (from the observations)
   pure function entanglement(self, x, t) result(index)
      class(contact_model), intent(in) :: self
      !> node positions [m], (3, n_node)
      real(dp), intent(in) :: x(:, :)
      !> time of the state [s], between the last two observations or at one
      real(dp), intent(in), optional :: t
      type(entanglement_type) :: index
      real(dp) :: lasted
      type(contact_pairs) :: pairs
      real(dp) :: ends_x(3, 4), ends_v(3, 4), force(3, 4), energy, damping, friction
      integer, allocatable :: parent(:)
      logical, allocatable :: linked(:), node_in(:)
      logical :: active
      integer :: p, e, f, m, root_e, root_f

      call current_pairs(self, x, pairs)
      m = size(self%element_node, 2)
      allocate(parent(m), linked(m), node_in(size(x, 2)))
      parent = [(e, e = 1, m)]
      linked = .false.
      ends_v = 0.0_dp
      do p = 1, pairs%n_pairs
         ends_x = x(:, pair_nodes(self, pairs, p))
         call pair_contact(self%law, ends_x, ends_v, force, energy, damping, friction, active)
         if (.not. active) cycle
         index%pairs_in_contact = index%pairs_in_contact + 1
         e = pairs%pair(1, p)
         f = pairs%pair(2, p)
         if (present(t)) then
            lasted = self%history%duration(e, f, t)
            index%longest_contact = max(index%longest_contact, lasted)
            if (lasted >= self%tangle_time) index%lasting_pairs = index%lasting_pairs + 1
         end if
         linked(e) = .true.
         linked(f) = .true.
         call find_root(parent, e, root_e)
         call find_root(parent, f, root_f)
         if (root_e /= root_f) parent(max(root_e, root_f)) = min(root_e, root_f)
      end do
      node_in = .false.
      do e = 1, m
         if (.not. linked(e)) cycle
         call find_root(parent, e, root_e)
         if (root_e == e) index%clusters = index%clusters + 1
         node_in(self%element_node(:, e)) = .true.
      end do
      index%node_share = real(count(node_in), dp)/max(size(x, 2), 1)
   end function entanglement

   !> the representative of e's set, halving the path on the way
   pure subroutine find_root(parent, e, root)
      integer, intent(inout) :: parent(:)
      integer, intent(in) :: e
      integer, intent(out) :: root

      root = e
      do while (parent(root) /= root)
         parent(root) = parent(parent(root))
         root = parent(root)
      end do
   end subroutine find_root

   !> the four nodes of pair p of a list: a0, a1, b0, b1
   pure function pair_nodes(self, pairs, p) result(nodes)
      type(contact_model), intent(in) :: self
      type(contact_pairs), intent(in) :: pairs
      integer, intent(in) :: p
      integer :: nodes(4)

      nodes = [self%element_node(:, pairs%pair(1, p)), self%element_node(:, pairs%pair(2, p))]
   end function pair_nodes

   !> the stored list when it holds for x, else one built for x (an output
   !> time's query must not change what the right-hand side uses)
   pure subroutine current_pairs(self, x, pairs)
      type(contact_model), intent(in) :: self
      real(dp), intent(in) :: x(:, :)
      type(contact_pairs), intent(out) :: pairs

      if (self%pairs%needs_rebuild(x)) then
         if (allocated(self%pairs%active)) pairs%active = self%pairs%active
         call pairs%build(x, self%element_node, self%law%thickness, self%skin)
      else
         pairs = self%pairs
      end if
   end subroutine current_pairs

   !> per-pair workspace for at least `capacity` pairs (grown with the list)
   subroutine ensure_capacity(self, capacity)
      type(contact_model), intent(inout) :: self
      integer, intent(in) :: capacity

      if (allocated(self%pair_force)) then
         if (size(self%pair_force, 3) >= capacity) return
         deallocate(self%pair_force, self%pair_damping, self%pair_friction, self%pair_potential)
      end if
      allocate(self%pair_force(3, 4, capacity), self%pair_damping(capacity), self%pair_friction(capacity), &
         & self%pair_potential(capacity))
   end subroutine ensure_capacity

   !> node -> pair-end adjacency of the current list, ascending pair order
   subroutine build_adjacency(self, n_node)
      type(contact_model), intent(inout) :: self
      integer, intent(in) :: n_node
      integer :: p, k, i, nodes(4)

      if (allocated(self%node_end_start)) then
         if (size(self%node_end_start) /= n_node + 1) deallocate(self%node_end_start)
      end if
      if (.not. allocated(self%node_end_start)) allocate(self%node_end_start(n_node + 1))
      if (allocated(self%node_end)) then
         if (size(self%node_end) < 4*self%pairs%n_pairs) deallocate(self%node_end)
      end if
      if (.not. allocated(self%node_end)) allocate(self%node_end(max(4*size(self%pairs%pair, 2), 1)))
      self%node_end_start = 0
      do p = 1, self%pairs%n_pairs
         nodes = [self%element_node(:, self%pairs%pair(1, p)), self%element_node(:, self%pairs%pair(2, p))]
         do k = 1, 4
            self%node_end_start(nodes(k) + 1) = self%node_end_start(nodes(k) + 1) + 1
         end do
      end do
      self%node_end_start(1) = 1
      do i = 2, n_node + 1
         self%node_end_start(i) = self%node_end_start(i) + self%node_end_start(i - 1)
      end do
      ! fill with a moving cursor kept in node_end_start(i) itself, then shift back
      do p = 1, self%pairs%n_pairs
         nodes = [self%element_node(:, self%pairs%pair(1, p)), self%element_node(:, self%pairs%pair(2, p))]
         do k = 1, 4
            self%node_end(self%node_end_start(nodes(k))) = 4*(p - 1) + k
            self%node_end_start(nodes(k)) = self%node_end_start(nodes(k)) + 1
         end do
      end do
      do i = n_node + 1, 2, -1
         self%node_end_start(i) = self%node_end_start(i - 1)
      end do
      self%node_end_start(1) = 1
      self%adjacency_build = self%pairs%n_builds
   end subroutine build_adjacency
end module pynet_contact
