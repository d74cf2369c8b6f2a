"""The entanglement indexes of the trajectory file (docs/contact.md) on
constructed cases whose answers are known without the code:

- two straight tethers crossed 1.01 mm apart, one thrown at the other at
  1 m/s in vacuum: without contact the crossing watch counts exactly one
  crossing, in the record whose interval holds t = gap / speed; with elastic
  contact the pair is in contact exactly in the records inside the
  spring's half period pi sqrt(mu / k) after first touch, one cluster of all
  four nodes, and never afterwards;
- a tether resting on a held one under gravity (in contact from t = 0):
  lasting contacts switch on at the tangle time and the longest contact is
  the time itself; sliding across it, friction decelerates it at the
  Coulomb limit mu g (the regularised law's own ODE, solved exactly);
- a net folded onto itself falls on its held lower half: no crossing, the
  chords never closer than half the thickness, and without contact the same
  fold passes through itself (so the check can fail);
- contact on a net of 4.8k pairs gives the same bits with 1 and 2 threads.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pynet
import pynet.cli

DIAMETER = 5.0e-4
DENSITY = 1440.0
#: mass of a tether of 1 m [kg]
TETHER_MASS = DENSITY * 0.25 * math.pi * DIAMETER ** 2
G = 9.80665
CASES = Path(__file__).resolve().parent.parent / "cases"


def crossed(gap, speed, hold_lower=False, slide=0.0):
    """Tether A along x at z = 0, tether B along y at height gap, B moving
    down at `speed` and along x at `slide`."""
    position = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, -0.5, gap], [0.0, 0.5, gap]])
    velocity = np.zeros_like(position)
    velocity[2:, 2] = -speed
    velocity[2:, 0] = slide
    hold = np.array([-1, -1, 0, 0]) if hold_lower else np.zeros(4, int)
    return pynet.Mesh(position=position, element_nodes=np.array([[0, 1], [2, 3]]), rest_length=np.ones(2),
                      diameter=np.full(2, DIAMETER), velocity=velocity, hold_group=hold,
                      material=pynet.Material(damping_ratio=0.0, density=DENSITY))


# ------------------------------------------------------------ the bounce
GAP, SPEED, STIFFNESS = 1.01e-3, 1.0, 4.0e4
#: first touch: the chords' distance reaches the thickness (the diameter)
T_IN = (GAP - DIAMETER) / SPEED
#: half a period of the spring on the pair's reduced mass (each tether moves
#: as a whole: the force at its middle goes half to each end)
T_OUT = T_IN + math.pi * math.sqrt(0.5 * TETHER_MASS / STIFFNESS)
INTERVAL = 5.0e-5


def bounce_case(contact=None, crossings=False):
    return pynet.Case(crossed(GAP, SPEED), contact=contact, solver=pynet.Solver(rtol=1e-9, atol=1e-12),
                      output=pynet.Output(t_end=1.5e-3, interval=INTERVAL, crossings=crossings))


def test_without_contact_one_crossing_is_counted_in_its_record(tmp_path):
    ds = bounce_case(crossings=True).run(tmp_path / "free.nc")
    t_cross = GAP / SPEED  # B's chord passes through A's
    expected = ((ds.time.values >= t_cross) & (ds.time.values - INTERVAL < t_cross)).astype(int)
    assert expected.sum() == 1
    np.testing.assert_array_equal(ds.crossings_occurred.values, expected)
    # without contact nothing else is modelled, so nothing else is written
    assert "pairs_in_contact" not in ds and "crossings_prevented" not in ds
    tangle = ds.pynet.entanglement()
    assert tangle.crossings_occurred_cumulative.values[-1] == 1
    s = ds.pynet.summary()
    assert float(s.crossings_occurred_total) == 1
    assert float(s.first_crossing_occurred_time) == pytest.approx(expected.argmax() * INTERVAL)


def test_the_executable_writes_the_same_count(tmp_path):
    namelist = bounce_case(crossings=True).write(tmp_path, "case")
    done = subprocess.run([pynet._core.executable(), "-q", "-o", "exe.nc", str(namelist)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    with pynet.open_dataset(tmp_path / "exe.nc") as ds:
        assert int(ds.crossings_occurred.sum()) == 1
        assert ds.crossings_occurred.attrs["units"] == "1"


def test_with_contact_the_pair_touches_during_the_bounce_only(tmp_path):
    ds = bounce_case(pynet.Contact(enabled=True, stiffness=STIFFNESS)).run(tmp_path / "contact.nc")
    t = ds.time.values
    during = (t > T_IN) & (t < T_OUT)
    # the record times keep clear of the touch and the parting (so the count is exact)
    assert np.min(np.abs(np.concatenate([t - T_IN, t - T_OUT]))) > 2.0e-6
    assert during.sum() == 3  # 0.55, 0.60 and 0.65 ms
    np.testing.assert_array_equal(ds.pairs_in_contact.values, during.astype(int))
    np.testing.assert_array_equal(ds.contact_clusters.values, during.astype(int))
    np.testing.assert_array_equal(ds.contact_node_share.values, np.where(during, 1.0, 0.0))
    # a bounce is no tangle; it has lasted since first touch (observed at step ends)
    assert ds.lasting_contacts.values.max() == 0
    lasted = ds.longest_contact.values[during]
    assert np.all(lasted <= t[during] - T_IN + 1e-9) and np.all(lasted >= t[during] - T_IN - 1.0e-5), lasted
    assert np.all(ds.longest_contact.values[~during] == 0.0)
    # no step had to be taken again: the spring stops B 59 um into the 500 um thickness
    assert int(ds.crossings_prevented.sum()) == 0
    # and B leaves at the speed it came with (elastic, equal masses: they swap)
    vz = ds.velocity.isel(time=-1).values[:, 2]
    assert vz[2:].mean() - vz[:2].mean() == pytest.approx(SPEED, rel=1e-6)
    for name in ("pairs_in_contact", "contact_clusters", "contact_node_share", "lasting_contacts",
                 "longest_contact", "crossings_prevented"):
        assert {"units", "long_name"} <= set(ds[name].attrs), name
    assert ds.longest_contact.attrs["units"] == "s"


# ------------------------------------------------------------ resting and sliding
REST_STIFFNESS = 1.0e3
#: B rests on held A: its weight on the spring
SAG = TETHER_MASS * G / REST_STIFFNESS


def resting_case(slide=0.0, friction=0.0, tangle_time=0.045, t_end=0.1):
    mesh = crossed(DIAMETER - SAG, 0.0, hold_lower=True, slide=slide)
    contact = pynet.Contact(enabled=True, stiffness=REST_STIFFNESS, damping=0.5 * math.sqrt(REST_STIFFNESS *
                            TETHER_MASS), friction=friction, tangle_time=tangle_time)
    return pynet.Case(mesh, contact=contact, scene=pynet.Scene(kind="ground", air_density=0.0),
                      solver=pynet.Solver(rtol=1e-9, atol=1e-12), output=pynet.Output(t_end=t_end, interval=0.01))


def test_a_lasting_contact_counts_from_the_tangle_time(tmp_path):
    ds = resting_case().run(tmp_path / "resting.nc")
    t = ds.time.values
    # B stays where its weight balances the spring (to well within the sag)
    z = ds.position.values[:, 2:, 2]
    assert np.abs(z - (DIAMETER - SAG)).max() < 1e-3 * SAG
    np.testing.assert_array_equal(ds.pairs_in_contact.values, np.ones(len(t), int))
    # in contact since t = 0, at every step: its contact has lasted t exactly
    np.testing.assert_array_equal(ds.longest_contact.values, t)
    np.testing.assert_array_equal(ds.lasting_contacts.values, (t >= 0.045).astype(int))
    assert "tangle time 0.045 s" in ds.lasting_contacts.attrs["comment"]
    s = ds.pynet.summary()
    assert float(s.final_lasting_contacts) == 1 and float(s.max_longest_contact) == pytest.approx(0.1)
    assert "lasting contacts (unbroken for >= 0.045 s): max 1, final 1" in pynet.cli.summarise(ds)


def sliding_speed(t, v0, mu, slip):
    """The regularised friction's own ODE v' = -mu g v / sqrt(v^2 + slip^2),
    solved exactly: F(v) = sqrt(v^2 + s^2) - s ln((s + sqrt(v^2 + s^2)) / v)
    falls by mu g t (F is increasing: Newton from the Coulomb guess)."""
    def primitive(v):
        root = math.hypot(v, slip)
        return root - slip * math.log((slip + root) / v)

    target = primitive(v0) - mu * G * t
    v = v0 - mu * G * t
    for _ in range(50):
        v -= (primitive(v) - target) / (math.hypot(v, slip) / v)
    return v


def test_sliding_friction_is_at_the_coulomb_limit(tmp_path):
    mu, v0, slip = 0.3, 1.0, 1.0e-3
    ds = resting_case(slide=v0, friction=mu, t_end=0.2).run(tmp_path / "sliding.nc")
    t = ds.time.values
    vx = ds.velocity.values[:, 2:, 0].mean(axis=1)
    expected = np.array([sliding_speed(time, v0, mu, slip) for time in t])
    np.testing.assert_allclose(vx, expected, rtol=0, atol=1e-6)
    # sliding at >= 0.4 m/s >> slip speed: the tangential force is mu N, N = m g
    deceleration = -np.diff(vx) / np.diff(t)
    np.testing.assert_allclose(deceleration / (mu * G), 1.0, atol=1e-5)
    assert vx[-1] < v0 - 0.5 and np.all(ds.pairs_in_contact.values == 1)
    # the work friction took is the kinetic energy B lost (the budget closes)
    lost = 0.5 * TETHER_MASS * (v0 ** 2 - vx[-1] ** 2)
    assert float(ds.energy_damping[-1]) == pytest.approx(lost, rel=1e-5)


# ------------------------------------------------------------ a net folded onto itself
def folded_net(cells, grid, gap, speed=0.0):
    """A square net folded once onto itself: its lower half, cells x cells,
    lies flat at z = 0 and is held (a floor); its upper half, one node fewer
    a side, lies `gap` above at the lower half's cell centres, so that every
    chord of it crosses one of the lower half's at their middles, and is
    joined to it along the fold by slack elements; the upper half moves down
    at `speed`. Returns the mesh and the number of lower nodes."""
    nodes, index = [], {}
    for layer, n in ((0, cells + 1), (1, cells)):
        for i in range(n):
            for j in range(n):
                index[layer, i, j] = len(nodes)
                shift = 0.5 * grid * layer
                nodes.append((i * grid + shift, j * grid + shift, gap * layer))
    elements = []
    for layer, n in ((0, cells + 1), (1, cells)):
        for i in range(n):
            for j in range(n):
                if i + 1 < n:
                    elements.append((index[layer, i, j], index[layer, i + 1, j]))
                if j + 1 < n:
                    elements.append((index[layer, i, j], index[layer, i, j + 1]))
    # the fold: the lower half's last column joined to the upper half's last column
    elements += [(index[0, cells, j], index[1, cells - 1, j]) for j in range(cells)]
    position = np.array(nodes)
    elements = np.array(elements)
    length = np.linalg.norm(position[elements[:, 1]] - position[elements[:, 0]], axis=1)
    rest = np.maximum(length, grid)  # straight or slack, never taut
    lower = (cells + 1) ** 2
    velocity = np.zeros_like(position)
    velocity[lower:, 2] = -speed
    hold = np.where(np.arange(len(position)) < lower, -1, 0)
    return pynet.Mesh(position=position, element_nodes=elements, rest_length=rest,
                      diameter=np.full(len(elements), DIAMETER), velocity=velocity, hold_group=hold,
                      material=pynet.Material(density=DENSITY)), lower


def segment_distances(a0, a1, b0, b1):
    """Closest distance of segment pairs (rows), by the clamped
    parametrisation (Ericson, Real-Time Collision Detection, 5.1.9)."""
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a, e = np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)
    b, c, f = np.einsum("ij,ij->i", d1, d2), np.einsum("ij,ij->i", d1, r), np.einsum("ij,ij->i", d2, r)
    denominator = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denominator > 1e-30 * a * e, np.clip((b * f - c * e) / denominator, 0, 1), 0.0)
        u = (b * s + f) / e
        s = np.where(u < 0, np.clip(-c / a, 0, 1), np.where(u > 1, np.clip((b - c) / a, 0, 1), s))
        u = np.clip(u, 0, 1)
    return np.linalg.norm(a0 + s[:, None] * d1 - b0 - u[:, None] * d2, axis=1)


def closest_chords(ds):
    """The smallest distance between chords of elements sharing no node, per record [m]."""
    ends = ds.element_node.values
    e, f = np.triu_indices(len(ends), 1)
    apart = ~((ends[e, 0, None] == ends[f]) | (ends[e, 1, None] == ends[f])).any(axis=1)
    e, f = e[apart], f[apart]
    x = ds.position.values
    return np.array([segment_distances(x[k, ends[e, 0]], x[k, ends[e, 1]], x[k, ends[f, 0]], x[k, ends[f, 1]]).min()
                     for k in range(x.shape[0])])


FOLD_GAP = 5.0e-3
#: nodes of the folded net's lower (held) half: 7 x 7
LOWER_NODES = 49


def fold_case(contact):
    return pynet.Case(folded_net(6, 0.1, FOLD_GAP)[0], contact=contact,
                      scene=pynet.Scene(kind="ground", air_density=0.0),
                      solver=pynet.Solver(rtol=1e-6, atol=1e-9),
                      output=pynet.Output(t_end=0.08, interval=0.004, crossings=True, write_tension=False))


def test_a_net_folded_onto_itself_falls_without_a_crossing(tmp_path):
    # damped contact (zeta ~ 0.5 on a node's mass) so that the upper half settles
    contact = pynet.Contact(enabled=True, damping=2.0 * 0.5 * math.sqrt(1.0e6 * 0.1 * TETHER_MASS))
    ds = fold_case(contact).run(tmp_path / "fold.nc")
    assert ds.attrs["status"] == "completed"
    upper = ds.position.values[:, LOWER_NODES:, 2]
    # it fell onto the lower half (free fall reaches it at 32 ms) and rests there
    assert upper[-1].max() < DIAMETER + 1e-3 and int(ds.pairs_in_contact[-1]) > 0
    # never below the lower half, chords never closer than half the thickness
    assert upper.min() > 0.0
    assert closest_chords(ds).min() >= 0.5 * DIAMETER
    # none passed: the landing's steps that would have let chords through
    # were taken again shorter (measured: 120 pairs, in the interval of the
    # record at 32 ms); once the upper half rests, no step tries
    prevented = ds.crossings_prevented.values
    landing = np.flatnonzero(ds.pairs_in_contact.values > 0)[0]
    assert prevented[landing + 1:].sum() == 0, prevented


def test_without_contact_the_fold_passes_through_itself(tmp_path):
    ds = fold_case(None).run(tmp_path / "fold_free.nc")
    assert int(ds.crossings_occurred.sum()) > 0
    assert ds.position.values[-1, LOWER_NODES:, 2].min() < 0.0


# ------------------------------------------------------------ threads
@pytest.mark.slow
def test_contact_gives_the_same_bits_with_one_and_two_threads(tmp_path):
    # 5101 nodes, 10050 elements; each of the upper half's 4900 chords crosses
    # one of the lower half's 1.2 mm below it, within the pair list's reach
    # (thickness + skin = 2.5 mm, the skin set here) from the start: the RHS's and the
    # contact's OpenMP teams are active (2048 elements, 4096 candidate
    # pairs). The upper half lands at 0.7 ms and bounces off (restitution
    # ~0.14 with this damping).
    damping = 2.0 * math.sqrt(1.0e6 * 0.1 * TETHER_MASS)
    mesh, lower = folded_net(50, 0.1, 1.2e-3, speed=1.0)
    case = pynet.Case(mesh, contact=pynet.Contact(enabled=True, damping=damping, skin=2.0e-3),
                      solver=pynet.Solver(rtol=1e-6, atol=1e-9),
                      output=pynet.Output(t_end=1.0e-3, interval=2.5e-4))
    upper_chords = mesh.n_element - 2 * 50 * 51 - 50  # less the lower half's and the fold's
    assert mesh.n_element >= 2048 and upper_chords >= 4096
    kept = pynet.threads()["threads"]
    results = {}
    try:
        for threads in (1, 2):
            pynet.threads(threads)
            assert pynet.threads()["threads"] == threads
            with case.run(tmp_path / f"threads_{threads}.nc") as ds:
                results[threads] = {name: ds[name].values.copy() for name in
                                    ("position", "velocity", "tension", "energy_damping", "energy_elastic",
                                     "pairs_in_contact", "longest_contact", "crossings_prevented")}
                results[threads]["steps"] = np.array([ds.attrs["steps_accepted"], ds.attrs["rhs_evaluations"]])
    finally:
        pynet.threads(kept)
    one, two = results[1], results[2]
    # the upper half bounced: contact acted
    assert one["velocity"][-1, lower:, 2].mean() > 0.05
    for name in one:
        assert one[name].tobytes() == two[name].tobytes(), f"{name} differs between 1 and 2 threads"


# ------------------------------------------------------------ sweeps and ensembles
def test_a_sweep_and_an_ensemble_reduce_runs_to_the_entanglement_indexes(cluster, tmp_path):
    base = bounce_case(pynet.Contact(enabled=False, stiffness=STIFFNESS), crossings=True)
    result = pynet.sweep(base, {"contact.enabled": [False, True]}, folder=tmp_path / "sweep",
                         scheduler=cluster.scheduler_address, time_series=True)
    off, on = result.sel({"contact.enabled": False}), result.sel({"contact.enabled": True})
    assert float(off.crossings_occurred_total) == 1 and math.isnan(float(off.max_pairs_in_contact))
    assert float(on.crossings_prevented_total) == 0 and float(on.max_pairs_in_contact) == 1
    assert math.isnan(float(on.crossings_occurred_total))
    assert float(on.max_longest_contact) < T_OUT - T_IN and float(on.max_lasting_contacts) == 0
    assert result.max_pairs_in_contact.attrs["units"] == "1"
    assert "pairs_in_contact" in result and result.pairs_in_contact.dims[-1] == "time"
    # members 1 um apart all cross once, in the same record
    members = pynet.ensemble(bounce_case(crossings=True), 3, pynet.Perturbation(position=1e-6),
                             folder=tmp_path / "ensemble", scheduler=cluster.scheduler_address)
    np.testing.assert_array_equal(members.crossings_occurred_total.values, [1, 1, 1])
    assert float(members.crossings_occurred_total_mean) == 1
    assert "crossings_occurred_cumulative" in members
    assert "pynet trajectory" not in pynet.cli.describe(tmp_path / "sweep" / "sweep.nc")


# ------------------------------------------------------------ steps with contact
def test_contact_does_not_collapse_the_steps_of_a_two_step_deployment(tmp_path):
    """cases/quick_two_step (4 m hexagon, two-step airdrop, 0.4 s) with the
    default contact against without: measured 14057 against 12955 accepted
    steps (+8.5 %), no crossing prevented (docs/contact.md has the table)."""
    case = pynet.Case.from_namelist(CASES / "quick_two_step.nml")
    steps = {}
    for label, contact in (("off", None), ("on", pynet.Contact(enabled=True))):
        with case.replace(contact=contact).run(tmp_path / f"{label}.nc") as ds:
            assert ds.attrs["status"] == "completed"
            steps[label] = ds.attrs["steps_accepted"]
            if contact is not None:
                assert int(ds.crossings_prevented.sum()) == 0
    assert steps["on"] < 1.25 * steps["off"], steps
