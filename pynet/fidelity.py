"""Equivalent coarse nets: the same sheet on a coarser grid (docs/fidelity.md).

A rhombic net of grid h0 and its equivalent of grid h > h0 have
- the same outline, net mass and material (E, density): the tether
  cross-section A grows as h, since the total tether length falls as 1/h.
  Then the sheet's areal density (2 rho A / h) and its membrane stiffness
  per unit width (E A / h) are those of the fine net with no scaling of E;
- the damping ratio zeta0 h0 / h, so that the membrane's viscous coefficient
  per unit width (c l0 / h, with c = 2 zeta sqrt(rho A E A), proportional to
  A) is the fine net's as well;
- the same launch: bullets, cap, canister, trigger.
What is not equivalent: bending and the wavelengths the sheet can carry (a
coarse net cannot fold finer than h), which is why the peak tension and the
energy attenuation need the fine grid (docs/fidelity.md gives which index
each grid serves); and air drag, which goes with the tether diameter
(sqrt(A), so sqrt(h)) per unit of tether length (1/h): an equivalent net in
air has sqrt(h0 / h) of the fine net's drag per unit area, which is why
:func:`equivalent_case` warns in a scene with air.

The reference (h0, zeta0) is carried in the net's attributes, so an
equivalent of an equivalent net refers to the same fine net.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from . import _validate
from .exceptions import AccuracyWarning, InputError
from .launch import Canister, OneStep, TwoStep
from .mesh import KEVLAR_49, Mesh
from .nets import rhombic_net

__all__ = ["equivalent_net", "equivalent_case", "EQUIVALENCE_KEYS"]

#: attributes an equivalent net carries: the fine net it stands for
EQUIVALENCE_KEYS = ("equivalent_reference_grid", "equivalent_reference_damping_ratio")
#: what rhombic_net records and an equivalent net is rebuilt from
_DESIGN_KEYS = ("corners", "design_diameter", "net_mass", "grid")
#: per-element material an equivalent net cannot scale (rhombic_net never sets them)
_PER_ELEMENT = ("density", "modulus", "stress_coefficients", "damping_ratio")


def _design(net: Mesh, caller: str) -> dict:
    """The rhombic net's design attributes, or a clear refusal."""
    missing = [key for key in _DESIGN_KEYS if key not in net.attributes]
    if missing:
        raise InputError(f"{caller}: the net has no attribute {missing[0]!r}: an equivalent net is rebuilt "
                         f"from a net made by pynet.rhombic_net (attributes {', '.join(_DESIGN_KEYS)})")
    per_element = [name for name in _PER_ELEMENT if getattr(net, name) is not None]
    if per_element:
        raise InputError(f"{caller}: the net has a per-element {per_element[0]}, which an equivalent net "
                         "cannot scale; give the material as a pynet.Material")
    return {key: net.attributes[key] for key in _DESIGN_KEYS}


def _equivalent(design: dict, reference: tuple[float, float], material, grid: float) -> Mesh:
    """The design net rebuilt at ``grid`` with the damping ratio of the reference (h0, zeta0)."""
    corners = int(np.asarray(design["corners"]).item())
    diameter = float(np.asarray(design["design_diameter"]).item())
    grid = _validate.real("equivalent_net", "grid", grid, 0.0, diameter / 2, open_low=True, unit="m")
    material = material or KEVLAR_49
    coarse = rhombic_net(corners, diameter, grid, mass=float(np.asarray(design["net_mass"]).item()),
                         material=material)
    reference_grid, reference_zeta = reference
    actual = float(coarse.attributes["grid"])  # the cell count per side is rounded
    zeta = reference_zeta * reference_grid / actual
    coarse.material = replace(material, damping_ratio=zeta)
    coarse.attributes.update({
        "equivalent_reference_grid": reference_grid, "equivalent_reference_damping_ratio": reference_zeta,
        "equivalence": "equal net mass and material (areal density and membrane stiffness per unit width), "
                       "damping ratio x h0/h (viscous coefficient per unit width); docs/fidelity.md"})
    return coarse


def _reference(net: Mesh, material) -> tuple[float, float]:
    """(h0, zeta0): the fine net an equivalent net stands for; for any other net, itself."""
    attributes = net.attributes
    if all(key in attributes for key in EQUIVALENCE_KEYS):
        return tuple(float(np.asarray(attributes[key]).item()) for key in EQUIVALENCE_KEYS)
    return float(np.asarray(attributes["grid"]).item()), float((material or KEVLAR_49).damping_ratio)


def equivalent_net(net: Mesh, grid: float) -> Mesh:
    """The net of ``grid`` [m] equivalent to the design net ``net`` (a
    pynet.rhombic_net): the same outline, mass and material, its damping
    ratio scaled by h0 / h (module doc). The result's ``material`` carries
    that damping ratio, so a Case of it runs it; its attributes name the
    reference grid and damping ratio. A launched net (one read from a
    namelist case) is rebuilt with its launch by :func:`equivalent_case`."""
    if not isinstance(net, Mesh):
        raise InputError(f"equivalent_net: net must be a pynet.Mesh, got {type(net).__name__}")
    design = _design(net, "equivalent_net")
    if "launch_scheme" in net.attributes:
        raise InputError("equivalent_net: the net is launched (stowed, with bullets); "
                         "use pynet.equivalent_case(case, grid), which rebuilds the launch")
    return _equivalent(design, _reference(net, net.material), net.material, grid)


def _launch_of(mesh: Mesh):
    """The launch a launched rhombic net was made with, from its attributes
    and its bullets' and cap's drag areas (the design net has none)."""
    attributes = mesh.attributes

    def value(key):
        if key not in attributes:
            raise InputError(f"equivalent_case: the launched net has no attribute {key!r}: "
                             "it was not made by a pynet launch")
        return np.asarray(attributes[key])

    corners = [int(k) for k in np.atleast_1d(value("corner_nodes"))]
    centre = int(value("centre_node").item())
    canister = Canister(radius=float(value("canister_radius").item()), depth=float(value("canister_depth").item()),
                        axis=tuple(float(a) for a in np.atleast_1d(value("canister_axis"))))
    common = dict(bullet_mass=float(value("launch_bullet_mass").item()), angle=float(value("launch_angle_deg").item()),
                  canister=canister, bullet_drag_area=float(mesh.drag_area[corners].mean()),
                  cap_drag_area=float(mesh.drag_area[centre]), cap_mass=float(value("launch_cap_mass").item()))
    scheme = str(value("launch_scheme"))
    if scheme == "one_step":
        return OneStep(speed=float(value("launch_speed").item()), **common)
    if scheme == "two_step":
        return TwoStep(cap_speed=float(value("launch_cap_speed").item()),
                       bullet_speed=float(value("launch_bullet_speed").item()),
                       ignition_length=float(value("launch_ignition_length").item()), **common)
    raise InputError(f"equivalent_case: unknown launch_scheme {scheme!r} (one_step, two_step)")


def equivalent_case(case, grid: float):
    """``case`` on the equivalent net of ``grid`` [m] (:func:`equivalent_net`):
    the same launch, scene, solver, output and contact; the material's
    damping ratio scaled by h0 / h. Works on a case built in Python (design
    net and launch) and on one read from a namelist (``Case.from_namelist``:
    the launched net, whose launch is rebuilt from the mesh's attributes).
    Warns (AccuracyWarning) in a scene with air, whose drag is not
    equivalent (module doc)."""
    from .case import Case

    if not isinstance(case, Case):
        raise InputError(f"equivalent_case: case must be a pynet.Case, got {type(case).__name__}")
    design = _design(case.mesh, "equivalent_case")
    reference = _reference(case.mesh, case.material)
    if case.launch is not None:
        launch = case.launch
    elif "launch_scheme" in case.mesh.attributes:
        launch = _launch_of(case.mesh)
    else:
        raise InputError("equivalent_case: the case has no launch, and its net none recorded; an equivalent "
                         "net changes the nodes, so a case of hand-placed nodes and triggers has none")
    coarse = _equivalent(design, reference, case.material, grid)
    if case.scene.kind == "ground":
        h0, h = reference[0], float(coarse.attributes["grid"])
        warnings.warn(f"equivalent_case: air drag is not equivalent: at grid {h:.3g} m the net has "
                      f"{math.sqrt(h0 / h):.3g} of the {h0:.3g} m net's drag per unit area (docs/fidelity.md)",
                      AccuracyWarning, stacklevel=2)
    return case.replace(mesh=coarse, launch=launch, triggers=(), material=coarse.material)
