"""Checks of the pure-numpy reference model on its own.

Every expected value has an independent reason: an algebraic identity, a
conservation law, a hand calculation, a finite difference or a
high-precision evaluation. The Fortran kernel is cross-checked against this
model elsewhere.
"""

import math

import numpy as np
import pytest

from pynet.testing import reference as ref

# Any floating-point warning (division by zero, invalid value) is a bug here.
pytestmark = pytest.mark.filterwarnings("error")

KEVLAR_DENSITY = 1440.0  # [kg/m^3]
KEVLAR_MODULUS = 200e9   # [Pa]


def make_model(element_nodes, rest_length, n_nodes, *, diameter=1e-3,
               modulus=KEVLAR_MODULUS, coefficients=None, damping_ratio=0.1,
               point_mass=0.0, drag_area=0.0, free=True, **scene):
    """A model with Kevlar-like defaults and a linear stress law ``c1 = E``."""
    element_nodes = np.asarray(element_nodes, dtype=int).reshape(-1, 2)
    m = element_nodes.shape[0]
    if coefficients is None:
        coefficients = (modulus, 0.0, 0.0, 0.0)
    return ref.ReferenceModel(
        element_nodes=element_nodes,
        rest_length=rest_length,
        diameter=diameter,
        density=KEVLAR_DENSITY,
        modulus=modulus,
        stress_coefficients=np.broadcast_to(coefficients, (m, 4)),
        damping_ratio=damping_ratio,
        point_mass=np.broadcast_to(np.asarray(point_mass, dtype=float), (n_nodes,)),
        drag_area=drag_area,
        free=free,
        **scene,
    )


def random_net(rng, n_nodes=10, n_elements=24, taut_fraction=0.6, **kwargs):
    """Random positions and velocities with a chosen mix of taut and slack elements.

    Rest lengths are set from the actual lengths so that taut elements are
    1-5 % strained and slack ones 2-20 % short, away from the l = l0 switch.
    """
    positions = rng.normal(scale=0.5, size=(n_nodes, 3))
    velocities = rng.normal(scale=2.0, size=(n_nodes, 3))
    # A chain through all nodes (so every node has mass), then random links.
    chain = np.column_stack((np.arange(n_nodes - 1), np.arange(1, n_nodes)))
    extra = [rng.choice(n_nodes, size=2, replace=False) for _ in range(n_elements - n_nodes + 1)]
    pairs = np.concatenate((chain, np.reshape(extra, (-1, 2))))
    length = np.linalg.norm(positions[pairs[:, 1]] - positions[pairs[:, 0]], axis=1)
    taut = rng.random(n_elements) < taut_fraction
    rest_length = np.where(taut, length / (1 + rng.uniform(0.01, 0.05, n_elements)),
                           length / (1 - rng.uniform(0.02, 0.2, n_elements)))
    model = make_model(pairs, rest_length, n_nodes, **kwargs)
    return model, positions, velocities


# --------------------------------------------------------------------------
# Aerodynamics
# --------------------------------------------------------------------------

def test_explicit_drag_lift_equals_crossflow_identity():
    rng = np.random.default_rng(1)
    k = 200
    axis = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-3, 1, (k, 1))
    wind = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-1, 2, (k, 1))
    # Edge cases among the random ones: along, against, across the wind,
    # nearly along it, zero length, zero wind.
    axis[0], wind[0] = (1, 0, 0), (3, 0, 0)
    axis[1], wind[1] = (1, 0, 0), (-3, 0, 0)
    axis[2], wind[2] = (0, 2, 0), (3, 0, 0)
    axis[3], wind[3] = (1, 1e-9, 0), (5, 0, 0)
    axis[4], wind[4] = (0, 0, 0), (1, 2, 3)
    axis[5], wind[5] = (1, 2, 3), (0, 0, 0)
    diameter = rng.uniform(1e-4, 1e-2, k)
    rest_length = rng.uniform(0.1, 1.0, k)
    explicit = ref.aero_force_explicit(axis, wind, diameter, rest_length, 1.225)
    crossflow = ref.aero_force_crossflow(axis, wind, diameter, rest_length, 1.225)
    scale = np.linalg.norm(crossflow, axis=1)
    assert np.all(scale[np.arange(k) != 5] > 0)
    assert np.all(explicit[5] == 0) and np.all(crossflow[5] == 0)
    relative = np.linalg.norm(explicit - crossflow, axis=1) / np.where(scale > 0, scale, 1)
    assert relative.max() < 1e-12, relative.max()


def test_drag_and_lift_by_hand_at_30_degrees():
    # Axis along x, wind at 30 deg in the x-y plane: v_n is +y, so the lift is
    # perpendicular to the wind on the +y side, (-sin 30, cos 30, 0).
    speed, rho, d, l0 = 7.0, 1.2, 2e-3, 0.4
    a = math.radians(30.0)
    unit_wind = np.array([math.cos(a), math.sin(a), 0.0])
    lift_direction = np.array([-math.sin(a), math.cos(a), 0.0])
    cd = 0.022 + 1.1 * math.sin(a) ** 3
    cl = 1.1 * math.sin(a) ** 2 * math.cos(a)
    expected = 0.5 * rho * d * l0 * speed**2 * (cd * unit_wind + cl * lift_direction)
    for axis in ([1.0, 0, 0], [-0.3, 0, 0]):  # direction and length of the axis do not matter
        force = ref.aero_force_explicit([axis], [speed * unit_wind], [d], [l0], rho)
        np.testing.assert_allclose(force[0], expected, rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(ref.aero_coefficients(a), (cd, cl), rtol=1e-15)


def test_cross_flow_coefficients_at_90_degrees_and_zero_length_rule():
    drag, lift = ref.aero_coefficients(np.pi / 2)
    assert drag == pytest.approx(1.122, rel=1e-15)
    assert abs(lift) < 1e-16
    drag, lift = ref.aero_coefficients(0.0)
    assert (drag, lift) == (pytest.approx(0.022, rel=1e-15), 0.0)
    # Element across the wind, and a zero-length element (rule: 90 deg).
    wind = np.array([[0.0, 0.0, -4.0], [0.0, 0.0, -4.0]])
    axis = np.array([[0.0, 0.5, 0.0], [0.0, 0.0, 0.0]])
    force = ref.aero_force_explicit(axis, wind, [1e-3, 1e-3], [0.5, 0.5], 1.225)
    expected = 0.5 * 1.225 * 1.122 * 1e-3 * 0.5 * 4.0 * np.array([0.0, 0.0, -4.0])
    np.testing.assert_allclose(force, [expected, expected], rtol=1e-14, atol=0)


# --------------------------------------------------------------------------
# Tension and internal forces
# --------------------------------------------------------------------------

def test_internal_forces_sum_to_zero_and_have_no_torque():
    rng = np.random.default_rng(2)
    model, r, v = random_net(rng, coefficients=(2e9, -3e10, 4e11, 1e12),
                             modulus=2e9, damping_ratio=0.3)
    assert np.all(model.point_mass == 0) and model.scene == "vacuum"
    force = model.node_mass[:, None] * ref.accelerations(model, 0.0, r, v)
    scale = np.abs(force).sum()
    assert np.count_nonzero(ref.tension(model, r, v)) >= 5
    assert np.abs(force.sum(axis=0)).max() < 1e-13 * scale
    assert np.abs(np.cross(r, force).sum(axis=0)).max() < 1e-13 * scale * np.abs(r).max()


def test_tension_is_clamped_at_zero_and_slack_carries_nothing():
    # One taut element (1 % strain) along x; node 1 moves at speed u along x.
    l0 = 1.0
    model = make_model([[0, 1]], l0, 2, damping_ratio=0.5, point_mass=1.0)
    r = np.array([[0.0, 0, 0], [1.01, 0, 0]])
    elastic = model.area[0] * KEVLAR_MODULUS * 0.01
    c = model.damping_coefficient[0]
    for u, expected in ((0.0, elastic), (-0.5 * elastic / c, 0.5 * elastic),
                        (-10 * elastic / c, 0.0), (-1e3, 0.0)):
        v = np.array([[0.0, 0, 0], [u, 0, 0]])
        np.testing.assert_allclose(ref.tension(model, r, v), [expected], rtol=1e-14, atol=0)
    # Shortening fast: exactly zero, and no push on the nodes.
    v = np.array([[0.0, 0, 0], [-1e3, 0, 0]])
    assert ref.tension(model, r, v)[0] == 0.0
    assert np.all(ref.accelerations(model, 0.0, r, v) == 0.0)
    # Slack (l < l0) and exactly at rest length: zero even when lengthening.
    for x in (0.9, 1.0):
        r_slack = np.array([[0.0, 0, 0], [x, 0, 0]])
        v = np.array([[0.0, 0, 0], [100.0, 0, 0]])
        assert ref.tension(model, r_slack, v)[0] == 0.0
    # Random states: never negative.
    rng = np.random.default_rng(3)
    for _ in range(20):
        model, r, v = random_net(rng, damping_ratio=rng.uniform(0, 2))
        assert np.all(ref.tension(model, r, 50 * v) >= 0)


def test_damping_power_is_non_negative():
    # Velocities up to 1e4 m/s so that the clamp acts on some elements, where
    # the power is -A sigma ldot rather than c ldot^2.
    rng = np.random.default_rng(4)
    minimum, clamped = np.inf, 0
    for _ in range(50):
        model, r, v = random_net(rng, damping_ratio=rng.uniform(0, 2))
        v = v * 10.0 ** rng.uniform(0, 4)
        damping, air = ref.powers(model, 0.0, r, v)
        assert air == 0.0  # vacuum
        minimum = min(minimum, damping)
        elements = ref._elements(model, r, v)
        clamped += np.count_nonzero(elements.taut & (elements.tension == 0))
    assert minimum >= 0.0
    assert clamped > 0


def test_single_element_with_held_end_is_a_linear_spring():
    # Node 0 held at the origin, node 1 (bullet) on the x axis at strain 2 %.
    l0, eps, bullet = 2.0, 0.02, 1.5
    model = make_model([[0, 1]], l0, 2, damping_ratio=0.0,
                       point_mass=[0.0, bullet], free=[False, True])
    mass = bullet + 0.5 * KEVLAR_DENSITY * model.area[0] * l0
    assert model.node_mass[1] == pytest.approx(mass, rel=1e-15)
    length = l0 * (1 + eps)
    r = np.array([[0.0, 0, 0], [length, 0, 0]])
    v = np.array([[0.3, 0.1, 0], [0.0, 0, 0]])  # a held node's velocity is ignored
    a = ref.accelerations(model, 0.0, r, v)
    stiffness = KEVLAR_MODULUS * model.area[0] / l0  # EA/l0 [N/m]
    expected = -stiffness * (length - l0) / mass
    np.testing.assert_allclose(a[1], [expected, 0, 0], rtol=1e-14, atol=0)
    assert np.all(a[0] == 0)
    derivative = ref.rhs(model, 0.0, np.concatenate((r.ravel(), v.ravel())))
    assert np.all(derivative[:3] == 0) and np.all(derivative[3:6] == v[1])
    np.testing.assert_array_equal(derivative[6:], a.ravel())


def test_elastic_energy_gradient_is_minus_elastic_force():
    rng = np.random.default_rng(5)
    model, r, v = random_net(rng, n_nodes=6, n_elements=12, damping_ratio=0.0,
                             modulus=1e6, diameter=1e-2,
                             coefficients=(1e6, -4e6, 3e7, -2e8))
    force = model.node_mass[:, None] * ref.accelerations(model, 0.0, r, v)
    h = 1e-6
    gradient = np.empty_like(r)
    for index in np.ndindex(r.shape):
        plus, minus = r.copy(), r.copy()
        plus[index] += h
        minus[index] -= h
        gradient[index] = (ref.energies(model, 0.0, plus, v)["elastic"]
                           - ref.energies(model, 0.0, minus, v)["elastic"]) / (2 * h)
    np.testing.assert_allclose(gradient, -force, rtol=0, atol=1e-7 * np.abs(force).max())


def test_lumped_masses_and_critical_damping():
    model = make_model([[0, 1], [1, 2]], [1.0, 3.0], 3, point_mass=[0.0, 0.0, 2.0],
                       damping_ratio=0.25)
    lam = KEVLAR_DENSITY * np.pi * 1e-6 / 4
    np.testing.assert_allclose(model.node_mass, [0.5 * lam, 2.0 * lam, 1.5 * lam + 2.0],
                               rtol=1e-15)
    # c = 2 zeta sqrt(k m) with k = EA/l0, m = lam l0 of each element.
    k = KEVLAR_MODULUS * model.area / model.rest_length
    np.testing.assert_allclose(
        model.damping_coefficient, 2 * 0.25 * np.sqrt(k * lam * model.rest_length), rtol=1e-14)


# --------------------------------------------------------------------------
# Scenes
# --------------------------------------------------------------------------

def test_ground_gravity_and_bluff_drag_on_an_isolated_bullet():
    wind, v = np.array([1.0, -2.0, 0.5]), np.array([0.0, 3.0, -4.0])
    model = ref.ReferenceModel(
        element_nodes=np.zeros((0, 2), int), rest_length=[], diameter=[], density=[],
        modulus=[], stress_coefficients=np.zeros((0, 4)), damping_ratio=[],
        point_mass=[1.5], drag_area=[0.01], free=[True], scene="ground", wind=wind)
    relative = wind - v
    drag = 0.5 * 1.225 * 0.01 * np.linalg.norm(relative) * relative
    a = ref.accelerations(model, 0.0, np.zeros((1, 3)), v[None])
    np.testing.assert_allclose(a[0], drag / 1.5 + [0, 0, -9.80665], rtol=1e-15)
    assert ref.powers(model, 0.0, np.zeros((1, 3)), v[None])[1] == pytest.approx(drag @ v)


def _mp_relative_gravity(mp, mu, big_r, rho):
    """-mu r/|r|^3 + mu R/|R|^3 in mpmath from the exact float inputs."""
    big_r = [mp.mpf(float(x)) for x in big_r]
    r = [a + mp.mpf(float(b)) for a, b in zip(big_r, rho)]
    norm_r = mp.sqrt(sum(x * x for x in r))
    norm_big = mp.sqrt(sum(x * x for x in big_r))
    # the tidal potential of the non-rotating frame: mu (1/R - 1/|r|) - mu R.rho/R^3
    dot = sum(b * mp.mpf(float(x)) for b, x in zip(big_r, rho))
    return [float(-mu * x / norm_r**3 + mu * y / norm_big**3) for x, y in zip(r, big_r)], \
        float(mu * (1 / norm_big - 1 / norm_r) - mu * dot / norm_big**3)


def _isolated_bullets(n, scene):
    """A model of n unit point masses with no elements."""
    return ref.ReferenceModel(
        element_nodes=np.zeros((0, 2), int), rest_length=[], diameter=[], density=[],
        modulus=[], stress_coefficients=np.zeros((0, 4)), damping_ratio=[],
        point_mass=np.ones(n), drag_area=0.0, free=True, scene=scene)


def _orbit_cloud(rng, scales, t):
    """Isolated bullets at distances ``scales`` [m] from the reference point."""
    direction = rng.normal(size=(len(scales), 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    rho = direction * np.asarray(scales, dtype=float)[:, None]
    model = _isolated_bullets(len(scales), "orbit")
    return model, rho, ref.reference_orbit(model, t)[0]


def test_orbit_gravity_matches_naive_formula_at_100_km():
    rng = np.random.default_rng(6)
    t = 1234.5
    model, rho, big_r = _orbit_cloud(rng, np.full(20, 1e5), t)
    a = ref.accelerations(model, t, rho, np.zeros_like(rho))
    r = big_r + rho
    mu = model.mu
    naive = (-mu * r / np.linalg.norm(r, axis=1, keepdims=True) ** 3
             + mu * big_r / np.linalg.norm(big_r) ** 3)
    np.testing.assert_allclose(a, naive, rtol=1e-9, atol=1e-9 * np.abs(naive).max())


def test_orbit_gravity_is_accurate_where_the_naive_formula_loses_digits():
    import mpmath as mp  # a declared test dependency: a missing one fails, not skips
    mp.mp.dps = 50
    rng = np.random.default_rng(7)
    t = 777.0
    scales = np.repeat([1e-3, 1.0, 50.0, 1e3, 1e5], 4)
    model, rho, big_r = _orbit_cloud(rng, scales, t)
    a = ref.accelerations(model, t, rho, np.zeros_like(rho))
    gravity_energy = ref.energies(model, t, rho, np.zeros_like(rho))["gravity"]
    mu = model.mu
    r = big_r + rho
    naive = (-mu * r / np.linalg.norm(r, axis=1, keepdims=True) ** 3
             + mu * big_r / np.linalg.norm(big_r) ** 3)
    exact = np.empty_like(a)
    exact_energy = []
    for k in range(len(scales)):
        exact[k], energy = _mp_relative_gravity(mp, mp.mpf(mu), big_r, rho[k])
        exact_energy.append(energy)
    error = np.linalg.norm(a - exact, axis=1) / np.linalg.norm(exact, axis=1)
    naive_error = np.linalg.norm(naive - exact, axis=1) / np.linalg.norm(exact, axis=1)
    assert error.max() < 1e-14, error
    assert naive_error[scales == 1e-3].max() > 1e-9  # the test is meaningful
    # Potential energy: the sum (dominated by the farthest bullets), and each
    # bullet alone, the nearest ones included.
    assert gravity_energy == pytest.approx(math.fsum(exact_energy), rel=1e-14)
    one = _isolated_bullets(1, "orbit")
    single = [ref.energies(one, t, rho[k:k + 1], np.zeros((1, 3)))["gravity"]
              for k in range(len(scales))]
    np.testing.assert_allclose(single, exact_energy, rtol=1e-14)


def test_reference_orbit_is_circular_and_starts_on_x():
    model, _, _ = _orbit_cloud(np.random.default_rng(0), [1.0], 0.0)
    position, velocity = ref.reference_orbit(model, 0.0)
    n = math.sqrt(model.mu / model.orbit_radius**3)
    np.testing.assert_allclose(position, [model.orbit_radius, 0, 0], rtol=1e-15)
    np.testing.assert_allclose(velocity, [0, model.orbit_radius * n, 0], rtol=1e-15)
    quarter = ref.reference_orbit(model, 0.5 * math.pi / n)[0]
    np.testing.assert_allclose(quarter, [0, model.orbit_radius, 0],
                               atol=1e-9 * model.orbit_radius)


@pytest.mark.parametrize("scene", ["vacuum", "ground", "orbit"])
def test_energy_rate_equals_power_budget(scene):
    """d/dt (kinetic + elastic + gravity) = air_power - damping_power + frame_power.

    The time derivative is a central difference along the flow,
    E(t + h, y + h f) - E(t - h, y - h f), so it also checks that
    accelerations, energies and powers describe the same model.
    """
    rng = np.random.default_rng(8)
    extra = {}
    if scene == "ground":
        extra = dict(wind=(3.0, -1.0, 0.5), drag_area=np.where(np.arange(8) < 2, 0.02, 0.0))
    model, r, v = random_net(rng, n_nodes=8, n_elements=16, modulus=1e7,
                             damping_ratio=0.4, point_mass=0.05, diameter=2e-3,
                             scene=scene, **extra)
    if scene == "orbit":
        r = r * 20.0
    t = 10.0
    y = np.concatenate((r.ravel(), v.ravel()))
    f = ref.rhs(model, t, y)
    n = model.n_nodes

    def total(time, state):
        return sum(ref.energies(model, time, state[:3 * n].reshape(n, 3),
                                state[3 * n:].reshape(n, 3)).values())

    h = 1e-6
    rate = (total(t + h, y + h * f) - total(t - h, y - h * f)) / (2 * h)
    damping, air = ref.powers(model, t, r, v)
    frame = ref.frame_power(model, t, r)
    assert damping > 0
    assert (air != 0) == (scene == "ground")
    assert (frame != 0) == (scene == "orbit")
    # Scale: the elastic power sum |T ldot| moved around inside the budget.
    e = ref._elements(model, r, v)
    scale = np.sum(np.abs(e.tension * e.strain_rate)) + abs(air)
    assert abs(rate - (air - damping + frame)) < 1e-6 * scale, (rate, air - damping + frame, scale)


def test_rhs_layout_and_held_nodes():
    rng = np.random.default_rng(9)
    free = np.ones(10, bool)
    free[[0, 4]] = False
    model, r, v = random_net(rng, scene="ground", free=free, point_mass=0.1)
    derivative = ref.rhs(model, 0.0, np.concatenate((r.ravel(), v.ravel())))
    expected_rate = v.copy()
    expected_rate[~free] = 0
    np.testing.assert_array_equal(derivative[:30].reshape(10, 3), expected_rate)
    a = ref.accelerations(model, 0.0, r, v)
    np.testing.assert_array_equal(derivative[30:].reshape(10, 3), a)
    assert np.all(a[~free] == 0) and np.all(a[free] != 0)


def test_invalid_inputs_are_rejected():
    with pytest.raises(ValueError, match="scene"):
        make_model([[0, 1]], 1.0, 2, scene="moon")
    with pytest.raises(ValueError, match="free nodes without mass"):
        make_model([[0, 1]], 1.0, 3)
    with pytest.raises(ValueError, match="element_nodes"):
        make_model([[0, 2]], 1.0, 2)
    model = make_model([[0, 1]], 1.0, 2, point_mass=1.0)
    with pytest.raises(ValueError, match="state"):
        ref.rhs(model, 0.0, np.zeros(6))
