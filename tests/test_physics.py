"""Physics of the compiled core against independent expected values.

Every expected value here comes from outside the Fortran: a closed-form
solution of the lumped model (oscillator, free fall, terminal fall, circular
orbit, pendulum, snapping tether), a conservation law, a convergence order,
or the independent numpy model ``pynet.testing.reference``. Each tolerance is
justified where it is set. Runs are small (at most 49 nodes, <= ~1500
records) so the whole file takes a few seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pynet
from pynet.testing import reference as ref

G = 9.80665  # standard gravity, the ground scene's default [m/s^2]
KEVLAR = pynet.Material()  # 1440 kg/m^3, 200 GPa, zeta = 0.1
NO_ELEMENTS = dict(element_nodes=np.zeros((0, 2), int), rest_length=[], diameter=[])


def run(mesh, scene="vacuum", material=None, rtol=1e-10, atol=1e-10, t_end=1.0, interval=0.01,
        triggers=(), **solver):
    case = pynet.Case(mesh, scene=scene, material=material or pynet.Material(), triggers=triggers,
                      solver=pynet.Solver(rtol=rtol, atol=atol, **solver),
                      output=pynet.Output(t_end=t_end, interval=interval))
    ds = case.run()
    assert ds.attrs["status"] == "completed"
    return ds


def area(d):
    return math.pi * d * d / 4


def _hermite(t, x, v):
    """Per record interval: step h and the cubic Hermite coefficients (in s in [0, 1])
    through (x, v) at both ends; interpolation error <= h^4 max|x''''| / 384."""
    h = np.diff(t)
    x0, x1, m0, m1 = x[:-1], x[1:], v[:-1] * h, v[1:] * h
    return h, (2 * x0 - 2 * x1 + m0 + m1, -3 * x0 + 3 * x1 - 2 * m0 - m1, m0, x0)


def zero_crossings(t, x, v):
    """Times where x crosses zero, from the cubic Hermite through records (x, x')."""
    h, c = _hermite(t, x, v)
    out = []
    for k in np.flatnonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0):
        roots = np.roots([c[0][k], c[1][k], c[2][k], c[3][k]])
        roots = roots[np.abs(roots.imag) < 1e-12].real
        out.append(t[k] + h[k] * roots[(roots >= 0) & (roots <= 1)][0])
    return np.array(out)


def extrema(t, x, v):
    """(times, values) of the extrema of x, where x' changes sign between records."""
    h, c = _hermite(t, x, v)
    times, values = [], []
    for k in np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0):
        roots = np.roots([3 * c[0][k], 2 * c[1][k], c[2][k]])
        roots = roots[np.abs(roots.imag) < 1e-12].real
        s = roots[(roots >= 0) & (roots <= 1)][0]
        times.append(t[k] + h[k] * s)
        values.append(((c[0][k] * s + c[1][k]) * s + c[2][k]) * s + c[3][k])
    return np.array(times), np.array(values)


# ---------------------------------------------------------------------------
# 1. Hanging mass on one element: frequency, amplitude, damping decay
# ---------------------------------------------------------------------------

# A soft tether (E = 1e7 Pa) so that the static stretch M g/k = 13 mm and an
# amplitude of 6 mm stays taut; point mass 10 g against an element mass of
# 1.1 g, so the half-element share (5 % of M) is well resolved.
OSC = dict(d=1e-3, l0=1.0, density=1440.0, modulus=1e7, point=0.01, amplitude=0.006)


def oscillator(zeta=0.0, phase=0.0):
    """Node 0 held (hold_group -1) l0 + stretch above node 1, which hangs with the
    point mass; node 1 starts at x = a cos(phase) below equilibrium (z = -x),
    velocity as for x = a cos(w t + phase) of the undamped motion."""
    p = OSC
    A = area(p["d"])
    lam = p["density"] * A
    k = p["modulus"] * A / p["l0"]
    # the lumped model puts half the element's mass on each end node; node 0
    # is held, so node 1 carries the point mass plus half the element
    M = p["point"] + 0.5 * lam * p["l0"]
    stretch = M * G / k
    w = math.sqrt(k / M)
    a = p["amplitude"]
    # equilibrium of node 1 at z = 0 keeps the coordinates small (roundoff ~1e-18 m)
    mesh = pynet.Mesh(position=[[0, 0, p["l0"] + stretch], [0, 0, -a * math.cos(phase)]],
                      velocity=[[0, 0, 0], [0, 0, a * w * math.sin(phase)]],
                      element_nodes=[[0, 1]], rest_length=[p["l0"]], diameter=[p["d"]],
                      point_mass=[0.0, p["point"]], hold_group=[-1, 0])
    material = pynet.Material(density=p["density"], modulus=p["modulus"], damping_ratio=zeta)
    c = 2 * zeta * math.sqrt(lam * p["modulus"] * A)
    return mesh, material, dict(M=M, k=k, w=w, c=c, a=a, stretch=stretch, lam=lam)


@pytest.mark.parametrize("zeta", [0.0, 0.1])
def test_hanging_mass_oscillates_at_sqrt_k_over_m_and_decays_at_c_over_2m(zeta):
    mesh, material, o = oscillator(zeta)
    assert o["a"] < o["stretch"]  # the element stays taut throughout
    gamma = o["c"] / (2 * o["M"])  # amplitude decay rate of M x'' + c x' + k x = 0
    wd = math.sqrt(o["w"] ** 2 - gamma**2)
    # with zeta = 0.1 the element is damped at 10 % of *its own* critical
    # damping; the point mass (18x the half element) sees gamma/w = 3.3 %
    t_end = 10 * 2 * math.pi / o["w"]
    ds = run(mesh, pynet.Scene("ground", air_density=0.0), material, rtol=1e-10, atol=1e-12,
             t_end=t_end, interval=2e-3)
    assert float(ds.node_mass[1]) == pytest.approx(o["M"], rel=1e-14)
    t = ds.time.values
    x = -ds.position.values[:, 1, 2]
    v = -ds.velocity.values[:, 1, 2]
    exact = o["a"] * np.exp(-gamma * t) * (np.cos(wd * t) + gamma / wd * np.sin(wd * t))
    # rtol 1e-10 on |z| <= 1e-2 m and atol 1e-12 m: local errors ~1e-12 m over
    # ~1.4e3 steps; 1e-9 m (1.7e-7 of the amplitude) leaves a wide margin,
    # yet a relative error of 1e-6 in w (phase error w t dw/w = 6e-5 rad at
    # the end) would show as 4e-7 m
    assert np.abs(x - exact).max() < 1e-9

    # Frequency from the zero crossings (spaced pi/wd exactly, damped or not).
    crossings = zero_crossings(t, x, v)
    assert len(crossings) >= 19
    w_measured = math.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])
    # Hermite interpolation error (w dt)^4/384 ~ 2e-8 of a per crossing; 1e-6
    # separates sqrt(k/M) from sqrt(k/point mass) (2.7 % off) by 4 decades
    assert w_measured == pytest.approx(wd, rel=1e-6)
    assert abs(w_measured / math.sqrt(o["k"] / OSC["point"]) - 1) > 0.02

    # Amplitude and decay from the extrema, at t_k = k pi/wd with |x| = a e^{-gamma t_k}.
    times, values = extrema(t, x, v)
    assert len(times) >= 19
    slope, intercept = np.polyfit(times, np.log(np.abs(values)), 1)
    assert math.exp(intercept) == pytest.approx(o["a"], rel=1e-6)
    # decay over the run: 0 or e^-2 of the amplitude; the fit of ~20 extrema
    # known to ~1e-8 relative each gives gamma to ~1e-8 s^-1 absolute
    assert -slope == pytest.approx(gamma, rel=1e-5, abs=1e-6)


# ---------------------------------------------------------------------------
# 2. Free fall
# ---------------------------------------------------------------------------

def test_free_fall_follows_the_exact_parabola():
    r0 = np.array([0.3, -0.2, 1.0])
    v0 = np.array([1.5, -0.7, 8.0])
    mesh = pynet.Mesh(position=[r0], velocity=[v0], point_mass=[2.0], **NO_ELEMENTS)
    ds = run(mesh, pynet.Scene("ground", air_density=0.0), rtol=1e-6, atol=1e-6, t_end=2.0,
             interval=0.07)  # records fall inside steps: the dense output is tested too
    t = ds.time.values[:, None]
    g = np.array([0.0, 0.0, -G])
    # Dormand-Prince (order 5) and its quartic dense output reproduce a
    # quadratic exactly: only roundoff remains, eps * |r| (<= 20 m) per step
    # over a few tens of steps: ~1e-13 m. 1e-12 m catches any real error.
    np.testing.assert_allclose(ds.position.values[:, 0], r0 + v0 * t + 0.5 * g * t**2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ds.velocity.values[:, 0], v0 + g * t, rtol=0, atol=1e-12)
    assert float(ds.energy_kinetic[-1] + ds.energy_gravity[-1]) == pytest.approx(
        float(ds.energy_kinetic[0] + ds.energy_gravity[0]), rel=1e-13)


# ---------------------------------------------------------------------------
# 3. Spinning free net in vacuum: momentum, angular momentum, energy
# ---------------------------------------------------------------------------

def spinning_net():
    net = pynet.square_net(diameter=2.0, grid=0.25, mass=0.01)
    stretch, spin = 1e-3, 10.0  # radial strain [-], rotation rate about z [rad/s]
    position = net.position * (1 + stretch)
    velocity = np.cross([0.0, 0.0, spin], position) + [0.3, -0.2, 0.1]
    return pynet.Mesh(position=position, velocity=velocity, element_nodes=net.element_nodes,
                      rest_length=net.rest_length, diameter=net.diameter)


def invariants(ds):
    m = ds.node_mass.values[None, :, None]
    r, v = ds.position.values, ds.velocity.values
    momentum = (m * v).sum(axis=1)
    angular = (m * np.cross(r, v)).sum(axis=1)
    energy = (ds.energy_kinetic + ds.energy_elastic).values
    rel = lambda q: np.abs(q - q[0]).max() / np.linalg.norm(q[0])  # noqa: E731
    return rel(momentum), rel(angular), np.abs(energy - energy[0]).max() / energy[0]


def test_spinning_net_conserves_momentum_angular_momentum_and_energy():
    mesh = spinning_net()
    material = pynet.Material(damping_ratio=0.0)
    lam = material.density * area(mesh.diameter[0])
    ends = np.bincount(mesh.element_nodes.ravel(), minlength=mesh.n_node)
    expected_mass = ends * 0.5 * lam * mesh.rest_length[0]  # half of each element at each end
    results = {}
    for rtol in (1e-8, 1e-11):
        ds = run(mesh, "vacuum", material, rtol=rtol, atol=1e-2 * rtol, t_end=0.3, interval=0.003)
        np.testing.assert_allclose(ds.node_mass.values, expected_mass, rtol=1e-14)
        # the 1e-3 stretch against 10 rad/s of spin: elements snap and go slack
        # repeatedly (the force is continuous at l = l0 when zeta = 0)
        assert (ds.tension.values > 0).any() and (ds.tension.values == 0).any()
        # zeta = 0: T = A sigma, so the damping power (T - A sigma) ldot is a
        # difference of equal terms; ulps of roundoff (1e-19 J seen) at most
        assert np.abs(ds.energy_damping.values).max() < 1e-15 * float(ds.energy_kinetic[0])
        results[rtol] = invariants(ds), ds.attrs["steps_accepted"]
    for rtol, ((p, l, e), steps) in results.items():
        # Linear momentum is a linear invariant, kept exactly by any Runge-Kutta
        # step and its (linear) dense output: roundoff only, ~eps x (sum |m v|)/|P|
        # (~15) x sqrt(steps) (<= 260) ~ 5e-13 at the very worst.
        assert p < 1e-12, (rtol, p)
        # Angular momentum is quadratic: Runge-Kutta keeps it only to the local
        # error, which for this rotation is far below rtol (measured 1e-14 at
        # rtol 1e-8); 1e-11 would flag a non-central internal force.
        assert l < 1e-11, (rtol, l)
    (_, _, e_loose), _ = results[1e-8]
    (_, _, e_tight), _ = results[1e-11]
    # Energy is not an invariant of the scheme: its error is accumulated local
    # error over 2e4-6e4 steps (measured 820 x rtol at 1e-8, 340 x rtol at
    # 1e-11); 1e4 x rtol bounds it, and lowering rtol 1000x must buy >= 100x.
    assert e_loose < 1e4 * 1e-8
    assert e_tight < 1e4 * 1e-11
    assert e_tight < e_loose / 100


# ---------------------------------------------------------------------------
# 4. Terminal speed of a horizontal element
# ---------------------------------------------------------------------------

def test_horizontal_element_falls_at_crossflow_terminal_speed():
    d, l0, point, air = 1e-3, 1.0, 0.005, 1.225
    m = 2 * point + KEVLAR.density * area(d) * l0  # total mass: 2 point masses + element
    cd = 0.022 + 1.1  # CD at 90 deg: skin friction + cross-flow
    v_terminal = math.sqrt(2 * m * G / (air * cd * d * l0))
    # slightly slack (0.999 l0): by symmetry the length never changes, the
    # element stays horizontal and carries no tension
    mesh = pynet.Mesh(position=[[0, 0, 0], [0.999 * l0, 0, 0]], element_nodes=[[0, 1]],
                      rest_length=[l0], diameter=[d], point_mass=[point, point])
    ds = run(mesh, pynet.Scene("ground", air_density=air), rtol=1e-10, atol=1e-10, t_end=8.0,
             interval=0.05)
    assert float(ds.node_mass.sum()) == pytest.approx(m, rel=1e-14)
    t = ds.time.values
    vz = ds.velocity.values[:, :, 2]
    # m v' = -m g + k v^2 from rest: v = -v_t tanh(g t / v_t), z = -(v_t^2/g) ln cosh(g t / v_t)
    exact_v = -v_terminal * np.tanh(G * t / v_terminal)
    exact_z = -(v_terminal**2 / G) * np.log(np.cosh(G * t / v_terminal))
    # errors of order rtol x (|z| <= 90 m) accumulated over ~100 steps: 1e-6 m / 1e-7 m/s
    # leave margin; a CD of 1.1 instead of 1.122 would be off by 1 % of v_t = 0.13 m/s
    assert np.abs(vz - exact_v[:, None]).max() < 1e-7
    assert np.abs(ds.position.values[:, :, 2] - exact_z[:, None]).max() < 1e-6
    assert np.all(ds.position.values[:, :, :2] == ds.position.values[0, :, :2])
    # at 6.2 time constants v = v_t (1 - 8e-6): the final speed is v_t to 1e-3 as required
    assert -vz[-1] == pytest.approx([v_terminal, v_terminal], rel=1e-3)


# ---------------------------------------------------------------------------
# 5. The Fortran right-hand side against the numpy reference
# ---------------------------------------------------------------------------

RHS_CASES = {
    "vacuum": dict(scene=pynet.Scene("vacuum"), slack_only=False),
    "ground": dict(scene=pynet.Scene("ground", gravity=(0.4, -0.3, -9.7), wind=(3.0, -2.0, 1.0)),
                   slack_only=False),
    # air alone (no tension, no gravity): aerodynamic and bluff forces set the scale
    "ground-air-only": dict(scene=pynet.Scene("ground", gravity=(0.0, 0.0, 0.0), wind=(8.0, -5.0, 2.0)),
                            slack_only=True),
    "orbit": dict(scene=pynet.Scene("orbit"), slack_only=False),
}


def random_mesh(rng, n=10, m=24, slack_only=False, lone=()):
    """Nodes 0..n-1 joined by a chain plus random links; lone point masses after them.

    Rest lengths are set from the initial lengths: taut elements strained
    1-5 %, barely taut ones 1e-7 to 1e-5 (so that the damping clamp acts),
    slack ones 2-20 % short. Node 0 is held for ever, node 1 until trigger 1.
    """
    position = rng.normal(scale=0.5, size=(n, 3))
    chain = np.column_stack((np.arange(n - 1), np.arange(1, n)))
    extra = np.array([rng.choice(n, 2, replace=False) for _ in range(m - n + 1)])
    pairs = np.concatenate((chain, extra))
    length = np.linalg.norm(position[pairs[:, 1]] - position[pairs[:, 0]], axis=1)
    kind = rng.integers(0, 3, m) if not slack_only else np.full(m, 2)
    strain = np.select([kind == 0, kind == 1, kind == 2],
                       [rng.uniform(0.01, 0.05, m), 10 ** rng.uniform(-7, -5, m), -rng.uniform(0.02, 0.2, m)])
    modulus = rng.uniform(50e9, 250e9, m)
    c1 = modulus * rng.uniform(0.5, 1.5, m)
    coefficients = np.column_stack((c1, c1 * rng.uniform(-3, 3, m), c1 * rng.uniform(-30, 30, m),
                                    c1 * rng.uniform(-300, 300, m)))
    n_all = n + len(lone)
    point_mass = np.where(rng.random(n_all) < 0.4, rng.uniform(0.01, 2.0, n_all), 0.0)
    point_mass[n:] = rng.uniform(0.5, 2.0, len(lone))
    drag_area = np.where(rng.random(n_all) < 0.4, rng.uniform(1e-4, 1e-2, n_all), 0.0)
    hold = np.zeros(n_all, int)
    hold[0], hold[1] = -1, 1
    mesh = pynet.Mesh(position=np.concatenate((position, np.reshape(lone, (-1, 3)))),
                      element_nodes=pairs, rest_length=length / (1 + strain),
                      diameter=rng.uniform(3e-4, 1e-3, m), point_mass=point_mass, drag_area=drag_area,
                      hold_group=hold, density=rng.uniform(1000, 2000, m), modulus=modulus,
                      stress_coefficients=coefficients, damping_ratio=rng.uniform(0, 0.3, m))
    return mesh


def reference_model(mesh, scene):
    return ref.ReferenceModel(
        element_nodes=mesh.element_nodes, rest_length=mesh.rest_length, diameter=mesh.diameter,
        density=mesh.density, modulus=mesh.modulus, stress_coefficients=mesh.stress_coefficients,
        damping_ratio=mesh.damping_ratio, point_mass=mesh.point_mass, drag_area=mesh.drag_area,
        free=mesh.hold_group == 0, scene=scene.kind, gravity=scene.gravity,
        air_density=scene.air_density, wind=scene.wind, mu=scene.mu, orbit_radius=scene.orbit_radius)


@pytest.mark.parametrize("name", list(RHS_CASES))
def test_fortran_rhs_matches_the_numpy_reference(name, tmp_path):
    spec = RHS_CASES[name]
    scene = spec["scene"]
    rng = np.random.default_rng(sorted(RHS_CASES).index(name) + 11)
    # orbit: lone point masses far from the reference point feel the tidal
    # field alone, at 1 km, 100 km and 1000 km (the net's tidal accelerations
    # are hidden under its tensions)
    lone = [[1e3, 2e2, -5e2], [-3e4, 1e5, 2e4], [6e5, -8e5, 3e5]] if scene.kind == "orbit" else []
    mesh = random_mesh(rng, slack_only=spec["slack_only"], lone=lone)
    n = mesh.n_node
    case = pynet.Case(mesh, scene=scene, triggers=(pynet.Trigger(node=2, distance=100.0),),
                      output=pynet.Output(t_end=1.0, interval=1.0))
    model = reference_model(mesh, scene)
    free = mesh.hold_group == 0
    worst = {"acceleration": 0.0, "damping": 0.0, "air": 0.0}
    clamped = taut = slack = 0
    with case.session(tmp_path) as session:
        assert session.state_size() == 6 * n + 3
        for trial in range(20):
            t = rng.uniform(0, 6000.0) if scene.kind == "orbit" else rng.uniform(0, 10)
            # small moves (1e-9 to 1e-3 m) keep some of the barely taut elements barely taut
            r = mesh.position + rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-9, -3) * (trial > 0)
            v = rng.normal(scale=3.0, size=(n, 3)) * 10.0 ** rng.uniform(-1, 1)
            v[~free] = 0.0  # held nodes carry zero velocity in every state the core produces
            y = np.concatenate((r.ravel(), v.ravel(), rng.normal(size=3)))
            dydt = session.rhs(t, y)
            assert dydt.shape == (6 * n + 3,)
            np.testing.assert_array_equal(dydt[:3 * n], v.ravel())
            a_ref = ref.accelerations(model, t, r, v)
            damping_ref, air_ref = ref.powers(model, t, r, v)

            # the scale of each node's acceleration: the sum of the magnitudes
            # of every force on it, over its mass, plus its gravity. A tension
            # is known only to its conditioning: a rounding of l by one ulp
            # (both codes compute |r_j - r_i| their own way) moves it by
            # A sigma'(eps) eps_mach l/l0, which near l = l0 exceeds 1e-12 T;
            # 1e-3 A |sigma'| l/l0 in the scale allows ~4.5 such ulps.
            el = ref._elements(model, r, v)
            i, j = mesh.element_nodes.T
            c, e = np.abs(mesh.stress_coefficients), el.strain
            slope = c[:, 0] + e * (2 * c[:, 1] + e * (3 * c[:, 2] + e * 4 * c[:, 3]))
            sensitivity = np.where(el.taut, 1e-3 * model.area * slope * (1 + e), 0.0)
            element_scale = el.tension + sensitivity
            force_scale = np.bincount(i, element_scale, n) + np.bincount(j, element_scale, n)
            aero = np.zeros((len(i), 3))
            if model.has_air:
                centre = 0.5 * (v[i] + v[j])
                aero = ref.aero_force_explicit(r[j] - r[i], np.asarray(scene.wind) - centre,
                                               mesh.diameter, mesh.rest_length, scene.air_density)
                half = 0.5 * np.linalg.norm(aero, axis=1)
                force_scale += np.bincount(i, half, n) + np.bincount(j, half, n)
                bluff = 0.5 * scene.air_density * mesh.drag_area * np.linalg.norm(scene.wind - v, axis=1) ** 2
                force_scale += bluff
            gravity = np.zeros((n, 3))
            if scene.kind == "ground":
                gravity[:] = scene.gravity
            elif scene.kind == "orbit":
                gravity = ref.orbit_relative_gravity(scene.mu, ref.reference_orbit(model, t)[0], r)
            scale = force_scale / model.node_mass + np.linalg.norm(gravity, axis=1)
            error = np.linalg.norm(dydt[3 * n:6 * n].reshape(n, 3) - a_ref, axis=1)
            assert np.all(dydt[3 * n:6 * n].reshape(n, 3)[~free] == 0.0)
            # (a node with no force at all has scale 0: then any error fails)
            worst["acceleration"] = max(worst["acceleration"], (error[free] / (scale[free] + 1e-300)).max())

            # damping power (T - A sigma) ldot cancels T ldot against A sigma ldot;
            # the air power F.v: scales are the sums of magnitudes of their terms
            damping_scale = np.sum(np.where(el.taut, np.abs(el.tension) + np.abs(el.elastic), 0.0)
                                   * np.abs(el.strain_rate))
            worst["damping"] = max(worst["damping"],
                                   abs(dydt[6 * n] - damping_ref) / max(damping_scale, 1e-300))
            if model.has_air:
                air_scale = np.sum(np.linalg.norm(aero, axis=1) * np.linalg.norm(centre, axis=1)) + np.sum(
                    bluff * np.linalg.norm(v, axis=1))
                worst["air"] = max(worst["air"], abs(dydt[6 * n + 1] - air_ref) / air_scale)
            else:
                assert dydt[6 * n + 1] == 0.0 and air_ref == 0.0
            # the orbit frame's power: terms of m |g(r) - g(R)| |V| and m mu |V| |rho|/R^3
            frame_ref = ref.frame_power(model, t, r)
            if scene.kind == "orbit":
                frame_scale = np.sum(model.node_mass * 2 * scene.mu * np.linalg.norm(r, axis=1)
                                     * model.orbit_radius * model.mean_motion / model.orbit_radius**3)
                worst["frame"] = max(worst.get("frame", 0.0), abs(dydt[6 * n + 2] - frame_ref) / frame_scale)
            else:
                assert dydt[6 * n + 2] == 0.0 and frame_ref == 0.0
            clamped += np.count_nonzero(el.taut & (el.tension == 0))
            taut += np.count_nonzero(el.tension > 0)
            slack += np.count_nonzero(~el.taut)
    # the mix the test is meant to cover did occur
    assert slack > 0
    if not spec["slack_only"]:
        assert taut > 0 and clamped > 0
    # Two implementations of the same formulas, summing in different orders and
    # using different but algebraically equal aerodynamic forms (cross-flow in
    # the Fortran, explicit CD/CL in numpy): they differ by a few ulps of each
    # force term. 1e-12 of the per-node force scale is ~5000 ulp, yet any
    # modelling difference (a term, a factor, a sign) is >= 1e-3 of its term.
    assert worst["acceleration"] < 1e-12, worst
    assert worst["damping"] < 1e-12, worst
    assert worst["air"] < 1e-12, worst
    assert worst.get("frame", 0.0) < 1e-12, worst


# ---------------------------------------------------------------------------
# 6. Circular orbit in the orbit scene
# ---------------------------------------------------------------------------

def test_point_mass_on_a_circular_orbit_keeps_its_radius_and_energy():
    scene = pynet.Scene("orbit")
    mu, R0 = scene.mu, scene.orbit_radius
    n0 = math.sqrt(mu / R0**3)
    dR, m = 1000.0, 2.0
    R1 = R0 + dR
    n1 = math.sqrt(mu / R1**3)
    period = 2 * math.pi / n1
    mesh = pynet.Mesh(position=[[dR, 0, 0]], velocity=[[0, math.sqrt(mu / R1) - R0 * n0, 0]],
                      point_mass=[m], **NO_ELEMENTS)
    rtol = 1e-11
    ds = run(mesh, scene, rtol=rtol, atol=1e-8, t_end=period, interval=period / 200)
    t = ds.time.values
    rho = ds.position.values[:, 0]
    reference = R0 * np.stack((np.cos(n0 * t), np.sin(n0 * t), 0 * t), axis=1)
    inertial = reference + rho
    exact = R1 * np.stack((np.cos(n1 * t), np.sin(n1 * t), 0 * t), axis=1)
    # the offset grows to ~1.2e4 m (the orbits drift apart along-track): the
    # local error per step is ~rtol |rho| = 1e-7 m; the global error of this
    # well-conditioned motion stays within a few of those (measured 5e-8 m);
    # |R + rho| itself carries ~eps R0 = 1e-9 m of roundoff
    assert np.abs(np.linalg.norm(inertial, axis=1) - R1).max() < 1e-6
    assert np.abs(inertial - exact).max() < 1e-6
    assert np.abs(rho[-1] - (exact[-1] - reference[-1])).max() < 1e-6
    # energies are relative to the non-rotating frame: kinetic 1/2 m v^2 and
    # the tidal potential U = mu (1/R0 - 1/|r|) - mu R.rho/R0^3; the tidal
    # field turns with the frame, so kinetic + gravity - energy_frame is the
    # invariant. At t = 0, exactly (50 digits):
    import mpmath
    mpmath.mp.dps = 50
    v0 = mpmath.sqrt(mpmath.mpf(mu) / R1) - R0 * mpmath.sqrt(mpmath.mpf(mu) / R0**3)
    expected = float(m * (v0**2 / 2 + mu * (1 / mpmath.mpf(R0) - 1 / mpmath.mpf(R1)) - mu * dR / mpmath.mpf(R0)**2))
    energy = (ds.energy_kinetic + ds.energy_gravity - ds.energy_frame).values
    # the potential is second order in rho (a few J here) and computed without
    # cancellation: 1e-12 relative is ~1e3 ulp of slack
    assert float(ds.energy_kinetic[0] + ds.energy_gravity[0]) == pytest.approx(expected, rel=1e-12)
    # kinetic + gravity itself changes by O(1) (the frame's work); the
    # invariant holds to the integration error: rtol 1e-11 over ~1e3 steps
    swing = float(np.ptp((ds.energy_kinetic + ds.energy_gravity).values))
    assert swing > 1e-3 * abs(expected)  # the frame term matters: the test can fail
    assert np.abs(energy - expected).max() / abs(expected) < 1e-8


# ---------------------------------------------------------------------------
# 7. Pendulum on a stiff tether
# ---------------------------------------------------------------------------

def _ellipk(k):
    """Complete elliptic integral of the first kind K(k) by the arithmetic-geometric mean."""
    a, b = 1.0, math.sqrt(1 - k * k)
    for _ in range(30):
        a, b = 0.5 * (a + b), math.sqrt(a * b)
    return math.pi / (2 * a)


def test_pendulum_period_on_a_stiff_tether():
    d, l0, point, theta0 = 0.5e-3, 1.0, 1.0, 0.1
    A = area(d)
    k = KEVLAR.modulus * A / l0
    M = point + 0.5 * KEVLAR.density * A * l0  # node 1's lumped mass; it does not enter the period
    stretch = M * G / k  # 2.5e-4 m: lengthens the period by 1.25e-4
    length = l0 + M * G * math.cos(theta0) / k  # at rest at theta0 the tension is M g cos(theta0)
    mesh = pynet.Mesh(position=[[0, 0, 0], [length * math.sin(theta0), 0, -length * math.cos(theta0)]],
                      element_nodes=[[0, 1]], rest_length=[l0], diameter=[d], point_mass=[0.0, point],
                      hold_group=[-1, 0])
    # finite amplitude: T = 4 sqrt(L/g) K(sin(theta0/2)), 6.3e-4 longer than 2 pi sqrt(L/g)
    expected = 4 * math.sqrt((l0 + stretch) / G) * _ellipk(math.sin(theta0 / 2))
    ds = run(mesh, pynet.Scene("ground", air_density=0.0), pynet.Material(damping_ratio=0.0),
             rtol=1e-10, atol=1e-10, t_end=5.2 * expected, interval=0.01)
    t = ds.time.values
    crossings = zero_crossings(t, ds.position.values[:, 1, 0], ds.velocity.values[:, 1, 0])
    assert len(crossings) >= 10
    period = 2 * (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    # Left out of `expected`: the tension, hence the stretch, varies over a
    # swing (M g (3 cos theta - 2 cos theta0) + a little radial ringing), an
    # O(stretch/l0 * theta0^2) ~ 1e-6 effect; Hermite crossing times are good
    # to ~1e-9 s. 5e-6 is well below both the stretch (1.25e-4) and the
    # amplitude (6.3e-4) corrections, so both must be right.
    assert period == pytest.approx(expected, rel=5e-6)
    assert abs(period / (2 * math.pi * math.sqrt(l0 / G)) - 1) > 5e-4


# ---------------------------------------------------------------------------
# 8. Convergence order of the integrator and of its dense output
# ---------------------------------------------------------------------------

def fixed_step_run(mesh, material, h, t_end, interval):
    # h_init = h_max = h, and tolerances so loose (atol 1e6) that no step is
    # ever rejected: every step is h (the last one ends at t_end)
    ds = run(mesh, pynet.Scene("ground", air_density=0.0), material, rtol=0.5, atol=1e6, t_end=t_end,
             interval=interval, h_init=h, h_max=h)
    assert ds.attrs["steps_rejected"] == 0
    assert abs(ds.attrs["steps_accepted"] - round(t_end / h)) <= 1
    return ds


def test_dopri5_converges_at_order_5_and_its_dense_output_at_order_4():
    mesh, material, o = oscillator(0.0)
    w, a = o["w"], o["a"]
    # Global error over 4.3 periods with fixed steps, w h from 0.27 to 0.017:
    # records every 0.01 s fall on step ends (global error); every 0.0137 s
    # they fall inside steps (global + interpolation error).
    steps, ends, inside = (100, 200, 400, 800, 1600), [], []
    for n_steps in steps:
        h = 1.0 / n_steps
        for interval, store in ((0.01, ends), (0.0137, inside)):
            ds = fixed_step_run(mesh, material, h, 1.0, interval)
            t = ds.time.values
            error = np.abs(-ds.position.values[:, 1, 2] - a * np.cos(w * t))
            theta = (t / h) % 1.0
            store.append(error.max() if interval == 0.01 else error[(theta > 0.05) & (theta < 0.95)].max())
    slope_end = np.polyfit(np.log(steps), np.log(ends), 1)[0]
    slope_inside = np.polyfit(np.log(steps), np.log(inside), 1)[0]
    # order 5: error ~ N^-5 (errors 7e-8 .. 6e-14 m, far above roundoff ~1e-17 m)
    assert -5.5 < slope_end < -4.5, (ends, slope_end)
    assert -5.5 < slope_inside < -4.0, (inside, slope_inside)

    # One step from a generic phase: the local error at the step's end is
    # O(h^6) (order 5), the dense output's inside it O(h^5) (order 4).
    mesh1, _, _ = oscillator(0.0, phase=0.7)
    local_end, local_dense, hs = [], [], (0.01, 0.005, 0.0025, 0.00125)
    for h in hs:
        ds = fixed_step_run(mesh1, material, h, h, h / 8)
        t = ds.time.values
        error = np.abs(-ds.position.values[:, 1, 2] - a * np.cos(w * t + 0.7))
        local_dense.append(error[1:-1].max())
        local_end.append(error[-1])
    slope_local_end = np.polyfit(np.log(hs), np.log(local_end), 1)[0]
    slope_local_dense = np.polyfit(np.log(hs), np.log(local_dense), 1)[0]
    # a local error of order p+1 for order p; 0.5 of slack for pre-asymptotic terms
    assert slope_local_end > 5.5, (local_end, slope_local_end)
    assert slope_local_dense > 4.5, (local_dense, slope_local_dense)


# ---------------------------------------------------------------------------
# 9. Trigger located inside a step
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["vacuum", "ground"])
def test_trigger_fires_at_the_ignition_length_and_releases_the_held_node(kind):
    v1, distance = 12.0, 3.7
    release = np.array([4.0, -3.0, -2.5])
    start = np.array([0.5, 0.2, -0.1])
    if kind == "vacuum":
        # cap moving at v1 along the axis (+z), plus a sideways drift the trigger ignores
        axis, cap_velocity, g = (0.0, 0.0, 1.0), [0.4, -0.3, v1], 0.0
        expected = distance / v1
    else:
        # airdrop: axis straight down, gravity speeds the cap up, and the held
        # node would fall if it were not held; s = v1 t + g t^2/2
        axis, cap_velocity, g = (0.0, 0.0, -2.0), [0.4, -0.3, -v1], G
        expected = 2 * distance / (v1 + math.sqrt(v1**2 + 2 * g * distance))
    mesh = pynet.Mesh(position=[[0, 0, 0], start], velocity=[cap_velocity, [0, 0, 0]],
                      point_mass=[0.3, 1.5], hold_group=[0, 1], release_velocity=[[0, 0, 0], release],
                      **NO_ELEMENTS)
    ds = run(mesh, pynet.Scene(kind, air_density=0.0), rtol=1e-8, atol=1e-8, t_end=1.0, interval=0.01,
             triggers=(pynet.Trigger(node=0, distance=distance, axis=axis),))
    fired = float(ds.trigger_time.values[0])
    # the event is the root of a polynomial dense output that is exact here
    # (quadratic motion), found by regula falsi to ~4 eps t: 1e-12 s is generous
    assert abs(fired - expected) < 1e-12
    t = ds.time.values
    before, after = t < fired, t > fired
    assert before.sum() >= 20 and after.sum() >= 60
    np.testing.assert_array_equal(ds.position.values[before, 1], np.broadcast_to(start, (before.sum(), 3)))
    np.testing.assert_array_equal(ds.velocity.values[before, 1], 0.0)
    tau = (t[after] - expected)[:, None]
    gravity = np.array([0.0, 0.0, -g])
    # after release: exact ballistic motion from (start, release) at t_fire;
    # roundoff ~eps x 10 m only
    np.testing.assert_allclose(ds.position.values[after, 1], start + release * tau + 0.5 * gravity * tau**2,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(ds.velocity.values[after, 1], release + gravity * tau, rtol=0, atol=1e-12)
    # right after: the first record after the event, less than 0.01 s later
    assert np.abs(ds.velocity.values[after, 1][0] - release).max() <= g * 0.01 + 1e-12


# ---------------------------------------------------------------------------
# 10. Energy budget of a damped net in air with wind
# ---------------------------------------------------------------------------

def damped_net():
    net = pynet.square_net(diameter=2.0, grid=0.25, mass=0.01, corner_mass=0.05)
    corners = net.attributes["corner_nodes"]
    velocity = np.zeros((net.n_node, 3))
    outward = net.position[corners] / np.linalg.norm(net.position[corners], axis=1)[:, None]
    velocity[corners] = 5.0 * outward + [0.0, 0.0, 3.0]
    drag_area = np.zeros(net.n_node)
    drag_area[corners] = 1e-3
    return pynet.Mesh(position=0.95 * net.position, velocity=velocity, element_nodes=net.element_nodes,
                      rest_length=net.rest_length, diameter=net.diameter, point_mass=net.point_mass,
                      drag_area=drag_area)


def test_energy_budget_closes_on_a_damped_net_in_wind():
    mesh = damped_net()
    scene = pynet.Scene("ground", wind=(3.0, 1.0, 0.5))
    closure = {}
    for rtol in (1e-6, 1e-10):
        ds = run(mesh, scene, pynet.Material(damping_ratio=0.1), rtol=rtol, atol=rtol, t_end=0.2,
                 interval=0.004)
        budget = pynet.energy_budget(ds)
        # every term matters: damping and air work are a sizeable part of the budget
        assert float(ds.energy_damping[-1]) > 0.1 and abs(float(ds.energy_air[-1])) > 0.01
        scale = float(ds.energy_kinetic[0] + ds.energy_elastic[0])  # 3.4 J put in at t = 0
        closure[rtol] = float(np.abs(budget.closure).max()) / scale
    # With zeta = 0 the same runs close to 190-730 x rtol (accumulated step
    # error). With damping, T jumps from 0 to c*ldot whenever an element snaps
    # taut: the right-hand side is discontinuous there and error-per-step
    # control crosses each jump with a step only as small as the tolerance
    # demands. Measured (docs/model.md): closure 2.8e-5, 4.2e-6, 2.4e-7 at rtol
    # 1e-6, 1e-8, 1e-10, i.e. about rtol**0.55. Assert that rate, with margin:
    # it must keep falling with rtol (a quadrature left out of error control
    # stays flat at ~2e-5, which this catches). Four decades apart: between
    # neighbouring tolerances the closure is not monotone (a jump's step lands
    # where the last bits put it: 2.0e-5, 3.7e-5, 4.6e-6, 1.7e-6 at 1e-6 to
    # 1e-9 on one build, 7.1e-6, 2.1e-5, 3.7e-6, 2.2e-6 on another); over four
    # decades it falls 49-74x (1.5e-7 to 2.7e-7 at 1e-10).
    assert closure[1e-6] < 1e-4, closure
    assert closure[1e-10] < 1e-6, closure
    assert closure[1e-10] < closure[1e-6] / 8, closure


# ---------------------------------------------------------------------------
# 11. Energy dissipated by one tether snapping taut (closed form)
# ---------------------------------------------------------------------------

def test_energy_dissipated_by_a_snap_matches_the_closed_form():
    """Two free masses on the x axis fly apart; the slack tether snaps taut,
    rings as a damped spring M x'' + c x' + k x = 0 (x = l - l0, M the reduced
    mass) from x = 0, x' = u, until the clamp T = k x + c x' = 0 releases it
    at w_d tau = pi - atan(c w_d / (k - c gamma)); from then on no force acts,
    and everything the relative motion lost, M/2 (u^2 - x'(tau)^2), is in
    energy_damping (the elastic energy left at the clamp is dissipated too)."""
    d, l0 = 1e-3, 1.0
    A = area(d)
    lam = KEVLAR.density * A
    k = KEVLAR.modulus * A / l0
    c = 2 * KEVLAR.damping_ratio * math.sqrt(lam * KEVLAR.modulus * A)
    m1, m2 = 0.01 + 0.5 * lam * l0, 0.02 + 0.5 * lam * l0
    M = m1 * m2 / (m1 + m2)
    u = 2.0
    gamma = c / (2 * M)
    wd = math.sqrt(k / M - gamma**2)
    tau = (math.pi - math.atan(c * wd / (k - c * gamma))) / wd
    x_dot = u * math.exp(-gamma * tau) * (math.cos(wd * tau) - gamma / wd * math.sin(wd * tau))
    dissipated = 0.5 * M * (u**2 - x_dot**2)
    mesh = pynet.Mesh(position=[[0, 0, 0], [0.5, 0, 0]], velocity=[[-1, 0, 0], [1, 0, 0]],
                      element_nodes=[[0, 1]], rest_length=[l0], diameter=[d], point_mass=[0.01, 0.02])
    # snap at t = 0.25 s, released 0.7 ms later; the masses meet again at ~0.78 s
    ds = run(mesh, "vacuum", KEVLAR, rtol=1e-10, atol=1e-10, t_end=0.6, interval=0.01)
    relative_velocity = float(ds.velocity[-1, 1, 0] - ds.velocity[-1, 0, 0])
    # the state is error-controlled through the snap (an acceleration jump of
    # c u / M = 800 m/s^2): measured 6e-8 m/s at rtol 1e-10, 1e-6 allows 16x
    assert relative_velocity == pytest.approx(x_dot, abs=1e-6)
    # E_d = M/2 (u^2 - x'^2): an error of 1e-6 m/s in x' is 1.2e-8 J, 4e-6 of
    # the 3.05e-3 J dissipated; the quadrature integrated along the state
    # should be as good as the state, so 1e-5
    assert float(ds.energy_damping[-1]) == pytest.approx(dissipated, rel=1e-5)
    assert abs(float(pynet.energy_budget(ds).closure[-1])) < 1e-5 * dissipated


def test_per_element_modulus_sets_the_linear_stiffness(tmp_path):
    """A mesh's own modulus with no stress polynomial of its own is the linear
    law's c1: 1 GPa at 0.1 % strain on d = 1 mm is sigma A = 1e9 x 1e-3 x
    pi (1e-3)^2 / 4 = 0.785 N. Before, the spring kept the &tether modulus
    (200 GPa: 157.08 N) and only the damping took the element's."""
    mesh = pynet.Mesh(position=[[0, 0, 0], [1.001, 0, 0]], element_nodes=[[0, 1]], rest_length=[1.0],
                      diameter=[1e-3], modulus=[1e9], point_mass=[0, 1], hold_group=[-1, 0])
    ds = pynet.Case(mesh, output=pynet.Output(t_end=1e-4, interval=1e-4)).run()
    expected = 1e9 * 1e-3 * np.pi * (1e-3) ** 2 / 4
    print(f"tension {float(ds.tension[0, 0]):.6g} N, closed form {expected:.6g} N")
    # at t = 0 the node is at rest: no damping force, the spring alone
    assert float(ds.tension[0, 0]) == pytest.approx(expected, rel=1e-12)
    # an explicit polynomial still wins over the element's modulus
    explicit = pynet.Mesh(position=[[0, 0, 0], [1.001, 0, 0]], element_nodes=[[0, 1]], rest_length=[1.0],
                          diameter=[1e-3], modulus=[1e9], stress_coefficients=[[2e9, 0, 0, 0]], point_mass=[0, 1],
                          hold_group=[-1, 0])
    ds = pynet.Case(explicit, output=pynet.Output(t_end=1e-4, interval=1e-4)).run()
    assert float(ds.tension[0, 0]) == pytest.approx(2 * expected, rel=1e-12)
