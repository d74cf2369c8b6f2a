!> Dormand–Prince 8(5,3) (Hairer's DOP853): explicit Runge–Kutta of order 8,
!> 12 stages with FSAL (12 evaluations per step), its error from the embedded
!> order-5 solution corrected by the order-3 one, and the order-7 continuous
!> extension (three more evaluations, made only for steps whose interior is
!> asked for) — Hairer, Norsett & Wanner, Solving ODEs I, II.10 and the
!> published DOP853 coefficients.
!>
!> The integrator owns its stage vectors (allocated once in `init`): a step
!> allocates nothing. Dense output is valid on [t_old, t] until the next
!> call to `step`, once `prepare_dense` was called on that step.
module pynet_dop853
   use pynet_kinds, only : dp
   use pynet_error, only : error_type
   use pynet_ode, only : ode_system
   use pynet_integrator, only : controller_type, hermite_dense
   use pynet_adaptive, only : adaptive_type, start_adaptive, forget_step_history, starting_step, whole_sum
   implicit none
   private
   public :: dop853_type

   !> stages of a step (the 13th is f at the new point, the next step's first)
   integer, parameter :: n_stage = 12
   !> stages with those of the dense output
   integer, parameter :: n_stage_dense = 16

   !> nodes c_i of the 16 stages (12 of the step, the 13th at t + h, 3 for dense output)
   real(dp), parameter :: node_c(16) = [ &
      & 0.0_dp, 0.05260015195876773_dp, 0.0789002279381516_dp, &
      & 0.1183503419072274_dp, 0.2816496580927726_dp, 0.3333333333333333_dp, &
      & 0.25_dp, 0.3076923076923077_dp, 0.6512820512820513_dp, &
      & 0.6_dp, 0.8571428571428571_dp, 1.0_dp, &
      & 1.0_dp, 0.1_dp, 0.2_dp, &
      & 0.7777777777777778_dp]

   !> stage coefficients a_ij, row i = stage i (row 13 = the weights b)
   real(dp), parameter :: coef_a(16, 16) = reshape([ &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.05260015195876773_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0197250569845379_dp, &
      & 0.0591751709536137_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.02958758547680685_dp, 0.0_dp, 0.08876275643042054_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.2413651341592667_dp, 0.0_dp, &
      & -0.8845494793282861_dp, 0.924834003261792_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.037037037037037035_dp, &
      & 0.0_dp, 0.0_dp, 0.17082860872947386_dp, &
      & 0.12546768756682242_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.037109375_dp, 0.0_dp, 0.0_dp, &
      & 0.17025221101954405_dp, 0.06021653898045596_dp, -0.017578125_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.03709200011850479_dp, 0.0_dp, &
      & 0.0_dp, 0.17038392571223998_dp, 0.10726203044637328_dp, &
      & -0.015319437748624402_dp, 0.008273789163814023_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.6241109587160757_dp, &
      & 0.0_dp, 0.0_dp, -3.3608926294469414_dp, &
      & -0.868219346841726_dp, 27.59209969944671_dp, 20.154067550477894_dp, &
      & -43.48988418106996_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.47766253643826434_dp, 0.0_dp, 0.0_dp, &
      & -2.4881146199716677_dp, -0.590290826836843_dp, 21.230051448181193_dp, &
      & 15.279233632882423_dp, -33.28821096898486_dp, -0.020331201708508627_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, -0.9371424300859873_dp, 0.0_dp, &
      & 0.0_dp, 5.186372428844064_dp, 1.0914373489967295_dp, &
      & -8.149787010746927_dp, -18.52006565999696_dp, 22.739487099350505_dp, &
      & 2.4936055526796523_dp, -3.0467644718982196_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 2.273310147516538_dp, &
      & 0.0_dp, 0.0_dp, -10.53449546673725_dp, &
      & -2.0008720582248625_dp, -17.9589318631188_dp, 27.94888452941996_dp, &
      & -2.8589982771350235_dp, -8.87285693353063_dp, 12.360567175794303_dp, &
      & 0.6433927460157636_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.054293734116568765_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 4.450312892752409_dp, &
      & 1.8915178993145003_dp, -5.801203960010585_dp, 0.3111643669578199_dp, &
      & -0.1521609496625161_dp, 0.20136540080403034_dp, 0.04471061572777259_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.056167502283047954_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.25350021021662483_dp, -0.2462390374708025_dp, &
      & -0.12419142326381637_dp, 0.15329179827876568_dp, 0.00820105229563469_dp, &
      & 0.007567897660545699_dp, -0.008298_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.03183464816350214_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.028300909672366776_dp, 0.053541988307438566_dp, &
      & -0.05492374857139099_dp, 0.0_dp, 0.0_dp, &
      & -0.00010834732869724932_dp, 0.0003825710908356584_dp, -0.00034046500868740456_dp, &
      & 0.1413124436746325_dp, 0.0_dp, 0.0_dp, &
      & -0.42889630158379194_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, -4.697621415361164_dp, &
      & 7.683421196062599_dp, 4.06898981839711_dp, 0.3567271874552811_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & -0.0013990241651590145_dp, 2.9475147891527724_dp, -9.15095847217987_dp, &
      & 0.0_dp], &
      & [16, 16], order=[2, 1])

   !> weights of the order-8 solution
   real(dp), parameter :: weight_b(12) = [ &
      & 0.054293734116568765_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 4.450312892752409_dp, &
      & 1.8915178993145003_dp, -5.801203960010585_dp, 0.3111643669578199_dp, &
      & -0.1521609496625161_dp, 0.20136540080403034_dp, 0.04471061572777259_dp]

   !> differences to the embedded order-5 and order-3 solutions (13th: f at t + h)
   real(dp), parameter :: error_5(13) = [ &
      & 0.01312004499419488_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, -1.2251564463762044_dp, &
      & -0.4957589496572502_dp, 1.6643771824549864_dp, -0.35032884874997366_dp, &
      & 0.3341791187130175_dp, 0.08192320648511571_dp, -0.022355307863886294_dp, &
      & 0.0_dp]
   real(dp), parameter :: error_3(13) = [ &
      & -0.18980075407240762_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 4.450312892752409_dp, &
      & 1.8915178993145003_dp, -5.801203960010585_dp, -0.4226823213237919_dp, &
      & -0.1521609496625161_dp, 0.20136540080403034_dp, 0.02265179219836082_dp, &
      & 0.0_dp]
   !> what rounding of size 1 in every stage can put into each estimate
   real(dp), parameter :: noise_5 = sum(abs(error_5)), noise_3 = sum(abs(error_3))

   !> dense-output coefficients of the order-7 continuous extension
   real(dp), parameter :: dense_d(4, 16) = reshape([ &
      & -8.428938276109013_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.5667149535193777_dp, &
      & -3.0689499459498917_dp, 2.38466765651207_dp, 2.117034582445028_dp, &
      & -0.871391583777973_dp, 2.2404374302607883_dp, 0.6315787787694688_dp, &
      & -0.08899033645133331_dp, 18.148505520854727_dp, -9.194632392478356_dp, &
      & -4.436036387594894_dp, 10.427508642579134_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 242.28349177525817_dp, 165.20045171727028_dp, -374.5467547226902_dp, &
      & -22.113666853125306_dp, 7.733432668472264_dp, -30.674084731089398_dp, &
      & -9.332130526430229_dp, 15.697238121770845_dp, -31.139403219565178_dp, &
      & -9.35292435884448_dp, 35.81684148639408_dp, 19.985053242002433_dp, &
      & 0.0_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, -387.0373087493518_dp, -189.17813819516758_dp, &
      & 527.8081592054236_dp, -11.57390253995963_dp, 6.8812326946963_dp, &
      & -1.0006050966910838_dp, 0.7777137798053443_dp, -2.778205752353508_dp, &
      & -60.19669523126412_dp, 84.32040550667716_dp, 11.99229113618279_dp, &
      & -25.69393346270375_dp, 0.0_dp, 0.0_dp, &
      & 0.0_dp, 0.0_dp, -154.18974869023643_dp, &
      & -231.5293791760455_dp, 357.6391179106141_dp, 93.40532418362432_dp, &
      & -37.45832313645163_dp, 104.0996495089623_dp, 29.8402934266605_dp, &
      & -43.53345659001114_dp, 96.32455395918828_dp, -39.17726167561544_dp, &
      & -149.72683625798564_dp], &
      & [4, 16], order=[2, 1])

   !> the integrator's state between steps
   type, extends(adaptive_type) :: dop853_type
      !> stage derivatives, one column per stage; column 1 = f(t_old, y_old)
      !> and column 13 = f(t, y) once a step is accepted
      real(dp), allocatable :: k(:, :)
      !> coefficients of the continuous extension, (n, 7)
      real(dp), allocatable :: dense_coefficient(:, :)
      !> the order-3 error estimate (the order-5 one is `estimate`)
      real(dp), allocatable :: estimate_3(:)
      !> f(t, y) must be evaluated before the next step (start, or y changed)
      logical, private :: need_k1 = .true.
      !> dense_coefficient holds the last step's extension
      logical, private :: dense_ready = .false.
   contains
      procedure :: init
      procedure :: restart
      procedure :: begin_step
      procedure :: attempt
      procedure :: end_step
      procedure, nopass :: estimate_order
      procedure :: prepare_dense
      procedure :: dense
      procedure :: name
   end type dop853_type

contains

   pure function name(self)
      class(dop853_type), intent(in) :: self
      character(len=:), allocatable :: name

      name = "dop853"
   end function name

   !> allocate workspace and set the initial state
   subroutine init(self, controller, t0, y0, n_error, atol_tail)
      class(dop853_type), intent(inout) :: self
      !> step-size controller knobs (already validated)
      type(controller_type), intent(in) :: controller
      !> initial time [s]
      real(dp), intent(in) :: t0
      !> initial state
      real(dp), intent(in) :: y0(:)
      !> leading components of y that enter the RMS error norm (the rest are quadratures)
      integer, intent(in) :: n_error
      !> absolute tolerance of the trailing components (e.g. [J] for energies)
      real(dp), intent(in) :: atol_tail
      integer :: n

      n = size(y0)
      call start_adaptive(self, controller, t0, y0, n_error, atol_tail)
      if (allocated(self%k)) deallocate(self%k, self%dense_coefficient, self%estimate_3)
      allocate(self%k(n, n_stage_dense), self%dense_coefficient(n, 7), self%estimate_3(n))
      self%estimate_3 = 0.0_dp
      self%k = 0.0_dp
      call self%restart()
   end subroutine init

   !> forget the derivative at the current point: call after changing y
   subroutine restart(self)
      class(dop853_type), intent(inout) :: self

      self%need_k1 = .true.
      call forget_step_history(self)
   end subroutine restart

   !> order of the error estimate, sets the controller exponent
   pure real(dp) function estimate_order()
      estimate_order = 7.0_dp
   end function estimate_order

   !> f(t, y): evaluated after a start or a restart (with the first step
   !> size), else the last step's (FSAL); the last interpolant is void
   subroutine begin_step(self, system)
      class(dop853_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system

      if (self%need_k1) then
         call system%rhs(self%t, self%y, self%k(:, 1))
         self%stats%n_rhs = self%stats%n_rhs + 1
         if (self%h <= 0.0_dp) self%h = starting_step(self, system, self%k(:, 1), estimate_order(), &
            & self%y_stage, self%k(:, 2))
         self%need_k1 = .false.
      else
         ! FSAL: the last step's f(t, y)
         self%k(:, 1) = self%k(:, n_stage + 1)
      end if
      self%dense_ready = .false.
   end subroutine begin_step

   !> nothing moves: column 13 holds f(t, y) until the next step begins
   subroutine end_step(self, system)
      class(dop853_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
   end subroutine end_step

   !> y + h sum_j a_sj k_j over the stages before s, into y_stage
   subroutine stage_state(self, base, s, h)
      type(dop853_type), intent(inout) :: self
      real(dp), intent(in) :: base(:)
      integer, intent(in) :: s
      real(dp), intent(in) :: h
      integer :: j

      self%y_stage = base
      do j = 1, s - 1
         if (coef_a(s, j) /= 0.0_dp) self%y_stage = self%y_stage + (h*coef_a(s, j))*self%k(:, j)
      end do
   end subroutine stage_state

   !> one trial step of size h from (t, y); leaves y_new in y_stage and
   !> f(t + h, y_new) in column 13
   subroutine attempt(self, system, h, err, finite, solved)
      class(dop853_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
      !> step [s]
      real(dp), intent(in) :: h
      !> scaled error estimate [-]; <= 1 accepts
      real(dp), intent(out) :: err
      !> the trial state and its estimates are finite
      logical, intent(out) :: finite
      !> always: no linear system to solve
      logical, intent(out) :: solved
      integer :: s

      do s = 2, n_stage + 1
         ! row 13 of coef_a holds the weights b: stage 13 is the new point
         call stage_state(self, self%y, s, h)
         call system%rhs(self%t + node_c(s)*h, self%y_stage, self%k(:, s))
      end do
      self%stats%n_rhs = self%stats%n_rhs + n_stage
      err = error_norm_853(self, h)
      finite = self%trial_is_finite(self%estimate) .and. self%trial_is_finite(self%estimate_3)
      solved = .true.
   end subroutine attempt

   !> Hairer's DOP853 estimate: the order-5 difference err5 damped by the
   !> order-3 one, h err5^2 / sqrt(err5^2 + 0.01 err3^2), each in the shared
   !> scaled RMS norm over the state (one running sum, as Hairer's code) and,
   !> if larger, the largest such combination of a trailing quadrature's
   !> scaled errors (there, per component: the shared maximum of each alone
   !> would mix two components)
   function error_norm_853(self, h) result(err)
      type(dop853_type), intent(inout) :: self
      real(dp), intent(in) :: h
      real(dp) :: err
      real(dp) :: sum5, sum3, scale, tail, e5, e3
      integer :: i, j

      associate (est5 => self%estimate, est3 => self%estimate_3)
         do i = 1, size(self%y)
            e5 = 0.0_dp
            e3 = 0.0_dp
            do j = 1, n_stage + 1
               e5 = e5 + error_5(j)*self%k(i, j)
               e3 = e3 + error_3(j)*self%k(i, j)
            end do
            est5(i) = e5
            est3(i) = e3
         end do
         sum5 = self%state_error_sum(est5, noise_5, whole_sum)
         sum3 = self%state_error_sum(est3, noise_3, whole_sum)
         tail = 0.0_dp
         do i = self%n_error + 1, size(self%y)
            scale = self%error_scale(i)
            e5 = est5(i)
            e3 = est3(i)
            if (e5 /= 0.0_dp) tail = max(tail, abs(h)*(e5/scale)**2/sqrt((e5/scale)**2 + 0.01_dp*(e3/scale)**2))
         end do
      end associate
      err = 0.0_dp
      if (sum5 + sum3 > 0.0_dp) err = abs(h)*sum5/sqrt((sum5 + 0.01_dp*sum3)*max(self%n_error, 1))
      err = max(err, tail)
   end function error_norm_853

   !> the three extra stages and the coefficients of the order-7 extension
   !> on the last accepted step (once per step)
   subroutine prepare_dense(self, system)
      class(dop853_type), intent(inout) :: self
      class(ode_system), intent(inout) :: system
      real(dp) :: h
      integer :: s, p

      if (self%dense_ready .or. self%h_done <= 0.0_dp) return
      h = self%h_done
      do s = n_stage + 2, n_stage_dense
         call stage_state(self, self%y_old, s, h)
         call system%rhs(self%t_old + node_c(s)*h, self%y_stage, self%k(:, s))
      end do
      self%stats%n_rhs = self%stats%n_rhs + n_stage_dense - n_stage - 1
      associate (f => self%dense_coefficient, k => self%k)
         f(:, 1) = self%y - self%y_old
         f(:, 2) = h*k(:, 1) - f(:, 1)
         f(:, 3) = 2.0_dp*f(:, 1) - h*(k(:, n_stage + 1) + k(:, 1))
         do p = 1, 4
            f(:, 3 + p) = 0.0_dp
            do s = 1, n_stage_dense
               if (dense_d(p, s) /= 0.0_dp) f(:, 3 + p) = f(:, 3 + p) + (h*dense_d(p, s))*k(:, s)
            end do
         end do
      end associate
      self%dense_ready = .true.
   end subroutine prepare_dense

   !> state at t_out in [t_old, t]: the order-7 extension, in Horner form
   !> y_old + s(f1 + (1-s)(f2 + s(f3 + (1-s)(f4 + s(f5 + (1-s)(f6 + s f7))))))
   subroutine dense(self, t_out, y_out)
      class(dop853_type), intent(in) :: self
      !> output time [s]
      real(dp), intent(in) :: t_out
      !> interpolated state
      real(dp), intent(out) :: y_out(:)
      real(dp) :: s, s1, h

      h = self%h_done
      if (h <= 0.0_dp) then
         y_out = self%y
         return
      end if
      s = (t_out - self%t_old)/h
      s1 = 1.0_dp - s
      if (.not. self%dense_ready) then
         ! not reached from pynet_simulation, which prepares every step it
         ! interpolates; a caller that does not gets the cubic Hermite (order 3)
         call hermite_dense(self, self%k(:, 1), self%k(:, n_stage + 1), t_out, y_out)
         return
      end if
      associate (f => self%dense_coefficient)
         y_out = self%y_old + s*(f(:, 1) + s1*(f(:, 2) + s*(f(:, 3) + s1*(f(:, 4) + s*(f(:, 5) &
            & + s1*(f(:, 6) + s*f(:, 7)))))))
      end associate
   end subroutine dense
end module pynet_dop853
