"""pynet.sweep on a local Dask cluster: one task per run, each result the
same as running that case directly in this process; failed runs recorded
and the sweep going on; a sweep killed midway and started again reusing
exactly the runs that had completed; the command-line form.

Every case is a 4 m square net (49 nodes), 0.2-0.3 s of deployment: a run
takes well under a second.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr

import pynet
from pynet.cli import main as cli_main
from pynet.sweep import apply_changes, case_fingerprint, run_file

# a declared dependency: a missing one fails here rather than skipping the file
import cloudpickle  # noqa: E402

# the workers cannot import this test module: ship its functions (the base worker_case) by value
cloudpickle.register_pickle_by_value(sys.modules[__name__])
CASES = Path(__file__).resolve().parent.parent / "cases"


def small_case(t_end=0.25):
    net = pynet.rhombic_net(4, diameter=4.0, grid=0.5, mass=0.02)
    return pynet.Case(net, pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0), scene="vacuum",
                      solver=pynet.Solver(rtol=1e-5, atol=1e-5), output=pynet.Output(t_end=t_end, interval=0.01))


def direct_summary(case):
    """The indexes of a case run here, in-process, without Dask."""
    ds = case.run()
    return {name: float(value) for name, value in ds.pynet.summary().items()}


def worker_case(angle):
    """A case that records where it was built (its worker's pid and OpenMP setting) in its file."""
    case = small_case(0.1).replace(launch=pynet.two_step(10.0, 15.0, angle, 0.5, bullet_mass=1.0))
    case.mesh.attributes.update(worker_pid=os.getpid(), worker_omp_threads=os.environ.get("OMP_NUM_THREADS", ""))
    return case


def test_grid_sweep_matches_direct_runs_and_records_its_parameters(cluster, tmp_path):
    base = small_case()
    grid = {"launch.angle": [20.0, 35.0], "launch.ignition_length": [0.4, 0.8]}
    result = pynet.sweep(base, grid, folder=tmp_path, scheduler=cluster.scheduler_address, time_series=True)
    assert result.status.dims == ("launch.angle", "launch.ignition_length")
    assert result["launch.angle"].values.tolist() == [20.0, 35.0]
    assert result["launch.ignition_length"].values.tolist() == [0.4, 0.8]
    assert (result.status == "completed").all() and not result.reused.any()
    for angle in grid["launch.angle"]:
        for length in grid["launch.ignition_length"]:
            point = result.sel({"launch.angle": angle, "launch.ignition_length": length})
            case = base.replace(launch=pynet.two_step(10.0, 15.0, angle, length, bullet_mass=1.0))
            expected = direct_summary(case)
            for name, value in expected.items():
                assert float(point[name]) == value, name  # the same deterministic run, another process
            # time series and scalar indexes agree (max of the curve = the scalar)
            assert float(point.D_h.max()) == float(point.max_D_h)
            assert float(point.projected_area.max()) == float(point.max_projected_area)
            with netCDF4.Dataset(tmp_path / str(point.file.values)) as nc:
                assert json.loads(nc.sweep_parameters) == {"launch.angle": angle, "launch.ignition_length": length}
                assert nc.sweep_case_fingerprint == case_fingerprint(case)
                assert nc.status == "completed" and nc.launch_angle_deg == angle
    # the ignition length changes the trigger; the angle the spread: every run differs
    assert len(np.unique(result.max_projected_area.values)) == 4
    # the result is also in the folder (under CF names: launch_angle); pynet.open_dataset gives it back whole
    with pynet.open_dataset(tmp_path / "sweep.nc") as kept:
        xr.testing.assert_identical(kept.load(), result)
    with xr.open_dataset(tmp_path / "sweep.nc", engine="netcdf4", decode_times=False) as raw:
        assert raw.status.dims == ("launch_angle", "launch_ignition_length")
        assert raw.launch_angle.attrs["sweep_parameter"] == "launch.angle"


def test_failing_runs_are_recorded_and_the_sweep_goes_on(cluster, tmp_path):
    base = small_case()
    # 95 degrees is outside the launch's range (the case cannot be built); 5 steps cannot reach t_end
    grid = {"launch.angle": [25.0, 95.0], "solver.max_steps": [10_000_000, 5]}
    result = pynet.sweep(base, grid, folder=tmp_path, scheduler=cluster.scheduler_address)
    status = result.status.to_pandas()
    assert status.loc[25.0, 10_000_000] == "completed"
    assert status.loc[25.0, 5] == "failed"
    assert (result.status.sel({"launch.angle": 95.0}) == "failed").all()
    error = result.error.to_pandas()
    assert error.loc[25.0, 5].startswith("SolverError: too many steps: max_steps = 5")
    assert error.loc[95.0, 10_000_000].startswith("InputError: launch: angle")
    assert "[0, 90)" in error.loc[95.0, 10_000_000]
    assert error.loc[25.0, 10_000_000] == ""
    assert np.isnan(result.max_projected_area.sel({"launch.angle": 95.0})).all()
    assert result.attrs["runs_completed"] == 1 and result.attrs["runs_failed"] == 3
    expected = direct_summary(base)
    assert float(result.max_projected_area.sel({"launch.angle": 25.0, "solver.max_steps": 10_000_000})) \
        == expected["max_projected_area"]
    # the solver failure's partial file is kept, says 'failed' and who it was
    with netCDF4.Dataset(tmp_path / str(result.file.sel({"launch.angle": 25.0, "solver.max_steps": 5}).values)) as nc:
        assert nc.status == "failed"
        assert json.loads(nc.sweep_parameters) == {"launch.angle": 25.0, "solver.max_steps": 5}
        assert nc.sweep_case_fingerprint == case_fingerprint(apply_changes(base, {"solver.max_steps": 5}))
    # restarting runs the failed ones again (and fails again), keeps the good one
    again = pynet.sweep(base, grid, folder=tmp_path, scheduler=cluster.scheduler_address)
    assert again.reused.values.tolist() == [[True, False], [False, False]]
    np.testing.assert_array_equal(again.status.values, result.status.values)


def test_a_changed_base_case_is_not_reused(cluster, tmp_path):
    grid = {"launch.angle": [20.0, 30.0]}
    first = pynet.sweep(small_case(), grid, folder=tmp_path, scheduler=cluster.scheduler_address)
    same = pynet.sweep(small_case(), grid, folder=tmp_path, scheduler=cluster.scheduler_address)
    assert same.reused.all() and np.isnan(same.wall_time_s).all()
    np.testing.assert_array_equal(same.max_projected_area.values, first.max_projected_area.values)
    changed = small_case().replace(solver=pynet.Solver(rtol=1e-4, atol=1e-4))
    other = pynet.sweep(changed, grid, folder=tmp_path, scheduler=cluster.scheduler_address)
    assert not other.reused.any() and (other.status == "completed").all()
    assert float(other.max_projected_area[0]) == direct_summary(changed.replace(
        launch=pynet.two_step(10.0, 15.0, 20.0, 0.5, bullet_mass=1.0)))["max_projected_area"]


@pytest.mark.slow
def test_default_local_cluster_uses_one_thread_process_workers(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    result = pynet.sweep(worker_case, {"angle": [20.0, 25.0, 30.0, 35.0]}, folder=tmp_path, n_workers=2)
    # the workers' setting does not leak into the caller's environment
    assert os.environ["OMP_NUM_THREADS"] == "2"
    assert (result.status == "completed").all()
    pids = set()
    for name in result.file.values:
        with netCDF4.Dataset(tmp_path / str(name)) as nc:
            assert nc.worker_omp_threads == "1"
            pids.add(int(nc.worker_pid))
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


def test_list_of_changes_runs_along_a_run_dimension(cluster, tmp_path):
    changes = [{"launch.angle": 20.0, "output.t_end": 0.2}, {"launch.angle": 30.0, "output.t_end": 0.3}]
    result = pynet.sweep(small_case(), changes=changes, folder=tmp_path, scheduler=cluster.scheduler_address,
                         trajectories=True)
    assert result.status.dims == ("run",)
    assert result["launch.angle"].values.tolist() == [20.0, 30.0]
    # trajectories opened lazily over the run files: the shorter run is padded with NaN
    assert result.position.dims == ("run", "time", "node", "spatial") and result.position.chunks is not None
    assert result.sizes["time"] == 31
    assert np.isnan(result.position.isel(run=0, time=-1).values).all()
    with pynet.open_dataset(tmp_path / str(result.file.values[1])) as ds:
        np.testing.assert_array_equal(result.position.isel(run=1).values, ds.position.values)


def test_unknown_parameters_are_refused_before_anything_runs(tmp_path):
    with pytest.raises(pynet.InputError, match=r"'launch.angel'.*TwoStep has no field 'angel'"):
        pynet.sweep(small_case(), {"launch.angel": [1.0]}, folder=tmp_path)
    with pytest.raises(pynet.InputError, match=r"'net.corners'.*group one of launch"):
        pynet.sweep(small_case(), {"net.corners": [3]}, folder=tmp_path)
    with pytest.raises(pynet.InputError, match=r"'corner'.*worker_case\(\) takes angle"):
        pynet.sweep(worker_case, {"corner": [3]}, folder=tmp_path)
    with pytest.raises(pynet.InputError, match="repeats a value"):
        pynet.sweep(small_case(), {"launch.angle": [20.0, 20.0]}, folder=tmp_path)

    def two_arguments(angle, ignition_length):
        return small_case()

    with pytest.raises(pynet.InputError, match=r"two_arguments\(\) cannot be called .*'ignition_length'"):
        pynet.sweep(two_arguments, {"angle": [20.0]}, folder=tmp_path)
    for workers in (0, -1, 1.5, True):
        with pytest.raises(pynet.InputError, match="n_workers must be an integer >= 1"):
            pynet.sweep(small_case(), {"launch.angle": [20.0]}, folder=tmp_path, n_workers=workers)
    assert not list(tmp_path.iterdir())


KILLED_SWEEP = textwrap.dedent("""
    import sys
    import pynet
    sys.path.insert(0, {tests!r})
    from test_sweep import small_case

    if __name__ == "__main__":
        pynet.sweep(small_case(0.6), {{"launch.angle": [15.0, 20.0, 25.0, 30.0, 35.0, 40.0]}},
                    folder={folder!r}, n_workers=1)
""")


@pytest.mark.slow
def test_restart_after_killing_the_sweep_midway(tmp_path):
    folder = tmp_path / "runs"
    script = tmp_path / "sweep.py"
    script.write_text(KILLED_SWEEP.format(tests=str(Path(__file__).parent), folder=str(folder)))
    process = subprocess.Popen([sys.executable, "-P", str(script)], start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        # one worker runs one case at a time: a third file means two have completed and one is running
        deadline = time.monotonic() + 120
        while len(list(folder.glob("run-*.nc"))) < 3:
            assert process.poll() is None, process.stderr.read().decode()
            assert time.monotonic() < deadline
            time.sleep(0.01)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the sweep, its scheduler and its worker, mid-run
        process.wait()
    angles = [15.0, 20.0, 25.0, 30.0, 35.0, 40.0]
    before = {}
    for path in folder.glob("run-*.nc"):
        try:
            with netCDF4.Dataset(path) as nc:
                done = nc.status == "completed"
        except OSError:  # killed while HDF5 was writing its header
            done = False
        before[path.name] = (done, path.stat().st_mtime_ns)
    complete = {name for name, (done, _) in before.items() if done}
    assert 2 <= len(complete) < len(angles)
    assert len(complete) < len(before) or len(before) < len(angles)  # killed midway: something left to do

    result = pynet.sweep(small_case(0.6), {"launch.angle": angles}, folder=folder, n_workers=1)
    assert (result.status == "completed").all()
    reused = {str(name) for name, flag in zip(result.file.values, result.reused.values) if flag}
    assert reused == complete  # exactly the runs that had completed, and only those
    for name in complete:
        assert (folder / name).stat().st_mtime_ns == before[name][1]  # not rewritten
    for angle in angles:  # every run, reused or rerun, is the run of its case
        case = apply_changes(small_case(0.6), {"launch.angle": angle})
        point = result.sel({"launch.angle": angle})
        assert str(point.file.values) == run_file({"launch.angle": angle})
        assert float(point.max_projected_area) == direct_summary(case)["max_projected_area"]


def test_command_line_sweep_of_a_namelist(cluster, tmp_path, capsys):
    folder = tmp_path / "cli"
    code = cli_main(["sweep", str(CASES / "quick.nml"), "--grid", "solver.rtol=1e-6,1e-8",
                     "--grid", "output.t_end=0.02,0.03", "--folder", str(folder),
                     "--scheduler", cluster.scheduler_address, "-q"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "2 x 2 runs: 4 completed, 0 failed, 0 reused" in printed
    with pynet.open_dataset(folder / "sweep.nc") as result:
        assert result.status.dims == ("solver.rtol", "output.t_end")
        assert result["solver.rtol"].values.tolist() == [1e-6, 1e-8]
        assert (result.status == "completed").all()
        case = pynet.Case.from_namelist(CASES / "quick.nml")
        changed = apply_changes(case, {"solver.rtol": 1e-8, "output.t_end": 0.03})
        assert float(result.max_deployment_radius.sel({"solver.rtol": 1e-8, "output.t_end": 0.03})) \
            == direct_summary(changed)["max_deployment_radius"]
    code = cli_main(["sweep", str(CASES / "quick.nml"), "--grid", "launch.angle=20", "--folder", str(folder), "-q"])
    assert code == 1
    assert "no launch" in capsys.readouterr().err
