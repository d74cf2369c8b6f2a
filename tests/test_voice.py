"""One voice to the user: what pynet prints and says (issue 14 §5).

The command line's summaries (``pynet run``, ``pynet info``, ``pynet demo``),
what ``pynet info`` says of files that are not trajectories, the energy
closure as one measure under one name, the Dask dashboard link of a sweep
or an ensemble, and the error of an import from the source folder.
"""

import re
import shutil
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import pynet
import pynet.cli


def run_module(*args, cwd):
    """``python -m pynet ...`` from a folder that holds no pynet sources."""
    return subprocess.run([sys.executable, "-m", "pynet", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


# ------------------------------------------------ the source folder shadows the package


def test_import_from_the_source_folder_says_it_shadows_the_installed_package(tmp_path):
    """A copy of the package's sources (no compiled extension) first on the
    path, as the repository root is for `python -c` or `python -m pytest`:
    the import says so and how to get out, not "most likely due to a
    circular import". -S keeps an editable install's finder out of the way;
    site-packages stays on the path for numpy and the installed pynet."""
    sources = Path(pynet.__file__).parent
    shutil.copytree(sources, tmp_path / "pynet", ignore=shutil.ignore_patterns("*.so", "*.pyd", "__pycache__"))
    site = sysconfig.get_paths()["purelib"]
    code = f"import sys; sys.path[:0] = [{str(tmp_path)!r}, {site!r}]; import pynet"
    result = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True, cwd=tmp_path,
                            timeout=60)
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: "), result.stderr
    assert "circular import" not in last
    assert "source folder" in last and str(tmp_path / "pynet") in last and "shadows the installed package" in last
    assert "python -m pytest" in last and "pip install" in last


# ------------------------------------------------------------------ builders

def own_net(**changes):
    """A 2 m square net as a user's own pynet.Mesh: the arrays of
    pynet.square_net (bullets of 0.1 kg on the corners, compacted to 60 %,
    the corners moving out at 5 m/s) without its attributes, so no design
    diameter; ground scene with air."""
    net = pynet.square_net(diameter=2.0, grid=0.5, mass=0.01, corner_mass=0.1)
    centre = net.position[net.attributes["centre_node"]]
    position = centre + 0.6 * (net.position - centre)
    velocity = np.zeros_like(position)
    for corner in net.attributes["corner_nodes"]:
        radial = position[corner] - centre
        velocity[corner] = 5.0 * radial / np.linalg.norm(radial)
    mesh = pynet.Mesh(position=position, element_nodes=net.element_nodes, rest_length=net.rest_length,
                      diameter=net.diameter, velocity=velocity, point_mass=net.point_mass)
    options = dict(scene="ground", solver=pynet.Solver(rtol=1e-6, atol=1e-6),
                   output=pynet.Output(t_end=0.1, interval=0.01))
    options.update(changes)
    return pynet.Case(mesh, **options)


def launched_net():
    """A 4 m square net, two-step launch in the ground scene: launch input, gravity and air all do work."""
    net = pynet.rhombic_net(4, diameter=4.0, grid=0.5, mass=0.02)
    return pynet.Case(net, pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0), scene="ground",
                      solver=pynet.Solver(rtol=1e-6, atol=1e-6), output=pynet.Output(t_end=0.2, interval=0.01))


def energy_terms(text):
    """({term: value} of what was supplied, with "supplied" the sum printed;
    {term: value} of where it went; the energy closure) from a summary."""
    lines = text.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("energy budget [J] from t = 0 to "))
    block = []
    for line in lines[k + 1:]:
        if not line.startswith("  "):
            break
        name, value = line[4:].rsplit(None, 1)
        block.append((name.strip(), float(value)))
    names = [name for name, _ in block]
    split = names.index("supplied") + 1
    closure = float(lines[k + 1 + len(block)].split()[2])
    return dict(block[:split]), dict(block[split:]), closure


# ------------------------------------------------------------------ pynet run


@pytest.mark.slow
def test_run_prints_the_summary_without_output_option(tmp_path):
    """`pynet run CASE.nml` (the namelist names the file) prints what pynet-run
    prints, readable, and the run's summary; not a dict of counters."""
    launched_net().replace(output=pynet.Output(t_end=0.05, interval=0.01, file="named.nc")).write(tmp_path, "case")
    result = run_module("run", "case.nml", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "{" not in result.stdout and "'steps_accepted'" not in result.stdout
    lines = result.stdout.splitlines()
    assert lines[0] == "pynet run: case.nml -> named.nc"
    assert "pynet run: completed: named.nc" in lines
    with pynet.open_dataset(tmp_path / "named.nc") as ds:
        assert (f"steps accepted {ds.attrs['steps_accepted']}, rejected {ds.attrs['steps_rejected']}, "
                f"rhs evaluations {ds.attrs['rhs_evaluations']}") in result.stdout
    assert any(line.startswith("energy budget [J] from t = 0 to ") for line in lines)
    quiet = run_module("run", "case.nml", "-o", "quiet.nc", "-q", cwd=tmp_path)
    assert quiet.returncode == 0 and quiet.stdout == "", quiet.stdout


# ------------------------------------------------------- defect 3: a net without elements


@pytest.mark.slow
def test_net_without_elements_is_summarised(tmp_path):
    """A net with no elements is valid (docs/output.md): its file has no
    element dimension, and `pynet run -o` and `pynet info` summarise it
    (they raised KeyError: 'element')."""
    mesh = pynet.Mesh(position=[[0, 0, 0], [1, 0, 0]], element_nodes=np.zeros((0, 2), dtype=int), rest_length=[],
                      diameter=[], velocity=[[1.0, 0, 0], [0, 0, 0]], point_mass=[1.0, 2.0])
    pynet.Case(mesh, output=pynet.Output(t_end=0.1, interval=0.05)).write(tmp_path, "points")
    ran = run_module("run", "points.nml", "-o", "points.nc", cwd=tmp_path)
    assert ran.returncode == 0, ran.stderr
    info = run_module("info", "points.nc", cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    for output in (ran.stdout, info.stdout):
        assert "nodes 2, elements 0, records 3 to t = 0.1 s (completed)" in output
        terms, kept, _ = energy_terms(output)
        # one free node at 1 m/s in vacuum: 0.5 J, kept
        assert terms["kinetic + elastic at t = 0"] == pytest.approx(0.5) and kept["kinetic + elastic at the end"] \
            == pytest.approx(0.5, rel=1e-9)


# --------------------------------------------- the energy closure: one measure, one name


@pytest.mark.slow
def test_energy_closure_is_one_measure_in_the_file_the_budget_and_info(tmp_path):
    """The file's energy_closure, energy_budget(ds).energy_closure and the
    number `pynet info` prints are the same: the largest drift of the budget
    over the records relative to the largest kinetic + elastic energy."""
    path = tmp_path / "launch.nc"
    launched_net().run(path).close()
    with pynet.open_dataset(path) as ds:
        budget = pynet.energy_budget(ds)
        by_hand = float(np.abs(budget.closure).max()) / float((ds.energy_kinetic + ds.energy_elastic).max())
        assert float(budget.energy_closure) == pytest.approx(ds.attrs["energy_closure"], rel=1e-12)
        assert float(budget.energy_closure) == pytest.approx(by_hand, rel=1e-12)
        assert budget.energy_closure.attrs["units"] == "1" and budget.closure.attrs["units"] == "J"
        file_value = ds.attrs["energy_closure"]
    assert 0 < file_value < 1e-3
    info = run_module("info", path, cwd=tmp_path)
    _, _, printed = energy_terms(info.stdout)
    assert printed == pytest.approx(file_value, rel=1e-2)
    assert "(relative)" not in info.stdout


def test_energy_terms_printed_add_up(tmp_path):
    """The summary's budget: what was there + launch input + gravity's and
    air's work = what is left + what damping took + the integration error,
    each term visible and their sums right to the digits printed."""
    path = tmp_path / "launch.nc"
    launched_net().run(path).close()
    with pynet.open_dataset(path) as ds:
        text = pynet.cli.summarise(ds)
        dissipated = float(ds.energy_damping[-1])
    terms, kept, _ = energy_terms(text)
    total = terms.pop("supplied")
    assert set(terms) == {"kinetic + elastic at t = 0", "launch input", "work by gravity", "work by air"}
    assert terms["launch input"] > 0 and terms["work by gravity"] > 0 and terms["work by air"] < 0
    assert sum(terms.values()) == pytest.approx(total, rel=1e-5)
    assert kept["dissipated by damping"] == pytest.approx(dissipated, rel=1e-5)
    assert (kept["kinetic + elastic at the end"] + kept["dissipated by damping"]
            + kept["unaccounted (integration error)"]) == pytest.approx(total, rel=1e-5)
    assert abs(kept["unaccounted (integration error)"]) < 1e-4 * total


@pytest.mark.slow
def test_demo_summary_shows_the_launch_input_and_gravity_work(tmp_path, capsys):
    assert pynet.cli.main(["demo", "--output-dir", str(tmp_path), "-q"]) == 0
    out = capsys.readouterr().out
    terms, kept, closure = energy_terms(out)
    assert terms["launch input"] > 0 and terms["work by gravity"] > 0
    total = terms.pop("supplied")
    assert sum(terms.values()) == pytest.approx(total, rel=1e-5)
    assert sum(kept.values()) == pytest.approx(total, rel=1e-5)
    with pynet.open_dataset(tmp_path / "demo.nc") as ds:
        assert closure == pytest.approx(ds.attrs["energy_closure"], rel=1e-2)


# ----------------------------------------------------- pynet info on other pynet files


@pytest.mark.slow
def test_info_on_a_mesh_file_says_what_it_is(tmp_path):
    net = pynet.rhombic_net(6, diameter=4.0, grid=1.0, mass=0.05)
    pynet.write_mesh(net, tmp_path / "hexagon_mesh.nc")
    result = run_module("info", "hexagon_mesh.nc", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "a pynet mesh file" in result.stdout
    assert f"nodes {net.n_node}, elements {net.n_element}" in result.stdout
    assert "outline hexagon" in result.stdout and "design_diameter 4" in result.stdout


def test_info_on_a_netcdf_file_of_another_kind_says_so(tmp_path):
    import netCDF4

    with netCDF4.Dataset(tmp_path / "other.nc", "w") as nc:
        nc.createDimension("x", 2)
        nc.createVariable("temperature", "f8", ("x",))[:] = [1.0, 2.0]
    result = run_module("info", "other.nc", cwd=tmp_path)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert result.stderr.startswith("error: info: 'other.nc' is NetCDF but not a pynet file")
    assert "temperature" in result.stderr


# ------------------------------ sweeps and ensembles: dashboard, names, failed members


def test_summary_of_a_users_own_net_without_design_diameter():
    """Defect 4: ds.pynet.summary() of a case built from a user's pynet.Mesh
    raised KeyError: 'design_diameter'. The indexes that need the design area
    are NaN, with a note; every other index is computed."""
    ds = own_net().run()
    summary = ds.pynet.summary()
    for name in ("effective_time", "effective_distance", "design_area"):
        assert np.isnan(float(summary[name])), name
    assert "design_diameter" in summary.attrs["note"]
    for name in ("max_projected_area", "opening_time", "max_D_h", "max_internal_diameter", "max_external_diameter",
                 "max_deployment_radius", "force_overall_max", "final_energy_attenuation"):
        assert np.isfinite(float(summary[name])), name
    # the bullets' polygon is the compacted square moving out at 5 m/s: D_h grows from 0.6 x the diagonal
    assert float(summary.max_D_h) > 0.6 * 2.0


@pytest.fixture(scope="module")
def own_sweep(tmp_path_factory):
    """A sweep of a user's own net over max_steps: 1.5 is not an integer (the
    core refuses the namelist), 10**6 runs; on its LocalCluster of one worker,
    with the progress bar (so the dashboard line)."""
    folder = tmp_path_factory.mktemp("own_sweep")
    capture = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys
            sys.path.insert(0, {str(Path(__file__).parent)!r})
            import pynet, test_voice
            result = pynet.sweep(test_voice.own_net(), {{"solver.max_steps": [1.5, 1000000]}},
                                 folder={str(folder)!r}, n_workers=1, progress=True)
            import pynet.cli
            print("\\n".join(pynet.cli.failures(result)))
            """)], capture_output=True, text=True, timeout=300, cwd=folder)
    assert capture.returncode == 0, capture.stderr
    return folder, capture


@pytest.mark.slow
def test_sweep_of_a_users_own_net_completes(own_sweep):
    folder, _ = own_sweep
    with pynet.open_dataset(folder / "sweep.nc") as result:
        status = dict(zip(result["solver.max_steps"].values.tolist(), result.status.values.tolist()))
        assert status == {1.5: "failed", 1000000.0: "completed"}
        completed = result.sel({"solver.max_steps": 1000000.0})
        assert np.isfinite(float(completed.max_projected_area)) and np.isnan(float(completed.effective_time))


def test_failed_member_message_names_the_member_not_a_temporary_file(own_sweep):
    """Defect 21: the error named /tmp/pynet-case-.../case.nml, gone with the run."""
    folder, capture = own_sweep
    with pynet.open_dataset(folder / "sweep.nc") as result:
        error = str(result.error.sel({"solver.max_steps": 1.5}).values)
    assert error.startswith("InputError: the case's namelist") and "max_steps" in error, error
    assert "pynet-case-" not in error and "/tmp" not in error
    failed = [line for line in capture.stdout.splitlines() if line.startswith("failed: ")]
    assert failed == [f"failed: solver.max_steps=1.5: {error}"]


def test_sweep_prints_the_dask_dashboard_link(own_sweep):
    _, capture = own_sweep
    line = next(line for line in capture.stderr.splitlines() if "dashboard" in line)
    assert re.fullmatch(r"pynet sweep: Dask dashboard at http://\S+:\d+/status", line), line
    assert "pynet sweep" in capture.stderr and "pynet ensemble" not in capture.stderr


def test_dashboard_dependency_is_declared():
    """distributed serves its dashboard only with bokeh: a declared dependency."""
    import importlib.metadata

    requirements = importlib.metadata.requires("pynet")
    assert any(re.match(r"bokeh\b", requirement) for requirement in requirements), requirements
    import bokeh  # noqa: F401


def test_info_on_a_sweep_says_what_it_is(own_sweep):
    folder, _ = own_sweep
    result = run_module("info", "sweep.nc", cwd=folder)
    assert result.returncode == 0, result.stderr
    assert "a pynet parameter sweep" in result.stdout
    assert "2 runs: 1 completed, 1 failed" in result.stdout
    assert "parameter solver.max_steps: 1.5, 1e+06" in result.stdout


@pytest.mark.slow
def test_ensemble_says_ensemble(tmp_path):
    """The ensemble's progress bar, dashboard line, title and `pynet info` say
    "ensemble", not "parameter sweep"."""
    folder = tmp_path / "e"
    capture = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys
            sys.path.insert(0, {str(Path(__file__).parent)!r})
            import pynet, test_voice
            case = test_voice.own_net(output=pynet.Output(t_end=0.02, interval=0.01))
            result = pynet.ensemble(case, 2, folder={str(folder)!r}, n_workers=1, progress=True)
            print(result.attrs["title"])
            """)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert capture.returncode == 0, capture.stderr
    assert capture.stdout.strip() == "pynet ensemble: indexes of each member"
    assert "pynet ensemble: Dask dashboard at http" in capture.stderr
    assert "pynet ensemble:" in capture.stderr and "member" in capture.stderr
    assert "sweep" not in capture.stderr
    info = run_module("info", folder / "sweep.nc", cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert "a pynet ensemble" in info.stdout and "2 members: 2 completed, 0 failed" in info.stdout
    with xr.open_dataset(folder / "sweep.nc") as kept:
        assert kept.attrs["title"] == "pynet ensemble: indexes of each member"
