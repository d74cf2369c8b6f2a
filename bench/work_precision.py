#!/usr/bin/env python3
"""Work against precision: every integrator's cost against the error it buys.

    python3 -P bench/work_precision.py            # cases a, b (10^3 nodes) and m, ~12 minutes
    python3 -P bench/work_precision.py --full     # adds b at 10^4 nodes and c, ~56 minutes here
    python3 -P bench/work_precision.py --quick    # smaller ladders, for a smoke test
    python3 -P bench/work_precision.py --full --cases c   # only case c, ~10 minutes (also: a, b, m)
    python3 -P bench/work_precision.py --full --cases b --nets 56   # only b at 10^4 nodes, ~26 minutes on one core
    python3 -P bench/work_precision.py --full --cases b --nets 56 --scipy-budget 1800   # the same, scipy given 30 min a run

Cases (SPEC §7: node-by-node error means something only in the first few
tenths of a second of a deployment, so the deployment windows are short):
  a  a 2 kg point mass swinging on a 1 m Kevlar tether (ground scene, no
     air), 2 s: smooth, stiff (axial period 22 ms against a 2 s swing);
  b  a one-step launch of a square net from its stowed fold (4 x 1.5 kg
     bullets at 15 m/s, 25 deg off the axis) in vacuum, 18 m (1,089 nodes)
     and, with --full, 56 m (9,801 nodes; shorter ladders over 0.2 s, see
     NET_56), or the nets given by --nets; error measured on every node at
     0.05 s (before the fold's chaos: on an 8 m net, runs at rtol
     1e-7/1e-9/1e-11 agree to 6e-6 m at 0.05 s but only to 0.06-0.1 m from
     0.125 s on) and, over 0.2 s, on the bullets only (whose tracks converge
     much longer: 1e-9 m at 0.1 s, 5e-5 m at 0.2 s);
  c  (--full) the two-step launch of the 56 m hexagonal net in orbit
     (cases/traction_6 settings, 14,911 nodes): all nodes at 0.05 s, and the
     cap, which pulls the net out, at 0.2 s (the bullets fire at 0.3 s; at
     0.2 s the nodes are past the fold's chaos: two references at rtol 1e-8
     differ by 7 % of the span).
  m  MoorDyn's tether (bench/moordyn_peer.py, which says more): a 10 m
     Kevlar tether in 50 segments (20 with --quick), a 2 kg end mass
     swinging from 30 deg, 1 s, damping ratio 0.1 and 0: pynet DOPRI5 and
     Verlet against MoorDyn-C RK2 and RK4 on the same equations, error of
     the end mass / the length against pynet DOPRI5 rtol 1e-11 (MoorDyn RK4
     at its finest step must agree: printed as the reference agreement).
     Needs the bench extra (pip install '.[bench]'); skipped without it.
Methods: pynet DOPRI5, DOP853 and ROS2 ('rosenbrock') over tolerance
ladders, pynet Verlet over a ladder of safety factors (fixed steps), and as
peers (cases a, b) scipy's solve_ivp RK45 and DOP853 on the same equations
with the numpy right-hand side (pynet.testing.reference), one BLAS thread. Error: the
final node positions against a reference converged by two different
methods: pynet DOP853 at a tight tolerance, checked against pynet DOPRI5
(the two must agree far below the errors measured; both printed), as
max |dr| / the net's span. Cost: wall time, right-hand-side evaluations,
steps, and for ROS2 its conjugate-gradient iterations (one product with the
tethers' Jacobian each).

Writes bench/results/work_precision_<mode>.csv and .json and a log-log plot
work_precision_<mode>.png; prints the table. Timings on these noisy 2-core
machines are single runs: compare rows of the same run, as ratios; the load
average is printed with each case.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import csv  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import pynet  # noqa: E402

HERE = Path(__file__).resolve().parent


def _bench_module(name):
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench_core = _bench_module("bench_core")


def pendulum_case():
    """(a) 2 kg on a 1 m, 1 mm Kevlar tether from a fixed node, released at 30 degrees."""
    angle = math.radians(30.0)
    mesh = pynet.Mesh(position=[[0, 0, 0], [math.sin(angle), 0, -math.cos(angle)]], element_nodes=[[0, 1]],
                      rest_length=[1.0], diameter=[1e-3], point_mass=[0.0, 2.0], hold_group=[-1, 0])
    return pynet.Case(mesh, scene=pynet.Scene("ground", air_density=0.0), output=pynet.Output(t_end=2.0, interval=2.0))


def net_case(diameter, t_end):
    """(b) a one-step launch of a square net from its stowed fold, in vacuum
    (4 x 1.5 kg bullets at 15 m/s, 25 deg off the axis). In vacuum the
    canister's support of stowed nodes has nothing to cancel, so the numpy
    model of the peers runs the same equations."""
    net = pynet.rhombic_net(corners=4, diameter=diameter, grid=0.4, mass=2.0 * (diameter / 56.0) ** 2)
    return pynet.Case(net, pynet.one_step(15.0, 25.0, bullet_mass=1.5), scene="vacuum",
                      output=pynet.Output(t_end=t_end, interval=t_end))


def hexagon_case(t_end):
    """(c) cases/traction_6: the 56 m hexagonal net, two-step, in orbit."""
    spec = importlib.util.spec_from_file_location("make_cases", HERE.parent / "cases" / "make_cases.py")
    make_cases = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_cases)
    case = make_cases.traction(6)
    return case.replace(output=pynet.Output(t_end=t_end, interval=t_end))


def run_pynet(case, method, **solver):
    case = case.replace(solver=pynet.Solver(method=method, **solver))
    start = time.perf_counter()
    ds = case.run()
    wall = time.perf_counter() - start
    return ds.position.values[-1], dict(wall=wall, rhs=int(ds.attrs["rhs_evaluations"]),
                                        steps=int(ds.attrs["steps_accepted"]) + int(ds.attrs["steps_rejected"]),
                                        cg=int(ds.attrs["linear_iterations"]))


def run_scipy(case, method, rtol, atol, budget):
    """solve_ivp on the numpy model (bench_core's runner); None when it would exceed the time budget."""
    run = bench_core.run_scipy(pynet, case, method, rtol, budget, atol=atol)
    if not run["completed"]:
        return None, dict(wall=float("nan"), rhs=run["rhs_evaluations"], steps=0, cg=0)
    return run["final"], dict(wall=run["wall_s"], rhs=run["rhs_evaluations"], steps=run["steps"], cg=0)


def ladder(name, case, mode, nodes=None, peers=True):
    """Every method on one case; error over ``nodes`` (default all)."""
    rows = []
    pick = slice(None) if nodes is None else list(nodes)
    print(f"[{name}] load average {os.getloadavg()[0]:.2f} (2 cores)")
    reference_final, reference_cost = run_pynet(case, "dop853", rtol=mode["reference"], atol=mode["reference"])
    reference_final = reference_final[pick]
    span = float(np.ptp(reference_final, axis=0).max()) or 1.0
    check, check_cost = run_pynet(case, "dopri5", rtol=mode["check"], atol=mode["check"])
    agreement = float(np.abs(check[pick] - reference_final).max()) / span
    print(f"[{name}] reference: DOP853 rtol {mode['reference']:g} ({reference_cost['wall']:.1f} s); DOPRI5 at rtol "
          f"{mode['check']:g} agrees to {agreement:.1e} of the span ({check_cost['wall']:.1f} s)")

    def record(method, setting, final, cost):
        error = float("nan") if final is None else float(np.abs(final[pick] - reference_final).max()) / span
        rows.append(dict(case=name, method=method, setting=setting, error=error, **cost))
        print(f"[{name}] {method:>16s} {setting:>12s}  error {error:9.2e}  wall {cost['wall']:8.3f} s  "
              f"rhs {cost['rhs']:9d}  steps {cost['steps']:8d}  cg {cost['cg']:9d}", flush=True)

    for method in ("dopri5", "dop853", "rosenbrock"):
        for tolerance in mode[method]:
            final, cost = run_pynet(case, method, rtol=tolerance, atol=tolerance)
            record(f"pynet-{method}", f"rtol {tolerance:g}", final, cost)
    for safety in mode["safeties"]:
        final, cost = run_pynet(case, "verlet", safety=safety)
        record("pynet-verlet", f"safety {safety:g}", final, cost)
    for method in ("RK45", "DOP853") if peers else ():
        for tolerance in mode["scipy_tolerances"]:
            final, cost = run_scipy(case, method, tolerance, tolerance, mode["scipy_budget"])
            record(f"scipy-{method}", f"rtol {tolerance:g}", final, cost)
    return rows, agreement


MODES = {
    "quick": dict(dopri5=(1e-4, 1e-6), dop853=(1e-4, 1e-7), rosenbrock=(1e-3, 1e-4), safeties=(0.9, 0.45),
                  scipy_tolerances=(1e-4,), scipy_budget=60.0, reference=1e-11, check=1e-10, nets=(8.0,),
                  hexagon=False),
    "default": dict(dopri5=(1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8), dop853=(1e-4, 1e-6, 1e-8, 1e-10),
                    rosenbrock=(1e-2, 1e-3, 1e-4, 1e-5), safeties=(0.9, 0.45, 0.225, 0.1125),
                    scipy_tolerances=(1e-4, 1e-6), scipy_budget=120.0, reference=1e-12, check=1e-11,
                    nets=(18.0,), hexagon=False),
    "full": dict(dopri5=(1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8), dop853=(1e-4, 1e-6, 1e-8, 1e-10),
                 rosenbrock=(1e-2, 1e-3, 1e-4, 1e-5), safeties=(0.9, 0.45, 0.225, 0.1125),
                 scipy_tolerances=(1e-4, 1e-6), scipy_budget=600.0, reference=1e-12, check=1e-11,
                 nets=(18.0, 56.0), hexagon=True),
}
#: the bullets at 0.2 s: the net's chaos sets a floor near 1e-5 of the span that
#: no tolerance goes below (two references at 1e-10 and 1e-11 differ by 8e-6 on
#: the 8 m net), so a cheaper reference and shorter explicit ladders suffice
LATE = dict(dopri5=(1e-3, 1e-4, 1e-5, 1e-6, 1e-7), dop853=(1e-4, 1e-6), rosenbrock=(1e-2, 1e-3, 1e-4),
            reference=1e-10, check=1e-9)
#: the 56 m square net (9,801 nodes), on one core: (early, late) settings over the mode's
#: (and, late, LATE's). At 0.05 s every run is cheap (DOP853 at rtol 1e-12: 4,338 RHS,
#: 3.2 s): the full ladders and references stay. Over 0.2 s the RHS cost 0.5-0.6 ms and
#: the references are the expensive part (DOP853 at 1e-10: 788,851 RHS, 467 s; DOPRI5
#: at 1e-9: 257,755 RHS, 126 s), kept for the same floor as at 18 m; the ladders stop
#: where the chaos floor is reached at 18 m (DOP853 at 1e-4 already takes 37,444 RHS),
#: ROS2 at the loose tolerances only, and each scipy peer (3.4 ms an RHS) gets 300 s.
NET_56 = (dict(scipy_budget=300.0),
          dict(dopri5=(1e-3, 1e-4, 1e-5, 1e-6, 1e-7), dop853=(1e-4, 1e-5, 1e-6), rosenbrock=(1e-2, 1e-3),
               safeties=(0.9, 0.45, 0.225), scipy_budget=300.0))
#: settings per (mode, net diameter [m]) over the mode's
PER_NET = {("full", 56.0): NET_56}
#: case c is 15k nodes: short ladders. At 0.2 s (the cap pulling the net out; the bullets
#: fire at 0.3 s) the node positions are past the fold's chaos: DOP853 and DOPRI5 at rtol
#: 1e-8 differ by 6.9e-2 of the span there, and every method lands at 4e-2-1.5e-1. So, as
#: in case b: all nodes at 0.05 s, and the cap (which pulls the net) at 0.2 s.
HEXAGON = dict(dopri5=(1e-4, 1e-5, 1e-6), dop853=(1e-6,), rosenbrock=(1e-3,), safeties=(0.9,),
               scipy_tolerances=(), scipy_budget=0.0, reference=1e-8, check=1e-8)


def plot(rows, path):
    """Error against wall time (top) and against RHS evaluations (bottom: the
    small cases' wall times are the file I/O floor of ~0.1 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = sorted({row["case"] for row in rows})
    fig, axes = plt.subplots(2, len(cases), figsize=(5.5 * len(cases), 8.0), squeeze=False)
    for column, name in enumerate(cases):
        for ax, cost, label in ((axes[0, column], "wall", "wall time [s]"),
                                (axes[1, column], "rhs", "RHS evaluations")):
            for method in sorted({row["method"] for row in rows}):
                points = [(row[cost], row["error"]) for row in rows
                          if row["case"] == name and row["method"] == method and np.isfinite(row["error"])]
                if points:
                    work, error = zip(*sorted(points))
                    ax.loglog(work, error, "o-", label=method)
            ax.set_xlabel(label)
            ax.set_ylabel("position error / span")
            ax.set_title(name, fontsize=9)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def moordyn_ladders(mode_name):
    """(m) MoorDyn's tether, side by side (bench/moordyn_peer.py's case and runs,
    damping ratio 0.1 and 0): rows in this script's form, and per ratio the
    agreement of the two codes (MoorDyn RK4 at its finest step against the
    pynet DOPRI5 rtol 1e-11 reference, relative to the length). Empty when the
    moordyn package (the bench extra) is not installed."""
    try:
        import moordyn  # noqa: F401
    except ImportError:
        print("[m] skipped: the moordyn package is not installed (pip install '.[bench]')")
        return [], {}
    peer = _bench_module("moordyn_peer")
    mode = peer.MODES["quick" if mode_name == "quick" else "default"]
    rows, agreements = [], {}
    for zeta in peer.DAMPING_RATIOS:
        label = (f"m: MoorDyn's tether, {mode['segments']} segments, end mass swinging, "
                 f"{mode['t_end']:g} s, zeta {zeta:g}")
        print(f"[{label}] load average {os.getloadavg()[0]:.2f} (2 cores)")
        peer_rows = peer.run_case(mode, zeta)
        rows += [dict(case=label, method=row["code"], setting=row["setting"], error=row["error"], wall=row["wall"],
                      rhs=row["rhs"], steps=row["steps"], cg=0) for row in peer_rows]
        finest = [row for row in peer_rows if row["code"] == "moordyn-RK4"]
        agreements[label] = min(row["error"] for row in finest) if finest else float("nan")
    return rows, agreements


def parse_nets(parser, text):
    """--nets: comma-separated diameters [m] of case b's square nets, each in [2, 100]."""
    try:
        nets = tuple(float(item) for item in text.split(","))
    except ValueError:
        parser.error(f"--nets must be comma-separated numbers (net diameters in m), got {text!r}")
    bad = [d for d in nets if not 2.0 <= d <= 100.0]
    if bad:
        parser.error(f"--nets: each diameter must be in [2, 100] m, got {', '.join(f'{d:g}' for d in bad)}")
    return nets


#: a, b, c: pynet's methods and scipy's; m: MoorDyn's tether
DEFAULT_CASES = "a,b,c,m"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--full", action="store_true")
    parser.add_argument("--out", default=str(HERE / "results"))
    parser.add_argument("--cases", default=DEFAULT_CASES,
                        help="comma-separated subset of a, b, c, m (c only with --full; m needs moordyn)")
    parser.add_argument("--nets", default=None,
                        help="case b's square nets, comma-separated diameters in m, each in [2, 100] "
                             "(default: the mode's, 8 quick, 18 default, 18,56 full)")
    parser.add_argument("--scipy-budget", type=float, default=None,
                        help="seconds each scipy run may take, for every case (default: the mode's and "
                             "net's, 60-600 s); a run that would exceed it is reported as not finished")
    args = parser.parse_args()
    if args.scipy_budget is not None and not args.scipy_budget > 0:
        parser.error(f"--scipy-budget must be > 0 s, got {args.scipy_budget:g}")
    name = "quick" if args.quick else "full" if args.full else "default"
    mode = MODES[name]
    wanted = set(args.cases.split(","))
    nets = mode["nets"] if args.nets is None else parse_nets(parser, args.nets)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, agreements = [], {}
    cases = []
    if "a" in wanted:
        cases.append(("a: pendulum on a stiff tether, 2 s", pendulum_case(), None, mode))
    for d in nets if "b" in wanted else ():
        early, late = net_case(d, 0.05), net_case(d, 0.2)
        early_settings, late_settings = PER_NET.get((name, d), ({}, {}))
        cases.append((f"b: square net {d:g} m ({early.mesh.n_node} nodes), all nodes at 0.05 s", early, None,
                      dict(mode, **early_settings)))
        cases.append((f"b: square net {d:g} m, bullets at 0.2 s", late, late.mesh.attributes["corner_nodes"],
                      {**mode, **LATE, **late_settings}))
    if mode["hexagon"] and "c" in wanted:
        early, late = hexagon_case(0.05), hexagon_case(0.2)
        label = f"c: 56 m hexagon, two-step, orbit ({early.mesh.n_node} nodes)"
        cases.append((f"{label}, all nodes at 0.05 s", early, None, dict(mode, **HEXAGON)))
        cases.append((f"{label}, the cap at 0.2 s", late, [late.mesh.attributes["centre_node"]],
                      dict(mode, **HEXAGON)))
    for label, case, nodes, settings in cases:
        if args.scipy_budget is not None:
            settings = dict(settings, scipy_budget=args.scipy_budget)
        case_rows, agreements[label] = ladder(label, case, settings, nodes, peers=bool(settings["scipy_tolerances"]))
        rows += case_rows
    if "m" in wanted:
        peer_rows, peer_agreements = moordyn_ladders(name)
        rows += peer_rows
        agreements.update(peer_agreements)
    if args.cases != DEFAULT_CASES:
        name += "_" + args.cases.replace(",", "")
    if args.nets is not None:
        name += "_" + "_".join(f"{d:g}m" for d in nets)
    with open(out / f"work_precision_{name}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / f"work_precision_{name}.json").write_text(json.dumps(
        {"mode": name, "rows": rows, "reference_agreement": agreements, "pynet": pynet.__version__,
         "scipy_budget_s": args.scipy_budget}, indent=1))
    plot(rows, out / f"work_precision_{name}.png")
    print(f"wrote {out}/work_precision_{name}.csv, .json, .png")


if __name__ == "__main__":
    main()
