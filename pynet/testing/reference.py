"""Pure-numpy reference implementation of the net model's right-hand side.

This module restates section 2 of ``SPEC.md`` (the paper's section 3) in
vectorised numpy, independently of the Fortran kernel. It serves two purposes:

1. tests cross-check the compiled right-hand side against it on random states;
2. the benchmark uses it as the "plain numpy version" for a speed ratio.

It is written from the equations, not from the Fortran, so that agreement
between the two means something. In particular the aerodynamic force is
built here the *explicit* way (attack angle, ``CD`` and ``CL``, drag along
the relative wind, lift perpendicular to it), while the Fortran uses the
algebraically equivalent cross-flow form; :func:`aero_force_crossflow` gives
that form too, so a test can check the identity.

Conventions (shared with the Fortran, see the project docs):

- Node arrays are ``(n, 3)`` float64, C order; element arrays are ``(m,)``
  or ``(m, 3)``; element ``k`` joins nodes ``element_nodes[k] = (i, j)`` and
  its unit axis ``e_ij`` points from ``i`` to ``j``.
- A tether never pushes: tension is clamped at zero, also when the damping
  term alone would make it negative.
- Air acts on every element, slack or taut (a slack tether still has its
  surface in the flow), with the *rest* length ``l0`` as in the paper's eq. 5.
- The attack angle is folded into [0, 90] degrees; for a zero-length element
  or a zero relative wind it is taken as 90 degrees (pure cross-flow).
- Held nodes (``free`` False) have zero velocity derivative and zero
  acceleration, whatever force acts on them.
- The orbit scene works in a non-rotating frame centred on a reference point
  on a circular orbit (see :func:`reference_orbit`); the central field is
  written in a cancellation-free form.

Nothing here loops over elements or nodes in Python: element quantities are
computed on whole arrays and scattered to the nodes with one ``np.bincount``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "SKIN_FRICTION_COEFFICIENT",
    "CROSSFLOW_DRAG_COEFFICIENT",
    "ReferenceModel",
    "aero_coefficients",
    "aero_force_explicit",
    "aero_force_crossflow",
    "orbit_relative_gravity",
    "reference_orbit",
    "tension",
    "accelerations",
    "powers",
    "energies",
    "rhs",
]

#: skin-friction drag coefficient of an inclined cylinder, ``C_f`` [-] (paper eq. 4)
SKIN_FRICTION_COEFFICIENT = 0.022
#: cross-flow drag coefficient of an inclined cylinder, ``C_b`` [-] (paper eq. 4)
CROSSFLOW_DRAG_COEFFICIENT = 1.1

_SCENES = ("vacuum", "ground", "orbit")


def _rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of two ``(k, 3)`` arrays, shape ``(k,)``."""
    return np.einsum("ij,ij->i", a, b)


def _rownorm(a: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row of a ``(k, 3)`` array, shape ``(k,)``."""
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def _rowcross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two ``(k, 3)`` arrays (4x faster than np.cross)."""
    a0, a1, a2 = a.T
    b0, b1, b2 = b.T
    out = np.empty_like(a)
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


def _safe_divide_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a / b[:, None]`` where ``b > 0``, else 0, without floating warnings."""
    inverse = np.divide(1.0, b, out=np.zeros_like(b), where=b > 0)
    return a * inverse[:, None]


def _frozen_array(value, dtype, shape, name: str) -> np.ndarray:
    """A read-only private copy of ``value`` broadcast to ``shape``.

    The copy keeps the cached derived arrays consistent even if the caller
    later mutates the array it passed in.
    """
    array = np.asarray(value, dtype=dtype)
    try:
        array = np.broadcast_to(array, shape)
    except ValueError:
        raise ValueError(f"{name}: expected shape {shape}, got {array.shape}") from None
    array = np.array(array, dtype=dtype, order="C", copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ReferenceModel:
    """Everything the right-hand side needs: mesh, materials, nodes, scene.

    Per-element and per-node fields accept scalars, which are broadcast to
    the full length (``n`` is the length of ``point_mass``). All arrays are
    copied and made read-only. ``eq=False`` because field-wise equality of
    numpy arrays is ambiguous; models compare (and hash) by identity.

    Derived, cached attributes set in ``__post_init__``:

    - ``area`` (m,) cross-section ``pi d^2 / 4`` [m^2]
    - ``linear_density`` (m,) ``density * area`` [kg/m]
    - ``damping_coefficient`` (m,) ``2 zeta sqrt(linear_density E A)`` [N s/m]
    - ``element_mass`` (m,) ``linear_density * rest_length`` [kg]
    - ``node_mass`` (n,) point mass plus half of each attached element [kg]
    - ``n_nodes``, ``n_elements`` [-], ``has_air`` (bool),
      ``mean_motion`` of the reference orbit [rad/s] (orbit scene, else 0)
    """

    #: (m, 2) 0-based node indices (i, j) of each element [-]
    element_nodes: np.ndarray
    #: (m,) rest length l0 [m]
    rest_length: np.ndarray
    #: (m,) tether diameter d [m]
    diameter: np.ndarray
    #: (m,) material density [kg/m^3]
    density: np.ndarray
    #: (m,) Young's modulus E used in the damping term [Pa]
    modulus: np.ndarray
    #: (m, 4) c1..c4 of sigma(eps) = c1 eps + c2 eps^2 + c3 eps^3 + c4 eps^4 [Pa]
    stress_coefficients: np.ndarray
    #: (m,) damping ratio zeta [-]
    damping_ratio: np.ndarray
    #: (n,) extra mass on nodes (bullets, cap) [kg]
    point_mass: np.ndarray
    #: (n,) bluff-body drag area Cd*A of each node [m^2] (0 = none)
    drag_area: np.ndarray
    #: (n,) True for a free node, False for a held one [-]
    free: np.ndarray
    #: "vacuum" | "ground" | "orbit"
    scene: str = "vacuum"
    #: uniform gravitational field [m/s^2], ground scene only
    gravity: np.ndarray = (0.0, 0.0, -9.80665)
    #: air density [kg/m^3], ground scene only (0 switches air off)
    air_density: float = 1.225
    #: uniform wind velocity [m/s], ground scene only
    wind: np.ndarray = (0.0, 0.0, 0.0)
    #: gravitational parameter of the Earth [m^3/s^2], orbit scene only
    mu: float = 3.986004418e14
    #: radius of the circular reference orbit [m], orbit scene only
    orbit_radius: float = 6878137.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # the dataclass is frozen: set caches explicitly

        if self.scene not in _SCENES:
            raise ValueError(f"scene: expected one of {_SCENES}, got {self.scene!r}")

        point_mass = np.asarray(self.point_mass, dtype=float)
        if point_mass.ndim != 1:
            raise ValueError(f"point_mass: expected shape (n,), got {point_mass.shape}")
        n = point_mass.shape[0]

        nodes = np.asarray(self.element_nodes)
        if nodes.size == 0:
            nodes = nodes.reshape(0, 2)
        if nodes.ndim != 2 or nodes.shape[1] != 2:
            raise ValueError(f"element_nodes: expected shape (m, 2), got {nodes.shape}")
        if not np.issubdtype(nodes.dtype, np.integer) and nodes.size:
            raise ValueError("element_nodes: expected integer node indices")
        m = nodes.shape[0]
        nodes = _frozen_array(nodes, np.intp, (m, 2), "element_nodes")
        if m and (nodes.min() < 0 or nodes.max() >= n):
            raise ValueError(f"element_nodes: indices must lie in [0, {n - 1}]")
        if np.any(nodes[:, 0] == nodes[:, 1]):
            raise ValueError("element_nodes: an element joins a node to itself")
        set_(self, "element_nodes", nodes)

        for name in ("rest_length", "diameter", "density", "modulus", "damping_ratio"):
            set_(self, name, _frozen_array(getattr(self, name), float, (m,), name))
        set_(self, "stress_coefficients",
             _frozen_array(self.stress_coefficients, float, (m, 4), "stress_coefficients"))
        set_(self, "point_mass", _frozen_array(point_mass, float, (n,), "point_mass"))
        set_(self, "drag_area", _frozen_array(self.drag_area, float, (n,), "drag_area"))
        set_(self, "free", _frozen_array(self.free, bool, (n,), "free"))
        set_(self, "gravity", _frozen_array(self.gravity, float, (3,), "gravity"))
        set_(self, "wind", _frozen_array(self.wind, float, (3,), "wind"))
        set_(self, "air_density", float(self.air_density))
        set_(self, "mu", float(self.mu))
        set_(self, "orbit_radius", float(self.orbit_radius))

        if np.any(self.rest_length <= 0):
            raise ValueError("rest_length: must be > 0")
        for name in ("diameter", "density", "modulus", "damping_ratio"):
            if np.any(getattr(self, name) < 0):
                raise ValueError(f"{name}: must be >= 0")
        if np.any(self.point_mass < 0) or np.any(self.drag_area < 0):
            raise ValueError("point_mass and drag_area: must be >= 0")
        if self.air_density < 0:
            raise ValueError("air_density: must be >= 0")
        if self.mu <= 0 or self.orbit_radius <= 0:
            raise ValueError("mu and orbit_radius: must be > 0")

        # Element constants of eq. 2.
        area = np.pi * self.diameter**2 / 4.0
        linear_density = self.density * area
        # Critical damping of one element, 2 sqrt(k m) with k = EA/l0 and
        # m = lam l0: the linear density makes the units N s/m.
        damping_coefficient = 2.0 * self.damping_ratio * np.sqrt(
            linear_density * self.modulus * area)
        element_mass = linear_density * self.rest_length

        # Lumped masses: half of each element to each end node.
        half = 0.5 * element_mass
        node_mass = (self.point_mass
                     + np.bincount(nodes[:, 0], weights=half, minlength=n)
                     + np.bincount(nodes[:, 1], weights=half, minlength=n))
        if np.any(node_mass[self.free] <= 0):
            bad = np.flatnonzero(self.free & (node_mass <= 0))
            raise ValueError(f"free nodes without mass (a = F/0): {bad[:10].tolist()}")

        for name, value in (("area", area), ("linear_density", linear_density),
                            ("damping_coefficient", damping_coefficient),
                            ("element_mass", element_mass), ("node_mass", node_mass)):
            value.setflags(write=False)
            set_(self, name, value)
        set_(self, "n_nodes", n)
        set_(self, "n_elements", m)
        set_(self, "has_air", self.scene == "ground" and self.air_density > 0)
        set_(self, "mean_motion",
             np.sqrt(self.mu / self.orbit_radius**3) if self.scene == "orbit" else 0.0)

        # Private caches for the hot path.
        set_(self, "_node_i", np.ascontiguousarray(nodes[:, 0]))
        set_(self, "_node_j", np.ascontiguousarray(nodes[:, 1]))
        coefficients = self.stress_coefficients
        set_(self, "_c", tuple(np.ascontiguousarray(coefficients[:, k]) for k in range(4)))
        # One bincount scatters both ends: flat index 3*node + axis of each
        # of the 2m end forces, ends i first then ends j.
        ends = np.concatenate((nodes[:, 0], nodes[:, 1]))
        set_(self, "_scatter_index", (3 * ends[:, None] + np.arange(3)).ravel())
        # Held nodes may have no mass; their acceleration is zeroed anyway.
        inverse_mass = np.divide(1.0, node_mass, out=np.zeros(n), where=node_mass > 0)
        set_(self, "_inverse_mass", inverse_mass[:, None])
        set_(self, "_held", np.flatnonzero(~self.free))
        set_(self, "_bluff_nodes", np.flatnonzero(self.drag_area > 0) if self.has_air
             else np.zeros(0, dtype=np.intp))


# ---------------------------------------------------------------------------
# Element kinematics and tension (eq. 2)
# ---------------------------------------------------------------------------

class _Elements(NamedTuple):
    """Per-element quantities shared by forces, powers and energies."""

    axis: np.ndarray          #: (m, 3) unit vector from i to j (0 if l == 0) [-]
    velocity_i: np.ndarray    #: (m, 3) velocity of end node i [m/s]
    velocity_j: np.ndarray    #: (m, 3) velocity of end node j [m/s]
    strain: np.ndarray        #: (m,) (l - l0)/l0 [-]
    strain_rate: np.ndarray   #: (m,) dl/dt = (v_j - v_i).e_ij [m/s]
    taut: np.ndarray          #: (m,) l > l0 [-]
    elastic: np.ndarray       #: (m,) A sigma(eps) (meaningful where taut) [N]
    tension: np.ndarray       #: (m,) clamped tension T >= 0 [N]


def _stress(model: ReferenceModel, strain: np.ndarray) -> np.ndarray:
    """Quartic stress law sigma(eps) [Pa], Horner form."""
    c1, c2, c3, c4 = model._c
    return strain * (c1 + strain * (c2 + strain * (c3 + strain * c4)))


def _elements(model: ReferenceModel, positions: np.ndarray,
              velocities: np.ndarray) -> _Elements:
    """Geometry, strain, strain rate and tension of every element."""
    i, j = model._node_i, model._node_j
    separation = positions[j] - positions[i]
    length = _rownorm(separation)
    axis = _safe_divide_rows(separation, length)
    velocity_i, velocity_j = velocities[i], velocities[j]
    strain_rate = _rowdot(velocity_j - velocity_i, axis)
    strain = (length - model.rest_length) / model.rest_length
    taut = length > model.rest_length
    elastic = model.area * _stress(model, strain)
    # A tether never pushes: clamp the damped tension at zero, and a slack
    # element carries nothing at all.
    tension = np.where(
        taut, np.maximum(0.0, elastic + model.damping_coefficient * strain_rate), 0.0)
    return _Elements(axis, velocity_i, velocity_j, strain, strain_rate, taut, elastic, tension)


def tension(model: ReferenceModel, positions: np.ndarray,
            velocities: np.ndarray) -> np.ndarray:
    """Tension of every element [N], shape (m,).

    ``T = max(0, A sigma(eps) + c ldot)`` when ``l > l0``, else 0, with
    ``eps = (l - l0)/l0``, ``ldot = (v_j - v_i).e_ij`` and
    ``c = 2 zeta sqrt(lam E A)``.

    Parameters
    ----------
    model : ReferenceModel
    positions : (n, 3) node positions [m]
    velocities : (n, 3) node velocities [m/s]
    """
    positions = np.asarray(positions, dtype=float)
    velocities = np.asarray(velocities, dtype=float)
    return _elements(model, positions, velocities).tension


# ---------------------------------------------------------------------------
# Aerodynamics (eqs. 4-5)
# ---------------------------------------------------------------------------

def aero_coefficients(attack_angle):
    """Drag and lift coefficients of an inclined cylinder (paper eq. 4).

    Parameters
    ----------
    attack_angle : array_like
        angle between the element axis and the relative wind [rad], in [0, pi/2]

    Returns
    -------
    (CD, CL) : ``CD = 0.022 + 1.1 sin^3 a``, ``CL = 1.1 sin^2 a cos a`` [-]
    """
    sin_a = np.sin(attack_angle)
    cos_a = np.cos(attack_angle)
    return _coefficients(sin_a, cos_a)


def _coefficients(sin_a, cos_a):
    """``(CD, CL)`` from the sine and cosine of the attack angle [-]."""
    drag = SKIN_FRICTION_COEFFICIENT + CROSSFLOW_DRAG_COEFFICIENT * sin_a**3
    lift = CROSSFLOW_DRAG_COEFFICIENT * sin_a**2 * cos_a
    return drag, lift


def _aero_inputs(axis_vector, relative_wind, diameter, rest_length, air_density):
    """Common argument handling of the two aerodynamic force forms."""
    axis_vector = np.atleast_2d(np.asarray(axis_vector, dtype=float))
    relative_wind = np.atleast_2d(np.asarray(relative_wind, dtype=float))
    prefactor = 0.5 * air_density * np.asarray(diameter, dtype=float) * rest_length
    prefactor = np.broadcast_to(prefactor, axis_vector.shape[:1])
    return _safe_divide_rows(axis_vector, _rownorm(axis_vector)), relative_wind, prefactor


def aero_force_explicit(axis_vector, relative_wind, diameter, rest_length,
                        air_density) -> np.ndarray:
    """Aerodynamic force on each element [N], the explicit drag/lift way.

    Attack angle ``a`` in [0, 90 deg] between the element axis and the
    relative wind ``v_r``, ``CD, CL`` from :func:`aero_coefficients`,

    - drag ``F_D = 1/2 rho CD d l0 |v_r|^2`` along ``v_r``;
    - lift ``F_L = 1/2 rho CL d l0 |v_r|^2`` perpendicular to ``v_r`` in the
      plane of the axis and ``v_r``, on the side of the normal component of
      ``v_r``.

    A zero-length element or a zero wind has ``a = 90 deg`` (pure
    cross-flow). The whole force is returned; the caller puts half on each
    end node.

    Parameters
    ----------
    axis_vector : (m, 3) element vector r_j - r_i, any length, zero allowed [m]
    relative_wind : (m, 3) wind relative to the element centre v_r [m/s]
    diameter : (m,) tether diameter d [m]
    rest_length : (m,) rest length l0 [m]
    air_density : float, air density rho [kg/m^3]

    Returns
    -------
    (m, 3) force [N]
    """
    return _aero_explicit(*_aero_inputs(
        axis_vector, relative_wind, diameter, rest_length, air_density))


def _aero_explicit(axis: np.ndarray, wind: np.ndarray, prefactor: np.ndarray) -> np.ndarray:
    """Kernel of :func:`aero_force_explicit` on unit (or zero) axes [N].

    ``prefactor`` is ``1/2 rho d l0`` [kg/m].
    """
    speed = _rownorm(wind)
    defined = (speed > 0) & np.any(axis != 0, axis=1)
    unit_wind = _safe_divide_rows(wind, speed)

    # Angle between two lines, folded into [0, 90 deg]: sin from the cross
    # product (accurate also near 0), cos from the absolute dot product.
    along = _rowdot(axis, unit_wind)
    sin_a = np.where(defined, _rownorm(_rowcross(axis, unit_wind)), 1.0)
    cos_a = np.where(defined, np.abs(along), 0.0)
    drag_coefficient, lift_coefficient = _coefficients(sin_a, cos_a)

    # Lift direction: the part of the axis perpendicular to the wind spans the
    # plane of axis and wind; the normal component of v_r, v_r - (v_r.e)e,
    # lies on its side opposite to sign(e.v_r). Undefined (zero) when the
    # axis is along the wind or across it, where CL vanishes anyway.
    perpendicular = axis - along[:, None] * unit_wind
    lift_direction = -np.sign(along)[:, None] * _safe_divide_rows(
        perpendicular, _rownorm(perpendicular))

    dynamic = prefactor * speed**2  # 1/2 rho d l0 |v_r|^2 [N]
    return ((dynamic * drag_coefficient)[:, None] * unit_wind
            + (dynamic * lift_coefficient)[:, None] * lift_direction)


def aero_force_crossflow(axis_vector, relative_wind, diameter, rest_length,
                         air_density) -> np.ndarray:
    """Aerodynamic force on each element [N], the cross-flow identity way.

    ``F = 1/2 rho d l0 (0.022 |v_r| v_r + 1.1 |v_n| v_n)`` with the normal
    component ``v_n = v_r - (v_r.e)e`` (``v_n = v_r`` for a zero-length
    element): skin friction along the wind plus the cross-flow drag. Equal to
    :func:`aero_force_explicit`; same arguments and result.
    """
    axis, wind, prefactor = _aero_inputs(
        axis_vector, relative_wind, diameter, rest_length, air_density)
    normal = wind - _rowdot(wind, axis)[:, None] * axis
    return prefactor[:, None] * (
        SKIN_FRICTION_COEFFICIENT * _rownorm(wind)[:, None] * wind
        + CROSSFLOW_DRAG_COEFFICIENT * _rownorm(normal)[:, None] * normal)


def _element_aero(model: ReferenceModel, elements: _Elements):
    """Per-element aerodynamic force [N] and element-centre velocity [m/s].

    The relative wind is ``w - (v_i + v_j)/2`` at the element centre.
    """
    centre_velocity = 0.5 * (elements.velocity_i + elements.velocity_j)
    prefactor = 0.5 * model.air_density * model.diameter * model.rest_length
    force = _aero_explicit(elements.axis, model.wind - centre_velocity, prefactor)
    return force, centre_velocity


def _bluff_drag(model: ReferenceModel, velocities: np.ndarray) -> np.ndarray:
    """Bluff-body drag ``1/2 rho |w - v| (w - v) CdA`` on the bluff nodes [N]."""
    nodes = model._bluff_nodes
    relative = model.wind - velocities[nodes]
    return (0.5 * model.air_density * model.drag_area[nodes] * _rownorm(relative))[:, None] \
        * relative


# ---------------------------------------------------------------------------
# Gravity (eq. 3)
# ---------------------------------------------------------------------------

def reference_orbit(model: ReferenceModel, t: float):
    """Position [m] and velocity [m/s] of the orbit scene's reference point.

    Circular orbit of radius ``orbit_radius`` in the x-y plane of a
    non-rotating frame: ``R(t) = a (cos nt, sin nt, 0)``,
    ``V(t) = a n (-sin nt, cos nt, 0)``, ``n = sqrt(mu/a^3)`` [rad/s]. At
    ``t = 0`` x points radially outward, y along-track, z orbit-normal.
    """
    n = np.sqrt(model.mu / model.orbit_radius**3)
    phase = n * t
    cos_p, sin_p = np.cos(phase), np.sin(phase)
    position = model.orbit_radius * np.array([cos_p, sin_p, 0.0])
    velocity = model.orbit_radius * n * np.array([-sin_p, cos_p, 0.0])
    return position, velocity


def _orbit_geometry(reference_position: np.ndarray, offsets: np.ndarray):
    """``q = (|r|^2 - |R|^2)/|R|^2`` computed from the offsets, and ``|r|``, ``|R|``.

    ``q = (2 R.rho + rho.rho)/|R|^2`` never subtracts two large numbers.
    """
    radius_squared = reference_position @ reference_position
    q = (2.0 * (offsets @ reference_position) + _rowdot(offsets, offsets)) / radius_squared
    distance = _rownorm(reference_position + offsets)
    return q, distance, np.sqrt(radius_squared)


def orbit_relative_gravity(mu: float, reference_position: np.ndarray,
                           offsets: np.ndarray) -> np.ndarray:
    """Central-field acceleration relative to the reference point [m/s^2].

    ``-mu r/|r|^3 + mu R/|R|^3`` with ``r = R + rho``, computed without
    cancellation as ``-mu/|r|^3 (rho - f(q) R)``, where
    ``q = (2 R.rho + rho.rho)/|R|^2`` and
    ``f(q) = (1+q)^{3/2} - 1 = q (3 + 3q + q^2) / (1 + (1+q)^{3/2})``.

    Parameters
    ----------
    mu : gravitational parameter [m^3/s^2]
    reference_position : (3,) R [m]
    offsets : (n, 3) rho, positions relative to R [m]
    """
    offsets = np.atleast_2d(np.asarray(offsets, dtype=float))
    reference_position = np.asarray(reference_position, dtype=float)
    q, distance, _ = _orbit_geometry(reference_position, offsets)
    distance_ratio_cubed = (1.0 + q) * np.sqrt(1.0 + q)  # (1+q)^{3/2} = |r|^3/|R|^3
    # f = (1+q)^{3/2} - 1 rewritten as ((1+q)^3 - 1)/((1+q)^{3/2} + 1): no
    # subtraction of nearly equal numbers when q is tiny.
    f = q * (3.0 + q * (3.0 + q)) / (1.0 + distance_ratio_cubed)
    return (-mu / distance**3)[:, None] * (offsets - f[:, None] * reference_position)


# ---------------------------------------------------------------------------
# Right-hand side, powers, energies
# ---------------------------------------------------------------------------

def _as_state(model: ReferenceModel, positions, velocities):
    positions = np.asarray(positions, dtype=float)
    velocities = np.asarray(velocities, dtype=float)
    shape = (model.n_nodes, 3)
    if positions.shape != shape or velocities.shape != shape:
        raise ValueError(f"positions and velocities: expected shape {shape}, "
                         f"got {positions.shape} and {velocities.shape}")
    return positions, velocities


def accelerations(model: ReferenceModel, t: float, positions: np.ndarray,
                  velocities: np.ndarray) -> np.ndarray:
    """Node accelerations [m/s^2], shape (n, 3).

    Sum of elastic forces (``+T e_ij`` on node i, ``-T e_ij`` on node j),
    aerodynamic forces (half of each element's on each end node) and
    bluff-body drag, divided by the node mass, plus the scene's gravity
    (uniform in ``ground``, the relative central field in ``orbit``, none in
    ``vacuum``). Held nodes get zero.

    Parameters
    ----------
    model : ReferenceModel
    t : time [s] (used by the orbit scene's reference point only)
    positions : (n, 3) node positions [m]
    velocities : (n, 3) node velocities [m/s]
    """
    positions, velocities = _as_state(model, positions, velocities)
    m, n = model.n_elements, model.n_nodes
    elements = _elements(model, positions, velocities)

    # End forces of all elements, ends i in the first m rows, ends j below.
    end_forces = np.empty((2 * m, 3))
    np.multiply(elements.tension[:, None], elements.axis, out=end_forces[:m])
    np.negative(end_forces[:m], out=end_forces[m:])
    if model.has_air:
        half_aero = 0.5 * _element_aero(model, elements)[0]
        end_forces[:m] += half_aero
        end_forces[m:] += half_aero
    # (astype: bincount returns integers when there are no elements at all)
    force = np.bincount(model._scatter_index, weights=end_forces.ravel(),
                        minlength=3 * n).astype(float, copy=False).reshape(n, 3)
    if model._bluff_nodes.size:
        force[model._bluff_nodes] += _bluff_drag(model, velocities)

    acceleration = force * model._inverse_mass
    if model.scene == "ground":
        acceleration += model.gravity
    elif model.scene == "orbit":
        acceleration += orbit_relative_gravity(
            model.mu, reference_orbit(model, t)[0], positions)
    acceleration[model._held] = 0.0
    return acceleration


def powers(model: ReferenceModel, t: float, positions: np.ndarray,
           velocities: np.ndarray):
    """Power dissipated by damping and power of the air [W].

    Returns
    -------
    (damping_power, air_power) : floats [W]
        ``damping_power = sum over taut elements of (T - A sigma(eps)) ldot``,
        the applied (clamped) tension minus its elastic part times the strain
        rate, >= 0. ``air_power`` is the work rate of the air on the nodes:
        ``F_e.(v_i + v_j)/2`` per element plus ``F.v`` per bluff node; it can
        be positive with wind.
    """
    positions, velocities = _as_state(model, positions, velocities)
    elements = _elements(model, positions, velocities)
    # Not c ldot^2: the clamp makes the two differ, and only this closes the
    # energy budget.
    damping = np.where(elements.taut,
                       (elements.tension - elements.elastic) * elements.strain_rate, 0.0)
    damping_power = float(np.sum(damping))

    air_power = 0.0
    if model.has_air:
        force, centre_velocity = _element_aero(model, elements)
        air_power = float(np.sum(_rowdot(force, centre_velocity)))
        if model._bluff_nodes.size:
            air_power += float(np.sum(_rowdot(_bluff_drag(model, velocities),
                                              velocities[model._bluff_nodes])))
    return damping_power, air_power


def tidal_potential(mu: float, reference_position: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Tidal potential per unit mass [m^2/s^2] of the non-rotating frame at
    the reference point: ``mu (1/|R| - 1/|r|) - mu R.rho/|R|^3``.

    With ``q = (|r|^2 - |R|^2)/|R|^2`` and ``p = |rho|^2/|R|^2`` it is
    ``(mu/|R|) (f(q) + p/2)``, ``f(q) = 1 - (1+q)^(-1/2) - q/2``: for small q
    by its binomial series (the direct form cancels to first order), else
    directly. (The Fortran core uses a different closed form.)
    """
    offsets = np.atleast_2d(np.asarray(offsets, dtype=float))
    q, _, radius = _orbit_geometry(reference_position, offsets)
    p = _rowdot(offsets, offsets) / radius**2
    small = np.abs(q) < 0.1
    # 1 - (1+q)^(-1/2) - q/2 = -sum_{k>=2} binom(-1/2, k) q^k; 24 terms: 0.1^25 << eps q^2
    coefficient, series = 1.0, np.zeros_like(q)
    for k in range(1, 25):
        coefficient *= (-0.5 - (k - 1)) / k
        if k >= 2:
            series -= coefficient * q**k
    direct = 1.0 - 1.0 / np.sqrt(1.0 + q) - 0.5 * q
    f = np.where(small, series, direct)
    return mu / radius * (f + 0.5 * p)


def frame_power(model: ReferenceModel, t: float, positions: np.ndarray) -> float:
    """Power of the orbit frame's tidal field on the system [W]: the partial
    time derivative of the tidal potential at fixed positions,
    ``sum m (-(g(r) - g(R)).V - mu (V.rho)/|R|^3)``; 0 off orbit."""
    if model.scene != "orbit":
        return 0.0
    positions = np.asarray(positions, dtype=float)
    reference_position, reference_velocity = reference_orbit(model, t)
    relative = orbit_relative_gravity(model.mu, reference_position, positions)
    radius = np.linalg.norm(reference_position)
    return float(np.sum(model.node_mass * (-(relative @ reference_velocity)
                                           - model.mu * (positions @ reference_velocity) / radius**3)))


def energies(model: ReferenceModel, t: float, positions: np.ndarray,
             velocities: np.ndarray) -> dict:
    """Kinetic, elastic and gravitational energy of the system [J].

    - ``kinetic``: ``1/2 sum m v^2`` (in the orbit scene: relative to the frame).
    - ``elastic``: ``sum over taut elements of l0 A (c1 e^2/2 + c2 e^3/3 +
      c3 e^4/4 + c4 e^5/5)``, the integral of the stress law.
    - ``gravity``: ground ``-sum m g.r``; orbit the tidal potential of the
      non-rotating frame, ``sum m (mu (1/|R| - 1/|r|) + g(R).rho)`` with
      ``g(R) = -mu R/|R|^3``, so that ``-grad`` of it is the relative gravity;
      written here the direct way (its two first-order parts cancel, leaving
      ~1e-9 of them in roundoff); vacuum 0.

    In the orbit scene the tidal field turns with the frame, so kinetic +
    gravity changes by the work of :func:`frame_power`.
    """
    positions, velocities = _as_state(model, positions, velocities)
    mass = model.node_mass
    elements = _elements(model, positions, velocities)

    speed_squared = _rowdot(velocities, velocities)
    kinetic = float(0.5 * np.sum(mass * speed_squared))

    c1, c2, c3, c4 = model._c
    e = elements.strain
    strain_energy_density = e * e * (c1 / 2 + e * (c2 / 3 + e * (c3 / 4 + e * (c4 / 5))))
    elastic = float(np.sum(np.where(
        elements.taut, model.rest_length * model.area * strain_energy_density, 0.0)))

    if model.scene == "ground":
        gravity = float(-np.sum(mass * (positions @ model.gravity)))
    elif model.scene == "orbit":
        reference_position, _ = reference_orbit(model, t)
        gravity = float(np.sum(mass * tidal_potential(model.mu, reference_position, positions)))
    else:
        gravity = 0.0
    return {"kinetic": kinetic, "elastic": elastic, "gravity": gravity}


def rhs(model: ReferenceModel, t: float, state: np.ndarray) -> np.ndarray:
    """Time derivative of the flat state vector.

    Parameters
    ----------
    model : ReferenceModel
    t : time [s]
    state : (6n,) positions (n, 3) then velocities (n, 3), each flattened in
        C order [m, m/s]

    Returns
    -------
    (6n,) ``[velocities of free nodes (0 for held), accelerations]`` [m/s, m/s^2]
    """
    state = np.asarray(state, dtype=float)
    n = model.n_nodes
    if state.shape != (6 * n,):
        raise ValueError(f"state: expected shape ({6 * n},), got {state.shape}")
    positions = state[:3 * n].reshape(n, 3)
    velocities = state[3 * n:].reshape(n, 3)
    derivative = np.empty(6 * n)
    position_rate = derivative[:3 * n].reshape(n, 3)
    position_rate[...] = velocities
    position_rate[model._held] = 0.0
    derivative[3 * n:] = accelerations(model, t, positions, velocities).ravel()
    return derivative
