#!/usr/bin/env python3
"""The paper's 56 m study as ensembles on equivalent coarse nets, checked
against each other and against the full 0.4 m grid (issues 16 and 18).

    python3 -P studies/equivalent_nets.py run --grid 1.6            # 12 members x 5 modes, ~20 CPU-min here
    python3 -P studies/equivalent_nets.py run --grid 0.8 --modes traction_4 scheme_one_step
    python3 -P studies/equivalent_nets.py report --full results56   # verdicts, tables, JSON
    python3 -P studies/equivalent_nets.py table                     # docs/fidelity.md's table, from the JSON

Modes: the cases of cases/make_cases.py (traction_3/4/6/8: two-step,
N = 3/4/6/8 with Table 2's bullets; scheme_one_step: the square net, one
step), each run on ``pynet.equivalent_case(case, grid)`` (docs/fidelity.md)
to the cases' t_end (14 s). An ensemble is ``pynet.ensemble`` with its
default perturbation (1 mm on every stowed node), ``--members`` members,
seed 0, on ``--workers`` one-thread Dask workers; its folder is
``<out>/<mode>_h<grid>/`` (member files and sweep.nc; an interrupted run
continues).

``report`` reads every ensemble under ``<out>``; per mode and grid it gives
each scalar index as mean +- sd and the member CPU time; per mode the
verdict of each coarser grid against the finest ensemble present
(pynet.distribution_verdict: means within 2 standard errors and spreads
inside the F bounds at every time); and, with ``--full DIR`` (the 0.4 m
runs of the cases, DIR/<mode>.nc), where the one full-grid run lies in each
ensemble's distribution (z = (full - mean) / sd). Internal forces are
compared per unit width (tension / grid: a coarse element carries the
width of h / h0 fine ones). Writes ``<out>/equivalent_nets.json`` and
prints the tables.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import xarray as xr

import pynet

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MODES = ("traction_4", "scheme_one_step", "traction_6", "traction_3", "traction_8")
#: indexes whose value depends on the element's width: compared per unit width
PER_WIDTH = ("force_max", "force_mean", "force_overall_max", "force_overall_mean")
PER_WIDTH_SQUARED = ("force_variance", "force_overall_variance")
#: the scalar indexes the tables show
SCALARS = ("opening_time", "max_projected_area", "effective_time", "effective_distance", "max_D_h",
           "max_internal_diameter", "max_external_diameter", "max_deployment_radius", "force_overall_max",
           "force_overall_mean", "final_energy_attenuation")


def _cases_module():
    spec = importlib.util.spec_from_file_location("make_cases", ROOT / "cases" / "make_cases.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def mode_case(mode: str, grid: float, t_end: float | None = None) -> pynet.Case:
    """The case of ``mode`` (cases/make_cases.py) on the equivalent net of ``grid`` (0.4: the case's own
    net), to ``t_end`` (default the case's)."""
    case = _cases_module().CASES[mode]()
    if t_end is not None:
        case = case.replace(output=replace(case.output, t_end=t_end))
    return pynet.equivalent_case(case, grid) if grid != 0.4 else case


def folder_of(out: Path, mode: str, grid: float) -> Path:
    return out / f"{mode}_h{grid:g}"


def run(args) -> None:
    out = Path(args.out)
    for mode in args.modes:
        case = mode_case(mode, args.grid, args.t_end)
        # no crossing watch: these indexes do not use it, and in a stowed deployment it costs several RHS a step
        case = case.replace(output=replace(case.output, crossings=False))
        folder = folder_of(out, mode, args.grid)
        started = time.process_time()
        load = os.getloadavg()
        print(f"{mode} on h = {args.grid:g} m ({case.mesh.n_node} nodes, damping ratio "
              f"{case.material.damping_ratio:.4g}): {args.members} members -> {folder}", flush=True)
        result = pynet.ensemble(case, args.members, folder=folder, n_workers=args.workers, progress=not args.quiet)
        completed = int((result.status == "completed").sum())
        print(f"  {completed}/{args.members} completed; member CPU {float(result.cpu_time_s.mean()):.1f} s mean; "
              f"client CPU {time.process_time() - started:.1f} s; load {load[0]:.2f}", flush=True)


def _per_width(result: xr.Dataset, grid: float) -> xr.Dataset:
    """Forces per unit width [N/m] (and variances per width squared), so that grids compare."""
    result = result.copy()
    for name in PER_WIDTH:
        if name in result:
            result[name] = (result[name] / grid).assign_attrs(units="N/m")
    for name in PER_WIDTH_SQUARED:
        if name in result:
            result[name] = (result[name] / grid**2).assign_attrs(units="N2/m2")
    return result


def _ensembles(out: Path) -> dict:
    """(mode, grid) -> ensemble result with forces per unit width, for every folder under ``out``."""
    found = {}
    for sweep in sorted(out.glob("*_h*/sweep.nc")):
        mode, grid = sweep.parent.name.rsplit("_h", 1)
        grid = float(grid)
        with xr.open_dataset(sweep, decode_timedelta=False) as result:
            result = result.load()
        actual = float(mode_case(mode, grid).mesh.attributes["grid"])
        found[(mode, grid)] = _per_width(result.where(result.status == "completed", drop=True), actual)
    return found


def _full_run(directory: Path, mode: str):
    """The 0.4 m run of ``mode`` (scalars and series, forces per width), or None."""
    path = directory / f"{mode}.nc"
    if not path.exists():
        return None
    with pynet.open_dataset(path) as ds:
        grid = float(ds.attrs.get("grid", 0.4))
        scalars = pynet.indexes.summary(ds)
        series = pynet.indexes.time_series(ds)
        cpu = float(ds.attrs.get("cpu_time_s", math.nan))
        status = str(ds.attrs.get("status"))
        t_end = float(ds.time[-1])
    merged = xr.merge([scalars, series], compat="override").expand_dims(member=[0])
    return _per_width(merged, grid), cpu, status, t_end


def report(args) -> None:
    out = Path(args.out)
    ensembles = _ensembles(out)
    full_dir = Path(args.full) if args.full else None
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "cpu": _cpu_name(), "load_average": os.getloadavg(),
              "pynet": pynet.__version__, "modes": {}}
    for mode in MODES:
        grids = sorted(g for m, g in ensembles if m == mode)
        if not grids:
            continue
        entry = {"ensembles": {}, "verdicts": {}, "full_grid": None}
        for grid in grids:
            result = ensembles[(mode, grid)]
            entry["ensembles"][f"{grid:g}"] = {
                "members": int(result.sizes["member"]), "cpu_time_s_mean": float(result.cpu_time_s.mean()),
                "indexes": {name: [float(result[name].mean()), float(result[name].std(ddof=1))]
                            for name in SCALARS if name in result}}
        finest = grids[0]
        for grid in grids[1:]:
            verdict = pynet.distribution_verdict(ensembles[(mode, finest)], ensembles[(mode, grid)])
            entry["verdicts"][f"{grid:g} against {finest:g}"] = {
                name[:-len("_passes")]: {"passes": bool(verdict[name]),
                                         "mean_gap": float(verdict[name.replace("_passes", "_mean_gap")]),
                                         "spread_ratio": [float(verdict[name.replace("_passes", "_spread_ratio_min")]),
                                                          float(verdict[name.replace("_passes", "_spread_ratio_max")])]}
                for name in verdict.data_vars if name.endswith("_passes")}
        full = _full_run(full_dir, mode) if full_dir else None
        if full is not None and full[2] == "completed":
            values, cpu, status, t_end = full
            z = {}
            for grid in grids:
                result = ensembles[(mode, grid)]
                z[f"{grid:g}"] = {name: float((values[name].item() - result[name].mean()) / result[name].std(ddof=1))
                                  for name in SCALARS if name in result and name in values}
            entry["full_grid"] = {"cpu_time_s": cpu, "status": status, "t_end": t_end,
                                  "indexes": {name: float(values[name].item()) for name in SCALARS if name in values},
                                  "z_in_ensemble": z}
        record["modes"][mode] = entry
        _print_mode(mode, entry)
    path = out / "equivalent_nets.json"
    path.write_text(json.dumps(record, indent=1))
    print(f"wrote {path}")
    if full_dir:
        figure(ensembles, full_dir, ROOT / "docs" / "figures" / "fidelity_56m.png")
        print("wrote docs/figures/fidelity_56m.png")


def _seconds(times) -> np.ndarray:
    """Times as seconds, whether a file decoded them as dates, timedeltas or not at all."""
    times = np.asarray(times)
    if times.dtype.kind == "M":  # CF time decoded as dates: seconds since the first record (the launch)
        times = times - times[0]
    return times / np.timedelta64(1, "s") if times.dtype.kind == "m" else times.astype(float)


def figure(ensembles: dict, full_dir: Path, path: Path) -> None:
    """Projected area / design area and deployment radius over time: the 0.4 m run of each mode
    against the bands (5-95 %) of its ensembles on the equivalent nets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = [m for m in MODES if _full_run(full_dir, m) is not None and _full_run(full_dir, m)[2] == "completed"
             and any(k[0] == m for k in ensembles)]
    fig, axes = plt.subplots(2, max(len(modes), 1), figsize=(3.6 * max(len(modes), 1), 6), squeeze=False,
                             sharex=True)
    colours = {0.4: "k", 0.8: "tab:orange", 1.6: "tab:blue"}
    for col, mode in enumerate(modes):
        with pynet.open_dataset(full_dir / f"{mode}.nc") as ds:
            design = float(pynet.indexes.summary(ds).design_area)
            full = {"projected_area": pynet.indexes.projected_area(ds) / design,
                    "deployment_radius": pynet.indexes.deployment_radius(ds)}
        for row, name in enumerate(("projected_area", "deployment_radius")):
            ax = axes[row][col]
            for (m, grid), result in sorted(ensembles.items()):
                if m != mode or name not in result:
                    continue
                value = result[name] / (result.design_area if name == "projected_area" else 1.0)
                q = value.quantile([0.05, 0.95], dim="member")
                ax.fill_between(_seconds(result.time.values), q.isel(quantile=0), q.isel(quantile=1), alpha=0.35, lw=0,
                                color=colours.get(grid, "tab:green"),
                                label=f"h = {grid:g} m, {result.sizes['member']} members")
            ax.plot(_seconds(full[name].time.values), full[name], color="k", lw=1.2, label="0.4 m, the case's run")
            ax.set_title(f"{mode}", fontsize=9)
            ax.set_ylabel("area / design area" if name == "projected_area" else "deployment radius [m]")
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("time [s]")
        axes[0][col].legend(fontsize=6)
    fig.suptitle("56 m nets: the 0.4 m grid against equivalent coarse nets (bands: 5-95 % of the members)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def _print_mode(mode, entry):
    print(f"\n## {mode}")
    grids = list(entry["ensembles"])
    print(f"{'index':<26s}" + "".join(f"{'h ' + g + ' (n ' + str(entry['ensembles'][g]['members']) + ')':>22s}"
                                     for g in grids) + ("   full 0.4 m" if entry["full_grid"] else ""))
    for name in SCALARS:
        cells = []
        for g in grids:
            value = entry["ensembles"][g]["indexes"].get(name)
            cells.append(f"{value[0]:10.4g} +- {value[1]:8.3g}" if value else " " * 22)
        line = f"{name:<26s}" + "".join(f"{c:>22s}" for c in cells)
        if entry["full_grid"] and name in entry["full_grid"]["indexes"]:
            line += f"   {entry['full_grid']['indexes'][name]:10.4g}"
        print(line)
    print(f"{'member CPU [s]':<26s}" + "".join(f"{entry['ensembles'][g]['cpu_time_s_mean']:>22.1f}" for g in grids)
          + (f"   {entry['full_grid']['cpu_time_s']:10.1f}" if entry["full_grid"] else ""))
    for name, verdict in entry["verdicts"].items():
        failing = [k for k, v in verdict.items() if not v["passes"]]
        print(f"verdict {name}: {len(verdict) - len(failing)}/{len(verdict)} indexes pass; failing: "
              f"{', '.join(failing) or 'none'}")


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


#: the table's rows: index -> (label, unit)
TABLE_ROWS = {"max_projected_area": ("largest projected area", "m²"), "max_D_h": ("largest D_h", "m"),
              "max_internal_diameter": ("largest internal diameter", "m"),
              "max_external_diameter": ("largest external diameter", "m"),
              "max_deployment_radius": ("largest deployment radius", "m"), "opening_time": ("opening time", "s"),
              "effective_time": ("effective time", "s"), "effective_distance": ("effective distance", "m"),
              "force_overall_max": ("largest force per unit width", "N/m"),
              "force_overall_mean": ("mean force per unit width", "N/m"),
              "final_energy_attenuation": ("energy attenuation at t_end", "-")}


def markdown_table(record: dict, grid: str = "1.6") -> str:
    """Per mode with a full-grid run: the 0.4 m run's value, the mean of the
    ensemble on ``grid`` and its gap to the 0.4 m value, for every index;
    then the CPU of a run on each."""
    modes = [m for m, e in record["modes"].items() if e.get("full_grid") and grid in e["ensembles"]]
    lines = ["| index | " + " | ".join(f"{m}: 0.4 m / h = {grid} m mean (gap)" for m in modes) + " |",
             "|---|" + "---|" * len(modes)]
    for name, (label, unit) in TABLE_ROWS.items():
        cells = []
        for mode in modes:
            full = record["modes"][mode]["full_grid"]["indexes"].get(name)
            mean, _ = record["modes"][mode]["ensembles"][grid]["indexes"].get(name, (None, None))
            if full is None or mean is None:
                cells.append("-")
                continue
            gap = f"{100 * (mean - full) / abs(full):+.0f} %" if full else "-"
            cells.append(f"{full:.4g} / {mean:.4g} ({gap})")
        lines.append(f"| {label} [{unit}] | " + " | ".join(cells) + " |")
    cells = [f"{record['modes'][m]['full_grid']['cpu_time_s']:.0f} / "
             f"{record['modes'][m]['ensembles'][grid]['cpu_time_s_mean']:.1f}" for m in modes]
    lines.append("| CPU of one run [s] | " + " | ".join(cells) + " |")
    members = {record["modes"][m]["ensembles"][grid]["members"] for m in modes}
    lines.append("")
    lines.append(f"Each h = {grid} m value is the mean of {'/'.join(str(k) for k in sorted(members))} members; "
                 f"gap = (mean - 0.4 m) / 0.4 m. From {record['date']}, {record['cpu']}, load "
                 f"{record['load_average'][0]:.1f}.")
    return "\n".join(lines)


def table(args) -> None:
    record = json.loads((Path(args.out) / "equivalent_nets.json").read_text())
    print(markdown_table(record, args.grid))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    runner = commands.add_parser("run")
    runner.add_argument("--grid", type=float, required=True)
    runner.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    runner.add_argument("--members", type=int, default=12)
    runner.add_argument("--t-end", type=float, help="end time [s] (default the cases' 14 s)")
    runner.add_argument("--workers", type=int, default=1)
    runner.add_argument("-q", "--quiet", action="store_true")
    reporter = commands.add_parser("report")
    reporter.add_argument("--full", help="folder of the 0.4 m runs (<mode>.nc)")
    tabler = commands.add_parser("table", help="docs/fidelity.md's table from the report's JSON")
    tabler.add_argument("--grid", default="1.6", help="the coarse grid of the table (default 1.6)")
    for sub in (runner, reporter, tabler):
        sub.add_argument("--out", default=str(HERE / "results" / "equivalent_nets"))
    args = parser.parse_args()
    {"run": run, "report": report, "table": table}[args.command](args)


if __name__ == "__main__":
    main()
