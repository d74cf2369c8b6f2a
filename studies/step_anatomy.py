#!/usr/bin/env python3
"""Step anatomy: what sets the integrators' step on a deploying net as the
tether modulus E grows (issue 5).

    python3 -P studies/step_anatomy.py            # ~5 min on one core
    python3 -P studies/step_anatomy.py --quick    # E x1 and x10 only, ~1.5 min

The case is studies/stiffness.py's net (imported, not copied): a two-step
launch of a 4 m hexagonal net, 61 nodes, ground scene, 0.4 s, with E x1,
x10, x100; ROS2 at rtol 1e-3 and 1e-4, DOPRI5 at rtol 1e-4 and 1e-6 (the
reference for the number of snaps), Verlet (fixed step). Records are
written densely, at an interval of 2e-5 s / sqrt(E scale), so that a snap
(a slack element's taut phase, which lasts about pi / omega of the element
and so shrinks like 1/sqrt(E)) spans about eight records at every E. The
records do not change the integration (the step counts are the same at
any record interval; the state at a record comes from dense output).

What is reconstructed from the file:
- the step sequence: `steps_accepted` is cumulative and counts the step
  that covers each record, so the end of every step is known to within one
  record interval, and with it each step's size h (steps shorter than a
  record interval are spread evenly over it: only their mean is known);
- per record, which elements are taut (length > rest length, from the
  positions: the written tension is clamped at 0 and would hide a taut
  element whose damping pulls it to zero); slack->taut switches between
  records; each element's taut phases, of which those shorter than
  3 pi / omega_e (omega_e^2 = k (1/m_a + 1/m_b), k = A E_t / l0 with the
  tangent modulus E_t at the current strain, m the lumped end masses) that
  begin and end with a switch are snaps;
- per record, omega_max, a Gershgorin bound on the highest axial frequency
  of the taut elements: max over nodes of sqrt(sum over its taut elements
  of 2 k / m_node) (the form of net_model%stable_step, which counts every
  element as taut).

Each accepted step is classed by what happens while it runs (the record
intervals it touches):
  switch  an element goes taut or slack inside the step (a kink in the RHS,
          and a jump: the damping term c dl/dt switches on with the element);
  snap    no switch, but some element is inside a snap;
  taut    no switch, no snap, some elements taut for longer (vibrating);
  slack   nothing taut;
and snap-related = switch + snap (the split between the two moves with
the record interval; their union does not). Rejected attempts counted at a
record are shared among the steps accepted at that record. Per class:
steps, time, mean step (time / steps), h omega = mean step x the median
omega_max; the exponent of the mean step against E (log-log least squares
over the E scales) and, for ROS2, against rtol.

Sampling check: switch-ons counted at the record interval and at 2x and 4x
it (every 2nd, 4th record) in every run, and one run (ROS2, E x1) again at a
quarter of the interval.

Writes studies/results/step_anatomy.csv (one row per run, E, class),
step_anatomy.json (configuration, per-run totals, the classes, the
exponents, the sampling check, per-window series, the Newton bound) and
step_anatomy.png.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

import pynet

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("stiffness", HERE / "stiffness.py")
stiffness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(stiffness)

T_END = 0.4
#: record interval at E x1 [s]; divided by sqrt(E scale)
BASE_INTERVAL = 2.0e-5
#: a taut phase is a snap when it is shorter than this many pi / omega_e
SNAP_FACTOR = 3.0
#: window for the time series and the window-level correlation [s]
WINDOW = 1.0e-3
#: (label, method, rtol); ROS2 at two tolerances tells an accuracy-bound step
#: (it grows with rtol) from a stability- or Jacobian-bound one (it does not);
#: DOPRI5 at 1e-6 is the reference for how many snaps the net really makes
RUNS = (("ROS2 1e-3", "rosenbrock", 1e-3), ("ROS2 1e-4", "rosenbrock", 1e-4), ("DOPRI5 1e-4", "dopri5", 1e-4),
        ("DOPRI5 1e-6", "dopri5", 1e-6), ("Verlet", "verlet", 0.0))
CLASSES = ("switch", "snap", "taut", "slack")
#: the classes in the tables: the four, and switch + snap
TABLE_CLASSES = CLASSES + ("snap-related",)


def run_case(scale: float, method: str, tolerance: float, n_records: int, folder: str):
    """The stiffness bench's net at E x scale, written every T_END / n_records; the opened file."""
    case = stiffness.case(scale, method, tolerance or 1e-6)
    case.output = pynet.Output(t_end=T_END, interval=T_END / n_records, write_velocity=False,
                               write_tension=False)
    path = os.path.join(folder, f"{method}_{scale:g}.nc")
    start = time.perf_counter()
    ds = case.run(path, overwrite=True)
    return ds, time.perf_counter() - start, path


def taut_and_omega(ds, chunk: int = 10000):
    """Per record: which elements are taut, and the Gershgorin bound omega_max [rad/s]."""
    nodes = ds["element_node"].values
    rest = ds["element_rest_length"].values
    area = 0.25 * math.pi * ds["element_diameter"].values ** 2
    coefficients = ds["element_stress_coefficients"].values  # (element, 4) [Pa]
    mass = ds["node_mass"].values
    free = ds["node_hold_group"].values != -1
    n_record, n_element, n_node = ds.sizes["time"], len(rest), len(mass)
    incidence = np.zeros((n_element, n_node))
    incidence[np.arange(n_element), nodes[:, 0]] = 1.0
    incidence[np.arange(n_element), nodes[:, 1]] = 1.0
    taut = np.empty((n_record, n_element), dtype=bool)
    omega = np.empty(n_record)
    omega_element = np.empty((n_record, n_element), dtype=np.float32)
    for first in range(0, n_record, chunk):
        x = ds["position"][first:first + chunk].values
        length = np.linalg.norm(x[:, nodes[:, 1]] - x[:, nodes[:, 0]], axis=2)
        strain = np.maximum(length / rest - 1.0, 0.0)
        c = coefficients
        tangent = c[:, 0] + strain * (2 * c[:, 1] + strain * (3 * c[:, 2] + strain * 4 * c[:, 3]))
        stiffness_k = area * tangent / rest  # [N/m]
        is_taut = length > rest
        taut[first:first + chunk] = is_taut
        node_omega2 = ((2.0 * stiffness_k * is_taut) @ incidence) / mass
        omega[first:first + chunk] = np.sqrt(np.max(np.where(free, node_omega2, 0.0), axis=1))
        omega_element[first:first + chunk] = np.sqrt(
            stiffness_k * (1.0 / mass[nodes[:, 0]] + 1.0 / mass[nodes[:, 1]]))
    return taut, omega, omega_element


def step_sequence(times: np.ndarray, accepted: np.ndarray, rejected: np.ndarray):
    """End time of every accepted step and the rejected attempts charged to it.

    accepted[k] counts the step that covers record k, so the last step counted
    at record k ends in [t[j-1], t[j]) with j the next record that needed new
    steps (taken at the middle); the others end between the previous step's
    end and t[k] (spread evenly).
    """
    new = np.diff(accepted)
    new_rejected = np.diff(rejected)
    records = np.nonzero(new > 0)[0] + 1
    ends, charged = [], []
    previous = 0.0
    n = len(times) - 1
    for index, k in enumerate(records):
        m = int(new[k - 1])
        for j in range(1, m):
            ends.append(previous + (times[k] - previous) * j / m)
        following = records[index + 1] if index + 1 < len(records) else None
        last = times[n] if following is None else min(times[n], 0.5 * (times[following - 1] + times[following]))
        last = max(last, times[k])
        ends.append(last)
        previous = last
        charged.extend([new_rejected[k - 1] / m] * m)
    ends = np.asarray(ends)
    starts = np.concatenate([[0.0], ends[:-1]])
    return starts, ends, np.asarray(charged)


def taut_phases(taut: np.ndarray):
    """Every taut phase: (element, first taut record, first slack record after it); open ends are -1."""
    padded = np.zeros((taut.shape[0] + 2, taut.shape[1]), dtype=np.int8)
    padded[1:-1] = taut
    change = np.diff(padded, axis=0)  # +1 at the first taut record, -1 at the first slack one
    phases = []
    for e in range(taut.shape[1]):
        on = np.nonzero(change[:, e] == 1)[0]
        off = np.nonzero(change[:, e] == -1)[0]
        for a, b in zip(on, off):
            phases.append((e, a if a > 0 else -1, b if b < taut.shape[0] else -1))
    return phases


def anatomy(ds, interval: float) -> dict:
    """Classes of steps, switches, snaps and the per-window series of one run."""
    times = ds["time"].values
    accepted = ds["steps_accepted"].values.astype(np.int64)
    rejected = ds["steps_rejected"].values.astype(np.int64)
    taut, omega, omega_element = taut_and_omega(ds)
    n = len(times) - 1

    switches = np.any(taut[1:] != taut[:-1], axis=1)  # per record interval k = 1..n (index k - 1)
    switch_ons = (~taut[:-1] & taut[1:]).sum(axis=1)
    any_taut = np.any(taut, axis=1)

    in_snap = np.zeros(n + 1, dtype=bool)
    durations, snap_durations = [], []
    for e, a, b in taut_phases(taut):
        if a < 0 or b < 0:
            continue
        duration = times[b] - times[a]
        half_period = math.pi / float(omega_element[a, e])
        durations.append(duration / half_period)
        if duration < SNAP_FACTOR * half_period:
            snap_durations.append(duration)
            in_snap[a:b] = True

    # per record interval k (between records k-1 and k), then cumulative sums
    interval_switch = np.concatenate([[0], np.cumsum(switches)])
    interval_snap = np.concatenate([[0], np.cumsum(in_snap[1:] | in_snap[:-1])])
    interval_taut = np.concatenate([[0], np.cumsum(any_taut[1:] | any_taut[:-1])])

    starts, ends, charged = step_sequence(times, accepted, rejected)
    h = ends - starts
    first = np.clip(np.searchsorted(times, starts, side="right"), 1, n)
    last = np.clip(np.searchsorted(times, ends, side="left"), 1, n)
    last = np.maximum(last, first)

    def touched(cumulative):
        return cumulative[last] - cumulative[first - 1] > 0

    step_class = np.full(len(h), 3)
    step_class[touched(interval_taut)] = 2
    step_class[touched(interval_snap) & (step_class == 2)] = 1
    step_class[touched(interval_switch)] = 0
    # the largest omega_max over the records the step touches (and its two ends)
    step_omega = np.array([omega[a - 1:b + 1].max() for a, b in zip(first, last)])

    # the switch/snap split moves with the record interval (a step shorter than
    # one record is charged with that record's switch); their union does not
    snap_related = step_class <= 1
    before_snap = np.concatenate([snap_related[1:], [False]])
    classes = {}
    for name, chosen in [(name, step_class == index) for index, name in enumerate(CLASSES)] + [
            ("snap-related", snap_related)]:
        count = int(chosen.sum())
        rejected_here = float(charged[chosen].sum())
        classes[name] = dict(
            steps=count, step_share=count / len(h), time_share=float(h[chosen].sum() / times[-1]),
            rejected=rejected_here,
            rejected_share_before_snap=float(charged[chosen & before_snap].sum() / rejected_here)
            if rejected_here else float("nan"),
            mean_h=float(h[chosen].sum() / count) if count else float("nan"),
            median_omega=float(np.median(step_omega[chosen])) if count and name != "slack" else float("nan"))
        classes[name]["h_omega"] = classes[name]["mean_h"] * classes[name]["median_omega"]

    per_window = int(round(WINDOW / interval))
    n_window = n // per_window
    edges = np.arange(n_window + 1) * per_window
    window_steps = np.diff(accepted[edges])
    window_rejected = np.diff(rejected[edges])
    window_ons = np.add.reduceat(switch_ons[:n_window * per_window], edges[:-1])
    window_taut = np.add.reduceat(taut[1:n_window * per_window + 1].sum(axis=1), edges[:-1]) / per_window

    subsampled = {}
    for every in (1, 2, 4):
        kept = taut[::every]
        subsampled[str(every)] = int((~kept[:-1] & kept[1:]).sum())
    return dict(
        steps=int(accepted[-1]), rejected=int(rejected[-1]), rhs=int(ds["rhs_evaluations"].values[-1]),
        linear_iterations=int(ds.attrs["linear_iterations"]),
        switch_ons=int(switch_ons.sum()), switch_ons_subsampled=subsampled,
        snaps=len(snap_durations), taut_phases=len(durations),
        median_snap_duration=float(np.median(snap_durations)) if snap_durations else float("nan"),
        phase_over_half_period_quantiles=[float(q) for q in np.quantile(durations, [0.1, 0.5, 0.9])]
        if durations else [],
        mean_taut=float(taut.sum(axis=1).mean()), max_omega=float(omega.max()),
        h_mean=float(times[-1] / accepted[-1]), classes=classes,
        window=dict(t=(times[edges[:-1]] + 0.5 * WINDOW).tolist(), steps=window_steps.tolist(),
                    rejected=window_rejected.tolist(), switch_ons=window_ons.tolist(),
                    mean_taut=window_taut.tolist()))


def exponent(scales, values):
    """Least-squares slope of log(value) against log(scale), over finite positive values."""
    pairs = [(math.log(s), math.log(v)) for s, v in zip(scales, values) if v > 0 and math.isfinite(v)]
    if len(pairs) < 2:
        return float("nan")
    x, y = np.array(pairs).T
    return float(np.polyfit(x, y, 1)[0])


def window_statistics(window: dict) -> dict:
    """Spearman correlation of steps and switch-ons per window, and the least-squares steps per switch-on."""
    steps = np.asarray(window["steps"], float)
    ons = np.asarray(window["switch_ons"], float)

    def ranks(v):
        order = np.argsort(v, kind="stable")
        r = np.empty(len(v))
        r[order] = np.arange(len(v))
        for value in np.unique(v):  # average ranks of ties
            tied = v == value
            r[tied] = r[tied].mean()
        return r

    rho = float(np.corrcoef(ranks(steps), ranks(ons))[0, 1])
    slope, intercept = np.polyfit(ons, steps, 1)
    quiet = ons == 0
    return dict(spearman=rho, steps_per_switch_on=float(slope), steps_per_quiet_window=float(intercept),
                share_of_steps_in_windows_without_switches=float(steps[quiet].sum() / steps.sum()),
                share_of_windows_without_switches=float(quiet.mean()))


def newton_bound(runs: dict, scales) -> dict:
    """How much a Newton-based implicit method could save on ROS2's steps (rtol 1e-3) at each E.

    The snap-related steps are kept: their step is bound by following the kink
    and the snap (it shrinks with E for ROS2 and DOPRI5 alike and grows with
    rtol, see the exponents), which a Newton method with error control must
    do too. The slack steps do not see the tethers. Two bounds on the rest
    (the taut, snap-free steps): they become as long as ROS2's taut steps at
    the lowest E, with that E's rejections per step (what accuracy alone asks
    there), or they cost nothing. Counted in accepted steps and in attempts
    (accepted + rejected: each attempt costs its RHS evaluations and solves).
    """
    label = "ROS2 1e-3"
    base = runs[label][scales[0]]["classes"]["taut"]
    base_h, base_rejections = base["mean_h"], base["rejected"] / base["steps"]
    out = {}
    for scale in scales:
        run = runs[label][scale]
        classes = run["classes"]
        related, taut, slack = classes["snap-related"], classes["taut"], classes["slack"]
        taut_at_base = min(taut["steps"], taut["time_share"] * T_END / base_h)
        attempts = run["steps"] + run["rejected"]
        kept_attempts = related["steps"] + related["rejected"] + slack["steps"] + slack["rejected"]
        taut_attempts = taut["steps"] + taut["rejected"]
        taut_attempts_at_base = min(taut_attempts, taut_at_base * (1 + base_rejections))
        out[str(scale)] = dict(
            steps=run["steps"], attempts=attempts, snap_related_steps=related["steps"],
            snap_related_attempt_share=(related["steps"] + related["rejected"]) / attempts,
            taut_steps=taut["steps"], taut_attempts=taut_attempts, taut_steps_at_base_h=taut_at_base,
            gain_in_steps_if_taut_at_base=run["steps"] / (related["steps"] + slack["steps"] + taut_at_base),
            gain_in_attempts_if_taut_at_base=attempts / (kept_attempts + taut_attempts_at_base),
            gain_in_steps_if_snap_free_were_free=run["steps"] / max(1, related["steps"]),
            gain_in_attempts_if_snap_free_were_free=attempts / max(1, related["steps"] + related["rejected"]))
    return out


def plot(runs: dict, scales, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = dict(zip(scales, ("tab:blue", "tab:orange", "tab:red")))
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.6))
    ax = axes[0, 0]
    for scale in scales:
        w = runs["ROS2 1e-3"][scale]["window"]
        steps = np.asarray(w["steps"], float)
        ax.semilogy(w["t"], np.where(steps > 0, WINDOW / np.maximum(steps, 1), np.nan), lw=0.8,
                    color=colours[scale], label=f"E x{scale:g}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("ROS2 (rtol 1e-3) mean step per 1 ms [s]")
    ax.legend(fontsize=7, loc="lower left")
    ax2 = ax.twinx()
    w = runs["ROS2 1e-3"][scales[-1]]["window"]
    ax2.plot(w["t"], w["switch_ons"], color="0.55", lw=0.6)
    ax2.set_ylabel(f"slack→taut switches per ms (grey, E x{scales[-1]:g})", fontsize=8)
    ax.set_title("a. the step follows the snaps", fontsize=9)

    ax = axes[0, 1]
    for scale in scales:
        w = runs["ROS2 1e-3"][scale]["window"]
        ax.plot(w["switch_ons"], w["steps"], ".", ms=2.5, color=colours[scale], label=f"E x{scale:g}")
    ax.set_xscale("symlog", linthresh=1)
    ax.set_yscale("symlog", linthresh=1)
    ax.set_xlabel("slack→taut switches in a 1 ms window")
    ax.set_ylabel("ROS2 (rtol 1e-3) steps in the window")
    ax.legend(fontsize=7)
    ax.set_title("b. steps against switches, per 1 ms window", fontsize=9)

    ax = axes[1, 0]
    looks = {"snap-related": ("tab:red", "o"), "taut": ("tab:green", "^"), "slack": ("tab:blue", "v")}
    for label, style in (("ROS2 1e-3", "-"), ("ROS2 1e-4", ":"), ("DOPRI5 1e-4", "--")):
        for name, (colour, marker) in looks.items():
            values = [runs[label][s]["classes"][name]["mean_h"] for s in scales]
            ax.loglog(scales, values, marker=marker, color=colour, ls=style, label=f"{label}: {name}")
    ax.loglog(scales, [T_END / runs["Verlet"][s]["steps"] for s in scales], "k:", label="Verlet (fixed step)")
    guide = runs["ROS2 1e-3"][scales[0]]["classes"]["snap-related"]["mean_h"] * 0.5
    ax.loglog(scales, [guide * s ** -0.5 for s in scales], color="0.6", lw=3, alpha=0.5, label="E^-1/2")
    low, high = ax.get_ylim()
    ax.set_ylim(low / 30, high)  # room for the legend below the lines
    ax.set_xlabel("E scale")
    ax.set_ylabel("mean step in the class [s]")
    ax.legend(fontsize=6, ncol=2, loc="lower left")
    ax.set_title("c. step per class of step", fontsize=9)

    ax = axes[1, 1]
    for label, style in (("ROS2 1e-3", "o-"), ("ROS2 1e-4", "o:"), ("DOPRI5 1e-4", "s--"), ("DOPRI5 1e-6", "s-"),
                         ("Verlet", "^-.")):
        ax.loglog(scales, [runs[label][s]["switch_ons"] for s in scales], style, label=f"switch-ons, {label}")
    for label, style in (("ROS2 1e-3", "o-"), ("DOPRI5 1e-4", "s--")):
        ax.loglog(scales, [runs[label][s]["steps"] for s in scales], style, color="0.3", mfc="white",
                  label=f"steps, {label}")
    ax.set_xlabel("E scale")
    ax.set_ylabel("count in 0.4 s")
    ax.legend(fontsize=6)
    ax.set_title("d. more snaps as E grows", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="E x1 and x10 only")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    args = parser.parse_args()
    scales = [1.0, 10.0] if args.quick else [1.0, 10.0, 100.0]
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    runs = {label: {} for label, _, _ in RUNS}
    walls = {}
    with tempfile.TemporaryDirectory(prefix="pynet-anatomy-") as folder:
        for label, method, tolerance in RUNS:
            for scale in scales:
                n_records = int(round(T_END / BASE_INTERVAL * math.sqrt(scale)))
                ds, wall, path = run_case(scale, method, tolerance, n_records, folder)
                run = anatomy(ds, T_END / n_records)
                ds.close()
                os.unlink(path)
                run["record_interval"] = T_END / n_records
                snap_related = run["classes"]["switch"]["steps"] + run["classes"]["snap"]["steps"]
                run["snap_related_steps_per_switch_on"] = snap_related / max(1, run["switch_ons"])
                runs[label][scale] = run
                walls[f"{label} x{scale:g}"] = wall
                print(f"{label:>11s} E x{scale:<4g} steps {run['steps']:7d} (+{run['rejected']:6d}) rhs "
                      f"{run['rhs']:7d} cg {run['linear_iterations']:8d}  switch-ons {run['switch_ons']:6d}  "
                      f"snaps {run['snaps']:6d}  "
                      f"{T_END / n_records:.1e} s x {n_records} records  run {wall:5.1f} s", flush=True)
        # sampling check: the same run at a quarter of the interval
        n_records = int(round(T_END / BASE_INTERVAL * 4))
        ds, wall, path = run_case(1.0, "rosenbrock", 1e-3, n_records, folder)
        dense = anatomy(ds, T_END / n_records)
        ds.close()
        os.unlink(path)
    coarse = runs["ROS2 1e-3"][1.0]
    check = dict(run="ROS2 1e-3 E x1", interval=T_END / n_records, base_interval=BASE_INTERVAL,
                 switch_ons=dense["switch_ons"], switch_ons_at_base=coarse["switch_ons"],
                 snaps=dense["snaps"], snaps_at_base=coarse["snaps"],
                 step_shares={name: dense["classes"][name]["step_share"] for name in TABLE_CLASSES},
                 step_shares_at_base={name: coarse["classes"][name]["step_share"] for name in TABLE_CLASSES})

    print("\nclasses of steps: switch = an element goes taut or slack during the step (to one record), snap = "
          f"inside a taut phase shorter than {SNAP_FACTOR:g} pi/omega_e, taut = other taut elements only, "
          "slack = none taut")
    print("h omega = mean h x median omega_max of the class; 'before' = share of the class's rejections "
          "charged to steps that a snap-related step follows")
    print(f"{'run':>11s} {'E x':>4s} {'class':>12s} {'steps':>7s} {'% steps':>8s} {'% time':>7s} "
          f"{'rejected':>8s} {'before':>7s} {'mean h [s]':>11s} {'h omega':>8s}")
    rows = []
    for label, method, tolerance in RUNS:
        for scale in scales:
            for name in TABLE_CLASSES:
                c = runs[label][scale]["classes"][name]
                rows.append(dict(run=label, method=method, rtol=tolerance or "", modulus_scale=scale, step_class=name,
                                 steps=c["steps"], step_share=c["step_share"], time_share=c["time_share"],
                                 rejected=round(c["rejected"], 1),
                                 rejected_share_before_snap=c["rejected_share_before_snap"], mean_h=c["mean_h"],
                                 median_omega_max=c["median_omega"], h_omega=c["h_omega"]))
                print(f"{label:>11s} {scale:4g} {name:>12s} {c['steps']:7d} {100 * c['step_share']:7.1f}% "
                      f"{100 * c['time_share']:6.1f}% {c['rejected']:8.0f} "
                      f"{100 * c['rejected_share_before_snap']:6.0f}% {c['mean_h']:11.3e} {c['h_omega']:8.2f}")

    exponents = {}
    for label, _, _ in RUNS:
        e = {name: exponent(scales, [runs[label][s]["classes"][name]["mean_h"] for s in scales])
             for name in TABLE_CLASSES}
        e["all steps"] = exponent(scales, [runs[label][s]["h_mean"] for s in scales])
        e["switch-ons"] = exponent(scales, [runs[label][s]["switch_ons"] for s in scales])
        e["snap-related steps per switch-on"] = exponent(
            scales, [runs[label][s]["snap_related_steps_per_switch_on"] for s in scales])
        exponents[label] = e
    print("\nexponents against E (log-log least squares): mean step per class, all steps; switch-ons; "
          "snap-related steps per switch-on")
    for label, _, _ in RUNS:
        print(f"  {label:>11s} " + "  ".join(f"{k} {v:+.2f}" for k, v in exponents[label].items()))
    rtol_exponents = {str(s): {name: math.log10(runs["ROS2 1e-3"][s]["classes"][name]["mean_h"]
                                                 / runs["ROS2 1e-4"][s]["classes"][name]["mean_h"])
                               for name in TABLE_CLASSES} for s in scales}
    print("ROS2: exponent of the mean step against rtol (1e-4 -> 1e-3; 0 = not set by accuracy, "
          "1/2 = the order-1 error estimate of a smooth solution)")
    for s, e in rtol_exponents.items():
        print(f"  E x{float(s):<4g} " + "  ".join(f"{k} {v:+.2f}" for k, v in e.items()))
    print("snap-related steps (switch + snap) per switch-on: " + "; ".join(
        f"{label} " + ", ".join(f"{runs[label][s]['snap_related_steps_per_switch_on']:.2f}" for s in scales)
        for label, _, _ in RUNS))

    windows = {label: {str(s): window_statistics(runs[label][s]["window"]) for s in scales} for label, _, _ in RUNS}
    print("\nper 1 ms window: Spearman(steps, switch-ons), least-squares steps per switch-on, windows without a "
          "switch and their share of the steps")
    for label in ("ROS2 1e-3", "DOPRI5 1e-4"):
        for s in scales:
            w = windows[label][str(s)]
            print(f"  {label:>11s} E x{s:<4g} rho {w['spearman']:+.2f}  steps/switch-on "
                  f"{w['steps_per_switch_on']:6.2f}  quiet windows {100 * w['share_of_windows_without_switches']:4.0f}%"
                  f" with {100 * w['share_of_steps_in_windows_without_switches']:4.1f}% of the steps")
    bound = newton_bound(runs, scales)
    print("\nROS2 1e-3: what a Newton-based implicit method could save at most (newton_bound)")
    for s, b in bound.items():
        print(f"  E x{float(s):<4g} steps {b['steps']:6d} (attempts {b['attempts']:6d}): snap-related "
              f"{b['snap_related_steps']:6d} ({100 * b['snap_related_attempt_share']:.0f}% of attempts), taut "
              f"{b['taut_steps']:5d} -> {b['taut_steps_at_base_h']:5.0f} at E x{scales[0]:g}'s taut step: gain "
              f"x{b['gain_in_steps_if_taut_at_base']:.2f} in steps, x{b['gain_in_attempts_if_taut_at_base']:.2f} "
              f"in attempts; if every snap-free step were free: x{b['gain_in_steps_if_snap_free_were_free']:.2f}, "
              f"x{b['gain_in_attempts_if_snap_free_were_free']:.2f}")
    print(f"\nsampling check ({check['run']}): switch-ons {check['switch_ons_at_base']} at {BASE_INTERVAL:g} s, "
          f"{check['switch_ons']} at {check['interval']:g} s; snaps {check['snaps_at_base']} / {check['snaps']}; "
          "step shares " + ", ".join(f"{k} {100 * check['step_shares_at_base'][k]:.1f}/{100 * v:.1f}%"
                                     for k, v in check["step_shares"].items()))
    for label, _, _ in RUNS:
        print(f"  {label:>11s} switch-ons at 1x, 2x, 4x the record interval: " + "; ".join(
            f"E x{s:g} " + ", ".join(str(v) for v in runs[label][s]["switch_ons_subsampled"].values())
            for s in scales))

    load = os.getloadavg()
    stem = args.out / "step_anatomy"
    with open(stem.with_suffix(".csv"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    summary = dict(
        case="studies/stiffness.py case(): 4 m hexagonal net, 61 nodes, two-step launch, ground, 0.4 s",
        runs_config=[dict(label=l, method=m, rtol=t) for l, m, t in RUNS], base_interval=BASE_INTERVAL,
        snap_factor=SNAP_FACTOR, window=WINDOW, machine=dict(platform=platform.platform(), load_average=load),
        runs={label: {str(s): runs[label][s] for s in scales} for label, _, _ in RUNS}, exponents=exponents,
        rtol_exponents=rtol_exponents, windows=windows, newton_bound=bound, sampling_check=check,
        run_walls=walls, total_wall=time.perf_counter() - started)
    with open(stem.with_suffix(".json"), "w") as handle:
        json.dump(summary, handle, indent=1)
    plot(runs, scales, stem.with_suffix(".png"))
    print(f"\nwrote {stem}.csv/.json/.png; total {summary['total_wall']:.0f} s; load average "
          f"{load[0]:.2f} (2 cores)")


if __name__ == "__main__":
    main()
