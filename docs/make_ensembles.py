"""The numbers and figures of docs/ensembles.md: ensembles of the traction-mode
and launch-scheme study, the error of solver settings against the spread,
and what converges under tolerance refinement.

    python3 -P docs/make_ensembles.py [--folder cases/results/ensembles] [--members 16] [--workers 2]

Every run is a two-step (or one-step) launch of an 8 m rhombic net, grid
0.5 m, the study's areal density and Table 2 bullets, in orbit, 2 s (the
example sweep's nets, cases/sweep_traction.py). Members differ by a normal
displacement of sd 1 mm of every stowed node coordinate (pynet.Perturbation).

1. convergence: member 0 of the square net at rtol = atol = 1e-3 ... 1e-7
   against 1e-8: node positions, bullet and cap tracks, every index,
   momentum and energy-budget closure, over time;
2. error against spread: 6 members of the square net at rtol 1e-3, 1e-4
   and 1e-5 (reference);
3. the study as ensembles: N = 3, 4, 6, 8 (two-step) and the square net
   launched in one step, ``--members`` each, at ``--study-rtol``; each finding of
   SPEC §5 with its bootstrap confidence; one band figure per index in
   docs/figures/ensemble_<index>.png.

Prints the tables (Markdown) and writes them with the raw numbers to
FOLDER/ensembles.json. The runs stay in FOLDER: a second call reuses them.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import matplotlib
import numpy as np
import xarray as xr

matplotlib.use("Agg")

import pynet
from pynet.ensemble import Perturbation, error_against_spread, member_case
from pynet.plot import CURVES

HERE = Path(__file__).resolve().parent
FIGURES = HERE / "figures"
DIAMETER, GRID = 8.0, 0.5
MASS = 2.0 * (DIAMETER / 56.0) ** 2
ALONG_TRACK = pynet.Canister(axis=(0.0, 1.0, 0.0))
PERTURB = Perturbation(position=1e-3)
T_END, INTERVAL = 2.0, 0.02
MODES = (3, 4, 6, 8)
SERIES = ("D_h", "D_v", "deployment_radius", "internal_diameter", "external_diameter", "projected_area",
          "force_max", "force_mean", "force_variance", "energy_attenuation")


#: the study's tolerance (--study-rtol); the error-against-spread part says which one suffices
STUDY_RTOL = [1e-4]


def study_case(corners: int, scheme: str = "two_step", rtol: float | None = None) -> pynet.Case:
    rtol = STUDY_RTOL[0] if rtol is None else rtol
    net = pynet.rhombic_net(corners=corners, diameter=DIAMETER, grid=GRID, mass=MASS)
    bullet = pynet.equal_energy_bullet_mass(corners)
    if scheme == "two_step":
        launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, cap_mass=1.0, bullet_mass=bullet, canister=ALONG_TRACK)
    else:
        launch = pynet.one_step(15.0, 25.0, bullet_mass=bullet, canister=ALONG_TRACK)
    return pynet.Case(net, launch, scene="orbit", solver=pynet.Solver(rtol=rtol, atol=rtol),
                      output=pynet.Output(t_end=T_END, interval=INTERVAL))


def member_run(rtol: float) -> pynet.Case:
    """Member 0 of the square net's ensemble at rtol = atol (convergence study)."""
    return member_case(study_case(4, rtol=rtol), PERTURB, 0, 0)


def error_case() -> pynet.Case:
    return study_case(4, rtol=1e-4)


def first_exceed(t, value, threshold):
    """First time ``value`` exceeds ``threshold`` (inf if never)."""
    above = np.flatnonzero(np.asarray(value) > threshold)
    return float(t[above[0]]) if len(above) else float("inf")


# ------------------------------------------------------------- 1. convergence
def convergence(folder, client):
    tolerances = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
    result = pynet.sweep(member_run, {"rtol": tolerances}, folder=folder / "convergence", scheduler=client,
                         trajectories=True, time_series=True)
    assert (result.status == "completed").all(), result.error.values
    ref = result.sel(rtol=1e-8)
    t = result.time.values
    with pynet.open_dataset(folder / "convergence" / str(ref.file.values)) as one:
        bullets = pynet.indexes.bullet_nodes(one)
        cap = int(one.attrs["centre_node"])
    rows = {}
    position = result.position.load()
    velocity = result.velocity.load()
    mass = result.node_mass.isel(rtol=-1).load()
    momentum = (mass * velocity).sum("node")
    budget_scale = None
    for tol in tolerances[:-1]:
        run = result.sel(rtol=tol)
        gap = np.linalg.norm((position.sel(rtol=tol) - position.sel(rtol=1e-8)).values, axis=-1)  # (time, node)
        row = {"steps": float(run.steps_accepted_total), "rhs": float(run.rhs_evaluations_total)}
        series = {"nodes (max over nodes) [m]": gap.max(axis=1), "bullets (max) [m]": gap[:, bullets].max(axis=1),
                  "cap [m]": gap[:, cap]}
        for name in SERIES:
            scale = float(np.abs(ref[name]).max())
            series[f"{name} (rel.)"] = np.abs((run[name] - ref[name]).values) / scale
        p = momentum.sel(rtol=tol).values
        p_ref = momentum.sel(rtol=1e-8).values
        series["momentum (rel.)"] = np.linalg.norm(p - p_ref, axis=-1) / np.linalg.norm(p_ref[0])
        with pynet.open_dataset(folder / "convergence" / str(run.file.values)) as ds:
            budget = pynet.energy_budget(ds)
            if budget_scale is None:
                budget_scale = float(np.abs(budget.mechanical).max())
            closure = np.abs(budget.closure.values) / budget_scale
        row["energy closure max (rel.)"] = float(closure.max())
        for name, value in series.items():
            row[f"{name} @0.2s"] = float(value[np.searchsorted(t, 0.2)])
            row[f"{name} @0.5s"] = float(value[np.searchsorted(t, 0.5)])
            row[f"{name} @1.0s"] = float(value[np.searchsorted(t, 1.0)])
            row[f"{name} @2.0s"] = float(value[-1])
            threshold = 0.01 if "rel." in name else 0.01 * DIAMETER / 8.0  # 1 % of the scale, 1 cm
            row[f"{name} good until [s]"] = first_exceed(t, value, threshold)
        rows[f"{tol:g}"] = row
    return rows


# ------------------------------------------------------ 2. error against spread
def error_spread(folder, client, members=6):
    solvers = {f"rtol {tol:g}": pynet.Solver(rtol=tol, atol=tol) for tol in (1e-3, 1e-4, 1e-5)}
    result = pynet.ensemble(error_case(), members, PERTURB, seed=0, solvers=solvers, folder=folder / "error",
                            scheduler=client)
    assert (result.status == "completed").all(), result.error.values
    out = {}
    for fraction in (0.1, 0.5):
        view = error_against_spread(result, reference="rtol 1e-05", fraction=fraction)
        out[f"fraction {fraction}"] = {
            "recommended": view.attrs["recommended"],
            "cost": {str(s): float(view.cost.sel(solver=s)) for s in view.solver.values},
            "ratio": {name: {str(s): float(view[f"{name}_ratio"].sel(solver=s)) for s in view.solver.values}
                      for name in SERIES},
            "worst": {str(s): float(view.worst_ratio.sel(solver=s)) for s in view.solver.values},
        }
        if fraction == 0.1:
            view.attrs["members"] = members
            plot_error_spread(view, FIGURES / "ensemble_error_against_spread.png")
    return out


def plot_error_spread(view, path):
    import matplotlib.pyplot as plt

    names = ("deployment_radius", "projected_area", "force_max", "energy_attenuation")
    fig, axes = plt.subplots(1, len(names), figsize=(4.3 * len(names), 3.4))
    for ax, name in zip(axes, names):
        ax.semilogy(view.time, view[f"{name}_spread"], "k", lw=2,
                    label=f"spread (sd, {view.attrs['members']} members)")
        for s in view.solver.values[:-1]:
            ax.semilogy(view.time, view[f"{name}_error"].sel(solver=s), lw=1, label=f"error, {s}")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"[{view[f'{name}_spread'].attrs.get('units', '')}]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"8 m square net, two-step, orbit: numerical error (RMS against {view.attrs['reference']}) "
                 "and the spread of the members", y=1.02)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


# ---------------------------------------------------------- 3. the study
def bootstrap(samples: dict, statistic, draws=2000, seed=0):
    """Share of bootstrap resamples (members of each mode resampled) where statistic(means) holds."""
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(draws):
        means = {k: float(np.mean(rng.choice(v, size=len(v), replace=True))) for k, v in samples.items()}
        hits += bool(statistic(means))
    return hits / draws


def study(folder, client, members):
    runs = {}
    for n in MODES:
        runs[f"N = {n}"] = pynet.ensemble(study_case(n), members, PERTURB, seed=n, folder=folder / f"traction_{n}",
                                          scheduler=client)
    runs["one-step"] = pynet.ensemble(study_case(4, "one_step"), members, PERTURB, seed=104,
                                      folder=folder / "one_step", scheduler=client)
    for label, result in runs.items():
        assert (result.status == "completed").all(), (label, result.error.values)
    modes = [f"N = {n}" for n in MODES]
    table = {label: {name: (float(r[f"{name}_mean"]), float(r[f"{name}_std"]))
                     for name in ("max_projected_area", "opening_time", "effective_time", "effective_distance",
                                  "max_deployment_radius", "force_overall_max", "force_overall_mean",
                                  "force_overall_variance", "final_energy_attenuation")}
             for label, r in runs.items()}
    findings = {}
    one, two = runs["one-step"].max_deployment_radius.values, runs["N = 4"].max_deployment_radius.values
    findings["two-step beats one-step on deployment radius"] = {
        "confidence": bootstrap({"one": one, "two": two}, lambda m: m["two"] > m["one"]),
        "members": f"two-step {two.mean():.3f} ± {two.std(ddof=1):.3f} m, one-step {one.mean():.3f} ± "
                   f"{one.std(ddof=1):.3f} m; P(two-step member > one-step member) "
                   f"{np.mean(two[:, None] > one[None, :]):.2f}"}
    reached = {}
    for n in MODES:
        r = runs[f"N = {n}"]
        ok = (r.max_internal_diameter >= 0.99 * DIAMETER * np.cos(np.pi / n)) & \
             (r.max_external_diameter >= 0.99 * DIAMETER)
        reached[n] = float(ok.mean())
    findings["all traction modes reach the design diameters"] = {
        "confidence": float(np.prod(list(reached.values()))) if all(v in (0.0, 1.0) for v in reached.values())
        else min(reached.values()),
        "members": ", ".join(f"N = {n}: {100 * v:.0f} % of members" for n, v in reached.items())}
    trends = {"longer time to maximum area": ("opening_time", +1), "longer effective time": ("effective_time", +1),
              "longer effective distance": ("effective_distance", +1),
              "lower maximum internal force": ("force_overall_max", -1),
              "lower mean internal force": ("force_overall_mean", -1),
              "lower variance of internal force": ("force_overall_variance", -1),
              "more energy attenuation": ("final_energy_attenuation", +1)}
    for finding, (name, sign) in trends.items():
        samples = {label: runs[label][name].values for label in modes}
        confidence = bootstrap(samples, lambda m: all(np.sign(np.diff([m[k] for k in modes])) == sign))
        means = [f"{np.mean(samples[k]):.4g} ± {np.std(samples[k], ddof=1):.2g}" for k in modes]
        findings[f"more traction points -> {finding}"] = {"confidence": confidence,
                                                          "members": " / ".join(means) + f" ({name}, N = 3/4/6/8)"}
    band_figures(runs)
    return table, findings


def band_figures(runs):
    import matplotlib.pyplot as plt

    colours = dict(zip(runs, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for name in SERIES:
        fig, ax = plt.subplots(figsize=(6.2, 3.8))
        for label, r in runs.items():
            q = r[f"{name}_quantile"]
            ax.fill_between(r.time, q.sel(quantile=0.05), q.sel(quantile=0.95), color=colours[label], alpha=0.25,
                            lw=0)
            ax.plot(r.time, q.sel(quantile=0.5), color=colours[label], lw=1.3, label=label)
        title = CURVES[name][1] if name in CURVES else name
        units = next(iter(runs.values()))[name].attrs.get("units", "")
        ax.set_title(f"{title}: median and 5-95 % band over {next(iter(runs.values())).sizes['member']} members",
                     fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"[{units}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(FIGURES / f"ensemble_{name}.png", dpi=100)
        plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--folder", default=str(HERE.parent / "cases" / "results" / "ensembles"))
    parser.add_argument("--members", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--parts", default="convergence,error,study")
    parser.add_argument("--study-rtol", type=float, default=1e-4, help="rtol = atol of the study's ensembles")
    args = parser.parse_args(argv)
    STUDY_RTOL[0] = args.study_rtol
    folder = Path(args.folder)
    folder.mkdir(parents=True, exist_ok=True)
    from distributed import Client, LocalCluster

    out = {}
    json_path = folder / "ensembles.json"
    if json_path.exists():
        out = json.loads(json_path.read_text())
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, env={"OMP_NUM_THREADS": "1"},
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        for part in args.parts.split(","):
            started = time.perf_counter()
            if part == "convergence":
                out["convergence"] = convergence(folder, client)
            elif part == "error":
                out["error_against_spread"] = error_spread(folder, client)
            elif part == "study":
                table, findings = study(folder, client, args.members)
                out["study"] = {"members": args.members, "rtol": args.study_rtol, "table": table,
                                "findings": findings}
            out.setdefault("wall_s", {})[part] = time.perf_counter() - started
            json_path.write_text(json.dumps(out, indent=1))
            print(f"{part}: {time.perf_counter() - started:.0f} s", flush=True)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    sys.exit(main())
