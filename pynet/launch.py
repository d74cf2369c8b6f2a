"""Launch schemes (paper §2, Figs 1–2): the stowed net, one-step and two-step
ejection, and bullet masses of equal mechanical energy.

A launch turns a flat design net (from :func:`pynet.rhombic_net`) into the
initial state of a run: the net folded in the canister, bullets on the corner
nodes, the cap on the centre node, their velocities, which nodes are held,
and the trigger that fires the bullets in the two-step scheme.

Frame: the canister mouth is centred at the origin; ``axis`` (a_hat) points
out of the mouth (airdrop: straight down, (0, 0, -1)). The canister's inside
lies behind the mouth, along -axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _validate
from .case import Trigger
from .exceptions import InputError
from .mesh import HOLD_FREE, HOLD_STOWED, Mesh

__all__ = ["Canister", "OneStep", "TwoStep", "one_step", "two_step", "stow", "equal_energy_bullet_mass",
           "DOWN"]

#: the airdrop axis: straight down
DOWN = (0.0, 0.0, -1.0)


def _unit(vector, name) -> np.ndarray:
    vector = np.asarray(_validate.vector("launch", name, vector, 3))
    norm = np.linalg.norm(vector)
    if not (norm > 0 and np.isfinite(norm)):
        raise InputError(f"launch: {name} must be a finite non-zero 3-vector, got {vector.tolist()}")
    return vector / norm


def _positive(value, name, unit, allow_zero=False):
    return _validate.real("launch", name, value, 0.0, open_low=not allow_zero, unit=unit)


@dataclass(frozen=True)
class Canister:
    """Where the net is stowed: a cylinder of ``radius`` and ``depth`` [m] behind
    the mouth, which is centred at the origin and faces ``axis``."""

    radius: float = 0.15
    depth: float = 0.30
    axis: tuple[float, float, float] = DOWN

    def __post_init__(self):
        _positive(self.radius, "canister radius", "m")
        _positive(self.depth, "canister depth", "m")
        _unit(self.axis, "canister axis")

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(e1, e2, a_hat): e1, e2 span the mouth plane; the net's x axis maps to e1."""
        axis = _unit(self.axis, "canister axis")
        seed = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = seed - seed.dot(axis) * axis
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        return e1, e2, axis


def stow(net: Mesh, canister: Canister = Canister()) -> np.ndarray:
    """The folded positions (n, 3) of a flat net in the canister.

    The fold is a deterministic map of the flat net (polar radius rho from the
    centre node, azimuth phi): the node goes to radius ``canister.radius *
    rho / R`` at azimuth phi in the mouth plane and ``canister.depth *
    sin(pi rho / R)`` behind the mouth (R the outline's corner radius). The
    centre (cap) and the corners (bullets) are at the mouth; the rest of the
    net lies in a fold inside. The map shrinks every distance (its stretch is
    at most sqrt((r/R)^2 + (pi d/R)^2) < 1), so every element is slack; a
    canister too large for the net is refused.
    """
    e1, e2, axis = canister.basis()
    centre = net.position[net.attributes.get("centre_node", 0)]
    flat = net.position - centre
    rho = np.hypot(flat[:, 0], flat[:, 1])
    radius = rho.max()
    phi = np.arctan2(flat[:, 1], flat[:, 0])
    scale = rho / radius
    folded = (canister.radius * scale)[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2) \
        - (canister.depth * np.sin(math.pi * scale))[:, None] * axis
    stretch = math.hypot(canister.radius / radius, math.pi * canister.depth / radius)
    if stretch >= 1.0:
        raise InputError(f"launch: the canister (radius {canister.radius} m, depth {canister.depth} m) is too "
                         f"large to fold a net of radius {radius:.4g} m slack: need sqrt((r/R)^2 + (pi d/R)^2) < 1, "
                         f"got {stretch:.3g}")
    return folded


def _bullet_direction(position, axis, angle) -> np.ndarray:
    """Unit vector at ``angle`` [rad] from the axis, in the azimuth of ``position``."""
    radial = position - position.dot(axis) * axis
    radial /= np.linalg.norm(radial)
    return math.sin(angle) * radial + math.cos(angle) * axis


@dataclass(frozen=True)
class _Launch:
    """Shared by both schemes: bullets on the corners, the net stowed."""

    bullet_mass: float = 1.5
    angle: float = 25.0
    canister: Canister = field(default_factory=Canister)
    bullet_drag_area: float = 0.0
    cap_mass: float = 0.0
    cap_drag_area: float = 0.0

    def _check(self):
        _positive(self.bullet_mass, "bullet_mass", "kg")
        _positive(self.cap_mass, "cap_mass", "kg", allow_zero=True)
        _positive(self.bullet_drag_area, "bullet_drag_area", "m^2", allow_zero=True)
        _positive(self.cap_drag_area, "cap_drag_area", "m^2", allow_zero=True)
        _validate.real("launch", "angle (alpha, from the axis)", self.angle, 0.0, 90.0, open_high=True,
                       unit="degrees")

    def _stowed(self, net: Mesh):
        if "corner_nodes" not in net.attributes or "centre_node" not in net.attributes:
            raise InputError("launch: the net needs attributes 'corner_nodes' and 'centre_node' "
                             "(pynet.rhombic_net sets them)")
        corners = [int(k) for k in np.atleast_1d(net.attributes["corner_nodes"])]
        centre = int(net.attributes["centre_node"])
        position = stow(net, self.canister)
        point_mass = net.point_mass.copy()
        drag_area = net.drag_area.copy()
        point_mass[corners] += self.bullet_mass
        drag_area[corners] += self.bullet_drag_area
        point_mass[centre] += self.cap_mass
        drag_area[centre] += self.cap_drag_area
        hold = np.full(net.n_node, HOLD_STOWED)
        return corners, centre, position, point_mass, drag_area, hold

    def _mesh(self, net, position, velocity, point_mass, drag_area, hold, release, attributes):
        return Mesh(position=position, element_nodes=net.element_nodes, rest_length=net.rest_length,
                    diameter=net.diameter, velocity=velocity, point_mass=point_mass, drag_area=drag_area,
                    hold_group=hold, release_velocity=release, density=net.density, modulus=net.modulus,
                    stress_coefficients=net.stress_coefficients, damping_ratio=net.damping_ratio,
                    material=net.material, attributes={**net.attributes, **attributes})


@dataclass(frozen=True)
class OneStep(_Launch):
    """One-step ejection, N-point traction: at t = 0 every bullet leaves with
    ``speed`` [m/s] at ``angle`` [deg] from the axis in its corner's azimuth.
    No cap by default (``cap_mass`` 0); the net centre stays stowed until pulled."""

    speed: float = 15.0

    def __post_init__(self):
        self._check()
        _positive(self.speed, "speed (v0)", "m/s")

    def apply(self, net: Mesh) -> tuple[Mesh, tuple[Trigger, ...]]:
        """The launch's initial state of ``net`` and its triggers (none)."""
        corners, centre, position, point_mass, drag_area, hold = self._stowed(net)
        _, _, axis = self.canister.basis()
        velocity = np.zeros_like(position)
        alpha = math.radians(self.angle)
        for k in corners:
            velocity[k] = self.speed * _bullet_direction(position[k], axis, alpha)
            hold[k] = HOLD_FREE
        attributes = {"launch_scheme": "one_step", "launch_speed": self.speed, "launch_angle_deg": self.angle,
                      "launch_bullet_mass": self.bullet_mass, "launch_cap_mass": self.cap_mass,
                      "canister_radius": self.canister.radius, "canister_depth": self.canister.depth,
                      "canister_axis": list(map(float, axis))}
        return self._mesh(net, position, velocity, point_mass, drag_area, hold, None, attributes), ()


@dataclass(frozen=True)
class TwoStep(_Launch):
    """Two-step ejection: at t = 0 the cap (on the net centre) leaves along the
    axis at ``cap_speed`` v1 [m/s] and pulls the net out; the bullets wait at
    the canister mouth, held at rest. When the cap has travelled
    ``ignition_length`` L_s [m] along the axis (an event located inside the
    step), the bullets fire at ``bullet_speed`` v2 [m/s] and ``angle``
    [deg]: their velocity is set, not added."""

    cap_speed: float = 10.0
    bullet_speed: float = 15.0
    ignition_length: float = 3.0
    cap_mass: float = 1.0

    def __post_init__(self):
        self._check()
        _positive(self.cap_speed, "cap_speed (v1)", "m/s")
        _positive(self.bullet_speed, "bullet_speed (v2)", "m/s")
        _positive(self.ignition_length, "ignition_length (L_s)", "m")
        _positive(self.cap_mass, "cap_mass", "kg")

    def apply(self, net: Mesh) -> tuple[Mesh, tuple[Trigger, ...]]:
        """The launch's initial state of ``net`` and its trigger."""
        corners, centre, position, point_mass, drag_area, hold = self._stowed(net)
        _, _, axis = self.canister.basis()
        velocity = np.zeros_like(position)
        release = np.zeros_like(position)
        velocity[centre] = self.cap_speed * axis
        hold[centre] = HOLD_FREE
        alpha = math.radians(self.angle)
        for k in corners:
            hold[k] = 1
            release[k] = self.bullet_speed * _bullet_direction(position[k], axis, alpha)
        trigger = Trigger(node=centre, distance=self.ignition_length, axis=tuple(map(float, axis)))
        attributes = {"launch_scheme": "two_step", "launch_cap_speed": self.cap_speed,
                      "launch_bullet_speed": self.bullet_speed, "launch_angle_deg": self.angle,
                      "launch_ignition_length": self.ignition_length, "launch_bullet_mass": self.bullet_mass,
                      "launch_cap_mass": self.cap_mass, "canister_radius": self.canister.radius,
                      "canister_depth": self.canister.depth, "canister_axis": list(map(float, axis))}
        return self._mesh(net, position, velocity, point_mass, drag_area, hold, release, attributes), (trigger,)


def one_step(v0: float = 15.0, alpha: float = 25.0, *, bullet_mass: float = 1.5, canister: Canister = Canister(),
             **options) -> OneStep:
    """One-step ejection: bullets at ``v0`` [m/s], ``alpha`` [deg] from the axis, at t = 0."""
    return OneStep(speed=v0, angle=alpha, bullet_mass=bullet_mass, canister=canister, **options)


def two_step(v1: float = 10.0, v2: float = 15.0, alpha: float = 25.0, ignition_length: float = 3.0, *,
             bullet_mass: float = 1.5, cap_mass: float = 1.0, canister: Canister = Canister(),
             **options) -> TwoStep:
    """Two-step ejection: cap at ``v1`` [m/s]; bullets at ``v2`` [m/s], ``alpha`` [deg],
    once the cap has travelled ``ignition_length`` L_s [m]."""
    return TwoStep(cap_speed=v1, bullet_speed=v2, angle=alpha, ignition_length=ignition_length,
                   bullet_mass=bullet_mass, cap_mass=cap_mass, canister=canister, **options)


def equal_energy_bullet_mass(corners: int, reference_corners: int = 4, reference_mass: float = 1.5,
                             speed: float | None = None, reference_speed: float | None = None) -> float:
    """Bullet mass [kg] for ``corners`` bullets with the same total initial
    kinetic energy as ``reference_corners`` bullets of ``reference_mass`` [kg]:
    N m v^2 = N_ref m_ref v_ref^2 (with equal speeds, N m = const; paper Table 2)."""
    for value, name in ((corners, "corners"), (reference_corners, "reference_corners")):
        if not (isinstance(value, (int, np.integer)) and value >= 1):
            raise InputError(f"equal_energy_bullet_mass: {name} must be an integer >= 1, got {value!r}")
    _positive(reference_mass, "reference_mass", "kg")
    if (speed is None) != (reference_speed is None):
        raise InputError("equal_energy_bullet_mass: give both speed and reference_speed, or neither")
    ratio = 1.0
    if speed is not None:
        ratio = _positive(reference_speed, "reference_speed", "m/s") ** 2 / _positive(speed, "speed", "m/s") ** 2
    return reference_corners * reference_mass * ratio / corners
