!> The order in which the right-hand side visits the elements: runs of
!> elements whose ends are consecutive nodes, (i0 + k, j0 + k) for
!> k = 0, 1, ..., cut into chunks of at most chunk_size elements.
!>
!> Why: the element pass is bound by its loads, not its arithmetic. Through an
!> element -> node index every end is a gather, and every force goes through
!> a store per end and a second gather per node (bench/kernel_floor.py:
!> the gather by index costs twice the gather by runs). Along a run the ends'
!> positions are two unit-stride streams per component (the state is
!> structure-of-arrays, pynet_net_model) and their forces are added to two
!> such streams of nodes, which the compiler vectorises. A polygon net's
!> rows make long runs (mean 24-194 elements on the 56 m nets, 0-566 runs of
!> one); any mesh works, an irregular one only makes shorter runs.
!>
!> Each element is stored with its lower node first (a tether's law is the
!> same from either end). Elements are sorted by the offset j0 - i0 and then
!> by i0 (two stable counting sorts, O(n + m)); a run breaks where the offset
!> changes or i0 is not the last one plus one. The element's constants are
!> kept in this order (slots), so the element pass reads them contiguously;
!> the model keeps its own arrays in the mesh's order for every other use.
module pynet_element_runs
   use pynet_kinds, only : dp
   implicit none
   private
   public :: element_runs, build_runs, chunk_size

   !> most elements in a chunk: the element pass's buffers (about 20 of them,
   !> 10 KB) stay in L1 and the per-chunk work (the calls, the clipping) is
   !> spread over enough elements; 128 measured no different within the noise
   integer, parameter :: chunk_size = 64

   !> the elements of a net in run order
   type :: element_runs
      !> number of chunks
      integer :: n_chunk = 0
      !> first and second end node of each chunk's first element, (2, n_chunk)
      integer, allocatable :: chunk_node(:, :)
      !> first slot of each chunk, (n_chunk + 1): chunk c holds slots
      !> chunk_start(c) to chunk_start(c + 1) - 1, element k of it (from 0)
      !> joining nodes chunk_node(1, c) + k and chunk_node(2, c) + k
      integer, allocatable :: chunk_start(:)
      !> the model's element in each slot
      integer, allocatable :: element(:)
      !> the element's constants, per slot: rest length [m] and its inverse
      !> [1/m], area [m^2], damping coefficient [N s/m], stress polynomial
      !> (n_slot, 4) [Pa] (a contiguous column per coefficient, so the law's
      !> loop loads them as vectors), 1/2 rho d l0 [kg/m] (only with air), each end's
      !> share of the air force (2, n_slot) [-]
      real(dp), allocatable :: rest_length(:), inverse_rest_length(:), area(:), damping_coefficient(:)
      real(dp), allocatable :: stress_coefficients(:, :), air_factor(:), air_share(:, :)
   end type element_runs

contains

   !> the run order of the elements element_node (2, m) of a net of n nodes,
   !> chunks of at most chunk_size elements; the constants are copied by the caller
   pure subroutine build_runs(n, element_node, chunk_size, runs)
      !> number of nodes
      integer, intent(in) :: n
      !> end nodes of each element (distinct)
      integer, intent(in) :: element_node(:, :)
      !> largest chunk
      integer, intent(in) :: chunk_size
      type(element_runs), intent(out) :: runs
      integer, allocatable :: low(:), offset(:), by_low(:), order(:), chunk_first(:)
      integer :: m, s, e, c, length

      m = size(element_node, 2)
      ! allocated here, not on assignment: gfortran warns of the descriptors otherwise
      allocate(low(m), offset(m), by_low(m), order(m))
      low = min(element_node(1, :), element_node(2, :))
      offset = abs(element_node(2, :) - element_node(1, :))
      ! by offset, then by low node: sort by the minor key first, both stable
      by_low = counting_order(low, n)
      order = by_low(counting_order(offset(by_low), n))
      runs%element = order

      allocate(chunk_first(m + 1))
      c = 0
      length = 0
      do s = 1, m
         e = order(s)
         if (s > 1) then
            if (length < chunk_size .and. offset(e) == offset(order(s - 1)) &
               & .and. low(e) == low(order(s - 1)) + 1) then
               length = length + 1
               cycle
            end if
         end if
         c = c + 1
         chunk_first(c) = s
         length = 1
      end do
      runs%n_chunk = c
      chunk_first(c + 1) = m + 1
      runs%chunk_start = chunk_first(1:c + 1)
      allocate(runs%chunk_node(2, c))
      do c = 1, runs%n_chunk
         e = order(runs%chunk_start(c))
         runs%chunk_node(:, c) = [low(e), low(e) + offset(e)]
      end do
   end subroutine build_runs

   !> the permutation that sorts key (values in 0 .. top) stably
   pure function counting_order(key, top) result(order)
      integer, intent(in) :: key(:)
      integer, intent(in) :: top
      integer :: order(size(key))
      integer :: start(0:top + 1), k

      start = 0
      do k = 1, size(key)
         start(key(k) + 1) = start(key(k) + 1) + 1
      end do
      ! start(v) becomes the first place of key v: 1 + the count of smaller keys
      start(0) = 1
      do k = 1, top + 1
         start(k) = start(k) + start(k - 1)
      end do
      do k = 1, size(key)
         order(start(key(k))) = k
         start(key(k)) = start(key(k)) + 1
      end do
   end function counting_order
end module pynet_element_runs
