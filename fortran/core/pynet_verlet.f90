!> Velocity Verlet (kick-drift-kick) with a fixed step: one right-hand side
!> per step, symplectic and second order for conservative forces.
!>
!> The state must be laid out as positions, velocities (the first n_error
!> components, half each), then quadratures. Velocity-dependent forces
!> (damping, air) are evaluated at the new positions with the predicted
!> velocity v + h a (second-order accurate at t + h), which keeps one
!> evaluation per step and second order overall. The quadratures use the
!> trapezoidal rule. The step is fixed: chosen by the
!> caller from a bound on the highest frequency (pynet_simulation), so a
!> state that still goes non-finite means that bound was exceeded.
!> Dense output: cubic Hermite from the states and derivatives at both ends.
module pynet_verlet
   use pynet_kinds, only : dp
   use pynet_threads, only : max_threads, team_share
   use pynet_error, only : error_type, fatal_error, code_nonfinite
   use pynet_ode, only : ode_system
   use pynet_integrator, only : controller_type, integrator_type, start_state, hermite_dense, swap
   use pynet_text, only : real_text
   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite
   implicit none
   private
   public :: verlet_type

   !> smallest position block (3 n) whose updates run in an OpenMP team
   integer, parameter :: parallel_min_components = 8192

   !> fixed-step velocity Verlet
   type, extends(integrator_type) :: verlet_type
      !> derivative at t (velocity part = the velocities) and at t_old
      real(dp), allocatable :: f(:), f_old(:)
      !> trial state
      real(dp), allocatable :: y_stage(:)
      !> f must be recomputed before the next step
      logical, private :: need_f = .true.
      !> y_stage already holds the drift and predicted velocity from y for a
      !> step of h_predicted (the last step's kick computes them in its pass)
      logical, private :: predicted = .false.
      real(dp), private :: h_predicted = 0.0_dp
   contains
      procedure :: init
      procedure :: restart
      procedure :: step
      procedure :: dense
      procedure :: name
   end type verlet_type

contains

   pure function name(self)
      class(verlet_type), intent(in) :: self
      character(len=:), allocatable :: name

      name = "verlet"
   end function name

   !> allocate workspace; the step is controller%h_init (> 0, set by the caller)
   subroutine init(self, controller, t0, y0, n_error, atol_tail)
      class(verlet_type), intent(inout) :: self
      type(controller_type), intent(in) :: controller
      real(dp), intent(in) :: t0
      real(dp), intent(in) :: y0(:)
      !> positions + velocities: the first n_error components
      integer, intent(in) :: n_error
      real(dp), intent(in) :: atol_tail

      call start_state(self, controller, t0, y0, n_error, atol_tail)
      self%y_stage = y0
      if (allocated(self%f)) deallocate(self%f, self%f_old)
      allocate(self%f(size(y0)), self%f_old(size(y0)))
      self%f = 0.0_dp
      self%f_old = 0.0_dp
      self%need_f = .true.
      self%predicted = .false.
   end subroutine init

   subroutine restart(self)
      class(verlet_type), intent(inout) :: self

      self%need_f = .true.
   end subroutine restart

   !> one kick-drift-kick step of size h (shortened to land on t_stop).
   !> The state and derivative at t become the old ones by exchange, not copy;
   !> the updates are fused loops over nodes; the kick is shared among OpenMP
   !> threads on large nets (each component on one thread: the same numbers
   !> for any count).
   !> The kick's pass also makes the next step's drift and predicted velocity
   !> (for the full step h): one pass over the state a step instead of two, which
   !> matters on a large net (the loops are memory-bound; docs/performance.md,
   !> section 1); a shortened step, a restart or a failed step makes them again.
   subroutine step(self, system, error)
      class(verlet_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
      type(error_type), allocatable, intent(out) :: error
      real(dp) :: h, h_next, probe
      integer :: n3, n6
      logical :: finite

      n3 = self%n_error/2
      n6 = self%n_error
      ! the position half of f is the velocities: taken from the state (kick, dense)
      system%first_half_rates = .false.
      if (self%need_f) then
         call system%rhs(self%t, self%y, self%f)
         self%stats%n_rhs = self%stats%n_rhs + 1
         self%need_f = .false.
         self%predicted = .false.
      end if
      h = self%h
      if (self%t + 1.01_dp*h >= self%t_stop) h = self%t_stop - self%t
      if (.not. (self%predicted .and. h == self%h_predicted)) call predict(self, h)
      h_next = self%h
      call swap(self%y, self%y_old)
      call swap(self%f, self%f_old)
      call system%rhs(self%t + h, self%y_stage, self%f)
      self%stats%n_rhs = self%stats%n_rhs + 1
      ! the trial state's positions are the new ones: it becomes the state by
      ! exchange, and the kick overwrites its velocities (no copy of positions)
      call swap(self%y, self%y_stage)
      associate (y => self%y, yo => self%y_old, ys => self%y_stage, f => self%f, fo => self%f_old)
         ! kick: v(t + h) = v + h (a_old + a_new)/2; the position derivative at
         ! the new point is the new velocity; quadratures by the trapezoidal rule.
         ! Then the next step's drift and predicted velocity, as in predict.
         ! A small net stays out of OpenMP: even an inactive region sets up a
         ! team (allocation, futex calls), a large part of a small net's step;
         ! on a large net the second thread speeds this pass up (measured:
         ! docs/performance.md, section 1, "Small nets stay out of OpenMP").
         probe = 0.0_dp
         if (n3 >= parallel_min_components) then
            !$omp parallel default(shared) num_threads(max_threads())
            call kick(n3, h, h_next, y, yo, ys, f, fo, probe)
            !$omp end parallel
         else
            call kick(n3, h, h_next, y, yo, ys, f, fo, probe)
         end if
         y(n6 + 1:) = yo(n6 + 1:) + 0.5_dp*h*(fo(n6 + 1:) + f(n6 + 1:))
         finite = probe == 0.0_dp .and. all(ieee_is_finite(y(n6 + 1:)))
         ys(n6 + 1:) = y(n6 + 1:)
      end associate
      self%predicted = finite
      self%h_predicted = h_next
      if (.not. finite) then
         call fatal_error(error, "non-finite state at t = "//real_text(self%t + h)//" s with the fixed "// &
            & "Verlet step h = "//real_text(h)//" s: the step is above the stability limit of this state "// &
            & "(lower solver safety or set h_init)", code_nonfinite)
         call swap(self%y, self%y_old)
         call swap(self%f, self%f_old)
         self%y_old = self%y
         self%f_old = self%f
         return
      end if
      self%t_old = self%t
      self%t = self%t + h
      if (self%t_stop - self%t <= 4.0_dp*epsilon(1.0_dp)*abs(self%t_stop)) self%t = self%t_stop
      self%h_done = self%t - self%t_old
      self%stats%n_accepted = self%stats%n_accepted + 1
      self%stats%h_last = h
   end subroutine step

   !> kick + drift from (y, f) for a step of h: the new positions from the
   !> half-step velocity, and the predicted velocity v + h a at which the
   !> forces are evaluated, into y_stage
   subroutine predict(self, h)
      class(verlet_type), intent(inout) :: self
      real(dp), intent(in) :: h
      integer :: n3, n6, k

      n3 = self%n_error/2
      n6 = self%n_error
      associate (y => self%y, ys => self%y_stage, f => self%f)
         !$omp simd
         do k = 1, n3
            ys(k) = y(k) + h*(y(n3 + k) + 0.5_dp*h*f(n3 + k))
            ys(n3 + k) = y(n3 + k) + h*f(n3 + k)
         end do
         ys(n6 + 1:) = y(n6 + 1:)
      end associate
   end subroutine predict

   !> the kick v(t + h) = v + h (a_old + a_new)/2 of the velocities (y holds
   !> the new positions already), and the next step's drift and predicted
   !> velocity for a step of h_next (as in predict). Inside an enclosing
   !> parallel region each thread takes its team_share of each of the
   !> position block's three thirds (the net's x, y and z of every node:
   !> pynet_net_model's layout), so that it kicks the nodes whose forces it
   !> computed, their data still in its core's cache; a split of the whole
   !> block in halves gave a thread the x of every node and the other the z,
   !> and two threads ran no faster than one. A block not divisible by 3 is
   !> split whole. On one thread without a region. Each component on one
   !> thread: the same numbers for any count.
   !> probe turns non-zero (NaN) on a NaN or Inf. The position half of f is
   !> never written nor read (the right-hand side is told it is not wanted):
   !> dense output takes the position rates from the velocities, which they
   !> are (two streams less through memory a step).
   subroutine kick(n3, h, h_next, y, yo, ys, f, fo, probe)
      integer, intent(in) :: n3
      real(dp), intent(in) :: h, h_next
      real(dp), intent(inout) :: y(2*n3), ys(2*n3)
      real(dp), intent(in) :: yo(2*n3), f(2*n3), fo(2*n3)
      !> the finiteness probe: 0 on entry, stays 0 exactly when every new
      !> component is finite (shared by the team)
      real(dp), intent(inout) :: probe
      real(dp) :: own_probe
      integer :: blocks, length, own_first, own_last, b, i, k

      blocks = merge(3, 1, mod(n3, 3) == 0)
      length = n3/blocks
      call team_share(length, own_first, own_last)
      ! x - x is 0 for a finite x and NaN for NaN or Inf: a sum of them is
      ! 0 exactly when every component is finite. Unlike a logical test per
      ! component (which gfortran left scalar, with a branch each), the sum
      ! vectorises; its order does not matter, only whether it is 0.
      own_probe = 0.0_dp
      do b = 0, blocks - 1
         !$omp simd reduction(+: own_probe) private(k)
         do i = own_first, own_last
            k = b*length + i
            y(n3 + k) = yo(n3 + k) + 0.5_dp*h*(fo(n3 + k) + f(n3 + k))
            own_probe = own_probe + ((y(k) - y(k)) + (y(n3 + k) - y(n3 + k)))
            ys(k) = y(k) + h_next*(y(n3 + k) + 0.5_dp*h_next*f(n3 + k))
            ys(n3 + k) = y(n3 + k) + h_next*f(n3 + k)
         end do
      end do
      ! (the region's end waits for every thread's part)
      !$omp atomic
      probe = probe + own_probe
   end subroutine kick

   !> cubic Hermite interpolation on [t_old, t] from the states and their
   !> derivatives at both ends, the positions' derivatives being the
   !> velocities (the kick does not copy them into f)
   subroutine dense(self, t_out, y_out)
      class(verlet_type), intent(in) :: self
      real(dp), intent(in) :: t_out
      real(dp), intent(out) :: y_out(:)

      call hermite_dense(self, self%f_old, self%f, t_out, y_out, second_order=.true.)
   end subroutine dense
end module pynet_verlet
