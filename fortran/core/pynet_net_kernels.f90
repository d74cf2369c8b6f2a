!> The net's right-hand side (paper §3, SPEC §2): the element pass (tension
!> law and cross-flow air force per block of elements) and the node pass
!> (body forces, the gather of element-end forces through the CSR adjacency,
!> bluff drag), in one OpenMP team, and the powers of the energy quadratures.
!>
!> Which force terms exist is decided once, when the model is built, and no
!> loop over elements or nodes tests it per element: the scene's kind is
!> tested once per block of 64 nodes (body forces), air once per block of 64
!> elements (its gather and law) and once per node (bluff drag, where a node
!> looks up its slot); each test goes the same way for the whole run.
module pynet_net_kernels
   use pynet_kinds, only : dp
   use pynet_threads, only : max_threads
   use pynet_scene, only : scene_ground, scene_orbit
   use pynet_orbit_field, only : tidal_accelerations, circular_orbit
   use pynet_net_data, only : net_data, block_size, length_of
   use pynet_net_contact, only : add_contact
   implicit none
   private
   public :: net_derivative, crossflow_skin_friction, crossflow_normal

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
   !> Two passes in one OpenMP team, each conflict-free: the element pass
   !> (tension and air together) writes the force on each end of each element,
   !> then the node pass gathers each node's body force, its element ends'
   !> forces (in the CSR's fixed order) and its bluff drag. Powers are summed
   !> per block of 64 inside the passes and the block sums in order after
   !> them, so the result is the same to the bit for every thread count.
   subroutine net_derivative(self, t, n, position, velocity, dposition, acceleration, &
         & damping_power, air_power, frame_power)
      !> the model; inout only for its workspace (end forces, partial sums)
      class(net_data), intent(inout) :: self
      !> time [s]
      real(dp), intent(in) :: t
      !> number of nodes
      integer, intent(in) :: n
      !> node positions [m] and velocities [m/s]
      real(dp), intent(in) :: position(3, n), velocity(3, n)
      !> their rates: velocities [m/s] and accelerations [m/s^2]
      real(dp), intent(out) :: dposition(3, n), acceleration(3, n)
      !> power dissipated by damping, of air on the system, of the frame's field [W]
      real(dp), intent(out) :: damping_power, air_power, frame_power
      real(dp) :: reference(3), velocity_ref(3)
      integer :: b, k

      reference = 0.0_dp
      velocity_ref = 0.0_dp
      if (self%scene == scene_orbit) call circular_orbit(self%orbit_radius, self%mean_motion, t, reference, &
         & velocity_ref)
      ! a small net runs the passes without entering OpenMP at all: even an
      ! inactive (if-false) region costs a team set-up and futex calls, which
      ! on a 50-element tether was a fifth of the step
      if (self%n_element >= parallel_min_elements) then
         !$omp parallel default(shared) num_threads(max_threads())
         call both_passes(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
         !$omp end parallel
      else
         call both_passes(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
      end if

      damping_power = 0.0_dp
      air_power = 0.0_dp
      frame_power = 0.0_dp
      if (self%has_contact) call add_contact(self, n, position, velocity, acceleration, damping_power)
      if (.not. self%quadratures) return
      do b = 1, size(self%block_damping_power)
         damping_power = damping_power + self%block_damping_power(b)
      end do
      if (self%has_air) then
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

   !> the element pass, then the node pass; inside a parallel region or not
   !> (orphaned worksharing: outside one, a single thread does all blocks)
   subroutine both_passes(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n), reference(3), velocity_ref(3)
      real(dp), intent(out) :: dposition(3, n), acceleration(3, n)

      call element_forces(self, n, position, velocity)
      ! every element force is stored before any node gathers it
      !$omp barrier
      call gather_forces(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
   end subroutine both_passes

   !> the node pass: per block of nodes, the body forces (gravity on every
   !> node's whole mass, the sum of half element weights, eq. 1); then each
   !> node adds its element ends' tension and air forces and its bluff drag, and
   !> divides by its mass. In orbit also the power of the tidal field's time
   !> dependence: at fixed rho, dU/dt = m (-(g(r) - g(R)).V - mu (V.rho)/R^3)
   !> (first orders cancel). Called inside a parallel region (orphaned loop).
   subroutine gather_forces(self, n, position, velocity, reference, velocity_ref, dposition, acceleration)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n)
      !> the orbit's reference point and its velocity [m, m/s]
      real(dp), intent(in) :: reference(3), velocity_ref(3)
      real(dp), intent(out) :: dposition(3, n), acceleration(3, n)
      real(dp) :: body(3, block_size), tidal(3, block_size), f(3), relative(3), r3, s
      integer :: b, first, last, count, i, k, p, slot

      r3 = self%orbit_radius**3
      !$omp do schedule(static)
      do b = 1, (n + block_size - 1)/block_size
         first = (b - 1)*block_size + 1
         last = min(first + block_size - 1, n)
         count = last - first + 1
         select case (self%scene)
         case (scene_ground)
            do k = 1, count
               i = first + k - 1
               body(:, k) = (self%node_mass(i)*self%support(i))*self%gravity
            end do
         case (scene_orbit)
            call tidal_accelerations(self%mu, reference, count, position(:, first:last), tidal)
            do k = 1, count
               i = first + k - 1
               body(:, k) = (self%node_mass(i)*self%support(i))*tidal(:, k)
            end do
            if (self%quadratures) then
               s = 0.0_dp
               do k = 1, count
                  i = first + k - 1
                  s = s - self%node_mass(i)*(dot_product(tidal(:, k), velocity_ref) &
                     & + self%mu*dot_product(velocity_ref, position(:, i))/r3)
               end do
               self%block_frame_power(b) = s
            end if
         case default
            body(:, 1:count) = 0.0_dp
         end select
         do k = 1, count
            i = first + k - 1
            dposition(:, i) = velocity(:, i)
            f = body(:, k)
            do p = self%node_end_start(i), self%node_end_start(i + 1) - 1
               f = f + self%end_force(:, self%node_end(p))
            end do
            if (self%has_air) then
               slot = self%drag_slot(i)
               if (slot > 0) then
                  ! bluff-body drag 1/2 rho Cd A |w - v| (w - v) on a point mass that has one
                  relative = self%wind - velocity(:, i)
                  relative = (self%drag_factor(slot)*self%support(i))*length_of(relative)*relative
                  self%drag_power(slot) = dot_product(relative, velocity(:, i))
                  f = f + relative
               end if
            end if
            acceleration(:, i) = f*self%inverse_mass_free(i)
         end do
      end do
      !$omp end do nowait
   end subroutine gather_forces

   !> the element pass: per block of elements, gather the ends' relative
   !> positions and velocities into short structure-of-arrays buffers, evaluate
   !> the tension law (and, with air, the cross-flow force) on the whole block
   !> in loops the compiler vectorises, then store the force on each end.
   !> One gather serves both laws: the air force needs the same axis and the
   !> mean velocity, and its power needs the end velocities, which the
   !> buffers give back as mean -/+ half the difference (no second load).
   !> Called inside a parallel region (orphaned loop).
   subroutine element_forces(self, n, position, velocity)
      !> the model
      class(net_data), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: position(3, n), velocity(3, n)
      real(dp), dimension(block_size) :: dx, dy, dz, du, dv, dw, mx, my, mz, tx, ty, tz, fx, fy, fz
      real(dp) :: damping_power, air_power
      integer :: b, first, last, count, k, e, i, j, end_1, end_2

      !$omp do schedule(static)
      do b = 1, (self%n_element + block_size - 1)/block_size
         first = (b - 1)*block_size + 1
         last = min(first + block_size - 1, self%n_element)
         count = last - first + 1
         do k = 1, count
            e = first + k - 1
            i = self%element_node(1, e)
            j = self%element_node(2, e)
            dx(k) = position(1, j) - position(1, i)
            dy(k) = position(2, j) - position(2, i)
            dz(k) = position(3, j) - position(3, i)
            du(k) = velocity(1, j) - velocity(1, i)
            dv(k) = velocity(2, j) - velocity(2, i)
            dw(k) = velocity(3, j) - velocity(3, i)
         end do
         if (self%has_air) then
            do k = 1, count
               e = first + k - 1
               i = self%element_node(1, e)
               j = self%element_node(2, e)
               mx(k) = 0.5_dp*(velocity(1, i) + velocity(1, j))
               my(k) = 0.5_dp*(velocity(2, i) + velocity(2, j))
               mz(k) = 0.5_dp*(velocity(3, i) + velocity(3, j))
            end do
         end if
         ! the block's powers go through locals: self is intent(in) in the block laws
         call tension_block(self, first, count, dx, dy, dz, du, dv, dw, tx, ty, tz, damping_power)
         self%block_damping_power(b) = damping_power
         if (self%has_air) then
            call air_block(self, first, count, dx, dy, dz, du, dv, dw, mx, my, mz, fx, fy, fz, air_power)
            self%block_air_power(b) = air_power
            do k = 1, count
               e = first + k - 1
               end_1 = 2*e - 1
               end_2 = 2*e
               self%end_force(1, end_1) = tx(k) + self%air_share(1, e)*fx(k)
               self%end_force(2, end_1) = ty(k) + self%air_share(1, e)*fy(k)
               self%end_force(3, end_1) = tz(k) + self%air_share(1, e)*fz(k)
               self%end_force(1, end_2) = self%air_share(2, e)*fx(k) - tx(k)
               self%end_force(2, end_2) = self%air_share(2, e)*fy(k) - ty(k)
               self%end_force(3, end_2) = self%air_share(2, e)*fz(k) - tz(k)
            end do
         else
            do k = 1, count
               e = first + k - 1
               end_1 = 2*e - 1
               end_2 = 2*e
               self%end_force(1, end_1) = tx(k)
               self%end_force(2, end_1) = ty(k)
               self%end_force(3, end_1) = tz(k)
               self%end_force(1, end_2) = -tx(k)
               self%end_force(2, end_2) = -ty(k)
               self%end_force(3, end_2) = -tz(k)
            end do
         end if
      end do
      !$omp end do nowait
   end subroutine element_forces

   !> the tension law (eq. 2) on one block: the tension force on each
   !> element's first end (the second gets its opposite) [N] and the block's
   !> power dissipated by damping [W]
   subroutine tension_block(self, first, count, dx, dy, dz, du, dv, dw, tx, ty, tz, damping_power)
      !> the model
      class(net_data), intent(in) :: self
      !> first element of the block and the block's size
      integer, intent(in) :: first, count
      !> second end minus first: position [m] and velocity [m/s]
      real(dp), intent(in) :: dx(count), dy(count), dz(count), du(count), dv(count), dw(count)
      real(dp), intent(out) :: tx(count), ty(count), tz(count)
      !> 0 when the quadratures are off
      real(dp), intent(out) :: damping_power
      real(dp), dimension(block_size) :: tension, elastic, rate, power
      real(dp) :: length, inverse_length, strain, scale
      integer :: e, k

      do k = 1, count
         e = first + k - 1
         length = sqrt(dx(k)**2 + dy(k)**2 + dz(k)**2)
         inverse_length = 1.0_dp/merge(length, tiny(1.0_dp), length > tiny(1.0_dp))
         rate(k) = (du(k)*dx(k) + dv(k)*dy(k) + dw(k)*dz(k))*inverse_length
         strain = (length - self%rest_length(e))*self%inverse_rest_length(e)
         elastic(k) = elastic_tension(self%area(e), strain, self%stress_coefficients(1, e), &
            & self%stress_coefficients(2, e), self%stress_coefficients(3, e), self%stress_coefficients(4, e))
         ! a tether never pushes: clamp also when damping would make T negative
         tension(k) = elastic(k) + self%damping_coefficient(e)*rate(k)
         tension(k) = merge(tension(k), 0.0_dp, tension(k) > 0.0_dp .and. strain > 0.0_dp)
         elastic(k) = merge(elastic(k), 0.0_dp, strain > 0.0_dp)
         scale = tension(k)*inverse_length
         tx(k) = scale*dx(k)
         ty(k) = scale*dy(k)
         tz(k) = scale*dz(k)
      end do
      if (self%quadratures) then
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
   subroutine air_block(self, first, count, dx, dy, dz, du, dv, dw, mx, my, mz, fx, fy, fz, air_power)
      !> the model
      class(net_data), intent(in) :: self
      integer, intent(in) :: first, count
      !> second end minus first: position [m] and velocity [m/s]
      real(dp), intent(in) :: dx(count), dy(count), dz(count), du(count), dv(count), dw(count)
      !> mean velocity of the two ends [m/s]
      real(dp), intent(in) :: mx(count), my(count), mz(count)
      real(dp), intent(out) :: fx(count), fy(count), fz(count)
      !> 0 when the quadratures are off
      real(dp), intent(out) :: air_power
      real(dp), dimension(block_size) :: power
      real(dp) :: rx, ry, rz, nx, ny, nz, length2, along, speed, normal_speed, q
      integer :: e, k

      do k = 1, count
         e = first + k - 1
         rx = self%wind(1) - mx(k)
         ry = self%wind(2) - my(k)
         rz = self%wind(3) - mz(k)
         length2 = dx(k)**2 + dy(k)**2 + dz(k)**2
         ! zero length: no axis, so no axial part (fully cross-flow)
         along = merge((rx*dx(k) + ry*dy(k) + rz*dz(k))/merge(length2, 1.0_dp, length2 > 0.0_dp), &
            & 0.0_dp, length2 > 0.0_dp)
         nx = rx - along*dx(k)
         ny = ry - along*dy(k)
         nz = rz - along*dz(k)
         speed = sqrt(rx**2 + ry**2 + rz**2)
         normal_speed = sqrt(nx**2 + ny**2 + nz**2)
         q = self%air_factor(e)
         fx(k) = q*(crossflow_skin_friction*speed*rx + crossflow_normal*normal_speed*nx)
         fy(k) = q*(crossflow_skin_friction*speed*ry + crossflow_normal*normal_speed*ny)
         fz(k) = q*(crossflow_skin_friction*speed*rz + crossflow_normal*normal_speed*nz)
      end do
      if (self%quadratures) then
         ! power of the shares applied: end velocities v_i = m - dv/2, v_j = m + dv/2
         do k = 1, count
            e = first + k - 1
            power(k) = self%air_share(1, e)*(fx(k)*(mx(k) - 0.5_dp*du(k)) + fy(k)*(my(k) - 0.5_dp*dv(k)) &
               & + fz(k)*(mz(k) - 0.5_dp*dw(k))) &
               & + self%air_share(2, e)*(fx(k)*(mx(k) + 0.5_dp*du(k)) + fy(k)*(my(k) + 0.5_dp*dv(k)) &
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
