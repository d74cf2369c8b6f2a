!> What one node-step of the vacuum net can cost on this machine at best.
!>
!> The issue's kernel target is 1e8 node-steps/s per core at 10^4 nodes
!> (10 ns per node-step). This program measures, on the benchmark's square
!> net (nx x nx nodes, about 2 elements per node), kernels that drop more and
!> more of what pynet's general kernel has to do, so that the distance from
!> pynet to the target can be split into the price of generality and the
!> price of the arithmetic itself:
!>
!>   divide  - 1/sqrt(l^2) per element, contiguous data: the divider alone;
!>   law     - the whole tension law (eq. 2, with damping, clamp and the
!>             quartic stress polynomial) on contiguous, pre-gathered
!>             element differences: no gather, no scatter, no update;
!>   gather  - the element pass's gather of both ends' positions and
!>             velocities from the (3, n) state into blocks of 64, through an
!>             element -> node index in pynet's element order (gather_index)
!>             and by index arithmetic on elements sorted into runs
!>             (gather_runs): what the first step of pynet's element pass
!>             costs, and whether a structured order would make it cheaper;
!>             and the runs' gather from a structure-of-arrays state
!>             (gather_runs_soa): what a (n, 3) state would save;
!>   lattice - a complete velocity-Verlet node-step of the vacuum net with
!>             structure-of-arrays state on the structured grid: each element's
!>             ends are found by index arithmetic (no index arrays), forces
!>             are added by contiguous loops. No energy quadrature, no air,
!>             no triggers, no output: the fastest complete step we can write;
!>   lattice_fused - the same with the kick and the next drift in one pass
!>             over the nodes, as pynet's Verlet kick makes them.
!>
!> Prints one line per kernel: "name ns_per_element ns_per_node_step", each
!> the median of 5 trials of process CPU time (the statistic pynet's side
!> of bench/kernel_floor.py uses).
!> Built and run by bench/kernel_floor.py with the project's own flags.

!> the gather's output buffers, global so that the compiler keeps every store
module kernel_floor_buffers
   use, intrinsic :: iso_fortran_env, only : dp => real64
   implicit none
   real(dp), save :: gathered(64, 6)
end module kernel_floor_buffers

program kernel_floor
   use, intrinsic :: iso_fortran_env, only : dp => real64
   use kernel_floor_buffers, only : gathered
   implicit none
   integer :: nx, n, m, repeats
   character(len=32) :: arg

   call get_command_argument(1, arg)
   read (arg, *) nx
   call get_command_argument(2, arg)
   read (arg, *) repeats
   n = nx*nx
   m = 2*nx*(nx - 1)
   call run_divide()
   call run_law()
   call run_air_law()
   call run_gather()
   call run_lattice()
   call run_lattice_fused()

contains

   !> the process's CPU time [s]: the statistic pynet's side is timed by too
   !> (process CPU time, not wall: on a loaded 2-core machine the wall clock
   !> counts other processes' time slices)
   real(dp) function seconds()
      call cpu_time(seconds)
   end function seconds

   !> the median of five trials (pynet's side takes the median of its rounds)
   pure real(dp) function median_of(trials)
      real(dp), intent(in) :: trials(5)
      real(dp) :: sorted(5), swap
      integer :: i, j

      sorted = trials
      do i = 2, 5
         do j = i, 2, -1
            if (sorted(j) >= sorted(j - 1)) exit
            swap = sorted(j)
            sorted(j) = sorted(j - 1)
            sorted(j - 1) = swap
         end do
      end do
      median_of = sorted(3)
   end function median_of

   subroutine report(name, elapsed, evaluations)
      character(len=*), intent(in) :: name
      real(dp), intent(in) :: elapsed
      integer, intent(in) :: evaluations

      write (*, '(a, 2(1x, es12.5))') name, 1e9_dp*elapsed/(real(evaluations, dp)*m), &
         & 1e9_dp*elapsed/(real(evaluations, dp)*n)
   end subroutine report

   ! Each run_ routine times its kernel in its own loop of 5 trials (median), on its own
   ! local arrays passed to explicit-shape dummies. A shared timer taking the
   ! kernel as an argument would need the data in module variables, and
   ! through those gfortran's code for the law and the lattice step ran at
   ! half the speed (the descriptors' aliasing): it would time the compiler,
   ! not the floor.
   subroutine run_divide()
      real(dp), allocatable :: l2(:), inverse(:)
      real(dp) :: t0, trials(5), s
      integer :: r, e, trial

      allocate(l2(m), inverse(m))
      call random_number(l2)
      l2 = 0.16_dp*(1.0_dp + 1e-3_dp*l2)
      trials = 0.0_dp
      s = 0.0_dp
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            do e = 1, m
               inverse(e) = 1.0_dp/sqrt(l2(e))
            end do
            s = s + inverse(1 + mod(r, m))
            l2(1) = l2(1) + 1e-300_dp*s
         end do
         trials(trial) = seconds() - t0
      end do
      if (s < 0.0_dp) print *, s
      call report("divide", median_of(trials), repeats)
   end subroutine run_divide

   subroutine run_law()
      real(dp), allocatable :: dx(:), dy(:), dz(:), du(:), dv(:), dw(:), tx(:), ty(:), tz(:)
      real(dp), allocatable :: rest(:), inverse_rest(:), area(:), damping(:), c(:, :)
      real(dp) :: t0, trials(5), s
      integer :: r, trial

      allocate(dx(m), dy(m), dz(m), du(m), dv(m), dw(m), tx(m), ty(m), tz(m))
      call random_number(dx); call random_number(dy); call random_number(dz)
      call random_number(du); call random_number(dv); call random_number(dw)
      dx = 0.4_dp*(1.0_dp + 1e-3_dp*dx)
      dy = 1e-3_dp*dy
      dz = 1e-3_dp*dz
      call element_data(rest, inverse_rest, area, damping, c)
      trials = 0.0_dp
      s = 0.0_dp
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            call tension_law(m, dx, dy, dz, du, dv, dw, rest, inverse_rest, area, damping, c, tx, ty, tz)
            s = s + tx(1 + mod(r, m))
            dx(1) = dx(1) + 1e-300_dp*s
         end do
         trials(trial) = seconds() - t0
      end do
      if (s < 0.0_dp) print *, s
      call report("law", median_of(trials), repeats)
   end subroutine run_law

   !> the cross-flow air law (paper eqs. 4-5) on contiguous data, as
   !> pynet_net_kernels' air_block computes it: per element the relative
   !> wind, its part normal to the element (from the tension law's 1/length,
   !> given here), two square roots and the force, with its power. What air
   !> adds to an element at the least: the ground step's own floor is the
   !> lattice step plus this
   subroutine run_air_law()
      real(dp), allocatable :: dx(:), dy(:), dz(:), mx(:), my(:), mz(:), inverse_length(:), q(:)
      real(dp), allocatable :: fx(:), fy(:), fz(:)
      real(dp) :: t0, trials(5), s, power
      integer :: r, trial

      allocate(dx(m), dy(m), dz(m), mx(m), my(m), mz(m), inverse_length(m), q(m), fx(m), fy(m), fz(m))
      call random_number(dx); call random_number(dy); call random_number(dz)
      call random_number(mx); call random_number(my); call random_number(mz)
      dx = 0.4_dp*(1.0_dp + 1e-3_dp*dx)
      inverse_length = 1.0_dp/sqrt(dx**2 + dy**2 + dz**2)
      q = 0.5_dp*1.225_dp*1e-3_dp*0.4_dp
      trials = 0.0_dp
      s = 0.0_dp
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            call air_law(m, dx, dy, dz, mx, my, mz, inverse_length, q, fx, fy, fz, power)
            s = s + fx(1 + mod(r, m)) + power
            mx(1) = mx(1) + 1e-300_dp*s
         end do
         trials(trial) = seconds() - t0
      end do
      ! a use of s the compiler cannot drop; it never prints (|s| is finite)
      if (.not. abs(s) < huge(s)) print *, s
      call report("air_law", median_of(trials), repeats)
   end subroutine run_air_law

   pure subroutine air_law(count, dx, dy, dz, mx, my, mz, inverse_length, q, fx, fy, fz, power)
      integer, intent(in) :: count
      real(dp), intent(in) :: dx(count), dy(count), dz(count), mx(count), my(count), mz(count)
      real(dp), intent(in) :: inverse_length(count), q(count)
      real(dp), intent(out) :: fx(count), fy(count), fz(count), power
      real(dp) :: rx, ry, rz, nx_, ny_, nz_, along, speed, normal_speed
      integer :: e

      power = 0.0_dp
      do e = 1, count
         rx = -mx(e)
         ry = -my(e)
         rz = -mz(e)
         along = (rx*dx(e) + ry*dy(e) + rz*dz(e))*inverse_length(e)**2
         nx_ = rx - along*dx(e)
         ny_ = ry - along*dy(e)
         nz_ = rz - along*dz(e)
         speed = sqrt(rx**2 + ry**2 + rz**2)
         normal_speed = sqrt(nx_**2 + ny_**2 + nz_**2)
         fx(e) = q(e)*(0.022_dp*speed*rx + 1.1_dp*normal_speed*nx_)
         fy(e) = q(e)*(0.022_dp*speed*ry + 1.1_dp*normal_speed*ny_)
         fz(e) = q(e)*(0.022_dp*speed*rz + 1.1_dp*normal_speed*nz_)
         power = power + (fx(e)*mx(e) + fy(e)*my(e) + fz(e)*mz(e))
      end do
   end subroutine air_law

   !> the benchmark net's element data: 0.4 m rest length, 1 mm diameter,
   !> 200 GPa linear stress law (the quartic is still evaluated), damping
   subroutine element_data(rest, inverse_rest, area, damping, c)
      real(dp), allocatable, intent(out) :: rest(:), inverse_rest(:), area(:), damping(:), c(:, :)

      allocate(rest(m), inverse_rest(m), area(m), damping(m), c(4, m))
      rest = 0.4_dp
      inverse_rest = 1.0_dp/rest
      area = 7.85e-7_dp
      damping = 1.0_dp
      c(1, :) = 2e11_dp
      c(2:4, :) = 0.0_dp
   end subroutine element_data

   !> the tension law of pynet_net_kernels (tension_block) on contiguous data;
   !> explicit-shape dummies: with assumed shape, gfortran's loop here ran
   !> at half this speed (10 against 5 ns per element)
   pure subroutine tension_law(count, dx, dy, dz, du, dv, dw, rest, inverse_rest, area, damping, c, tx, ty, tz)
      integer, intent(in) :: count
      real(dp), intent(in) :: dx(count), dy(count), dz(count), du(count), dv(count), dw(count)
      real(dp), intent(in) :: rest(count), inverse_rest(count), area(count), damping(count), c(4, count)
      real(dp), intent(out) :: tx(count), ty(count), tz(count)
      real(dp) :: length, inverse_length, rate, strain, elastic, tension, scale
      integer :: e

      do e = 1, count
         length = sqrt(dx(e)**2 + dy(e)**2 + dz(e)**2)
         inverse_length = 1.0_dp/merge(length, tiny(1.0_dp), length > tiny(1.0_dp))
         rate = (du(e)*dx(e) + dv(e)*dy(e) + dw(e)*dz(e))*inverse_length
         strain = (length - rest(e))*inverse_rest(e)
         elastic = area(e)*strain*(c(1, e) + strain*(c(2, e) + strain*(c(3, e) + strain*c(4, e))))
         tension = elastic + damping(e)*rate
         tension = merge(tension, 0.0_dp, tension > 0.0_dp .and. strain > 0.0_dp)
         scale = tension*inverse_length
         tx(e) = scale*dx(e)
         ty(e) = scale*dy(e)
         tz(e) = scale*dz(e)
      end do
   end subroutine tension_law

   !> both gathers on the net's 2 nx (nx - 1) elements: pynet's order (each
   !> node's right and upper element in turn, as square_net numbers them),
   !> and sorted into runs (rows of nx - 1, then the n - nx vertical ones)
   subroutine run_gather()
      real(dp), allocatable :: x(:, :), v(:, :), x_soa(:, :), v_soa(:, :)
      integer, allocatable :: ends(:, :), sorted(:, :), run_first(:), run_length(:)
      real(dp) :: t0, trials(5), s
      integer :: i, j, p, e, r, trial, n_run

      allocate(x(3, n), v(3, n), ends(2, m), sorted(2, m))
      call random_number(x)
      call random_number(v)
      e = 0
      do p = 1, n
         if (mod(p - 1, nx) < nx - 1) then
            e = e + 1
            ends(:, e) = [p, p + 1]
         end if
         if (p <= n - nx) then
            e = e + 1
            ends(:, e) = [p, p + nx]
         end if
      end do
      ! runs of elements whose two ends both advance by one node
      allocate(run_first(nx + 1), run_length(nx + 1))
      e = 0
      n_run = 0
      do j = 1, nx
         n_run = n_run + 1
         run_first(n_run) = e + 1
         run_length(n_run) = nx - 1
         do i = 1, nx - 1
            e = e + 1
            sorted(:, e) = [i + (j - 1)*nx, i + (j - 1)*nx + 1]
         end do
      end do
      n_run = n_run + 1
      run_first(n_run) = e + 1
      run_length(n_run) = n - nx
      do p = 1, n - nx
         e = e + 1
         sorted(:, e) = [p, p + nx]
      end do

      trials = 0.0_dp
      s = 0.0_dp
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            call gather_index(x, v, ends)
            s = s + gathered(64, 6)
         end do
         trials(trial) = seconds() - t0
      end do
      call report("gather_index", median_of(trials), repeats)
      trials = 0.0_dp
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            call gather_runs(x, v, sorted, run_first(1:n_run), run_length(1:n_run))
            s = s + gathered(64, 6)
         end do
         trials(trial) = seconds() - t0
      end do
      ! a use of s the compiler cannot drop; it never prints (|s| is finite)
      if (.not. abs(s) < huge(s)) print *, s
      call report("gather_runs", median_of(trials), repeats)
      ! the same runs from a structure-of-arrays state (n, 3): what pynet's
      ! (3, n) state costs the gather, i.e. the lever of a SoA state
      x_soa = transpose(x)
      v_soa = transpose(v)
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            call gather_runs_soa(x_soa, v_soa, sorted, run_first(1:n_run), run_length(1:n_run))
            s = s + gathered(64, 6)
         end do
         trials(trial) = seconds() - t0
      end do
      if (.not. abs(s) < huge(s)) print *, s
      call report("gather_runs_soa", median_of(trials), repeats)
   end subroutine run_gather

   !> pynet's gather (element_forces): each block's ends through the index
   subroutine gather_index(x, v, ends)
      real(dp), intent(in) :: x(3, n), v(3, n)
      integer, intent(in) :: ends(2, m)
      integer :: first, count, k, e, i, j

      do first = 1, m, 64
         count = min(64, m - first + 1)
         do k = 1, count
            e = first + k - 1
            i = ends(1, e)
            j = ends(2, e)
            gathered(k, 1) = x(1, j) - x(1, i)
            gathered(k, 2) = x(2, j) - x(2, i)
            gathered(k, 3) = x(3, j) - x(3, i)
            gathered(k, 4) = v(1, j) - v(1, i)
            gathered(k, 5) = v(2, j) - v(2, i)
            gathered(k, 6) = v(3, j) - v(3, i)
         end do
      end do
   end subroutine gather_index

   !> the same through runs: in a run, element k's ends are i0 + k and j0 + k
   subroutine gather_runs(x, v, sorted, run_first, run_length)
      real(dp), intent(in) :: x(3, n), v(3, n)
      integer, intent(in) :: sorted(2, m), run_first(:), run_length(:)
      integer :: run, first, count, k, i0, j0, done

      do run = 1, size(run_first)
         do done = 0, run_length(run) - 1, 64
            first = run_first(run) + done
            count = min(64, run_length(run) - done)
            i0 = sorted(1, first) - 1
            j0 = sorted(2, first) - 1
            ! scalar code: vectorised, gfortran's stride-3 loads from the
            ! (3, n) state cost 8.2 ns per element here, against 4.4 without
            !GCC$ novector
            do k = 1, count
               gathered(k, 1) = x(1, j0 + k) - x(1, i0 + k)
               gathered(k, 2) = x(2, j0 + k) - x(2, i0 + k)
               gathered(k, 3) = x(3, j0 + k) - x(3, i0 + k)
               gathered(k, 4) = v(1, j0 + k) - v(1, i0 + k)
               gathered(k, 5) = v(2, j0 + k) - v(2, i0 + k)
               gathered(k, 6) = v(3, j0 + k) - v(3, i0 + k)
            end do
         end do
      end do
   end subroutine gather_runs

   !> gather_runs from a structure-of-arrays state: unit-stride streams, vectorised
   subroutine gather_runs_soa(x, v, sorted, run_first, run_length)
      real(dp), intent(in) :: x(n, 3), v(n, 3)
      integer, intent(in) :: sorted(2, m), run_first(:), run_length(:)
      integer :: run, first, count, k, i0, j0, done

      do run = 1, size(run_first)
         do done = 0, run_length(run) - 1, 64
            first = run_first(run) + done
            count = min(64, run_length(run) - done)
            i0 = sorted(1, first) - 1
            j0 = sorted(2, first) - 1
            do k = 1, count
               gathered(k, 1) = x(j0 + k, 1) - x(i0 + k, 1)
               gathered(k, 2) = x(j0 + k, 2) - x(i0 + k, 2)
               gathered(k, 3) = x(j0 + k, 3) - x(i0 + k, 3)
               gathered(k, 4) = v(j0 + k, 1) - v(i0 + k, 1)
               gathered(k, 5) = v(j0 + k, 2) - v(i0 + k, 2)
               gathered(k, 6) = v(j0 + k, 3) - v(i0 + k, 3)
            end do
         end do
      end do
   end subroutine gather_runs_soa

   subroutine run_lattice()
      real(dp), allocatable :: x(:, :), v(:, :), a(:, :), a_old(:, :), f(:, :), inverse_mass(:)
      real(dp), allocatable :: rest(:), inverse_rest(:), area(:), damping(:), c(:, :)
      real(dp) :: t0, trials(5), h
      integer :: r, trial, i, p

      allocate(x(n, 3), v(n, 3), a(n, 3), a_old(n, 3), f(n, 3), inverse_mass(n))
      call lattice_start(x, v, inverse_mass)
      call element_data(rest, inverse_rest, area, damping, c)
      h = 1e-7_dp
      call lattice_forces(x, v, rest, inverse_rest, area, damping, c, f)
      call check_lattice(x, v, rest, inverse_rest, area, damping, c, f)
      do i = 1, 3
         a(:, i) = f(:, i)*inverse_mass
      end do
      trials = 0.0_dp
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            ! kick-drift-kick, one force evaluation a step
            do i = 1, 3
               do p = 1, n
                  x(p, i) = x(p, i) + h*(v(p, i) + 0.5_dp*h*a(p, i))
                  a_old(p, i) = a(p, i)
               end do
            end do
            call lattice_forces(x, v, rest, inverse_rest, area, damping, c, f)
            do i = 1, 3
               do p = 1, n
                  a(p, i) = f(p, i)*inverse_mass(p)
                  v(p, i) = v(p, i) + 0.5_dp*h*(a_old(p, i) + a(p, i))
               end do
            end do
         end do
         trials(trial) = seconds() - t0
      end do
      if (.not. all(abs(x) < 1e3_dp)) print *, "unstable"
      call report("lattice", median_of(trials), repeats)
   end subroutine run_lattice

   !> the lattice step with its kick and the next step's drift fused into
   !> one pass over the nodes (the update pynet's Verlet path makes): after
   !> the forces, a = f/m, v += h (a_old + a)/2, x += h (v + h a/2) in one loop
   subroutine run_lattice_fused()
      real(dp), allocatable :: x(:, :), v(:, :), a(:, :), f(:, :), inverse_mass(:)
      real(dp), allocatable :: rest(:), inverse_rest(:), area(:), damping(:), c(:, :)
      real(dp) :: t0, trials(5), h, a_new
      integer :: r, trial, i, p

      allocate(x(n, 3), v(n, 3), a(n, 3), f(n, 3), inverse_mass(n))
      call lattice_start(x, v, inverse_mass)
      call element_data(rest, inverse_rest, area, damping, c)
      h = 1e-7_dp
      call lattice_forces(x, v, rest, inverse_rest, area, damping, c, f)
      do i = 1, 3
         a(:, i) = f(:, i)*inverse_mass
         x(:, i) = x(:, i) + h*(v(:, i) + 0.5_dp*h*a(:, i))
      end do
      trials = 0.0_dp
      do trial = 1, 5
         t0 = seconds()
         do r = 1, repeats
            call lattice_forces(x, v, rest, inverse_rest, area, damping, c, f)
            do i = 1, 3
               do p = 1, n
                  a_new = f(p, i)*inverse_mass(p)
                  v(p, i) = v(p, i) + 0.5_dp*h*(a(p, i) + a_new)
                  x(p, i) = x(p, i) + h*(v(p, i) + 0.5_dp*h*a_new)
                  a(p, i) = a_new
               end do
            end do
         end do
         trials(trial) = seconds() - t0
      end do
      if (.not. all(abs(x) < 1e3_dp)) print *, "unstable"
      call report("lattice_fused", median_of(trials), repeats)
   end subroutine run_lattice_fused

   !> the lattice's starting state: nodes on a 0.4004 m grid (every element
   !> 0.1 % stretched), small random velocities, equal masses
   subroutine lattice_start(x, v, inverse_mass)
      real(dp), intent(out) :: x(n, 3), v(n, 3), inverse_mass(n)
      integer :: i, j, p

      do j = 1, nx
         do i = 1, nx
            p = i + (j - 1)*nx
            x(p, :) = [0.4004_dp*i, 0.4004_dp*j, 0.0_dp]
         end do
      end do
      call random_number(v)
      v = 1e-3_dp*(v - 0.5_dp)
      inverse_mass = 1.0_dp/3.1e-4_dp
   end subroutine lattice_start

   !> the lattice's forces against a plain loop over an element list (the
   !> same law, one element at a time): prints the largest difference
   !> relative to the largest force, so the timed kernel is known to be right
   subroutine check_lattice(x, v, rest, inverse_rest, area, damping, c, f)
      real(dp), intent(in) :: x(n, 3), v(n, 3), rest(m), inverse_rest(m), area(m), damping(m), c(4, m), f(n, 3)
      real(dp) :: g(n, 3), t(3), d(1, 6), z(1)
      integer :: i, j, p, e, ends(2, m)

      e = 0
      do j = 1, nx
         do i = 1, nx - 1
            e = e + 1
            p = i + (j - 1)*nx
            ends(:, e) = [p, p + 1]
         end do
      end do
      do p = 1, n - nx
         e = e + 1
         ends(:, e) = [p, p + nx]
      end do
      g = 0.0_dp
      do e = 1, m
         d(1, 1:3) = x(ends(2, e), :) - x(ends(1, e), :)
         d(1, 4:6) = v(ends(2, e), :) - v(ends(1, e), :)
         call tension_law(1, d(:, 1), d(:, 2), d(:, 3), d(:, 4), d(:, 5), d(:, 6), rest(e:e), &
            & inverse_rest(e:e), area(e:e), damping(e:e), c(:, e:e), t(1:1), t(2:2), t(3:3))
         g(ends(1, e), :) = g(ends(1, e), :) + t
         g(ends(2, e), :) = g(ends(2, e), :) - t
      end do
      z = maxval(abs(f - g))/maxval(abs(g))
      write (*, '(a, 1x, es12.5)') "lattice_check", z(1)
   end subroutine check_lattice

   !> tension forces of the structured net: rows of nx - 1 horizontal
   !> elements (p, p + 1), then the vertical elements (p, p + nx), each in
   !> contiguous loops; element forces then added to both ends by two loops
   subroutine lattice_forces(x, v, rest, inverse_rest, area, damping, c, f)
      real(dp), intent(in) :: x(n, 3), v(n, 3), rest(m), inverse_rest(m), area(m), damping(m), c(4, m)
      real(dp), intent(out) :: f(n, 3)
      real(dp) :: dx(n), dy(n), dz(n), du(n), dv(n), dw(n), tx(n), ty(n), tz(n)
      integer :: j, p, q, k, first

      f = 0.0_dp
      do j = 1, nx
         first = (j - 1)*nx
         k = nx - 1
         do p = 1, k
            q = first + p
            dx(p) = x(q + 1, 1) - x(q, 1); dy(p) = x(q + 1, 2) - x(q, 2); dz(p) = x(q + 1, 3) - x(q, 3)
            du(p) = v(q + 1, 1) - v(q, 1); dv(p) = v(q + 1, 2) - v(q, 2); dw(p) = v(q + 1, 3) - v(q, 3)
         end do
         call tension_law(k, dx(1:k), dy(1:k), dz(1:k), du(1:k), dv(1:k), dw(1:k), rest(1:k), inverse_rest(1:k), &
            & area(1:k), damping(1:k), c(:, 1:k), tx(1:k), ty(1:k), tz(1:k))
         do p = 1, k
            q = first + p
            f(q, 1) = f(q, 1) + tx(p); f(q, 2) = f(q, 2) + ty(p); f(q, 3) = f(q, 3) + tz(p)
         end do
         do p = 1, k
            q = first + p + 1
            f(q, 1) = f(q, 1) - tx(p); f(q, 2) = f(q, 2) - ty(p); f(q, 3) = f(q, 3) - tz(p)
         end do
      end do
      k = n - nx
      do p = 1, k
         dx(p) = x(p + nx, 1) - x(p, 1); dy(p) = x(p + nx, 2) - x(p, 2); dz(p) = x(p + nx, 3) - x(p, 3)
         du(p) = v(p + nx, 1) - v(p, 1); dv(p) = v(p + nx, 2) - v(p, 2); dw(p) = v(p + nx, 3) - v(p, 3)
      end do
      call tension_law(k, dx(1:k), dy(1:k), dz(1:k), du(1:k), dv(1:k), dw(1:k), rest(1:k), inverse_rest(1:k), &
         & area(1:k), damping(1:k), c(:, 1:k), tx(1:k), ty(1:k), tz(1:k))
      do p = 1, k
         f(p, 1) = f(p, 1) + tx(p); f(p, 2) = f(p, 2) + ty(p); f(p, 3) = f(p, 3) + tz(p)
      end do
      do p = 1, k
         q = p + nx
         f(q, 1) = f(q, 1) - tx(p); f(q, 2) = f(q, 2) - ty(p); f(q, 3) = f(q, 3) - tz(p)
      end do
   end subroutine lattice_forces
end program kernel_floor
