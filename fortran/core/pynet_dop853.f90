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
   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite
   implicit none
   private
   public :: dop853_type

   !> stages of a step (the 13th is f at the new point, the next step's first)
   integer, parameter :: n_stage = 12
   !> stages with those of the dense output
   integer, parameter :: n_stage_dense = 16

   ! The published DOP853 coefficients (Hairer's dop853.f, with the digits
   ! of jacobwilliams/dop853), named as there: nodes c_i, stage coefficients
   ! a_ij (zero ones omitted), weights b_i of the order-8 solution (the new
   ! point is stage 13: c12 = c13 = 1), bhh_i of the order-3 one, er_i the
   ! differences to the order-5 one, and d_pj of the order-7 extension.
   !> nodes
   real(dp), parameter :: c2 = 0.526001519587677318785587544488e-1_dp, c3 = 0.789002279381515978178381316732e-1_dp, &
      & c4 = 0.118350341907227396726757197510_dp, c5 = 0.281649658092772603273242802490_dp, &
      & c6 = 0.333333333333333333333333333333_dp, c7 = 0.25_dp, &
      & c8 = 0.307692307692307692307692307692_dp, c9 = 0.651282051282051282051282051282_dp, &
      & c10 = 0.6_dp, c11 = 0.857142857142857142857142857142_dp, &
      & c14 = 0.1_dp, c15 = 0.2_dp, &
      & c16 = 0.777777777777777777777777777778_dp
   !> stage coefficients, stage by stage
   real(dp), parameter :: a21 = 5.26001519587677318785587544488e-2_dp
   real(dp), parameter :: a31 = 1.97250569845378994544595329183e-2_dp, a32 = 5.91751709536136983633785987549e-2_dp
   real(dp), parameter :: a41 = 2.95875854768068491816892993775e-2_dp, a43 = 8.87627564304205475450678981324e-2_dp
   real(dp), parameter :: a51 = 2.41365134159266685502369798665e-1_dp, a53 = -8.84549479328286085344864962717e-1_dp, &
      & a54 = 9.24834003261792003115737966543e-1_dp
   real(dp), parameter :: a61 = 3.7037037037037037037037037037e-2_dp, a64 = 1.70828608729473871279604482173e-1_dp, &
      & a65 = 1.25467687566822425016691814123e-1_dp
   real(dp), parameter :: a71 = 3.7109375e-2_dp, a74 = 1.70252211019544039314978060272e-1_dp, &
      & a75 = 6.02165389804559606850219397283e-2_dp, a76 = -1.7578125e-2_dp
   real(dp), parameter :: a81 = 3.70920001185047927108779319836e-2_dp, a84 = 1.70383925712239993810214054705e-1_dp, &
      & a85 = 1.07262030446373284651809199168e-1_dp, a86 = -1.53194377486244017527936158236e-2_dp, &
      & a87 = 8.27378916381402288758473766002e-3_dp
   real(dp), parameter :: a91 = 6.24110958716075717114429577812e-1_dp, a94 = -3.36089262944694129406857109825_dp, &
      & a95 = -8.68219346841726006818189891453e-1_dp, a96 = 2.75920996994467083049415600797e1_dp, &
      & a97 = 2.01540675504778934086186788979e1_dp, a98 = -4.34898841810699588477366255144e1_dp
   real(dp), parameter :: a101 = 4.77662536438264365890433908527e-1_dp, a104 = -2.48811461997166764192642586468_dp, &
      & a105 = -5.90290826836842996371446475743e-1_dp, a106 = 2.12300514481811942347288949897e1_dp, &
      & a107 = 1.52792336328824235832596922938e1_dp, a108 = -3.32882109689848629194453265587e1_dp, &
      & a109 = -2.03312017085086261358222928593e-2_dp
   real(dp), parameter :: a111 = -9.3714243008598732571704021658e-1_dp, a114 = 5.18637242884406370830023853209_dp, &
      & a115 = 1.09143734899672957818500254654_dp, a116 = -8.14978701074692612513997267357_dp, &
      & a117 = -1.85200656599969598641566180701e1_dp, a118 = 2.27394870993505042818970056734e1_dp, &
      & a119 = 2.49360555267965238987089396762_dp, a1110 = -3.0467644718982195003823669022_dp
   real(dp), parameter :: a121 = 2.27331014751653820792359768449_dp, a124 = -1.05344954667372501984066689879e1_dp, &
      & a125 = -2.00087205822486249909675718444_dp, a126 = -1.79589318631187989172765950534e1_dp, &
      & a127 = 2.79488845294199600508499808837e1_dp, a128 = -2.85899827713502369474065508674_dp, &
      & a129 = -8.87285693353062954433549289258_dp, a1210 = 1.23605671757943030647266201528e1_dp, &
      & a1211 = 6.43392746015763530355970484046e-1_dp
   real(dp), parameter :: a141 = 5.61675022830479523392909219681e-2_dp, a147 = 2.53500210216624811088794765333e-1_dp, &
      & a148 = -2.46239037470802489917441475441e-1_dp, a149 = -1.24191423263816360469010140626e-1_dp, &
      & a1410 = 1.5329179827876569731206322685e-1_dp, a1411 = 8.20105229563468988491666602057e-3_dp, &
      & a1412 = 7.56789766054569976138603589584e-3_dp, a1413 = -8.298e-3_dp
   real(dp), parameter :: a151 = 3.18346481635021405060768473261e-2_dp, a156 = 2.83009096723667755288322961402e-2_dp, &
      & a157 = 5.35419883074385676223797384372e-2_dp, a158 = -5.49237485713909884646569340306e-2_dp, &
      & a1511 = -1.08347328697249322858509316994e-4_dp, a1512 = 3.82571090835658412954920192323e-4_dp, &
      & a1513 = -3.40465008687404560802977114492e-4_dp, a1514 = 1.41312443674632500278074618366e-1_dp
   real(dp), parameter :: a161 = -4.28896301583791923408573538692e-1_dp, a166 = -4.69762141536116384314449447206_dp, &
      & a167 = 7.68342119606259904184240953878_dp, a168 = 4.06898981839711007970213554331_dp, &
      & a169 = 3.56727187455281109270669543021e-1_dp, a1613 = -1.39902416515901462129418009734e-3_dp, &
      & a1614 = 2.9475147891527723389556272149_dp, a1615 = -9.15095847217987001081870187138_dp
   !> weights of the order-8 solution (stage 13)
   real(dp), parameter :: b1 = 5.42937341165687622380535766363e-2_dp, b6 = 4.45031289275240888144113950566_dp, &
      & b7 = 1.89151789931450038304281599044_dp, b8 = -5.8012039600105847814672114227_dp, &
      & b9 = 3.1116436695781989440891606237e-1_dp, b10 = -1.52160949662516078556178806805e-1_dp, &
      & b11 = 2.01365400804030348374776537501e-1_dp, b12 = 4.47106157277725905176885569043e-2_dp
   !> weights of the order-3 solution that differ from b
   real(dp), parameter :: bhh1 = 0.244094488188976377952755905512_dp, bhh2 = 0.733846688281611857341361741547_dp, &
      & bhh3 = 0.220588235294117647058823529412e-1_dp
   !> the order-3 difference b - bhh at the stages where they differ (elsewhere b)
   real(dp), parameter :: er3_1 = b1 - bhh1, er3_9 = b9 - bhh2, er3_12 = b12 - bhh3
   !> differences to the order-5 solution
   real(dp), parameter :: er1 = 0.1312004499419488073250102996e-1_dp, er6 = -0.1225156446376204440720569753e1_dp, &
      & er7 = -0.4957589496572501915214079952_dp, er8 = 0.1664377182454986536961530415e1_dp, &
      & er9 = -0.3503288487499736816886487290_dp, er10 = 0.3341791187130174790297318841_dp, &
      & er11 = 0.8192320648511571246570742613e-1_dp, er12 = -0.2235530786388629525884427845e-1_dp
   !> what rounding of size 1 in every stage can put into each estimate
   real(dp), parameter :: noise_5 = abs(er1) + abs(er6) + abs(er7) + abs(er8) + abs(er9) + abs(er10) &
      & + abs(er11) + abs(er12)
   real(dp), parameter :: noise_3 = abs(er3_1) + abs(b6) + abs(b7) + abs(b8) + abs(er3_9) + abs(b10) &
      & + abs(b11) + abs(er3_12)
   !> continuous extension
   real(dp), parameter :: d41 = -0.84289382761090128651353491142e1_dp, d46 = 0.56671495351937776962531783590_dp, &
      & d47 = -0.30689499459498916912797304727e1_dp, d48 = 0.23846676565120698287728149680e1_dp, &
      & d49 = 0.21170345824450282767155149946e1_dp, d410 = -0.87139158377797299206789907490_dp, &
      & d411 = 0.22404374302607882758541771650e1_dp, d412 = 0.63157877876946881815570249290_dp, &
      & d413 = -0.88990336451333310820698117400e-1_dp, d414 = 0.18148505520854727256656404962e2_dp, &
      & d415 = -0.91946323924783554000451984436e1_dp, d416 = -0.44360363875948939664310572000e1_dp
   real(dp), parameter :: d51 = 0.10427508642579134603413151009e2_dp, d56 = 0.24228349177525818288430175319e3_dp, &
      & d57 = 0.16520045171727028198505394887e3_dp, d58 = -0.37454675472269020279518312152e3_dp, &
      & d59 = -0.22113666853125306036270938578e2_dp, d510 = 0.77334326684722638389603898808e1_dp, &
      & d511 = -0.30674084731089398182061213626e2_dp, d512 = -0.93321305264302278729567221706e1_dp, &
      & d513 = 0.15697238121770843886131091075e2_dp, d514 = -0.31139403219565177677282850411e2_dp, &
      & d515 = -0.93529243588444783865713862664e1_dp, d516 = 0.35816841486394083752465898540e2_dp
   real(dp), parameter :: d61 = 0.19985053242002433820987653617e2_dp, d66 = -0.38703730874935176555105901742e3_dp, &
      & d67 = -0.18917813819516756882830838328e3_dp, d68 = 0.52780815920542364900561016686e3_dp, &
      & d69 = -0.11573902539959630126141871134e2_dp, d610 = 0.68812326946963000169666922661e1_dp, &
      & d611 = -0.10006050966910838403183860980e1_dp, d612 = 0.77771377980534432092869265740_dp, &
      & d613 = -0.27782057523535084065932004339e1_dp, d614 = -0.60196695231264120758267380846e2_dp, &
      & d615 = 0.84320405506677161018159903784e2_dp, d616 = 0.11992291136182789328035130030e2_dp
   real(dp), parameter :: d71 = -0.25693933462703749003312586129e2_dp, d76 = -0.15418974869023643374053993627e3_dp, &
      & d77 = -0.23152937917604549567536039109e3_dp, d78 = 0.35763911791061412378285349910e3_dp, &
      & d79 = 0.93405324183624310003907691704e2_dp, d710 = -0.37458323136451633156875139351e2_dp, &
      & d711 = 0.10409964950896230045147246184e3_dp, d712 = 0.29840293426660503123344363579e2_dp, &
      & d713 = -0.43533456590011143754432175058e2_dp, d714 = 0.96324553959188282948394950600e2_dp, &
      & d715 = -0.39177261675615439165231486172e2_dp, d716 = -0.14972683625798562581422125276e3_dp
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

      ! each stage state from y and the earlier stages, in the order of the
      ! tableau's rows (the order its sums have always been formed in)
      associate (y => self%y, ys => self%y_stage, k => self%k, t => self%t)
         ys = y + (h*a21)*k(:, 1)
         call system%rhs(t + c2*h, ys, k(:, 2))
         ys = y + (h*a31)*k(:, 1) + (h*a32)*k(:, 2)
         call system%rhs(t + c3*h, ys, k(:, 3))
         ys = y + (h*a41)*k(:, 1) + (h*a43)*k(:, 3)
         call system%rhs(t + c4*h, ys, k(:, 4))
         ys = y + (h*a51)*k(:, 1) + (h*a53)*k(:, 3) + (h*a54)*k(:, 4)
         call system%rhs(t + c5*h, ys, k(:, 5))
         ys = y + (h*a61)*k(:, 1) + (h*a64)*k(:, 4) + (h*a65)*k(:, 5)
         call system%rhs(t + c6*h, ys, k(:, 6))
         ys = y + (h*a71)*k(:, 1) + (h*a74)*k(:, 4) + (h*a75)*k(:, 5) + (h*a76)*k(:, 6)
         call system%rhs(t + c7*h, ys, k(:, 7))
         ys = y + (h*a81)*k(:, 1) + (h*a84)*k(:, 4) + (h*a85)*k(:, 5) + (h*a86)*k(:, 6) + (h*a87)*k(:, 7)
         call system%rhs(t + c8*h, ys, k(:, 8))
         ys = y + (h*a91)*k(:, 1) + (h*a94)*k(:, 4) + (h*a95)*k(:, 5) + (h*a96)*k(:, 6) + (h*a97)*k(:, 7) &
            & + (h*a98)*k(:, 8)
         call system%rhs(t + c9*h, ys, k(:, 9))
         ys = y + (h*a101)*k(:, 1) + (h*a104)*k(:, 4) + (h*a105)*k(:, 5) + (h*a106)*k(:, 6) + (h*a107)*k(:, 7) &
            & + (h*a108)*k(:, 8) + (h*a109)*k(:, 9)
         call system%rhs(t + c10*h, ys, k(:, 10))
         ys = y + (h*a111)*k(:, 1) + (h*a114)*k(:, 4) + (h*a115)*k(:, 5) + (h*a116)*k(:, 6) + (h*a117)*k(:, 7) &
            & + (h*a118)*k(:, 8) + (h*a119)*k(:, 9) + (h*a1110)*k(:, 10)
         call system%rhs(t + c11*h, ys, k(:, 11))
         ys = y + (h*a121)*k(:, 1) + (h*a124)*k(:, 4) + (h*a125)*k(:, 5) + (h*a126)*k(:, 6) + (h*a127)*k(:, 7) &
            & + (h*a128)*k(:, 8) + (h*a129)*k(:, 9) + (h*a1210)*k(:, 10) + (h*a1211)*k(:, 11)
         call system%rhs(t + h, ys, k(:, 12))
         ! the new point (stage 13, c13 = 1): the order-8 solution
         ys = y + (h*b1)*k(:, 1) + (h*b6)*k(:, 6) + (h*b7)*k(:, 7) + (h*b8)*k(:, 8) + (h*b9)*k(:, 9) &
            & + (h*b10)*k(:, 10) + (h*b11)*k(:, 11) + (h*b12)*k(:, 12)
         call system%rhs(t + h, ys, k(:, 13))
      end associate
      self%stats%n_rhs = self%stats%n_rhs + n_stage
      err = error_norm_853(self, h)
      finite = self%trial_is_finite(self%estimate) .and. self%trial_is_finite(self%estimate_3) &
         & .and. stages_finite(self)
      solved = .true.
   end subroutine attempt

   !> every stage derivative of the trial is finite, f at the new point (the
   !> next step's first) included: it enters neither estimate nor the new
   !> state, and neither do stages 2-5 (zero weights), so the shared rule
   !> alone would let a NaN there through
   pure logical function stages_finite(self)
      type(dop853_type), intent(in) :: self
      integer :: i, s

      stages_finite = .true.
      do s = 1, n_stage + 1
         do i = 1, size(self%k, 1)
            if (.not. ieee_is_finite(self%k(i, s))) then
               stages_finite = .false.
               return
            end if
         end do
      end do
   end function stages_finite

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
      integer :: i

      associate (est5 => self%estimate, est3 => self%estimate_3)
         associate (k => self%k)
            do i = 1, size(self%y)
               est5(i) = er1*k(i, 1) + er6*k(i, 6) + er7*k(i, 7) + er8*k(i, 8) + er9*k(i, 9) &
                  & + er10*k(i, 10) + er11*k(i, 11) + er12*k(i, 12)
               est3(i) = er3_1*k(i, 1) + b6*k(i, 6) + b7*k(i, 7) + b8*k(i, 8) + er3_9*k(i, 9) &
                  & + b10*k(i, 10) + b11*k(i, 11) + er3_12*k(i, 12)
            end do
         end associate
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

      if (self%dense_ready .or. self%h_done <= 0.0_dp) return
      h = self%h_done
      associate (yo => self%y_old, ys => self%y_stage, k => self%k, t => self%t_old, f => self%dense_coefficient)
         ys = yo + (h*a141)*k(:, 1) + (h*a147)*k(:, 7) + (h*a148)*k(:, 8) + (h*a149)*k(:, 9) &
            & + (h*a1410)*k(:, 10) + (h*a1411)*k(:, 11) + (h*a1412)*k(:, 12) + (h*a1413)*k(:, 13)
         call system%rhs(t + c14*h, ys, k(:, 14))
         ys = yo + (h*a151)*k(:, 1) + (h*a156)*k(:, 6) + (h*a157)*k(:, 7) + (h*a158)*k(:, 8) &
            & + (h*a1511)*k(:, 11) + (h*a1512)*k(:, 12) + (h*a1513)*k(:, 13) + (h*a1514)*k(:, 14)
         call system%rhs(t + c15*h, ys, k(:, 15))
         ys = yo + (h*a161)*k(:, 1) + (h*a166)*k(:, 6) + (h*a167)*k(:, 7) + (h*a168)*k(:, 8) &
            & + (h*a169)*k(:, 9) + (h*a1613)*k(:, 13) + (h*a1614)*k(:, 14) + (h*a1615)*k(:, 15)
         call system%rhs(t + c16*h, ys, k(:, 16))
         self%stats%n_rhs = self%stats%n_rhs + n_stage_dense - n_stage - 1
         f(:, 1) = self%y - yo
         f(:, 2) = h*k(:, 1) - f(:, 1)
         f(:, 3) = 2.0_dp*f(:, 1) - h*(k(:, n_stage + 1) + k(:, 1))
         ! each sum from +0, as it has always been formed (a -0 first term gives +0)
         f(:, 4) = 0.0_dp + (h*d41)*k(:, 1) + (h*d46)*k(:, 6) + (h*d47)*k(:, 7) + (h*d48)*k(:, 8) &
            & + (h*d49)*k(:, 9) + (h*d410)*k(:, 10) + (h*d411)*k(:, 11) + (h*d412)*k(:, 12) &
            & + (h*d413)*k(:, 13) + (h*d414)*k(:, 14) + (h*d415)*k(:, 15) + (h*d416)*k(:, 16)
         f(:, 5) = 0.0_dp + (h*d51)*k(:, 1) + (h*d56)*k(:, 6) + (h*d57)*k(:, 7) + (h*d58)*k(:, 8) &
            & + (h*d59)*k(:, 9) + (h*d510)*k(:, 10) + (h*d511)*k(:, 11) + (h*d512)*k(:, 12) &
            & + (h*d513)*k(:, 13) + (h*d514)*k(:, 14) + (h*d515)*k(:, 15) + (h*d516)*k(:, 16)
         f(:, 6) = 0.0_dp + (h*d61)*k(:, 1) + (h*d66)*k(:, 6) + (h*d67)*k(:, 7) + (h*d68)*k(:, 8) &
            & + (h*d69)*k(:, 9) + (h*d610)*k(:, 10) + (h*d611)*k(:, 11) + (h*d612)*k(:, 12) &
            & + (h*d613)*k(:, 13) + (h*d614)*k(:, 14) + (h*d615)*k(:, 15) + (h*d616)*k(:, 16)
         f(:, 7) = 0.0_dp + (h*d71)*k(:, 1) + (h*d76)*k(:, 6) + (h*d77)*k(:, 7) + (h*d78)*k(:, 8) &
            & + (h*d79)*k(:, 9) + (h*d710)*k(:, 10) + (h*d711)*k(:, 11) + (h*d712)*k(:, 12) &
            & + (h*d713)*k(:, 13) + (h*d714)*k(:, 14) + (h*d715)*k(:, 15) + (h*d716)*k(:, 16)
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
