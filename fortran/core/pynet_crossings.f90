!> The crossing detector of runs without contact (SPEC §8): after each
!> step, the element pairs (sharing no node) whose chords passed through
!> each other while the nodes moved linearly from the step's start to its
!> end. It tells the user of a contact-free run whether contact would have
!> mattered (&output crossings; off by default until its cost in the
!> canister's bundle is small: docs/contact.md), so a step must stay cheap
!> against the right-hand side and allocate nothing.
!>
!> Candidates come from a Verlet list of reach 0 built at a step's start
!> (positions P0) with a skin of several steps' motion: a pair can meet
!> within a step only if it is listed while no node of either element is
!> more than half the skin from where the list was built (the motion all
!> nodes share left out), which is checked at both ends of each step.
!>
!> Movers. In a deployment a few nodes (the bullets, the net's edge) move
!> far faster than the rest, and a list rebuilt whenever the fastest node
!> leaves its skin was rebuilt every 30 steps, at about 9 RHS a build:
!> some 30 % of a Verlet step on the 99 x 99 net. Instead, the nodes past
!> half the skin at either end of a step are movers, and the elements with
!> a mover node are tested apart: the list's pairs of two elements without
!> movers are complete as before; a mover element's partners among the
!> others are those whose boxes at P0 come within half the skin of the
!> mover's sweep over the step (in P0's frame), found from the build's
!> grid (contact_pairs%near); two mover elements are a candidate when their
!> boxes over the step overlap. The list is rebuilt once the mover
!> elements' queries since the build have cost about a build
!> (mover_work), or when a step has more than mover_limit of them, so
!> that a handful of fast nodes cost a few queries a step and a net on the
!> move as a whole is rebuilt as before.
!>
!> Skin: a larger one lists more pairs (more tests a step) and lasts more
!> steps (fewer builds), so the skin, in steps of motion, adapts to
!> balance the two: at each build, the work of the builds since the last
!> one per step (build_tests pair tests an element) against the pair
!> tests made per step; the skin doubles when the builds cost more than
!> twice the tests and halves when they cost less than half. (A rule on
!> the pairs per element alone held the skin at 8 steps on the 56 m
!> one-step net's equivalent deployment, 0.22 pairs an element, with a
!> build every 5 steps costing 5 times the tests: 9.5 s of CPU over 4 s
!> against 7.2 s with this rule. There most builds are forced by movers,
!> 11,447 of 12,104, and a fixed skin of 32 or 128 steps costs more, 8.6
!> and 15.3 s: the dense bundle lists too many pairs.) The count is exact for any skin;
!> only the cost changes, and the skin follows counts, not clocks, so runs
!> stay deterministic. A step whose motion exceeds a tenth of the mean chord
!> length (2.5 motions above a quarter chord) gets a list of its own from
!> the elements' swept boxes instead.
!>
!> Storage: setup sizes everything from the mesh (the list for 4 pairs per
!> element, or every pair of a small net: contact_pairs%reserve; the mover
!> workspace and the crossings' fractions one per element), so that steps
!> allocate nothing unless a step's list or its crossings outgrow that;
!> then they grow by doubling and are kept.
!>
!> A run with contact keeps a pair list of its own (reach = thickness > 0):
!> count_step may be given it, and then tests that list's pairs, building
!> none of its own, whenever both ends of the step pass its rebuild test.
!> Every position between them passes it too (needs_rebuild), so every
!> pair that meets within the step came within the reach and is listed.
module pynet_crossings
   use pynet_kinds, only : dp
   use pynet_segments, only : crossed_in_step
   use pynet_contact_pairs, only : contact_pairs
   implicit none
   private
   public :: crossing_detector

   !> the skin, in units of the largest node displacement of the step that
   !> asked for a rebuild (the list then lasts about half as many such
   !> steps): its first value and its range
   real(dp), parameter :: first_skin_steps = 8.0_dp, least_skin_steps = 4.0_dp, most_skin_steps = 128.0_dp
   !> the largest skin, in units of the mean chord length: a skin that stays
   !> below the elements' spacing keeps a net's list short (a large step of an
   !> adaptive method would otherwise list every pair of a compact net and
   !> grow the list past its reserve). Half a chord: on bench_core's
   !> deployment at 0.05 s (41 mm chords) the list of 0.25 chord was rebuilt
   !> 32 times in 400 steps, of 0.5 chord 18 times, with 44 and 52 pairs
   !> (bench/README.md, contact_cost)
   real(dp), parameter :: most_skin_lengths = 0.5_dp
   !> a step moving nodes more than swept_lengths/2.5 of the mean chord
   !> length gets a list of its own from the swept boxes
   real(dp), parameter :: swept_lengths = 0.25_dp
   !> a build's cost per element, in pair tests (bench/contact_cost.py: a
   !> build 120-320 ns an element, a pair's test about 60 ns)
   real(dp), parameter :: build_tests = 4.0_dp

   !> a step with more mover elements than this share of the elements
   !> (at least least_mover_limit) rebuilds the list: its queries would cost
   !> more than the build
   real(dp), parameter :: mover_limit_share = 1.0_dp/64
   integer, parameter :: least_mover_limit = 16
   !> about this many nodes give the shared motion of find_movers
   integer, parameter :: sample_nodes = 256
   !> a mover element's query costs about as much as building the list for
   !> this many elements (bench/contact_cost.py: a build ~120 ns an element,
   !> a query ~1 us); the list is rebuilt once the queries since the build
   !> have cost one build
   real(dp), parameter :: query_elements = 8.0_dp

   !> crossings of a net's elements, counted step by step
   type :: crossing_detector
      !> end nodes of each element, (2, n_element)
      integer, allocatable :: element_node(:, :)
      !> the candidate pairs
      type(contact_pairs) :: pairs
      !> crossings counted since the start of the run
      integer :: total = 0
      !> the current skin, in steps of motion
      real(dp) :: skin_steps = first_skin_steps
      !> whether the last count_step tested the list it was given rather
      !> than its own
      logical :: counted_listed = .false.
      !> the fraction of the step at each crossing of the last count_step
      !> [-] (1:n_fractions), in the order found
      real(dp), allocatable :: fraction(:)
      integer :: n_fractions = 0
      !> mover elements since the last build, summed over the steps
      integer :: mover_work = 0
      !> the elements taking part (set_active)
      integer :: n_active = 0
      !> steps and pairs tested (the list's and the movers' queries) since the last build
      integer :: steps_since_build = 0
      real(dp) :: tests_since_build = 0.0_dp
      !> steps whose movers were tested apart, since setup
      integer :: n_mover_steps = 0
      !> the elements at each node: node_element(node_first(i):node_first(i + 1) - 1)
      integer, allocatable, private :: node_first(:), node_element(:)
      !> workspace: whether an element is a mover this step, the mover
      !> elements (1:n_movers), the partners a query found
      logical, allocatable, private :: is_mover(:)
      integer, allocatable, private :: mover(:), partner(:)
      integer, private :: n_movers = 0
      !> the shared motion left out at the step's start and end [m]
      real(dp), private :: mover_centre_start(3) = 0.0_dp, mover_centre_end(3) = 0.0_dp
      !> whether the last count_step tested its end with find_movers (at mover_centre_end)
      logical, private :: end_tested = .false.
      !> per node: 1 until it is a mover since the build, then 0
      real(dp), allocatable, private :: still(:)
   contains
      procedure :: setup
      procedure :: set_active
      procedure :: count_step
   end type crossing_detector

contains

   subroutine setup(self, element_node, n_node)
      class(crossing_detector), intent(inout) :: self
      !> end nodes of each element, (2, n_element)
      integer, intent(in) :: element_node(:, :)
      !> number of nodes; default: the largest node number of an element
      integer, intent(in), optional :: n_node
      integer :: nodes, m, e, k, i

      self%element_node = element_node
      self%pairs = contact_pairs()
      self%total = 0
      self%skin_steps = first_skin_steps
      self%mover_work = 0
      self%steps_since_build = 0
      self%tests_since_build = 0.0_dp
      self%n_active = size(element_node, 2)
      self%n_mover_steps = 0
      self%n_fractions = 0
      self%end_tested = .false.
      m = size(element_node, 2)
      nodes = 0
      if (m > 0) nodes = maxval(element_node)
      if (present(n_node)) nodes = max(n_node, nodes)
      ! everything the steps use, now
      call self%pairs%reserve(nodes, m)
      self%fraction = [(0.0_dp, k = 1, max(64, m))]
      self%is_mover = [(.false., k = 1, m)]
      self%still = [(1.0_dp, k = 1, nodes)]
      self%n_movers = 0
      self%mover = [(0, k = 1, m)]
      self%partner = [(0, k = 1, m)]
      ! node -> elements, by a counting sort of the ends
      self%node_first = [(0, i = 1, nodes + 1)]
      do e = 1, m
         do k = 1, 2
            self%node_first(element_node(k, e) + 1) = self%node_first(element_node(k, e) + 1) + 1
         end do
      end do
      self%node_first(1) = 1
      do i = 2, nodes + 1
         self%node_first(i) = self%node_first(i) + self%node_first(i - 1)
      end do
      self%node_element = [(0, k = 1, 2*m)]
      do e = 1, m
         do k = 1, 2
            i = element_node(k, e)
            self%node_element(self%node_first(i)) = e
            self%node_first(i) = self%node_first(i) + 1
         end do
      end do
      do i = nodes + 1, 2, -1
         self%node_first(i) = self%node_first(i - 1)
      end do
      self%node_first(1) = 1
   end subroutine setup

   !> which elements take part; the list is rebuilt at the next step
   subroutine set_active(self, active)
      class(crossing_detector), intent(inout) :: self
      !> one per element
      logical, intent(in) :: active(:)

      call self%pairs%set_active(active)
      self%n_active = count(active)
   end subroutine set_active

   !> the crossings of the step from x_start to x_end; added to the total,
   !> and their fractions of the step in `fraction`
   function count_step(self, n, x_start, x_end, listed, continues) result(crossings)
      class(crossing_detector), intent(inout) :: self
      !> number of nodes
      integer, intent(in) :: n
      !> node positions at the step's start and end [m], (3, n) (the leading
      !> part of a state vector may be passed)
      real(dp), intent(in) :: x_start(3, n), x_end(3, n)
      !> a pair list of the same elements, with the same ones taking part
      !> (contact's), used instead of the detector's own when it holds for
      !> both ends of the step
      type(contact_pairs), intent(in), optional :: listed
      !> x_start is the x_end of the last call (a run's steps in turn,
      !> none taken back or cut by an event since); default: no
      logical, intent(in), optional :: continues
      integer :: crossings
      logical :: swept, continued

      continued = .false.
      if (present(continues)) continued = continues .and. self%end_tested
      self%end_tested = .false.

      self%n_fractions = 0
      self%counted_listed = .false.
      if (present(listed)) then
         if (.not. (listed%needs_rebuild(x_start) .or. listed%needs_rebuild(x_end))) then
            call test_listed(self, listed, x_start, x_end, .false.)
            crossings = self%n_fractions
            self%total = self%total + crossings
            self%counted_listed = .true.
            return
         end if
      end if
      swept = .false.
      if (self%pairs%valid) then
         call find_movers(self, n, x_start, x_end, continued)
         self%end_tested = .true.
         if (self%n_movers > mover_limit(self) &
            & .or. query_elements*(self%mover_work + self%n_movers) > size(self%element_node, 2)) then
            call rebuild(self, n, x_start, x_end, swept)
            ! its end holds the list by the skin, not by a test of find_movers
            self%end_tested = .false.
         end if
      else
         call rebuild(self, n, x_start, x_end, swept)
      end if
      ! a list just built holds to the step's end (skin >= 2.5 motions) or is
      ! the step's own, and has no movers
      call test_listed(self, self%pairs, x_start, x_end, self%n_movers > 0)
      self%steps_since_build = self%steps_since_build + 1
      self%tests_since_build = self%tests_since_build + self%pairs%n_pairs + query_elements*self%n_movers
      if (self%n_movers > 0) then
         self%mover_work = self%mover_work + self%n_movers
         self%n_mover_steps = self%n_mover_steps + 1
         call test_movers(self, n, x_start, x_end)
      end if
      crossings = self%n_fractions
      self%total = self%total + crossings
   end function count_step

   !> a new list for the step from x_start: from a skin of several steps'
   !> motion, or the step's own swept boxes when it moves nodes far
   subroutine rebuild(self, n, x_start, x_end, swept)
      type(crossing_detector), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: x_start(3, n), x_end(3, n)
      !> the list is the step's own (swept boxes)
      logical, intent(out) :: swept
      real(dp) :: motion, low(3), high(3), d(3), largest, build_work, test_work, mean_length, skin
      integer :: p, i

      ! the step's motion as needs_rebuild measures it (the shared part left out)
      low = huge(1.0_dp)
      high = -huge(1.0_dp)
      largest = 0.0_dp
      do i = 1, n
         d = x_end(:, i) - x_start(:, i)
         low = min(low, d)
         high = max(high, d)
         largest = max(largest, d(1)**2 + d(2)**2 + d(3)**2)
      end do
      motion = sqrt(min(largest, sum((0.5_dp*(high - low))**2)))
      ! no movers at the build
      self%still = 1.0_dp
      call clear_movers(self)
      mean_length = 0.0_dp
      do p = 1, size(self%element_node, 2)
         mean_length = mean_length + norm2(x_start(:, self%element_node(2, p)) - x_start(:, self%element_node(1, p)))
      end do
      mean_length = mean_length/max(size(self%element_node, 2), 1)
      self%mover_work = 0
      swept = 2.5_dp*motion > swept_lengths*mean_length
      if (swept) then
         ! a step that moves nodes this far (an adaptive method's step
         ! over a slack net): a skin of the motion would list nearly every
         ! pair; each element's own sweep lists far fewer, for this step
         call self%pairs%build_swept(x_start, x_end, self%element_node)
      else
         if (self%steps_since_build > 0) then
            build_work = build_tests*self%n_active/self%steps_since_build
            test_work = self%tests_since_build/self%steps_since_build
            if (build_work > 2*test_work) then
               self%skin_steps = min(most_skin_steps, 2*self%skin_steps)
            else if (build_work < 0.5_dp*test_work) then
               self%skin_steps = max(least_skin_steps, 0.5_dp*self%skin_steps)
            end if
         end if
         ! at least twice this step's motion, or the list would not hold to its end
         skin = max(min(self%skin_steps*motion, most_skin_lengths*mean_length), 2.5_dp*motion, tiny(1.0_dp))
         call self%pairs%build(x_start, self%element_node, 0.0_dp, skin)
      end if
      self%steps_since_build = 0
      self%tests_since_build = 0.0_dp
   end subroutine rebuild

   !> the movers of the step: the nodes more than half the skin from where
   !> the list was built, at the step's start or end, the shared motion
   !> left out (one translation for all nodes at each end, linear between:
   !> a node within the bound at both ends is within it all step); their
   !> elements into mover(1:n_movers), flagged in is_mover. A node stays a
   !> mover until the next build (a mover that is not one is safe: its
   !> elements are tested apart), so that a step's pass only counts the
   !> new ones, a loop without branches that vectorises; the rare step with
   !> new movers looks for them in a second pass.
   !> Any translation keeps the list valid; the one that makes the fewest
   !> movers follows the many nodes, not the few fast ones (the centre of
   !> the displacements' box, needs_rebuild's, moves half the way of a
   !> deployment's bullets, moving down and out, and made every node a
   !> mover): the mean displacement of a sample of the nodes.
   subroutine find_movers(self, n, x_start, x_end, continues)
      type(crossing_detector), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: x_start(3, n), x_end(3, n)
      !> x_start is the x_end of the last call, which tested it: the start
      !> needs no test again (its movers are movers still)
      logical, intent(in) :: continues
      real(dp) :: limit, centre_start(3), centre_end(3), d(3)
      integer :: nodes, i, k, e, n_new

      ! the nodes of no element (past the last one of any) move no element
      nodes = min(n, size(self%node_first) - 1)
      limit = (0.5_dp*self%pairs%skin)**2
      associate (at_build => self%pairs%position_at_build, still => self%still)
         if (continues) then
            centre_start = self%mover_centre_end
         else
            centre_start = sampled_mean(nodes, x_start, at_build)
         end if
         centre_end = sampled_mean(nodes, x_end, at_build)
         self%mover_centre_start = centre_start
         self%mover_centre_end = centre_end
         n_new = count_new_movers(nodes, x_end, at_build, still, centre_end, limit)
         if (.not. continues) n_new = n_new + count_new_movers(nodes, x_start, at_build, still, centre_start, limit)
         if (n_new == 0) return
         do i = 1, nodes
            if (still(i) == 0.0_dp) cycle
            d = x_end(:, i) - at_build(:, i) - centre_end
            if (d(1)**2 + d(2)**2 + d(3)**2 <= limit) then
               if (continues) cycle
               d = x_start(:, i) - at_build(:, i) - centre_start
               if (d(1)**2 + d(2)**2 + d(3)**2 <= limit) cycle
            end if
            still(i) = 0.0_dp
            do k = self%node_first(i), self%node_first(i + 1) - 1
               e = self%node_element(k)
               if (self%is_mover(e)) cycle
               if (allocated(self%pairs%active)) then
                  if (.not. self%pairs%active(e)) cycle
               end if
               self%is_mover(e) = .true.
               self%n_movers = self%n_movers + 1
               self%mover(self%n_movers) = e
            end do
         end do
      end associate
   end subroutine find_movers

   !> the mean displacement from at_build of every (nodes/sample_nodes)-th node [m]
   pure function sampled_mean(nodes, x, at_build) result(mean)
      integer, intent(in) :: nodes
      real(dp), intent(in) :: x(:, :), at_build(:, :)
      real(dp) :: mean(3)
      integer :: i, n_sample

      mean = 0.0_dp
      n_sample = 0
      do i = 1, nodes, max(1, nodes/sample_nodes)
         mean = mean + (x(:, i) - at_build(:, i))
         n_sample = n_sample + 1
      end do
      mean = mean/max(n_sample, 1)
   end function sampled_mean

   !> the nodes not yet movers (still = 1, movers 0) past the limit at x:
   !> branch-free, so that it vectorises
   pure integer function count_new_movers(nodes, x, at_build, still, centre, limit) result(n_new)
      integer, intent(in) :: nodes
      real(dp), intent(in) :: x(:, :), at_build(:, :), still(:), centre(3), limit
      integer :: i

      n_new = 0
      do i = 1, nodes
         n_new = n_new + merge(1, 0, still(i)*((x(1, i) - at_build(1, i) - centre(1))**2 &
            & + (x(2, i) - at_build(2, i) - centre(2))**2 + (x(3, i) - at_build(3, i) - centre(3))**2) > limit)
      end do
   end function count_new_movers

   !> more mover elements than this in a step rebuild the list
   pure integer function mover_limit(self)
      type(crossing_detector), intent(in) :: self

      mover_limit = max(least_mover_limit, nint(mover_limit_share*size(self%element_node, 2)))
   end function mover_limit

   subroutine clear_movers(self)
      type(crossing_detector), intent(inout) :: self
      integer :: k

      do k = 1, self%n_movers
         self%is_mover(self%mover(k)) = .false.
      end do
      self%n_movers = 0
   end subroutine clear_movers

   !> the crossings among the mover elements' candidates: each mover
   !> element against the others from the grid (their boxes at the build
   !> within half the skin of its sweep in the build's frame), then each
   !> pair of mover elements whose boxes over the step overlap
   subroutine test_movers(self, n, x_start, x_end)
      type(crossing_detector), intent(inout) :: self
      integer, intent(in) :: n
      real(dp), intent(in) :: x_start(3, n), x_end(3, n)
      real(dp) :: low(3), high(3), other_low(3), other_high(3), cutoff
      integer :: k, j, e, f, n_partners

      ! the others' chords stay within half the skin of where they were
      ! built, in the frame that moves with the shared motion; the rounding
      ! of the rebuild test's squares is far inside the added ulps
      cutoff = 0.5_dp*self%pairs%skin*(1.0_dp + 16*epsilon(1.0_dp))
      do k = 1, self%n_movers
         e = self%mover(k)
         call swept_box(self, e, x_start, x_end, self%mover_centre_start, self%mover_centre_end, low, high)
         call self%pairs%near(low, high, cutoff, self%partner, n_partners)
         do j = 1, n_partners
            f = self%partner(j)
            if (self%is_mover(f)) cycle
            call test_pair(self, e, f, x_start, x_end)
         end do
      end do
      do k = 1, self%n_movers
         e = self%mover(k)
         call swept_box(self, e, x_start, x_end, [0.0_dp, 0.0_dp, 0.0_dp], [0.0_dp, 0.0_dp, 0.0_dp], low, high)
         do j = k + 1, self%n_movers
            f = self%mover(j)
            call swept_box(self, f, x_start, x_end, [0.0_dp, 0.0_dp, 0.0_dp], [0.0_dp, 0.0_dp, 0.0_dp], other_low, &
               & other_high)
            if (any(other_low > high) .or. any(low > other_high)) cycle
            call test_pair(self, e, f, x_start, x_end)
         end do
      end do
   end subroutine test_movers

   !> the box of element e's ends at the step's start less shift_start and
   !> at its end less shift_end: it holds the chord all step (less the
   !> shift, linear between)
   pure subroutine swept_box(self, e, x_start, x_end, shift_start, shift_end, low, high)
      type(crossing_detector), intent(in) :: self
      integer, intent(in) :: e
      real(dp), intent(in) :: x_start(:, :), x_end(:, :), shift_start(3), shift_end(3)
      real(dp), intent(out) :: low(3), high(3)
      integer :: a, b

      a = self%element_node(1, e)
      b = self%element_node(2, e)
      low = min(x_start(:, a) - shift_start, x_start(:, b) - shift_start, x_end(:, a) - shift_end, &
         & x_end(:, b) - shift_end)
      high = max(x_start(:, a) - shift_start, x_start(:, b) - shift_start, x_end(:, a) - shift_end, &
         & x_end(:, b) - shift_end)
   end subroutine swept_box

   !> the pairs of `list` whose chords passed through each other in the
   !> step, less those with a mover element when skip_movers
   subroutine test_listed(self, list, x_start, x_end, skip_movers)
      type(crossing_detector), intent(inout) :: self
      type(contact_pairs), intent(in) :: list
      real(dp), intent(in) :: x_start(:, :), x_end(:, :)
      logical, intent(in) :: skip_movers
      integer :: p

      do p = 1, list%n_pairs
         if (skip_movers) then
            if (self%is_mover(list%pair(1, p)) .or. self%is_mover(list%pair(2, p))) cycle
         end if
         call test_pair(self, list%pair(1, p), list%pair(2, p), x_start, x_end)
      end do
   end subroutine test_listed

   !> whether elements e and f (sharing no node: skipped if they do) passed
   !> through each other in the step; a crossing's fraction is noted
   subroutine test_pair(self, e, f, x_start, x_end)
      type(crossing_detector), intent(inout) :: self
      integer, intent(in) :: e, f
      real(dp), intent(in) :: x_start(:, :), x_end(:, :)
      real(dp) :: tau
      real(dp), allocatable :: grown(:)
      logical :: crossed
      integer :: a(2), b(2)

      a = self%element_node(:, e)
      b = self%element_node(:, f)
      if (a(1) == b(1) .or. a(1) == b(2) .or. a(2) == b(1) .or. a(2) == b(2)) return
      call crossed_in_step(x_start(:, a(1)), x_start(:, a(2)), x_start(:, b(1)), x_start(:, b(2)), &
         & x_end(:, a(1)), x_end(:, a(2)), x_end(:, b(1)), x_end(:, b(2)), crossed, tau)
      if (.not. crossed) return
      if (self%n_fractions == size(self%fraction)) then
         ! more crossings in a step than elements: grow by doubling, kept
         allocate(grown(2*size(self%fraction)))
         grown(1:self%n_fractions) = self%fraction
         call move_alloc(grown, self%fraction)
      end if
      self%n_fractions = self%n_fractions + 1
      self%fraction(self%n_fractions) = tau
   end subroutine test_pair
end module pynet_crossings
