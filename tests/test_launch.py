"""Launch schemes (pynet/launch.py; paper §2, Figs 1-2, Table 2; SPEC §4).

The stowed fold is checked against its documented properties (slack,
inside the canister, corners on the mouth rim, centre at the mouth centre,
deterministic, refused when it cannot be slack). Trigger timing and bullet
release are checked against closed forms on a hand-built minimal mesh whose
tethers stay slack (so the cap and bullets fly freely and the closed forms
are exact); the real-net runs check what cannot be closed-form (the net
slows the cap, stowed nodes wait until pulled, the budget closes).
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

import pynet
from pynet.mesh import HOLD_FREE, HOLD_STOWED

G = 9.80665
CANISTERS = [pynet.Canister(),  # 0.15 m x 0.30 m, axis straight down
             pynet.Canister(radius=0.2, depth=0.1, axis=(1.0, 2.0, -2.0)),
             pynet.Canister(radius=0.05, depth=0.5, axis=(0.0, 1.0, 0.0))]


def small_net(corners, diameter=6.0, grid=0.5, mass=0.02):
    return pynet.rhombic_net(corners, diameter, grid, mass=mass)


def axis_of(canister):
    a = np.asarray(canister.axis, float)
    return a / np.linalg.norm(a)


def cylinder_coordinates(position, canister):
    """(distance to the axis, depth behind the mouth along -axis) of each point."""
    a = axis_of(canister)
    along = position @ a
    radial = position - along[:, None] * a
    return np.linalg.norm(radial, axis=1), -along


def lone_cap_mesh(corners, radius=2.0, tether=100.0):
    """A cap node at the centre and N bullet nodes on the corners, each bullet
    joined to the cap by a slack tether of rest length ``tether`` (100 m:
    never taut in these runs, so nothing pulls the cap or the bullets)."""
    angle = 2 * math.pi * np.arange(corners) / corners
    position = np.vstack([[0.0, 0.0, 0.0],
                          np.stack([radius * np.cos(angle), radius * np.sin(angle), 0 * angle], axis=1)])
    elements = [[0, k + 1] for k in range(corners)]
    return pynet.Mesh(position=position, element_nodes=elements, rest_length=tether, diameter=1e-4,
                      attributes={"corner_nodes": list(range(1, corners + 1)), "centre_node": 0})


def run(case):
    ds = case.run()
    assert ds.attrs["status"] == "completed", ds.attrs.get("status_message")
    return ds


# ------------------------------------------------------------- stowed state

@pytest.mark.parametrize("canister", CANISTERS, ids=["default", "tilted", "sideways"])
@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_stowed_net_is_slack_and_inside_the_canister(corners, canister):
    net = small_net(corners)
    folded = pynet.stow(net, canister)
    assert folded.shape == net.position.shape and np.all(np.isfinite(folded))
    i, j = net.element_nodes.T
    length = np.linalg.norm(folded[j] - folded[i], axis=1)
    # the documented bound: every element shrinks at least by the map's stretch
    radius = net.attributes["design_diameter"] / 2  # the corner radius R
    stretch = math.hypot(canister.radius / radius, math.pi * canister.depth / radius)
    assert np.all(length <= net.rest_length), (length / net.rest_length).max()
    assert (length / net.rest_length).max() <= stretch * (1 + 1e-12)
    to_axis, depth = cylinder_coordinates(folded, canister)
    assert to_axis.max() <= canister.radius * (1 + 1e-12)
    assert depth.min() >= -1e-12 * canister.depth and depth.max() <= canister.depth * (1 + 1e-12)
    # the fold uses the canister: it reaches the wall and the bottom (to one cell's worth)
    assert to_axis.max() >= canister.radius * (1 - 1e-12)
    assert depth.max() >= canister.depth * math.cos(math.pi * net.attributes["grid"] / radius)


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_stowed_56m_nets_are_slack_and_inside_the_default_canister(corners):
    net = pynet.rhombic_net(corners, 56.0, 0.4, mass=2.0)
    canister = pynet.Canister()
    folded = pynet.stow(net, canister)
    i, j = net.element_nodes.T
    assert np.all(np.linalg.norm(folded[j] - folded[i], axis=1) <= net.rest_length)
    to_axis, depth = cylinder_coordinates(folded, canister)
    assert to_axis.max() <= canister.radius * (1 + 1e-12)
    assert depth.min() >= -1e-12 and depth.max() <= canister.depth * (1 + 1e-12)


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_stow_is_deterministic(corners):
    net = small_net(corners)
    for canister in CANISTERS:
        first, second = pynet.stow(net, canister), pynet.stow(small_net(corners), canister)
        np.testing.assert_array_equal(first, second)
    case_a = pynet.Case(net, pynet.two_step(), scene="vacuum")
    case_b = pynet.Case(small_net(corners), pynet.two_step(), scene="vacuum")
    np.testing.assert_array_equal(case_a.initial_mesh.position, case_b.initial_mesh.position)


@pytest.mark.parametrize("canister", CANISTERS, ids=["default", "tilted", "sideways"])
@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_stowed_corners_on_the_mouth_rim_and_centre_at_the_mouth_centre(corners, canister):
    net = small_net(corners)
    folded = pynet.stow(net, canister)
    corner_nodes = net.attributes["corner_nodes"]
    to_axis, depth = cylinder_coordinates(folded[corner_nodes], canister)
    np.testing.assert_allclose(to_axis, canister.radius, rtol=1e-12)
    np.testing.assert_allclose(depth, 0.0, atol=1e-12 * canister.depth)
    # each in its corner's azimuth: corner k at 2 pi k / N from corner 0, counter-clockwise about the axis
    a = axis_of(canister)
    radial = folded[corner_nodes] - np.outer(folded[corner_nodes] @ a, a)
    angle = 2 * math.pi * np.arange(corners) / corners
    r2 = canister.radius**2
    np.testing.assert_allclose(radial @ radial[0], r2 * np.cos(angle), atol=1e-12 * r2)
    np.testing.assert_allclose(np.cross(radial[0], radial) @ a, r2 * np.sin(angle), atol=1e-12 * r2)
    np.testing.assert_array_equal(folded[net.attributes["centre_node"]], 0.0)


def test_too_large_canister_is_refused_and_the_bound_is_sharp():
    net = small_net(4, diameter=6.0)
    radius = 3.0
    with pytest.raises(pynet.InputError, match="canister"):
        pynet.stow(net, pynet.Canister(radius=1.0, depth=1.0))
    with pytest.raises(pynet.InputError, match="canister"):
        pynet.Case(net, pynet.two_step(canister=pynet.Canister(radius=0.5, depth=1.0)), scene="vacuum")
    # the criterion sqrt((r/R)^2 + (pi d/R)^2) < 1, on either side of 1
    r = 0.3
    for stretch, refused in ((0.999, False), (1.001, True)):
        depth = math.sqrt((stretch * radius) ** 2 - r**2) / math.pi
        canister = pynet.Canister(radius=r, depth=depth)
        if refused:
            with pytest.raises(pynet.InputError, match="too large"):
                pynet.stow(net, canister)
        else:
            folded = pynet.stow(net, canister)
            i, j = net.element_nodes.T
            assert np.all(np.linalg.norm(folded[j] - folded[i], axis=1) < net.rest_length)


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_two_step_initial_state(corners):
    net = small_net(corners)
    canister = CANISTERS[1]
    launch = pynet.two_step(10.0, 15.0, 25.0, 3.0, bullet_mass=1.5, cap_mass=1.0, canister=canister)
    case = pynet.Case(net, launch, scene="vacuum")
    mesh, a = case.initial_mesh, axis_of(canister)
    corner_nodes, centre = net.attributes["corner_nodes"], net.attributes["centre_node"]
    np.testing.assert_array_equal(mesh.position, pynet.stow(net, canister))
    assert case.design_net is net
    hold = np.full(net.n_node, HOLD_STOWED)
    hold[corner_nodes], hold[centre] = 1, HOLD_FREE
    np.testing.assert_array_equal(mesh.hold_group, hold)
    velocity = np.zeros((net.n_node, 3))
    velocity[centre] = 10.0 * a
    np.testing.assert_allclose(mesh.velocity, velocity, rtol=0, atol=1e-14)
    point = np.zeros(net.n_node)
    point[corner_nodes], point[centre] = 1.5, 1.0
    np.testing.assert_array_equal(mesh.point_mass, point)
    (trigger,) = case.initial_triggers
    assert trigger.node == centre and trigger.distance == 3.0
    np.testing.assert_allclose(trigger.axis, a, rtol=0, atol=1e-15)


# ----------------------------------------------------------- two-step runs

@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_two_step_trigger_time_and_bullet_release_on_a_lone_cap(corners):
    """Why a hand-built mesh: in a real net the centre's neighbours are stowed
    at stretch x h from the cap (stretch = sqrt((r/R)^2 + (pi d/R)^2) < 1), so
    their elements go taut once the cap has moved about one grid side h, and
    from then on the net drags on the cap: the trigger comes after L_s/v1
    (test_real_net_slows_the_cap...). A canister fold with enough slack would
    need h >~ L_s, not a net. With the bullets tied to the cap by 100 m
    tethers nothing ever pulls: the cap flies at v1, the trigger is at L_s/v1
    exactly, and the bullets fly at their release velocity."""
    v1, v2, alpha, ignition = 10.0, 15.0, 25.0, 3.0
    canister = pynet.Canister(radius=0.15, depth=0.3, axis=(1.0, 2.0, -2.0))
    launch = pynet.two_step(v1, v2, alpha, ignition, bullet_mass=1.5, cap_mass=1.0, canister=canister)
    # records every 7 ms: 0.294 s and 0.301 s bracket the trigger at 0.3 s
    case = pynet.Case(lone_cap_mesh(corners), launch, scene="vacuum",
                      solver=pynet.Solver(rtol=1e-10, atol=1e-10), output=pynet.Output(t_end=0.35, interval=0.007))
    ds = run(case)
    fired = float(ds.trigger_time.values[0])
    # located inside the step on an exact (linear) dense output: measured 0 error
    assert abs(fired - ignition / v1) < 1e-9
    t = ds.time.values
    bullets = np.arange(1, corners + 1)
    before, after = t < fired, t > fired
    assert before.sum() >= 40 and after.sum() >= 7
    start = case.initial_mesh.position[bullets]
    # held bullets do not move before the trigger
    np.testing.assert_array_equal(ds.position.values[before][:, bullets],
                                  np.broadcast_to(start, (before.sum(),) + start.shape))
    np.testing.assert_array_equal(ds.velocity.values[before][:, bullets], 0.0)
    # the first record after it (1 ms later): speed v2, alpha from the axis, in the corner's azimuth
    velocity = ds.velocity.values[after][0, bullets]
    a = axis_of(canister)
    speed = np.linalg.norm(velocity, axis=1)
    np.testing.assert_allclose(speed, v2, rtol=1e-12)
    np.testing.assert_allclose(np.degrees(np.arccos(velocity @ a / speed)), alpha, atol=1e-9)
    radial_v = velocity - np.outer(velocity @ a, a)
    radial_p = start - np.outer(start @ a, a)
    cosine = np.sum(radial_v * radial_p, axis=1) / np.linalg.norm(radial_v, axis=1) / np.linalg.norm(radial_p, axis=1)
    np.testing.assert_allclose(cosine, 1.0, atol=1e-12)
    # and then straight flight from the mouth at that velocity (vacuum, slack tethers)
    tau = (t[after] - fired)[:, None, None]
    np.testing.assert_allclose(ds.position.values[after][:, bullets], start + velocity * tau, rtol=0, atol=1e-11)
    # the launch's energy input is what the bullet nodes got: sum 1/2 m v2^2
    input_expected = 0.5 * float(ds.node_mass.values[bullets].sum()) * v2**2
    np.testing.assert_allclose(ds.energy_input.values[after], input_expected, rtol=1e-12)
    np.testing.assert_array_equal(ds.energy_input.values[before], 0.0)


@pytest.mark.parametrize("h_max", [0.0, 0.01])
def test_every_record_of_the_lone_cap_is_on_its_straight_line(h_max):
    """The same free flight: the cap moves at v1 along the axis, so every
    record, also those interpolated inside the step in which the trigger is
    located (between the step's start and the event), has position v1 t a.
    With h_max = 0 the solver takes a 0.26 s step over free flight; with
    h_max = 0.01 s that step is short."""
    v1, ignition = 10.0, 3.0
    canister = pynet.Canister(radius=0.15, depth=0.3, axis=(1.0, 2.0, -2.0))
    launch = pynet.two_step(v1, 15.0, 25.0, ignition, bullet_mass=1.5, cap_mass=1.0, canister=canister)
    case = pynet.Case(lone_cap_mesh(4), launch, scene="vacuum",
                      solver=pynet.Solver(rtol=1e-10, atol=1e-10, h_max=h_max),
                      output=pynet.Output(t_end=0.35, interval=0.007))
    ds = run(case)
    t, a = ds.time.values, axis_of(canister)
    assert abs(float(ds.trigger_time.values[0]) - ignition / v1) < 1e-9
    np.testing.assert_allclose(ds.velocity.values[:, 0], np.outer(np.full_like(t, v1), a), rtol=0, atol=1e-12)
    error = np.linalg.norm(ds.position.values[:, 0] - np.outer(t * v1, a), axis=1)
    wrong = t[error > 1e-11]
    assert wrong.size == 0, (f"{wrong.size} records off the line, t in [{wrong.min():.3f}, {wrong.max():.3f}] s, "
                             f"worst {error.max():.3g} m at t = {t[error.argmax()]:.3f} s")


def test_real_net_slows_the_cap_and_stowed_nodes_wait_until_pulled_in_the_ground_scene():
    """A 4 m square net, two-step airdrop in the ground scene (gravity along the
    axis): the cap alone would reach L_s = 1 m at 2 L_s/(v1 + sqrt(v1^2 + 2 g L_s));
    the net it pulls makes it later. Before the trigger the held bullets are
    exactly at rest; a stowed node never moves before one of its neighbours
    (it is released only when one of its elements is taut, and every element
    is slack at the start); the nodes not reached are exactly at rest to the
    end although gravity would have dropped them by g t^2/2 = 7 cm."""
    net = small_net(4, diameter=4.0, grid=0.5)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.5, cap_mass=1.0)
    case = pynet.Case(net, launch, scene="ground", solver=pynet.Solver(rtol=1e-8, atol=1e-8),
                      output=pynet.Output(t_end=0.12, interval=0.002))
    ds = run(case)
    v1, ignition = 10.0, 1.0
    lone = 2 * ignition / (v1 + math.sqrt(v1**2 + 2 * G * ignition))
    fired = float(ds.trigger_time.values[0])
    assert lone < fired < lone * 1.05, (fired, lone)
    t, position, velocity = ds.time.values, ds.position.values, ds.velocity.values
    corner_nodes = net.attributes["corner_nodes"]
    before = t < fired
    np.testing.assert_array_equal(position[before][:, corner_nodes],
                                  np.broadcast_to(position[0, corner_nodes], (before.sum(), 4, 3)))
    np.testing.assert_array_equal(velocity[before][:, corner_nodes], 0.0)
    moved = np.any(position != position[0], axis=2)  # (time, node)
    first = np.where(moved.any(axis=0), moved.argmax(axis=0), len(t))
    stowed = np.flatnonzero(case.initial_mesh.hold_group == HOLD_STOWED)
    i, j = net.element_nodes.T
    earliest_neighbour = np.full(net.n_node, len(t))
    np.minimum.at(earliest_neighbour, i, first[j])
    np.minimum.at(earliest_neighbour, j, first[i])
    assert np.all(first[stowed] >= earliest_neighbour[stowed])
    # until it first moves a stowed node has zero velocity
    for k in stowed:
        np.testing.assert_array_equal(velocity[:first[k], k], 0.0)
    never = stowed[first[stowed] == len(t)]
    reached = stowed[first[stowed] < len(t)]
    assert len(never) >= 8 and len(reached) >= 8, (len(never), len(reached))  # both kinds occur


def test_a_stowed_node_waits_for_its_tether_to_go_taut_under_gravity():
    """Hand-built: the cap (centre) and one stowed node m at flat radius R/2
    joined by a tether of rest length 0.8 m; a second stowed node f joined to
    the cap by a 50 m tether (never taut). Airdrop in the ground scene, no air:
    the cap falls v1 t + g t^2/2 along the axis, and the tether is taut when
    |cap - m| = 0.8 m. m is exactly at rest before that, moving after; f is
    exactly at rest throughout (gravity does not act on stowed nodes)."""
    radius = 2.0
    base = lone_cap_mesh(4, radius=radius)
    position = np.vstack([base.position, [[radius / 2, 0.0, 0.0], [0.0, 0.75 * radius, 0.0]]])
    m_node, f_node = 5, 6
    elements = np.vstack([base.element_nodes, [[0, m_node], [0, f_node]]])
    rest = np.concatenate([base.rest_length, [0.8, 50.0]])
    mesh = pynet.Mesh(position=position, element_nodes=elements, rest_length=rest, diameter=1e-4,
                      attributes=base.attributes)
    v1 = 10.0
    launch = pynet.two_step(v1, 15.0, 25.0, 30.0, bullet_mass=1.5, cap_mass=1.0)  # L_s never reached
    case = pynet.Case(mesh, launch, scene=pynet.Scene("ground", air_density=0.0),
                      solver=pynet.Solver(rtol=1e-10, atol=1e-10), output=pynet.Output(t_end=0.1, interval=0.001))
    assert case.initial_mesh.hold_group[m_node] == HOLD_STOWED and case.initial_mesh.hold_group[f_node] == HOLD_STOWED
    start = case.initial_mesh.position
    # the stowed m: at radius r/2 from the axis, depth d sin(pi/2) = d behind the mouth
    a = axis_of(case.launch.canister)
    offset = start[m_node]
    s_pull = offset @ a + math.sqrt(0.8**2 - np.linalg.norm(offset - (offset @ a) * a) ** 2)
    t_pull = (-v1 + math.sqrt(v1**2 + 2 * G * s_pull)) / G
    ds = run(case)
    t, position = ds.time.values, ds.position.values
    assert 0.04 < t_pull < 0.06
    waiting = t < t_pull
    np.testing.assert_array_equal(position[waiting, m_node], np.broadcast_to(start[m_node], (waiting.sum(), 3)))
    np.testing.assert_array_equal(ds.velocity.values[waiting, m_node], 0.0)
    # released at the end of the step that found the tether taut: a step is < 1 ms here
    pulled = t > t_pull + 1e-3
    assert pulled.sum() > 30
    assert np.all(np.linalg.norm(position[pulled, m_node] - start[m_node], axis=1) > 0)
    # f and the held bullets: exactly where they started, to the end
    for k in (f_node, 1, 2, 3, 4):
        np.testing.assert_array_equal(position[:, k], np.broadcast_to(start[k], (len(t), 3)))
        np.testing.assert_array_equal(ds.velocity.values[:, k], 0.0)
    # until the pull the cap is in free fall along the axis
    np.testing.assert_allclose(position[waiting, 0], np.outer(v1 * t[waiting] + G * t[waiting] ** 2 / 2, a),
                               rtol=0, atol=1e-11)


def test_a_pulled_node_takes_its_share_of_the_air_force(tmp_path):
    """The canister shields a stowed node from air until its tether pulls it
    out; then it takes half of each of its elements' cross-flow force, like
    any free node. Same hand-built net as above, air on: the RHS is evaluated
    on one test state (tethers slack, everything at rest but m, which moves
    at u normal to its tether) before the run and after m was pulled. Closed
    form of m's acceleration from the air: 1/2 F/m_m with F = 1/2 rho d l0
    (0.022 + 1.1) |u/2| u/2 against the motion (the element's mean velocity
    is u/2, normal to it); before the pull, none (and no gravity)."""
    radius, diameter, rest, rho = 2.0, 1e-3, 0.8, 1.225
    base = lone_cap_mesh(4, radius=radius)
    position = np.vstack([base.position, [[radius / 2, 0.0, 0.0], [0.0, 0.75 * radius, 0.0]]])
    m_node, f_node = 5, 6
    mesh = pynet.Mesh(position=position, element_nodes=np.vstack([base.element_nodes, [[0, m_node], [0, f_node]]]),
                      rest_length=np.concatenate([base.rest_length, [rest, 50.0]]), diameter=diameter,
                      attributes=base.attributes)
    launch = pynet.two_step(10.0, 15.0, 25.0, 30.0, bullet_mass=1.5, cap_mass=1.0)
    case = pynet.Case(mesh, launch, scene=pynet.Scene("ground", air_density=rho),
                      output=pynet.Output(t_end=0.1, interval=0.01))
    start = case.initial_mesh.position
    n = len(start)
    axis = start[m_node] - start[0]
    u = 5.0 * np.cross(axis, [0.0, 0.0, 1.0]) / np.linalg.norm(np.cross(axis, [0.0, 0.0, 1.0]))
    assert np.linalg.norm(axis) < rest  # the test state's tether is slack: no tension
    velocity = np.zeros_like(start)
    velocity[m_node] = u
    velocity[f_node] = u
    with case.session(tmp_path) as session:
        y = np.concatenate([start.ravel(), velocity.ravel(), np.zeros(session.state_size() - 6 * n)])
        before = session.rhs(0.0, y)[3 * n:6 * n].reshape(n, 3)
        while not session.advance(1):
            pass
        after = session.rhs(0.0, y)[3 * n:6 * n].reshape(n, 3)
    node_mass = 0.5 * pynet.Material().density * math.pi / 4 * diameter**2 * rest  # half its one element
    np.testing.assert_array_equal(before[[m_node, f_node]], 0.0)
    np.testing.assert_array_equal(after[f_node], 0.0)  # never pulled: still shielded
    half = -u / 2
    force = 0.5 * rho * diameter * rest * (0.022 + 1.1) * np.linalg.norm(half) * half
    expected = 0.5 * force / node_mass + np.array([0.0, 0.0, -G])
    np.testing.assert_allclose(after[m_node], expected, rtol=1e-12)


@pytest.mark.parametrize("corners", [3, 8])
def test_held_and_stowed_nodes_feel_no_gravity_in_the_rhs(corners, tmp_path):
    net = small_net(corners)
    case = pynet.Case(net, pynet.two_step(), scene="ground")
    mesh, n = case.initial_mesh, net.n_node
    with case.session(tmp_path) as session:
        quadratures = np.zeros(session.state_size() - 6 * n)  # energy quadratures, zero at t = 0
        y = np.concatenate([mesh.position.ravel(), mesh.velocity.ravel(), quadratures])
        accel = session.rhs(0.0, y)[3 * n:6 * n].reshape(n, 3)
    held = mesh.hold_group != HOLD_FREE
    assert held.sum() == n - 1
    np.testing.assert_array_equal(accel[held], 0.0)
    # the cap feels gravity (and the air on its slack tethers, moving at v1)
    centre = net.attributes["centre_node"]
    assert accel[centre, 2] < -0.5 * G


# ----------------------------------------------------------------- one-step

@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_one_step_bullets_leave_at_v0_and_alpha_at_t0(corners):
    v0, alpha = 15.0, 25.0
    canister = CANISTERS[1]
    net = small_net(corners)
    launch = pynet.one_step(v0, alpha, bullet_mass=pynet.equal_energy_bullet_mass(corners), canister=canister)
    case = pynet.Case(net, launch, scene="vacuum", output=pynet.Output(t_end=0.01, interval=0.01))
    corner_nodes = net.attributes["corner_nodes"]
    hold = np.full(net.n_node, HOLD_STOWED)
    hold[corner_nodes] = HOLD_FREE
    np.testing.assert_array_equal(case.initial_mesh.hold_group, hold)
    assert case.initial_triggers == ()
    np.testing.assert_array_equal(case.initial_mesh.point_mass[net.attributes["centre_node"]], 0.0)
    ds = run(case)
    a = axis_of(canister)
    for velocity in (case.initial_mesh.velocity[corner_nodes], ds.velocity.values[0, corner_nodes]):
        speed = np.linalg.norm(velocity, axis=1)
        np.testing.assert_allclose(speed, v0, rtol=1e-14)
        np.testing.assert_allclose(np.degrees(np.arccos(velocity @ a / speed)), alpha, atol=1e-10)
        start = case.initial_mesh.position[corner_nodes]
        radial_v = velocity - np.outer(velocity @ a, a)
        radial_p = start - np.outer(start @ a, a)
        np.testing.assert_allclose(np.sum(radial_v * radial_p, axis=1),
                                   np.linalg.norm(radial_v, axis=1) * np.linalg.norm(radial_p, axis=1), rtol=1e-12)
    others = np.setdiff1d(np.arange(net.n_node), corner_nodes)
    np.testing.assert_array_equal(ds.velocity.values[0, others], 0.0)


# ------------------------------------------------------ equal-energy masses

def test_equal_energy_masses_reproduce_table_2():
    table = {3: 2.0, 4: 1.5, 6: 1.0, 8: 0.75}
    for corners, mass in table.items():
        assert pynet.equal_energy_bullet_mass(corners, reference_corners=4, reference_mass=1.5) == \
            pytest.approx(mass, rel=1e-15)
        assert pynet.equal_energy_bullet_mass(corners) == pytest.approx(mass, rel=1e-15)


def bullet_energy(case):
    """sum over bullets of 1/2 m v^2 in the launch's initial state: m the point mass on
    the corner node, v its velocity (one-step) or release velocity (two-step)."""
    corner_nodes = case.design_net.attributes["corner_nodes"]
    mesh = case.initial_mesh
    velocity = mesh.velocity if isinstance(case.launch, pynet.OneStep) else mesh.release_velocity
    return float(np.sum(0.5 * mesh.point_mass[corner_nodes] * np.sum(velocity[corner_nodes] ** 2, axis=1)))


def test_equal_energy_launches_have_equal_bullet_kinetic_energy():
    reference = 0.5 * 4 * 1.5 * 15.0**2  # 675 J
    for corners in (3, 4, 6, 8):
        net = small_net(corners)
        mass = pynet.equal_energy_bullet_mass(corners)
        for launch in (pynet.one_step(15.0, 25.0, bullet_mass=mass),
                       pynet.two_step(10.0, 15.0, 25.0, 3.0, bullet_mass=mass)):
            assert bullet_energy(pynet.Case(net, launch, scene="vacuum")) == pytest.approx(reference, rel=1e-13)


@pytest.mark.parametrize("speed", [7.5, 10.0, 20.0, 30.0])
def test_equal_energy_masses_scale_with_speed_to_the_minus_two(speed):
    reference = 0.5 * 4 * 1.5 * 15.0**2
    for corners in (3, 4, 6, 8):
        mass = pynet.equal_energy_bullet_mass(corners, 4, 1.5, speed=speed, reference_speed=15.0)
        assert mass == pytest.approx(pynet.equal_energy_bullet_mass(corners) * (15.0 / speed) ** 2, rel=1e-14)
        net = small_net(corners)
        for launch in (pynet.one_step(speed, 25.0, bullet_mass=mass),
                       pynet.two_step(10.0, speed, 25.0, 3.0, bullet_mass=mass)):
            assert bullet_energy(pynet.Case(net, launch, scene="vacuum")) == pytest.approx(reference, rel=1e-13)
    with pytest.raises(pynet.InputError, match="reference_speed"):
        pynet.equal_energy_bullet_mass(4, speed=speed)


# ------------------------------------------------------- budget, executable

def ground_two_step(rtol, t_end=0.4):
    """A 4 m hexagonal net (grid 0.5 m, 20 g), two-step airdrop in the ground
    scene with air: L_s = 1 m, v1 = 10 m/s, v2 = 15 m/s, alpha = 25 deg, Table 2
    bullets (1 kg), cap 1 kg. The bullets fire at 0.096 s; tethers snap taut."""
    net = small_net(6, diameter=4.0, grid=0.5)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=pynet.equal_energy_bullet_mass(6), cap_mass=1.0)
    return pynet.Case(net, launch, scene="ground", solver=pynet.Solver(rtol=rtol, atol=rtol),
                      output=pynet.Output(t_end=t_end, interval=0.005))


@pytest.mark.slow
def test_energy_budget_closes_on_a_two_step_ground_launch():
    closure = {}
    for rtol in (1e-6, 1e-9):
        ds = run(ground_two_step(rtol))
        fired = float(ds.trigger_time.values[0])
        assert 0.09 < fired < 0.1
        # the booked input: 1/2 m v2^2 of the six bullet nodes (lumped masses), set at the trigger
        corner_nodes = ground_two_step(rtol).design_net.attributes["corner_nodes"]
        expected_input = 0.5 * float(ds.node_mass.values[corner_nodes].sum()) * 15.0**2
        after = ds.time.values > fired
        np.testing.assert_allclose(ds.energy_input.values[after], expected_input, rtol=1e-12)
        budget = pynet.energy_budget(ds)
        # every term matters: damping, air and gravity are sizeable
        assert float(ds.energy_damping[-1]) > 1.0 and float(ds.energy_air[-1]) < -10.0
        assert abs(float(ds.energy_gravity[-1])) > 10.0
        scale = float(ds.energy_kinetic[0]) + expected_input  # 50 J (cap) + 675 J (bullets)
        closure[rtol] = float(np.abs(budget.closure).max()) / scale
    # Measured (this net, 0.4 s, scale 725 J): 1.5e-6 at rtol 1e-6, 7.8e-7 at
    # 1e-7, 1.3e-7 at 1e-9, 1.3e-8 at 1e-10 (the 4 m square net: 3.3e-6,
    # 7.2e-7 at 1e-8, 1.5e-8 at 1e-10). Snaps make the RHS discontinuous
    # (docs/model.md), so the closure falls slower than rtol; the trigger's
    # jump in kinetic energy is booked exactly (energy_input above), so it
    # adds nothing. Bounds with ~7x margin, and it must fall with rtol (a
    # trigger input booked wrongly would show as a constant offset of order
    # the 675 J put in, a quadrature out of error control as a floor).
    assert closure[1e-6] < 1e-5, closure
    assert closure[1e-9] < 1e-6, closure
    assert closure[1e-9] < closure[1e-6] / 2, closure


def test_executable_runs_a_written_two_step_case_like_python(tmp_path):
    case = ground_two_step(1e-7, t_end=0.3)
    namelist = case.write(tmp_path, "twostep")
    assert namelist == tmp_path / "twostep.nml" and (tmp_path / "twostep_mesh.nc").is_file()
    result = subprocess.run([pynet._core.executable(), "twostep.nml", "-o", "exe.nc"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    python = run(case)
    with pynet.open_dataset(tmp_path / "exe.nc") as exe:
        assert exe.attrs["status"] == "completed"
        assert float(exe.trigger_time[0]) > 0 and float(exe.tension.max()) > 0  # the case exercises both
        np.testing.assert_array_equal(exe.time.values, python.time.values)
        for name in ("position", "velocity", "tension", "energy_kinetic", "energy_elastic", "energy_gravity",
                     "energy_damping", "energy_air", "energy_input", "trigger_time"):
            np.testing.assert_allclose(exe[name].values, python[name].values, rtol=1e-12, atol=0, err_msg=name)
        assert exe.attrs["steps_accepted"] == python.attrs["steps_accepted"]
        np.testing.assert_array_equal(exe.node_hold_group.values, case.initial_mesh.hold_group)
