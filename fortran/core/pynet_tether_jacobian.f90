!> The tethers' part of the Jacobian as a matrix-free operator, for linearly
!> implicit integrators.
!>
!> A taut element (tension T > 0 along its unit axis n, length l) pulls its end
!> nodes with T n; its tangent stiffness is K_e = k_a n n^T + (T/l)(I - n n^T),
!> k_a = A sigma'(strain)/l0 the axial stiffness, and its damping
!> C_e = c n n^T. Both are symmetric positive semi-definite (T >= 0: the law
!> is clamped), so with the lumped masses M the operator
!>     S = M + g C + g^2 K,   g = gamma h,
!> that a linearly implicit step on x' = v, M v' = F(x, v) needs is symmetric
!> positive definite: it is solved by conjugate gradients, preconditioned by
!> the inverse of its 3 x 3 diagonal blocks. Slack elements and held nodes
!> contribute nothing (a held node's row and column are M only), except a
!> slack element that at its current rate would be taut within g: it enters
!> with its stiffness at strain 0 (k_a = A sigma'(0)/l0, T = 0) and its
!> damping, so that a snap inside a step is not explicit. Left out of the
!> Jacobian, so treated explicitly by the integrator: gravity, air, the
!> orbit frame's field, the change of the axis with velocity in the damping
!> term (an integrator of W-type keeps its order with any approximate
!> Jacobian).
module pynet_tether_jacobian
   use pynet_kinds, only : dp
   use pynet_tether_law, only : elastic_tension, stress_slope
   implicit none
   private
   public :: tether_jacobian

   !> the linearisation at one state, and the solver's workspace
   type :: tether_jacobian
      !> unit axis of each element, (3, n_element)
      real(dp), allocatable :: axis(:, :)
      !> axial stiffness beyond the lateral one, k_a - T/l [N/m], lateral
      !> stiffness T/l [N/m] and damping coefficient c [N s/m] of each element; 0 if slack
      real(dp), allocatable :: axial(:), lateral(:), damping(:)
      !> the element is in the Jacobian: taut, or slack but taut within g at its rate
      logical, allocatable :: active(:)
      !> lumped masses [kg] and 1 for a free node, 0 for a held one
      real(dp), allocatable :: mass(:), free(:)
      !> inverse of the 3 x 3 diagonal blocks of S, (6, n_node): xx, yy, zz, xy, xz, yz
      real(dp), allocatable :: block(:, :)
      !> the shift g = gamma h [s]
      real(dp) :: shift = 0.0_dp
      !> conjugate-gradient workspace, (3, n_node)
      real(dp), allocatable :: r(:, :), z(:, :), p(:, :), q(:, :)
      !> right-hand side of the velocity form, (3, n_node)
      real(dp), allocatable :: rhs(:, :)
      !> the velocity form's position and velocity parts in the operator's
      !> (3, n_node) layout (the state's is (n_node, 3))
      real(dp), allocatable :: position_part(:, :), velocity_part(:, :)
   contains
      procedure :: linearise
      procedure :: apply
      procedure :: solve
      procedure :: solve_velocity_form
   end type tether_jacobian

contains

   !> tangent stiffness and damping of every element at (position, velocity),
   !> and the preconditioner of S for the shift g
   pure subroutine linearise(self, element_node, rest_length, area, damping_coefficient, stress_coefficients, &
         & node_mass, inverse_mass_free, nn, position, velocity, shift)
      class(tether_jacobian), intent(inout) :: self
      integer, intent(in) :: element_node(:, :)
      !> rest length [m], area [m^2], damping coefficient [N s/m], stress polynomial [Pa]
      real(dp), intent(in) :: rest_length(:), area(:), damping_coefficient(:), stress_coefficients(:, :)
      !> lumped mass [kg]; 1/mass of free nodes, 0 for held ones [1/kg]
      real(dp), intent(in) :: node_mass(:), inverse_mass_free(:)
      !> number of nodes
      integer, intent(in) :: nn
      !> node positions [m] and velocities [m/s]
      real(dp), intent(in) :: position(nn, 3), velocity(nn, 3)
      !> g = gamma h [s], > 0
      real(dp), intent(in) :: shift
      real(dp) :: d(3), n(3), length, strain, elastic, tension, slope, c(4), e_axial, e_lateral, det, rate
      real(dp) :: b(6)
      integer :: e, i, j, k, m

      m = size(element_node, 2)
      if (.not. allocated(self%axis)) then
         allocate(self%axis(3, m), self%active(m), self%axial(m), self%lateral(m), self%damping(m), self%block(6, nn), &
            & self%r(3, nn), self%z(3, nn), self%p(3, nn), self%q(3, nn), self%rhs(3, nn), &
            & self%position_part(3, nn), self%velocity_part(3, nn))
      end if
      self%mass = node_mass
      self%free = merge(1.0_dp, 0.0_dp, inverse_mass_free > 0.0_dp)
      self%shift = shift
      ! diagonal blocks, accumulated as xx, yy, zz, xy, xz, yz
      self%block = 0.0_dp
      do e = 1, m
         i = element_node(1, e)
         j = element_node(2, e)
         d = position(j, :) - position(i, :)
         length = sqrt(d(1)**2 + d(2)**2 + d(3)**2)
         self%axial(e) = 0.0_dp
         self%lateral(e) = 0.0_dp
         self%damping(e) = 0.0_dp
         self%axis(:, e) = 0.0_dp
         self%active(e) = .false.
         if (.not. length > 0.0_dp) cycle
         n = d/length
         c = stress_coefficients(:, e)
         strain = (length - rest_length(e))/rest_length(e)
         rate = dot_product(n, velocity(j, :) - velocity(i, :))
         if (strain > 0.0_dp) then
            elastic = elastic_tension(area(e), strain, c(1), c(2), c(3), c(4))
            tension = elastic + damping_coefficient(e)*rate
            if (.not. tension > 0.0_dp) cycle
         else
            ! slack, but taut within g at its current rate: its stiffness at
            ! strain 0 goes in too, else the snap would be explicit
            if (.not. length + shift*rate > rest_length(e)) cycle
            strain = 0.0_dp
            tension = 0.0_dp
         end if
         slope = area(e)*stress_slope(strain, c(1), c(2), c(3), c(4))/rest_length(e)
         self%active(e) = .true.
         self%axis(:, e) = n
         self%lateral(e) = tension/length
         self%axial(e) = max(slope, 0.0_dp) - self%lateral(e)
         self%damping(e) = damping_coefficient(e)
         ! the element's block g^2 K_e + g C_e = e_axial n n^T + e_lateral I
         e_axial = shift*shift*self%axial(e) + shift*self%damping(e)
         e_lateral = shift*shift*self%lateral(e)
         b = [e_axial*n(1)**2 + e_lateral, e_axial*n(2)**2 + e_lateral, e_axial*n(3)**2 + e_lateral, &
            & e_axial*n(1)*n(2), e_axial*n(1)*n(3), e_axial*n(2)*n(3)]
         self%block(:, i) = self%block(:, i) + self%free(i)*b
         self%block(:, j) = self%block(:, j) + self%free(j)*b
      end do
      do k = 1, nn
         b = self%block(:, k)
         b(1:3) = b(1:3) + node_mass(k)
         ! inverse of the symmetric block by its cofactors
         det = b(1)*(b(2)*b(3) - b(6)**2) - b(4)*(b(4)*b(3) - b(6)*b(5)) + b(5)*(b(4)*b(6) - b(2)*b(5))
         self%block(:, k) = [b(2)*b(3) - b(6)**2, b(1)*b(3) - b(5)**2, b(1)*b(2) - b(4)**2, &
            & b(5)*b(6) - b(4)*b(3), b(4)*b(6) - b(5)*b(2), b(4)*b(5) - b(1)*b(6)]/det
      end do
   end subroutine linearise

   !> out = mass_weight M u + (stiffness_weight K + damping_weight C) u, with
   !> the coupling of held nodes left out (u, out: (3, n_node))
   pure subroutine apply(self, element_node, nn, u, mass_weight, stiffness_weight, damping_weight, out)
      class(tether_jacobian), intent(in) :: self
      integer, intent(in) :: element_node(:, :)
      integer, intent(in) :: nn
      real(dp), intent(in) :: u(3, nn)
      real(dp), intent(in) :: mass_weight, stiffness_weight, damping_weight
      real(dp), intent(out) :: out(3, nn)
      real(dp) :: w(3), f(3), along
      integer :: e, i, j, k

      do k = 1, nn
         out(:, k) = (mass_weight*self%mass(k))*u(:, k)
      end do
      do e = 1, size(element_node, 2)
         if (.not. self%active(e)) cycle
         i = element_node(1, e)
         j = element_node(2, e)
         w = self%free(j)*u(:, j) - self%free(i)*u(:, i)
         along = (stiffness_weight*self%axial(e) + damping_weight*self%damping(e))*dot_product(self%axis(:, e), w)
         f = along*self%axis(:, e) + (stiffness_weight*self%lateral(e))*w
         out(:, i) = out(:, i) - self%free(i)*f
         out(:, j) = out(:, j) + self%free(j)*f
      end do
   end subroutine apply

   !> x = S^-1 b by preconditioned conjugate gradients from x = 0, until
   !> sqrt(r.P r) <= tolerance sqrt(b.P b) (P the block-diagonal inverse)
   pure subroutine solve(self, element_node, nn, b, x, tolerance, max_iterations, iterations, converged)
      class(tether_jacobian), intent(inout) :: self
      integer, intent(in) :: element_node(:, :)
      integer, intent(in) :: nn
      !> right-hand side [N]
      real(dp), intent(in) :: b(3, nn)
      !> solution [m/s^2]
      real(dp), intent(out) :: x(3, nn)
      !> relative tolerance on the preconditioned residual [-]
      real(dp), intent(in) :: tolerance
      integer, intent(in) :: max_iterations
      !> iterations done (one product with S each)
      integer, intent(out) :: iterations
      !> the tolerance was met
      logical, intent(out) :: converged
      real(dp) :: rz, rz_new, target, alpha, pq
      real(dp) :: g

      g = self%shift
      x = 0.0_dp
      self%r = b
      call precondition(self, self%r, self%z)
      rz = sum(self%r*self%z)
      target = tolerance**2*rz
      iterations = 0
      ! a NaN or infinite right-hand side is not solved: x = 0 must not pass as
      ! converged (NaN fails every comparison; inf > inf is false too)
      converged = .false.
      if (.not. (abs(rz) <= huge(1.0_dp))) return
      converged = rz <= target
      if (converged) return
      self%p = self%z
      do iterations = 1, max_iterations
         call self%apply(element_node, nn, self%p, 1.0_dp, g*g, g, self%q)
         pq = sum(self%p*self%q)
         if (.not. pq > 0.0_dp) exit
         alpha = rz/pq
         x = x + alpha*self%p
         self%r = self%r - alpha*self%q
         call precondition(self, self%r, self%z)
         rz_new = sum(self%r*self%z)
         if (rz_new <= target) then
            converged = .true.
            return
         end if
         self%p = self%z + (rz_new/rz)*self%p
         rz = rz_new
      end do
      iterations = min(iterations, max_iterations)
   end subroutine solve

   !> (I - g J)(kx, kv) = (rx, rv) for J = [[0, I], [-M^-1 K, -M^-1 C]]:
   !> (M + g C + g^2 K) kv = M rv - g K rx, then kx = rx + g kv
   pure subroutine solve_velocity_form(self, element_node, nn, rx, rv, kx, kv, tolerance, max_iterations, &
         & iterations, converged)
      class(tether_jacobian), intent(inout) :: self
      integer, intent(in) :: element_node(:, :)
      integer, intent(in) :: nn
      !> right-hand side: position part [m/s] and velocity part [m/s^2], in
      !> the state's layout (n, 3)
      real(dp), intent(in) :: rx(nn, 3), rv(nn, 3)
      !> solution, likewise
      real(dp), intent(out) :: kx(nn, 3), kv(nn, 3)
      real(dp), intent(in) :: tolerance
      integer, intent(in) :: max_iterations
      integer, intent(out) :: iterations
      logical, intent(out) :: converged
      real(dp), allocatable :: rhs(:, :)
      integer :: i

      call move_alloc(self%rhs, rhs)
      ! the operator works on (3, n): rx into it, g K rx into velocity_part
      ! (as scratch), then M rv - g K rx
      self%position_part = transpose(rx)
      call self%apply(element_node, nn, self%position_part, 0.0_dp, self%shift, 0.0_dp, self%velocity_part)
      do i = 1, nn
         rhs(:, i) = self%mass(i)*rv(i, :) - self%velocity_part(:, i)
      end do
      call self%solve(element_node, nn, rhs, self%velocity_part, tolerance, max_iterations, iterations, &
         & converged)
      kv = transpose(self%velocity_part)
      kx = rx + self%shift*kv
      call move_alloc(rhs, self%rhs)
   end subroutine solve_velocity_form

   !> z = P r, P the inverse diagonal blocks
   pure subroutine precondition(self, r, z)
      type(tether_jacobian), intent(in) :: self
      real(dp), intent(in) :: r(:, :)
      real(dp), intent(out) :: z(:, :)
      integer :: k

      do k = 1, size(r, 2)
         associate (p => self%block(:, k))
            z(1, k) = p(1)*r(1, k) + p(4)*r(2, k) + p(5)*r(3, k)
            z(2, k) = p(4)*r(1, k) + p(2)*r(2, k) + p(6)*r(3, k)
            z(3, k) = p(5)*r(1, k) + p(6)*r(2, k) + p(3)*r(3, k)
         end associate
      end do
   end subroutine precondition
end module pynet_tether_jacobian
