"""A case: a mesh, a scene, a tether material, triggers, solver and output
options; written as the namelist + mesh file pair that the Fortran core runs,
from Python in-process or by the ``pynet-run`` executable.
"""

from __future__ import annotations

import os
import tempfile
import unicodedata
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import f90nml
import numpy as np

from . import _core, _validate
from .dataset import open_dataset
from .exceptions import InputError, PynetError, SolverError
from .mesh import KEVLAR_49, Material, Mesh, read_mesh, write_mesh

__all__ = ["Scene", "Trigger", "Solver", "Output", "Case", "STANDARD_GRAVITY", "EARTH_MU"]

STANDARD_GRAVITY = 9.80665
EARTH_MU = 3.986004418e14
#: most triggers a namelist holds (fortran/io/pynet_case.f90)
MAX_TRIGGERS = 16
#: the integrators of &solver method (fortran/core/pynet_integrator.f90, method_names)
METHODS = ("dopri5", "dop853", "rosenbrock", "verlet")


@dataclass(frozen=True)
class Scene:
    """Which forces act. ``vacuum``: none; ``ground``: uniform gravity and air;
    ``orbit``: central gravity relative to a circular reference orbit."""

    kind: str = "vacuum"
    #: uniform gravity (ground) [m/s^2]
    gravity: tuple[float, float, float] = (0.0, 0.0, -STANDARD_GRAVITY)
    #: air density (ground); 0 switches air off [kg/m^3]
    air_density: float = 1.225
    #: wind velocity (ground) [m/s]
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: gravitational parameter (orbit) [m^3/s^2]
    mu: float = EARTH_MU
    #: radius of the circular reference orbit (orbit) [m]
    orbit_radius: float = 6378137.0 + 500.0e3

    def __post_init__(self):
        if self.kind not in ("vacuum", "ground", "orbit"):
            raise InputError(f"scene: kind must be 'vacuum', 'ground' or 'orbit', got {self.kind!r}")
        # a short vector would be padded from the defaults by the namelist
        # reader: refuse it here, where the mistake was made (ranges: the core)
        object.__setattr__(self, "gravity", _validate.vector("scene", "gravity", self.gravity, 3, "m/s^2"))
        object.__setattr__(self, "wind", _validate.vector("scene", "wind", self.wind, 3, "m/s"))
        for name, unit in (("air_density", "kg/m^3"), ("mu", "m^3/s^2"), ("orbit_radius", "m")):
            object.__setattr__(self, name, _validate.real("scene", name, getattr(self, name), unit=unit))


@dataclass(frozen=True)
class Trigger:
    """Fires when ``node`` has moved ``distance`` [m] along ``axis`` from its
    initial position; releases the nodes whose hold_group is its number (1-based
    position in Case.triggers)."""

    node: int
    distance: float
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self):
        # 1.5 must not become node 1, nor (1, 0) the axis (1, 0, 1) (ranges: Case and the core)
        object.__setattr__(self, "node", _validate.integer("trigger", "node", self.node))
        object.__setattr__(self, "distance", _validate.real("trigger", "distance", self.distance, unit="m"))
        object.__setattr__(self, "axis", _validate.vector("trigger", "axis", self.axis, 3))


@dataclass(frozen=True)
class Solver:
    """Integrator and step-size controller knobs (docs/namelist.md, &solver)."""

    method: str = "dopri5"
    rtol: float = 1.0e-6
    atol: float = 1.0e-6
    safety: float = 0.9
    fac_min: float = 0.2
    fac_max: float = 10.0
    beta: float = 0.04
    h_init: float = 0.0
    h_max: float = 0.0
    max_steps: int = 10_000_000
    #: absolute tolerance of the energy quadratures [J]; 0 = rtol x initial kinetic + elastic energy (>= 1 J)
    energy_atol: float = 0.0

    def __post_init__(self):
        if self.method not in METHODS:
            names = ", ".join(repr(name) for name in METHODS[:-1]) + f" or {METHODS[-1]!r}"
            raise InputError(f"solver: method must be {names}, got {self.method!r}")


@dataclass(frozen=True)
class Output:
    """What is written and when (docs/namelist.md, &output)."""

    t_end: float = 1.0
    interval: float = 0.01
    write_velocity: bool = True
    write_tension: bool = True
    file: str = "pynet.nc"
    overwrite: bool = False


#: keys of each namelist group and their type (fortran/io/pynet_case.f90)
_NAMELIST_KEYS = {
    "scene": {"kind": str, "gravity": (float, 3), "air_density": float, "wind": (float, 3), "mu": float,
              "orbit_radius": float},
    "mesh": {"file": str},
    "tether": {"density": float, "modulus": float, "damping_ratio": float, "stress_coefficients": (float, 4)},
    "launch": {"trigger_node": (int, None), "trigger_axis": (float, None), "trigger_distance": (float, None)},
    "solver": {"method": str, "rtol": float, "atol": float, "safety": float, "fac_min": float, "fac_max": float,
               "beta": float, "h_init": float, "h_max": float, "max_steps": int, "energy_atol": float},
    "output": {"file": str, "t_end": float, "interval": float, "write_velocity": bool, "write_tension": bool,
               "overwrite": bool},
}


def _typed(path, group, key, value):
    """A namelist value converted to the key's type, or InputError naming the key."""
    kind = _NAMELIST_KEYS[group][key]
    base, length = kind if isinstance(kind, tuple) else (kind, 0)

    def convert(item):
        if base is str:
            if not isinstance(item, str):
                raise TypeError
            return item.strip()
        if base is bool:
            if not isinstance(item, bool):
                raise TypeError
            return item
        if isinstance(item, (bool, str)) or item is None:
            raise TypeError
        if base is int and float(item) != int(item):
            raise TypeError
        return base(item)

    try:
        if length == 0:
            return convert(value)
        items = value if isinstance(value, list) else [value]
        converted = [convert(v) for v in items if v is not None]
        if length and len(converted) != length:
            raise TypeError
        return tuple(converted) if length else converted
    except (TypeError, ValueError):
        expected = {str: "a string", bool: "a logical", int: "an integer", float: "a real"}[base]
        if length:
            expected = f"{length} reals"
        raise InputError(f"namelist file '{path}', group &{group}: cannot read the value of '{key}' "
                         f"({value!r}): expected {expected}") from None


class _VerbatimNamelist(f90nml.Namelist):
    """f90nml writes strings with repr(), which turns a character that is not
    printable (a no-break space in a pasted file name) into an escape such as
    \\xa0 that Fortran reads as four characters: write strings as they are,
    quotes doubled the Fortran way."""

    def _f90str(self, value):
        return "'" + str(value).replace("'", "''") + "'"


def _group(obj, exclude=()) -> list[tuple[str, object]]:
    pairs = []
    for f in fields(obj):
        if f.name in exclude:
            continue
        value = getattr(obj, f.name)
        if isinstance(value, tuple):
            value = [float(v) for v in value]
        elif isinstance(value, (np.floating, np.integer)):
            value = value.item()
        pairs.append((f.name, value))
    return pairs


def _without_temporary_files(message: str, folder: str) -> str:
    """A core message about the case files Case.run wrote into ``folder`` (gone
    once the run is over), naming what they hold instead."""
    folder = os.fspath(folder)
    for name, meaning in (("case.nml", "the case's namelist (Case.to_namelist)"),
                          ("case_mesh.nc", "the case's mesh file (Case.mesh, written by write_mesh)")):
        path = os.path.join(folder, name)
        message = message.replace(f"namelist file '{path}'", meaning).replace(f"'{path}'", meaning)
        message = message.replace(path, meaning)
    return message.replace(folder, "the case's temporary folder")


def _file_name(method: str, path) -> str:
    """A file name as str: a str, an os.PathLike or bytes (decoded as the file
    system does), so that the core and the reader see the same file."""
    if not isinstance(path, (str, bytes, os.PathLike)):
        raise InputError(f"case: {method}'s path must be a str, os.PathLike or bytes file name, "
                         f"got {type(path).__name__}")
    return os.fsdecode(path)


@dataclass
class Case:
    """Everything one run needs.

    ``Case(net, launch, scene=...)``: with a ``launch`` (pynet.one_step or
    pynet.two_step), ``net`` is the flat design net and the case's ``mesh`` and
    ``triggers`` are the launch's initial state of it (``design_net`` keeps the
    flat net). Without, ``mesh`` is run as given.
    """

    mesh: Mesh
    launch: object | None = None
    scene: Scene | str = field(default_factory=Scene)
    #: None: the mesh's own material (the one rhombic_net sized it for), else Kevlar 49
    material: Material | None = None
    triggers: tuple[Trigger, ...] = ()
    solver: Solver = field(default_factory=Solver)
    output: Output = field(default_factory=Output)

    def __post_init__(self):
        if not isinstance(self.triggers, (str, bytes)):
            try:
                self.triggers = tuple(self.triggers)
            except TypeError:
                pass  # _check_types names it
        self._check_types()
        if isinstance(self.scene, str):
            self.scene = Scene(kind=self.scene)
        if self.material is None:
            self.material = self.mesh.material or KEVLAR_49
        self.design_net = self.mesh
        if self.launch is not None:
            if self.triggers:
                raise InputError("case: give triggers or a launch, not both (the launch makes its own)")
            self.mesh, self.triggers = self.launch.apply(self.mesh)
        if len(self.triggers) > MAX_TRIGGERS:
            raise InputError(f"launch: at most {MAX_TRIGGERS} triggers, got {len(self.triggers)}")
        for k, trigger in enumerate(self.triggers, start=1):
            if not 0 <= int(trigger.node) < self.mesh.n_node:
                raise InputError(f"launch: trigger {k} watches node {trigger.node}, "
                                 f"but nodes are 0 to {self.mesh.n_node - 1}")
        if self.mesh.hold_group.max(initial=0) > len(self.triggers):
            raise InputError(f"mesh: hold_group reaches {self.mesh.hold_group.max()}, but only "
                             f"{len(self.triggers)} triggers are defined")

    def _check_types(self) -> None:
        """Each field is what it must be: Case('net.nc') says how to read a file
        instead of failing later on an attribute a string does not have."""
        if not isinstance(self.mesh, Mesh):
            hint = ""
            if isinstance(self.mesh, (str, bytes, os.PathLike)):
                hint = (" (a mesh file: pynet.read_mesh(path); a case file: pynet.Case.from_namelist(path); "
                        "a trajectory: pynet.open_dataset(path))")
            raise InputError(f"case: mesh must be a pynet.Mesh, got {type(self.mesh).__name__}{hint}")
        if self.launch is not None and not callable(getattr(self.launch, "apply", None)):
            raise InputError(f"case: launch must be None or a launch (pynet.one_step, pynet.two_step), "
                             f"got {type(self.launch).__name__}")
        expected = {"scene": (Scene, str), "material": (Material, type(None)), "solver": (Solver,),
                    "output": (Output,)}
        for name, types in expected.items():
            if not isinstance(getattr(self, name), types):
                names = " or ".join("None" if t is type(None) else "a str" if t is str else f"a pynet.{t.__name__}"
                                    for t in types)
                raise InputError(f"case: {name} must be {names}, got {type(getattr(self, name)).__name__}")
        if not isinstance(self.triggers, tuple) or not all(isinstance(t, Trigger) for t in self.triggers):
            raise InputError("case: triggers must be a sequence of pynet.Trigger")

    # ------------------------------------------------------------------ files
    def to_namelist(self, mesh_file: str = "mesh.nc"):
        """The case's namelist as an f90nml.Namelist (groups in a fixed order)."""
        material = self.material
        launch = []
        if self.triggers:
            launch = [("trigger_node", [int(t.node) for t in self.triggers]),
                      ("trigger_axis", [float(a) for t in self.triggers for a in t.axis]),
                      ("trigger_distance", [float(t.distance) for t in self.triggers])]
        groups = [
            ("scene", _group(self.scene)),
            ("mesh", [("file", mesh_file)]),
            ("tether", [("density", float(material.density)), ("modulus", float(material.modulus)),
                        ("damping_ratio", float(material.damping_ratio)),
                        ("stress_coefficients", [float(c) for c in material.coefficients()])]),
            ("launch", launch),
            ("solver", _group(self.solver)),
            ("output", _group(self.output)),
        ]
        for name, pairs in groups:
            for key, value in pairs:
                if isinstance(value, str) and any(unicodedata.category(c) == "Cc" for c in value):
                    raise InputError(f"{name}: {key} must not contain control characters (a namelist "
                                     f"string is one line), got {value!r}")
        return _VerbatimNamelist([(name, _VerbatimNamelist(pairs)) for name, pairs in groups])

    def write(self, folder: str | os.PathLike, name: str = "case") -> Path:
        """Write ``<name>.nml`` and ``<name>_mesh.nc`` into ``folder``; return the namelist path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        mesh_file = f"{name}_mesh.nc"
        write_mesh(self.mesh, folder / mesh_file)
        path = folder / f"{name}.nml"
        self.to_namelist(mesh_file).write(path, force=True)
        return path

    @classmethod
    def from_namelist(cls, path: str | os.PathLike) -> "Case":
        """Read a case file and its mesh file (the executable's input) into a Case.

        The same checks as the executable: unknown groups or keys, a group
        given twice and values of the wrong type raise InputError naming them.
        """
        path = Path(path)
        if not path.is_file():
            raise InputError(f"cannot open namelist file '{path}'")
        try:
            nml = f90nml.read(path)
        except Exception as exc:  # f90nml raises plain ValueError/IndexError on bad syntax
            raise InputError(f"namelist file '{path}': cannot parse: {exc}") from None
        groups = {}
        for name, group in nml.items():
            if name not in _NAMELIST_KEYS:
                raise InputError(f"namelist file '{path}': unknown group &{name}; groups are "
                                 + ", ".join(f"&{g}" for g in _NAMELIST_KEYS))
            if name in groups:
                raise InputError(f"namelist file '{path}': group &{name} appears twice")
            unknown = set(group) - set(_NAMELIST_KEYS[name])
            if unknown:
                raise InputError(f"namelist file '{path}', group &{name}: unknown key '{sorted(unknown)[0]}'; "
                                 f"the keys of &{name} are: {' '.join(_NAMELIST_KEYS[name])}")
            groups[name] = {key: _typed(path, name, key, value) for key, value in group.items()}

        scene = Scene(**groups.get("scene", {}))
        solver = Solver(**groups.get("solver", {}))
        output = Output(**groups.get("output", {}))
        tether = dict(groups.get("tether", {}))
        coefficients = tether.pop("stress_coefficients", None)
        if coefficients is not None and not any(coefficients):
            coefficients = None
        material = Material(stress_coefficients=None if coefficients is None else tuple(coefficients), **tether)
        mesh_file = groups.get("mesh", {}).get("file")
        if not mesh_file:
            raise InputError("mesh: file must name the mesh NetCDF file")
        mesh = read_mesh(path.parent / mesh_file)
        launch = groups.get("launch", {})
        triggers = ()
        if "trigger_node" in launch:
            nodes = [n for n in np.atleast_1d(launch["trigger_node"]) if n is not None and n >= 0]
            axes = np.asarray(launch.get("trigger_axis", [0.0, 0.0, 1.0] * len(nodes)), dtype=float).reshape(-1)
            if axes.size < 3 * len(nodes):
                axes = np.concatenate([axes, np.tile([0.0, 0.0, 1.0], len(nodes))])[: 3 * len(nodes)]
            axes = axes[: 3 * len(nodes)].reshape(len(nodes), 3)
            distances = np.atleast_1d(launch.get("trigger_distance", [0.0] * len(nodes)))
            triggers = tuple(Trigger(int(n), float(d), tuple(float(v) for v in a))
                             for n, d, a in zip(nodes, distances, axes))
        return cls(mesh=mesh, scene=scene, material=material, triggers=triggers, solver=solver, output=output)

    # -------------------------------------------------------------------- run
    def run(self, path: str | os.PathLike | None = None, *, overwrite: bool = False,
            progress: bool = False):
        """Run in-process and return the trajectory as an xarray.Dataset.

        With ``path`` the NetCDF file is written there and opened lazily;
        without, it goes to a temporary file that is loaded into memory and
        removed. A failed run raises SolverError, whose ``path`` is the kept
        partial file. Ctrl-C closes the file and raises KeyboardInterrupt.
        """
        keep = path is not None
        if path is None:
            handle, path = tempfile.mkstemp(prefix="pynet-", suffix=".nc")
            os.close(handle)
            os.unlink(path)
        path = _file_name("run", path)
        # the core writes under a temporary name and renames once the file is
        # valid: a refused run leaves an older file of that name as it was
        with tempfile.TemporaryDirectory(prefix="pynet-case-") as folder:
            namelist = self.write(folder)
            try:
                _core.run_namelist(namelist, path, overwrite=overwrite, progress=progress)
            except PynetError as error:
                # the message must not send the user to files deleted with the folder
                error.args = (_without_temporary_files(str(error), folder),)
                if isinstance(error, SolverError):
                    error.path = path
                raise
        dataset = open_dataset(path)
        if not keep:
            dataset.load()
            dataset.close()
            os.unlink(path)
        return dataset

    def session(self, folder: str | os.PathLike, path: str | os.PathLike | None = None,
                overwrite: bool = True) -> _core.Session:
        """An open run handle (for stepping record by record, or evaluating the RHS)."""
        namelist = self.write(folder)
        return _core.Session(namelist, _file_name("session", path or Path(folder) / "session.nc"), overwrite)

    def replace(self, **changes) -> "Case":
        """A copy with some fields changed; with a launch, applied again to the design net."""
        if self.launch is not None:
            changes.setdefault("mesh", self.design_net)
            changes.setdefault("triggers", ())
        return replace(self, **changes)
