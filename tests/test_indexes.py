"""The deployment indexes (pynet.indexes, docs/indexes.md) on hand-built
trajectories whose answers follow from geometry, and on a real run.

The constructed scenes: N bullets on a rigid regular N-gon of radius r(t) and
a net filling the polygon (sector grids between the centre and the corners),
expanding radially and descending along the canister axis a_hat at speed w.
The net bulges along the axis (which a projection must ignore) and the whole
scene drifts sideways (which nothing horizontal may see). The same scene is
built with a_hat = -z and with an oblique a_hat (the scene rotated as a
whole), with the node order shuffled. Expected values: D_h = 2 r,
D_v = w t, radius r, internal diameter 2 r cos(pi/N), external 2 r,
projected area N/2 r^2 sin(2 pi/N).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import pynet
from pynet import indexes

CASES = Path(__file__).resolve().parent.parent / "cases"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
RTOL = 1e-12

#: axes of the two frames: straight down, and an oblique direction
DOWN = np.array([0.0, 0.0, -1.0])


def rotation(axis, angle) -> np.ndarray:
    """Rotation matrix about ``axis`` by ``angle`` [rad] (Rodrigues)."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


ROTATIONS = {"down": np.eye(3), "oblique": rotation((0.3, -0.8, 0.5), 1.1)}


def polygon_area(corners, radius):
    """Area of the regular polygon with circumradius ``radius``."""
    return 0.5 * corners * radius**2 * math.sin(2 * math.pi / corners)


def unit_net(corners, cells=5):
    """Net nodes filling the unit regular polygon (circumradius 1) in its plane:
    per sector, i/M v_k + j/M v_k+1 with i + j <= M; the vertices are nodes.
    Returns (points (n, 2), corner node indices in corner order, centre index)."""
    angle = 2 * math.pi * np.arange(corners) / corners + 0.3  # phase: no vertex on a frame axis
    vertex = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    points = []
    for k in range(corners):
        a, b = vertex[k], vertex[(k + 1) % corners]
        for i in range(cells + 1):
            for j in range(cells + 1 - i):
                points.append((i * a + j * b) / cells)
    points = np.unique(np.round(np.array(points), 14), axis=0)
    corner_nodes = [int(np.linalg.norm(points - v, axis=1).argmin()) for v in vertex]
    centre = int(np.linalg.norm(points, axis=1).argmin())
    return points, corner_nodes, centre


def scene(corners, radius, axial, *, frame="down", shuffle=True, design_diameter=None, bulge=0.4,
          drift=(0.7, -0.4), times=None, with_corner_attr=True, tension=None, seed=0):
    """A trajectory Dataset of the rigid expanding polygon net.

    ``radius(t)`` and ``axial(t)`` (position of the whole net along a_hat) are
    functions of time; the frame rotates the whole scene (positions and a_hat)
    and translates it. Node order is shuffled (corner_nodes keep corner order).
    """
    times = np.linspace(0.0, 1.0, 21) if times is None else np.asarray(times, dtype=float)
    points, corner_nodes, centre = unit_net(corners)
    n = len(points)
    rng = np.random.default_rng(seed)
    if shuffle == "corners_first":  # corner k is node k, the centre node N
        rest = [i for i in range(n) if i not in corner_nodes and i != centre]
        order = np.empty(n, dtype=int)
        order[corner_nodes + [centre] + rest] = np.arange(n)
    else:
        order = rng.permutation(n) if shuffle else np.arange(n)  # new index of old node i: order[i]
    rho = np.linalg.norm(points, axis=1)
    # local frame: the plane is x-y, a_hat = -z; e_1, e_2 and a_hat are right-handed
    local = np.zeros((len(times), n, 3))
    for k, t in enumerate(times):
        r = radius(t)
        local[k, :, 0] = r * points[:, 0] + drift[0] * t
        local[k, :, 1] = r * points[:, 1] + drift[1] * t
        # along a_hat (= -z): the whole net at axial(t), net nodes lagging by a bulge
        local[k, :, 2] = -(axial(t) - bulge * (1 - rho**2))
    R = ROTATIONS[frame]
    offset = np.array([3.0, -2.0, 1.5])
    position = np.empty_like(local)
    position[:, order, :] = local @ R.T + offset
    point_mass = np.zeros(n)
    point_mass[order[corner_nodes]] = 1.5
    point_mass[order[centre]] = 1.0  # the cap: heavy, but not a bullet
    n_element = 7
    if tension is None:
        tension = np.zeros((len(times), n_element))
    zeros = xr.DataArray(np.zeros(len(times)), dims="time")
    ds = xr.Dataset(
        {"position": (("time", "node", "spatial"), position, {"units": "m"}),
         "node_point_mass": ("node", point_mass, {"units": "kg"}),
         "tension": (("time", "element"), tension, {"units": "N"}),
         **{f"energy_{name}": zeros.copy() for name in
            ("kinetic", "elastic", "gravity", "damping", "air", "input", "frame")}},
        coords={"time": ("time", times, {"units": "s"}), "node": np.arange(n), "spatial": ["x", "y", "z"],
                "element": np.arange(tension.shape[1])},
        attrs={"centre_node": int(order[centre]), "corners": int(corners),
               "design_diameter": float(2 * radius(times[-1]) if design_diameter is None else design_diameter),
               "canister_axis": R @ DOWN})
    ds.energy_kinetic[:] = 1.0
    if with_corner_attr:
        ds.attrs["corner_nodes"] = np.array([order[c] for c in corner_nodes])
    return ds


def expanding(corners, frame="down", r0=0.5, u=3.0, w=2.0, **options):
    return scene(corners, lambda t: r0 + u * t, lambda t: 1.2 + w * t, frame=frame, **options)


def assert_close(actual, expected, rtol=RTOL, atol=0.0):
    np.testing.assert_allclose(np.asarray(actual, dtype=float), np.asarray(expected, dtype=float),
                               rtol=rtol, atol=atol)


# ---------------------------------------------------------------- geometry
@pytest.mark.parametrize("frame", list(ROTATIONS))
@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_expanding_polygon_geometry(corners, frame):
    r0, u, w = 0.5, 3.0, 2.0
    ds = expanding(corners, frame, r0, u, w)
    t = ds.time.values
    r = r0 + u * t
    assert_close(indexes.canister_axis(ds), ROTATIONS[frame] @ DOWN)
    # D_h: the diagonal 2 r (even N); odd N: twice the mean radius, also 2 r
    assert_close(indexes.horizontal_distance(ds), 2 * r)
    assert_close(indexes.vertical_descent(ds), w * t, atol=1e-13)  # exactly 0 at t = 0
    assert_close(indexes.deployment_radius(ds), r)
    assert_close(indexes.internal_diameter(ds), 2 * r * math.cos(math.pi / corners))
    assert_close(indexes.external_diameter(ds), 2 * r)
    assert_close(indexes.projected_area(ds), polygon_area(corners, r))
    # design values: D_d = 2 r(t_end) here
    assert_close(indexes.design_area(ds), polygon_area(corners, r[-1]))


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_indexes_invariant_under_rotation_of_the_scene(corners):
    straight, oblique = expanding(corners, "down"), expanding(corners, "oblique")
    for name in ("horizontal_distance", "vertical_descent", "deployment_radius", "internal_diameter",
                 "external_diameter", "projected_area", "energy_attenuation"):
        assert_close(getattr(indexes, name)(oblique), getattr(indexes, name)(straight), atol=1e-13)
    for name in ("opening", "effective_deployment", "summary"):
        a, b = getattr(indexes, name)(oblique), getattr(indexes, name)(straight)
        for key in a:
            assert_close(a[key], b[key], atol=1e-13)


@pytest.mark.parametrize("corners", [3, 6])
def test_bullets_without_corner_nodes_attribute_are_the_heavy_nodes_but_the_centre(corners):
    """Without ``corner_nodes``: the nodes with a point mass, in index order,
    except ``centre_node`` (the cap also has a point mass)."""
    r = 0.5 + 3.0 * np.linspace(0.0, 1.0, 21)
    ds = expanding(corners, "oblique", with_corner_attr=False)
    with_attr = expanding(corners, "oblique")
    heavy = set(np.flatnonzero(ds.node_point_mass.values > 0)) - {ds.attrs["centre_node"]}
    assert len(heavy) == corners
    np.testing.assert_array_equal(indexes.bullet_nodes(ds), sorted(heavy))
    np.testing.assert_array_equal(indexes.bullet_nodes(with_attr), with_attr.attrs["corner_nodes"])
    # indexes that do not depend on the corner order
    assert_close(indexes.deployment_radius(ds), r)
    assert_close(indexes.internal_diameter(ds), 2 * r * math.cos(math.pi / corners))
    assert_close(indexes.external_diameter(ds), 2 * r)
    # D_h pairs bullet k with bullet k + N/2 in that order: right when the
    # nodes are numbered in corner order (and for odd N, which has no pairs)
    in_order = expanding(corners, "oblique", with_corner_attr=False, shuffle="corners_first")
    np.testing.assert_array_equal(indexes.bullet_nodes(in_order), np.arange(corners))
    assert_close(indexes.horizontal_distance(in_order), 2 * r)


def test_canister_axis_default_is_straight_down_and_normalised():
    ds = expanding(4)
    del ds.attrs["canister_axis"]
    assert_close(indexes.canister_axis(ds), DOWN)
    ds.attrs["canister_axis"] = [0.0, 3.0, 4.0]
    assert_close(indexes.canister_axis(ds), [0.0, 0.6, 0.8])


def test_design_values_from_attributes():
    for corners in (3, 4, 6, 8):
        ds = expanding(corners, design_diameter=56.0)
        assert_close(indexes.design_area(ds), polygon_area(corners, 28.0))
    ds = expanding(6, design_diameter=56.0)
    del ds.attrs["corners"]  # falls back on the bullet count
    assert_close(indexes.design_area(ds), polygon_area(6, 28.0))
    assert_close(indexes.design_area(expanding(4, design_diameter=2.0)), 2.0)  # the square of diagonal 2


def test_rectangle_of_bullets():
    """A non-regular polygon: bullets on an a x b rectangle (corner order),
    centre at its middle: inscribed diameter min(a, b), circumscribed the diagonal."""
    a, b = 3.0, 1.2
    corner = np.array([[a, b], [-a, b], [-a, -b], [a, -b]]) / 2
    times = np.array([0.0, 0.5])
    grid = np.array([[x, y] for x in np.linspace(-a / 2, a / 2, 7) for y in np.linspace(-b / 2, b / 2, 5)])
    nodes = np.concatenate([corner, [[0.0, 0.0]], grid])
    R = ROTATIONS["oblique"]
    local = np.zeros((2, len(nodes), 3))
    local[:, :, :2] = nodes
    local[1, :, 2] = -0.8  # descends 0.8 m along a_hat = -z
    position = local @ R.T
    ds = xr.Dataset({"position": (("time", "node", "spatial"), position),
                     "node_point_mass": ("node", np.r_[np.ones(5), np.zeros(len(grid))])},
                    coords={"time": times, "spatial": ["x", "y", "z"]},
                    attrs={"corner_nodes": [0, 1, 2, 3], "centre_node": 4, "canister_axis": R @ DOWN})
    diagonal = math.hypot(a, b)
    assert_close(indexes.horizontal_distance(ds), [diagonal] * 2)
    assert_close(indexes.vertical_descent(ds), [0.0, 0.8])
    assert_close(indexes.deployment_radius(ds), [diagonal / 2] * 2)
    assert_close(indexes.internal_diameter(ds), [min(a, b)] * 2)
    assert_close(indexes.external_diameter(ds), [diagonal] * 2)
    assert_close(indexes.projected_area(ds), [a * b] * 2)


def test_projected_area_is_the_convex_hull_an_upper_bound():
    """A concave (star) net: the hull of its nodes is the polygon of its tips,
    more than the star covers; nodes inside the hull change nothing."""
    corners, tip, notch = 6, 2.0, 1.0
    angle = np.pi * np.arange(2 * corners) / corners
    star = np.stack([np.where(np.arange(2 * corners) % 2 == 0, tip, notch) * np.cos(angle),
                     np.where(np.arange(2 * corners) % 2 == 0, tip, notch) * np.sin(angle)], axis=1)
    x, y = star[:, 0], star[:, 1]
    star_area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    inner = 0.3 * star  # inside the star
    nodes = np.concatenate([star, inner, [[0, 0]]])
    position = np.zeros((1, len(nodes), 3))
    position[0, :, :2] = nodes
    position[0, :, 2] = np.linspace(0, 5, len(nodes))  # depth along the axis: projected away
    ds = xr.Dataset({"position": (("time", "node", "spatial"), position),
                     "node_point_mass": ("node", np.zeros(len(nodes)))},
                    coords={"time": [0.0], "spatial": ["x", "y", "z"]})
    area = float(indexes.projected_area(ds)[0])
    assert_close(area, polygon_area(corners, tip))
    assert area > star_area


def test_projected_area_fallback_without_scipy_agrees(monkeypatch):
    """The module's own hull (monotone chain) when scipy is missing."""
    datasets = [expanding(n, "oblique") for n in (3, 4, 6, 8)]
    with_scipy = [indexes.projected_area(ds).values for ds in datasets]
    monkeypatch.setitem(sys.modules, "scipy.spatial", None)  # import fails
    for ds, expected, n in zip(datasets, with_scipy, (3, 4, 6, 8)):
        fallback = indexes.projected_area(ds).values
        assert_close(fallback, expected)
        assert_close(fallback, polygon_area(n, 0.5 + 3.0 * ds.time.values))
    assert indexes._hull_area(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])) == 0.0  # collinear


def test_projected_area_of_a_degenerate_frame_is_zero():
    """All nodes on one line across the plane (a net seen edge-on): no area.
    A frame of collinear or coincident points must give 0, not fail."""
    position = np.zeros((2, 5, 3))
    position[0, :, 0] = np.linspace(-1, 1, 5)  # a line in the plane
    position[1, :, 2] = np.linspace(-1, 1, 5)  # a line along the axis: one point projected
    ds = xr.Dataset({"position": (("time", "node", "spatial"), position),
                     "node_point_mass": ("node", np.zeros(5))},
                    coords={"time": [0.0, 1.0], "spatial": ["x", "y", "z"]})
    assert_close(indexes.projected_area(ds), [0.0, 0.0])


# ---------------------------------------------------------------- opening
@pytest.mark.parametrize("frame", list(ROTATIONS))
def test_opening_time_is_the_time_of_the_maximum_area(frame):
    r_max, t_peak = 2.5, 0.45
    ds = scene(6, lambda t: r_max - 4.0 * (t - t_peak) ** 2, lambda t: 2.0 * t, frame=frame,
               times=np.linspace(0.0, 1.0, 41))
    out = indexes.opening(ds)
    assert_close(out.opening_time, t_peak)
    assert_close(out.max_projected_area, polygon_area(6, r_max))
    assert out.opening_time.attrs["units"] == "s" and out.max_projected_area.attrs["units"] == "m2"
    # a given area history is used as is
    history = xr.DataArray(np.r_[np.arange(10.0), 3.0], dims="time", coords={"time": np.linspace(0, 2, 11)})
    assert_close(indexes.opening(ds.isel(time=slice(0, 11)).assign_coords(time=history.time), history)
                 .opening_time, 1.8)


# ------------------------------------------------------ effective deployment
#: area / design area at t = 0, 0.1, ..., 1.0: rises, falls, rises again
AREA_HISTORY = np.array([0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 0.9, 0.7, 0.45, 0.3, 0.55])
#: time above the threshold by linear interpolation between records:
#: 0.5: up at 0.25 (0.4 -> 0.6), down at 0.78 (0.7 -> 0.45), up at 0.98 (0.3 -> 0.55)
#: 0.75: up at 0.375 (0.6 -> 0.8), down at 0.675 (0.9 -> 0.7)
EFFECTIVE_TIME = {0.5: (0.78 - 0.25) + (1.0 - 0.98), 0.75: 0.675 - 0.375, 0.05: 1.0, 1.2: 0.0,
                  0.95: 0.1 * (0.05 / 0.2) + 0.1 * (0.05 / 0.1)}  # up at 0.475, down at 0.55


@pytest.mark.parametrize("frame", list(ROTATIONS))
@pytest.mark.parametrize("fraction", sorted(EFFECTIVE_TIME))
def test_effective_time_and_distance(fraction, frame):
    corners, design_diameter, w = 4, 10.0, 3.0
    design = polygon_area(corners, design_diameter / 2)
    times = np.linspace(0.0, 1.0, 11)

    def radius(t):  # the polygon area is AREA_HISTORY x design at the records
        k = int(round(t * 10))
        return math.sqrt(AREA_HISTORY[k] * design / polygon_area(corners, 1.0))

    ds = scene(corners, radius, lambda t: 5.0 + w * t, frame=frame, times=times,
               design_diameter=design_diameter)
    assert_close(indexes.projected_area(ds), AREA_HISTORY * design)
    out = indexes.effective_deployment(ds, fraction)
    assert_close(out.effective_time, EFFECTIVE_TIME[fraction], atol=1e-14)
    # the centre moves along a_hat at w (the sideways drift does not count)
    assert_close(out.effective_distance, w * EFFECTIVE_TIME[fraction], atol=1e-13)
    assert_close(out.attrs["threshold_area_m2"], fraction * design)
    assert out.effective_time.attrs["units"] == "s" and out.effective_distance.attrs["units"] == "m"
    assert out.effective_time.attrs["threshold_fraction"] == fraction
    # the same with the area history given
    given = indexes.effective_deployment(ds, fraction, area=xr.DataArray(AREA_HISTORY * design, dims="time"))
    assert_close(given.effective_time, EFFECTIVE_TIME[fraction], atol=1e-14)


def test_effective_distance_counts_travel_both_ways_and_only_while_effective():
    """Centre along the axis: +1 m per 0.1 s, then back at -2 m per 0.1 s;
    area above the threshold (0.5) from t = 0.25 to 0.78 and after 0.98."""
    axial_records = np.array([0, 1, 2, 3, 4, 5, 3, 1, -1, -3, -5], dtype=float)
    design = polygon_area(4, 5.0)

    def radius(t):
        return math.sqrt(AREA_HISTORY[int(round(t * 10))] * design / polygon_area(4, 1.0))

    ds = scene(4, radius, lambda t: axial_records[int(round(t * 10))], times=np.linspace(0, 1, 11),
               design_diameter=10.0)
    out = indexes.effective_deployment(ds)
    # 0.25-0.5: 2.5 m; 0.5-0.78: 0.28 s at 20 m/s = 5.6 m; 0.98-1.0: 0.02 s at 20 m/s = 0.4 m
    assert_close(out.effective_distance, 2.5 + 5.6 + 0.4)
    assert_close(out.effective_time, 0.55)


@pytest.mark.parametrize("fraction", [0.0, 2.0, -0.5])
def test_effective_deployment_refuses_a_fraction_out_of_range(fraction):
    ds = expanding(4)
    with pytest.raises(ValueError, match="fraction"):
        indexes.effective_deployment(ds, fraction)
    with pytest.raises(ValueError, match="fraction"):
        ds.pynet.effective_deployment(fraction=fraction)
    with pytest.raises(ValueError, match="fraction"):
        indexes.summary(ds, fraction)


# ---------------------------------------------------------- internal force
def test_internal_force_against_numpy():
    rng = np.random.default_rng(7)
    tension = rng.gamma(2.0, 30.0, size=(21, 57)) * (rng.random((21, 57)) > 0.3)  # slack elements: 0
    ds = expanding(4, tension=tension)
    out = indexes.internal_force(ds)
    assert_close(out["max"], tension.max(axis=1))
    assert_close(out["mean"], tension.mean(axis=1))
    assert_close(out["variance"], tension.var(axis=1))  # over elements, ddof 0
    assert_close(out["overall_max"], tension.max())
    assert_close(out["overall_mean"], tension.mean())
    assert_close(out["overall_variance"], tension.var())
    assert out["max"].dims == ("time",)
    for name, units in (("max", "N"), ("mean", "N"), ("variance", "N2"), ("overall_max", "N"),
                        ("overall_mean", "N"), ("overall_variance", "N2")):
        assert out[name].attrs["units"] == units and out[name].attrs["long_name"]


# -------------------------------------------------------- energy attenuation
def budget_scene(with_input=True, with_frame=True):
    """A hand-built energy history that closes: kinetic + elastic =
    initial + input + gravity work + frame work - dissipated."""
    ds = expanding(4)
    t = ds.time.values
    kinetic0, elastic0 = 50.0, 2.0
    gravity = 4.0 - 30.0 * t**2  # potential: falls, gravity does work 30 t^2
    damping = 40.0 * t**1.5
    air = -12.0 * t**2  # work by air (negative: it takes energy)
    energy_input = np.where(t >= 0.3, 900.0, 0.0)  # bullets fired at 0.3 s
    frame = 5.0 * np.sin(2.0 * t)
    supplied_now = kinetic0 + elastic0 + (gravity[0] - gravity) + (energy_input if with_input else 0) \
        + (frame if with_frame else 0)
    left = supplied_now - (damping - air)
    elastic = elastic0 + 10.0 * t
    ds["energy_kinetic"][:] = left - elastic
    ds["energy_elastic"][:] = elastic
    ds["energy_gravity"][:] = gravity
    ds["energy_damping"][:] = damping
    ds["energy_air"][:] = air
    ds["energy_input"][:] = energy_input
    ds["energy_frame"][:] = frame
    if not with_input:
        ds = ds.drop_vars("energy_input")
    if not with_frame:
        ds = ds.drop_vars("energy_frame")
    supplied = kinetic0 + elastic0 + (gravity[0] - gravity) + (900.0 if with_input else 0) \
        + (frame if with_frame else 0)
    return ds, (damping - air) / supplied, t


@pytest.mark.parametrize("with_input,with_frame", [(True, True), (True, False), (False, False)])
def test_energy_attenuation_against_a_hand_built_budget(with_input, with_frame):
    ds, expected, t = budget_scene(with_input, with_frame)
    closure = pynet.energy_budget(ds).closure
    assert_close(closure, 0.0, atol=1e-11)  # the hand-built budget closes
    value = indexes.energy_attenuation(ds)
    # supplied = initial kinetic + elastic + the launch input (all of it, from
    # t = 0) + gravity's work + the frame's work; dissipated = damping - air
    assert_close(value, expected)
    assert value.attrs["units"] == "1" and value.dims == ("time",)
    # once every trigger has fired, what is not dissipated is the kinetic + elastic left
    after = t >= 0.3
    left = (ds.energy_kinetic + ds.energy_elastic).values
    assert_close(value.values[after], 1 - left[after] / (left[after] + (ds.energy_damping - ds.energy_air)
                                                         .values[after]))
    assert np.all((value >= 0) & (value <= 1))


# ------------------------------------------------------------------ summary
SUMMARY_UNITS = {"max_projected_area": "m2", "opening_time": "s", "effective_time": "s", "effective_distance": "m",
                 "max_D_h": "m", "max_internal_diameter": "m", "max_external_diameter": "m",
                 "max_deployment_radius": "m", "force_overall_max": "N", "force_overall_mean": "N",
                 "force_overall_variance": "N2", "final_energy_attenuation": "1", "design_area": "m2"}


@pytest.mark.parametrize("corners", [3, 8])
def test_summary_returns_every_scalar_with_units(corners):
    rng = np.random.default_rng(3)
    tension = rng.random((21, 11)) * 100
    r0, u, w, diameter = 0.5, 3.0, 2.0, 7.0
    ds = expanding(corners, "oblique", r0, u, w, design_diameter=diameter, tension=tension)
    ds_budget, attenuation, _ = budget_scene()
    for name in ("energy_kinetic", "energy_elastic", "energy_gravity", "energy_damping", "energy_air",
                 "energy_input", "energy_frame"):
        ds[name] = ds_budget[name]
    out = indexes.summary(ds)
    assert set(out.data_vars) == set(SUMMARY_UNITS)
    for name, units in SUMMARY_UNITS.items():
        assert out[name].ndim == 0, name
        assert out[name].attrs["units"] == units, name
        assert out[name].attrs["long_name"], name
    r_end = r0 + u
    area = polygon_area(corners, r_end)
    design = polygon_area(corners, diameter / 2)
    # area r^2 N/2 sin(2pi/N) crosses 0.5 x design between records; r = 0.5 + 3 t
    assert_close(out.max_projected_area, area)
    assert_close(out.opening_time, 1.0)
    assert_close(out.max_D_h, 2 * r_end)
    assert_close(out.max_deployment_radius, r_end)
    assert_close(out.max_internal_diameter, 2 * r_end * math.cos(math.pi / corners))
    assert_close(out.max_external_diameter, 2 * r_end)
    assert_close(out.design_area, design)
    assert_close(out.force_overall_max, tension.max())
    assert_close(out.force_overall_mean, tension.mean())
    assert_close(out.force_overall_variance, tension.var())
    assert_close(out.final_energy_attenuation, attenuation[-1])
    # effective: area(t) >= 0.5 design from the crossing (linear between records) to the end
    t = ds.time.values
    a = polygon_area(corners, r0 + u * t) - 0.5 * design
    k = np.flatnonzero(a >= 0)[0]
    crossing = t[k - 1] + (t[k] - t[k - 1]) * a[k - 1] / (a[k - 1] - a[k])
    assert_close(out.effective_time, 1.0 - crossing)
    assert_close(out.effective_distance, w * (1.0 - crossing))


# ----------------------------------------------------------------- accessor
ACCESSOR_FUNCTIONS = ["canister_axis", "bullet_nodes", "horizontal_distance", "vertical_descent",
                      "deployment_radius", "internal_diameter", "external_diameter", "projected_area",
                      "design_area", "opening", "effective_deployment", "internal_force", "energy_attenuation",
                      "summary"]


def test_accessor_gives_every_function():
    ds = expanding(6, "oblique", tension=np.random.default_rng(1).random((21, 5)))
    assert set(ACCESSOR_FUNCTIONS) <= set(dir(ds.pynet))
    for name in ACCESSOR_FUNCTIONS:
        direct, through = getattr(indexes, name)(ds), getattr(ds.pynet, name)()
        if isinstance(direct, xr.Dataset):
            xr.testing.assert_identical(direct, through)
        elif isinstance(direct, xr.DataArray):
            xr.testing.assert_identical(direct, through)
        else:
            np.testing.assert_array_equal(direct, through)
    xr.testing.assert_identical(ds.pynet.effective_deployment(0.8), indexes.effective_deployment(ds, 0.8))
    xr.testing.assert_identical(ds.pynet.summary(fraction=0.3), indexes.summary(ds, 0.3))
    with pytest.raises(AttributeError, match="no index"):
        ds.pynet.not_an_index()


# ------------------------------------------------------------- a real run
@pytest.fixture(scope="module")
def real_run():
    return pynet.Case.from_namelist(CASES / "quick_two_step.nml").run()


def test_real_run_indexes_carry_units_and_long_names(real_run):
    ds = real_run
    arrays = {name: getattr(ds.pynet, name)() for name in
              ("horizontal_distance", "vertical_descent", "deployment_radius", "internal_diameter",
               "external_diameter", "projected_area", "energy_attenuation")}
    for name in ("opening", "effective_deployment", "internal_force", "summary"):
        for key, value in getattr(ds.pynet, name)().data_vars.items():
            arrays[f"{name}.{key}"] = value
    for name, value in arrays.items():
        assert isinstance(value, xr.DataArray), name
        assert value.attrs.get("units"), name
        assert value.attrs.get("long_name"), name
        assert np.all(np.isfinite(value.values)), name


def test_real_run_energy_attenuation_in_unit_interval(real_run):
    value = real_run.pynet.energy_attenuation()
    assert float(value[0]) == 0.0
    assert np.all((value >= 0) & (value <= 1)), value.values
    assert float(value[-1]) > 0  # damping has worked by the end


def test_real_run_design_values(real_run):
    ds = real_run
    corners, diameter = int(ds.attrs["corners"]), float(ds.attrs["design_diameter"])
    assert indexes.design_area(ds) == pytest.approx(polygon_area(corners, diameter / 2), rel=1e-14)
    np.testing.assert_array_equal(indexes.bullet_nodes(ds), ds.attrs["corner_nodes"])


def _is_png(path):
    path = Path(path)
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG_SIGNATURE


@pytest.mark.slow
def test_plots_write_png_files(real_run, tmp_path):
    import matplotlib.pyplot as plt

    from pynet import plot

    runs = {"quick": real_run, "quick again": real_run}
    try:
        plot.index_curves(runs, path=tmp_path / "curves.png")
        plot.effective_bars(runs, path=tmp_path / "bars.png")
        plot.effective_bars(runs, fraction=0.8, path=tmp_path / "bars_08.png")
        plot.net_snapshots(real_run, path=tmp_path / "snapshots.png", title="quick two-step")
        plot.net_3d(real_run, path=tmp_path / "net3d.png")
        files = plot.paper_figures(runs, tmp_path / "figures")
    finally:
        plt.close("all")
    for name in ("curves.png", "bars.png", "bars_08.png", "snapshots.png", "net3d.png"):
        assert _is_png(tmp_path / name), name
    assert len(files) == 5
    for path in files:
        assert Path(path).parent == tmp_path / "figures" and _is_png(path), path


def test_plots_draw_ensemble_bands_behind_the_runs(real_run):
    """index_curves' bands: mean +- sd over the members, in the run's colour, behind its curve, only for the
    runs and keys that have one; the times of an ensemble's file (dates since the launch) as seconds.
    effective_bars: the members' mean +- sd as an error bar on the run's bar."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import to_rgb

    from pynet import plot

    series = indexes.time_series(real_run)
    # three members: the run's curves times 0.9, 1 and 1.4, so the band is (1.1 -+ sd) times the curve, sd the
    # factors' sample sd: neither their range nor a population sd
    factors = np.array([0.9, 1.0, 1.4])
    low, high = factors.mean() - factors.std(ddof=1), factors.mean() + factors.std(ddof=1)
    ensemble = xr.concat([series * factor for factor in factors], dim="member")
    launch = np.datetime64("2000-01-01T00:00:00", "ns")
    ensemble = ensemble.assign_coords(time=launch + (ensemble.time.values * 1e9).round().astype("timedelta64[ns]"))
    summary = real_run.pynet.summary()
    for name in ("effective_time", "effective_distance"):
        ensemble[name] = ("member", float(summary[name]) * factors)
    bands = {"banded": ensemble.drop_vars("projected_area")}
    runs = {"banded": real_run, "plain": real_run}
    try:
        fig = plot.index_curves(runs, ("deployment_radius", "projected_area"), columns=2, bands=bands,
                                band_label="three members")
        radius_ax, area_ax = fig.axes[:2]
        fills = [c for c in radius_ax.collections if isinstance(c, PolyCollection)]
        assert len(fills) == 1  # the banded run's, not the plain run's
        assert not [c for c in area_ax.collections if isinstance(c, PolyCollection)]  # the ensemble lacks the area
        banded_line = next(line for line in radius_ax.get_lines() if line.get_label() == "banded")
        np.testing.assert_allclose(fills[0].get_facecolor()[0][:3], to_rgb(banded_line.get_color()))
        assert fills[0].get_zorder() < banded_line.get_zorder()
        vertices = fills[0].get_paths()[0].vertices
        radius = series.deployment_radius.values
        t = series.time.values
        assert vertices[:, 0].min() == pytest.approx(t[0]) and vertices[:, 0].max() == pytest.approx(t[-1])
        # at every time of the run, the band's edges are (1.1 -+ sd) times the curve
        for time, r in zip(t, radius):
            at = vertices[np.abs(vertices[:, 0] - time) <= 1e-12 * max(1.0, abs(time)), 1]
            assert at.min() == pytest.approx(low * r, rel=1e-12, abs=1e-12)
            assert at.max() == pytest.approx(high * r, rel=1e-12, abs=1e-12)
        assert "bands: three members" in [text.get_text() for text in radius_ax.get_legend().get_texts()]
        # without bands, no fill and no band entry in the legend
        plain = plot.index_curves(runs, ("deployment_radius",), columns=1)
        assert not [c for c in plain.axes[0].collections if isinstance(c, PolyCollection)]
        assert [text.get_text() for text in plain.axes[0].get_legend().get_texts()] == ["banded", "plain"]

        bars = plot.effective_bars(runs, bands=bands, band_label="three members")
        for ax, name in zip(bars.axes, ("effective_time", "effective_distance")):
            (errorbar,) = ax.containers[1:]  # after the bars
            x, y = errorbar.lines[0].get_data()
            assert list(x) == [0] and y[0] == pytest.approx(float(summary[name]) * factors.mean())
            segment = errorbar.lines[2][0].get_segments()[0]
            assert segment[:, 1] == pytest.approx(float(summary[name]) * np.array([low, high]))
        # another fraction than the ensembles' summaries: no error bars
        other = plot.effective_bars(runs, fraction=0.8, bands=bands)
        assert all(len(ax.containers) == 1 for ax in other.axes)
        # bad bands name the parameter: a label that is no run's, an entry without members
        with pytest.raises(ValueError, match=r"bands: labels \['typo'\]"):
            plot.index_curves(runs, ("deployment_radius",), bands={"typo": ensemble})
        with pytest.raises(ValueError, match=r"bands\['banded'\].*'member'"):
            plot.effective_bars(runs, bands={"banded": series})
    finally:
        plt.close("all")
