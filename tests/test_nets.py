"""Rhombic polygon nets (pynet.rhombic_net; paper §2, Fig 13; SPEC §3).

Every expected value is derived here from the construction as documented
(pynet/nets.py module doc, docs/nets.md), not read back from the builder:

- N = 4 (square): one large rhombus, M x M cells, M even;
  nodes (M+1)^2, elements 2 M (M+1), one rest length edge/M.
- N = 6 (hexagon): three M x M rhombi meeting at the centre, pairwise sharing
  a radius (M+1 nodes, M elements), all three sharing the centre;
  nodes 3 (M+1)^2 - 3 (M+1) + 1 = 3M^2 + 3M + 1,
  elements 3 * 2M(M+1) - 3M = 6M^2 + 3M, one rest length R/M.
- other N (3, 8): N half-rhombi i + j <= M of (M+1)(M+2)/2 nodes and
  M(M+1) + M elements each (M(M+1)/2 along each grid direction plus M
  border elements); neighbouring sectors share a radius (M+1 nodes, M
  elements), all share the centre;
  nodes N (M+1)(M+2)/2 - N (M+1) + 1 = N M (M+1)/2 + 1,
  elements N (M^2 + 2M) - N M = N M (M+1),
  two rest lengths: R/M (N M^2 elements) and the border 2 R sin(pi/N)/M
  (N M elements).
Euler's formula V - E + F = 1 holds for each (F = M^2, 3M^2, and N (M(M-1)/2
rhombi + M border triangles)), which test_counts_satisfy_euler checks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pynet

EPS = np.finfo(float).eps
KEVLAR = pynet.KEVLAR_49
SMALL = [(3, 6.0, 0.5), (4, 6.0, 0.5), (6, 6.0, 0.5), (8, 6.0, 0.5),
         (3, 8.0, 1.0), (4, 8.0, 1.0), (6, 8.0, 1.0), (8, 8.0, 1.0),
         (3, 4.0, 0.7), (4, 4.0, 0.7), (6, 5.0, 0.9), (8, 7.0, 0.6)]


# ------------------------------------------------------------------ formulas

def cells_per_side(corners, diameter, grid):
    """The documented rounding: the square's edge D/sqrt2 into the even count
    nearest edge/grid (>= 2, so the centre is a node); the others' radius D/2
    into the count nearest R/grid (>= 1)."""
    if corners == 4:
        return max(2, 2 * round(diameter / math.sqrt(2.0) / (2 * grid)))
    return max(1, round(diameter / 2 / grid))


def expected_counts(corners, cells):
    """(nodes, elements) of the construction, from the formulas in the module doc."""
    m = cells
    if corners == 4:
        return (m + 1) ** 2, 2 * m * (m + 1)
    if corners == 6:
        return 3 * m * m + 3 * m + 1, 6 * m * m + 3 * m
    return corners * m * (m + 1) // 2 + 1, corners * m * (m + 1)


def expected_faces(corners, cells):
    m = cells
    return {4: m * m, 6: 3 * m * m}.get(corners, corners * (m * (m - 1) // 2 + m))


def expected_lengths(corners, diameter, cells):
    """{rest length: element count} of the construction."""
    radius = diameter / 2
    nodes, elements = expected_counts(corners, cells)
    if corners == 4:
        return {radius * math.sqrt(2.0) / cells: elements}
    if corners == 6:
        return {radius / cells: elements}
    return {radius / cells: corners * cells * cells,
            2 * radius * math.sin(math.pi / corners) / cells: corners * cells}


def exact_corners(corners, diameter):
    angle = 2 * math.pi * np.arange(corners) / corners
    return np.stack([diameter / 2 * np.cos(angle), diameter / 2 * np.sin(angle), np.zeros(corners)], axis=1)


def element_lengths(net):
    i, j = net.element_nodes.T
    return np.linalg.norm(net.position[j] - net.position[i], axis=1)


def classify_lengths(net, corners, diameter):
    """Count of elements at each expected length (rel 1e-12); asserts every element has one."""
    cells = net.attributes["cells_per_side"]
    lengths = element_lengths(net)
    found = {}
    matched = np.zeros(len(lengths), bool)
    for value in expected_lengths(corners, diameter, cells):
        hit = np.abs(lengths - value) <= 1e-12 * value
        found[value] = int(hit.sum())
        matched |= hit
    assert matched.all(), f"elements of unexpected length: {np.unique(lengths[~matched])}"
    return found


# ------------------------------------------------- segment-intersection test

def _orient(a, b, c):
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def crossing_pairs(points, elements, tol):
    """Pairs of elements that cross or touch (a node on another element's
    interior, collinear overlap); pairs sharing an end node are skipped.
    O(m^2), vectorised per row block. ``tol`` is the orientation (area) below
    which three points count as collinear."""
    p, q = points[elements[:, 0], :2], points[elements[:, 1], :2]
    m = len(elements)
    bad = []
    for start in range(0, m, 256):
        rows = np.arange(start, min(start + 256, m))
        a, b = p[rows, None, :], q[rows, None, :]
        c, d = p[None, :, :], q[None, :, :]
        o1, o2 = _orient(c, d, a), _orient(c, d, b)
        o3, o4 = _orient(a, b, c), _orient(a, b, d)

        def between(x, y, z):  # z (collinear with x y) strictly inside segment x y's box, with margin
            lo, hi = np.minimum(x, y), np.maximum(x, y)
            return np.all((z >= lo - 1e-12) & (z <= hi + 1e-12), axis=-1)

        proper = (((o1 > tol) & (o2 < -tol)) | ((o1 < -tol) & (o2 > tol))) & \
                 (((o3 > tol) & (o4 < -tol)) | ((o3 < -tol) & (o4 > tol)))
        touch = ((np.abs(o1) <= tol) & between(c, d, np.broadcast_to(a, o1.shape + (2,)))) | \
                ((np.abs(o2) <= tol) & between(c, d, np.broadcast_to(b, o1.shape + (2,)))) | \
                ((np.abs(o3) <= tol) & between(a, b, np.broadcast_to(c, o1.shape + (2,)))) | \
                ((np.abs(o4) <= tol) & between(a, b, np.broadcast_to(d, o1.shape + (2,))))
        e_rows, e_all = elements[rows][:, None, :], elements[None, :, :]
        shared = (e_rows[..., 0] == e_all[..., 0]) | (e_rows[..., 0] == e_all[..., 1]) | \
                 (e_rows[..., 1] == e_all[..., 0]) | (e_rows[..., 1] == e_all[..., 1])
        upper = rows[:, None] < np.arange(m)[None, :]
        hit = (proper | touch) & ~shared & upper
        for r, s in zip(*np.nonzero(hit)):
            bad.append((int(rows[r]), int(s)))
    return bad


# ---------------------------------------------------------------- the tests

@pytest.mark.parametrize("corners, diameter, grid", SMALL)
def test_node_and_element_counts_match_the_closed_forms(corners, diameter, grid):
    net = pynet.rhombic_net(corners, diameter, grid, mass=0.01)
    cells = cells_per_side(corners, diameter, grid)
    assert net.attributes["cells_per_side"] == cells
    assert (net.n_node, net.n_element) == expected_counts(corners, cells)
    side = diameter / 2 * (math.sqrt(2.0) if corners == 4 else 1.0) / cells
    assert net.attributes["grid"] == pytest.approx(side, rel=1e-14)
    assert net.attributes["corners"] == corners
    assert net.attributes["outline"] == {3: "triangle", 4: "square", 6: "hexagon", 8: "octagon"}[corners]


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
@pytest.mark.parametrize("cells", [1, 2, 3, 4, 5, 6, 8, 11, 16, 25])
def test_counts_follow_the_formulas_over_a_sweep_of_cell_counts(corners, cells):
    if corners == 4:
        cells = 2 * cells  # the square's count is even
    diameter = 10.0
    edge = diameter / 2 * (math.sqrt(2.0) if corners == 4 else 1.0)
    net = pynet.rhombic_net(corners, diameter, edge / cells, tether_diameter=1e-3)
    assert net.attributes["cells_per_side"] == cells
    assert (net.n_node, net.n_element) == expected_counts(corners, cells)
    assert classify_lengths(net, corners, diameter) == pytest.approx(expected_lengths(corners, diameter, cells))


def plane_faces(position, element_nodes):
    """The faces of the net's drawing in the xy plane, each as its list of
    nodes, traced from the drawing itself: around every node its elements in
    angular order, and a face followed by turning, at each node reached, to
    the element next clockwise from the one it arrived by. The outer face is
    among them."""
    xy = position[:, :2]
    around = [[] for _ in range(len(xy))]
    for a, b in element_nodes:
        around[a].append(int(b))
        around[b].append(int(a))
    slot = {}
    for v, others in enumerate(around):
        others.sort(key=lambda w: math.atan2(xy[w, 1] - xy[v, 1], xy[w, 0] - xy[v, 0]))
        for k, w in enumerate(others):
            slot[v, w] = k
    faces, seen = [], set()
    for a, b in element_nodes:
        for start in ((int(a), int(b)), (int(b), int(a))):
            face, (u, v) = [], start
            while (u, v) not in seen:
                seen.add((u, v))
                face.append(u)
                others = around[v]
                u, v = v, others[(slot[v, u] - 1) % len(others)]
            if face:
                faces.append(face)
    return faces


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
@pytest.mark.parametrize("cells", [1, 2, 4, 10])
def test_nets_are_plane_meshes_satisfying_euler(corners, cells):
    """The net pynet builds, drawn flat, is one connected plane mesh of
    triangles and quadrilaterals: the faces traced from its drawing satisfy
    Euler's formula V - E + F = 1 (bounded faces) with pynet's node and
    element counts, and there are as many as the construction's formula
    says. Crossing elements or a piece apart would break the count."""
    if corners == 4:
        cells = 2 * cells  # the square's count is even
    edge = 10.0 / 2 * (math.sqrt(2.0) if corners == 4 else 1.0)
    net = pynet.rhombic_net(corners, 10.0, edge / cells, tether_diameter=1e-3)
    assert np.all(net.position[:, 2] == net.position[0, 2])  # the design net is flat
    faces = plane_faces(net.position, net.element_nodes)
    xy = net.position[:, :2]
    area = [0.5 * sum(xy[f[k - 1], 0] * xy[f[k], 1] - xy[f[k], 0] * xy[f[k - 1], 1] for k in range(len(f)))
            for f in faces]
    outer = int(np.argmax(np.abs(area)))
    bounded = [f for k, f in enumerate(faces) if k != outer]
    assert net.n_node - net.n_element + len(bounded) == 1
    assert len(bounded) == expected_faces(corners, net.attributes["cells_per_side"])
    assert {len(f) for f in bounded} <= {3, 4}
    # the bounded faces tile the outline: together as large as the outer face
    assert sum(abs(area[k]) for k in range(len(faces)) if k != outer) == pytest.approx(abs(area[outer]), rel=1e-12)


@pytest.mark.parametrize("corners, diameter, grid", SMALL[:4] + SMALL[8:])
@pytest.mark.parametrize("mass", [2.0, 0.013])
def test_total_tether_mass_equals_the_given_mass(corners, diameter, grid, mass):
    net = pynet.rhombic_net(corners, diameter, grid, mass=mass)
    assert abs(net.tether_mass() - mass) <= 1e-12 * mass
    assert abs(net.attributes["net_mass"] - mass) <= 1e-12 * mass
    d = net.attributes["tether_diameter"]
    np.testing.assert_array_equal(net.diameter, d)
    assert KEVLAR.density * math.pi * d * d / 4 * element_lengths(net).sum() == pytest.approx(mass, rel=1e-12)


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_mass_follows_a_given_tether_diameter_and_material(corners):
    d = 0.47e-3
    for material in (KEVLAR, pynet.Material(density=970.0)):
        net = pynet.rhombic_net(corners, 6.0, 0.5, tether_diameter=d, material=material)
        np.testing.assert_array_equal(net.diameter, d)
        expected = material.density * math.pi * d * d / 4 * net.rest_length.sum()
        assert net.attributes["net_mass"] == pytest.approx(expected, rel=1e-12)
        assert net.tether_mass(material) == pytest.approx(expected, rel=1e-12)
        assert net.attributes["tether_diameter"] == d
    # and mass -> diameter -> mass round-trips
    back = pynet.rhombic_net(corners, 6.0, 0.5, mass=net.attributes["net_mass"], material=material)
    assert back.attributes["tether_diameter"] == pytest.approx(d, rel=1e-12)


@pytest.mark.parametrize("corners, diameter, grid", SMALL)
def test_corners_and_centre_are_exact_nodes(corners, diameter, grid):
    net = pynet.rhombic_net(corners, diameter, grid, mass=0.01)
    radius = diameter / 2
    index = net.attributes["corner_nodes"]
    assert len(index) == corners and len(set(index)) == corners
    # corner k at radius D/2, angle 2 pi k / N, corner 0 on +x, in the plane
    # z = 0; built as origin + (M u)/M, so "exact" means to rounding: measured
    # at most 3.2 ulp of R (centre 1.3 ulp) over 400 random nets; 16 ulp allowed
    np.testing.assert_allclose(net.position[index], exact_corners(corners, diameter), rtol=0, atol=16 * EPS * radius)
    np.testing.assert_array_equal(net.position[:, 2], 0.0)
    # the corners are the outline's vertices: no node farther from the centre
    assert np.linalg.norm(net.position, axis=1).max() <= radius * (1 + 16 * EPS)
    centre = net.attributes["centre_node"]
    np.testing.assert_allclose(net.position[centre], 0.0, rtol=0, atol=16 * EPS * radius)
    # and only one node there (the cap attaches to a single node)
    assert np.sum(np.linalg.norm(net.position, axis=1) < 1e-6 * radius) == 1


@pytest.mark.parametrize("corners, diameter, grid", SMALL)
def test_every_element_joins_neighbours(corners, diameter, grid):
    net = pynet.rhombic_net(corners, diameter, grid, mass=0.01)
    cells = net.attributes["cells_per_side"]
    # rest length = node distance in the flat design shape
    np.testing.assert_allclose(net.rest_length, element_lengths(net), rtol=1e-15, atol=0)
    # every element is a grid side (or, sectors, a border element), as many of each as derived
    assert classify_lengths(net, corners, diameter) == pytest.approx(expected_lengths(corners, diameter, cells))
    # a rhombic mesh: every node but the centre has at most 4 neighbours;
    # the centre has 4 (square), 3 (hexagon: three rhombi) or N (sectors)
    degree = np.bincount(net.element_nodes.ravel(), minlength=net.n_node)
    centre = net.attributes["centre_node"]
    assert degree[centre] == {4: 4, 6: 3}.get(corners, corners)
    assert np.delete(degree, centre).max() == 4 and degree.min() >= 2
    # border elements (sectors) lie on the outline: both ends on the same edge
    if corners not in (4, 6):
        border = np.abs(element_lengths(net) - 2 * diameter / 2 * math.sin(math.pi / corners) / cells) \
            < 1e-9 * diameter
        ends = net.position[net.element_nodes[border]]
        apothem = diameter / 2 * math.cos(math.pi / corners)
        middle = ends.mean(axis=1)
        angle = np.arctan2(middle[:, 1], middle[:, 0]) % (2 * math.pi)
        normal_angle = (np.floor(angle / (2 * math.pi / corners)) + 0.5) * 2 * math.pi / corners
        normal = np.stack([np.cos(normal_angle), np.sin(normal_angle)], axis=1)
        np.testing.assert_allclose(np.einsum("eki,ei->ek", ends[..., :2], normal), apothem, atol=1e-12 * diameter)


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_rest_length_spread_and_its_attributes(corners):
    net = pynet.rhombic_net(corners, 8.0, 0.7, mass=0.05)
    rest = net.rest_length
    # distinct to 1e-9 relative (the builder's rest lengths differ in their last bits)
    distinct = np.unique(np.round(rest / rest.max() * 1e9))
    assert len(distinct) == {4: 1, 6: 1}.get(corners, 2)
    attrs = net.attributes
    assert attrs["rest_length_distinct"] == len(distinct)
    assert attrs["rest_length_min"] == rest.min() and attrs["rest_length_max"] == rest.max()
    cells = attrs["cells_per_side"]
    lengths = sorted(expected_lengths(corners, 8.0, cells))
    assert attrs["rest_length_min"] == pytest.approx(lengths[0], rel=1e-12)
    assert attrs["rest_length_max"] == pytest.approx(lengths[-1], rel=1e-12)
    # the ratio border/side, 2 sin(pi/N): sqrt(3) for the triangle, 0.765 for the octagon
    if corners in (3, 8):
        assert attrs["rest_length_max"] / attrs["rest_length_min"] == pytest.approx(
            max(2 * math.sin(math.pi / corners), 1 / (2 * math.sin(math.pi / corners))), rel=1e-12)


def test_the_crossing_detector_detects_crossings():
    """The detector can fail: both diagonals of a cell (a proper crossing) and
    an element spanning two grid sides (through a node) are found; the bare mesh is clean."""
    net = pynet.rhombic_net(4, 4.0, 0.7, mass=0.01)
    pos, cells = net.position, net.attributes["cells_per_side"]
    tol = 1e-9 * net.attributes["grid"] ** 2
    assert crossing_pairs(pos, net.element_nodes, tol) == []
    c3, c0, c2 = (pos[net.attributes["corner_nodes"][k]] for k in (3, 0, 2))
    u, w = (c0 - c3) / cells, (c2 - c3) / cells  # the two grid directions

    def node_at(point):
        k = int(np.argmin(np.linalg.norm(pos - point, axis=1)))
        assert np.linalg.norm(pos[k] - point) < 1e-9
        return k

    c = pos[net.attributes["centre_node"]]
    diagonals = [[node_at(c), node_at(c + u + w)], [node_at(c + u), node_at(c + w)]]
    found = crossing_pairs(pos, np.concatenate([net.element_nodes, diagonals]), tol)
    assert (net.n_element, net.n_element + 1) in found and len(found) == 1
    spanning = [[node_at(c - u), node_at(c + u)]]
    found = crossing_pairs(pos, np.concatenate([net.element_nodes, spanning]), tol)
    # it passes through the centre node, touching the centre's two elements along w
    # (the two it lies along share an end node with it and are not counted)
    assert len(found) == 2 and all(b == net.n_element for _, b in found)


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_no_element_crosses_another(corners):
    net = pynet.rhombic_net(corners, 8.0, 0.7, mass=0.05)
    assert net.n_element < 2000
    tol = 1e-9 * net.attributes["grid"] ** 2
    assert crossing_pairs(net.position, net.element_nodes, tol) == []


@pytest.mark.parametrize("corners, diameter, grid", [(3, 6.0, 0.5), (4, 6.0, 0.5), (6, 6.0, 0.5), (8, 6.0, 0.5),
                                                    (3, 56.0, 0.4), (4, 56.0, 0.4), (6, 56.0, 0.4), (8, 56.0, 0.4)])
def test_planar_rest_shape_carries_zero_tension(corners, diameter, grid, tmp_path):
    """At the design shape every element is exactly at its rest length, so no
    force acts; stretched by 1e-6 every element carries E A 1e-6 and the
    boundary nodes accelerate (interior nodes balance), as a numpy sum of the
    element forces says."""
    net = pynet.rhombic_net(corners, diameter, grid, mass=0.01 * (diameter / 6.0) ** 2)
    n = net.n_node
    zero_v = np.zeros(3 * n)
    with pynet.Case(net, scene="vacuum").session(tmp_path) as session:
        # y = [positions, velocities, energy quadratures (zero)]; the quadrature count is the core's
        quadratures = np.zeros(session.state_size() - 6 * n)
        stretched = net.position * (1 + 1e-6)
        accel = session.rhs(0.0, np.concatenate([stretched.ravel(), zero_v, quadratures]))[3 * n:6 * n].reshape(n, 3)
        rest = session.rhs(0.0, np.concatenate([net.position.ravel(), zero_v, quadratures]))[3 * n:6 * n]
    # stretched: T = E A (l - l0)/l0 along each element, half-element masses
    i, j = net.element_nodes.T
    area = math.pi * net.diameter**2 / 4
    delta = stretched[j] - stretched[i]
    length = np.linalg.norm(delta, axis=1)
    tension = KEVLAR.modulus * area * (length - net.rest_length) / net.rest_length
    force = np.zeros((n, 3))
    np.add.at(force, i, (tension / length)[:, None] * delta)
    np.add.at(force, j, -(tension / length)[:, None] * delta)
    mass = np.zeros(n)
    element_mass = KEVLAR.density * area * net.rest_length
    np.add.at(mass, i, element_mass / 2)
    np.add.at(mass, j, element_mass / 2)
    expected = force / mass[:, None]
    scale = np.abs(expected).max()
    assert scale > 100.0  # ~ E eps / (rho h) ~ 3e2 m/s^2 at the boundary
    # (l - l0) carries ~eps l0 rounding against 1e-6 l0: 1e-8 relative at worst
    np.testing.assert_allclose(accel, expected, rtol=0, atol=1e-8 * scale)
    corner_nodes = net.attributes["corner_nodes"]
    assert np.all(np.linalg.norm(accel[corner_nodes], axis=1) > 0.1 * scale)
    # the design shape itself: exactly zero. The builder's rest length is numpy's
    # |r_j - r_i|; a non-zero value here means the core computes some lengths
    # above it (one ulp: strain 2e-16, a ~5e-8 m/s^2 pull), e.g. because the
    # compiler contracts dx*dx + dy*dy into a fused multiply-add
    bad = np.flatnonzero(rest != 0)
    assert bad.size == 0, (f"{bad.size // 1} non-zero acceleration components at the rest shape, "
                           f"max |a| = {np.abs(rest).max():.3g} m/s^2 (stretched scale {scale:.3g})")


@pytest.mark.parametrize("kwargs, name", [
    (dict(corners=2, diameter=6.0, grid=0.5, mass=1.0), "corners"),
    (dict(corners=1, diameter=6.0, grid=0.5, mass=1.0), "corners"),
    (dict(corners=4.0, diameter=6.0, grid=0.5, mass=1.0), "corners"),
    (dict(corners=4, diameter=6.0, grid=-0.5, mass=1.0), "grid"),
    (dict(corners=4, diameter=6.0, grid=0.0, mass=1.0), "grid"),
    (dict(corners=4, diameter=6.0, grid=math.nan, mass=1.0), "grid"),
    (dict(corners=4, diameter=-6.0, grid=0.5, mass=1.0), "diameter"),
    (dict(corners=4, diameter=6.0, grid=0.5, mass=-1.0), "mass"),
    (dict(corners=4, diameter=6.0, grid=0.5, tether_diameter=0.0), "tether_diameter"),
    (dict(corners=4, diameter=6.0, grid=0.5, mass=1.0, tether_diameter=1e-3), "mass"),
    (dict(corners=4, diameter=6.0, grid=0.5, mass=1.0, tether_diameter=1e-3), "tether_diameter"),
    (dict(corners=4, diameter=6.0, grid=0.5), "mass"),
    (dict(corners=4, diameter=6.0, grid=0.5), "tether_diameter"),
])
def test_input_errors_name_the_parameter(kwargs, name):
    with pytest.raises(pynet.InputError) as info:
        pynet.rhombic_net(**kwargs)
    assert name in str(info.value)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corners=st.sampled_from([3, 4, 6, 8]), diameter=st.floats(1.0, 60.0),
       fraction=st.floats(1 / 40, 1 / 4), mass=st.floats(1e-3, 10.0))
def test_property_random_nets_are_valid(corners, diameter, fraction, mass):
    grid = diameter * fraction
    net = pynet.rhombic_net(corners, diameter, grid, mass=mass)
    net.validate()
    pynet.Mesh(position=net.position, element_nodes=net.element_nodes, rest_length=net.rest_length,
               diameter=net.diameter)  # a fresh mesh from the arrays validates too
    cells = cells_per_side(corners, diameter, grid)
    assert net.attributes["cells_per_side"] == cells
    assert (net.n_node, net.n_element) == expected_counts(corners, cells)
    assert abs(net.tether_mass() - mass) <= 1e-12 * mass
    np.testing.assert_allclose(net.position[net.attributes["corner_nodes"]], exact_corners(corners, diameter),
                               rtol=0, atol=16 * EPS * diameter / 2)
    # no duplicate nodes: the closest pair is a short cell diagonal (0.765 h for the
    # octagon's 45-degree rhombi) or a side
    from scipy.spatial import cKDTree

    side = net.attributes["grid"]
    distance, _ = cKDTree(net.position).query(net.position, k=2)
    assert distance[:, 1].min() > 0.3 * max(grid, side)
    # no duplicate elements, in either orientation
    pairs = np.sort(net.element_nodes, axis=1)
    assert len(np.unique(pairs, axis=0)) == net.n_element
    classify_lengths(net, corners, diameter)
