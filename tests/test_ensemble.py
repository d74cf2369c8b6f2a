"""pynet.ensemble: seeded members reproduce bit for bit; on a non-chaotic
case (a pendulum on a taut tether) the spread is proportional to the
perturbation's amplitude; the statistics are numpy's on the members; the
error-against-spread verdict follows the spread.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import xarray as xr

import pynet
from pynet.cli import main as cli_main
from pynet.ensemble import Perturbation, error_against_spread, member_case

# declared dependencies: a missing one fails here rather than skipping the file
import cloudpickle  # noqa: E402
import scipy.stats as scipy_stats  # noqa: E402

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this module

G = 9.80665


def small_net():
    net = pynet.rhombic_net(4, diameter=4.0, grid=0.5, mass=0.02)
    return pynet.Case(net, pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0), scene="vacuum",
                      solver=pynet.Solver(rtol=1e-5, atol=1e-5), output=pynet.Output(t_end=0.25, interval=0.01))


def pendulum(theta0=0.3, rest=1.0):
    """A 1 kg bob on a 1 m stiff Kevlar tether from a fixed pivot, released at rest at theta0
    with the tether stretched by its static load (4e-4 m), no air: 1 s. Perturbations well
    below that stretch keep the tether taut: a smooth, non-chaotic motion."""
    d = 0.5e-3
    stiffness = pynet.KEVLAR_49.modulus * math.pi * d**2 / 4 / rest
    length = rest + (1.0 + 0.5 * pynet.KEVLAR_49.density * math.pi * d**2 / 4 * rest) * G * math.cos(theta0) / stiffness
    mesh = pynet.Mesh(position=[[0, 0, 0], [length * math.sin(theta0), 0, -length * math.cos(theta0)]],
                      element_nodes=[[0, 1]], rest_length=[rest], diameter=[d], point_mass=[0.0, 1.0],
                      hold_group=[-1, 0])
    return pynet.Case(mesh=mesh, scene=pynet.Scene("ground", air_density=0.0),
                      material=pynet.Material(damping_ratio=0.05), solver=pynet.Solver(rtol=1e-8, atol=1e-10),
                      output=pynet.Output(t_end=1.0, interval=0.02))


def bob(ds):
    """The bob's coordinates over time (the pendulum has no net indexes)."""
    x = ds.position.isel(node=1)
    return xr.Dataset({"bob_x": x.sel(spatial="x", drop=True).assign_attrs(units="m", long_name="bob x"),
                       "bob_z": x.sel(spatial="z", drop=True).assign_attrs(units="m", long_name="bob z")})


def test_member_perturbation_moves_the_free_and_stowed_nodes_only():
    case = small_net()
    perturb = Perturbation(position=1e-3, launch={"angle": scipy_stats.norm(25.0, 1.0)})
    first, again, other = (member_case(case, perturb, 7, k) for k in (3, 3, 4))
    np.testing.assert_array_equal(first.mesh.position, again.mesh.position)
    moved = first.mesh.position - case.replace(launch=pynet.two_step(
        10.0, 15.0, first.mesh.attributes["ensemble_launch_angle"], 0.5, bullet_mass=1.0)).initial_mesh.position
    held = case.initial_mesh.hold_group > 0  # the bullets, held at the mouth until the trigger
    assert held.sum() == 4 and np.all(moved[held] == 0)
    assert np.all(moved[~held] != 0)
    assert 0.7e-3 < moved[~held].std() < 1.3e-3  # 3 x 45 normal draws of sd 1 mm
    assert first.mesh.attributes["ensemble_launch_angle"] != other.mesh.attributes["ensemble_launch_angle"]
    with pytest.raises(pynet.InputError, match="no field 'angel'"):
        member_case(case, Perturbation(launch={"angel": scipy_stats.norm(25, 1)}), 0, 0)


def test_seeded_ensemble_reproduces_bit_for_bit(cluster, tmp_path):
    perturb = Perturbation(position=2e-3, launch={"angle": scipy_stats.norm(25.0, 1.0)})
    runs = [pynet.ensemble(small_net(), 3, perturb, seed=11, folder=tmp_path / name,
                           scheduler=cluster.scheduler_address) for name in ("a", "b")]
    other = pynet.ensemble(small_net(), 3, perturb, seed=12, folder=tmp_path / "c", scheduler=cluster.scheduler_address)
    a, b = runs
    assert (a.status == "completed").all()
    assert a.projected_area.dims == ("member", "time")
    for name, value in a.data_vars.items():
        # the deployment to the bit; the timings of the runs (wall and CPU) are not the deployment
        if np.issubdtype(value.dtype, np.floating) and not name.startswith(("wall_time_s", "cpu_time_s")):
            np.testing.assert_array_equal(value.values, b[name].values, err_msg=name)
    # members differ from each other and from another seed's
    assert len(np.unique(a.max_projected_area.values)) == 3
    assert not np.array_equal(a.max_projected_area.values, other.max_projected_area.values)


def test_statistics_are_numpy_on_the_members(cluster, tmp_path):
    result = pynet.ensemble(small_net(), 4, Perturbation(position=5e-3), seed=3, folder=tmp_path,
                            scheduler=cluster.scheduler_address)
    for name in ("projected_area", "D_h", "force_max", "max_projected_area", "opening_time"):
        members = result[name].transpose("member", ...).values
        np.testing.assert_allclose(result[f"{name}_mean"].values, np.nanmean(members, axis=0), rtol=1e-14, atol=0)
        np.testing.assert_allclose(result[f"{name}_std"].values, np.nanstd(members, axis=0, ddof=1),
                                   rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(result[f"{name}_quantile"].values,
                                   np.nanquantile(members, [0.05, 0.25, 0.5, 0.75, 0.95], axis=0), rtol=1e-14)
    assert float(result.projected_area_std.isel(time=-1)) > 0


def test_pendulum_spread_is_proportional_to_the_perturbation(cluster, tmp_path):
    spreads = {}
    for amplitude in (1e-5, 1e-6, 0.0):
        result = pynet.ensemble(pendulum(), 4, Perturbation(position=amplitude), seed=5,
                                folder=tmp_path / f"a{amplitude:g}", scheduler=cluster.scheduler_address,
                                indexes=bob)
        assert (result.status == "completed").all()
        spreads[amplitude] = result.bob_x_std
    # linear response: the same normal draws scaled by the amplitude give a 10 x smaller
    # spread at every time (to O(amplitude / swing) = 1e-3, plus the solver's error);
    # where the members' x happen to agree (the spread passes near 0) the ratio is left out
    assert float(spreads[1e-5].max()) > 1e-6
    counted = spreads[1e-5] > 0.1 * spreads[1e-5].max()
    assert int(counted.sum()) > 30
    ratio = (spreads[1e-5] / spreads[1e-6]).where(counted, drop=True)
    np.testing.assert_allclose(ratio.values, 10.0, rtol=0.01)
    assert float(spreads[0.0].max()) == 0.0  # no perturbation, identical members


def test_error_against_spread_follows_the_spread(cluster, tmp_path):
    solvers = {"loose": pynet.Solver(rtol=1e-6, atol=1e-8), "tight": pynet.Solver(rtol=1e-10, atol=1e-12)}
    verdicts, errors, spreads = {}, {}, {}
    for amplitude in (1e-5, 1e-11):
        result = pynet.ensemble(pendulum(), 3, Perturbation(position=amplitude), seed=1, solvers=solvers,
                                folder=tmp_path / f"a{amplitude:g}", scheduler=cluster.scheduler_address,
                                indexes=bob)
        view = error_against_spread(result, fraction=0.5)
        assert view.attrs["reference"] == "tight"  # the most evaluations
        assert float(view.cost.sel(solver="tight")) > float(view.cost.sel(solver="loose"))
        # the error is the RMS over members of the same member's difference, computed here directly
        x = result.bob_x.transpose("member", "solver", "time").values
        np.testing.assert_allclose(view.bob_x_error.sel(solver="loose").values,
                                   np.sqrt(np.mean((x[:, 0] - x[:, 1]) ** 2, axis=0)), rtol=1e-12)
        assert np.all(view.bob_x_error.sel(solver="tight").values == 0)
        np.testing.assert_allclose(view.bob_x_spread.values, np.std(x[:, 1], axis=0, ddof=1), rtol=1e-12)
        verdicts[amplitude] = view.attrs["recommended"]
        errors[amplitude] = float(view.bob_x_error.sel(solver="loose").max())
        spreads[amplitude] = float(view.bob_x_spread.max())
    # the loose setting's error (1e-9 to 1e-8 m: it grows a little with the radial ringing the
    # perturbation excites) lies far below a spread of microns and far above one of
    # picometres, so the verdict flips
    assert 10 * spreads[1e-11] < errors[1e-11] and errors[1e-5] < 0.01 * spreads[1e-5]
    assert verdicts == {1e-5: "loose", 1e-11: "tight"}


def test_command_line_ensemble(cluster, tmp_path, capsys):
    path = small_net().write(tmp_path, "small")
    code = cli_main(["ensemble", str(path), "-n", "3", "--position", "1e-3", "--seed", "4",
                     "--folder", str(tmp_path / "e"), "--scheduler", cluster.scheduler_address, "-q"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "3 members: 3 completed" in printed and "max_projected_area" in printed
    with pynet.open_dataset(tmp_path / "e" / "sweep.nc") as kept:
        assert kept.sizes["member"] == 3 and (kept.status == "completed").all()
    code = cli_main(["ensemble", str(path), "-n", "3", "--launch", "angle=normal:25,1", "--folder",
                     str(tmp_path / "f"), "-q"])
    assert code == 1
    assert "need a case with a launch" in capsys.readouterr().err


@pytest.mark.parametrize("changes, fragment", [
    (dict(seed=-1), "seed must be an integer >= 0"), (dict(seed=1.7), "seed must be an integer >= 0"),
    (dict(quantiles=[0.5, 1.5]), r"quantiles must be numbers in \[0, 1\]"),
    (dict(n=1), "n \\(members\\) must be an integer >= 2"), (dict(case=42), "case must be a pynet.Case"),
])
def test_bad_ensemble_arguments_are_refused_before_anything_runs(tmp_path, changes, fragment):
    arguments = dict(case=small_net(), n=2, folder=tmp_path / "members")
    arguments.update(changes)
    with pytest.raises(pynet.InputError, match=fragment):
        pynet.ensemble(arguments.pop("case"), arguments.pop("n"), **arguments)
    assert not (tmp_path / "members").exists()


@pytest.mark.parametrize("changes", [dict(position="1"), dict(position=None), dict(launch=[1])])
def test_bad_perturbations_are_refused(changes):
    with pytest.raises(pynet.InputError, match="perturbation"):
        Perturbation(**changes)
