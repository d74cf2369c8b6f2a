"""Hard cases, quick versions (the full ones are studies/hard_cases.py).

Each integrator the solver accepts (asked from the solver itself, so a new
method is tested as soon as it exists) either stays stable and physically
right on every hard case, or stops with a typed pynet error that names the
cause; a crash or a silent wrong result fails. "Right" is checked against
quantities with an independent reason: closed-form restitution of a
snapping tether, a pendulum's elliptic-integral period, conservation of
momentum in vacuum, the energy budget, two methods against each other.

Cases: the tether modulus E x100; a bullet-to-node mass ratio of 1e4; a
slack tether snapping taut at 100 and 1000 m/s; 10^5 nodes (a few steps);
a 60 s run. And the Verlet step bound with damping, which the first of
these exposed (the bound used to exceed the scheme's stability limit).
"""

from __future__ import annotations

import math
import re
import subprocess

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import ellipk

import pynet

G = 9.80665


def solver_methods() -> tuple[str, ...]:
    """The method names the Fortran core accepts, from its own error message."""
    mesh = pynet.Mesh(position=[[0, 0, 0]], element_nodes=np.zeros((0, 2), int), rest_length=[], diameter=[],
                      point_mass=[1.0])
    try:
        pynet.Case(mesh, solver=pynet.Solver(method="no-such-method"), output=pynet.Output(t_end=1e-3)).run()
    except pynet.InputError as error:
        names = re.findall(r"'([a-z0-9_]+)'", str(error).split("got")[0])
        if names:
            return tuple(names)
    return ("dopri5", "verlet")


METHODS = solver_methods()


def solver(method: str, accuracy: str = "normal") -> pynet.Solver:
    """Each method's setting for a hard case: adaptive ones by tolerance, Verlet by its bound."""
    if method == "verlet":
        return pynet.Solver(method="verlet")
    tolerance = {"normal": 1e-6, "tight": 1e-9}[accuracy]
    return pynet.Solver(method=method, rtol=tolerance, atol=tolerance)


def closure(ds) -> float:
    """Largest energy-budget closure relative to the largest kinetic + elastic energy."""
    budget = pynet.energy_budget(ds)
    return float(np.abs(budget.closure).max()) / float((ds.energy_kinetic + ds.energy_elastic).max())


def run_or_typed_error(case):
    """The run's Dataset, or None if it stopped with a typed pynet error naming its cause."""
    try:
        ds = case.run()
    except pynet.SolverError as error:
        assert re.search(r"step|non-finite|max_steps", str(error)), error
        return None
    assert ds.attrs["status"] == "completed"
    assert np.all(np.isfinite(ds.position.values)) and np.all(np.isfinite(ds.velocity.values))
    return ds


# ---------------------------------------------------------------------------
# Verlet's step bound with damping (found by the chain of the MoorDyn bench)
# ---------------------------------------------------------------------------

def verlet_spectral_radius(h, omega, gamma):
    """Spectral radius of pynet's Verlet map on x'' = -omega^2 x - gamma x' (state x, v, stored a;
    the force at the new position with the predicted velocity v + h a; fortran/core/pynet_verlet.f90)."""
    x1 = np.array([1.0, h, h * h / 2])
    predicted = np.array([0.0, 1.0, h])
    a1 = -omega**2 * x1 - gamma * predicted
    v1 = np.array([0.0, 1.0, h / 2]) + h / 2 * a1
    return max(abs(np.linalg.eigvals(np.array([x1, v1, a1]))))


def verlet_limit(omega, gamma):
    """Largest stable step of that map, by bisection on the spectral radius."""
    lo, hi = 1e-9 / omega, 2.0 / omega
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if verlet_spectral_radius(mid, omega, gamma) <= 1 + 1e-12 else (lo, mid)
    return lo


# at 0.99 of its stability limit Verlet is stable but far from accurate: its
# damping quadrature leaves the budget open by ~5e-2, which the core reports
@pytest.mark.filterwarnings("ignore::pynet.exceptions.AccuracyWarning")
def test_verlet_step_keeps_the_damped_scheme_stable():
    """A taut chain of 31 damped elements (zeta 0.25) between two anchors,
    started in its alternating (stiffest) mode. On its free nodes the
    Gershgorin bounds are omega^2 = 4k/m and gamma = 4c/m, tight for that
    mode, with gamma/omega = 4 zeta = 1. The step must be safety x the
    limit of the map above for those bounds, and at safety 0.99 the mode
    must decay (the former bound, 2/(sqrt(w^2 + g^2/4) + g/2), is 1.49
    times that limit here: the mode grew until the state was non-finite)."""
    zeta, d, l0, prestrain, elements = 0.25, 1e-3, 0.1, 1e-3, 31
    material = pynet.Material(damping_ratio=zeta)
    area = math.pi * d * d / 4
    element_mass = material.density * area * l0
    k = material.modulus * area / l0
    c = 2 * zeta * area * math.sqrt(material.density * material.modulus)
    omega, gamma = math.sqrt(4 * k / element_mass), 4 * c / element_mass
    assert gamma / omega == pytest.approx(1.0)
    limit = verlet_limit(omega, gamma)
    assert limit == pytest.approx(2 / (math.sqrt(omega**2 + gamma**2) + gamma), rel=1e-9)
    x = np.arange(elements + 1) * l0 * (1 + prestrain)
    x[1:-1] += 0.2 * prestrain * l0 * (-1.0) ** np.arange(1, elements)  # stays taut: strain 0.2 to 1.8 x prestrain
    hold = np.zeros(elements + 1, int)
    hold[[0, -1]] = -1
    mesh = pynet.Mesh(position=np.stack([x, 0 * x, 0 * x], 1), rest_length=l0, diameter=d, hold_group=hold,
                      element_nodes=np.stack([np.arange(elements), np.arange(1, elements + 1)], 1))
    for safety in (0.9, 0.99):
        t_end = 400 * limit
        case = pynet.Case(mesh, scene="vacuum", material=material, solver=pynet.Solver(method="verlet", safety=safety),
                          output=pynet.Output(t_end=t_end, interval=t_end / 4))
        ds = run_or_typed_error(case)
        assert ds is not None, f"Verlet at safety {safety} stopped on the damped chain"
        assert t_end / int(ds.attrs["steps_accepted"]) == pytest.approx(safety * limit, rel=0.01)
        offset = ds.position.values[:, 1:-1, 0] - x[None, 1:-1] + (x[1:-1] - np.arange(1, elements) * l0 * (1 + prestrain))
        assert np.abs(offset[-1]).max() < 1e-2 * np.abs(offset[0]).max(), safety  # what is left: the slow modes


def test_verlet_at_its_default_safety_is_accurate_on_a_damped_chain():
    """A 10 m Kevlar line of 20 damped segments (zeta 0.1, so gamma/omega =
    0.4 on the Gershgorin bounds) with a 2 kg end mass swinging from 30
    degrees: at safety 0.9 Verlet must agree with DOPRI5 at rtol 1e-10
    (with the former bound, 21 % above the scheme's limit, the stiffest
    mode grew until the clamp held it: 8.7e-5 of the length at 0.5 s)."""
    segments, length, angle = 20, 10.0, math.radians(30.0)
    s = np.linspace(0.0, 1.0, segments + 1)[:, None]
    position = s * length * 1.0001 * np.array([math.sin(angle), 0.0, -math.cos(angle)])
    point_mass = np.zeros(segments + 1)
    point_mass[-1] = 2.0
    hold = np.zeros(segments + 1, int)
    hold[0] = -1
    mesh = pynet.Mesh(position=position, element_nodes=np.stack([np.arange(segments), np.arange(1, segments + 1)], 1),
                      rest_length=length / segments, diameter=1e-3, point_mass=point_mass, hold_group=hold)
    case = pynet.Case(mesh, scene=pynet.Scene("ground", air_density=0.0), output=pynet.Output(t_end=0.5, interval=0.5))
    reference = case.replace(solver=pynet.Solver(rtol=1e-10, atol=1e-10)).run().position.values[-1, -1]
    verlet = case.replace(solver=pynet.Solver(method="verlet", safety=0.9)).run().position.values[-1, -1]
    assert np.linalg.norm(verlet - reference) / length < 1e-8


# ---------------------------------------------------------------------------
# A slack tether snapping taut at high speed: closed-form restitution
# ---------------------------------------------------------------------------

def snap_case(speed, damping_ratio=1.0, mass=1.0, d=1e-3, l0=1.0, gap=0.1):
    """A mass moving away from an anchor at ``speed`` on a slack element (``gap`` short of taut).

    While taut: m x'' = -k x - c x' from x = 0, x' = v, until the tension
    k x + c x' falls to zero (the clamp); then it coasts back at v_out. That
    gives the closed-form restitution v_out/v and dissipation, independent of
    the speed (the system is linear in v)."""
    material = pynet.Material(damping_ratio=damping_ratio)
    area = math.pi * d * d / 4
    m = mass + material.density * area * l0 / 2
    k = material.modulus * area / l0
    c = 2 * damping_ratio * area * math.sqrt(material.density * material.modulus)
    omega = math.sqrt(k / m)
    z = c / (2 * m * omega)
    wd = omega * math.sqrt(1 - z * z)

    def x(t):
        return speed / wd * math.exp(-z * omega * t) * math.sin(wd * t)

    def xdot(t):
        return speed * math.exp(-z * omega * t) * (math.cos(wd * t) - z * omega / wd * math.sin(wd * t))

    t_release = brentq(lambda t: k * x(t) + c * xdot(t), 0.5 * math.pi / wd, math.pi / wd)
    v_out = xdot(t_release)
    t_end = (l0 - (l0 - gap)) / speed + t_release + 0.5 * l0 / abs(v_out)
    mesh = pynet.Mesh(position=[[0, 0, 0], [l0 - gap, 0, 0]], element_nodes=[[0, 1]], rest_length=[l0],
                      diameter=[d], point_mass=[0.0, mass], velocity=[[0, 0, 0], [speed, 0, 0]], hold_group=[-1, 0])
    case = pynet.Case(mesh, scene="vacuum", material=material, output=pynet.Output(t_end=t_end, interval=t_end / 20))
    return case, v_out / speed, 0.5 * m * speed**2


@pytest.mark.parametrize("speed", [100.0, 1000.0])
@pytest.mark.parametrize("method", [m for m in METHODS if m != "verlet"])
def test_adaptive_methods_snap_with_the_closed_form_restitution(method, speed):
    """At 1000 m/s the strain reaches 2.5 and the whole taut phase lasts
    8 ms: the adaptive step must find both switches. rtol 1e-9 gives the
    restitution to 1e-6 and the dissipated energy to 1e-6 of the impact
    energy (measured: 1e-9)."""
    case, restitution, energy = snap_case(speed)
    ds = run_or_typed_error(case.replace(solver=solver(method, "tight")))
    assert ds is not None, f"{method} stopped on a snap at {speed} m/s"
    assert ds.velocity.values[-1, 1, 0] / speed == pytest.approx(restitution, abs=1e-6)
    assert float(ds.energy_damping[-1]) / energy == pytest.approx(1 - restitution**2, abs=1e-6)
    assert closure(ds) < 1e-6


@pytest.mark.parametrize("speed", [100.0, 1000.0])
def test_verlet_snaps_right_when_its_step_resolves_the_taut_phase(speed):
    """Safety 0.1: about 15 steps in the taut phase; restitution to 2e-3
    (first order in h at the switches, measured 2e-4 to 3e-3)."""
    case, restitution, energy = snap_case(speed)
    ds = run_or_typed_error(case.replace(solver=pynet.Solver(method="verlet", safety=0.1)))
    assert ds is not None
    assert ds.velocity.values[-1, 1, 0] / speed == pytest.approx(restitution, abs=5e-3)
    assert closure(ds) < 1e-2


@pytest.mark.xfail(strict=True, reason="open defect (issue 5, hard cases): at its default safety Verlet takes "
                   "1.7 steps per taut phase when the snapping node is the one that sets the step; the "
                   "unlocated switch makes an error of order the impact energy, and nothing reports it")
def test_verlet_at_default_safety_snaps_right():
    case, restitution, energy = snap_case(1000.0)
    ds = case.replace(solver=pynet.Solver(method="verlet")).run()
    assert ds.velocity.values[-1, 1, 0] / 1000.0 == pytest.approx(restitution, abs=5e-3)
    assert closure(ds) < 1e-2


def test_an_open_energy_budget_is_reported(tmp_path):
    """What the xfail above gets wrong is not silent: the core watches the
    energy budget record by record (fortran/core/pynet_budget.f90), stores the
    worst drift relative to the largest kinetic + elastic energy, the same
    measure as closure() here, and warns above 1e-2, through both doors."""
    case, _, _ = snap_case(1000.0)
    with pytest.warns(pynet.AccuracyWarning, match=r"energy budget is open by .* use a smaller rtol"):
        ds = case.replace(solver=pynet.Solver(method="verlet")).run()
    assert ds.attrs["energy_closure"] == pytest.approx(closure(ds), rel=1e-12)
    assert ds.attrs["energy_closure"] > 0.1
    assert "energy budget is open" in ds.attrs["warning"]
    nml = case.replace(solver=pynet.Solver(method="verlet")).write(tmp_path, "snap")
    result = subprocess.run([pynet._core.executable(), "-q", "-o", "snap.nc", str(nml)], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stderr.startswith("warning: the energy budget is open by"), result.stderr
    resolved = case.replace(solver=pynet.Solver(method="dopri5")).run()  # no warning: the filter would raise
    assert "warning" not in resolved.attrs
    assert resolved.attrs["energy_closure"] == pytest.approx(closure(resolved), rel=1e-12)
    assert resolved.attrs["energy_closure"] < 1e-3


# ---------------------------------------------------------------------------
# E x100, mass ratio 1e4, 10^5 nodes
# ---------------------------------------------------------------------------

def two_step_hexagon(modulus_scale, t_end):
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    return pynet.Case(net, launch, scene="ground", material=pynet.Material(modulus=200e9 * modulus_scale),
                      output=pynet.Output(t_end=t_end, interval=t_end / 10))


def test_stiff_tether_e_x100():
    """E x100 (2e13 Pa) on a two-step launch of a 4 m hexagon (61 nodes),
    0.15 s (the bullets fire at 0.1 s): every method stays stable, closes
    the energy budget (to 1e-3 of the energy; each quadrature and the state
    are integrated by the method itself) and puts the bullets where the
    others do (within 1 mm after 1.5 m of travel: the nodes are still in
    the window where runs converge, SPEC §7)."""
    case = two_step_hexagon(100.0, 0.15)
    bullets = case.mesh.attributes["corner_nodes"]
    finals = {}
    for method in METHODS:
        ds = run_or_typed_error(case.replace(solver=solver(method)))
        assert ds is not None, f"{method} stopped on E x100"
        assert closure(ds) < 1e-3, method
        finals[method] = ds.position.values[-1, bullets]
    first = next(iter(finals.values()))
    for method, final in finals.items():
        assert np.abs(final - first).max() < 1e-3, method


def test_bullet_to_node_mass_ratio_1e4():
    """A one-step launch of a 4 m square net (81 nodes) whose median node
    mass is 1e-4 of a bullet's, in vacuum, 0.1 s: momentum is conserved (no
    external force; the canister's support has nothing to cancel in vacuum)
    to round-off, the budget closes, and the methods agree on the bullets."""
    probe = pynet.rhombic_net(corners=4, diameter=4.0, grid=0.4, mass=1.0)
    node_mass = np.zeros(probe.n_node)
    element_mass = 1440.0 * math.pi / 4 * probe.diameter**2 * probe.rest_length
    np.add.at(node_mass, probe.element_nodes.ravel(), np.repeat(element_mass / 2, 2))
    net = pynet.rhombic_net(corners=4, diameter=4.0, grid=0.4, mass=1.5e-4 / np.median(node_mass))
    case = pynet.Case(net, pynet.one_step(15.0, 25.0, bullet_mass=1.5), scene="vacuum",
                      output=pynet.Output(t_end=0.1, interval=0.01))
    bullets = case.mesh.attributes["corner_nodes"]
    finals = {}
    for method in METHODS:
        ds = run_or_typed_error(case.replace(solver=solver(method)))
        assert ds is not None, f"{method} stopped at mass ratio 1e4"
        ratio = 1.5 / np.median(ds.node_mass.values - ds.node_point_mass.values)
        assert ratio == pytest.approx(1e4, rel=1e-6)
        momentum = pynet.momentum(ds).values
        assert np.abs(momentum - momentum[0]).max() < 1e-12 * np.abs(momentum[0]).max(), method
        assert closure(ds) < 1e-3, method
        finals[method] = ds.position.values[-1, bullets]
    first = next(iter(finals.values()))
    for method, final in finals.items():
        assert np.abs(final - first).max() < 1e-3, method


@pytest.mark.slow
def test_a_hundred_thousand_nodes():
    """A 56 m square net at h = 0.125 m (100,489 nodes, 200,344 elements),
    one-step launch in vacuum, the first 0.2 ms (some tens of steps): every
    method runs, momentum is conserved, the bullets fly at 15 m/s."""
    net = pynet.rhombic_net(corners=4, diameter=56.0, grid=0.125, mass=2.0)
    assert net.n_node > 1e5
    t_end = 2e-4
    case = pynet.Case(net, pynet.one_step(15.0, 25.0, bullet_mass=1.5), scene="vacuum",
                      output=pynet.Output(t_end=t_end, interval=t_end, write_tension=False))
    bullets = case.mesh.attributes["corner_nodes"]
    for method in METHODS:
        ds = run_or_typed_error(case.replace(solver=solver(method)))
        assert ds is not None, f"{method} stopped on 10^5 nodes"
        momentum = pynet.momentum(ds).values
        assert np.abs(momentum - momentum[0]).max() < 1e-9 * np.abs(momentum[0]).max(), method
        travelled = np.linalg.norm(ds.position.values[-1, bullets] - ds.position.values[0, bullets], axis=1)
        assert travelled == pytest.approx(15.0 * t_end, rel=1e-3), method


# ---------------------------------------------------------------------------
# A 60 s run
# ---------------------------------------------------------------------------

def test_sixty_seconds_of_a_pendulum():
    """2 kg on a 1 m Kevlar tether from 30 degrees, 60 s (29 swings, 13,000
    Verlet steps of 4.5 ms), 601 records: the last record is at exactly
    60 s, the mean period is the elliptic-integral period of a 1 m
    pendulum (to 1e-3: the tether stretches by 1e-4 and the records are
    0.1 s apart), the swing keeps its amplitude, the budget closes."""
    angle = math.radians(30.0)
    mesh = pynet.Mesh(position=[[0, 0, 0], [math.sin(angle), 0, -math.cos(angle)]], element_nodes=[[0, 1]],
                      rest_length=[1.0], diameter=[1e-3], point_mass=[0.0, 2.0], hold_group=[-1, 0])
    period = 4 * math.sqrt(1.0 / G) * ellipk(math.sin(angle / 2) ** 2)
    for method in METHODS:
        case = pynet.Case(mesh, scene=pynet.Scene("ground", air_density=0.0), solver=solver(method),
                          output=pynet.Output(t_end=60.0, interval=0.1, write_tension=False))
        ds = run_or_typed_error(case)
        assert ds is not None, f"{method} stopped on a 60 s run"
        t = ds.time.values
        assert t.size == 601 and t[-1] == 60.0
        x = ds.position.values[:, 1, 0]
        k = np.flatnonzero(np.sign(x[:-1]) != np.sign(x[1:]))
        crossings = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
        measured = 2 * (crossings[-1] - crossings[0]) / (len(crossings) - 1)
        assert measured == pytest.approx(period, rel=1e-3), method
        assert np.abs(x).max() == pytest.approx(math.sin(angle), rel=2e-3)
        assert np.abs(x[t > 50]).max() == pytest.approx(math.sin(angle), rel=2e-3), method
        assert closure(ds) < 1e-3, method
