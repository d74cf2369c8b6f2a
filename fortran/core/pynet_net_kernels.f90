!> The net's right-hand side (paper §3, SPEC §2): the element pass (tension
!> law and cross-flow air force per chunk of a run of elements,
!> pynet_element_runs), the node pass (body forces, bluff drag) and the
!> adding of element-end forces to their nodes along the runs, in one OpenMP
!> team, and the powers of the energy quadratures.
!>
!> Which force terms exist is decided once, when the model is built, and no
!> loop over elements or nodes tests it per element: the scene's kind is
!> tested once per block of 64 nodes (body forces), air once per chunk of at
!> most 64 elements (its gather and law) and once per node (bluff drag, where
!> a node looks up its slot); each test goes the same way for the whole run.
module pynet_net_kernels
   use pynet_kinds, only : dp
   use pynet_threads, only : max_threads, team_share
   use pynet_scene, only : scene_ground, scene_orbit
   use pynet_orbit_field, only : tidal_accelerations, circular_orbit
   use pynet_net_data, only : net_data, block_size, length_of
   use pynet_net_contact, only : add_contact
   use pynet_element_runs, only : element_runs, chunk_size
   implicit none
   private
   public :: net_derivative, hold_air, crossflow_skin_friction, crossflow_normal

   !> smallest net (elements) whose right-hand side runs in an OpenMP team:
   !> below it, starting the team costs more than the second thread gains
   integer, parameter :: parallel_min_elements = 2048
   !> skin-friction coefficient of the cross-flow principle (paper eq. 4) [-]
   real(dp), parameter :: crossflow_skin_friction = 0.022_dp
   !> cross-flow drag coefficient of a cylinder (paper eq. 4) [-]
   real(dp), parameter :: crossflow_normal = 1.1_dp

contains

   !> forces on every node, then accelerations; held nodes get zero.
   !>
   !> Three passes in one OpenMP team, each conflict-free: the element pass
   !> (tension and air together) writes the force on each end of each element,
   !> the node pass each node's body force and bluff drag; then each thread
   !> adds the element-end forces to the nodes it owns, in the run order,
   !> and divides by the mass. Powers are summed per chunk or block of 64
   !> inside the passes and those sums in order after them, so the result is
   !> the same to the bit for every thread count.
   subroutine net_derivative(self, t, n, position, velocity, dposition, acceleration, &
         & damping_power, air_power, frame_power)
      !> the model; inout only for its workspace (end forces, partial sums)
      class(net_data), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> number of nodes
      integer, intent(in) :: n
      !> node positions [m] and velocities [m/s]
      real(dp), intent(in) :: position(n, 3), velocity(n, 3)
      !> their rates: velocities [m/s] and accelerations [m/s^2]
      real(dp), intent(out) :: dposition(n, 3), acceleration(n, 3)
      !> power dissipated by damping, of air on the system, of the frame's field [W]
      real(dp), intent(out) :: damping_power, air_power, frame_power
      real(dp) :: reference(3), velocity_ref(3)
      integer :: b, k
      logical :: held, refresh

      ! multirate air: evaluated on every air_interval-th call, held between
      held = self%has_air .and. self%air_interval > 1
      refresh = .false.
      if (held) then
         refresh = mod(self%air_calls, self%air_interval) == 0
         self%air_calls = self%air_calls + 1
      end if
      reference = 0.0_dp
      velocity_ref = 0.0_dp
      if (self%scene == scene_orbit) call circular_orbit(self%orbit_radius, self%mean_motion, t, reference, &
         & velocity_ref)
      ! a small net runs the passes without entering OpenMP at all: even an
      ! inactive (if-false) region costs a team set-up and futex calls, which
      ! on a 50-element tether was a fifth of the step
      if (self%n_element >= parallel_min_elements) then
         !$omp parallel default(shared) num_threads(max_threads())
         call both_passes(self, n, position, velocity, reference, velocity_ref, held, refresh, dposition, &
            & acceleration)
         !$omp end parallel
      else
         call both_passes(self, n, position, velocity, reference, velocity_ref, held, refresh, dposition, &
            & acceleration)
      end if

      damping_power = 0.0_dp
      air_power = 0.0_dp
      frame_power = 0.0_dp
      if (self%has_contact) call add_contact(self, n, position, velocity, acceleration, damping_power)
      if (.not. self%quadratures) return
      do b = 1, size(self%block_damping_power)
         damping_power = damping_power + self%block_damping_power(b)
      end do
      if (held) then
         ! the power of the force applied: the held one, at these velocities
         do b = 1, size(self%block_held_air_power)
            air_power = air_power + self%block_held_air_power(b)
         end do
      else if (self%has_air) then
         do b = 1, size(self%block_air_power)
            air_power = air_power + self%block_air_power(b)
         end do
         do k = 1, size(self%drag_power)
            air_power = air_power + self%drag_power(k)
         end do
      end if
      if (self%scene == scene_orbit) then
         do b = 1, size(self%block_frame_power)
            frame_power = frame_power + self%block_frame_power(b)
         end do
      end if
   end subroutine net_derivative

   !> evaluate the air forces on every interval-th call of the right-hand
   !> side and hold them in between (Verlet's multirate air; 1 = every call).
   !> The caller checks the interval (>= 1, > 1 only for a fixed-step method).
   subroutine hold_air(self, interval)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: interval

      self%air_interval = max(1, interval)
      self%air_calls = 0
      if (allocated(self%held_air)) deallocate(self%held_air, self%block_held_air_power)
      if (self%has_air .and. self%air_interval > 1) then
         allocate(self%held_air(self%n_node, 3), &
            & self%block_held_air_power((self%n_node + block_size - 1)/block_size))
         self%held_air = 0.0_dp
         self%block_held_air_power = 0.0_dp
      end if
   end subroutine hold_air

   !> the passes; inside a parallel region or not (orphaned worksharing:
   !> outside one, a single thread does everything). The body pass first (its
   !> loop's barrier: every node's own force is in before any element adds
   !> to it); then each thread takes the chunks that touch its own nodes (its
   !> team_share), in the run order, evaluates them and adds their end forces
   !> to its nodes at once, from buffers still in L1; then it divides its
   !> nodes' forces by their masses. A chunk that straddles two threads'
   !> nodes is evaluated by both (the same numbers); every node's sum has one
   !> order (the run order), so the result is the same for any thread count,
   !> and no thread waits for another's elements.
   !> With held air the element pass is the vacuum one and the node pass adds
   !> the held air forces; on a refresh they are evaluated first (air_pass).
   subroutine both_passes(self, n, position, velocity, reference, velocity_ref, held, refresh, dposition, &
         & acceleration)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(n, 3), velocity(n, 3), reference(3), velocity_ref(3)
      !> the air forces are held; they are evaluated anew in this call
      logical, intent(in) :: held, refresh
      real(dp), intent(out) :: dposition(n, 3), acceleration(n, 3)
      logical :: with_air

      with_air = self%has_air .and. .not. held
      if (refresh) call air_pass(self, n, position, velocity)
      call body_forces(self, n, position, velocity, reference, velocity_ref, held, dposition)
      call element_forces(self, n, position, velocity, with_air)
      call divide_by_mass(self, n, acceleration)
   end subroutine both_passes

   !> the held air force of every node, evaluated anew: onto each node's
   !> bluff drag, per chunk the cross-flow force of each element (the laws
   !> of air_block) split by its ends' shares, added to the nodes in the run
   !> order as the tension is: each thread the chunks touching its own nodes
   !> (as element_forces). Called inside a parallel region (it ends with a
   !> barrier: the body pass reads every node's held force) or alone.
   subroutine air_pass(self, n, position, velocity)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(n, 3), velocity(n, 3)
      real(dp), dimension(chunk_size) :: dx, dy, dz, du, dv, dw, mx, my, mz, fx, fy, fz, inverse_length, zero
      real(dp), dimension(chunk_size) :: first_x, first_y, first_z, second_x, second_y, second_z
      real(dp) :: length, unused_power
      integer :: c, s0, last, count, k, i, j, own_first, own_last

      zero = 0.0_dp
      call team_share(n, own_first, own_last)
      ! each node's own part first: its bluff drag (0 without one)
      do i = own_first, own_last
         self%held_air(i, :) = bluff_drag(self, i, velocity(i, :))
      end do
      associate (runs => self%runs)
         do c = 1, runs%n_chunk
            s0 = runs%chunk_start(c)
            last = runs%chunk_start(c + 1) - 1
            count = last - s0 + 1
            i = runs%chunk_node(1, c)
            j = runs%chunk_node(2, c)
            if (.not. touches(i, j, count, own_first, own_last)) cycle
            call gather_chunk(n, position, velocity, i, j, count, dx, dy, dz, du, dv, dw)
            call mean_velocity(n, velocity, i, j, count, mx, my, mz)
            do k = 1, count
               length = sqrt(dx(k)**2 + dy(k)**2 + dz(k)**2)
               inverse_length(k) = inverse_or_zero(length)
            end do
            ! its power is the node pass's, of the held force at each call's velocities
            call air_block(runs, self%wind, .false., s0, count, dx, dy, dz, du, dv, dw, mx, my, mz, &
               & inverse_length, fx, fy, fz, unused_power)
            call end_forces(count, zero, zero, zero, runs%air_share(:, s0:last), fx, fy, fz, &
               & first_x, first_y, first_z, second_x, second_y, second_z)
            call add_chunk(n, self%held_air, runs%chunk_node(1, c), count, own_first, own_last, 1.0_dp, &
               & first_x, first_y, first_z, second_x, second_y, second_z)
         end do
      end associate
      !$omp barrier
   end subroutine air_pass

   !> a chunk's nodes (i .. i + count - 1 and j .. j + count - 1) meet
   !> first .. last
   pure logical function touches(i, j, count, first, last)
      integer, intent(in) :: i, j, count, first, last

      touches = (i <= last .and. i + count - 1 >= first) .or. (j <= last .and. j + count - 1 >= first)
   end function touches

   !> the bluff-body drag 1/2 rho Cd A |w - v| (w - v) of node i at velocity
   !> v, for a point mass that has one (none at a stowed node) [N]
   pure function bluff_drag(self, i, velocity) result(drag)
      class(net_data), intent(in) :: self
      integer, intent(in) :: i
      real(dp), intent(in) :: velocity(3)
      real(dp) :: drag(3), relative(3)
      integer :: slot

      drag = 0.0_dp
      slot = self%drag_slot(i)
      if (slot == 0) return
      relative = self%wind - velocity
      drag = (self%drag_factor(slot)*self%support(i))*length_of(relative)*relative
   end function bluff_drag

   !> the node pass: per block of nodes, the body forces (gravity on every
   !> node's whole mass, the sum of half element weights, eq. 1) and the bluff
   !> drag of the nodes that have one, into node_force. In orbit also the
   !> power of the tidal field's time dependence: at fixed rho,
   !> dU/dt = m (-(g(r) - g(R)).V - mu (V.rho)/R^3) (first orders cancel).
   !> Called inside a parallel region (orphaned loop, with its barrier).
   subroutine body_forces(self, n, position, velocity, reference, velocity_ref, held, dposition)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(n, 3), velocity(n, 3)
      !> the orbit's reference point and its velocity [m, m/s]
      real(dp), intent(in) :: reference(3), velocity_ref(3)
      !> add the held air forces (and their power), not the bluff drag
      logical, intent(in) :: held
      real(dp), intent(out) :: dposition(n, 3)
      real(dp) :: tidal(3, block_size), block_position(3, block_size), drag(3), r3, s, weight
      integer :: b, first, last, count, i, k, slot

      r3 = self%orbit_radius**3
      associate (force => self%node_force)
         !$omp do schedule(static)
         do b = 1, (n + block_size - 1)/block_size
            first = (b - 1)*block_size + 1
            last = min(first + block_size - 1, n)
            count = last - first + 1
            select case (self%scene)
            case (scene_ground)
               do i = first, last
                  weight = self%node_mass(i)*self%support(i)
                  force(i, 1) = weight*self%gravity(1)
                  force(i, 2) = weight*self%gravity(2)
                  force(i, 3) = weight*self%gravity(3)
               end do
            case (scene_orbit)
               ! the field's law takes (3, count) positions
               block_position(:, 1:count) = transpose(position(first:last, :))
               call tidal_accelerations(self%mu, reference, count, block_position, tidal)
               do k = 1, count
                  i = first + k - 1
                  weight = self%node_mass(i)*self%support(i)
                  force(i, 1) = weight*tidal(1, k)
                  force(i, 2) = weight*tidal(2, k)
                  force(i, 3) = weight*tidal(3, k)
               end do
               if (self%quadratures) then
                  s = 0.0_dp
                  do k = 1, count
                     i = first + k - 1
                     s = s - self%node_mass(i)*(dot_product(tidal(:, k), velocity_ref) &
                        & + self%mu*dot_product(velocity_ref, position(i, :))/r3)
                  end do
                  self%block_frame_power(b) = s
               end if
            case default
               force(first:last, :) = 0.0_dp
            end select
            if (self%first_half_rates) dposition(first:last, :) = velocity(first:last, :)
            if (held) then
               s = 0.0_dp
               do i = first, last
                  force(i, 1) = force(i, 1) + self%held_air(i, 1)
                  force(i, 2) = force(i, 2) + self%held_air(i, 2)
                  force(i, 3) = force(i, 3) + self%held_air(i, 3)
               end do
               if (self%quadratures) then
                  do i = first, last
                     s = s + (self%held_air(i, 1)*velocity(i, 1) + self%held_air(i, 2)*velocity(i, 2) &
                        & + self%held_air(i, 3)*velocity(i, 3))
                  end do
               end if
               self%block_held_air_power(b) = s
            else if (self%has_air) then
               do i = first, last
                  slot = self%drag_slot(i)
                  if (slot > 0) then
                     drag = bluff_drag(self, i, velocity(i, :))
                     self%drag_power(slot) = dot_product(drag, velocity(i, :))
                     force(i, :) = force(i, :) + drag
                  end if
               end do
            end if
         end do
         !$omp end do
      end associate
   end subroutine body_forces

   !> one chunk's end forces added to the nodes own_first..own_last of force:
   !> its elements join nodes ends(1) + k and ends(2) + k (k from 0), so the
   !> adds are contiguous loops, clipped to the owned nodes. The second end
   !> gets second_sign times second_* (-1 and the tension itself without air:
   !> -1 x is exact, so a + (-1) b is a - b to the bit).
   !> When the two ends' node ranges overlap (a row of the net: ends(2) -
   !> ends(1) = 1), one pass over the nodes makes both adds: two passes made
   !> the second read back, one element off, what the first had just stored,
   !> and such loads wait for the stores to reach the cache (store-to-load
   !> forwarding fails on a misaligned overlap). Each node's two adds keep
   !> their order (first end, then second), so the sums are the same to the bit.
   pure subroutine add_chunk(n, force, ends, count, own_first, own_last, second_sign, &
         & first_x, first_y, first_z, second_x, second_y, second_z)
      integer, intent(in) :: n
      !> the force on each node [N], (n, 3)
      real(dp), intent(inout) :: force(n, 3)
      integer, intent(in) :: ends(2), count, own_first, own_last
      real(dp), intent(in) :: second_sign
      real(dp), intent(in), dimension(count) :: first_x, first_y, first_z, second_x, second_y, second_z
      integer :: i0, d, lo, hi, k

      i0 = ends(1)
      d = ends(2) - ends(1)
      if (d < count) then
         lo = max(0, own_first - i0)
         hi = min(count + d - 1, own_last - i0)
         do k = lo, min(hi, d - 1)
            force(i0 + k, 1) = force(i0 + k, 1) + first_x(k + 1)
            force(i0 + k, 2) = force(i0 + k, 2) + first_y(k + 1)
            force(i0 + k, 3) = force(i0 + k, 3) + first_z(k + 1)
         end do
         do k = max(lo, d), min(hi, count - 1)
            force(i0 + k, 1) = (force(i0 + k, 1) + first_x(k + 1)) + second_sign*second_x(k - d + 1)
            force(i0 + k, 2) = (force(i0 + k, 2) + first_y(k + 1)) + second_sign*second_y(k - d + 1)
            force(i0 + k, 3) = (force(i0 + k, 3) + first_z(k + 1)) + second_sign*second_z(k - d + 1)
         end do
         do k = max(lo, count), hi
            force(i0 + k, 1) = force(i0 + k, 1) + second_sign*second_x(k - d + 1)
            force(i0 + k, 2) = force(i0 + k, 2) + second_sign*second_y(k - d + 1)
            force(i0 + k, 3) = force(i0 + k, 3) + second_sign*second_z(k - d + 1)
         end do
         return
      end if
      lo = max(0, own_first - i0)
      hi = min(count - 1, own_last - i0)
      do k = lo, hi
         force(i0 + k, 1) = force(i0 + k, 1) + first_x(k + 1)
         force(i0 + k, 2) = force(i0 + k, 2) + first_y(k + 1)
         force(i0 + k, 3) = force(i0 + k, 3) + first_z(k + 1)
      end do
      i0 = ends(2)
      lo = max(0, own_first - i0)
      hi = min(count - 1, own_last - i0)
      do k = lo, hi
         force(i0 + k, 1) = force(i0 + k, 1) + second_sign*second_x(k + 1)
         force(i0 + k, 2) = force(i0 + k, 2) + second_sign*second_y(k + 1)
         force(i0 + k, 3) = force(i0 + k, 3) + second_sign*second_z(k + 1)
      end do
   end subroutine add_chunk

   !> accelerations of the calling thread's own nodes (its team_share): force / mass, 0 if held
   subroutine divide_by_mass(self, n, acceleration)
      !> the model
      class(net_data), intent(in) :: self
      integer, intent(in) :: n
      real(dp), intent(out) :: acceleration(n, 3)
      integer :: own_first, own_last, i

      call team_share(n, own_first, own_last)
      do i = own_first, own_last
         acceleration(i, 1) = self%node_force(i, 1)*self%inverse_mass_free(i)
         acceleration(i, 2) = self%node_force(i, 2)*self%inverse_mass_free(i)
         acceleration(i, 3) = self%node_force(i, 3)*self%inverse_mass_free(i)
      end do
   end subroutine divide_by_mass

   !> the element pass: per chunk of a run that touches the calling
   !> thread's own nodes, gather the ends' relative positions and velocities
   !> (consecutive nodes: two unit-stride streams a component) into short
   !> buffers, evaluate the tension law (and, with air, the cross-flow force)
   !> on the whole chunk in loops the compiler vectorises, and add the force
   !> on each end to the thread's own nodes at once (add_chunk). The chunk's
   !> powers are stored by the thread that owns its first node only.
   !> One gather serves both laws: the air force needs the same axis and the
   !> mean velocity, and its power needs the end velocities, which the
   !> buffers give back as mean -/+ half the difference (no second load).
   !> Called inside a parallel region (no worksharing: each thread its own
   !> nodes) or alone.
   subroutine element_forces(self, n, position, velocity, with_air)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(n, 3), velocity(n, 3)
      !> the cross-flow force too (not when held: the node pass adds it)
      logical, intent(in) :: with_air
      real(dp), dimension(chunk_size) :: dx, dy, dz, du, dv, dw, mx, my, mz, tx, ty, tz, fx, fy, fz, inverse_length
      real(dp), dimension(chunk_size) :: first_x, first_y, first_z, second_x, second_y, second_z
      real(dp) :: damping_power, air_power
      integer :: c, s0, last, count, k, i, j, own_first, own_last
      logical :: owner

      call team_share(n, own_first, own_last)
      associate (runs => self%runs)
         do c = 1, runs%n_chunk
            s0 = runs%chunk_start(c)
            last = runs%chunk_start(c + 1) - 1
            count = last - s0 + 1
            i = runs%chunk_node(1, c)
            j = runs%chunk_node(2, c)
            if (.not. touches(i, j, count, own_first, own_last)) cycle
            owner = i >= own_first .and. i <= own_last
            ! the hot loop written out here, not a call to gather_chunk: gfortran
            ! then left it as a call, 12 % of a Verlet step more on the ground
            do k = 1, count
               dx(k) = position(j + k - 1, 1) - position(i + k - 1, 1)
               dy(k) = position(j + k - 1, 2) - position(i + k - 1, 2)
               dz(k) = position(j + k - 1, 3) - position(i + k - 1, 3)
               du(k) = velocity(j + k - 1, 1) - velocity(i + k - 1, 1)
               dv(k) = velocity(j + k - 1, 2) - velocity(i + k - 1, 2)
               dw(k) = velocity(j + k - 1, 3) - velocity(i + k - 1, 3)
            end do
            if (with_air) call mean_velocity(n, velocity, i, j, count, mx, my, mz)
            call tension_block(runs, self%quadratures, s0, count, dx, dy, dz, du, dv, dw, tx, ty, tz, &
               & inverse_length, damping_power)
            if (owner) self%block_damping_power(c) = damping_power
            if (with_air) then
               call air_block(runs, self%wind, self%quadratures, s0, count, dx, dy, dz, du, dv, dw, mx, my, mz, &
                  & inverse_length, fx, fy, fz, air_power)
               if (owner) self%block_air_power(c) = air_power
               call end_forces(count, tx, ty, tz, runs%air_share(:, s0:last), fx, fy, fz, &
                  & first_x, first_y, first_z, second_x, second_y, second_z)
               call add_chunk(n, self%node_force, runs%chunk_node(1, c), count, own_first, own_last, 1.0_dp, &
                  & first_x, first_y, first_z, second_x, second_y, second_z)
            else
               ! the tension itself is the first end's force (no copy: it was a
               ! memmove, 2 % of a vacuum Verlet step)
               call add_chunk(n, self%node_force, runs%chunk_node(1, c), count, own_first, own_last, -1.0_dp, &
                  & tx, ty, tz, tx, ty, tz)
            end if
         end do
      end associate
   end subroutine element_forces

   !> 1 / length of an element, 0 for a zero length (no axis: no axial
   !> force, fully cross-flow air) [1/m]
   elemental real(dp) function inverse_or_zero(length)
      real(dp), intent(in) :: length

      inverse_or_zero = merge(1.0_dp/max(length, tiny(1.0_dp)), 0.0_dp, length > tiny(1.0_dp))
   end function inverse_or_zero

   !> a chunk's second ends minus its first ends (nodes j + k and i + k, k
   !> from 0): relative positions [m] and velocities [m/s]
   pure subroutine gather_chunk(n, position, velocity, i, j, count, dx, dy, dz, du, dv, dw)
      integer, intent(in) :: n, i, j, count
      real(dp), intent(in) :: position(n, 3), velocity(n, 3)
      real(dp), intent(out), dimension(count) :: dx, dy, dz, du, dv, dw
      integer :: k

      do k = 1, count
         dx(k) = position(j + k - 1, 1) - position(i + k - 1, 1)
         dy(k) = position(j + k - 1, 2) - position(i + k - 1, 2)
         dz(k) = position(j + k - 1, 3) - position(i + k - 1, 3)
         du(k) = velocity(j + k - 1, 1) - velocity(i + k - 1, 1)
         dv(k) = velocity(j + k - 1, 2) - velocity(i + k - 1, 2)
         dw(k) = velocity(j + k - 1, 3) - velocity(i + k - 1, 3)
      end do
   end subroutine gather_chunk

   !> the mean velocity of each element of a chunk's two ends [m/s]
   pure subroutine mean_velocity(n, velocity, i, j, count, mx, my, mz)
      integer, intent(in) :: n, i, j, count
      real(dp), intent(in) :: velocity(n, 3)
      real(dp), intent(out), dimension(count) :: mx, my, mz
      integer :: k

      do k = 1, count
         mx(k) = 0.5_dp*(velocity(i + k - 1, 1) + velocity(j + k - 1, 1))
         my(k) = 0.5_dp*(velocity(i + k - 1, 2) + velocity(j + k - 1, 2))
         mz(k) = 0.5_dp*(velocity(i + k - 1, 3) + velocity(j + k - 1, 3))
      end do
   end subroutine mean_velocity

   !> the forces on both ends of a chunk's elements with air: the tension
   !> plus the end's share of the air force f on the first end, the share
   !> minus the tension on the second [N]
   pure subroutine end_forces(count, tx, ty, tz, share, fx, fy, fz, first_x, first_y, first_z, &
         & second_x, second_y, second_z)
      integer, intent(in) :: count
      real(dp), intent(in) :: tx(count), ty(count), tz(count), share(2, count), fx(count), fy(count), fz(count)
      real(dp), intent(out), dimension(count) :: first_x, first_y, first_z, second_x, second_y, second_z
      integer :: k

      do k = 1, count
         first_x(k) = tx(k) + share(1, k)*fx(k)
         first_y(k) = ty(k) + share(1, k)*fy(k)
         first_z(k) = tz(k) + share(1, k)*fz(k)
         second_x(k) = share(2, k)*fx(k) - tx(k)
         second_y(k) = share(2, k)*fy(k) - ty(k)
         second_z(k) = share(2, k)*fz(k) - tz(k)
      end do
   end subroutine end_forces

   !> the tension law (eq. 2) on one block of slots: the tension force on each
   !> element's first end (the second gets its opposite) [N] and the block's
   !> power dissipated by damping [W]
   subroutine tension_block(runs, quadratures, first, count, dx, dy, dz, du, dv, dw, tx, ty, tz, &
         & inverse_length, damping_power)
      !> the elements' constants in run order
      type(element_runs), intent(in) :: runs
      !> the power is wanted
      logical, intent(in) :: quadratures
      !> first slot of the block and the block's size
      integer, intent(in) :: first, count
      !> second end minus first: position [m] and velocity [m/s]
      real(dp), intent(in) :: dx(count), dy(count), dz(count), du(count), dv(count), dw(count)
      real(dp), intent(out) :: tx(count), ty(count), tz(count)
      !> 1 / length of each element, 0 for a zero length (no axis) [1/m]
      real(dp), intent(out) :: inverse_length(count)
      !> 0 when the quadratures are off
      real(dp), intent(out) :: damping_power
      real(dp), dimension(chunk_size) :: tension, elastic, rate, power
      real(dp) :: length, strain, scale
      integer :: e, k

      do k = 1, count
         e = first + k - 1
         length = sqrt(dx(k)**2 + dy(k)**2 + dz(k)**2)
         inverse_length(k) = inverse_or_zero(length)
         rate(k) = (du(k)*dx(k) + dv(k)*dy(k) + dw(k)*dz(k))*inverse_length(k)
         strain = (length - runs%rest_length(e))*runs%inverse_rest_length(e)
         elastic(k) = elastic_tension(runs%area(e), strain, runs%stress_coefficients(e, 1), &
            & runs%stress_coefficients(e, 2), runs%stress_coefficients(e, 3), runs%stress_coefficients(e, 4))
         ! a tether never pushes: clamp also when damping would make T negative
         tension(k) = elastic(k) + runs%damping_coefficient(e)*rate(k)
         tension(k) = merge(tension(k), 0.0_dp, tension(k) > 0.0_dp .and. strain > 0.0_dp)
         elastic(k) = merge(elastic(k), 0.0_dp, strain > 0.0_dp)
         scale = tension(k)*inverse_length(k)
         tx(k) = scale*dx(k)
         ty(k) = scale*dy(k)
         tz(k) = scale*dz(k)
      end do
      if (quadratures) then
         ! power of the force actually applied minus its elastic part (SPEC §2)
         do k = 1, count
            power(k) = (tension(k) - elastic(k))*rate(k)
         end do
         damping_power = sum(power(1:count))
      else
         damping_power = 0.0_dp
      end if
   end subroutine tension_block

   !> the cross-flow air force (eqs. 4-5) of each element of one block [N], in
   !> the form F = 1/2 rho d l0 (0.022 |v_r| v_r + 1.1 |v_n| v_n), v_r = wind
   !> minus the element's mean velocity and v_n its part normal to the element;
   !> it equals CD along v_r plus CL across it with a in [0, 90 deg]. Each end
   !> receives its air_share of it (the element pass applies the shares). A
   !> zero-length element has no axis: it is taken as fully cross-flow
   !> (a = 90 deg). Also the block's power of the applied shares [W].
   subroutine air_block(runs, wind, quadratures, first, count, dx, dy, dz, du, dv, dw, mx, my, mz, &
         & inverse_length, fx, fy, fz, air_power)
      !> the elements' constants in run order
      type(element_runs), intent(in) :: runs
      !> the wind [m/s]
      real(dp), intent(in) :: wind(3)
      !> the power is wanted
      logical, intent(in) :: quadratures
      !> first slot of the block and the block's size
      integer, intent(in) :: first, count
      !> second end minus first: position [m] and velocity [m/s]
      real(dp), intent(in) :: dx(count), dy(count), dz(count), du(count), dv(count), dw(count)
      !> mean velocity of the two ends [m/s]
      real(dp), intent(in) :: mx(count), my(count), mz(count)
      !> 1 / length of each element, 0 for a zero length (tension_block's) [1/m]
      real(dp), intent(in) :: inverse_length(count)
      real(dp), intent(out) :: fx(count), fy(count), fz(count)
      !> 0 when the quadratures are off
      real(dp), intent(out) :: air_power
      real(dp), dimension(chunk_size) :: power
      real(dp) :: rx, ry, rz, nx, ny, nz, along, speed, normal_speed, q
      integer :: e, k

      do k = 1, count
         e = first + k - 1
         rx = wind(1) - mx(k)
         ry = wind(2) - my(k)
         rz = wind(3) - mz(k)
         ! the tension law's 1/length, no second division; zero length: no
         ! axis, so no axial part (fully cross-flow)
         along = (rx*dx(k) + ry*dy(k) + rz*dz(k))*inverse_length(k)**2
         nx = rx - along*dx(k)
         ny = ry - along*dy(k)
         nz = rz - along*dz(k)
         speed = sqrt(rx**2 + ry**2 + rz**2)
         normal_speed = sqrt(nx**2 + ny**2 + nz**2)
         q = runs%air_factor(e)
         fx(k) = q*(crossflow_skin_friction*speed*rx + crossflow_normal*normal_speed*nx)
         fy(k) = q*(crossflow_skin_friction*speed*ry + crossflow_normal*normal_speed*ny)
         fz(k) = q*(crossflow_skin_friction*speed*rz + crossflow_normal*normal_speed*nz)
      end do
      if (quadratures) then
         ! power of the shares applied: end velocities v_i = m - dv/2, v_j = m + dv/2
         do k = 1, count
            e = first + k - 1
            power(k) = runs%air_share(1, e)*(fx(k)*(mx(k) - 0.5_dp*du(k)) + fy(k)*(my(k) - 0.5_dp*dv(k)) &
               & + fz(k)*(mz(k) - 0.5_dp*dw(k))) &
               & + runs%air_share(2, e)*(fx(k)*(mx(k) + 0.5_dp*du(k)) + fy(k)*(my(k) + 0.5_dp*dv(k)) &
               & + fz(k)*(mz(k) + 0.5_dp*dw(k)))
         end do
         air_power = sum(power(1:count))
      else
         air_power = 0.0_dp
      end if
   end subroutine air_block


   ! the tether law again, as private procedures of this module: the element
   ! pass inlines and vectorises them only from its own compilation unit
   include 'pynet_tether_law.inc'
end module pynet_net_kernels
