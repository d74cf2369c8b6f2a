"""The ready cases of cases/: the committed namelists are what
cases/make_cases.py writes, every case starts in the core, and the small ones
run to the end with the executable, matching the Python door."""

from __future__ import annotations

import dataclasses
import importlib.util
import subprocess
from pathlib import Path

import f90nml
import numpy as np
import pytest

import pynet

CASES = Path(__file__).resolve().parent.parent / "cases"


def _make_cases():
    spec = importlib.util.spec_from_file_location("make_cases", CASES / "make_cases.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MAKE = _make_cases()
COMMITTED = sorted(path.stem for path in CASES.glob("*.nml"))


def test_every_case_builder_has_a_committed_namelist_and_back():
    assert sorted(MAKE.CASES) == COMMITTED


#: How far a committed mesh may be from one written here. The folds and
#: launch velocities come from numpy's float64 sin, cos and arctan2, which take
#: other SIMD paths on another CPU or numpy build; numpy's own accuracy tests
#: hold each path to within 2-4 ulps of the true value, so two paths differ by a
#: few ulps of the value's scale (the committed files differ from this CPU's by
#: up to 1.5 ulps of the largest coordinate). 8 ulps of a field's largest
#: magnitude bounds that with room; any real change of the fold, the grid or a
#: launch parameter moves values by 10^6 ulps or more. Counts and topology
#: (integers, strings) stay exact.
ULPS = 8


def _assert_same_values(fresh, kept, name):
    fresh, kept = np.asarray(fresh), np.asarray(kept)
    assert fresh.shape == kept.shape and fresh.dtype.kind == kept.dtype.kind, name
    if kept.dtype.kind == "f":
        scale = float(np.max(np.abs(kept))) if kept.size else 0.0
        np.testing.assert_allclose(fresh, kept, rtol=0, atol=ULPS * np.spacing(scale), err_msg=name)
    else:
        np.testing.assert_array_equal(fresh, kept, err_msg=name)


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_namelist_is_what_make_cases_writes(name, tmp_path):
    written = MAKE.CASES[name]().write(tmp_path, name)
    # the namelist holds the builders' constants, not computed values: exact
    assert f90nml.read(written).todict() == f90nml.read(CASES / f"{name}.nml").todict()
    committed_mesh = CASES / f"{name}_mesh.nc"
    if committed_mesh.exists():
        fresh, kept = pynet.read_mesh(tmp_path / f"{name}_mesh.nc"), pynet.read_mesh(committed_mesh)
        for field in dataclasses.fields(pynet.Mesh):
            if field.name == "attributes":
                continue
            a, b = getattr(fresh, field.name), getattr(kept, field.name)
            assert (a is None) == (b is None), field.name
            if b is not None:
                _assert_same_values(a, b, field.name)
        assert fresh.attributes.keys() == kept.attributes.keys()
        for key, value in kept.attributes.items():
            if isinstance(value, str):
                assert fresh.attributes[key] == value, key
            else:
                _assert_same_values(fresh.attributes[key], value, key)
        # integer topology really is compared exactly
        assert kept.element_nodes.dtype.kind == "i" and kept.hold_group.dtype.kind == "i"


def test_mesh_tolerance_is_ulps_not_a_loose_match():
    """The comparison above takes a few ulps and nothing more: the demo's
    stowed fold scaled by 1 + 1e-9 (a canister radius 0.15 nm off) fails it,
    the same fold moved by half the tolerance passes."""
    position = pynet.read_mesh(CASES / "demo_mesh.nc").position
    with pytest.raises(AssertionError):
        _assert_same_values(position * (1 + 1e-9), position, "position")
    _assert_same_values(position + ULPS / 2 * np.spacing(np.max(np.abs(position))), position, "position")


@pytest.mark.parametrize("name", COMMITTED)
def test_every_case_starts_in_the_core(name, tmp_path):
    """Reading, validation, model building and record 0 (the 56 m meshes are
    written here when the checkout does not have them)."""
    namelist = CASES / f"{name}.nml"
    if not (CASES / f"{name}_mesh.nc").exists():
        namelist = MAKE.CASES[name]().write(tmp_path, name)
    with pynet.Session(namelist, tmp_path / "start.nc") as session:
        done, total, _ = session.progress()
        assert done == 1 and total > 1
    with pynet.open_dataset(tmp_path / "start.nc") as ds:
        assert ds.sizes["time"] == 1 and ds.attrs["status"] == "interrupted"


@pytest.mark.parametrize("name", ["quick", "quick_two_step", pytest.param("demo", marks=pytest.mark.slow)])
def test_small_case_runs_with_the_executable_as_in_python(name, tmp_path):
    result = subprocess.run([pynet._core.executable(), str(CASES / f"{name}.nml"), "-q", "-o", "exe.nc"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    python = pynet.Case.from_namelist(CASES / f"{name}.nml").run()
    with pynet.open_dataset(tmp_path / "exe.nc") as exe:
        assert exe.attrs["status"] == "completed"
        for variable in ("position", "velocity", "tension", "energy_kinetic", "energy_damping"):
            np.testing.assert_array_equal(exe[variable].values, python[variable].values, err_msg=variable)
        # the launch's parameters travel from the mesh file into the output
        if name != "quick":
            assert exe.attrs["launch_scheme"] == "two_step"
