"""Rhombic polygon nets (paper §2, Fig 13): triangle, square, hexagon, octagon.

The outline is a regular polygon with N corners on a circle of diameter
``diameter`` (the design diameter D_d: corner to opposite corner; for the
triangle, which has no opposite corner, the circumscribed diameter). The net
lies in the plane z = 0, centred on the origin, corner 0 on the +x axis.
Corners and the centre are nodes; every element joins neighbours.

Constructions (docs/nets.md):
- N = 4: the square is one large rhombus, gridded into square cells with an
  even count per edge, so the centre is a node: one rest length.
- N = 6: three large 120° rhombi meeting at the centre, whose sides are the
  outline's edges, each gridded into small rhombi: one rest length.
- other N (3, 8, ...): N sectors from the centre, each the half of the rhombus
  spanned by two adjacent corner radii that lies inside the outline; cells are
  rhombi of side R/M, and the outline is closed by border elements along the
  edges (length 2 R sin(pi/N) / M). Two rest lengths.
"""

from __future__ import annotations

import math

import numpy as np

from . import _validate
from .exceptions import InputError
from .mesh import KEVLAR_49, Material, Mesh

__all__ = ["rhombic_net", "square_net", "polygon_corners", "rest_length_spread", "node_count", "MAX_NODES"]

#: most nodes of a net (about 10^7 elements): beyond that a net does not fit in memory here
MAX_NODES = 4_000_000


def cells_per_side(corners: int, diameter: float, grid: float) -> int:
    """Cells along each side of the construction's rhombi (the square's edge; the corner radius otherwise)."""
    radius = diameter / 2.0
    if corners == 4:
        return max(2, 2 * round(radius * math.sqrt(2.0) / (2 * grid)))
    return max(1, round(radius / grid))


def node_count(corners: int, cells: int) -> int:
    """Nodes of the net in closed form, known before anything is built: the
    square's (M + 1)^2; three rhombi sharing their sides, 3 M^2 + 3 M + 1; N
    half rhombi sharing their radii, N M (M + 1) / 2 + 1."""
    if corners == 4:
        return (cells + 1) ** 2
    if corners == 6:
        return 3 * cells * cells + 3 * cells + 1
    return corners * cells * (cells + 1) // 2 + 1


def minimum_grid(corners: int, diameter: float) -> float:
    """About the finest grid [m] whose net stays within MAX_NODES."""
    cells = 1
    while node_count(corners, 2 * cells) <= MAX_NODES:
        cells *= 2
    while node_count(corners, cells + 1) <= MAX_NODES:
        cells += 1
    span = diameter / 2.0 * (math.sqrt(2.0) if corners == 4 else 1.0)
    return span / cells


def polygon_corners(corners: int, diameter: float) -> np.ndarray:
    """Corner positions (N, 3) of the regular polygon, corner 0 on +x, counter-clockwise."""
    angle = 2.0 * math.pi * np.arange(corners) / corners
    radius = diameter / 2.0
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(corners)], axis=1)


def _patch(origin, u, w, cells, half):
    """Nodes and elements of one parallelogram origin + i u/M + j w/M gridded with
    M cells a side; with ``half`` only i + j <= M, closed by the border i + j = M."""
    i, j = np.meshgrid(np.arange(cells + 1), np.arange(cells + 1), indexing="ij")
    keep = (i + j <= cells) if half else np.ones_like(i, dtype=bool)
    number = -np.ones_like(i)
    number[keep] = np.arange(keep.sum())
    points = origin + (i[keep, None] * u + j[keep, None] * w) / cells
    pairs = []
    a, b = number[:-1, :], number[1:, :]
    pairs.append(np.stack([a[(a >= 0) & (b >= 0)], b[(a >= 0) & (b >= 0)]], axis=1))
    a, b = number[:, :-1], number[:, 1:]
    pairs.append(np.stack([a[(a >= 0) & (b >= 0)], b[(a >= 0) & (b >= 0)]], axis=1))
    if half:
        # border along the outline edge: (i, j) - (i + 1, j - 1) with i + j = M
        border_i = np.arange(cells)
        pairs.append(np.stack([number[border_i, cells - border_i], number[border_i + 1, cells - border_i - 1]],
                              axis=1))
    return points, np.concatenate(pairs)


def _merge(patches, scale):
    """Union of patches: coincident nodes (shared patch edges) become one."""
    points = np.concatenate([p for p, _ in patches])
    offsets = np.cumsum([0] + [len(p) for p, _ in patches])
    keys = np.round(points / (scale * 1e-9)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    # keep a stable, readable node order: by first appearance
    order = np.argsort(first, kind="stable")
    renumber = np.empty_like(order)
    renumber[order] = np.arange(len(order))
    nodes = points[np.sort(first)]
    elements = np.concatenate([renumber[inverse[e + o]] for (_, e), o in zip(patches, offsets[:-1])])
    elements = np.sort(elements, axis=1)
    elements = np.unique(elements, axis=0)
    return nodes, elements


def rhombic_net(corners: int = 4, diameter: float = 56.0, grid: float = 0.4, *, mass: float | None = None,
                tether_diameter: float | None = None, material: Material = KEVLAR_49) -> Mesh:
    """A rhombic net with a regular polygon outline (see the module doc).

    Parameters: ``corners`` N >= 3 (the paper's traction modes 3, 4, 6, 8),
    ``diameter`` D_d [m], ``grid`` the target cell side h [m] (the cell count
    per side is rounded, so the actual side is in ``attributes['grid']``), and
    exactly one of ``mass`` [kg] (the tether diameter follows from the total
    tether length and the material density) or ``tether_diameter`` [m] (the
    mass follows). The mesh's ``attributes`` hold the corner node indices
    (in corner order), the centre node, the construction and the rest-length
    spread.
    """
    if isinstance(corners, bool) or not (isinstance(corners, (int, np.integer)) and 3 <= corners <= 64):
        raise InputError(f"rhombic_net: corners must be an integer in [3, 64], got {corners!r}")
    diameter = _validate.real("rhombic_net", "diameter", diameter, 0.0, open_low=True, unit="m")
    grid = _validate.real("rhombic_net", "grid", grid, 0.0, diameter / 2, open_low=True, unit="m")
    if (mass is None) == (tether_diameter is None):
        raise InputError("rhombic_net: give exactly one of mass [kg] or tether_diameter [m]")
    if mass is not None:
        mass = _validate.real("rhombic_net", "mass", mass, 0.0, open_low=True, unit="kg")
    if tether_diameter is not None:
        tether_diameter = _validate.real("rhombic_net", "tether_diameter", tether_diameter, 0.0, open_low=True,
                                         unit="m")
    if not isinstance(material, Material):
        raise InputError(f"rhombic_net: material must be a pynet.Material, got {type(material).__name__}")
    _validate.real("rhombic_net", "material density", material.density, 0.0, open_low=True, unit="kg/m^3")
    cells = cells_per_side(corners, diameter, grid)
    nodes_needed = node_count(corners, cells)
    if nodes_needed > MAX_NODES:
        raise InputError(f"rhombic_net: grid {grid!r} m on a {diameter!r} m net of {corners} corners makes "
                         f"{nodes_needed:.3g} nodes, more than the limit of {MAX_NODES:.0e} (memory): raise grid "
                         f"to at least about {minimum_grid(corners, diameter):.3g} m")

    radius = diameter / 2.0
    corner_points = polygon_corners(corners, diameter)
    centre = np.zeros(3)
    if corners == 4:
        edge = radius * math.sqrt(2.0)
        origin = corner_points[3]
        patches = [_patch(origin, corner_points[0] - origin, corner_points[2] - origin, cells, half=False)]
        construction = "one rhombus (the square), even cell count per edge"
        side = edge / cells
    elif corners == 6:
        patches = [_patch(centre, corner_points[2 * k], corner_points[(2 * k + 2) % 6], cells, half=False)
                   for k in range(3)]
        construction = "three 120-degree rhombi meeting at the centre"
        side = radius / cells
    else:
        patches = [_patch(centre, corner_points[k], corner_points[(k + 1) % corners], cells, half=True)
                   for k in range(corners)]
        construction = "sectors from the centre: half rhombi closed by border elements along the outline"
        side = radius / cells
    nodes, elements = _merge(patches, radius)
    rest = np.linalg.norm(nodes[elements[:, 1]] - nodes[elements[:, 0]], axis=1)

    total_length = float(rest.sum())
    if mass is not None:
        tether_diameter = math.sqrt(4.0 * mass / (math.pi * material.density * total_length))
    distance_to_corner = np.linalg.norm(nodes[:, None, :] - corner_points[None, :, :], axis=2)
    corner_nodes = [int(k) for k in distance_to_corner.argmin(axis=0)]
    centre_node = int(np.linalg.norm(nodes, axis=1).argmin())
    spread = rest_length_spread(rest)
    attributes = {"outline": {3: "triangle", 4: "square", 6: "hexagon", 8: "octagon"}.get(corners, f"{corners}-gon"),
                  "corners": int(corners), "design_diameter": float(diameter), "grid": float(side),
                  "cells_per_side": int(cells), "construction": construction,
                  "corner_nodes": corner_nodes, "centre_node": centre_node,
                  "rest_length_min": spread["min"], "rest_length_max": spread["max"],
                  "rest_length_distinct": spread["distinct"],
                  "tether_diameter": float(tether_diameter),
                  "net_mass": float(material.density * math.pi / 4 * tether_diameter**2 * total_length)}
    # the mesh carries the material its tethers were sized for: a Case of it runs that material
    return Mesh(position=nodes, element_nodes=elements, rest_length=rest,
                diameter=np.full(len(elements), tether_diameter), material=material, attributes=attributes)


def rest_length_spread(rest_length: np.ndarray) -> dict:
    """Minimum, maximum and the number of distinct rest lengths (to 1e-9 relative)."""
    rest_length = np.asarray(rest_length, dtype=float)
    scale = rest_length.max()
    distinct = len(np.unique(np.round(rest_length / (scale * 1e-9))))
    return {"min": float(rest_length.min()), "max": float(rest_length.max()), "distinct": int(distinct)}


def square_net(diameter: float, grid: float, *, mass: float | None = None,
               tether_diameter: float | None = None, material: Material = KEVLAR_49,
               corner_mass: float = 0.0, centre_mass: float = 0.0, z: float = 0.0) -> Mesh:
    """The square rhombic net (``rhombic_net(4, ...)``) with point masses:
    ``corner_mass`` [kg] on each of the 4 corners, ``centre_mass`` [kg] on the
    centre, the net in the plane at height ``z`` [m]. For tests and cases that
    place their own bullets; launches use :func:`rhombic_net` and a launch."""
    net = rhombic_net(4, diameter, grid, mass=mass, tether_diameter=tether_diameter, material=material)
    if not (corner_mass >= 0 and centre_mass >= 0 and math.isfinite(corner_mass + centre_mass + z)):
        raise InputError("square_net: corner_mass and centre_mass must be >= 0 [kg] and z finite [m]")
    net.point_mass[net.attributes["corner_nodes"]] += corner_mass
    net.point_mass[net.attributes["centre_node"]] += centre_mass
    net.position[:, 2] += z
    return net
