!> Unit test of the right-hand side's element order (pynet_element_runs):
!> every element in exactly one slot, each chunk's elements joining
!> consecutive nodes as the chunk says, no chunk longer than asked, and the
!> count of chunks a square lattice must give (its rows and its columns are
!> runs); a shuffled element list gives the same chunks.
program test_element_runs
   use pynet_element_runs, only : element_runs, build_runs
   use pynet_check, only : check, finish
   implicit none

   integer, parameter :: nx = 99, n = nx*nx, m = 2*nx*(nx - 1), chunk = 64
   type(element_runs) :: runs, shuffled
   integer :: element_node(2, m), permuted(2, m), seen(m), e, i, j, p, c, k, s, swap(2)
   logical :: consistent
   real :: r

   ! a square lattice: row elements (p, p + 1), then column elements (p, p + nx)
   e = 0
   do j = 1, nx
      do i = 1, nx - 1
         e = e + 1
         p = i + (j - 1)*nx
         element_node(:, e) = [p, p + 1]
      end do
   end do
   do p = 1, n - nx
      e = e + 1
      element_node(:, e) = [p + nx, p]   ! second end first: the order takes the lower node first
   end do
   call build_runs(n, element_node, chunk, runs)
   call check(is_valid(runs, element_node), "lattice: every element once, chunks as stated")
   ! each row's 98 elements are one run (2 chunks of at most 64), the
   ! columns one run of n - nx (ceiling of 9702 / 64 chunks)
   call check(runs%n_chunk == nx*2 + ceiling(real(n - nx)/chunk), "lattice: rows and columns are runs")

   ! the same elements in a random order, some with their ends swapped
   permuted = element_node
   do e = m, 2, -1
      call random_number(r)
      k = 1 + int(r*e)
      swap = permuted(:, e)
      permuted(:, e) = permuted(:, k)
      permuted(:, k) = swap
      if (mod(e, 3) == 0) permuted(:, e) = permuted([2, 1], e)
   end do
   call build_runs(n, permuted, chunk, shuffled)
   call check(is_valid(shuffled, permuted), "shuffled: every element once, chunks as stated")
   call check(shuffled%n_chunk == runs%n_chunk .and. all(shuffled%chunk_node == runs%chunk_node), &
      & "shuffled: the same chunks")
   call finish()

contains

   !> each slot's element joins the nodes its chunk says, each element is in
   !> one slot, lower node first, no chunk is longer than chunk
   logical function is_valid(runs, element_node) result(valid)
      type(element_runs), intent(in) :: runs
      integer, intent(in) :: element_node(:, :)

      seen = 0
      consistent = runs%chunk_start(1) == 1 .and. runs%chunk_start(runs%n_chunk + 1) == m + 1
      do c = 1, runs%n_chunk
         consistent = consistent .and. runs%chunk_start(c + 1) - runs%chunk_start(c) <= chunk
         do s = runs%chunk_start(c), runs%chunk_start(c + 1) - 1
            e = runs%element(s)
            seen(e) = seen(e) + 1
            k = s - runs%chunk_start(c)
            consistent = consistent .and. minval(element_node(:, e)) == runs%chunk_node(1, c) + k &
               & .and. maxval(element_node(:, e)) == runs%chunk_node(2, c) + k
         end do
      end do
      valid = consistent .and. all(seen == 1)
   end function is_valid
end program test_element_runs
