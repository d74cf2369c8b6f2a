"""A case: a mesh, a scene, a tether material, triggers, solver and output
options; written as the namelist + mesh file pair that the Fortran core runs,
from Python in-process or by the ``pynet-run`` executable.
"""

from __future__ import annotations

import os
import tempfile
import unicodedata
from dataclasses import dataclass, field, fields, make_dataclass, replace
from pathlib import Path

import f90nml
import numpy as np

from . import _core, _validate, schema
from .dataset import open_dataset
from .exceptions import InputError, PynetError, SolverError
from .mesh import KEVLAR_49, Material, Mesh, read_mesh, write_mesh

__all__ = ["Scene", "Trigger", "Solver", "Output", "Contact", "Case", "STANDARD_GRAVITY", "EARTH_MU"]

STANDARD_GRAVITY = -schema.key("scene", "gravity").default[2]
EARTH_MU = schema.key("scene", "mu").default
#: most triggers a namelist holds
MAX_TRIGGERS = schema.MAX_TRIGGERS
#: the integrators of &solver method
METHODS = schema.key("solver", "method").choices

_PYTHON_TYPES = {"real": float, "integer": int, "logical": bool, "string": str}


def _choice_words(choices) -> str:
    quoted = [repr(c) for c in choices]
    return ", ".join(quoted[:-1]) + f" or {quoted[-1]}" if len(quoted) > 1 else quoted[0]


def _field_value(group: str, key: schema.Key, value):
    """A field's value as given, except what a namelist cannot carry
    faithfully: a vector must have its length (a short one would be padded by
    the namelist read) and a string one of its choices, refused here, where
    the mistake is made. Types and ranges are the Fortran reader's
    (Case.check, Case.run), with its messages."""
    if key.length:
        return _validate.vector(group, key.name, value, key.length, "" if key.units == "-" else key.units)
    if key.choices and value not in key.choices:
        raise InputError(f"{group}: {key.name} must be {_choice_words(key.choices)}, got {value!r}")
    return value


def _options_class(group_name: str, class_name: str, doc: str, omit=()):
    """A frozen dataclass with one field per key of a schema group, at the
    key's default; the first field may be given by position, the rest by name."""
    group = schema.group(group_name)
    keys = [k for k in group.keys if k.name not in omit]
    specs = []
    for position, key in enumerate(keys):
        kind = tuple if key.length else _PYTHON_TYPES[key.type]
        specs.append((key.name, kind, field(default=key.default, kw_only=position > 0)))

    def __post_init__(self):
        for key in keys:
            object.__setattr__(self, key.name, _field_value(group_name, key, getattr(self, key.name)))

    lines = [doc, "", f"Fields (docs/namelist.md, &{group_name}):", ""]
    for key in keys:
        units = "" if key.units == "-" else f" [{key.units}]"
        lines.append(f"- ``{key.name}`` = {schema.value_text(key.default, key.type)}{units}: {key.meaning}")
    made = make_dataclass(class_name, specs, frozen=True, namespace={"__post_init__": __post_init__,
                                                                     "__doc__": "\n".join(lines)})
    made.__module__ = __name__
    return made


Scene = _options_class("scene", "Scene", "Which forces act. ``vacuum``: none; ``ground``: uniform gravity and "
                       "air; ``orbit``: central gravity relative to a circular reference orbit.")
Solver = _options_class("solver", "Solver", "Integrator and step-size controller knobs.")
Output = _options_class("output", "Output", "What is written and when.")
Contact = _options_class("contact", "Contact", "Self-contact between the tether elements (Case(contact=...)).")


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
    """Everything one run needs, kept as given.

    ``Case(net, launch, scene=...)``: with a ``launch`` (pynet.one_step or
    pynet.two_step), ``mesh`` is the flat design net and stays so; the state a
    run starts from (stowed positions, bullets, velocities, held nodes, the
    launch's triggers) is computed from it when needed: ``initial_state()``,
    ``initial_mesh``, ``initial_triggers``. Without a launch, ``mesh`` and
    ``triggers`` are run as given. ``dataclasses.replace`` (or
    ``Case.replace``) of any field gives a consistent case.
    """

    mesh: Mesh
    launch: object | None = None
    scene: Scene | str = field(default_factory=Scene)
    #: None: the mesh's own material (the one rhombic_net sized it for), else Kevlar 49
    material: Material | None = None
    triggers: tuple[Trigger, ...] = ()
    solver: Solver = field(default_factory=Solver)
    output: Output = field(default_factory=Output)
    #: None: no &contact group (the schema's defaults: contact off)
    contact: Contact | None = None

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
        if self.launch is not None and self.triggers:
            raise InputError("case: give triggers or a launch, not both (the launch makes its own)")
        # the launch is applied here only to refuse a case that cannot run
        # where it was made; the state is not kept (initial_state computes it)
        mesh, triggers = self.initial_state()
        if len(triggers) > MAX_TRIGGERS:
            raise InputError(f"launch: at most {MAX_TRIGGERS} triggers, got {len(triggers)}")
        for k, trigger in enumerate(triggers, start=1):
            if not 0 <= int(trigger.node) < mesh.n_node:
                raise InputError(f"launch: trigger {k} watches node {trigger.node}, "
                                 f"but nodes are 0 to {mesh.n_node - 1}")
        if mesh.hold_group.max(initial=0) > len(triggers):
            raise InputError(f"mesh: hold_group reaches {mesh.hold_group.max()}, but only "
                             f"{len(triggers)} triggers are defined")

    def initial_state(self) -> tuple[Mesh, tuple[Trigger, ...]]:
        """The mesh and triggers a run starts from: the launch applied to the
        design net, or, without a launch, ``mesh`` and ``triggers`` as given."""
        if self.launch is None:
            return self.mesh, self.triggers
        return self.launch.apply(self.mesh)

    @property
    def initial_mesh(self) -> Mesh:
        """The mesh a run starts from (initial_state)."""
        return self.initial_state()[0]

    @property
    def initial_triggers(self) -> tuple[Trigger, ...]:
        """The triggers of the run (initial_state): the launch's, or those given."""
        return self.initial_state()[1]

    @property
    def design_net(self) -> Mesh:
        """The net as given (with a launch, the flat design net): ``mesh``."""
        return self.mesh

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
                    "output": (Output,), "contact": (Contact, type(None))}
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
        triggers = self.initial_triggers
        if triggers:
            launch = [("trigger_node", [int(t.node) for t in triggers]),
                      ("trigger_axis", [float(a) for t in triggers for a in t.axis]),
                      ("trigger_distance", [float(t.distance) for t in triggers])]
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
        if self.contact is not None:
            groups.append(("contact", _group(self.contact)))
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
        write_mesh(self.initial_mesh, folder / mesh_file)
        path = folder / f"{name}.nml"
        self.to_namelist(mesh_file).write(path, force=True)
        return path

    @classmethod
    def from_namelist(cls, path: str | os.PathLike) -> "Case":
        """Read a case file and its mesh file (the executable's input) into a Case.

        The Fortran reader reads and checks it (pynet._core.check_case), as a
        run would: unknown groups or keys, a group given twice, values of the
        wrong type or out of range, an unreadable mesh file raise naming them
        (the model is not built: Case.check and Case.run do that). The Case is
        built from the effective namelist it returns (every key in effect).
        """
        path = _file_name("from_namelist", path)
        # read, not built: a case that is read back need not be runnable yet
        effective = f90nml.reads(_core.check_case(path, build=False))
        groups = {name: dict(group) for name, group in effective.items()}

        scene = Scene(**groups["scene"])
        solver = Solver(**groups["solver"])
        output = Output(**groups["output"])
        contact = Contact(**groups["contact"])
        tether = groups["tether"]
        coefficients = tuple(float(c) for c in tether.pop("stress_coefficients"))
        if coefficients == (float(tether["modulus"]), 0.0, 0.0, 0.0):
            coefficients = None  # the linear law in the modulus, as Material leaves it
        material = Material(stress_coefficients=coefficients, **tether)
        mesh = read_mesh(Path(path).parent / groups["mesh"]["file"])
        launch = groups.get("launch", {})
        triggers = ()
        if "trigger_node" in launch:
            nodes = np.atleast_1d(launch["trigger_node"])
            axes = np.asarray(launch["trigger_axis"], dtype=float).reshape(len(nodes), 3)
            distances = np.atleast_1d(launch["trigger_distance"])
            triggers = tuple(Trigger(int(n), float(d), tuple(float(v) for v in a))
                             for n, d, a in zip(nodes, distances, axes))
        return cls(mesh=mesh, scene=scene, material=material, triggers=triggers, solver=solver, output=output,
                   contact=None if contact == Contact() else contact)

    def check(self) -> str:
        """Check the case as a run would, without running it: the Fortran
        reader reads the files Case.write makes (ranges, the mesh, the model,
        the solver's knobs). Returns the effective namelist; raises InputError
        (or OutputError for an unreadable mesh) naming what is wrong."""
        with tempfile.TemporaryDirectory(prefix="pynet-case-") as folder:
            try:
                return _core.check_case(self.write(folder))
            except PynetError as error:
                error.args = (_without_temporary_files(str(error), folder),)
                raise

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
        """A copy with some fields changed (dataclasses.replace: the fields are as given)."""
        return replace(self, **changes)
