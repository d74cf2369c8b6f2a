"""Bad input and failed runs: clear errors from both doors, never a crash.

Every refusal is checked from the Python side (a typed exception whose
message names the parameter and, where there is one, the allowed range) and
from the executable (exit code 1, ``error: ...`` on stderr, no signal, no
core file). Inputs the Python classes refuse early are also written into the
files by hand, so that the Fortran core's own checks are exercised. The risky
ones run once more in a child interpreter, to prove that they raise rather
than crash the process. Runs that fail midway must say at what time and why,
and keep a valid NetCDF file of every record written before the failure.
"""

import json
import math
import os
import re
import subprocess
import sys

import netCDF4
import numpy as np
import pytest

import pynet
from tests.conftest import small_net  # the name pytest's importlib mode gives tests/conftest.py

EXE = pynet._core.executable()

# ----------------------------------------------------------------- builders


def mesh_arrays(**changes):
    """The arrays of a valid small net, with some replaced (for Mesh(**...))."""
    mesh = small_net()
    arrays = dict(position=mesh.position.copy(), element_nodes=mesh.element_nodes.copy(),
                  rest_length=mesh.rest_length.copy(), diameter=mesh.diameter.copy(),
                  velocity=mesh.velocity.copy(), point_mass=mesh.point_mass.copy())
    arrays.update(changes)
    return arrays


def base_case(mesh=None, **changes):
    """A valid two-record vacuum case with one trigger on the centre node (4)."""
    mesh = small_net() if mesh is None else mesh
    options = dict(triggers=(pynet.Trigger(node=4, distance=0.1),),
                   output=pynet.Output(t_end=0.02, interval=0.01))
    options.update(changes)
    return pynet.Case(mesh, **options)


def run_executable(*args, cwd):
    return subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=60)


def error_line(result):
    """The ``error: ...`` line of a failed executable run (its first stderr line)."""
    lines = result.stderr.splitlines()
    assert lines, f"nothing on stderr (exit code {result.returncode})"
    return lines[0]


def assert_executable_failed(result, cwd, *fragments):
    """Exit code 1 (not a signal), 'error: ...' naming every fragment, no core file."""
    assert result.returncode >= 0, f"killed by signal {-result.returncode}:\n{result.stderr}"
    assert result.returncode == 1, f"exit code {result.returncode}:\n{result.stderr}"
    line = error_line(result)
    assert line.startswith("error: "), result.stderr
    for fragment in fragments:
        assert fragment in line, f"{fragment!r} not in {line!r}"
    assert not [name for name in os.listdir(cwd) if name.startswith("core")], "core dump left behind"


def assert_names(error, *fragments):
    message = str(error)
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


def write_raw_mesh(path, position, element_nodes, rest_length, diameter, omit=(), **optional):
    """A mesh file written by hand with netCDF4 (schema of docs/namelist.md),
    bypassing every check of pynet.Mesh. ``optional`` maps more variable
    names to (dimensions, values); ``omit`` names variables to leave out."""
    position = np.asarray(position, dtype=float)
    element_nodes = np.asarray(element_nodes, dtype=np.int32).reshape(-1, 2)
    variables = {"node_position": (("node", "spatial"), position),
                 "element_node": (("element", "end"), element_nodes),
                 "element_rest_length": (("element",), rest_length),
                 "element_diameter": (("element",), diameter)}
    variables.update(optional)
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        nc.createDimension("node", len(position))
        nc.createDimension("element", len(element_nodes))
        nc.createDimension("spatial", 3)
        nc.createDimension("end", 2)
        nc.createDimension("coefficient", 4)
        for name, (dims, values) in variables.items():
            if name in omit:
                continue
            values = np.asarray(values)
            dtype = "i4" if np.issubdtype(values.dtype, np.integer) else "f8"
            nc.createVariable(name, dtype, dims)[...] = values


# ------------------------------------------------- the exception hierarchy


def test_exception_classes_are_typed():
    assert issubclass(pynet.InputError, ValueError)
    assert issubclass(pynet.OutputError, OSError)
    assert issubclass(pynet.SolverError, RuntimeError)
    for cls in (pynet.InputError, pynet.OutputError, pynet.SolverError):
        assert issubclass(cls, pynet.PynetError)


# ------------------------------------------- Python refuses a bad Mesh early

MESH_REFUSALS = {
    "negative point mass": (dict(point_mass=np.r_[0, 0, 0, -1.0, 0, 0, 0, 0, 0]), ("point_mass", ">= 0")),
    "zero rest length": (dict(rest_length=np.r_[1.0, 1.0, 0.0, np.ones(9)]), ("rest_length", "> 0")),
    "negative rest length": (dict(rest_length=-np.ones(12)), ("rest_length", "> 0")),
    "zero diameter": (dict(diameter=np.zeros(12)), ("diameter", "> 0")),
    "negative diameter": (dict(diameter=np.full(12, -1e-3)), ("diameter", "> 0")),
    "negative damping ratio": (dict(damping_ratio=np.full(12, -0.1)), ("damping_ratio", ">= 0")),
    "NaN position": (dict(position=np.where(np.arange(27).reshape(9, 3) == 7, np.nan,
                                            small_net().position)), ("position", "NaN")),
    "element to a missing node": (dict(element_nodes=np.r_[[[0, 99]], small_net().element_nodes[1:]]),
                                  ("element 0", "99", "0 to 8")),
    "element joining a node to itself": (dict(element_nodes=np.r_[[[3, 3]], small_net().element_nodes[1:]]),
                                         ("element 0", "node 3", "itself")),
    "held node with velocity": (dict(hold_group=np.r_[0, 1, 0, 0, 0, 0, 0, 0, 0],
                                     velocity=np.r_[[[0, 0, 0], [1.0, 0, 0]], np.zeros((7, 3))]),
                                ("node 1", "held", "velocity")),
}


@pytest.mark.parametrize("name", MESH_REFUSALS)
def test_python_mesh_refuses(name):
    changes, fragments = MESH_REFUSALS[name]
    with pytest.raises(pynet.InputError) as info:
        pynet.Mesh(**mesh_arrays(**changes))
    assert_names(info.value, "mesh", *fragments)


def test_python_case_refuses_trigger_node_out_of_range():
    with pytest.raises(pynet.InputError) as info:
        base_case(triggers=(pynet.Trigger(node=99, distance=0.1),))
    assert_names(info.value, "trigger", "99", "0 to 8")


def test_python_case_refuses_hold_group_without_trigger():
    mesh = pynet.Mesh(**mesh_arrays(hold_group=np.r_[0, 2, 0, 0, 0, 0, 0, 0, 0],
                                    velocity=np.zeros((9, 3))))
    with pytest.raises(pynet.InputError) as info:
        base_case(mesh)
    assert_names(info.value, "hold_group", "2", "1 trigger")


@pytest.mark.parametrize("kind", ["moon", "", "space"])
def test_python_refuses_unknown_scene_kind(kind):
    with pytest.raises(pynet.InputError) as info:
        pynet.Scene(kind=kind)
    assert_names(info.value, "kind", "'vacuum', 'ground' or 'orbit'")
    with pytest.raises(pynet.InputError):
        base_case(scene=kind)


def test_python_read_mesh_refuses_nan_positions(tmp_path):
    mesh = small_net()
    position = mesh.position.copy()
    position[2, 1] = np.nan
    write_raw_mesh(tmp_path / "nan.nc", position, mesh.element_nodes, mesh.rest_length, mesh.diameter)
    with pytest.raises(pynet.InputError) as info:
        pynet.read_mesh(tmp_path / "nan.nc")
    assert_names(info.value, "position", "NaN")


@pytest.mark.parametrize("kind", ["missing", "corrupt", "no element_diameter"])
def test_python_read_mesh_refuses_bad_files(tmp_path, kind):
    path = tmp_path / "mesh.nc"
    mesh = small_net()
    if kind == "corrupt":
        path.write_bytes(np.random.default_rng(1).bytes(4096))
    elif kind == "no element_diameter":
        write_raw_mesh(path, mesh.position, mesh.element_nodes, mesh.rest_length, mesh.diameter,
                       omit={"element_diameter"})
    with pytest.raises(pynet.OutputError) as info:
        pynet.read_mesh(path)
    assert_names(info.value, "mesh.nc")
    if kind == "no element_diameter":
        assert_names(info.value, "element_diameter")


# ---------------------------- parameters out of range, through Case and files

PARAMETER_REFUSALS = {
    "negative damping_ratio": (dict(material=pynet.Material(damping_ratio=-0.1)), ("damping_ratio", ">= 0")),
    "zero rtol": (dict(solver=pynet.Solver(rtol=0.0)), ("rtol", "(0, 1)")),
    "negative rtol": (dict(solver=pynet.Solver(rtol=-1e-6)), ("rtol", "(0, 1)")),
    "zero atol": (dict(solver=pynet.Solver(atol=0.0)), ("atol", "> 0")),
    "negative atol": (dict(solver=pynet.Solver(atol=-1e-6)), ("atol", "> 0")),
    "zero t_end": (dict(output=pynet.Output(t_end=0.0, interval=0.01)), ("t_end", "> 0")),
    "negative t_end": (dict(output=pynet.Output(t_end=-1.0, interval=0.01)), ("t_end", "> 0")),
    "zero interval": (dict(output=pynet.Output(t_end=0.02, interval=0.0)), ("interval", "(0, t_end]")),
    "negative interval": (dict(output=pynet.Output(t_end=0.02, interval=-0.01)), ("interval", "(0, t_end]")),
    "zero safety": (dict(solver=pynet.Solver(safety=0.0)), ("safety", "(0, 1)")),
    "safety one": (dict(solver=pynet.Solver(safety=1.0)), ("safety", "(0, 1)")),
    "safety above one": (dict(solver=pynet.Solver(safety=1.5)), ("safety", "(0, 1)")),
    "negative safety": (dict(solver=pynet.Solver(safety=-0.5)), ("safety", "(0, 1)")),
    "zero air_interval": (dict(solver=pynet.Solver(method="verlet", air_interval=0)), ("air_interval", ">= 1")),
    "air_interval with an adaptive method": (dict(solver=pynet.Solver(method="dopri5", air_interval=4)),
                                             ("air_interval", "must be 1 with method 'dopri5'", "'verlet'")),
}


def test_unknown_method_python():
    """Python refuses an unknown integrator when the Solver is made, naming every allowed one."""
    with pytest.raises(pynet.InputError) as info:
        pynet.Solver(method="rk4")
    assert_names(info.value, "method", "'rk4'", *(repr(name) for name in pynet.case.METHODS))


@pytest.mark.parametrize("name", PARAMETER_REFUSALS)
def test_parameter_out_of_range_python(tmp_path, name):
    changes, fragments = PARAMETER_REFUSALS[name]
    case = base_case(**changes)
    out = tmp_path / "out.nc"
    with pytest.raises(pynet.InputError) as info:
        case.run(out)
    assert_names(info.value, *fragments)
    assert not out.exists(), "a refused case left an output file"


@pytest.mark.parametrize("name", PARAMETER_REFUSALS)
def test_parameter_out_of_range_executable(tmp_path, name):
    changes, fragments = PARAMETER_REFUSALS[name]
    nml = base_case(**changes).write(tmp_path, "case")
    result = run_executable("-o", "out.nc", nml, cwd=tmp_path)
    assert_executable_failed(result, tmp_path, *fragments)
    assert not (tmp_path / "out.nc").exists(), "a refused case left an output file"


@pytest.mark.parametrize("key", ["atol", "fac_max", "h_init", "h_max", "energy_atol"])
def test_largest_finite_knob_is_accepted_and_infinity_refused(tmp_path, key):
    """These knobs are bounded only by 'finite': the largest double is in range
    (it means no limit in practice) and runs; infinity is refused by name, and
    the message keeps its exponent (1.797693E+308 once printed as 1.797693+308)."""
    ds = base_case(solver=pynet.Solver(**{key: sys.float_info.max})).run(tmp_path / "largest.nc")
    assert ds.attrs["status"] == "completed"
    with pytest.raises(pynet.InputError) as info:
        base_case(solver=pynet.Solver(**{key: math.inf})).run(tmp_path / "inf.nc")
    assert_names(info.value, key, "finite", "Infinity")
    nml = base_case(solver=pynet.Solver(**{key: -sys.float_info.max})).write(tmp_path, "case")
    result = run_executable("-o", "out.nc", nml, cwd=tmp_path)
    assert_executable_failed(result, tmp_path, key, "-1.797693E+308")


# ------------------------------------------------ faults the Fortran core sees
#
# Each fault is a case folder whose namelist or mesh file was edited by hand.
# id -> (exception, fragments the message must hold, builder(folder) -> nml)


def _edit_mesh_file(variable, index, value, mesh=None):
    def build(folder):
        nml = base_case(mesh).write(folder, "case")
        with netCDF4.Dataset(folder / "case_mesh.nc", "a") as nc:
            data = nc.variables[variable][...]
            data[index] = value
            nc.variables[variable][...] = data
        return nml
    return build


def _edit_namelist(old, new, append=""):
    def build(folder):
        nml = base_case().write(folder, "case")
        text = nml.read_text()
        assert old in text, f"{old!r} not in the namelist"
        nml.write_text(text.replace(old, new, 1) + append)
        return nml
    return build


def _unknown_key(group):
    return _edit_namelist(f"&{group}\n", f"&{group}\n    bogus_key = 1\n")


def _mesh_with_damping_ratio():
    mesh = small_net()
    mesh.damping_ratio = np.full(mesh.n_element, 0.1)
    return mesh


def _isolated_node(folder):
    mesh = small_net()
    mesh = pynet.Mesh(position=np.r_[mesh.position, [[5.0, 5.0, 5.0]]], element_nodes=mesh.element_nodes,
                      rest_length=mesh.rest_length, diameter=mesh.diameter,
                      velocity=np.r_[mesh.velocity, [[0.0, 0, 0]]], point_mass=np.r_[mesh.point_mass, 0.0])
    return base_case(mesh).write(folder, "case")


def _no_elements_no_mass(folder):
    mesh = pynet.Mesh(position=[[0.0, 0, 0], [1.0, 0, 0]], element_nodes=np.zeros((0, 2), int),
                      rest_length=[], diameter=[])
    return base_case(mesh, triggers=()).write(folder, "case")


def _replace_mesh_file(write):
    def build(folder):
        nml = base_case().write(folder, "case")
        path = folder / "case_mesh.nc"
        path.unlink()
        write(path)
        return nml
    return build


def _hand_written(omit):
    def write(path):
        mesh = small_net()
        write_raw_mesh(path, mesh.position, mesh.element_nodes, mesh.rest_length, mesh.diameter, omit=omit,
                       node_point_mass=(("node",), mesh.point_mass))
    return write


def _nan_mesh(path):
    mesh = small_net()
    position = mesh.position.copy()
    position[2, 1] = np.nan
    write_raw_mesh(path, position, mesh.element_nodes, mesh.rest_length, mesh.diameter,
                   node_point_mass=(("node",), mesh.point_mass))


def _held_with_velocity(folder):
    nml = _edit_mesh_file("node_hold_group", 0, 1)(folder)
    with netCDF4.Dataset(folder / "case_mesh.nc", "a") as nc:
        velocity = nc.variables["node_velocity"][...]
        velocity[0] = [1.0, 0.0, 0.0]
        nc.variables["node_velocity"][...] = velocity
    return nml


def _classic_mesh(file_format, cut):
    """The case's mesh file rewritten in a classic format with node_velocity
    last, then cut: ``cut`` bytes off the end, or (a fraction) to that share."""
    def build(folder):
        nml = base_case().write(folder, "case")
        path = folder / "case_mesh.nc"
        with netCDF4.Dataset(path) as nc:
            dims = {name: len(dim) for name, dim in nc.dimensions.items()}
            variables = {name: (var.dimensions, var[...]) for name, var in nc.variables.items()}
        path.unlink()
        order = [name for name in variables if name != "node_velocity"] + ["node_velocity"]
        with netCDF4.Dataset(path, "w", format=file_format) as nc:
            for name, length in dims.items():
                nc.createDimension(name, length)
            for name in order:
                dims_, values = variables[name]
                nc.createVariable(name, np.asarray(values).dtype, dims_)[...] = values
        size = path.stat().st_size
        with open(path, "r+b") as file:
            file.truncate(size - cut if isinstance(cut, int) else int(size * cut))
        return nml
    return build


def _unwritten_position(path):
    mesh = small_net()
    write_raw_mesh(path, mesh.position, mesh.element_nodes, mesh.rest_length, mesh.diameter,
                   omit={"node_position"}, node_point_mass=(("node",), mesh.point_mass))
    with netCDF4.Dataset(path, "a") as nc:
        nc.createVariable("node_position", "f8", ("node", "spatial"))  # defined, never written


def _real_element_nodes(path):
    mesh = small_net()
    write_raw_mesh(path, mesh.position, mesh.element_nodes, mesh.rest_length, mesh.diameter,
                   element_node=(("element", "end"), mesh.element_nodes + 0.7),
                   node_point_mass=(("node",), mesh.point_mass))


def _half_hold_group(path):
    mesh = small_net()
    write_raw_mesh(path, mesh.position, mesh.element_nodes, mesh.rest_length, mesh.diameter,
                   node_point_mass=(("node",), mesh.point_mass),
                   node_hold_group=(("node",), np.r_[0.5, np.zeros(mesh.n_node - 1)]))


def _binary_namelist(kind):
    """The case's namelist as random bytes, as UTF-16, or as text with no group."""
    def build(folder):
        nml = base_case().write(folder, "case")
        text = nml.read_text()
        if kind == "binary":
            nml.write_bytes(np.random.default_rng(3).bytes(2048))
        elif kind == "utf-16":
            nml.write_bytes(text.encode("utf-16"))
        else:
            nml.write_text("this is a note, not a case\nrtol = 1e-3\n")
        return nml
    return build


FAULTS = {
    "negative node_point_mass": (pynet.InputError, ("node_point_mass", ">= 0", "entry 3"),
                                 _edit_mesh_file("node_point_mass", 3, -1.0)),
    "node with no elements and no point mass": (pynet.InputError, ("node 9", "no mass", "node_point_mass"),
                                                _isolated_node),
    "no elements and no point mass": (pynet.InputError, ("node_point_mass", "> 0"), _no_elements_no_mass),
    "zero rest length": (pynet.InputError, ("element_rest_length", "> 0", "entry 2"),
                         _edit_mesh_file("element_rest_length", 2, 0.0)),
    "negative rest length": (pynet.InputError, ("element_rest_length", "> 0"),
                             _edit_mesh_file("element_rest_length", 2, -1.0)),
    "zero diameter": (pynet.InputError, ("element_diameter", "> 0", "entry 1"),
                      _edit_mesh_file("element_diameter", 1, 0.0)),
    "negative diameter": (pynet.InputError, ("element_diameter", "> 0"),
                          _edit_mesh_file("element_diameter", 1, -1e-3)),
    "negative element damping ratio": (pynet.InputError, ("element_damping_ratio", ">= 0"),
                                       _edit_mesh_file("element_damping_ratio", 1, -0.1,
                                                       _mesh_with_damping_ratio())),
    "element to a missing node": (pynet.InputError, ("element_node", "element 0", "99", "0 to 8"),
                                  _edit_mesh_file("element_node", (0, 1), 99)),
    "element to node -1": (pynet.InputError, ("element_node", "element 0", "-1", "0 to 8"),
                           _edit_mesh_file("element_node", (0, 1), -1)),
    "element joining a node to itself": (pynet.InputError, ("element 0", "itself"),
                                         _edit_mesh_file("element_node", (0, 1), 0)),
    "NaN position (hand-written file)": (pynet.InputError, ("node_position", "NaN"),
                                         _replace_mesh_file(_nan_mesh)),
    "held node with velocity": (pynet.InputError, ("node 0", "node_hold_group", "node_velocity", "must be 0"),
                                _held_with_velocity),
    "hold_group to a missing trigger": (pynet.InputError, ("node_hold_group", "node 1", "2", "1 triggers"),
                                        _edit_mesh_file("node_hold_group", 1, 2)),
    "hold_group below -2": (pynet.InputError, ("node_hold_group", ">= -2"),
                            _edit_mesh_file("node_hold_group", 1, -3)),
    "trigger node out of range": (pynet.InputError, ("trigger_node", "99", "0 to 8"),
                                  _edit_namelist("trigger_node = 4", "trigger_node = 99")),
    "missing mesh file": (pynet.OutputError, ("case_mesh.nc", "does not exist"),
                          _replace_mesh_file(lambda path: None)),
    "corrupt mesh file": (pynet.OutputError, ("case_mesh.nc", "NetCDF"),
                          _replace_mesh_file(lambda path: path.write_bytes(
                              np.random.default_rng(7).bytes(8192)))),
    "mesh file without element_diameter": (pynet.OutputError, ("element_diameter",),
                                           _replace_mesh_file(_hand_written({"element_diameter"}))),
    "mesh file without element_node": (pynet.OutputError, ("element_node",),
                                       _replace_mesh_file(_hand_written({"element_node"}))),
    "unknown key in &scene": (pynet.InputError, ("&scene", "bogus_key"), _unknown_key("scene")),
    "unknown key in &mesh": (pynet.InputError, ("&mesh", "bogus_key"), _unknown_key("mesh")),
    "unknown key in &tether": (pynet.InputError, ("&tether", "bogus_key"), _unknown_key("tether")),
    "unknown key in &launch": (pynet.InputError, ("&launch", "bogus_key"), _unknown_key("launch")),
    "unknown key in &solver": (pynet.InputError, ("&solver", "bogus_key"), _unknown_key("solver")),
    "unknown key in &output": (pynet.InputError, ("&output", "bogus_key"), _unknown_key("output")),
    "unknown group": (pynet.InputError, ("unknown group", "&foo"),
                      _edit_namelist("", "", "\n&foo\n    x = 1\n/\n")),
    "group given twice": (pynet.InputError, ("&solver", "twice"),
                          _edit_namelist("", "", "\n&solver\n    rtol = 1e-3\n/\n")),
    "string for a real": (pynet.InputError, ("&solver", "rtol"), _edit_namelist("rtol = 1e-06", "rtol = 'abc'")),
    "string for an integer": (pynet.InputError, ("&solver", "max_steps"),
                              _edit_namelist("max_steps = 10000000", "max_steps = 'many'")),
    "unknown scene kind": (pynet.InputError, ("kind", "'vacuum', 'ground' or 'orbit'", "'moon'"),
                           _edit_namelist("kind = 'vacuum'", "kind = 'moon'")),
    "unknown method": (pynet.InputError, ("method", "'rk4'", *(repr(name) for name in pynet.case.METHODS)),
                       _edit_namelist("method = 'dopri5'", "method = 'rk4'")),
    # short vectors were padded from the defaults: gravity (1, 0, -9.81)
    "gravity with one value": (pynet.InputError, ("gravity", "3 values", "got 1"),
                               _edit_namelist("gravity = 0.0, 0.0, -9.80665", "gravity = 1.0")),
    "wind with two values": (pynet.InputError, ("wind", "3 values", "got 2"),
                             _edit_namelist("wind = 0.0, 0.0, 0.0", "wind = 1.0, 2.0")),
    "three stress coefficients": (pynet.InputError, ("stress_coefficients", "4 values", "got 3"),
                                  _edit_namelist("stress_coefficients = 200000000000.0, 0.0, 0.0, 0.0",
                                                 "stress_coefficients = 200000000000.0, 0.0, 0.0")),
    "trigger_axis with two values": (pynet.InputError, ("trigger_axis", "trigger 1", "3 values", "got 2"),
                                     _edit_namelist("trigger_axis = 0.0, 0.0, 1.0", "trigger_axis = 1.0, 0.0")),
    # strings were cut at 16 characters
    "scene kind with trailing junk": (pynet.InputError, ("kind", "'vacuum', 'ground' or 'orbit'", "junk"),
                                      _edit_namelist("kind = 'vacuum'", "kind = 'orbit           junk'")),
    "method with trailing junk": (pynet.InputError, ("method", "'dopri5'", "junk"),
                                  _edit_namelist("method = 'dopri5'", "method = 'verlet          junk'")),
    # a repeated group in $group ... $end syntax was ignored
    "group given twice, $ syntax": (pynet.InputError, ("&solver", "twice"),
                                    _edit_namelist("", "", "\n$solver\n    rtol = 1e-3\n$end\n")),
    # fill values: a variable never written ran as 9.97e36 m
    "node_position never written": (pynet.InputError, ("node_position", "fill value", "entry (0, 0)",
                                                       "never written"), _replace_mesh_file(_unwritten_position)),
    "one node_velocity at the fill value": (pynet.InputError, ("node_velocity", "fill value", "entry (2, 1)"),
                                            _edit_mesh_file("node_velocity", (2, 1), 9.969209968386869e36)),
    # a truncated classic file read the missing bytes as zeros
    "classic mesh cut in node_velocity": (pynet.OutputError, ("case_mesh.nc", "truncated", "bytes, found"),
                                          _classic_mesh("NETCDF3_CLASSIC", cut=40)),
    "CDF-5 mesh cut in half": (pynet.OutputError, ("case_mesh.nc", "truncated", "bytes, found"),
                               _classic_mesh("NETCDF3_64BIT_DATA", cut=0.5)),
    # reals in integer variables were truncated
    "element_node as reals": (pynet.InputError, ("element_node", "must hold integers", "7.000000E-01",
                                                 "entry (0, 0)"), _replace_mesh_file(_real_element_nodes)),
    "node_hold_group 0.5": (pynet.InputError, ("node_hold_group", "must hold integers", "5.000000E-01"),
                            _replace_mesh_file(_half_hold_group)),
    # trigger_node -5 was taken as unset
    "trigger node -5": (pynet.InputError, ("trigger_node(1)", "-5", "-1 (unset)"),
                        _edit_namelist("trigger_node = 4", "trigger_node = -5")),
    # a binary or UTF-16 file was read as a namelist without &mesh
    "binary namelist": (pynet.InputError, ("is not a namelist", "binary"), _binary_namelist("binary")),
    "UTF-16 namelist": (pynet.InputError, ("is not a namelist", "binary"), _binary_namelist("utf-16")),
    "namelist with no group": (pynet.InputError, ("is not a namelist", "no &group"), _binary_namelist("text")),
}

#: namelist faults that Case.from_namelist (the Python reader) must refuse too
NAMELIST_FAULTS = [name for name in FAULTS if name.startswith("unknown key")] + [
    "unknown group", "group given twice", "string for a real", "string for an integer", "unknown scene kind",
    "unknown method"]


@pytest.fixture(scope="module")
def fault_files(tmp_path_factory):
    """id -> namelist path, one folder per fault, built once."""
    root = tmp_path_factory.mktemp("faults")
    paths = {}
    for k, (name, (_, _, build)) in enumerate(FAULTS.items()):
        folder = root / f"fault{k:02d}"
        folder.mkdir()
        paths[name] = build(folder)
    return paths


@pytest.mark.parametrize("name", FAULTS)
def test_fortran_refuses_through_python(fault_files, name):
    error_class, fragments, _ = FAULTS[name]
    nml = fault_files[name]
    out = nml.parent / "python.nc"
    with pytest.raises(error_class) as info:
        pynet.Session(nml, out, overwrite=True)
    assert_names(info.value, *fragments)
    assert not out.exists(), "a refused case left an output file"


@pytest.mark.parametrize("name", FAULTS)
def test_fortran_refuses_through_executable(fault_files, name):
    _, fragments, _ = FAULTS[name]
    nml = fault_files[name]
    result = run_executable("-q", "-o", "exe.nc", nml, cwd=nml.parent)
    assert_executable_failed(result, nml.parent, *fragments)
    assert not (nml.parent / "exe.nc").exists(), "a refused case left an output file"


@pytest.mark.parametrize("name", NAMELIST_FAULTS)
def test_python_namelist_reader_refuses(fault_files, name):
    _, fragments, _ = FAULTS[name]
    with pytest.raises(pynet.InputError) as info:
        pynet.Case.from_namelist(fault_files[name])
    assert_names(info.value, *fragments)


def test_executable_error_output_is_only_the_message(fault_files, tmp_path):
    """A user error is not a crash: stderr holds the message, no runtime
    'ERROR STOP' banner and no backtrace (checked on a bad key and a bad CLI)."""
    nml = fault_files["unknown key in &solver"]
    for result in (run_executable("-q", "-o", "exe.nc", nml, cwd=nml.parent),
                   run_executable("--no-such-option", cwd=tmp_path)):
        assert result.returncode == 1
        assert result.stderr.startswith("error: ")
        assert "Backtrace" not in result.stderr and "ERROR STOP" not in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr


# ------------------------------------------------------- existing output file


def _records(path):
    with pynet.open_dataset(path) as ds:
        return ds.sizes["time"], ds.attrs["status"]


def test_existing_output_python(tmp_path):
    out = tmp_path / "out.nc"
    case = base_case()
    case.run(out).close()
    before = out.read_bytes()
    with pytest.raises(pynet.OutputError) as info:
        case.run(out)
    assert_names(info.value, "out.nc", "exists", "overwrite")
    assert out.read_bytes() == before, "the refused run changed the existing file"
    longer = case.replace(output=pynet.Output(t_end=0.05, interval=0.01))
    longer.run(out, overwrite=True).close()
    assert _records(out) == (6, "completed")


def test_overwrite_while_previous_result_is_open(tmp_path):
    """The natural notebook loop ``ds = case.run(p); ds = case.run(p, overwrite=True)``
    either works or says why it cannot (the file is open), not just 'Permission denied'."""
    out = tmp_path / "out.nc"
    case = base_case()
    first = case.run(out)
    try:
        try:
            second = case.replace(output=pynet.Output(t_end=0.05, interval=0.01)).run(out, overwrite=True)
        except pynet.OutputError as error:
            message = str(error).lower()
            assert any(word in message for word in ("open", "in use", "lock")), str(error)
        else:
            assert second.sizes["time"] == 6
            second.close()
    finally:
        first.close()


def test_existing_output_executable(tmp_path):
    nml = base_case().write(tmp_path, "case")
    assert run_executable("-q", "-o", "out.nc", nml, cwd=tmp_path).returncode == 0
    before = (tmp_path / "out.nc").read_bytes()
    result = run_executable("-q", "-o", "out.nc", nml, cwd=tmp_path)
    assert_executable_failed(result, tmp_path, "out.nc", "exists", "overwrite")
    assert (tmp_path / "out.nc").read_bytes() == before, "the refused run changed the existing file"
    longer = base_case(output=pynet.Output(t_end=0.05, interval=0.01)).write(tmp_path, "longer")
    result = run_executable("-q", "--overwrite", "-o", "out.nc", longer, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert _records(tmp_path / "out.nc") == (6, "completed")


def test_existing_output_namelist_overwrite(tmp_path):
    """overwrite = .true. in &output replaces the file too (both doors)."""
    case = base_case(output=pynet.Output(t_end=0.02, interval=0.01, file="out.nc", overwrite=True))
    nml = case.write(tmp_path, "case")
    for _ in range(2):
        result = run_executable("-q", nml, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    pynet._core.run_namelist(nml, tmp_path / "out.nc", progress=False)
    assert _records(tmp_path / "out.nc") == (3, "completed")


# ------------------------------------------------- runs that fail midway

TIME_IN_MESSAGE = re.compile(r"at t = ([-+0-9.eE]+) s")


def max_steps_case():
    """A net whose corners snap it taut: 50 steps take it only part of the way."""
    return pynet.Case(small_net(), solver=pynet.Solver(max_steps=50),
                      output=pynet.Output(t_end=0.2, interval=0.005))


def non_finite_case():
    """A node fired at 1e6 m/s away from an anchor, on a tether whose stress
    polynomial has c4 = 1e300: when the tether snaps taut (t = 5e-7 s) every
    trial step overflows."""
    mesh = pynet.Mesh(position=[[0, 0, 0], [0.5, 0, 0]], element_nodes=[[0, 1]], rest_length=[1.0],
                      diameter=[1e-3], velocity=[[0, 0, 0], [1e6, 0, 0]], point_mass=[0.0, 1.0],
                      hold_group=[-1, 0])
    return pynet.Case(mesh, material=pynet.Material(stress_coefficients=(2e11, 0.0, 0.0, 1e300)),
                      output=pynet.Output(t_end=2e-6, interval=1e-7))


#: orbit scene of radius R about a body of parameter mu; the node starts at
#: rest (inertially) at R/2 and falls into the centre after a quarter period
#: of the degenerate Kepler orbit
FALL_RADIUS, FALL_MU = 10.0, 1.0e4
FALL_TIME = math.pi / 2 * math.sqrt((FALL_RADIUS / 2) ** 3 / (2 * FALL_MU))


def underflow_case():
    """A point mass falling radially into the central body: the step size
    shrinks without bound at the collision."""
    n = math.sqrt(FALL_MU / FALL_RADIUS**3)
    mesh = pynet.Mesh(position=[[-FALL_RADIUS / 2, 0, 0]], element_nodes=np.zeros((0, 2), int),
                      rest_length=[], diameter=[], velocity=[[0, -FALL_RADIUS * n, 0]], point_mass=[1.0])
    return pynet.Case(mesh, scene=pynet.Scene(kind="orbit", mu=FALL_MU, orbit_radius=FALL_RADIUS),
                      output=pynet.Output(t_end=0.3, interval=0.01))


FAILURES = {
    # id: (case builder, words the diagnosis must hold, expected failure time or None)
    "max_steps": (max_steps_case, ("max_steps = 50",), None),
    "non-finite": (non_finite_case, ("non-finite",), 5e-7),
    "step size underflow": (underflow_case, ("step size underflow",), FALL_TIME),
}


def failure_time(message):
    match = TIME_IN_MESSAGE.search(message)
    assert match, f"the diagnosis does not say at what time: {message!r}"
    return float(match.group(1))


def check_partial_file(path, case, message):
    """status 'failed' with the diagnosis, every record before the failure
    time and none after, time strictly increasing, every value finite."""
    t_fail = failure_time(message)
    interval = case.output.interval
    with pynet.open_dataset(path) as ds:
        assert ds.attrs["status"] == "failed"
        assert ds.attrs["status_message"] == message
        for key in ("steps_accepted", "steps_rejected", "rhs_evaluations", "wall_time_s"):
            assert key in ds.attrs, key
        time = ds.time.values
        assert len(time) >= 2, "no record after t = 0 was kept"
        assert np.all(np.diff(time) > 0)
        np.testing.assert_allclose(time, interval * np.arange(len(time)), rtol=1e-12, atol=1e-15)
        assert time[-1] <= t_fail, "a record after the failure"
        assert interval * len(time) >= t_fail * (1 - 1e-6), "records before the failure are missing"
        assert float(ds.attrs["t_reached_s"]) == pytest.approx(t_fail, rel=1e-6)
        for name, variable in ds.data_vars.items():
            if variable.dtype.kind == "f":
                assert np.all(np.isfinite(variable.values)), f"{name} is not finite"
        return {name: ds[name].values for name in ds.data_vars}


@pytest.mark.parametrize("name", FAILURES)
def test_failed_run_python(tmp_path, name):
    build, words, expected_time = FAILURES[name]
    case = build()
    out = tmp_path / "failed.nc"
    with pytest.raises(pynet.SolverError) as info:
        case.run(out)
    message = str(info.value)
    assert_names(info.value, *words)
    assert info.value.path == str(out)
    t_fail = failure_time(message)
    assert 0 < t_fail < case.output.t_end
    if expected_time is not None:
        assert t_fail == pytest.approx(expected_time, rel=1e-4)
    check_partial_file(out, case, message)


@pytest.mark.parametrize("name", FAILURES)
def test_failed_run_executable(tmp_path, name):
    build, words, _ = FAILURES[name]
    case = build()
    nml = case.write(tmp_path, "case")
    result = run_executable("-q", "-o", "exe.nc", nml, cwd=tmp_path)
    assert_executable_failed(result, tmp_path, *words)
    message = error_line(result).removeprefix("error: ")
    exe_values = check_partial_file(tmp_path / "exe.nc", case, message)
    # the same failure, record for record, from Python
    with pytest.raises(pynet.SolverError) as info:
        case.run(tmp_path / "python.nc")
    assert str(info.value) == message
    python_values = check_partial_file(tmp_path / "python.nc", case, message)
    for key, value in exe_values.items():
        np.testing.assert_array_equal(python_values[key], value, err_msg=key)


@pytest.mark.filterwarnings("ignore::pynet.exceptions.AccuracyWarning")  # it may well be inaccurate
def test_absurd_stress_polynomial_does_not_crash(tmp_path):
    """c2 = -1e20 makes sigma negative past a tiny strain; tension is clamped
    at >= 0, so the tether goes limp instead of pushing. Either way the run
    completes with finite values or stops with a diagnosis and a valid file."""
    case = pynet.Case(small_net(), material=pynet.Material(stress_coefficients=(2e11, -1e20, 0.0, 0.0)),
                      solver=pynet.Solver(max_steps=100_000), output=pynet.Output(t_end=0.2, interval=0.01))
    out = tmp_path / "absurd.nc"
    try:
        case.run(out).close()
    except pynet.SolverError as error:
        check_partial_file(out, case, str(error))
    else:
        with pynet.open_dataset(out) as ds:
            assert ds.attrs["status"] == "completed"
            assert np.all(ds.tension.values >= 0)
            for name in ("position", "velocity", "tension"):
                assert np.all(np.isfinite(ds[name].values)), name


# --------------------------------------------- no crash in a child process

CHILD = r"""
import json, sys
import pynet
from pynet._core import run_namelist
for name, nml, out in json.loads(sys.argv[1]):
    try:
        run_namelist(nml, out, overwrite=True, progress=False)
    except Exception as error:
        print(json.dumps({"case": name, "type": type(error).__name__, "message": str(error)}), flush=True)
    else:
        print(json.dumps({"case": name, "type": None, "message": ""}), flush=True)
print("survived", flush=True)
"""


def test_risky_inputs_do_not_crash_the_interpreter(fault_files, tmp_path):
    """Every fault and every failing run, in one child interpreter: it must
    print each exception and exit 0 (no segfault, no abort, no exit())."""
    jobs = [(name, str(nml), str(nml.parent / "child.nc")) for name, nml in fault_files.items()]
    expected = {name: error_class for name, (error_class, _, _) in FAULTS.items()}
    for name, (build, _, _) in FAILURES.items():
        folder = tmp_path / name.replace(" ", "_")
        jobs.append((name, str(build().write(folder, "case")), str(folder / "child.nc")))
        expected[name] = pynet.SolverError
    result = subprocess.run([sys.executable, "-c", CHILD, json.dumps(jobs)], capture_output=True, text=True,
                            cwd=tmp_path, timeout=120)
    lines = result.stdout.splitlines()
    reported = {entry["case"]: entry for entry in map(json.loads, lines[:-1] if lines else [])}
    crashed_at = next((name for name, _, _ in jobs if name not in reported), None)
    assert result.returncode == 0, (f"the interpreter died (exit code {result.returncode}) "
                                    f"at {crashed_at!r}:\n{result.stderr[-2000:]}")
    assert lines and lines[-1] == "survived", result.stdout + result.stderr
    # the messages themselves are checked in-process by the tests above
    for name, error_class in expected.items():
        entry = reported[name]
        assert entry["type"] == error_class.__name__, f"{name}: {entry}"
        assert entry["message"].strip(), f"{name}: empty message"


def test_long_path_message_keeps_its_reason(tmp_path):
    """An output path of three 300-character components (1.2 KB with the
    message): the reason 'File name too long' must reach Python whole. Before,
    messages through the Python door were cut at 1024 characters."""
    out = tmp_path / ("a" * 300) / ("b" * 300) / ("c" * 300) / "out.nc"
    with pytest.raises(pynet.OutputError) as info:
        base_case().run(out)
    message = str(info.value)
    assert len(message) > 1024 and message.endswith("File name too long"), message[-200:]
    assert str(out) in message


@pytest.mark.parametrize("file_format", ["NETCDF3_CLASSIC", "NETCDF3_64BIT_OFFSET", "NETCDF3_64BIT_DATA"])
def test_intact_classic_mesh_files_run(tmp_path, file_format):
    """The truncation check reads the classic header itself: a whole file of
    each classic format must pass it and run as the netCDF-4 original does."""
    nml = _classic_mesh(file_format, cut=0)(tmp_path)
    result = run_executable("-q", "-o", "out.nc", nml, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    reference = base_case().run(tmp_path / "reference.nc")
    with pynet.open_dataset(tmp_path / "out.nc") as ds:
        np.testing.assert_array_equal(ds.position.values, reference.position.values)
