#!/usr/bin/env python3
"""Fidelity ladder: the same deployment on coarser equivalent nets, each
deployment index's error against the finest net, against the cost.

    python3 -P studies/fidelity.py            # 28 m square net, h = 0.4 / 0.8 / 1.6 m, 3.5 s, ~8 minutes here
    python3 -P studies/fidelity.py --quick    # 14 m net, 1.5 s

Deployment: a two-step launch of a square net in the orbit scene (no air,
as the paper's traction study; cap 1 kg at 10 m/s, bullets 4 x 1.5 kg at
15 m/s and 25 degrees once the cap has travelled 3 m), Verlet at safety 0.9.

Equivalence of the coarse nets (mesh grid h against the finest h0 = 0.4 m):
- equal total tether mass and the same material (E, density), so the tether
  cross-section A grows as h (the total tether length falls as 1/h). Then the
  sheet's areal density (2 rho A / h) and its membrane stiffness per unit
  width (EA / h) are both those of the finest net: matching the total mass
  matches the axial stiffness per unit width, with no separate scaling of E;
- damping ratio zeta0 h0 / h, so that the membrane's viscous coefficient per
  unit width (c l0 / h, with c = 2 zeta sqrt(rho A E A) proportional to A)
  is also that of the finest net (zeta0 = 0.1);
- the same bullets, cap and launch; the same design outline.
Not equivalent, and not wanted: the sheet's bending and the wavelengths it
can carry (a coarse net cannot fold finer than h), which is what the ladder
measures. Air would not be equivalent either (drag goes with the tether
diameter, sqrt(A)), hence the orbit scene.

Indexes (pynet.indexes, SPEC §7: a deployment is chaotic in its details, so
only integral quantities are compared): largest projected area, opening
time, effective time and distance, largest D_h, largest internal and
external diameters, largest deployment radius, the final energy
attenuation, internal force per unit width (tension / h: a coarse element
carries the width of h/h0 fine ones), and the largest relative gap of the
D_h(t) and projected-area(t) curves over the window. Error: |index - index at
h0| / |index at h0|. Cost: wall time and node-steps.

Writes studies/results/fidelity_<mode>.csv, .json and a plot
fidelity_<mode>.png of index error against wall time; prints the table.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path

import numpy as np

import pynet

HERE = Path(__file__).resolve().parent
FINEST = 0.4
ZETA = 0.1

MODES = {
    "quick": dict(diameter=14.0, t_end=1.5, grids=(0.4, 0.8, 1.6)),
    "default": dict(diameter=28.0, t_end=3.5, grids=(0.4, 0.8, 1.6)),
}


def case(diameter, grid, t_end, safety=0.9):
    # 2 kg on the 56 m net of the paper; the same areal density here
    mass = 2.0 * (diameter / 56.0) ** 2
    material = pynet.Material(damping_ratio=ZETA * FINEST / grid)
    net = pynet.rhombic_net(corners=4, diameter=diameter, grid=grid, mass=mass, material=material)
    launch = pynet.two_step(10.0, 15.0, 25.0, 3.0, bullet_mass=1.5, cap_mass=1.0)
    return pynet.Case(net, launch, scene="orbit", material=material, solver=pynet.Solver(method="verlet", safety=safety),
                      output=pynet.Output(t_end=t_end, interval=0.01))


def indexes(ds, grid):
    summary = pynet.indexes.summary(ds)
    values = {name: float(summary[name]) for name in (
        "max_projected_area", "opening_time", "effective_time", "effective_distance", "max_D_h",
        "max_internal_diameter", "max_external_diameter", "max_deployment_radius", "final_energy_attenuation")}
    # internal force per unit width [N/m]: a coarse element carries the width of grid/FINEST fine ones
    for name in ("force_overall_max", "force_overall_mean"):
        values[f"{name}_per_width"] = float(summary[name]) / grid
    curves = {"D_h": pynet.indexes.horizontal_distance(ds).values,
              "projected_area": pynet.indexes.projected_area(ds).values}
    return values, curves


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=str(HERE / "results"))
    args = parser.parse_args()
    name = "quick" if args.quick else "default"
    mode = MODES[name]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    print(f"{mode['diameter']:g} m square net, two-step, orbit, {mode['t_end']:g} s, Verlet; "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    runs = []
    # the last run is the finest net again at a smaller step: its index gaps to the first are the floor
    # set by the deployment's chaos (and the step), below which a coarse net's error means nothing
    for grid, safety in [(g, 0.9) for g in mode["grids"]] + [(mode["grids"][0], 0.6)]:
        c = case(mode["diameter"], grid, mode["t_end"], safety)
        start = time.perf_counter()
        ds = c.run()
        wall = time.perf_counter() - start
        values, curves = indexes(ds, grid)
        steps = int(ds.attrs["steps_accepted"])
        runs.append(dict(grid=grid, safety=safety, actual_grid=float(c.mesh.attributes["grid"]), nodes=c.mesh.n_node,
                         elements=c.mesh.n_element, tether_diameter=float(c.mesh.attributes["tether_diameter"]),
                         net_mass=float(c.mesh.attributes["net_mass"]), wall=wall, steps=steps,
                         node_steps=steps * c.mesh.n_node, values=values, curves=curves,
                         closure=float(np.abs(pynet.energy_budget(ds).closure).max())))
        print(f"h {grid:4.2f} m, safety {safety:g} ({c.mesh.n_node:5d} nodes, tether {1e3 * runs[-1]['tether_diameter']:.3f} mm, "
              f"net {runs[-1]['net_mass']:.3f} kg): wall {wall:7.2f} s, {steps} steps")
    finest = runs[0]
    rows = []
    names = list(finest["values"])
    for run in runs:
        row = dict(grid=run["grid"], safety=run["safety"], nodes=run["nodes"], wall=run["wall"], steps=run["steps"],
                   node_steps=run["node_steps"], budget_closure_J=run["closure"])
        for key in names:
            reference = finest["values"][key]
            row[key] = run["values"][key]
            row[f"{key}_error"] = abs(run["values"][key] - reference) / abs(reference) if reference else float("nan")
        for key, curve in run["curves"].items():
            reference = finest["curves"][key]
            row[f"{key}_curve_error"] = float(np.abs(curve - reference).max() / np.abs(reference).max())
        rows.append(row)
    error_keys = [k for k in rows[0] if k.endswith("_error")]
    print(f"\n{'index':>36s} " + " ".join(f"{'h ' + str(r['grid']) + (' floor' if r['safety'] != 0.9 else ''):>20s}" for r in rows))
    for key in names:
        print(f"{key:>36s} " + " ".join(f"{r[key]:10.4g} ({r[key + '_error']:7.1e})" for r in rows))
    for key in ("D_h_curve_error", "projected_area_curve_error"):
        print(f"{key:>36s} " + " ".join(f"{r[key]:20.1e}" for r in rows))
    print(f"{'wall [s]':>36s} " + " ".join(f"{r['wall']:20.2f}" for r in rows))
    print(f"{'node-steps':>36s} " + " ".join(f"{r['node_steps']:20.3g}" for r in rows))
    with open(out / f"fidelity_{name}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / f"fidelity_{name}.json").write_text(json.dumps(
        {"mode": name, "case": {**mode, "finest": FINEST, "zeta_at_finest": ZETA}, "load_average": load,
         "rows": rows, "pynet": pynet.__version__}, indent=1))
    plot(rows, error_keys, out / f"fidelity_{name}.png")
    print(f"wrote {out}/fidelity_{name}.csv, .json, .png")


def plot(rows, error_keys, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    coarse = [r for r in rows[1:] if r["safety"] == 0.9]
    floor = [r for r in rows if r["safety"] != 0.9]
    wall = [r["wall"] for r in coarse]
    styles = ["o-", "s--", "^-.", "v:"]
    for k, key in enumerate(error_keys):
        errors = [max(r[key], 1e-5) for r in coarse]
        line, = ax.loglog(wall, errors, styles[k % 4], label=key.replace("_error", ""))
        if floor:
            ax.plot([floor[0]["wall"]], [max(floor[0][key], 1e-5)], styles[k % 4][0], color=line.get_color(),
                    mfc="none")
    for r in coarse:
        ax.annotate(f"h = {r['grid']:g} m", (r["wall"], 1.3e-5), fontsize=8)
    if floor:
        ax.annotate("h = 0.4 m at safety 0.6 (open: the chaos floor)", (floor[0]["wall"], 1.3e-5), fontsize=7,
                    rotation=90)
    ax.axvline(rows[0]["wall"], color="k", lw=0.8, ls="--")
    ax.annotate(f"h = {rows[0]['grid']:g} m (reference)", (rows[0]["wall"], 2e-4), fontsize=8, rotation=90)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("relative error against the finest net (1e-5: equal)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
