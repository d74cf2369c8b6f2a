"""Every integrator on a problem with an exact solution, and its order.

The problem: a point mass hanging from a fixed node on one undamped Kevlar
element in uniform gravity, no air. It stays taut, so it is the linear
oscillator x'' = -(k/M)(x - x_eq) exactly (k = EA/l0, M the node's lumped
mass): the x' = -x test of every method, with a known solution. On it the
linearly implicit ROS2 ('rosenbrock') has a second exact answer at any step:
its stability function R(i omega h) per step. Events: a cap in free flight
in vacuum fires the two-step trigger at L_s/v1 exactly.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pynet

G = 9.80665
L0, D, POINT_MASS, AMPLITUDE = 1.0, 1.0e-3, 2.0, 1.0e-4


def oscillator():
    area = math.pi * D**2 / 4
    k = pynet.KEVLAR_49.modulus * area / L0
    mass = POINT_MASS + 0.5 * pynet.KEVLAR_49.density * area * L0
    stretch = mass * G / k
    mesh = pynet.Mesh(position=[[0, 0, 0], [0, 0, -(L0 + stretch + AMPLITUDE)]], element_nodes=[[0, 1]],
                      rest_length=[L0], diameter=[D], point_mass=[0.0, POINT_MASS], hold_group=[-1, 0])
    omega = math.sqrt(k / mass)
    return mesh, omega, L0 + stretch


def run(method, t_end, interval, **solver):
    mesh, omega, equilibrium = oscillator()
    case = pynet.Case(mesh, scene=pynet.Scene("ground", air_density=0.0),
                      material=pynet.Material(damping_ratio=0.0),
                      solver=pynet.Solver(method=method, **solver), output=pynet.Output(t_end=t_end, interval=interval))
    ds = case.run()
    assert ds.attrs["status"] == "completed" and ds.attrs["integrator"] == method
    t = ds.time.values
    exact = -(equilibrium + AMPLITUDE * np.cos(omega * t))
    error = np.abs(ds.position.values[:, 1, 2] - exact).max()
    return ds, error, omega


# h omega = 1.27 on a single mode holding all the energy: stable, not
# accurate (its energy swings by ~8 %), which the core reports
@pytest.mark.filterwarnings("ignore::pynet.exceptions.AccuracyWarning")
def test_verlet_picks_its_step_from_the_stability_bound():
    """With no h_init the fixed step is safety x 2/omega_bound; here the
    Gershgorin bound 2k/M on the free node is 2 omega^2 (its one element counts
    twice), so h = 0.9 x 2/(sqrt(2) omega) = 1.27/omega: stable, and it
    keeps the oscillation's amplitude (a symplectic method has no drift)."""
    ds, error, omega = run("verlet", t_end=0.05, interval=0.001, safety=0.9)
    steps = int(ds.attrs["steps_accepted"])
    h = 0.05 / steps
    assert h == pytest.approx(0.9 * 2 / (math.sqrt(2) * omega), rel=0.02)
    # the energy oscillates but does not drift over ~400 periods
    energy = (ds.energy_kinetic + ds.energy_elastic + ds.energy_gravity).values
    assert np.ptp(energy[len(energy) // 2:]) <= 1.2 * np.ptp(energy[:len(energy) // 2]) + 1e-12
    assert error < 2 * AMPLITUDE  # bounded: the phase error grows, the amplitude does not


def fixed_step(h):
    """Solver knobs for steps of exactly h: tolerances so loose that nothing is rejected."""
    return dict(h_init=h, h_max=h, rtol=0.5, atol=1.0, energy_atol=1e6)


@pytest.mark.parametrize("method, order, steps", [("verlet", 2, (400, 800, 1600)),
                                                  # 8-16 steps over 1.25 periods: at 32 the error
                                                  # (4e-16 m) is already the rounding of a 1 m position
                                                  ("dop853", 8, (8, 11, 16)),
                                                  ("rosenbrock", 2, (100, 200, 400))])
def test_order_of_convergence(method, order, steps):
    # (Dormand-Prince's order 5 and its dense output's order 4 are measured in
    # tests/test_physics.py on the same oscillator.)
    """Fixed steps (h_init = h_max, tolerances so loose that nothing is
    rejected): the error after 1.25 periods falls as h^order. (At a whole
    period the mass is at a turning point, where a phase error shows only in
    second order: a quarter period later it passes the equilibrium at full
    speed and the error is first order in the phase error.)"""
    _, omega, _ = oscillator()
    t_end = 1.25 * 2 * math.pi / omega
    errors = []
    for n in steps:
        h = t_end / n
        ds, error, _ = run(method, t_end=t_end, interval=t_end, **fixed_step(h))
        assert int(ds.attrs["steps_rejected"]) == 0 and int(ds.attrs["steps_accepted"]) == n
        errors.append(error)
    slopes = -np.diff(np.log(errors)) / np.diff(np.log(steps))
    assert np.all(np.abs(slopes - order) < 0.3), (errors, slopes)


def test_dop853_costs_twelve_evaluations_per_step_and_three_for_dense_output():
    """FSAL: 12 evaluations per accepted step plus the first f; the order-7
    extension costs 3 more, only on a step whose interior is asked for."""
    _, omega, _ = oscillator()
    h = 0.5 / omega
    ds, _, _ = run("dop853", t_end=10 * h, interval=10 * h, **fixed_step(h))
    assert int(ds.attrs["rhs_evaluations"]) == 1 + 12 * 10
    ds, _, _ = run("dop853", t_end=10 * h, interval=5 * h, **fixed_step(h))  # records at step ends
    assert int(ds.attrs["rhs_evaluations"]) == 1 + 12 * 10
    ds, _, _ = run("dop853", t_end=10 * h, interval=2.5 * h, **fixed_step(h))  # 2 records inside steps
    assert int(ds.attrs["rhs_evaluations"]) == 1 + 12 * 10 + 3 * 2


def test_dop853_dense_output_is_of_order_seven():
    """One step of size h from the exact initial state, a record at h/2: the
    interpolant's error there is its local error, O(h^8) for the order-7
    extension (the step's end has the method's local error, O(h^9) or better)."""
    mesh, omega, equilibrium = oscillator()
    errors = []
    products = (1.6, 1.1, 0.8)  # omega h
    for wh in products:
        h = wh / omega
        ds, _, _ = run("dop853", t_end=h, interval=h / 2, **fixed_step(h))
        assert int(ds.attrs["steps_accepted"]) == 1
        exact = -(equilibrium + AMPLITUDE * math.cos(omega * h / 2))
        errors.append(abs(float(ds.position.values[1, 1, 2]) - exact))
    slopes = np.diff(np.log(errors)) / np.diff(np.log(products))
    assert np.all(np.abs(slopes - 8) < 0.4), (errors, slopes)


GAMMA = 1 + 1 / math.sqrt(2)


def ros2_stability(z):
    """R(z) of ROS2 (Verwer et al. 1999): (1 + (1 - 2g) z + (g^2 - 2g + 1/2) z^2) / (1 - g z)^2."""
    return (1 + (1 - 2 * GAMMA) * z + (GAMMA**2 - 2 * GAMMA + 0.5) * z**2) / (1 - GAMMA * z) ** 2


@pytest.mark.parametrize("omega_h", [0.5, 5.0, 50.0])
def test_rosenbrock_on_a_stiff_tether_follows_its_stability_function(omega_h):
    """Fixed steps up to omega h = 50, 35 times Verlet's stability limit
    (sqrt 2, from the Gershgorin bound) and 15 times that of DOPRI5 (3.3 on
    the imaginary axis): the method stays stable and its displacement from
    the static equilibrium after N steps is A Re R(i omega h)^N exactly (the
    problem is linear and its Jacobian is exact). R(i 50) = 0.017: the
    unresolved axial oscillation is damped out in a few steps (L-stability);
    at omega h = 0.5 it keeps 91 % per step. The energy of the damped
    ringing leaves the budget as numerical loss, and the run says so."""
    _, omega, equilibrium = oscillator()
    h, n = omega_h / omega, 20
    with pytest.warns(pynet.AccuracyWarning, match="energy budget is open"):
        ds, _, _ = run("rosenbrock", t_end=n * h, interval=h, **fixed_step(h))
    assert int(ds.attrs["steps_accepted"]) == n and int(ds.attrs["steps_rejected"]) == 0
    displacement = -ds.position.values[:, 1, 2] - equilibrium
    theory = AMPLITUDE * np.real(ros2_stability(1j * omega_h) ** np.arange(n + 1))
    np.testing.assert_allclose(displacement, theory, rtol=0, atol=1e-11 * AMPLITUDE + 1e-15)
    assert abs(ros2_stability(1j * omega_h)) < 1


def test_rosenbrock_keeps_order_two_with_air_outside_its_jacobian():
    """IMEX: the Jacobian holds only the tether's stiffness and damping;
    gravity and a strong bluff drag in a side wind (2 N against 20 N of
    weight) are explicit. A W-method keeps its order with any Jacobian: the
    error of a damped pendulum against DOP853 at rtol 1e-13 (which DOPRI5 at
    1e-12 confirms to 4e-14 m) falls as h^2."""
    angle = math.radians(30.0)
    k = pynet.KEVLAR_49.modulus * math.pi * D**2 / 4 / L0
    length = L0 + POINT_MASS * G * math.cos(angle) / k  # near the static stretch: no axial ringing

    def case(method, **solver):
        mesh = pynet.Mesh(position=[[0, 0, 0], [length * math.sin(angle), 0, -length * math.cos(angle)]],
                          element_nodes=[[0, 1]], rest_length=[L0], diameter=[D], point_mass=[0.0, POINT_MASS],
                          hold_group=[-1, 0], drag_area=[0.0, 0.05])
        return pynet.Case(mesh, scene=pynet.Scene("ground", wind=(0.0, 8.0, 0.0)),
                          solver=pynet.Solver(method=method, **solver), output=pynet.Output(t_end=0.1, interval=0.1))

    reference = case("dop853", rtol=1e-13, atol=1e-13).run()
    assert float(reference.energy_air[-1]) > 5e-3 and float(reference.energy_damping[-1]) > 0
    end = reference.position.values[-1, 1]
    check = case("dopri5", rtol=1e-12, atol=1e-12).run().position.values[-1, 1]
    assert np.abs(check - end).max() < 1e-12
    steps = (200, 400, 800)
    errors = [np.abs(case("rosenbrock", **fixed_step(0.1 / n)).run().position.values[-1, 1] - end).max()
              for n in steps]
    slopes = -np.diff(np.log(errors)) / np.diff(np.log(steps))
    assert np.all(np.abs(slopes - 2) < 0.15), (errors, slopes)


def lone_cap_case(method, **solver):
    """A cap alone at the centre, four bullets tied to it by slack 100 m tethers,
    in vacuum: the cap flies at v1, so the trigger fires at L_s/v1 exactly."""
    v1, ignition = 10.0, 3.0
    angle = 2 * math.pi * np.arange(4) / 4
    position = np.vstack([[0.0, 0.0, 0.0], np.stack([2 * np.cos(angle), 2 * np.sin(angle), 0 * angle], axis=1)])
    mesh = pynet.Mesh(position=position, element_nodes=[[0, k + 1] for k in range(4)], rest_length=100.0,
                      diameter=1e-4, attributes={"corner_nodes": [1, 2, 3, 4], "centre_node": 0})
    canister = pynet.Canister(radius=0.15, depth=0.3, axis=(1.0, 2.0, -2.0))
    launch = pynet.two_step(v1, 15.0, 25.0, ignition, bullet_mass=1.5, cap_mass=1.0, canister=canister)
    return pynet.Case(mesh, launch, scene="vacuum", solver=pynet.Solver(method=method, **solver),
                      output=pynet.Output(t_end=0.35, interval=0.007)), ignition / v1


@pytest.mark.parametrize("method", ["dop853", "rosenbrock"])
def test_two_step_trigger_fires_at_ignition_length_over_cap_speed(method):
    """The event is located on the method's dense output inside a long step
    over free flight; every record (also those inside that step) is on the
    cap's straight line."""
    case, fired = lone_cap_case(method, rtol=1e-10, atol=1e-10)
    ds = case.run()
    assert ds.attrs["status"] == "completed" and ds.attrs["integrator"] == method
    assert abs(float(ds.trigger_time.values[0]) - fired) < 1e-9
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    error = np.linalg.norm(ds.position.values[:, 0] - np.outer(ds.time.values * 10.0, axis), axis=1)
    assert error.max() < 1e-11, error.max()


@pytest.mark.parametrize("method, tolerance", [("dop853", 1e-6), ("rosenbrock", 1e-4)])
def test_executable_and_python_agree(tmp_path, method, tolerance):
    """The same launch of a 4 m hexagonal net through both doors: the same
    numbers. (ROS2 is of order 2: at rtol 1e-6 it would take 160k steps here.)"""
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    case = pynet.Case(net, launch, scene="ground", solver=pynet.Solver(method=method, rtol=tolerance, atol=tolerance),
                      output=pynet.Output(t_end=0.3, interval=0.02))
    case.write(tmp_path, "case")
    result = subprocess.run([pynet._core.executable(), "case.nml", "-o", "a.nc"], capture_output=True, text=True,
                            cwd=tmp_path, timeout=120)
    assert result.returncode == 0, result.stderr
    python = case.run(path=tmp_path / "b.nc")
    with pynet.open_dataset(tmp_path / "a.nc") as exe:
        assert exe.attrs["integrator"] == python.attrs["integrator"] == method
        # the case exercises both: a trigger, and tethers that went taut (damping
        # dissipated; tension at the record times alone may all fall on slack moments)
        assert float(exe.trigger_time[0]) > 0 and float(exe.energy_damping[-1]) > 0
        for key in ("steps_accepted", "steps_rejected", "rhs_evaluations", "linear_iterations"):
            assert exe.attrs[key] == python.attrs[key], key
        for name in ("position", "velocity", "tension", "energy_damping", "energy_air", "trigger_time"):
            np.testing.assert_allclose(python[name].values, exe[name].values, rtol=1e-12, atol=0, err_msg=name)


def test_verlet_and_dopri5_agree_on_a_launch():
    """The same two-step launch of a 4 m hexagonal net by both methods: the
    trigger time and the bullets' track agree to within the methods' errors."""
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    results = {}
    for method, tolerance in (("dopri5", 1e-9), ("verlet", 1e-6)):
        case = pynet.Case(net, launch, scene="ground", solver=pynet.Solver(method=method, rtol=tolerance,
                                                                           atol=tolerance),
                          output=pynet.Output(t_end=0.3, interval=0.01))
        results[method] = case.run()
    a, b = results["dopri5"], results["verlet"]
    # Verlet locates the event on its cubic Hermite interpolant: a few us here
    assert float(a.trigger_time[0]) == pytest.approx(float(b.trigger_time[0]), abs=1e-5)
    bullets = a.attrs["corner_nodes"]
    gap = np.abs(a.position.isel(node=bullets).values - b.position.isel(node=bullets).values).max()
    assert gap < 1e-3, gap
    closure = float(np.abs(pynet.energy_budget(b).closure).max()) / float(b.energy_input[-1])
    assert closure < 1e-2, closure


# ----------------------------------------------- the PI step-size controller

CASES = Path(__file__).resolve().parents[1] / "cases"


def quick_steps(tmp_path, method, beta):
    """Accepted + rejected steps of cases/quick.nml with this method and beta,
    capped at 200 000 steps (the case takes about 21 000 with DOPRI5 at the
    default beta) so that a collapsing step fails fast."""
    case = pynet.Case.from_namelist(CASES / "quick.nml")
    case.solver = dataclasses.replace(case.solver, method=method, beta=beta, max_steps=200_000)
    ds = case.run(tmp_path / f"{method}_{beta}.nc")
    return int(ds.attrs["steps_accepted"]) + int(ds.attrs["steps_rejected"])


@pytest.mark.parametrize("method, bound", [("dopri5", 0.1), ("dop853", 0.0625)])
def test_pi_controller_at_its_largest_beta_costs_what_the_default_does(tmp_path, method, bound):
    """Hairer's PI rule h' = h safety err^-alpha err_old^beta, alpha = 1/k -
    0.75 beta, is a linear recurrence in log h whose roots leave the unit
    circle at k beta = 4/7: beyond it (DOPRI5 at beta 0.2, k = 5) a small error
    shrinks the step, and quick.nml ran 10 million steps of 5e-17 s. The bound
    keeps k beta <= 1/2; at the bound the run costs at most twice the default."""
    default = quick_steps(tmp_path, method, 0.04)
    at_bound = quick_steps(tmp_path, method, bound)
    print(f"{method}: {default} steps at beta 0.04, {at_bound} at beta {bound}")
    assert at_bound <= 2 * default


@pytest.mark.parametrize("method, beta, bound", [("dopri5", 0.2, "0.1"), ("dopri5", 0.12, "0.1"),
                                                 ("dop853", 0.1, "0.0625"), ("rosenbrock", 0.3, "0.25")])
def test_beta_past_the_stable_bound_is_refused_by_both_doors(tmp_path, method, beta, bound):
    case = pynet.Case.from_namelist(CASES / "quick.nml")
    case.solver = dataclasses.replace(case.solver, method=method, beta=beta)
    with pytest.raises(pynet.InputError) as info:
        case.run(tmp_path / "python.nc")
    assert "beta" in str(info.value) and f"[0, {bound}]" in str(info.value) and method in str(info.value)
    nml = case.write(tmp_path, "case")
    result = subprocess.run([pynet._core.executable(), "-q", "-o", "exe.nc", str(nml)], capture_output=True,
                            text=True, cwd=tmp_path, timeout=60)
    assert result.returncode == 1 and result.stderr.startswith("error: solver: beta must be in [0, " + bound)
    assert not (tmp_path / "exe.nc").exists() and not (tmp_path / "python.nc").exists()


# ----------------------------- a tether at rest length, at tight tolerances

N_LINKS, HANGING_MASS = 30, 1.0


def hanging_tether():
    """30 Kevlar elements (1 m, d = 1 mm) straight down from a held node, at
    rest length, 1 kg at the lower end, in gravity, no air. Each element's
    strain starts as round-off, so its tension law switches on and off."""
    position = np.zeros((N_LINKS + 1, 3))
    position[:, 2] = -np.linspace(0.0, L0, N_LINKS + 1)
    return pynet.Mesh(position=position, element_nodes=[[i, i + 1] for i in range(N_LINKS)],
                      rest_length=[L0 / N_LINKS] * N_LINKS, diameter=[D] * N_LINKS,
                      point_mass=[0.0] * N_LINKS + [HANGING_MASS], hold_group=[-1] + [0] * N_LINKS)


#: the tightest tolerance each method is meant for: ROS2's order-1 estimate
#: needs h ~ sqrt(rtol): 130 000 steps at 1e-10 (with damping) for accuracy alone
TIGHT = {"dopri5": 1e-12, "dop853": 1e-12, "rosenbrock": 1e-7, "verlet": 1e-12}


@pytest.mark.parametrize("method", list(TIGHT))
def test_tether_at_rest_length_at_tight_tolerance(method):
    """The commonest starting state. Before, DOP853 at rtol 1e-12 shrank its
    step to 1.3e-8 s and ran out of 200 000 steps at t = 1.2e-3 s (DOPRI5: 6200
    steps): the stage states' rounding (eps |x|) makes tension noise k eps |x|,
    which its order-8 estimate amplifies; the step fell as 1/E. The adaptive
    methods no longer ask their estimate to resolve what that noise alone makes.
    The answer: the spring-mass of k = EA/L and M + m/3, released from rest,
    z = -L - delta (1 - cos w t) with delta = (M + m/2) g / k."""
    rtol = TIGHT[method]
    case = pynet.Case(hanging_tether(), scene=pynet.Scene("ground", air_density=0.0),
                      material=pynet.Material(damping_ratio=0.0),
                      solver=pynet.Solver(method=method, rtol=rtol, atol=rtol, max_steps=30_000),
                      output=pynet.Output(t_end=0.01, interval=0.0005))
    ds = case.run()
    steps = int(ds.attrs["steps_accepted"]) + int(ds.attrs["steps_rejected"])
    area = math.pi * D**2 / 4
    k = pynet.KEVLAR_49.modulus * area / L0
    tether_mass = pynet.KEVLAR_49.density * area * L0
    omega = math.sqrt(k / (HANGING_MASS + tether_mass / 3))
    delta = (HANGING_MASS + tether_mass / 2) * G / k
    t = ds.time.values
    exact = -L0 - delta * (1 - np.cos(omega * t))
    error = np.abs(ds.position.values[:, -1, 2] - exact).max()
    print(f"{method} rtol {rtol:g}: {steps} steps, max error {error:.3g} m of delta {delta:.3g} m")
    assert ds.attrs["status"] == "completed"
    assert error < 1e-5 * delta
