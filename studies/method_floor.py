#!/usr/bin/env python3
"""Which method sits on the chaos floor for the least CPU (issue 16, point 5).

    python3 -P studies/method_floor.py [--net 8|14] [--members 6] [--workers 2] [--folder studies/results/method_floor]

A proxy of the 56 m cases of ``cases/`` (two-step launch of a square rhombic
net, the study's areal density, Table 2 bullets, in orbit; docs/make_ensembles.py's
case): ``--net 8`` is the 8 m net at grid 0.5 m (169 nodes, 2 s), ``--net 14``
the 14 m net at grid 0.4 m (625 nodes, 1.5 s). Every
member (a normal displacement of sd 1 mm of every stowed coordinate,
pynet.Perturbation) runs with every setting: Verlet at safety 0.9 and 0.45,
DOPRI5 at rtol 1e-3 / 1e-4 / 1e-5, DOP853 at 1e-3 / 1e-4, and the reference,
DOPRI5 at rtol 1e-6. Each setting is its own ensemble (the same seed: the
same members) on a Dask LocalCluster of ``--workers`` one-thread process
workers; its **CPU** is the workers' process CPU time over that ensemble
(``client.run(time.process_time)`` before and after), so that other jobs on
the machine do not enter it.

For each setting and index (``pynet.error_against_spread``): the largest
error/spread over time, and the median of error/spread over t >= 1 s (past
saturation, where two settings on one member differ like two members: the
floor is about sqrt(2)). A setting is **on
the floor** when its error/spread past saturation is no larger than that of
the settings a decade tighter of the same method (refinement buys nothing
there).

Writes FOLDER/method_floor_<net>.json and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

import pynet
from pynet.ensemble import Perturbation, error_against_spread

HERE = Path(__file__).resolve().parent
SERIES = ("D_h", "D_v", "deployment_radius", "internal_diameter", "external_diameter", "projected_area",
          "force_max", "force_mean", "force_variance", "energy_attenuation")
GEOMETRIC = ("D_h", "D_v", "deployment_radius", "internal_diameter", "external_diameter", "projected_area")
PERTURB = Perturbation(position=1e-3)
SETTINGS = {
    "verlet 0.9": pynet.Solver(method="verlet", safety=0.9),
    "verlet 0.45": pynet.Solver(method="verlet", safety=0.45),
    "dopri5 1e-3": pynet.Solver(method="dopri5", rtol=1e-3, atol=1e-3),
    "dopri5 1e-4": pynet.Solver(method="dopri5", rtol=1e-4, atol=1e-4),
    "dopri5 1e-5": pynet.Solver(method="dopri5", rtol=1e-5, atol=1e-5),
    "dop853 1e-3": pynet.Solver(method="dop853", rtol=1e-3, atol=1e-3),
    "dop853 1e-4": pynet.Solver(method="dop853", rtol=1e-4, atol=1e-4),
    "dopri5 1e-6": pynet.Solver(method="dopri5", rtol=1e-6, atol=1e-6),
}
REFERENCE = "dopri5 1e-6"
NETS = {8: dict(diameter=8.0, grid=0.5, t_end=2.0, interval=0.02),
        14: dict(diameter=14.0, grid=0.4, t_end=1.5, interval=0.02)}


def proxy_case(net: int) -> pynet.Case:
    p = NETS[net]
    mesh = pynet.rhombic_net(corners=4, diameter=p["diameter"], grid=p["grid"], mass=2.0 * (p["diameter"] / 56.0) ** 2)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, cap_mass=1.0, bullet_mass=pynet.equal_energy_bullet_mass(4),
                            canister=pynet.Canister(axis=(0.0, 1.0, 0.0)))
    return pynet.Case(mesh, launch, scene="orbit", solver=pynet.Solver(rtol=1e-4, atol=1e-4),
                      output=pynet.Output(t_end=p["t_end"], interval=p["interval"]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--net", type=int, choices=sorted(NETS), default=8)
    parser.add_argument("--members", type=int, default=6)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--folder", default=str(HERE / "results" / "method_floor"))
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    args = parser.parse_args(argv)
    from distributed import Client, LocalCluster

    folder = Path(args.folder) / f"net{args.net}"
    case = proxy_case(args.net)
    names = list(dict.fromkeys(args.settings + [REFERENCE]))
    results, cpu = {}, {}
    load0 = list(__import__("os").getloadavg())
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        for name in names:
            before = client.run(time.process_time)
            r = pynet.ensemble(case.replace(solver=SETTINGS[name]), args.members, PERTURB, seed=0,
                               solvers={name: SETTINGS[name]}, folder=folder / name.replace(" ", "_"),
                               scheduler=client)
            after = client.run(time.process_time)
            cpu[name] = sum(after[w] - before.get(w, 0.0) for w in after)
            results[name] = r
            print(f"  {name}: {cpu[name]:.1f} s CPU ({cpu[name] / args.members:.2f} per member), "
                  f"{float(r.rhs_evaluations_total.mean()):.0f} RHS per member, status "
                  f"{sorted(set(map(str, r.status.values.ravel())))}", flush=True)
    keep = [n for n, v in results[REFERENCE].data_vars.items() if "solver" in v.dims]
    merged = xr.concat([results[n][keep] for n in names], dim="solver")
    view = error_against_spread(merged, reference=REFERENCE, fraction=0.1)
    t = merged.time.values
    if np.issubdtype(t.dtype, np.timedelta64):
        t = t / np.timedelta64(1, "s")
    late = t >= 1.0
    table = {}
    for name in names:
        row = {"cpu_s_per_member": cpu[name] / args.members,
               "rhs_per_member": float(merged.rhs_evaluations_total.sel(solver=name).mean())}
        for index in SERIES:
            err = view[f"{index}_error"].sel(solver=name).values
            spread = view[f"{index}_spread"].values
            yard = np.maximum(spread, 0.01 * np.nanmax(spread))
            row[f"{index}_max"] = float(view[f"{index}_ratio"].sel(solver=name))
            row[f"{index}_late"] = float(np.nanmedian(err[late] / yard[late]))
        row["geometric_late_worst"] = max(row[f"{i}_late"] for i in GEOMETRIC)
        row["all_late_worst"] = max(row[f"{i}_late"] for i in SERIES)
        table[name] = row
    ref_cpu = table[REFERENCE]["cpu_s_per_member"]
    print()
    print(f"proxy: {args.net} m square net, {case.mesh.n_node} nodes, two-step in orbit, {NETS[args.net]['t_end']} s, "
          f"{args.members} members, 1 mm; reference {REFERENCE}; load {load0} -> {list(__import__('os').getloadavg())}")
    print("| setting | CPU s / member | x reference CPU | RHS / member | error/spread, median t >= 1 s: "
          "geometric worst | all worst | D_h | projected area | max tension | energy att. | largest over time, all |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, row in table.items():
        print(f"| {name} | {row['cpu_s_per_member']:.2f} | {row['cpu_s_per_member'] / ref_cpu:.2f} | "
              f"{row['rhs_per_member']:.0f} | "
              f"{row['geometric_late_worst']:.2f} | {row['all_late_worst']:.2f} | {row['D_h_late']:.2f} | "
              f"{row['projected_area_late']:.2f} | {row['force_max_late']:.2f} | {row['energy_attenuation_late']:.2f} | "
              f"{float(view.worst_ratio.sel(solver=name)):.1f} |")
    out = Path(args.folder) / f"method_floor_{args.net}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"net": args.net, "members": args.members, "nodes": case.mesh.n_node,
                               "reference": REFERENCE, "table": table, "loadavg_start": load0}, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
