!> A run in progress: the model, its integrator and the triggers still to fire.
!>
!> `advance_to` integrates up to an output time, locating trigger events
!> inside steps from the dense output, and returns the interpolated state.
!> Callers (the executable, the Python API) decide what to write and when.
module pynet_simulation
   use pynet_kinds, only : dp
   use pynet_error, only : error_type, fatal_error, code_max_steps, code_nonfinite
   use pynet_integrator, only : controller_type, validate_controller, integrator_type, method_names
   use pynet_dopri5, only : dopri5_type
   use pynet_dop853, only : dop853_type
   use pynet_rosenbrock, only : rosenbrock_type
   use pynet_verlet, only : verlet_type
   use pynet_net_model, only : net_model
   use pynet_net_contact, only : contact_step_limit
   use pynet_text, only : real_text, int_text
   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite
   implicit none
   private
   public :: simulation_type

   !> most bisection/secant iterations when locating an event
   integer, parameter :: max_event_iterations = 200
   !> a step in which chords passed through each other despite contact is
   !> taken again at this fraction of its size (until the step underflows)
   real(dp), parameter :: crossing_retry_fraction = 0.25_dp

   !> everything a run carries between output times
   type :: simulation_type
      !> the net
      type(net_model) :: model
      !> its integrator
      class(integrator_type), allocatable :: integrator
      !> triggers that have fired
      logical, allocatable :: fired(:)
      !> time at which each trigger fired [s]; -1 if not yet
      real(dp), allocatable :: fired_time(:)
      !> a trigger located in the last step, to apply before the next one
      integer :: pending = 0
      !> workspace: the state at a located event
      real(dp), allocatable :: y_event(:)
      !> end time of the run [s]
      real(dp) :: t_end = 0.0_dp
      !> crossings of chords since the start: passed through each other
      !> (without contact) or prevented by taking the step again (with it)
      integer :: crossings = 0
      !> when the crossings not yet reported happened [s] (1:n_pending_crossings),
      !> so that each output record counts those of its own interval; those
      !> before the start of the last step that had crossings are only
      !> counted (n_crossings_before: they all belong to the next record)
      real(dp), allocatable :: crossing_time(:)
      integer :: n_pending_crossings = 0, n_crossings_before = 0
      !> the stop time of the integrator while a step is shortened after a crossing
      real(dp), private :: t_stop_kept = -1.0_dp
      !> the next step starts where the last one counted ended (none taken
      !> back or cut by an event since): the detector need not test its start
      logical, private :: crossings_continue = .false.
   contains
      !> copy a built model in and start
      procedure :: start
      !> start on the model already built into `model` (no copy)
      procedure :: start_built
      procedure :: advance_to
      procedure :: take_crossings
   end type simulation_type

contains

   !> copy a built model into the run and set up the integrator (a caller
   !> that builds the model only to hand it over can build it into
   !> self%model and call start_built instead)
   subroutine start(self, model, controller, method, y0, t_end, error)
      class(simulation_type), intent(inout) :: self
      !> the model (copied in)
      type(net_model), intent(in) :: model
      !> step-size controller knobs
      type(controller_type), intent(in) :: controller
      !> 'dopri5', 'dop853' (adaptive, explicit), 'rosenbrock' (adaptive, linearly implicit on the
      !> tethers) or 'verlet' (fixed step from the stability bound)
      character(len=*), intent(in) :: method
      !> initial state, from model%initial_state
      real(dp), intent(in) :: y0(:)
      !> end time [s]
      real(dp), intent(in) :: t_end
      !> invalid knobs or end time
      type(error_type), allocatable, intent(out) :: error

      self%model = model
      call self%start_built(controller, method, y0, t_end, error)
   end subroutine start

   !> set up the integrator on the model built into self%model
   subroutine start_built(self, controller, method, y0, t_end, error)
      class(simulation_type), intent(inout) :: self
      !> step-size controller knobs
      type(controller_type), intent(in) :: controller
      !> 'dopri5', 'dop853' (adaptive, explicit), 'rosenbrock' (adaptive, linearly implicit on the
      !> tethers) or 'verlet' (fixed step from the stability bound)
      character(len=*), intent(in) :: method
      !> initial state, from model%initial_state
      real(dp), intent(in) :: y0(:)
      !> end time [s]
      real(dp), intent(in) :: t_end
      !> invalid knobs or end time
      type(error_type), allocatable, intent(out) :: error
      type(controller_type) :: knobs
      integer :: n_error
      real(dp) :: atol_tail

      call validate_controller(controller, method, error); if (allocated(error)) return
      if (.not. (t_end > 0.0_dp .and. ieee_is_finite(t_end))) then
         call fatal_error(error, "output: t_end must be > 0 and finite, got "//real_text(t_end)); return
      end if
      self%t_end = t_end
      knobs = controller
      if (allocated(self%integrator)) deallocate(self%integrator)
      select case (method)
      case ("dopri5")
         allocate(dopri5_type :: self%integrator)
      case ("dop853")
         allocate(dop853_type :: self%integrator)
      case ("rosenbrock")
         allocate(rosenbrock_type :: self%integrator)
      case ("verlet")
         allocate(verlet_type :: self%integrator)
         knobs = verlet_controller(self%model, controller, t_end)
      case default
         call fatal_error(error, "solver: method must be "//method_names//", got '"//method//"'"); return
      end select
      call self%model%hold_air(controller%air_interval)
      ! which components are state and which quadratures: the model's knowledge
      call self%model%error_layout(0.0_dp, y0, controller%rtol, controller%energy_atol, n_error, atol_tail)
      call self%integrator%init(knobs, 0.0_dp, y0, n_error, atol_tail)
      self%integrator%t_stop = t_end
      if (allocated(self%fired)) deallocate(self%fired, self%fired_time)
      allocate(self%fired(size(self%model%trigger)), self%fired_time(size(self%model%trigger)))
      self%fired = .false.
      self%fired_time = -1.0_dp
      self%y_event = y0
      self%pending = 0
      self%crossings = 0
      self%n_pending_crossings = 0
      self%n_crossings_before = 0
      self%crossings_continue = .false.
      ! the pending crossings' times, reserved: a step allocates nothing
      ! unless one step has more crossings than the net has elements
      if (self%model%watches_crossings) then
         if (allocated(self%crossing_time)) then
            if (size(self%crossing_time) < max(64, self%model%n_element)) deallocate(self%crossing_time)
         end if
         if (.not. allocated(self%crossing_time)) allocate(self%crossing_time(max(64, self%model%n_element)))
      end if
      ! contacts of the initial state start at t = 0
      call self%model%observe_contacts(0.0_dp, self%y_event)
      if (self%model%has_contact) call limit_contact_step(self)
   end subroutine start_built

   !> the knobs of a Verlet run: its fixed step is h_init if given, else the
   !> model's stability bound with the solver's safety factor (capped by h_max
   !> and t_end)
   function verlet_controller(model, controller, t_end) result(fixed)
      type(net_model), intent(in) :: model
      type(controller_type), intent(in) :: controller
      real(dp), intent(in) :: t_end
      type(controller_type) :: fixed

      fixed = controller
      if (fixed%h_init <= 0.0_dp) fixed%h_init = model%stable_step(controller%safety)
      if (fixed%h_init <= 0.0_dp) fixed%h_init = t_end/100.0_dp
      if (controller%h_max > 0.0_dp) fixed%h_init = min(fixed%h_init, controller%h_max)
      fixed%h_init = min(fixed%h_init, t_end)
   end function verlet_controller

   !> integrate to t_target (<= t_end) and return the state there
   subroutine advance_to(self, t_target, y_out, error)
      class(simulation_type), intent(inout) :: self
      !> output time [s], not before the previous one
      real(dp), intent(in) :: t_target
      !> state at t_target
      real(dp), intent(out) :: y_out(:)
      !> step-size underflow, divergence, too many steps
      type(error_type), allocatable, intent(out) :: error
      integer :: steps
      logical :: retry

      associate (ode => self%integrator)
         do while (valid_until(self) < t_target)
            if (self%pending > 0) call fire_pending(self)
            steps = ode%stats%n_accepted + ode%stats%n_rejected
            if (steps >= ode%controller%max_steps) then
               call fatal_error(error, "too many steps: max_steps = "//int_text(ode%controller%max_steps)// &
                  & " reached at t = "//real_text(ode%t)//" s (last step "//real_text(ode%stats%h_last)// &
                  & " s); raise max_steps or loosen rtol/atol", code_max_steps)
               return
            end if
            call ode%step(self%model, error)
            if (allocated(error)) return
            if (self%model%watches_crossings) then
               call check_crossings(self, retry, error)
               if (allocated(error)) return
               if (retry) cycle
            end if
            ! a step kept: which pairs touch at its end (the lasting-tangle memory)
            if (self%model%has_contact) then
               call self%model%observe_contacts(ode%t, ode%y)
               call limit_contact_step(self)
            end if
            ! the interpolant is complete before the model changes (a release below)
            if (ode%t > t_target) call ode%prepare_dense(self%model)
            call locate_triggers(self)
            ! stowed nodes leave the canister when pulled: the right-hand side changes
            if (self%pending == 0) then
               if (self%model%release_pulled(ode%y) > 0) call ode%restart()
            end if
         end do
         if (self%pending == 0 .and. t_target >= ode%t) then
            y_out = ode%y
         else
            ! the last step's interpolant, still intact up to a pending event
            call ode%dense(t_target, y_out)
         end if
      end associate
      if (.not. all(ieee_is_finite(y_out))) then
         call fatal_error(error, "non-finite state at t = "//real_text(t_target)//" s", code_nonfinite)
      end if
   end subroutine advance_to

   !> count the chords that passed through each other in the step just
   !> taken. Without contact they are counted and the run goes on; with
   !> contact none may pass (SPEC §8): the step is taken back and tried at a
   !> quarter of its size, down to a limit, and each prevented crossing counts.
   subroutine check_crossings(self, retry, error)
      type(simulation_type), intent(inout) :: self
      !> the step was taken back: step again
      logical, intent(out) :: retry
      !> contact could not prevent a crossing
      type(error_type), allocatable, intent(out) :: error
      integer :: crossings, n3
      real(dp) :: h
      logical :: shortened

      associate (ode => self%integrator)
         n3 = 3*self%model%n_node
         crossings = self%model%count_crossings(ode%y_old(1:n3), ode%y(1:n3), self%crossings_continue)
         retry = crossings > 0 .and. self%model%has_contact
         ! a step taken back starts again from y_old, not from this end
         self%crossings_continue = .not. retry
         shortened = self%t_stop_kept > 0.0_dp
         ! a retried step's crossings are those already counted
         if (.not. shortened .and. crossings > 0) then
            self%crossings = self%crossings + crossings
            call note_crossing_times(self, crossings)
         end if
         if (.not. retry) then
            ! a shortened step is done: the integrator's own end again
            if (shortened .and. ode%t >= ode%t_stop) then
               ode%t_stop = self%t_stop_kept
               self%t_stop_kept = -1.0_dp
            end if
            return
         end if
         h = ode%h_done
         ode%y = ode%y_old
         ode%t = ode%t_old
         ode%stats%n_accepted = ode%stats%n_accepted - 1
         ode%stats%n_rejected = ode%stats%n_rejected + 1
         if (.not. shortened) self%t_stop_kept = ode%t_stop
         ! the next step ends here, whatever the method (Verlet's fixed step too)
         ode%t_stop = ode%t + crossing_retry_fraction*h
         call ode%restart()
         if (crossing_retry_fraction*h <= 10*epsilon(1.0_dp)*max(abs(ode%t), tiny(1.0_dp))) then
            call fatal_error(error, "contact: chords still pass through each other at t = "//real_text(ode%t)// &
               & " s with a step of "//real_text(crossing_retry_fraction*h)//" s; raise the contact stiffness "// &
               & "or the thickness", code_nonfinite)
         end if
      end associate
   end subroutine check_crossings

   !> with pairs close and closing, or inside the barrier gap, end the next
   !> step where they are still resolved (contact_step_limit: a quarter of
   !> the gap per step, h omega <= 1/2 in the barrier); otherwise the
   !> integrator's own end. The barrier's stiffness is unbounded, so this
   !> is what lets Verlet's fixed step, and adaptive methods whose tolerance
   !> is loose against the thickness, follow it, and only while a pair is
   !> that close. A retry in progress keeps its own end, bounded too.
   subroutine limit_contact_step(self)
      type(simulation_type), intent(inout) :: self
      real(dp) :: h, t_limit

      associate (ode => self%integrator)
         h = contact_step_limit(self%model, ode%y)
         t_limit = self%t_end
         if (h < self%t_end) t_limit = min(self%t_end, ode%t + h)
         if (self%t_stop_kept > 0.0_dp) then
            ! shortened after a crossing: that end stands, the one after it is ours
            self%t_stop_kept = t_limit
            ode%t_stop = min(ode%t_stop, t_limit)
         else
            ode%t_stop = t_limit
         end if
      end associate
   end subroutine limit_contact_step

   !> the times of the step's crossings: its start plus each crossing's
   !> fraction of it (positions moving linearly over the step, as counted).
   !> The noted crossings before the step's start are only counted from now
   !> on: a step starts only once every record up to its start has taken its
   !> crossings (advance_to steps while the target is ahead), and a trigger
   !> cuts the run only inside the last step, so they all belong to the next
   !> record. The list then holds this step's (and a retried step's), in
   !> storage reserved at the start that grows by doubling past it.
   subroutine note_crossing_times(self, crossings)
      type(simulation_type), intent(inout) :: self
      !> how many the step had
      integer, intent(in) :: crossings
      real(dp), allocatable :: grown(:)
      integer :: n_found, k, n

      associate (ode => self%integrator)
         n = 0
         do k = 1, self%n_pending_crossings
            if (self%crossing_time(k) <= ode%t_old) then
               self%n_crossings_before = self%n_crossings_before + 1
            else
               n = n + 1
               self%crossing_time(n) = self%crossing_time(k)
            end if
         end do
         if (.not. allocated(self%crossing_time)) allocate(self%crossing_time(max(64, crossings)))
         if (size(self%crossing_time) < n + crossings) then
            allocate(grown(max(2*size(self%crossing_time), n + crossings)))
            grown(1:n) = self%crossing_time(1:n)
            call move_alloc(grown, self%crossing_time)
         end if
         call self%model%crossing_fractions(self%crossing_time(n + 1:n + crossings), n_found)
         do k = n + 1, n + n_found
            self%crossing_time(k) = ode%t_old + self%crossing_time(k)*(ode%t - ode%t_old)
         end do
         ! the detector's count is the truth; a crossing it counted without
         ! a fraction (none expected) is put at the step's end
         self%crossing_time(n + n_found + 1:n + crossings) = ode%t
      end associate
      self%n_pending_crossings = n + crossings
   end subroutine note_crossing_times

   !> the crossings not yet reported that happened at or before t (an output
   !> time), which are then forgotten: the count of the record at t
   integer function take_crossings(self, t) result(count)
      class(simulation_type), intent(inout) :: self
      !> output time [s]
      real(dp), intent(in) :: t

      count = self%n_crossings_before + remove_pending_crossings(self, t, later=.false.)
      self%n_crossings_before = 0
   end function take_crossings

   !> end of the interval on which the current state or interpolant holds: the
   !> step's end, or a located event not yet applied
   pure real(dp) function valid_until(self)
      type(simulation_type), intent(in) :: self

      valid_until = self%integrator%t
      if (self%pending > 0) valid_until = self%fired_time(self%pending)
   end function valid_until

   !> cut the last step at the pending event: the state there from the dense
   !> output, then fire the trigger and restart the integrator from it
   subroutine fire_pending(self)
      type(simulation_type), intent(inout) :: self
      integer :: released

      associate (ode => self%integrator)
         call ode%dense(self%fired_time(self%pending), self%y_event)
         ode%y = self%y_event
         ode%t = self%fired_time(self%pending)
         call self%model%fire_trigger(self%pending, ode%y)
         ! the next step starts at the event, inside the last one
         self%crossings_continue = .false.
         released = self%model%release_pulled(ode%y)
         call ode%restart()
         ! the run goes on from the event: contacts seen after it are forgotten,
         ! and so are crossings after it (the integrator steps there again)
         if (self%model%has_contact) call self%model%observe_contacts(ode%t, ode%y)
         call forget_crossings_after(self, ode%t)
      end associate
      self%pending = 0
   end subroutine fire_pending

   !> drop the noted crossings later than t from the pending list and the total
   subroutine forget_crossings_after(self, t)
      type(simulation_type), intent(inout) :: self
      real(dp), intent(in) :: t

      self%crossings = self%crossings - remove_pending_crossings(self, t, later=.true.)
   end subroutine forget_crossings_after

   !> remove from the pending crossing times those later than t (later) or at
   !> or before it (not later), keeping the others in order; the number removed
   integer function remove_pending_crossings(self, t, later) result(removed)
      type(simulation_type), intent(inout) :: self
      real(dp), intent(in) :: t
      logical, intent(in) :: later
      integer :: k, kept

      kept = 0
      do k = 1, self%n_pending_crossings
         if ((self%crossing_time(k) > t) .eqv. later) cycle
         kept = kept + 1
         self%crossing_time(kept) = self%crossing_time(k)
      end do
      removed = self%n_pending_crossings - kept
      self%n_pending_crossings = kept
   end function remove_pending_crossings

   !> find the earliest trigger that crossed zero in the last step; it is applied
   !> (the step cut there) only once every output before it has been served
   subroutine locate_triggers(self)
      type(simulation_type), intent(inout) :: self
      real(dp) :: t_event, t_first
      integer :: k, first

      first = 0
      t_first = huge(1.0_dp)
      do k = 1, size(self%fired)
         if (self%fired(k)) cycle
         if (self%model%trigger_value(k, self%integrator%y) < 0.0_dp) cycle
         call self%integrator%prepare_dense(self%model)
         t_event = crossing_time(self, k)
         if (t_event < t_first) then
            first = k
            t_first = t_event
         end if
      end do
      if (first == 0) return
      self%fired(first) = .true.
      self%fired_time(first) = t_first
      self%pending = first
   end subroutine locate_triggers

   !> zero of trigger k's event function in [t_old, t], by the Illinois variant
   !> of regula falsi on the dense output; the function is a smooth polynomial there
   function crossing_time(self, k) result(t_event)
      type(simulation_type), intent(in) :: self
      integer, intent(in) :: k
      real(dp) :: t_event
      real(dp) :: ta, tb, ga, gb, gm, tm, tolerance
      real(dp), allocatable :: y(:)
      integer :: iteration, side

      allocate(y(size(self%integrator%y)))
      ta = self%integrator%t_old
      tb = self%integrator%t
      ga = self%model%trigger_value(k, self%integrator%y_old)
      gb = self%model%trigger_value(k, self%integrator%y)
      if (ga >= 0.0_dp) then
         ! already at or past the threshold at the start of the step (e.g. t = 0)
         t_event = ta
         return
      end if
      tolerance = 4.0_dp*epsilon(1.0_dp)*max(abs(tb), 1.0_dp)
      side = 0
      tm = tb
      do iteration = 1, max_event_iterations
         tm = (ta*gb - tb*ga)/(gb - ga)
         call self%integrator%dense(tm, y)
         gm = self%model%trigger_value(k, y)
         if (gm >= 0.0_dp) then
            tb = tm
            gb = gm
            if (side == 1) ga = 0.5_dp*ga
            side = 1
         else
            ta = tm
            ga = gm
            if (side == -1) gb = 0.5_dp*gb
            side = -1
         end if
         if (tb - ta <= tolerance .or. .not. gm < 0.0_dp .and. .not. gm > 0.0_dp) exit
      end do
      ! the first time at which the trigger reads >= 0
      t_event = tb
   end function crossing_time
end module pynet_simulation
