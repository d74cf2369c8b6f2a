#!/usr/bin/env python3
"""The parameters the paper does not give, swept on Dask at 56 m, and the best
two-step parameters found on the ensemble mean (issue 18, point 3).

    python3 -P studies/launch_parameters.py run [--corners 4 6] [--workers 2]   # ~35 CPU-min here
    python3 -P studies/launch_parameters.py report                              # maps, optimum, JSON

Nets: the study's 56 m square (N = 4, 1.5 kg bullets) and hexagon (N = 6,
1.0 kg), 2.0 kg, on their equivalent nets of h = 1.6 m (docs/fidelity.md:
the size and timing indexes pass there; forces and attenuation do not, and
are not used here), in orbit, to 14 s, Verlet at safety 0.45.

Design (every point with MEMBERS members of pynet.ensemble's perturbation,
seeds 0 and 1, so that each point's value is a mean over members):
- A, the cap and the ignition (two-step): cap mass {0.5, 1, 2} kg x cap speed
  v1 {5, 10, 15} m/s x ignition length L_s {1, 3, 6} m;
- B, the bullets (both schemes): angle alpha {20, 25, 30} deg x speed
  {12, 15, 18} m/s;
- C, the tether (both schemes): damping ratio {0.05, 0.2} (and 0.1 in B) and the
  stress-strain fit's stiffness {0.5, 2} x E (the paper's fit, S1, is not in our
  copy: a softer or stiffer fit is the question it answers), one at a time.

Optimiser: the objective (the members' mean largest projected area over the
design area, and its effective time) is noisy: a deployment is chaotic, so
one evaluation is one sample of a distribution. A derivative-free simplex
walks into noise; a response surface does not: a quadratic in (m_cap, v1,
L_s) fitted by least squares to all 54 runs of block A (10 coefficients, so
the fit averages the noise), maximised inside the box, then checked by a
12-member ensemble at the optimum against one at the base point. This is
the classical response-surface method (Box and Wilson) for noisy
experiments.

Writes studies/results/launch_parameters/launch_parameters.json and
docs/figures/paper/launch_parameters_map.png.
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import os
import time
from pathlib import Path

import numpy as np
import xarray as xr

import pynet
from pynet.ensemble import Perturbation, member_case

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
GRID, MEMBERS = 1.6, 2
BASE = dict(cap_mass=1.0, v1=10.0, L_s=3.0, alpha=25.0, v2=15.0, zeta=0.1, stiffness=1.0)
BLOCK_A = dict(cap_mass=(0.5, 1.0, 2.0), v1=(5.0, 10.0, 15.0), L_s=(1.0, 3.0, 6.0))
BLOCK_B = dict(alpha=(20.0, 25.0, 30.0), v2=(12.0, 15.0, 18.0))
BLOCK_C = [dict(zeta=0.05), dict(zeta=0.2), dict(stiffness=0.5), dict(stiffness=2.0)]
OBJECTIVES = ("area_fraction", "effective_time")


def _make_cases():
    spec = importlib.util.spec_from_file_location("make_cases", ROOT / "cases" / "make_cases.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def design_case(corners=4, scheme="two_step", cap_mass=1.0, v1=10.0, L_s=3.0, alpha=25.0, v2=15.0, zeta=0.1,
                stiffness=1.0) -> pynet.Case:
    """The study's 56 m net of ``corners`` on the equivalent net of GRID, with these launch and tether
    parameters."""
    cases = _make_cases()
    material = pynet.Material(damping_ratio=zeta, modulus=stiffness * pynet.KEVLAR_49.modulus)
    net = pynet.rhombic_net(corners=corners, **cases.STUDY, material=material)
    bullets = dict(bullet_mass=pynet.equal_energy_bullet_mass(corners), canister=cases.ALONG_TRACK)
    if scheme == "two_step":
        launch = pynet.two_step(v1, v2, alpha, L_s, cap_mass=cap_mass, **bullets)
    else:
        launch = pynet.one_step(v2, alpha, **bullets)
    # no crossing watch: the sweep's indexes do not use it, and it would double a coarse run's cost
    base = pynet.Case(net, launch, scene="orbit", solver=cases.STUDY_SOLVER,
                      output=pynet.Output(**cases.STUDY_OUTPUT, crossings=False))
    return pynet.equivalent_case(base, GRID)


def case(member=0, seed=0, block="", **parameters) -> pynet.Case:
    """Member ``member`` (seed ``seed``) of pynet.ensemble's default perturbation of
    design_case(**parameters); ``block`` only labels the run in the sweep."""
    return member_case(design_case(**parameters), Perturbation(), seed, member)


def design(corners: int) -> list[dict]:
    """Every run of the design for one net (module doc)."""
    points = []
    for values in itertools.product(*BLOCK_A.values()):
        points.append(dict(block="A", scheme="two_step", **dict(zip(BLOCK_A, values))))
    for values in itertools.product(*BLOCK_B.values()):
        for scheme in ("two_step", "one_step"):
            points.append(dict(block="B", scheme=scheme, **dict(zip(BLOCK_B, values))))
    for change in BLOCK_C:
        for scheme in ("two_step", "one_step"):
            points.append(dict(block="C", scheme=scheme, **change))
    runs = []
    for point in points:
        for member in range(MEMBERS):
            runs.append({**BASE, **{k: v for k, v in point.items() if k != "block"}, "corners": corners,
                         "member": member, "block": point["block"]})
    return runs


def run(args) -> None:
    out = Path(args.out)
    for corners in args.corners:
        runs = design(corners)
        started = time.perf_counter()
        result = pynet.sweep(case, changes=runs, folder=out / f"N{corners}",
                             n_workers=args.workers, progress=not args.quiet)
        completed = int((result.status == "completed").sum())
        print(f"N = {corners}: {completed}/{len(runs)} runs completed in {time.perf_counter() - started:.0f} s wall; "
              f"member CPU {float(result.cpu_time_s.mean()):.1f} s mean", flush=True)
    if args.optimum:
        optimum(args)


def _table(out: Path, corners: int) -> xr.Dataset:
    with xr.open_dataset(out / f"N{corners}" / "sweep.nc", decode_timedelta=False) as result:
        result = result.load()
    result = result.where(result.status == "completed", drop=True)
    result["area_fraction"] = result.max_projected_area / result.design_area
    return result


def _quadratic_features(x: np.ndarray) -> np.ndarray:
    """1, x_i, x_i x_j (i <= j) of the scaled parameters."""
    columns = [np.ones(len(x))] + [x[:, i] for i in range(x.shape[1])]
    columns += [x[:, i] * x[:, j] for i in range(x.shape[1]) for j in range(i, x.shape[1])]
    return np.stack(columns, axis=1)


def response_surface(table: xr.Dataset, objective: str) -> dict:
    """The quadratic fitted to block A's runs, its maximum inside the box, and its residual sd."""
    a = table.where(table.block == "A", drop=True) if "block" in table else table
    names = list(BLOCK_A)
    low = np.array([min(BLOCK_A[n]) for n in names])
    high = np.array([max(BLOCK_A[n]) for n in names])
    x = np.stack([a[n].values for n in names], axis=1)
    scaled = 2 * (x - low) / (high - low) - 1
    y = a[objective].values
    coefficients, *_ = np.linalg.lstsq(_quadratic_features(scaled), y, rcond=None)
    residual = y - _quadratic_features(scaled) @ coefficients
    # the box's maximum of a quadratic in 3 variables: a fine grid is exact enough and never leaves the box
    axes = [np.linspace(-1, 1, 41)] * len(names)
    grid = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    values = _quadratic_features(grid) @ coefficients
    best = grid[values.argmax()]
    return {"parameters": {n: float(low[i] + (best[i] + 1) * (high[i] - low[i]) / 2) for i, n in enumerate(names)},
            "predicted": float(values.max()), "residual_sd": float(residual.std(ddof=len(coefficients))),
            "runs": int(len(y))}


def optimum(args) -> None:
    """12-member ensembles at each net's response-surface optimum and at the base point."""
    out = Path(args.out)
    for corners in args.corners:
        surface = response_surface(_table(out, corners), "area_fraction")
        for label, point in (("optimum", surface["parameters"]), ("base", {n: BASE[n] for n in BLOCK_A})):
            result = pynet.ensemble(design_case(corners, "two_step", **{**BASE, **point}), 12,
                                    folder=out / f"N{corners}_{label}", n_workers=args.workers,
                                    progress=not args.quiet)
            print(f"N = {corners} {label} {point}: area fraction "
                  f"{float((result.max_projected_area / result.design_area).mean()):.4f}", flush=True)


def report(args) -> None:
    out = Path(args.out)
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg(), "pynet": pynet.__version__,
              "grid": GRID, "members_per_point": MEMBERS, "base": BASE, "nets": {}}
    tables = {}
    for corners in (4, 6):
        if not (out / f"N{corners}" / "sweep.nc").exists():
            continue
        table = tables[corners] = _table(out, corners)
        entry = {"cpu_time_s_total": float(table.cpu_time_s.sum()), "runs": int(table.sizes["run"])}
        entry["response_surface"] = {objective: response_surface(table, objective) for objective in OBJECTIVES}
        entry["schemes"] = _scheme_comparison(table)
        entry["two_step_beats_one_step"] = region_beating_one_step(table)
        for label in ("optimum", "base"):
            path = out / f"N{corners}_{label}" / "sweep.nc"
            if path.exists():
                with xr.open_dataset(path, decode_timedelta=False) as ens:
                    fraction = (ens.max_projected_area / ens.design_area).values
                    entry[f"ensemble_at_{label}"] = {"area_fraction": [float(fraction.mean()),
                                                                       float(fraction.std(ddof=1))],
                                                     "effective_time": [float(ens.effective_time.mean()),
                                                                        float(ens.effective_time.std(ddof=1))],
                                                     "members": int(len(fraction))}
        record["nets"][f"N = {corners}"] = entry
        print(json.dumps(entry, indent=1))
    (out / "launch_parameters.json").write_text(json.dumps(record, indent=1))
    if tables:
        figure(tables, ROOT / "docs" / "figures" / "paper" / "launch_parameters_map.png")
    print(f"wrote {out / 'launch_parameters.json'}")


def one_step_base(table: xr.Dataset, name: str) -> float:
    """The one-step scheme's mean of ``name`` at the base bullets (block B, alpha 25, 15 m/s)."""
    pick = ((table.block.values == "B") & (table.scheme.values == "one_step") & (table.alpha.values == BASE["alpha"])
            & (table.v2.values == BASE["v2"]))
    return float(table[name].values[pick].mean())


def region_beating_one_step(table: xr.Dataset) -> dict:
    """Block A's points (cap mass, v1, L_s) where the two-step members' mean beats the one-step
    scheme's at the same bullets, for area and radius; and the share of the box they make."""
    a = table.where(table.block == "A", drop=True)
    out = {}
    for name in ("area_fraction", "max_deployment_radius", "effective_time"):
        reference = one_step_base(table, name)
        points = []
        for values in itertools.product(*BLOCK_A.values()):
            pick = np.all([a[k].values == v for k, v in zip(BLOCK_A, values)], axis=0)
            mean = float(a[name].values[pick].mean())
            points.append({**dict(zip(BLOCK_A, values)), "two_step": mean, "beats": bool(mean > reference)})
        out[name] = {"one_step": reference, "share_of_points": float(np.mean([p["beats"] for p in points])),
                     "points": [p for p in points if p["beats"]]}
    return out


def _scheme_comparison(table: xr.Dataset) -> list[dict]:
    """Blocks B and C: at each point, two-step's mean minus one-step's, for radius, area and effective time."""
    rows = []
    keys = ("alpha", "v2", "zeta", "stiffness")
    for block in ("B", "C"):
        part = table.where(table.block == block, drop=True)
        points = {tuple(float(part[k].values[i]) for k in keys) for i in range(part.sizes["run"])}
        for point in sorted(points):
            select = np.all([part[k].values == v for k, v in zip(keys, point)], axis=0)
            row = {**dict(zip(keys, point)), "block": block}
            for name in ("max_deployment_radius", "area_fraction", "effective_time"):
                values = {s: part[name].values[select & (part.scheme.values == s)] for s in ("two_step", "one_step")}
                row[name] = {s: float(v.mean()) for s, v in values.items()}
                row[f"{name}_two_minus_one"] = float(values["two_step"].mean() - values["one_step"].mean())
            rows.append(row)
    return rows


def figure(tables: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(tables), 4, figsize=(15, 3.6 * len(tables)), squeeze=False)
    for row, (corners, table) in enumerate(tables.items()):
        a = table.where(table.block == "A", drop=True)
        for col, cap_mass in enumerate(BLOCK_A["cap_mass"]):
            ax = axes[row][col]
            at = a.where(a.cap_mass == cap_mass, drop=True)
            grid = np.full((3, 3), np.nan)
            for i, v1 in enumerate(BLOCK_A["v1"]):
                for j, ls in enumerate(BLOCK_A["L_s"]):
                    values = at.area_fraction.values[(at.v1.values == v1) & (at.L_s.values == ls)]
                    grid[i, j] = values.mean() if len(values) else np.nan
            image = ax.imshow(grid, origin="lower", vmin=0.6, vmax=1.0, cmap="viridis")
            one = one_step_base(table, "area_fraction")
            ax.set_xticks(range(3), [f"{v:g}" for v in BLOCK_A["L_s"]])
            ax.set_yticks(range(3), [f"{v:g}" for v in BLOCK_A["v1"]])
            ax.set_xlabel("ignition length L_s [m]")
            ax.set_ylabel("cap speed v1 [m/s]")
            for i in range(3):
                for j in range(3):
                    mark = "*" if grid[i, j] > one else ""
                    ax.text(j, i, f"{grid[i, j]:.2f}{mark}", ha="center", va="center", color="w", fontsize=8)
            ax.set_title(f"N = {corners}, cap {cap_mass:g} kg: area / design (* beats one-step {one:.2f})",
                         fontsize=8)
        fig.colorbar(image, ax=axes[row][2], shrink=0.8)
        ax = axes[row][3]
        b = table.where(table.block == "B", drop=True)
        grid = np.full((3, 3), np.nan)
        for i, alpha in enumerate(BLOCK_B["alpha"]):
            for j, v2 in enumerate(BLOCK_B["v2"]):
                pick = (b.alpha.values == alpha) & (b.v2.values == v2)
                two = b.max_deployment_radius.values[pick & (b.scheme.values == "two_step")]
                one = b.max_deployment_radius.values[pick & (b.scheme.values == "one_step")]
                grid[i, j] = two.mean() - one.mean() if len(two) and len(one) else np.nan
        limit = np.nanmax(np.abs(grid)) or 1.0
        ax.imshow(grid, origin="lower", cmap="RdBu", vmin=-limit, vmax=limit)
        ax.set_xticks(range(3), [f"{v:g}" for v in BLOCK_B["v2"]])
        ax.set_yticks(range(3), [f"{v:g}" for v in BLOCK_B["alpha"]])
        ax.set_xlabel("bullet speed [m/s]")
        ax.set_ylabel("angle alpha [deg]")
        ax.set_title(f"N = {corners}: max radius, two-step - one-step [m]", fontsize=9)
        for i in range(3):
            for j in range(3):
                ax.text(j, i, f"{grid[i, j]:+.2f}", ha="center", va="center", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    runner = commands.add_parser("run")
    runner.add_argument("--corners", nargs="+", type=int, default=[4, 6], choices=[4, 6])
    runner.add_argument("--workers", type=int, default=2)
    runner.add_argument("--optimum", action="store_true", help="then the 12-member ensembles at the optimum and base")
    runner.add_argument("-q", "--quiet", action="store_true")
    reporter = commands.add_parser("report")
    for sub in (runner, reporter):
        sub.add_argument("--out", default=str(HERE / "results" / "launch_parameters"))
    args = parser.parse_args()
    run(args) if args.command == "run" else report(args)


if __name__ == "__main__":
    main()
