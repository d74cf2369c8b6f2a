#!/usr/bin/env python3
"""Why Verlet's energy budget opens on the deploying net (issue 16, point 5).

    python3 -P studies/verlet_budget.py [--diameter 28] [--t-end 3] [--safety 0.9 0.6 0.45] [--undamped]

1. **The scheme on one damped mode** (numpy, the arithmetic of
   fortran/core/pynet_verlet.f90): x'' = -w^2 x - 2 zeta w x', started from
   an impulse (x = 0, v = 1: how a snap feeds an axial mode), run until it
   has died out. The energy it really lost (1/2 exactly) against the
   budget's damping quadrature as pynet computes it (trapezoidal rule on
   the power c v_p^2 at the predicted velocity v_p = v + h a at which the
   force is evaluated), and against the work of that force along the
   kicked velocity (c v_p v_new), for h w from 0.25 to 1.8.
2. **The net**: bench_core's launch (bench/README.md item 3) on a square net
   of ``--diameter`` (grid 0.4 m, the study's areal density), on the ground,
   Verlet at each ``--safety``: the closure over time (relative to the
   largest kinetic + elastic energy) next to the terms of the budget, so one
   sees which term opens it, when, and how it scales with h. ``--undamped``
   adds a run with damping ratio 0.

Prints tables; the reading is in docs/performance.md, "Which method for which case".
"""

from __future__ import annotations

import argparse
import math
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
# bench_core (its launch and net), loaded by its path: bench/ is not a package
_spec = importlib.util.spec_from_file_location("bench_core", HERE.parent / "bench" / "bench_core.py")
bench_core = importlib.util.module_from_spec(_spec)
sys.modules["bench_core"] = bench_core
_spec.loader.exec_module(bench_core)


def one_mode(hw: float, zeta: float = 0.05) -> dict:
    """Dissipation of one damped mode under pynet's Verlet, and two quadratures of it."""
    w, c = 1.0, 2.0 * zeta
    h = hw / w
    x, v = 0.0, 1.0
    a = -w * w * x - c * v
    energy0 = 0.5 * v * v + 0.5 * w * w * x * x
    power_pred_old = power_work_old = c * v * v
    pred = work = 0.0
    for _ in range(int(40.0 / (zeta * w * h)) + 1):
        x_new = x + h * v + 0.5 * h * h * a
        v_pred = v + h * a
        a_new = -w * w * x_new - c * v_pred
        v_new = v + 0.5 * h * (a + a_new)
        power_pred, power_work = c * v_pred * v_pred, c * v_pred * v_new
        pred += 0.5 * h * (power_pred_old + power_pred)
        work += 0.5 * h * (power_work_old + power_work)
        power_pred_old, power_work_old = power_pred, power_work
        x, v, a = x_new, v_new, a_new
    lost = energy0 - (0.5 * v * v + 0.5 * w * w * x * x)
    return {"hw": hw, "lost": lost, "quadrature_predicted": pred / lost - 1.0, "work_kicked": work / lost - 1.0}


def net_run(pynet, bench_core, diameter: float, t_end: float, safety: float, zeta: float | None = None) -> dict:
    mode = dict(diameter=diameter, grid=0.4, mass=2.0 * (diameter / 56.0) ** 2, t_end=t_end)
    case = bench_core.deployment_case(pynet, mode)
    mesh = case.mesh
    if zeta is not None:
        mesh.damping_ratio = np.full(mesh.n_element, float(zeta))
    case = case.replace(mesh=mesh, solver=pynet.Solver(method="verlet", safety=safety),
                        output=pynet.Output(t_end=t_end, interval=t_end / 60, write_tension=False))
    cpu0 = time.process_time()
    ds = case.run()
    cpu = time.process_time() - cpu0
    budget = pynet.energy_budget(ds)
    scale = float((ds.energy_kinetic + ds.energy_elastic).max())
    t = ds.time.values
    if np.issubdtype(t.dtype, np.timedelta64):
        t = t / np.timedelta64(1, "s")
    return {"safety": safety, "zeta": zeta, "n_node": mesh.n_node, "steps": int(ds.attrs["steps_accepted"]),
            "cpu_s": cpu, "t": t, "closure": budget.closure.values / scale, "scale": scale,
            **{name: ds[f"energy_{name}"].values for name in ("kinetic", "elastic", "damping", "air", "gravity")}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--diameter", type=float, default=28.0)
    parser.add_argument("--t-end", type=float, default=3.0)
    parser.add_argument("--safety", type=float, nargs="+", default=[0.9, 0.6, 0.45])
    parser.add_argument("--undamped", action="store_true")
    args = parser.parse_args(argv)

    print("1. one damped mode (zeta 0.05) from an impulse: relative error of the dissipated energy")
    print("| h w | trapezoid of c v_p^2 (pynet) | trapezoid of c v_p v_new |")
    print("|---|---|---|")
    for hw in (0.25, 0.5, 1.0, 1.4, 1.8):
        r = one_mode(hw)
        print(f"| {hw:g} | {r['quadrature_predicted']:+.4f} | {r['work_kicked']:+.4f} |")

    pynet = bench_core.import_pynet()
    pynet.threads(1)
    runs = [net_run(pynet, bench_core, args.diameter, args.t_end, s) for s in args.safety]
    if args.undamped:
        runs.append(net_run(pynet, bench_core, args.diameter, args.t_end, args.safety[0], zeta=0.0))
    print(f"\n2. bench_core's launch on the {args.diameter:g} m net ({runs[0]['n_node']} nodes), ground, "
          f"Verlet, {args.t_end:g} s; closure relative to the largest kinetic + elastic energy")
    pick = np.linspace(0, len(runs[0]["t"]) - 1, 7).astype(int)
    print("| safety | zeta | steps | CPU s | closure at t = " + " / ".join(f"{runs[0]['t'][k]:.2f}" for k in pick)
          + " s | damping at the end [J] | kinetic at the end [J] | air at the end [J] |")
    print("|---|---|---|---|---|---|---|---|")
    for r in runs:
        zeta = "0.1 (case)" if r["zeta"] is None else f"{r['zeta']:g}"
        print(f"| {r['safety']:g} | {zeta} | {r['steps']} | {r['cpu_s']:.1f} | "
              + " / ".join(f"{r['closure'][k]:.2e}" for k in pick)
              + f" | {r['damping'][-1]:.3f} | {r['kinetic'][-1]:.3f} | {r['air'][-1]:.3f} |")
    damped = [r for r in runs if r["zeta"] is None]
    if len(damped) >= 2:
        a, b = damped[0], damped[-1]
        print(f"\nclosure ratio safety {a['safety']:g} / {b['safety']:g}: {a['closure'][-1] / b['closure'][-1]:.2f} "
              f"(h^2: {(a['safety'] / b['safety']) ** 2:.2f}); change of closure x scale "
              f"{(a['closure'][-1] - b['closure'][-1]) * a['scale']:.3f} J, of the damping term "
              f"{a['damping'][-1] - b['damping'][-1]:.3f} J, of the kinetic energy "
              f"{a['kinetic'][-1] - b['kinetic'][-1]:+.3f} J")
    return 0


if __name__ == "__main__":
    sys.exit(main())
