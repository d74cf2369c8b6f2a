!> How long each element pair has been in contact without a break: the
!> memory behind the lasting-tangle index (docs/contact.md).
!>
!> The run observes which pairs touch at the end of every step it keeps
!> (and at its start). A pair seen at two successive observations has been
!> in contact continuously between them as far as the integrator resolves
!> the motion; its contact started at the first observation of the run of
!> observations that saw it. A brushing contact (a bounce, a tether sliding
!> past) lasts a fraction of a millisecond to a few tens of them; a snag
!> held by tension or friction lasts as long as the tangle does.
!>
!> The table is keyed by element pair (e, f), e < f, and kept sorted, so it
!> outlives the rebuilds of the Verlet list. It holds the pairs in contact
!> at the last observation and those that left contact exactly then (an
!> output time lies between the last two observations: a pair in contact
!> there is in one of the two). Arrays grow geometrically and are kept.
module pynet_contact_history
   use pynet_kinds, only : dp
   implicit none
   private
   public :: contact_history

   !> the pairs in contact, since when, and when last seen
   type :: contact_history
      !> entries in use
      integer :: n = 0
      !> element pairs (e, f), e < f, ascending; valid: 1:n
      integer, allocatable :: pair(:, :)
      !> start of each entry's current contact [s]
      real(dp), allocatable :: since(:)
      !> the observation (counted from 1) that last saw each entry in contact
      integer, allocatable :: seen(:)
      !> observations so far, and the time of the last [s]
      integer :: n_observations = 0
      real(dp) :: t_last = -huge(1.0_dp)
      !> workspace for the merge
      integer, allocatable, private :: new_pair(:, :), new_seen(:)
      real(dp), allocatable, private :: new_since(:)
   contains
      procedure :: reset
      procedure :: observe
      procedure :: duration
   end type contact_history

contains

   !> forget every contact
   pure subroutine reset(self)
      class(contact_history), intent(inout) :: self

      self%n = 0
      self%n_observations = 0
      self%t_last = -huge(1.0_dp)
   end subroutine reset

   !> the pairs in contact at time t, ascending (e, f): those also in
   !> contact at the previous observation keep their start, the others
   !> start at t. A time before the last observation (the run went back to
   !> a trigger event inside its last step) first forgets the contacts that
   !> started after it.
   pure subroutine observe(self, t, touching, n_touching)
      class(contact_history), intent(inout) :: self
      !> time of the observed state [s]
      real(dp), intent(in) :: t
      !> pairs in contact, (2, >= n_touching), ascending (e, f)
      integer, intent(in) :: touching(:, :)
      !> how many
      integer, intent(in) :: n_touching
      integer :: i, j, k, order, capacity

      if (t < self%t_last) then
         k = 0
         do i = 1, self%n
            if (self%since(i) > t) cycle
            k = k + 1
            self%pair(:, k) = self%pair(:, i)
            self%since(k) = self%since(i)
            self%seen(k) = self%seen(i)
         end do
         self%n = k
      end if
      capacity = self%n + n_touching
      call ensure_capacity(self, capacity)
      self%n_observations = self%n_observations + 1
      ! merge two ascending lists: the table (i) and the touching pairs (j)
      i = 1
      j = 1
      k = 0
      do while (i <= self%n .or. j <= n_touching)
         if (i > self%n) then
            order = 1
         else if (j > n_touching) then
            order = -1
         else
            order = compare(self%pair(:, i), touching(:, j))
         end if
         if (order < 0) then
            ! in the table, not touching now: kept one observation if it was
            ! in contact at the previous one (it left contact just now)
            if (self%seen(i) == self%n_observations - 1) then
               k = k + 1
               self%new_pair(:, k) = self%pair(:, i)
               self%new_since(k) = self%since(i)
               self%new_seen(k) = self%seen(i)
            end if
            i = i + 1
         else
            k = k + 1
            self%new_pair(:, k) = touching(:, j)
            self%new_seen(k) = self%n_observations
            self%new_since(k) = t
            if (order == 0) then
               ! touching now and at the previous observation: the same contact
               if (self%seen(i) == self%n_observations - 1) self%new_since(k) = self%since(i)
               i = i + 1
            end if
            j = j + 1
         end if
      end do
      self%n = k
      self%pair(:, 1:k) = self%new_pair(:, 1:k)
      self%since(1:k) = self%new_since(1:k)
      self%seen(1:k) = self%new_seen(1:k)
      self%t_last = t
   end subroutine observe

   !> how long pair (e, f), in contact at time t, has been in contact
   !> without a break [s]; 0 if the last two observations did not see it
   pure real(dp) function duration(self, e, f, t)
      class(contact_history), intent(in) :: self
      !> the pair's elements, e < f
      integer, intent(in) :: e, f
      !> the time asked about (between the last two observations, or at one) [s]
      real(dp), intent(in) :: t
      integer :: low, high, middle, order

      duration = 0.0_dp
      low = 1
      high = self%n
      do while (low <= high)
         middle = (low + high)/2
         order = compare(self%pair(:, middle), [e, f])
         if (order == 0) then
            if (self%seen(middle) >= self%n_observations - 1) duration = max(0.0_dp, t - self%since(middle))
            return
         else if (order < 0) then
            low = middle + 1
         else
            high = middle - 1
         end if
      end do
   end function duration

   !> -1, 0, 1 as pair a comes before, is, or comes after pair b
   pure integer function compare(a, b)
      integer, intent(in) :: a(2), b(2)

      if (a(1) /= b(1)) then
         compare = merge(-1, 1, a(1) < b(1))
      else if (a(2) /= b(2)) then
         compare = merge(-1, 1, a(2) < b(2))
      else
         compare = 0
      end if
   end function compare

   !> room for `capacity` entries in the table and the workspace, kept and
   !> grown geometrically (a step allocates nothing once they fit)
   pure subroutine ensure_capacity(self, capacity)
      type(contact_history), intent(inout) :: self
      integer, intent(in) :: capacity
      integer, allocatable :: pair(:, :), seen(:)
      real(dp), allocatable :: since(:)
      integer :: size_new

      if (allocated(self%pair)) then
         if (size(self%pair, 2) >= capacity) return
         size_new = max(capacity, 2*size(self%pair, 2))
         allocate(pair(2, size_new), seen(size_new), since(size_new))
         pair(:, 1:self%n) = self%pair(:, 1:self%n)
         seen(1:self%n) = self%seen(1:self%n)
         since(1:self%n) = self%since(1:self%n)
         call move_alloc(pair, self%pair)
         call move_alloc(seen, self%seen)
         call move_alloc(since, self%since)
         deallocate(self%new_pair, self%new_seen, self%new_since)
      else
         size_new = max(capacity, 64)
         allocate(self%pair(2, size_new), self%seen(size_new), self%since(size_new))
      end if
      allocate(self%new_pair(2, size_new), self%new_seen(size_new), self%new_since(size_new))
   end subroutine ensure_capacity
end module pynet_contact_history
