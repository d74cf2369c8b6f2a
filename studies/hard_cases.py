#!/usr/bin/env python3
"""Hard cases, full versions: every integrator the solver accepts on each
case, and whether it stays stable and right, stops with a message, or is
silently wrong.

    python3 -P studies/hard_cases.py            # all cases, ~10 minutes here
    python3 -P studies/hard_cases.py --quick    # smaller sizes and windows

Cases (the quick versions with their independent checks are in
tests/test_hard_cases.py):
  stiff      E x100 (2e13 Pa), two-step launch of a 4 m hexagon (61 nodes), ground, 0.4 s
  ratio      bullet-to-node mass ratio 1e4 (median node), one-step launch of an 8 m square net, vacuum, 0.3 s
  snap       a slack tether snapping taut at 1000 m/s (strain up to 2.5), against its closed-form restitution
  nodes      10^5 nodes: the 56 m square net at h = 0.125 m (100,489 nodes), one-step, vacuum, 0.02 s
  long       60 s: two-step launch of the 4 m hexagon falling in air (ground scene), records every 0.5 s,
             adaptive methods at rtol 1e-4 (the cases' setting; 1e-6 costs 3.5 s of wall per s simulated)
Verdict per run: "stable" when it completes and passes the case's checks
(energy budget closure, momentum in vacuum, restitution, agreement with a
tight reference run), "stopped: <message>" when pynet raised a typed error,
"wrong: <failed check>" when it completed but a check failed. Limits: energy budget
closure 1e-2 of the energy scale (the larger kinetic + elastic energy; for the
60 s fall, the work gravity did), momentum drift 1e-9, restitution 5e-3, the
bullets 1e-3 of the net's span from a DOPRI5 rtol 1e-8 run (at 10^5 nodes,
where that run is too long here, from the first method's run).

Writes studies/results/hard_cases_<mode>.csv and .json; prints the table.
Timings on this shared 2-core machine are single runs (the load is printed).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import math
import os
import time
from pathlib import Path

import numpy as np

import pynet

HERE = Path(__file__).resolve().parent


# the quick versions' helpers: the method list read from the core, and the
# snap's closed-form restitution (the test module needs pytest, a test extra)
_spec = importlib.util.spec_from_file_location("test_hard_cases", HERE.parent / "tests" / "test_hard_cases.py")
hard_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hard_tests)
solver_methods = hard_tests.solver_methods


#: loosest tolerance at which a method is used day to day, where that is looser than a
#: case's: ROS2 is second order, and at rtol 1e-6 it takes ~40x DOPRI5's steps
#: (docs/performance.md §2-3: on the deploying nets it reaches the chaos floor at 1e-3)
EVERYDAY_RTOL = {"rosenbrock": 1e-3}


def solver(method, tolerance=1e-6):
    """Each method at its everyday setting: adaptive ones at ``tolerance`` (or their
    EVERYDAY_RTOL where looser), Verlet at its bound x 0.9."""
    if method == "verlet":
        return pynet.Solver(method="verlet")
    tolerance = max(tolerance, EVERYDAY_RTOL.get(method, tolerance))
    return pynet.Solver(method=method, rtol=tolerance, atol=tolerance)


def closure(ds, scale=None):
    budget = pynet.energy_budget(ds)
    scale = scale if scale is not None else float((ds.energy_kinetic + ds.energy_elastic).max())
    return float(np.abs(budget.closure).max()) / scale


# ----------------------------------------------------------------- the cases
def stiff_case(mode):
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    t_end = mode["stiff_t"]
    case = pynet.Case(net, launch, scene="ground", material=pynet.Material(modulus=2e13),
                      output=pynet.Output(t_end=t_end, interval=t_end / 20))
    return case, dict(closure=1e-2, agree=1e-3, nodes=case.mesh.attributes["corner_nodes"], vacuum=False)


def ratio_case(mode):
    diameter = mode["ratio_diameter"]
    probe = pynet.rhombic_net(corners=4, diameter=diameter, grid=0.4, mass=1.0)
    node_mass = np.zeros(probe.n_node)
    element_mass = 1440.0 * math.pi / 4 * probe.diameter**2 * probe.rest_length
    np.add.at(node_mass, probe.element_nodes.ravel(), np.repeat(element_mass / 2, 2))
    net = pynet.rhombic_net(corners=4, diameter=diameter, grid=0.4, mass=1.5e-4 / np.median(node_mass))
    case = pynet.Case(net, pynet.one_step(15.0, 25.0, bullet_mass=1.5), scene="vacuum",
                      output=pynet.Output(t_end=mode["ratio_t"], interval=0.01))
    return case, dict(closure=1e-2, agree=1e-3, nodes=case.mesh.attributes["corner_nodes"], vacuum=True)


def snap_case(mode, speed=1000.0):
    """A mass leaving an anchor at ``speed`` on a slack element; its closed-form
    restitution comes from tests/test_hard_cases.py's snap_case."""
    case, restitution, _ = hard_tests.snap_case(speed)
    return case, dict(closure=1e-2, restitution=(restitution, speed, 5e-3), vacuum=False)  # anchored


def nodes_case(mode):
    net = pynet.rhombic_net(corners=4, diameter=56.0, grid=mode["nodes_grid"], mass=2.0)
    t_end = mode["nodes_t"]
    case = pynet.Case(net, pynet.one_step(15.0, 25.0, bullet_mass=1.5), scene="vacuum",
                      output=pynet.Output(t_end=t_end, interval=t_end / 2, write_tension=False))
    # no tight reference run at 10^5 nodes (DOPRI5 at rtol 1e-8 took over 15 min on the loaded machine):
    # the methods are checked against each other instead (the first method's run is the reference)
    return case, dict(closure=1e-2, cross=1e-3, nodes=case.mesh.attributes["corner_nodes"], vacuum=True)


def long_case(mode):
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    t_end = mode["long_t"]
    case = pynet.Case(net, launch, scene="ground", output=pynet.Output(t_end=t_end, interval=0.5,
                                                                        write_tension=False))
    # the budget is measured against the work gravity does over the fall (most of it goes to air)
    return case, dict(closure=1e-2, closure_scale="gravity", vacuum=False, final_time=t_end, tolerance=1e-4)


CASES = {"stiff": stiff_case, "ratio": ratio_case, "snap": snap_case, "nodes": nodes_case, "long": long_case}

MODES = {
    "quick": dict(stiff_t=0.15, ratio_diameter=4.0, ratio_t=0.1, nodes_grid=0.25, nodes_t=0.002, long_t=10.0),
    "default": dict(stiff_t=0.4, ratio_diameter=8.0, ratio_t=0.3, nodes_grid=0.125, nodes_t=0.02, long_t=60.0),
}


def judge(ds, checks, reference):
    """'' when every check of the case passes, else the first failed one."""
    if not (np.all(np.isfinite(ds.position.values)) and np.all(np.isfinite(ds.velocity.values))):
        return "non-finite state in the file"
    scale = None
    if checks.get("closure_scale") == "gravity":
        scale = float(np.abs(ds.energy_gravity - ds.energy_gravity.isel(time=0)).max())
    value = closure(ds, scale)
    if value > checks["closure"]:
        return f"energy budget open by {value:.1e} (limit {checks['closure']:g})"
    if checks.get("vacuum"):
        momentum = pynet.momentum(ds).values
        drift = float(np.abs(momentum - momentum[0]).max() / max(np.abs(momentum[0]).max(), 1e-300))
        if drift > 1e-9:
            return f"momentum drifts by {drift:.1e}"
    if "restitution" in checks:
        expected, speed, tolerance = checks["restitution"]
        got = float(ds.velocity.values[-1, 1, 0]) / speed
        if abs(got - expected) > tolerance:
            return f"restitution {got:.4f}, closed form {expected:.4f}"
    if "final_time" in checks and float(ds.time.values[-1]) != checks["final_time"]:
        return f"last record at {float(ds.time.values[-1])!r} s"
    if reference is not None and ("agree" in checks or "cross" in checks):
        span = float(np.ptp(reference, axis=0).max()) or 1.0
        gap = float(np.abs(ds.position.values[-1, checks["nodes"]] - reference).max()) / span
        limit = checks.get("agree", checks.get("cross"))
        if gap > limit:
            return f"bullets {gap:.1e} of the span from the {'tight reference' if 'agree' in checks else 'first method'}"
    return ""


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated subset of " + ",".join(CASES))
    parser.add_argument("--out", default=str(HERE / "results"))
    args = parser.parse_args()
    name = "quick" if args.quick else "default"
    mode = MODES[name]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    methods = solver_methods()
    load = os.getloadavg()
    print(f"methods the solver accepts: {', '.join(methods)}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    rows = []
    for case_name in args.cases.split(","):
        case, checks = CASES[case_name](mode)
        reference = None
        if "agree" in checks:
            # the tight reference: DOPRI5 at rtol 1e-8 (nodes in the window where runs converge, SPEC §7)
            ref_ds = case.replace(solver=pynet.Solver(rtol=1e-8, atol=1e-8)).run()
            reference = ref_ds.position.values[-1, checks["nodes"]]
        for method in methods:
            start = time.perf_counter()
            row = dict(case=case_name, nodes=case.mesh.n_node, t_end=case.output.t_end, method=method)
            try:
                ds = case.replace(solver=solver(method, checks.get("tolerance", 1e-6))).run()
            except pynet.PynetError as error:
                row.update(wall=time.perf_counter() - start, steps="", rhs="", verdict=f"stopped: {error}")
            else:
                failed = judge(ds, checks, reference)
                row.update(wall=time.perf_counter() - start,
                           steps=int(ds.attrs["steps_accepted"]) + int(ds.attrs["steps_rejected"]),
                           rhs=int(ds.attrs["rhs_evaluations"]), verdict=f"wrong: {failed}" if failed else "stable")
                scale = None
                if checks.get("closure_scale") == "gravity":
                    scale = float(np.abs(ds.energy_gravity - ds.energy_gravity.isel(time=0)).max())
                row["closure"] = closure(ds, scale)
            if "cross" in checks and reference is None and "closure" in row:
                reference = ds.position.values[-1, checks["nodes"]]
            rows.append(row)
            print(f"{case_name:>6s} {row['nodes']:7d} nodes {row['t_end']:8.4g} s  {method:>8s}  wall {row['wall']:8.2f} s  "
                  f"steps {str(row['steps']):>9s}  closure {row.get('closure', float('nan')):8.1e}  {row['verdict']}")
    fields = ["case", "nodes", "t_end", "method", "wall", "steps", "rhs", "closure", "verdict"]
    with open(out / f"hard_cases_{name}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    (out / f"hard_cases_{name}.json").write_text(json.dumps(
        {"mode": name, "methods": methods, "load_average": load, "rows": rows, "pynet": pynet.__version__},
        indent=1, default=str))
    print(f"wrote {out}/hard_cases_{name}.csv, .json")


if __name__ == "__main__":
    main()
