"""Equivalent coarse nets (pynet.fidelity, docs/fidelity.md).

The equivalence is a statement about the sheet: equal areal density, equal
membrane stiffness and equal viscous coefficient per unit width. Those are
checked from the nets' own numbers (mass, cross-section, damping ratio) and,
for the stiffness, through the solver: a uniformly stretched net carries the
same tension per unit width, E A eps / h, on both grids. The two doors (a
Case built in Python, a namelist case read back) must give the same
equivalent case.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
import xarray as xr

import pynet
from pynet.cli import main as cli_main


def _area(net):
    return math.pi / 4 * net.diameter[0] ** 2


def _interior_share(net):
    """n / (n + 1) for a square net of n cells per edge: its 2 (n + 1) lines of
    tether cover the area of 2 n, the boundary lines being whole lines that
    stand for half strips. With the net mass fixed, the interior sheet of an
    n-cell net has that share of the continuum's areal density and stiffness."""
    cells = net.attributes["cells_per_side"]
    return cells / (cells + 1)


@pytest.mark.parametrize("corners", [3, 4, 6, 8])
def test_the_sheet_is_the_same_per_unit_area(corners):
    fine = pynet.rhombic_net(corners, diameter=16.0, grid=0.4, mass=0.16)
    coarse = pynet.equivalent_net(fine, 1.6)
    h0, h = fine.attributes["grid"], coarse.attributes["grid"]
    # the same net mass, so the same mean areal density over the same outline
    assert coarse.tether_mass() == pytest.approx(fine.tether_mass(), rel=1e-12)
    # membrane stiffness per unit width E A / h, kept up to the boundary's share of the tether
    # (the cross-section grows as h / (tether length x h), and the length is ~ 1/h)
    stiffness_ratio = (_area(coarse) / h) / (_area(fine) / h0)
    if corners == 4:
        assert stiffness_ratio == pytest.approx(_interior_share(coarse) / _interior_share(fine), rel=1e-12)
    # a coarser net gives the boundary more of the tether, never the interior more
    assert 0.75 < stiffness_ratio < 1.0
    # viscous coefficient per unit width c l0 / h, with c = 2 zeta A sqrt(E rho) and l0 ~ h:
    # zeta A, kept as E A / h is (the same boundary share)
    zeta0, zeta = fine.material.damping_ratio, coarse.material.damping_ratio
    assert zeta == pytest.approx(zeta0 * h0 / h, rel=1e-12)
    assert (zeta * _area(coarse)) / (zeta0 * _area(fine)) == pytest.approx(stiffness_ratio, rel=1e-12)
    assert coarse.material.density == fine.material.density and coarse.material.modulus == fine.material.modulus
    assert coarse.attributes["equivalent_reference_grid"] == h0
    assert coarse.attributes["equivalent_reference_damping_ratio"] == zeta0


def _stretched_tension_per_width(net, strain=0.01):
    """Mean tension over the elements / grid [N/m] of ``net`` stretched
    uniformly by ``strain`` about its centre, at rest in vacuum."""
    centre = net.position[net.attributes["centre_node"]]
    mesh = replace(net, position=centre + (1.0 + strain) * (net.position - centre), attributes=dict(net.attributes))
    case = pynet.Case(mesh, scene="vacuum", material=net.material, solver=pynet.Solver(method="verlet"),
                      output=pynet.Output(t_end=1e-6, interval=1e-6, write_tension=True))
    ds = case.run()
    tension = ds.tension.isel(time=0).values
    return float(tension.mean() / net.attributes["grid"]), float(tension.mean())


def test_a_stretched_net_carries_the_same_tension_per_unit_width():
    fine = pynet.rhombic_net(4, diameter=8.0, grid=0.5, mass=0.04)
    coarse = pynet.equivalent_net(fine, 1.0)
    strain = 0.01
    per_width_fine, tension_fine = _stretched_tension_per_width(fine, strain)
    per_width_coarse, tension_coarse = _stretched_tension_per_width(coarse, strain)
    # the square net has one rest length: every element carries E A eps exactly
    for net, tension in ((fine, tension_fine), (coarse, tension_coarse)):
        assert tension == pytest.approx(net.material.modulus * _area(net) * strain, rel=1e-9)
    # and the sheet the same tension per unit width, up to the interior's share (_interior_share)
    expected = _interior_share(coarse) / _interior_share(fine)
    assert per_width_coarse / per_width_fine == pytest.approx(expected, rel=1e-9)


def test_an_equivalent_of_an_equivalent_refers_to_the_fine_net():
    fine = pynet.rhombic_net(6, diameter=12.0, grid=0.4, mass=0.1)
    direct = pynet.equivalent_net(fine, 0.8)
    chained = pynet.equivalent_net(pynet.equivalent_net(fine, 2.0), 0.8)
    assert chained.material.damping_ratio == pytest.approx(direct.material.damping_ratio, rel=1e-14)
    np.testing.assert_array_equal(chained.position, direct.position)
    # and back to the fine grid: the fine net itself
    back = pynet.equivalent_net(direct, 0.4)
    assert back.material.damping_ratio == pytest.approx(fine.material.damping_ratio, rel=1e-14)
    np.testing.assert_allclose(back.diameter, fine.diameter, rtol=1e-14)


def _two_step_case(net):
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=0.3, cap_mass=0.2,
                            canister=pynet.Canister(axis=(0.0, 1.0, 0.0)), bullet_drag_area=1e-3)
    return pynet.Case(net, launch, scene="orbit", solver=pynet.Solver(method="verlet", safety=0.5),
                      output=pynet.Output(t_end=0.15, interval=0.05, file="two_step.nc"))


def test_the_namelist_door_gives_the_python_doors_case(tmp_path):
    case = _two_step_case(pynet.rhombic_net(4, diameter=6.0, grid=0.3, mass=0.03))
    from_python = pynet.equivalent_case(case, 0.6)
    path = case.write(tmp_path, "fine")
    from_namelist = pynet.equivalent_case(pynet.Case.from_namelist(path), 0.6)
    a, b = from_python.initial_mesh, from_namelist.initial_mesh
    for name in ("position", "velocity", "point_mass", "drag_area", "hold_group", "release_velocity", "diameter",
                 "rest_length", "element_nodes"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert from_python.initial_triggers == from_namelist.initial_triggers
    assert from_python.material == from_namelist.material
    assert from_namelist.scene == case.scene and from_namelist.solver == case.solver


def test_the_cli_writes_a_case_that_runs(tmp_path, capsys):
    case = _two_step_case(pynet.rhombic_net(6, diameter=6.0, grid=0.3, mass=0.03))
    path = case.write(tmp_path, "fine")
    assert cli_main(["equivalent", str(path), "--grid", "0.6"]) == 0
    out = capsys.readouterr().out
    written = tmp_path / "fine_h0.6.nml"
    assert written.exists() and (tmp_path / "fine_h0.6_mesh.nc").exists() and "damping ratio" in out
    coarse = pynet.Case.from_namelist(written)
    assert coarse.material.damping_ratio == pytest.approx(0.1 * 0.3 / 0.6, rel=1e-9)
    assert coarse.output.file == "fine_h0.6.nc"
    ds = coarse.run(tmp_path / "coarse.nc")
    assert ds.attrs["status"] == "completed"
    # the trigger fired on the coarse net too: the bullets left once the cap had travelled L_s
    assert len(ds.trigger_time) == 1 and 0.09 < float(ds.trigger_time[0]) < 0.15


def test_refusals_name_the_problem(tmp_path, capsys):
    net = pynet.rhombic_net(4, diameter=6.0, grid=0.3, mass=0.03)
    with pytest.raises(pynet.InputError, match="grid"):
        pynet.equivalent_net(net, 0.0)
    with pytest.raises(pynet.InputError, match="grid"):
        pynet.equivalent_net(net, 4.0)
    bare = pynet.Mesh(position=net.position, element_nodes=net.element_nodes, rest_length=net.rest_length,
                      diameter=net.diameter)
    with pytest.raises(pynet.InputError, match="corners"):
        pynet.equivalent_net(bare, 0.6)
    launched = _two_step_case(net).initial_mesh
    with pytest.raises(pynet.InputError, match="equivalent_case"):
        pynet.equivalent_net(launched, 0.6)
    with pytest.raises(pynet.InputError, match="no launch"):
        pynet.equivalent_case(pynet.Case(net, scene="vacuum"), 0.6)
    path = _two_step_case(net).write(tmp_path, "fine")
    assert cli_main(["equivalent", str(path), "--grid", "-1"]) == 1
    assert "grid" in capsys.readouterr().err
    assert cli_main(["equivalent", str(path), "--grid", "0.6", "-o", str(path)]) == 1
    assert "overwrite" in capsys.readouterr().err


def test_air_is_not_equivalent_and_says_so():
    case = _two_step_case(pynet.rhombic_net(4, diameter=6.0, grid=0.3, mass=0.03)).replace(scene="ground")
    with pytest.warns(pynet.AccuracyWarning, match="air drag is not equivalent"):
        pynet.equivalent_case(case, 0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pynet.equivalent_case(case.replace(scene="orbit"), 0.6)


# ------------------------------------------------------------ verdicts on distributions
def _ensemble_like(rng, n, mean_shift=0.0, sd_scale=1.0, times=20):
    """An ensemble result of one index over time: X(m, t) = mu(t) + sigma(t) z_m,
    fully correlated in time (the hardest case for a test at every time:
    it is one test, repeated), and one scalar index of the same law."""
    t = np.linspace(0.0, 2.0, times)
    mu, sigma = 10.0 + 3.0 * t, 0.5 + t
    z = rng.standard_normal(n)
    series = mu + mean_shift * sigma / math.sqrt(n) + sd_scale * sigma * z[:, None]
    scalar = 5.0 + mean_shift / math.sqrt(n) + sd_scale * rng.standard_normal(n)
    return xr.Dataset({"D_h": (("member", "time"), series, {"units": "m"}),
                       "opening_time": (("member",), scalar, {"units": "s"})},
                      coords={"member": np.arange(n), "time": t})


def _pass_rate(mean_shift=0.0, sd_scale=1.0, repeats=200, n=12):
    rng = np.random.default_rng(20261220)
    passed = 0
    for _ in range(repeats):
        verdict = pynet.distribution_verdict(_ensemble_like(rng, n), _ensemble_like(rng, n, mean_shift, sd_scale))
        passed += bool(verdict["D_h_passes"])
    return passed / repeats


@pytest.mark.slow  # 200 verdicts: a calibration, about 5 s
def test_the_verdict_passes_the_same_law_at_its_level():
    # same law: the mean test (2 standard errors of a difference, t with 22 dof: 94 %) and the
    # F test at alpha 0.05 (95 %), nearly independent: about 0.89 of pairs pass
    assert 0.82 <= _pass_rate() <= 0.96


@pytest.mark.slow  # 600 verdicts, about 12 s
def test_the_verdict_fails_a_shifted_mean_or_a_wider_spread():
    # a mean shifted by 4 standard errors of one ensemble's mean (2.8 of the difference's): mostly fails
    assert _pass_rate(mean_shift=4.0) <= 0.35
    # a spread s times the reference's: the F test passes with probability
    # P(low^2 / s^2 <= F(11, 11) <= high^2 / s^2), the mean test with about 0.94
    from scipy import stats

    low, high = (stats.f.ppf(q, 11, 11) for q in (0.025, 0.975))
    for scale in (2.0, 3.0):
        expected = 0.94 * (stats.f.cdf(high / scale**2, 11, 11) - stats.f.cdf(low / scale**2, 11, 11))
        assert _pass_rate(sd_scale=scale) == pytest.approx(expected, abs=0.08)


def test_the_verdict_reports_the_f_bounds_and_aligns_times():
    rng = np.random.default_rng(1)
    reference, candidate = _ensemble_like(rng, 12), _ensemble_like(rng, 8, times=39)  # half the interval
    verdict = pynet.distribution_verdict(reference, candidate)
    from scipy import stats

    low, high = verdict.attrs["spread_ratio_bounds"]
    assert low == pytest.approx(math.sqrt(stats.f.ppf(0.025, 7, 11)), rel=1e-12)
    assert high == pytest.approx(math.sqrt(stats.f.ppf(0.975, 7, 11)), rel=1e-12)
    assert {"D_h_passes", "opening_time_passes", "D_h_mean_gap"} <= set(verdict.data_vars)
    with pytest.raises(pynet.InputError, match="member"):
        pynet.distribution_verdict(reference.isel(member=0), candidate)


def test_recommend_picks_the_cheapest_setting_that_passes():
    rng = np.random.default_rng(7)
    reference = _ensemble_like(rng, 12)
    good_cheap = _ensemble_like(rng, 12).assign(cpu_time_s=("member", np.full(12, 1.0)))
    good_dear = _ensemble_like(rng, 12).assign(cpu_time_s=("member", np.full(12, 5.0)))
    bad_cheapest = _ensemble_like(rng, 12, mean_shift=40.0).assign(cpu_time_s=("member", np.full(12, 0.1)))
    choice = pynet.recommend(reference, {"a": good_dear, "b": good_cheap, "c": bad_cheapest})
    assert choice["overall"] == "b"
    assert choice["cost"] == pytest.approx({"a": 5.0, "b": 1.0, "c": 0.1}, rel=1e-12)
    assert not bool(choice["verdicts"]["c"]["D_h_passes"])


def test_a_spread_below_the_floor_measures_nothing():
    # before the first snap every member's tension is exactly 0 in the reference, and a
    # candidate's members differ by round-off: no infinite spread ratio, no failure
    rng = np.random.default_rng(3)
    reference, candidate = _ensemble_like(rng, 12), _ensemble_like(rng, 12)
    reference["D_h"][:, :3] = 10.0
    candidate["D_h"][:, :3] = 10.0 + 1e-12 * rng.standard_normal((12, 3))
    verdict = pynet.distribution_verdict(reference, candidate)
    later = pynet.distribution_verdict(reference.isel(time=slice(3, None)), candidate.isel(time=slice(3, None)))
    assert np.isfinite(float(verdict["D_h_spread_ratio_max"]))
    # the three agreeing times change nothing: the verdict is that of the times after them
    for key in ("D_h_mean_gap", "D_h_spread_ratio_min", "D_h_spread_ratio_max", "D_h_passes"):
        assert float(verdict[key]) == pytest.approx(float(later[key]), rel=1e-12), key
