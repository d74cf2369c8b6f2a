"""Every kind of file pynet writes passes the CF checker with 0 errors.

``cfchecks`` (package cfchecker, a declared test dependency; it needs the
udunits2 C library, which .ci/install installs) runs offline: the standard
name, area type and region tables are the ones shipped in tests/data
(tests/data/README.md names their versions), given with ``-s``, ``-a``, ``-r``.
Each file's warnings are compared with the list docs/output.md gives and
explains, so a new warning fails the test as an error does.

The kinds: a trajectory from each door (``pynet-run`` and ``Case.run``), a
trajectory of a net without elements (no element dimension), a mesh file, a
sweep's ``sweep.nc`` (a grid of dotted parameter names with a failed run and
time series; a list of changes), an ensemble's ``sweep.nc`` (with a ``solver``
dimension of text values). Each case is a 4 m square net, 0.05 s: a run takes
well under a second.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
from distributed import LocalCluster

import pynet
import pynet.dataset

DATA = Path(__file__).resolve().parent / "data"
STANDARD_NAMES = DATA / "cf-standard-name-table-v83.xml.gz"
AREA_TYPES = DATA / "area-type-table-v13.xml"
REGIONS = DATA / "standardized-region-list-v5.xml"
#: the CF version every file declares: the newest cfchecker 4.1 knows
CONVENTIONS = "CF-1.8"


def small_case(t_end=0.05):
    net = pynet.rhombic_net(4, diameter=4.0, grid=0.5, mass=0.02)
    return pynet.Case(net, pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0), scene="ground",
                      solver=pynet.Solver(rtol=1e-5, atol=1e-5), output=pynet.Output(t_end=t_end, interval=0.01))


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """The standard-name table, unpacked (it ships gzipped: 4 MB of XML)."""
    folder = tmp_path_factory.mktemp("cf-tables")
    names = folder / "cf-standard-name-table.xml"
    with gzip.open(STANDARD_NAMES) as packed, open(names, "wb") as out:
        shutil.copyfileobj(packed, out)
    return names


def cfchecks(path, tables) -> dict:
    """Run the checker's command line on one file; its counts and messages."""
    result = subprocess.run([sys.executable, "-m", "cfchecker.cfchecks", "-v", "auto", "-s", str(tables),
                             "-a", str(AREA_TYPES), "-r", str(REGIONS), str(path)],
                            capture_output=True, text=True, timeout=300)
    out = result.stdout
    assert "Traceback" not in result.stderr + out, result.stderr + out
    counts = {key: int(re.search(rf"^{key} \w+: (\d+)$", out, re.M).group(1))
              for key in ("ERRORS", "WARNINGS", "INFORMATION")}
    # the shipped tables were read, not fetched: the checker names their versions
    assert "Using Standard Name Table Version 83" in out, out
    assert "Using Area Type Table Version 13" in out and "Using Standardized Region Name Table Version 5" in out
    assert f"Checking against CF Version {CONVENTIONS}" in out, out
    messages, variable = [], None
    for line in out.splitlines():
        if line.startswith("Checking variable: "):
            variable = line.split(": ", 1)[1]
        elif line.startswith(("FATAL", "ERROR:", "WARN:")):
            messages.append((variable, line))
    # the checker's exit status is the error count (or minus the warning count)
    assert result.returncode == (counts["ERRORS"] if counts["ERRORS"] else -counts["WARNINGS"] % 256), out
    return {**counts, "messages": messages, "text": out}


def assert_clean(report, warnings=()):
    """0 errors, and exactly the expected (variable, warning) pairs."""
    errors = [m for m in report["messages"] if not m[1].startswith("WARN")]
    assert report["ERRORS"] == 0 and not errors, report["text"]
    found = sorted(m for m in report["messages"] if m[1].startswith("WARN"))
    assert found == sorted(warnings), report["text"]
    assert report["WARNINGS"] == len(warnings), report["text"]


# ------------------------------------------------------------ trajectories
@pytest.fixture(scope="module")
def trajectories(tmp_path_factory):
    """One case run by both doors, and a net without elements (with the
    crossing watch on), a run with contact and one with the watch."""
    folder = tmp_path_factory.mktemp("cf-trajectories")
    case = small_case()
    namelist = case.write(folder, "case")
    result = subprocess.run([pynet._core.executable(), "-q", str(namelist), "-o", str(folder / "exe.nc")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    case.run(folder / "python.nc").close()
    loose = pynet.Mesh(position=[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], element_nodes=np.zeros((0, 2), int),
                       rest_length=[], diameter=[], point_mass=[1.0, 2.0])
    # with the crossing watch: a net with no element has no pair to cross, and its counts are still CF-clean
    pynet.Case(loose, output=pynet.Output(t_end=0.01, interval=0.005, crossings=True)).run(
        folder / "no_elements.nc").close()
    # the entanglement indexes: with contact (pairs, clusters, lasting
    # contacts, crossings prevented) from Python, the crossing watch from the executable
    case.replace(contact=pynet.Contact(enabled=True)).run(folder / "contact.nc").close()
    watched = case.replace(output=pynet.Output(t_end=0.05, interval=0.01, crossings=True)).write(folder, "watched")
    result = subprocess.run([pynet._core.executable(), "-q", str(watched), "-o", str(folder / "crossings.nc")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return folder


@pytest.mark.parametrize("name", ["exe.nc", "python.nc", "no_elements.nc", "contact.nc", "crossings.nc"])
def test_trajectory_passes_the_checker_without_a_warning(trajectories, tables, name):
    path = trajectories / name
    with netCDF4.Dataset(path) as nc:
        assert nc.Conventions == CONVENTIONS and nc.featureType == "trajectory" and nc.status == "completed"
        assert ("element" in nc.dimensions) == (name != "no_elements.nc")  # both schemas are checked
        # only what the run modelled: contact indexes with contact, a crossing
        # count with either (the watch is off by default)
        assert ("pairs_in_contact" in nc.variables) == (name == "contact.nc")
        assert ("crossings_prevented" in nc.variables) == (name == "contact.nc")
        assert ("crossings_occurred" in nc.variables) == (name in ("crossings.nc", "no_elements.nc"))
        if name == "no_elements.nc":
            # a net with no element has no pair to cross
            assert nc.variables["crossings_occurred"][:].tolist() == [0, 0, 0]
    assert_clean(cfchecks(path, tables))


def test_trajectory_time_is_seconds_since_the_launch_and_nodes_are_the_trajectories(trajectories):
    with netCDF4.Dataset(trajectories / "exe.nc") as nc:
        time = nc.variables["time"]
        assert time.units == pynet.dataset.TIME_UNITS and time.calendar == pynet.dataset.TIME_CALENDAR
        assert time.standard_name == "time" and time[0] == 0.0
        node = nc.variables["node"]
        assert node.cf_role == "trajectory_id" and node.dimensions == ("node",)
        np.testing.assert_array_equal(node[:], np.arange(len(nc.dimensions["node"])))
        # the one cf_role of the file; the trajectories are the position's node dimension
        assert [n for n, v in nc.variables.items() if "cf_role" in v.ncattrs()] == ["node"]
        assert nc.variables["position"].dimensions == ("time", "node", "spatial")
        # no standard name made up: time's is the only one
        assert [n for n, v in nc.variables.items() if "standard_name" in v.ncattrs()] == ["time"]
    # pynet keeps float seconds; xarray's default decoding would give dates from the nominal 2000-01-01
    with pynet.open_dataset(trajectories / "exe.nc") as ds:
        assert ds.time.dtype == np.float64
        np.testing.assert_allclose(ds.time.values, np.arange(6) * 0.01, rtol=0, atol=1e-15)
        assert ds.node.dtype == np.int64 and ds.node.attrs["cf_role"] == "trajectory_id"
    with xr.open_dataset(trajectories / "exe.nc", engine="netcdf4") as decoded:
        assert decoded.time.values[0] == np.datetime64("2000-01-01T00:00:00")
        assert decoded.time.values[-1] - decoded.time.values[0] == np.timedelta64(50, "ms")


# -------------------------------------------------------------- mesh files
def test_mesh_file_passes_the_checker_without_a_warning(tmp_path, tables):
    mesh = small_case().mesh
    n = mesh.n_element
    # every optional variable written: per-element material too
    mesh = dataclasses.replace(mesh, density=np.full(n, 1440.0), modulus=np.full(n, 200e9),
                               stress_coefficients=np.tile([200e9, 0.0, 0.0, 0.0], (n, 1)),
                               damping_ratio=np.full(n, 0.1))
    pynet.write_mesh(mesh, tmp_path / "mesh.nc")
    with netCDF4.Dataset(tmp_path / "mesh.nc") as nc:
        assert nc.Conventions == CONVENTIONS
        assert len(nc.variables) == 13
        assert all("units" in v.ncattrs() and "long_name" in v.ncattrs() for v in nc.variables.values())
    assert_clean(cfchecks(tmp_path / "mesh.nc", tables))


# ------------------------------------------------------ sweeps, ensembles
@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  env={"OMP_NUM_THREADS": "1"}) as cluster:
        yield cluster.scheduler_address


def units_warning(variable):
    return (variable, "WARN: (3.1): units attribute should be present")


def test_sweep_file_passes_the_checker(cluster, tmp_path, tables):
    # 95 degrees cannot be built: a failed run's NaN and its error text are in the file too
    grid = {"launch.angle": [20.0, 95.0], "solver.rtol": [1e-5, 1e-6]}
    result = pynet.sweep(small_case(), grid, folder=tmp_path / "grid", scheduler=cluster, time_series=True,
                         units={"launch.angle": "degree"})
    assert result.attrs["runs_failed"] == 2 and result.attrs["runs_completed"] == 2
    path = tmp_path / "grid" / "sweep.nc"
    with netCDF4.Dataset(path) as nc:
        assert nc.Conventions == CONVENTIONS
        # CF names for the dimensions, the parameters' own names in an attribute
        assert nc.variables["max_projected_area"].dimensions == ("launch_angle", "solver_rtol")
        assert nc.variables["launch_angle"].sweep_parameter == "launch.angle"
        assert nc.variables["launch_angle"].units == "degree"
        # text as char arrays, not variable-length strings
        assert nc.variables["status"].dtype == np.dtype("S1") and nc.variables["error"].dtype == np.dtype("S1")
        assert nc.variables["time"].units == pynet.dataset.TIME_UNITS
        assert not any("_FillValue" in nc.variables[name].ncattrs() for name in ("launch_angle", "solver_rtol", "time"))
    # the one warning left: pynet does not know solver.rtol's units, and none were given (docs/output.md)
    assert_clean(cfchecks(path, tables), [units_warning("solver_rtol")])
    with pynet.open_dataset(path) as kept:
        xr.testing.assert_identical(kept.load(), result)
        assert kept.error.sel({"launch.angle": 95.0, "solver.rtol": 1e-5}).item().startswith("InputError: launch")

    # a list of changes: the parameters are coordinates along `run`, one of them text
    changes = [{"solver.method": "dopri5", "solver.rtol": 1e-5}, {"solver.method": "dop853", "solver.rtol": 1e-6}]
    result = pynet.sweep(small_case(), changes=changes, folder=tmp_path / "list", scheduler=cluster,
                         units={"solver.rtol": "1"})
    assert result.attrs["runs_completed"] == 2
    path = tmp_path / "list" / "sweep.nc"
    with netCDF4.Dataset(path) as nc:
        assert nc.variables["solver_method"].dimensions[0] == "run" and nc.variables["solver_method"].dtype == "S1"
    assert_clean(cfchecks(path, tables))
    with pynet.open_dataset(path) as kept:
        xr.testing.assert_identical(kept.load(), result)


def test_ensemble_file_passes_the_checker(cluster, tmp_path, tables):
    solvers = {"loose": pynet.Solver(rtol=1e-4, atol=1e-4), "tight": pynet.Solver(rtol=1e-6, atol=1e-6)}
    result = pynet.ensemble(small_case(), n=2, folder=tmp_path, scheduler=cluster, solvers=solvers)
    assert (result.status == "completed").all()
    path = tmp_path / "sweep.nc"
    with netCDF4.Dataset(path) as nc:
        assert nc.Conventions == CONVENTIONS
        # CF coordinate variables are numeric: the solver names are an auxiliary label variable
        assert "solver" not in nc.variables and nc.variables["solver_label"].dimensions[0] == "solver"
        assert nc.variables["member"].units == "1"
    assert_clean(cfchecks(path, tables))
    with pynet.open_dataset(path) as kept:
        assert kept.solver.values.tolist() == ["loose", "tight"]
        # the file is the sweep's result: the ensemble adds its statistics and attributes in memory only
        expected = result[list(kept.data_vars)]
        expected.attrs = {k: v for k, v in result.attrs.items() if not k.startswith("ensemble_")}
        xr.testing.assert_identical(kept.load(), expected)


def test_sweep_file_names_round_trip_without_runs(tmp_path, tables):
    """to_file/from_file on a made-up result: a name with a leading digit, a
    text dimension, a bool dimension, and a CF name already taken by an index."""
    from pynet.sweep import from_file, to_file

    def parameter(name, values, **units):
        return (name, values, {"long_name": f"swept parameter {name}", "sweep_parameter": name, **units})

    dims = ("launch.angle", "2nd.try", "solver.method", "output.write_tension")
    shape = (2, 1, 2, 2)
    result = xr.Dataset(
        {"launch_angle": (dims, np.arange(8.0).reshape(shape), {"units": "m", "long_name": "an index"}),
         "status": (dims, np.full(shape, "completed"), {"long_name": "status"})},
        coords={"launch.angle": parameter("launch.angle", [20.0, 30.0], units="degree"),
                "2nd.try": parameter("2nd.try", [1], units="1"),
                "solver.method": parameter("solver.method", ["dopri5", "dop853"]),
                "output.write_tension": parameter("output.write_tension", [True, False], units="1")},
        attrs={"Conventions": CONVENTIONS, "sweep_dimensions": json.dumps(list(dims))})
    on_disk, encoding = to_file(result)
    assert set(on_disk.sizes) == {"launch_angle_", "p_2nd_try", "solver_method", "output_write_tension"}
    assert "solver_method_label" in on_disk.coords and "solver_method" not in on_disk.variables
    on_disk.to_netcdf(tmp_path / "made.nc", engine="netcdf4", encoding=encoding)
    assert_clean(cfchecks(tmp_path / "made.nc", tables))
    with pynet.open_dataset(tmp_path / "made.nc") as kept:
        xr.testing.assert_identical(kept.load(), result)
    # in memory too, before any file: the renaming undone
    xr.testing.assert_identical(from_file(on_disk), result)


def test_units_must_name_swept_parameters(tmp_path):
    with pytest.raises(pynet.InputError, match="units given for 'launch.speed', which is not a swept parameter"):
        pynet.sweep(small_case(), {"launch.angle": [20.0]}, folder=tmp_path, units={"launch.speed": "m s-1"})
    with pytest.raises(pynet.InputError, match="the units of 'launch.angle' must be a non-empty string"):
        pynet.sweep(small_case(), {"launch.angle": [20.0]}, folder=tmp_path, units={"launch.angle": ""})
    assert not list(tmp_path.iterdir())  # refused before anything ran
