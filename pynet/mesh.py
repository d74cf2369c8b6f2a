"""Nets as arrays and their NetCDF mesh file.

A :class:`Mesh` holds nodes (initial state, point masses, hold groups) and
tether elements (geometry, optionally per-element material). It is what the
Fortran core reads from a mesh file; any mesh a user brings fits here.
Python arrays are ``(n_node, 3)``; node indices count from 0 everywhere,
in memory and in files.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from . import _core, _validate
from .schema import key as _schema_key
from .exceptions import InputError, OutputError

__all__ = ["Mesh", "Material", "KEVLAR_49", "write_mesh", "read_mesh",
           "HOLD_FREE", "HOLD_FIXED", "HOLD_STOWED"]

#: node_hold_group values (k > 0: held until trigger k fires)
HOLD_FREE, HOLD_FIXED, HOLD_STOWED = 0, -1, -2


@dataclass(frozen=True)
class Material:
    """Tether material.

    The damping ratio's default 0.1 is our assumption: the paper fits it to a
    ball-falling test (its S2) that we do not have.
    """

    #: density [kg/m^3] (the defaults are &tether's, from pynet/schema.py)
    density: float = _schema_key("tether", "density").default
    #: Young's modulus, used in the damping term and as c1 when no polynomial is given [Pa]
    modulus: float = _schema_key("tether", "modulus").default
    #: damping ratio zeta of each element, relative to its own mass [-]
    damping_ratio: float = _schema_key("tether", "damping_ratio").default
    #: stress polynomial c1..c4 [Pa]; None = linear, c1 = modulus
    stress_coefficients: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        # types and lengths here; ranges where they matter (rhombic_net, the core), so that a
        # Case of an out-of-range material is refused by the core's message, as from a file
        for name, unit in (("density", "kg/m^3"), ("modulus", "Pa"), ("damping_ratio", "")):
            object.__setattr__(self, name, _validate.real("material", name, getattr(self, name), unit=unit))
        if self.stress_coefficients is not None:
            object.__setattr__(self, "stress_coefficients", _validate.vector(
                "material", "stress_coefficients", self.stress_coefficients, 4, "Pa"))

    def coefficients(self) -> np.ndarray:
        if self.stress_coefficients is None:
            return np.array([self.modulus, 0.0, 0.0, 0.0])
        return np.asarray(self.stress_coefficients, dtype=float)


#: Kevlar 49 as in the paper (§4.4): 1440 kg/m^3, 200 GPa
KEVLAR_49 = Material()


def _array(name, value, shape, dtype=float):
    """A mesh array of ``shape``: reals refuse complex values, integers refuse 0.5."""
    if dtype is float:
        return _validate.real_array("mesh", name, value, shape)
    return _validate.integer_array("mesh", name, value, shape)


def _per_element(name, value, shape):
    """A per-element array of ``shape`` (m,) or (m, k); a single number (or, for
    (m, k), one row of k) stands for every element. Any other shape is refused
    by name, not left to a numpy broadcast error."""
    array = _validate.real_array("mesh", name, value)
    if array.shape == shape:
        return array
    if array.ndim == 0 or (len(shape) == 2 and array.shape == shape[1:]):
        return np.array(np.broadcast_to(array, shape))
    one = "a single number" if len(shape) == 1 else f"one row of {shape[1]}"
    raise InputError(f"mesh: {name} has shape {array.shape}, expected {shape} (one per element) or {one}")


@dataclass
class Mesh:
    """Nodes and tether elements of a net.

    Per-element material arrays left as None take the case's tether material.
    """

    #: initial node positions [m], (n, 3)
    position: np.ndarray
    #: end nodes of each element, 0-based, (m, 2)
    element_nodes: np.ndarray
    #: rest length of each element [m], (m,)
    rest_length: np.ndarray
    #: tether diameter of each element [m], (m,)
    diameter: np.ndarray
    #: initial node velocities [m/s], (n, 3); default 0
    velocity: np.ndarray | None = None
    #: point mass on each node (bullets, cap) [kg], (n,); default 0
    point_mass: np.ndarray | None = None
    #: bluff-body drag area Cd*A of each node [m^2], (n,); default 0
    drag_area: np.ndarray | None = None
    #: 0 free, k > 0 held until trigger k fires, -1 held for the whole run,
    #: -2 stowed (free, supported against gravity until one of its elements goes taut); default 0
    hold_group: np.ndarray | None = None
    #: velocity set on a held node when its trigger fires [m/s], (n, 3); default 0
    release_velocity: np.ndarray | None = None
    #: optional per-element material [kg/m^3], [Pa], [Pa] (m, 4), [-]
    density: np.ndarray | None = None
    modulus: np.ndarray | None = None
    stress_coefficients: np.ndarray | None = None
    damping_ratio: np.ndarray | None = None
    #: the tether material the net was built for (rhombic_net sizes its tethers
    #: for it): a Case of this mesh runs it unless given another; None = the case's
    material: Material | None = None
    #: free-form description carried into files
    attributes: dict = field(default_factory=dict)

    def __post_init__(self):
        self.position = _array("position", self.position, None)
        if self.position.ndim != 2 or self.position.shape[1] != 3 or len(self.position) < 1:
            raise InputError(f"mesh: position must have shape (n_node, 3) with n_node >= 1, "
                             f"got {self.position.shape}")
        n = len(self.position)
        self.element_nodes = _array("element_nodes", self.element_nodes, None, dtype=np.int64)
        if self.element_nodes.size == 0:
            self.element_nodes = self.element_nodes.reshape(0, 2)
        if self.element_nodes.ndim != 2 or self.element_nodes.shape[1] != 2:
            raise InputError(f"mesh: element_nodes must have shape (n_element, 2), got "
                             f"{self.element_nodes.shape}")
        m = len(self.element_nodes)
        self.rest_length = _per_element("rest_length", self.rest_length, (m,))
        self.diameter = _per_element("diameter", self.diameter, (m,))
        self.velocity = _array("velocity", np.zeros((n, 3)) if self.velocity is None else self.velocity, (n, 3))
        self.point_mass = _array("point_mass", np.zeros(n) if self.point_mass is None else self.point_mass, (n,))
        self.drag_area = _array("drag_area", np.zeros(n) if self.drag_area is None else self.drag_area, (n,))
        self.hold_group = _array("hold_group", np.zeros(n) if self.hold_group is None else self.hold_group,
                                 (n,), dtype=np.int64)
        self.release_velocity = _array(
            "release_velocity", np.zeros((n, 3)) if self.release_velocity is None else self.release_velocity,
            (n, 3))
        for name, shape in (("density", (m,)), ("modulus", (m,)), ("damping_ratio", (m,)),
                            ("stress_coefficients", (m, 4))):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, _per_element(name, value, shape))
        if self.material is not None and not isinstance(self.material, Material):
            raise InputError(f"mesh: material must be a pynet.Material or None, got {type(self.material).__name__}")
        self.validate()

    @property
    def n_node(self) -> int:
        return len(self.position)

    @property
    def n_element(self) -> int:
        return len(self.element_nodes)

    def validate(self) -> None:
        """Raise InputError naming the first bad array (the Fortran core checks again)."""
        n, m = self.n_node, self.n_element
        for name in ("position", "velocity", "release_velocity", "point_mass", "drag_area",
                     "rest_length", "diameter", "density", "modulus", "stress_coefficients",
                     "damping_ratio"):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(value)):
                bad = int(np.flatnonzero(~np.isfinite(np.asarray(value).ravel()))[0])
                raise InputError(f"mesh: {name} holds a NaN or infinite value (flat entry {bad})")
        for name in ("rest_length", "diameter", "density", "modulus"):
            value = getattr(self, name)
            if value is not None and np.any(value <= 0):
                bad = int(np.flatnonzero(value <= 0)[0])
                raise InputError(f"mesh: {name} must be > 0, got {value[bad]!r} at element {bad}")
        for name in ("point_mass", "drag_area", "damping_ratio"):
            value = getattr(self, name)
            if value is not None and np.any(value < 0):
                bad = int(np.flatnonzero(value < 0)[0])
                raise InputError(f"mesh: {name} must be >= 0, got {value[bad]!r} at entry {bad}")
        if m and (self.element_nodes.min() < 0 or self.element_nodes.max() >= n):
            bad = int(np.flatnonzero((self.element_nodes < 0).any(1) | (self.element_nodes >= n).any(1))[0])
            raise InputError(f"mesh: element {bad} points to node {self.element_nodes[bad].tolist()}, "
                             f"but nodes are 0 to {n - 1}")
        if m and np.any(self.element_nodes[:, 0] == self.element_nodes[:, 1]):
            bad = int(np.flatnonzero(self.element_nodes[:, 0] == self.element_nodes[:, 1])[0])
            raise InputError(f"mesh: element {bad} joins node {self.element_nodes[bad, 0]} to itself")
        if np.any(self.hold_group < HOLD_STOWED):
            raise InputError("mesh: hold_group must be >= -2 (-2 stowed, -1 fixed, 0 free, "
                             "k > 0 held until trigger k)")
        held = (self.hold_group != HOLD_FREE) & (self.hold_group != HOLD_STOWED)
        if np.any(held & np.any(self.velocity != 0, axis=1)):
            bad = int(np.flatnonzero(held & np.any(self.velocity != 0, axis=1))[0])
            raise InputError(f"mesh: node {bad} is held (hold_group {self.hold_group[bad]}) so its velocity "
                             "must be 0")

    def total_tether_length(self) -> float:
        """Sum of rest lengths [m]."""
        return float(self.rest_length.sum())

    def tether_mass(self, material: Material | None = None) -> float:
        """Mass of the tethers [kg]: per-element density where set, else that of
        ``material`` (default: the mesh's own material, else Kevlar 49)."""
        material = material or self.material or KEVLAR_49
        density = material.density if self.density is None else self.density
        return float(np.sum(density * math.pi / 4 * self.diameter**2 * self.rest_length))


_NODE_VARIABLES = {
    "node_position": ("position", ("node", "spatial"), "m", "initial node position"),
    "node_velocity": ("velocity", ("node", "spatial"), "m s-1", "initial node velocity"),
    "node_point_mass": ("point_mass", ("node",), "kg", "point mass on the node (bullet, cap)"),
    "node_drag_area": ("drag_area", ("node",), "m2", "bluff-body drag area Cd*A of the node"),
    "node_hold_group": ("hold_group", ("node",), "1",
                        "0 free; k > 0 held until trigger k fires; -1 held for the whole run; "
                        "-2 stowed, held until one of its elements goes taut"),
    "node_release_velocity": ("release_velocity", ("node", "spatial"), "m s-1",
                              "velocity set on a held node when its trigger fires"),
    "element_node": ("element_nodes", ("element", "end"), "1", "end nodes of each element, counted from 0"),
    "element_rest_length": ("rest_length", ("element",), "m", "element rest length"),
    "element_diameter": ("diameter", ("element",), "m", "tether diameter"),
    "element_density": ("density", ("element",), "kg m-3", "tether material density"),
    "element_modulus": ("modulus", ("element",), "Pa", "Young's modulus in the damping term"),
    "element_stress_coefficients": ("stress_coefficients", ("element", "coefficient"), "Pa",
                                    "stress polynomial sigma = c1 e + c2 e^2 + c3 e^3 + c4 e^4"),
    "element_damping_ratio": ("damping_ratio", ("element",), "1", "damping ratio zeta"),
}


def write_mesh(mesh: Mesh, path: str | os.PathLike) -> None:
    """Write the mesh file the Fortran core reads (schema: docs/namelist.md)."""
    import netCDF4

    path = os.fspath(path)
    with _core.NETCDF_LOCK, netCDF4.Dataset(path, "w", format="NETCDF4") as nc:  # netCDF is not thread-safe
        nc.Conventions = "CF-1.8"
        nc.title = "pynet mesh"
        nc.node_index_base = "0"
        for key, value in mesh.attributes.items():
            nc.setncattr(key, np.asarray(value) if isinstance(value, (list, tuple)) else value)
        nc.createDimension("node", mesh.n_node)
        nc.createDimension("element", mesh.n_element)
        nc.createDimension("spatial", 3)
        nc.createDimension("end", 2)
        nc.createDimension("coefficient", 4)
        for name, (attribute, dims, units, long_name) in _NODE_VARIABLES.items():
            value = getattr(mesh, attribute)
            if value is None:
                continue
            dtype = "i4" if np.issubdtype(np.asarray(value).dtype, np.integer) else "f8"
            variable = nc.createVariable(name, dtype, dims)
            variable.units = units
            variable.long_name = long_name
            variable[...] = value


def read_mesh(path: str | os.PathLike) -> Mesh:
    """Read a mesh file written by :func:`write_mesh` (or by hand, same schema)."""
    import netCDF4

    path = os.fspath(path)
    if not os.path.exists(path):
        raise OutputError(f"mesh: file '{path}' does not exist")
    with _core.NETCDF_LOCK:  # netCDF is not thread-safe
        try:
            nc = netCDF4.Dataset(path, "r")
        except OSError as exc:
            raise OutputError(f"mesh: cannot read '{path}' as NetCDF: {exc}") from None
        values, attributes = _read_mesh_variables(nc, path)
    return Mesh(attributes=attributes, **values)


def _read_mesh_variables(nc, path):
    with nc:
        values = {}
        for name, (attribute, _, _, _) in _NODE_VARIABLES.items():
            if name in nc.variables:
                values[attribute] = np.asarray(nc.variables[name][...])
        missing = [n for n in ("node_position", "element_node", "element_rest_length", "element_diameter")
                   if _NODE_VARIABLES[n][0] not in values]
        if missing:
            raise OutputError(f"mesh: file '{path}' has no variable '{missing[0]}'")
        attributes = {k: nc.getncattr(k) for k in nc.ncattrs()
                      if k not in ("Conventions", "title", "node_index_base")}
    return values, attributes

