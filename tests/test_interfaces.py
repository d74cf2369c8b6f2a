"""The two doors agree, files carry their metadata, namelists round-trip, the
command lines behave.

(1) ``pynet-run`` on a written case and ``Case.run`` give the same numbers
(1e-12 relative) and the same schema. (2) Every variable has ``units`` and
``long_name``; the global attributes record provenance, the input namelist
(readable by f90nml, holding the case's values), the status and the solver
statistics; arrays from the extension are float64. (3) ``to_namelist`` ->
``from_namelist`` gives the case back. (4) CLI smoke tests.
"""

import os
import re
import subprocess
import sys

import f90nml
import netCDF4
import numpy as np
import pytest

import pynet

EXE = pynet._core.executable()


def run_executable(*args, cwd, env=None):
    return subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=60, env=env)


def run_module(*args, cwd, env=None):
    """``python3 -m pynet ...`` from a folder that holds no pynet sources."""
    return subprocess.run([sys.executable, "-m", "pynet", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=60, env=env)


#: the children's thread count, set: this process's OMP_NUM_THREADS may have
#: changed since it started (dask's nanny sets it to 1 for its workers)
TWO_THREADS = {**os.environ, "OMP_NUM_THREADS": "2"}


def two_step_case(**changes):
    """A 3x3 net compacted to 30 %, in the ground scene with wind: the cap
    (centre node) leaves at 4 m/s, the four held bullets fire at 15 m/s when
    the cap has travelled 5 cm (a trigger located inside a step), tethers snap
    taut. Non-default solver knobs; 16 records."""
    net = pynet.square_net(diameter=2.0, grid=0.5, mass=0.01, corner_mass=0.1, centre_mass=0.05)
    n = net.n_node
    centre, corners = net.attributes["centre_node"], net.attributes["corner_nodes"]
    origin = net.position[centre]
    position = origin + 0.3 * (net.position - origin)
    hold = np.zeros(n, dtype=int)
    hold[corners] = 1
    velocity = np.zeros((n, 3))
    velocity[centre] = [0.0, 0.0, -4.0]
    release = np.zeros((n, 3))
    for corner in corners:
        radial = position[corner] - origin
        release[corner] = 15.0 * (0.4 * radial / np.linalg.norm(radial) + np.array([0.0, 0.0, -0.9]))
    mesh = pynet.Mesh(position=position, element_nodes=net.element_nodes, rest_length=net.rest_length,
                      diameter=net.diameter, velocity=velocity, point_mass=net.point_mass,
                      drag_area=np.where(net.point_mass > 0, 1e-3, 0.0), hold_group=hold,
                      release_velocity=release, attributes=net.attributes)
    options = dict(scene=pynet.Scene(kind="ground", wind=(1.0, 0.0, 0.0)),
                   material=pynet.Material(damping_ratio=0.2),
                   triggers=(pynet.Trigger(node=centre, distance=0.05, axis=(0.0, 0.0, -1.0)),),
                   solver=pynet.Solver(rtol=1e-8, atol=1e-8, safety=0.85, fac_max=5.0),
                   output=pynet.Output(t_end=0.15, interval=0.01))
    options.update(changes)
    return pynet.Case(mesh, **options)


@pytest.fixture(scope="module")
def both_doors(tmp_path_factory):
    """(case, folder, executable file a.nc, Python file b.nc), computed once."""
    folder = tmp_path_factory.mktemp("doors")
    case = two_step_case()
    nml = case.write(folder, "twostep")
    assert nml.name == "twostep.nml" and (folder / "twostep_mesh.nc").is_file()
    result = run_executable("twostep.nml", "-o", "a.nc", cwd=folder)
    assert result.returncode == 0, result.stderr
    case.run(path=folder / "b.nc").close()
    return case, folder, folder / "a.nc", folder / "b.nc"


# ------------------------------------------------ (1) the doors agree


def test_executable_and_python_same_numbers(both_doors):
    case, _, a, b = both_doors
    with pynet.open_dataset(a) as exe, pynet.open_dataset(b) as python:
        assert exe.attrs["status"] == python.attrs["status"] == "completed"
        assert float(exe.trigger_time[0]) > 0, "the trigger did not fire: the case exercises too little"
        assert float(exe.tension.max()) > 0, "no tether went taut: the case exercises too little"
        assert set(exe.data_vars) == set(python.data_vars)
        for name in exe.data_vars:
            x, y = exe[name].values, python[name].values
            assert x.dtype == y.dtype, name
            if x.dtype.kind == "f":
                np.testing.assert_allclose(y, x, rtol=1e-12, atol=0, err_msg=name)
            else:
                np.testing.assert_array_equal(y, x, err_msg=name)
        np.testing.assert_array_equal(python.time.values, exe.time.values)
        for key in ("steps_accepted", "steps_rejected", "rhs_evaluations", "t_reached_s", "scene",
                    "integrator", "Conventions", "source", "references", "status_message"):
            assert exe.attrs[key] == python.attrs[key], key


def test_executable_and_python_same_schema(both_doors):
    _, _, a, b = both_doors
    with netCDF4.Dataset(a) as exe, netCDF4.Dataset(b) as python:
        assert set(exe.dimensions) == set(python.dimensions)
        for name, dim in exe.dimensions.items():
            assert len(dim) == len(python.dimensions[name]), name
            assert dim.isunlimited() == python.dimensions[name].isunlimited(), name
        assert set(exe.variables) == set(python.variables)
        for name, variable in exe.variables.items():
            other = python.variables[name]
            assert variable.dimensions == other.dimensions, name
            assert variable.dtype == other.dtype, name
            assert variable.ncattrs() == other.ncattrs(), name
            for attribute in ("units", "long_name"):
                assert variable.getncattr(attribute) == other.getncattr(attribute), (name, attribute)
        assert set(exe.ncattrs()) == set(python.ncattrs())


# -------------------------------------------- (2) metadata in the file


def test_every_variable_has_units_and_long_name(both_doors):
    _, _, a, _ = both_doors
    with netCDF4.Dataset(a) as nc:
        for name, variable in nc.variables.items():
            attributes = variable.ncattrs()
            assert "units" in attributes and "long_name" in attributes, name
            assert variable.units.strip() and variable.long_name.strip(), name
        # seconds since the launch, said the CF way (a nominal reference date, docs/output.md)
        assert nc.variables["time"].units == pynet.dataset.TIME_UNITS == "seconds since 2000-01-01 00:00:00"
        assert nc.variables["time"].calendar == pynet.dataset.TIME_CALENDAR
        assert "_FillValue" not in nc.variables["time"].ncattrs()


def test_global_attributes(both_doors):
    _, _, a, _ = both_doors
    with pynet.open_dataset(a) as ds:
        attrs = ds.attrs
        assert attrs["Conventions"].startswith("CF-")
        assert "pynet" in attrs["source"] and pynet.__version__ in attrs["source"]
        assert "10.1371/journal.pone.0183770" in attrs["references"]
        assert attrs["status"] == "completed"
        accepted, rejected, rhs = (int(attrs[k]) for k in ("steps_accepted", "steps_rejected", "rhs_evaluations"))
        assert accepted > 0 and rejected >= 0
        # Dormand-Prince: 6 new stages per attempted step (FSAL), plus the start
        assert rhs >= 6 * (accepted + rejected)
        assert accepted == int(ds.steps_accepted[-1]) and rejected == int(ds.steps_rejected[-1])
        assert rhs == int(ds.rhs_evaluations[-1])
        assert float(attrs["wall_time_s"]) >= 0
        # the process's CPU time over the run: positive (it took steps) and
        # no more than every core busy for the whole wall time (clock ticks aside)
        assert 0 < float(attrs["cpu_time_s"]) <= os.cpu_count() * float(attrs["wall_time_s"]) + 0.02
        assert "input_namelist" in attrs


def test_input_namelist_gives_back_the_case(both_doors):
    """The recorded namelist parses with f90nml and holds the case's values."""
    case, _, a, _ = both_doors
    with pynet.open_dataset(a) as ds:
        text = ds.attrs["input_namelist"]
    nml = f90nml.reads(text)
    # every group of the case schema, those the case left out at their defaults
    assert list(nml) == [group.name for group in pynet.schema.GROUPS], list(nml)
    assert nml["contact"]["enabled"] is False
    scene = nml["scene"]
    assert scene["kind"].strip() == case.scene.kind
    np.testing.assert_array_equal(scene["gravity"], case.scene.gravity)
    np.testing.assert_array_equal(scene["wind"], case.scene.wind)
    for key in ("air_density", "mu", "orbit_radius"):
        assert scene[key] == getattr(case.scene, key), key
    assert nml["mesh"]["file"].strip() == "twostep_mesh.nc"
    tether = nml["tether"]
    assert tether["density"] == case.material.density
    assert tether["modulus"] == case.material.modulus
    assert tether["damping_ratio"] == case.material.damping_ratio
    np.testing.assert_array_equal(tether["stress_coefficients"], case.material.coefficients())
    launch = nml["launch"]
    nodes = np.atleast_1d(launch["trigger_node"])
    assert [int(k) for k in nodes if k >= 0] == [t.node for t in case.triggers]
    np.testing.assert_array_equal(np.atleast_1d(launch["trigger_distance"])[:len(case.triggers)],
                                  [t.distance for t in case.triggers])
    np.testing.assert_array_equal(np.reshape(launch["trigger_axis"], (-1, 3))[:len(case.triggers)],
                                  [t.axis for t in case.triggers])
    solver = nml["solver"]
    assert solver["method"].strip() == case.solver.method
    for key in ("rtol", "atol", "safety", "fac_min", "fac_max", "beta", "h_init", "h_max", "max_steps"):
        assert solver[key] == getattr(case.solver, key), key
    output = nml["output"]
    for key in ("t_end", "interval", "write_velocity", "write_tension"):
        assert output[key] == getattr(case.output, key), key


def test_floats_from_the_extension_are_float64(tmp_path):
    case = two_step_case()
    mesh = case.mesh
    with case.session(tmp_path) as session:
        n_state = session.state_size()
        assert n_state == 6 * mesh.n_node + 3
        y = np.concatenate([mesh.position.ravel(), mesh.velocity.ravel(), [0.0, 0.0, 0.0]])
        for given in (y, y.astype(np.float32), list(y)):
            dydt = session.rhs(0.0, given)
            assert isinstance(dydt, np.ndarray) and dydt.dtype == np.float64
            assert dydt.shape == (n_state,)
            # dx/dt = v (node-major, xyz fastest, as in Python's (n, 3) arrays)
            velocity = np.asarray(given, dtype=float)[3 * mesh.n_node:6 * mesh.n_node]
            np.testing.assert_array_equal(dydt[:3 * mesh.n_node], velocity)
        # every return of the raw wrappers: float arrays float64, scalars Python floats
        api = pynet._core._pynet.pynet_api
        for returned in (api.api_evaluate_rhs(session.handle, 0.0, y, 1), api.api_progress(session.handle)):
            for value in returned:
                if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                    assert value.dtype == np.float64
                assert not isinstance(value, (np.float32, np.float16))
        done, total, t = session.progress()
        assert isinstance(t, float)
    with pynet.open_dataset(tmp_path / "session.nc") as ds:
        for name, variable in ds.variables.items():
            if variable.dtype.kind == "f":
                assert variable.dtype == np.float64, name


# ------------------------------------------------ (3) namelist round trip


def rich_case():
    """Every mesh array set (per-element material too), two triggers."""
    case = two_step_case()
    mesh = case.mesh
    m = mesh.n_element
    hold = mesh.hold_group.copy()
    hold[mesh.attributes["corner_nodes"][2:]] = 2
    mesh = pynet.Mesh(position=mesh.position, element_nodes=mesh.element_nodes, rest_length=mesh.rest_length,
                      diameter=mesh.diameter, velocity=mesh.velocity, point_mass=mesh.point_mass,
                      drag_area=mesh.drag_area, hold_group=hold, release_velocity=mesh.release_velocity,
                      density=np.linspace(1400.0, 1500.0, m), modulus=np.linspace(1e11, 2e11, m),
                      stress_coefficients=np.tile([1.1e11, -3e10, 1e9, 2.5e8], (m, 1)),
                      damping_ratio=np.linspace(0.05, 0.15, m), attributes=mesh.attributes)
    return pynet.Case(
        mesh, scene=pynet.Scene(kind="ground", gravity=(0.1, 0.0, -9.7), air_density=1.1, wind=(2.0, -1.0, 0.25)),
        material=pynet.Material(density=1450.0, modulus=1.9e11, damping_ratio=0.07,
                                stress_coefficients=(1.9e11, 1e9, -2e8, 3.5e7)),
        triggers=(pynet.Trigger(node=4, distance=0.05, axis=(0.0, 0.0, -1.0)),
                  pynet.Trigger(node=0, distance=0.125, axis=(0.6, 0.0, -0.8))),
        solver=pynet.Solver(rtol=3e-7, atol=2e-9, safety=0.8, fac_min=0.3, fac_max=4.0, beta=0.0,
                            h_init=1e-6, h_max=1e-3, max_steps=123456),
        output=pynet.Output(t_end=0.25, interval=0.0125, write_velocity=False, write_tension=True,
                            file="result.nc", overwrite=True))


def plain_case():
    """Defaults everywhere that has one: vacuum, no triggers, Kevlar."""
    return pynet.Case(pynet.square_net(diameter=2.0, grid=0.5, mass=0.01, corner_mass=0.1))


MESH_ARRAYS = ("position", "element_nodes", "rest_length", "diameter", "velocity", "point_mass", "drag_area",
               "hold_group", "release_velocity", "density", "modulus", "stress_coefficients", "damping_ratio")


def assert_same_case(back, case):
    for name in MESH_ARRAYS:
        a, b = getattr(case.mesh, name), getattr(back.mesh, name)
        if a is None:
            assert b is None, name
            continue
        assert b is not None, name
        assert b.shape == a.shape and b.dtype.kind == a.dtype.kind, name
        np.testing.assert_array_equal(b, a, err_msg=name)
    assert back.scene == case.scene
    assert back.solver == case.solver
    assert back.output == case.output
    assert len(back.triggers) == len(case.triggers)
    for t_back, t_case in zip(back.triggers, case.triggers):
        assert (t_back.node, t_back.distance) == (t_case.node, t_case.distance)
        np.testing.assert_array_equal(t_back.axis, t_case.axis)
    for key in ("density", "modulus", "damping_ratio"):
        assert getattr(back.material, key) == getattr(case.material, key), key
    np.testing.assert_array_equal(back.material.coefficients(), case.material.coefficients())


@pytest.mark.parametrize("build", [rich_case, plain_case])
def test_namelist_round_trip(tmp_path, build):
    case = build()
    nml = case.to_namelist("round_mesh.nc")
    assert list(nml) == ["scene", "mesh", "tether", "launch", "solver", "output"]
    nml.write(tmp_path / "round.nml")
    pynet.write_mesh(case.mesh, tmp_path / "round_mesh.nc")
    assert_same_case(pynet.Case.from_namelist(tmp_path / "round.nml"), case)
    # and through Case.write, the way the executable's input is made
    assert_same_case(pynet.Case.from_namelist(case.write(tmp_path / "written", "name")), case)


def test_round_trip_case_runs_the_same(tmp_path):
    """A case read back from its files runs to the same trajectory."""
    case = two_step_case(output=pynet.Output(t_end=0.05, interval=0.01))
    back = pynet.Case.from_namelist(case.write(tmp_path, "case"))
    first = case.run()
    second = back.run()
    for name in ("position", "velocity", "tension", "energy_kinetic", "energy_damping", "trigger_time"):
        np.testing.assert_array_equal(second[name].values, first[name].values, err_msg=name)


# ------------------------------------------------------ (4) command lines


def test_executable_help(tmp_path):
    result = run_executable("--help", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage: pynet-run")
    for option in ("--output", "--overwrite", "--quiet", "--version", "--help"):
        assert option in result.stdout, option
    assert run_executable("-h", cwd=tmp_path).stdout == result.stdout


def test_executable_version(tmp_path):
    for flag in ("--version", "-V"):
        result = run_executable(flag, cwd=tmp_path, env=TWO_THREADS)
        assert result.returncode == 0, result.stderr
        # the version and the core's OpenMP threads (OMP_NUM_THREADS)
        omp = pynet.threads()
        assert result.stdout.strip() == (f"pynet-run {pynet.__version__} (OpenMP, 2 threads, "
                                         f"bind {omp['proc_bind']})")


@pytest.mark.parametrize("args, fragment", [
    ((), "no case file"),
    (("--frobnicate", "case.nml"), "--frobnicate"),
    (("case.nml", "--output"), "--output"),
    (("a.nml", "b.nml"), "one case file"),
])
def test_executable_bad_command_line(tmp_path, args, fragment):
    result = run_executable(*args, cwd=tmp_path)
    assert result.returncode == 1, (result.returncode, result.stderr)
    assert result.stderr.startswith("error: ")
    assert fragment in result.stderr.splitlines()[0]
    assert result.stdout == ""


def test_executable_missing_namelist(tmp_path):
    result = run_executable("nowhere.nml", cwd=tmp_path)
    assert result.returncode == 1
    assert result.stderr.startswith("error: ") and "nowhere.nml" in result.stderr.splitlines()[0]


def test_module_version(tmp_path):
    result = run_module("--version", cwd=tmp_path, env=TWO_THREADS)
    assert result.returncode == 0, result.stderr
    omp = pynet.threads()
    assert result.stdout.strip() == (f"pynet {pynet.__version__} (OpenMP, 2 threads, "
                                     f"bind {omp['proc_bind']})")


def test_module_info(both_doors, tmp_path):
    case, _, a, _ = both_doors
    result = run_module("info", a, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    n_records = int(round(case.output.t_end / case.output.interval)) + 1
    assert f"nodes {case.mesh.n_node}, elements {case.mesh.n_element}" in result.stdout
    assert f"records {n_records}" in result.stdout and "(completed)" in result.stdout
    assert "steps accepted" in result.stdout


@pytest.mark.parametrize("kind", ["junk", "missing"])
def test_module_info_bad_file(tmp_path, kind):
    """A file that is not a trajectory gives 'error: ...' and exit 1, not a traceback."""
    path = tmp_path / "junk.nc"
    if kind == "junk":
        path.write_bytes(b"not a netcdf file at all")
    result = run_module("info", path, cwd=tmp_path)
    assert result.returncode == 1, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.stderr.startswith("error: ") and "junk.nc" in result.stderr, result.stderr


PROGRESS = re.compile(r"^t = +([0-9.]+) s +record (\d+)/(\d+) ")


def test_executable_progress_lines(tmp_path):
    """One progress line per record computed (record 1, t = 0, is the header's),
    none with --quiet; stdout only, stderr empty."""
    case = two_step_case(output=pynet.Output(t_end=0.05, interval=0.005))
    n_records = 11
    nml = case.write(tmp_path, "case")
    result = run_executable(nml, "-o", "loud.nc", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert f"{n_records} records" in lines[0]
    progress = [PROGRESS.match(line) for line in lines]
    numbers = [int(match.group(2)) for match in progress if match]
    assert numbers == list(range(2, n_records + 1))
    assert all(int(match.group(3)) == n_records for match in progress if match)
    assert "completed" in lines[-2] or "completed" in lines[-1]

    quiet = run_executable(nml, "-o", "quiet.nc", "--quiet", cwd=tmp_path)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout == "" and quiet.stderr == ""
    with pynet.open_dataset(tmp_path / "quiet.nc") as ds:
        assert ds.sizes["time"] == n_records


def test_executable_progress_line_time_is_the_record_time(tmp_path):
    """'t = ... s  record k/N' reports the time of record k (the integrator
    runs ahead of the record it has just interpolated)."""
    case = two_step_case(output=pynet.Output(t_end=0.05, interval=0.005))
    nml = case.write(tmp_path, "case")
    result = run_executable(nml, "-o", "loud.nc", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    with pynet.open_dataset(tmp_path / "loud.nc") as ds:
        times = ds.time.values
    for match in filter(None, map(PROGRESS.match, result.stdout.splitlines())):
        k = int(match.group(2))
        assert float(match.group(1)) == pytest.approx(times[k - 1], abs=1e-4), match.group(0)
