#!/usr/bin/env python3
"""Fig 11 as the paper made it: one-step against two-step ejection in the
airdrop scene (ground, gravity, air, ejection straight down), on the airdrop
tests' nets, as ensembles; and the same nets in orbit (issue 18, point 2).

    python3 -P studies/airdrop_schemes.py run       # 3 nets x 2 schemes x 2 scenes x 12 members, ~10 CPU-min here
    python3 -P studies/airdrop_schemes.py report    # bands figure, confidences, JSON

Nets: cases/make_cases.py's airdrop cases (a: square 10 m, bullets 15 m/s;
b: square 10 m, 20 m/s; c: hexagon 14 m, 20 m/s; grid 0.4 m, 1.5 kg
bullets at 25 degrees, the study's areal density). One-step: as the case.
Two-step: the same bullets after a cap of 1 kg at 10 m/s has pulled the net
out L_s = 1 m (the paper gives neither; 1 m is the 56 m study's 3 m scaled
toward these nets' size, and a sweep parameter of docs/sweeps.md). Both
schemes run to 2.5 s, so the two-step net (ignition at 0.1 s) has the
one-step net's flight time and more. In orbit the canister shoots
along-track, as in the 56 m study. Solver: Verlet at safety 0.45, the 56 m
study's (docs/performance.md, "Which method for which case").

Members: pynet.ensemble's default perturbation (1 mm on every stowed node),
12 per set, seed 0. ``report`` draws the deployment radius against time
(mean and 5-95 % band) per net and scene, as Fig 11, and gives the
confidence (bootstrap of the member means, as docs/ensembles.md) that the
two-step scheme reaches the larger maximum deployment radius, area and
D_h; writes ``<out>/airdrop_schemes.json`` and
docs/figures/paper/fig11_airdrop_ensembles.png.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import xarray as xr

import pynet

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
NETS = ("airdrop_a", "airdrop_b", "airdrop_c")
SCHEMES = ("one_step", "two_step")
SCENES = ("ground", "orbit")
T_END, INTERVAL = 2.5, 0.02
CAP = dict(cap_speed=10.0, cap_mass=1.0, ignition_length=1.0)
SOLVER = pynet.Solver(method="verlet", safety=0.45)
COMPARED = ("max_deployment_radius", "mean_deployment_radius", "max_projected_area", "max_D_h")


def _cases_module():
    spec = importlib.util.spec_from_file_location("make_cases", ROOT / "cases" / "make_cases.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scheme_case(net: str, scheme: str, scene: str) -> pynet.Case:
    """The airdrop case ``net`` launched by ``scheme`` in ``scene``."""
    case = _cases_module().airdrop(net)
    one = case.launch
    canister = one.canister if scene == "ground" else pynet.Canister(axis=(0.0, 1.0, 0.0))
    if scheme == "one_step":
        launch = replace(one, canister=canister)
    else:
        launch = pynet.TwoStep(bullet_speed=one.speed, angle=one.angle, bullet_mass=one.bullet_mass,
                               canister=canister, **CAP)
    return case.replace(launch=launch, scene=scene, solver=SOLVER,
                        output=replace(case.output, t_end=T_END, interval=INTERVAL, file=f"{net}_{scheme}.nc"))


def folder_of(out: Path, net: str, scheme: str, scene: str) -> Path:
    return out / f"{net}_{scheme}_{scene}"


def run(args) -> None:
    out = Path(args.out)
    for net in args.nets:
        for scene in args.scenes:
            for scheme in SCHEMES:
                folder = folder_of(out, net, scheme, scene)
                started = time.perf_counter()
                result = pynet.ensemble(scheme_case(net, scheme, scene), args.members, folder=folder,
                                        n_workers=args.workers, progress=not args.quiet)
                completed = int((result.status == "completed").sum())
                print(f"{net} {scheme} {scene}: {completed}/{args.members} completed, member CPU "
                      f"{float(result.cpu_time_s.mean()):.2f} s, wall {time.perf_counter() - started:.0f} s",
                      flush=True)


def bootstrap(one: np.ndarray, two: np.ndarray, draws: int = 4000, seed: int = 0) -> float:
    """Share of bootstrap resamples (members of each scheme resampled) where two-step's mean is the larger."""
    rng = np.random.default_rng(seed)
    a = rng.choice(one, size=(draws, len(one)), replace=True).mean(axis=1)
    b = rng.choice(two, size=(draws, len(two)), replace=True).mean(axis=1)
    return float(np.mean(b > a))


def report(args) -> None:
    out = Path(args.out)
    results = {}
    for net in NETS:
        for scene in SCENES:
            for scheme in SCHEMES:
                path = folder_of(out, net, scheme, scene) / "sweep.nc"
                if path.exists():
                    with xr.open_dataset(path, decode_timedelta=False) as result:
                        result = result.load()
                    # the radius averaged over the window: Fig 11 compares curves, and both schemes
                    # reach the design radius (its maximum) within millimetres
                    result["mean_deployment_radius"] = result.deployment_radius.mean("time").assign_attrs(
                        units="m", long_name="deployment radius averaged over [0, t_end]")
                    results[(net, scheme, scene)] = result
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg(), "pynet": pynet.__version__,
              "t_end": T_END, "cap": CAP, "solver": "verlet, safety 0.45", "sets": {}, "findings": {}}
    for key, result in results.items():
        record["sets"]["/".join(key)] = {
            "members": int((result.status == "completed").sum()),
            "cpu_time_s_mean": float(result.cpu_time_s.mean()),
            "indexes": {name: [float(result[name].mean()), float(result[name].std(ddof=1))] for name in COMPARED}}
    print(f"{'net':<10s} {'scene':<7s} {'index':<22s} {'one-step':>18s} {'two-step':>18s} {'P(two > one)':>13s}")
    for net in NETS:
        for scene in SCENES:
            if (net, "one_step", scene) not in results or (net, "two_step", scene) not in results:
                continue
            one, two = results[(net, "one_step", scene)], results[(net, "two_step", scene)]
            for name in COMPARED:
                a, b = one[name].dropna("member").values, two[name].dropna("member").values
                confidence = bootstrap(a, b)
                verdict = "holds" if confidence >= 0.95 else "does not hold" if confidence <= 0.05 else "undecided"
                record["findings"][f"Fig 11, {net} ({scene}): two-step beats one-step on {name}"] = {
                    "numbers": f"one-step {a.mean():.4g} ± {a.std(ddof=1):.2g}, two-step {b.mean():.4g} ± "
                               f"{b.std(ddof=1):.2g} m{'²' if 'area' in name else ''}",
                    "one_step": [float(a.mean()), float(a.std(ddof=1))], "two_step": [float(b.mean()), float(b.std(ddof=1))],
                    "confidence": confidence, "verdict": verdict, "members": [len(a), len(b)],
                    "fidelity": "0.4 m grid (the airdrop nets), 12 members per scheme, bootstrap",
                    "cpu_time_s": float(one.cpu_time_s.sum() + two.cpu_time_s.sum())}
                print(f"{net:<10s} {scene:<7s} {name:<22s} {a.mean():9.3f} +- {a.std(ddof=1):5.3f} "
                      f"{b.mean():9.3f} +- {b.std(ddof=1):5.3f} {confidence:13.3f}")
    path = out / "airdrop_schemes.json"
    path.write_text(json.dumps(record, indent=1))
    figure(results, ROOT / "docs" / "figures" / "paper" / "fig11_airdrop_ensembles.png")
    print(f"wrote {path} and docs/figures/paper/fig11_airdrop_ensembles.png")


def figure(results, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(SCENES), len(NETS), figsize=(12, 6.5), sharex=True, squeeze=False)
    for row, scene in enumerate(SCENES):
        for col, net in enumerate(NETS):
            ax = axes[row][col]
            for scheme, colour in zip(SCHEMES, ("tab:red", "tab:blue")):
                result = results.get((net, scheme, scene))
                if result is None:
                    continue
                radius = result.deployment_radius.where(result.status == "completed")
                q = radius.quantile([0.05, 0.5, 0.95], dim="member")
                ax.fill_between(result.time, q.sel(quantile=0.05), q.sel(quantile=0.95), color=colour, alpha=0.25,
                                lw=0)
                ax.plot(result.time, radius.mean("member"), color=colour,
                        label=f"{scheme.replace('_', '-')} (mean, 5-95 %, n = {int(radius.notnull().any('time').sum())})")
            ax.set_title(f"{net.replace('_', ' ')}, {scene}", fontsize=9)
            ax.grid(alpha=0.3)
            if row == len(SCENES) - 1:
                ax.set_xlabel("time [s]")
            if col == 0:
                ax.set_ylabel("deployment radius [m]")
            ax.legend(fontsize=7)
    fig.suptitle("Fig 11 as ensembles: one-step against two-step ejection (cap 1 kg at 10 m/s, L_s = 1 m)",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    runner = commands.add_parser("run")
    runner.add_argument("--nets", nargs="+", default=list(NETS), choices=NETS)
    runner.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    runner.add_argument("--members", type=int, default=12)
    runner.add_argument("--workers", type=int, default=1)
    runner.add_argument("-q", "--quiet", action="store_true")
    reporter = commands.add_parser("report")
    for sub in (runner, reporter):
        sub.add_argument("--out", default=str(HERE / "results" / "airdrop_schemes"))
    args = parser.parse_args()
    run(args) if args.command == "run" else report(args)


if __name__ == "__main__":
    main()
