"""The ready cases of cases/: the committed namelists are what
cases/make_cases.py writes, every case starts in the core, and the small ones
run to the end with the executable, matching the Python door."""

from __future__ import annotations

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


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_namelist_is_what_make_cases_writes(name, tmp_path):
    written = MAKE.CASES[name]().write(tmp_path, name)
    assert f90nml.read(written).todict() == f90nml.read(CASES / f"{name}.nml").todict()
    committed_mesh = CASES / f"{name}_mesh.nc"
    if committed_mesh.exists():
        fresh, kept = pynet.read_mesh(tmp_path / f"{name}_mesh.nc"), pynet.read_mesh(committed_mesh)
        for field in ("position", "velocity", "element_nodes", "rest_length", "diameter", "point_mass",
                      "hold_group", "release_velocity"):
            np.testing.assert_array_equal(getattr(fresh, field), getattr(kept, field), err_msg=field)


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


@pytest.mark.parametrize("name", ["quick", "quick_two_step", "demo"])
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
