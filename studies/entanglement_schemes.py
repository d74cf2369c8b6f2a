#!/usr/bin/env python3
"""Entanglement at 56 m: one-step against two-step and N = 4 against N = 6,
as ensembles with the crossing watch, on two grids (issue 18, point 4).

    python3 -P studies/entanglement_schemes.py run [--grids 1.6 0.8] [--members 12]
    python3 -P studies/entanglement_schemes.py report

Sets: the study's square net launched in one step (scheme_one_step) and in
two steps (traction_4), and the hexagon in two steps (traction_6), on the
equivalent nets of ``--grids`` (docs/fidelity.md), in orbit, to 8 s (past
every mode's opening), contact off with the crossing watch on (`&output
crossings`, docs/contact.md): the count of element pairs that passed
through each other between steps. A crossing count is not an equivalent
index (a coarse net has fewer, thicker tethers), so the verdict is judged
per grid and trusted where the grids agree: the count's ratio between two
schemes on one grid, not the count itself.

Findings: the two-step scheme has fewer crossings than the one-step scheme
(the paper: "the net tethers are effectively segregated ... penetration and
entanglement problems would less probably occur"); the hexagon fewer than
the square. Confidence: bootstrap of the member means (4000 resamples).
Writes studies/results/entanglement_schemes/entanglement_schemes.json.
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
SETS = {"one-step N = 4": "scheme_one_step", "two-step N = 4": "traction_4", "two-step N = 6": "traction_6"}
T_END = 8.0
#: (fewer, more, finding, per element): nets of different sizes compare per element (the hexagon has
#: more elements than the square on the same grid), one net's two launches compare as counts
COMPARISONS = (("two-step N = 4", "one-step N = 4", "the two-step scheme has fewer crossings than the one-step", False),
               ("two-step N = 6", "two-step N = 4", "the hexagon (N = 6) has fewer crossings per element than the square",
                True))
INDEXES = ("crossings_occurred_total", "first_crossing_occurred_time")


def _equivalent_nets():
    spec = importlib.util.spec_from_file_location("equivalent_nets", HERE / "equivalent_nets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def set_case(mode: str, grid: float) -> pynet.Case:
    case = _equivalent_nets().mode_case(mode, grid, T_END)
    return case.replace(output=replace(case.output, crossings=True))


def run(args) -> None:
    out = Path(args.out)
    for grid in args.grids:
        for label, mode in SETS.items():
            started = time.perf_counter()
            result = pynet.ensemble(set_case(mode, grid), args.members, folder=out / f"{mode}_h{grid:g}",
                                    n_workers=args.workers, progress=not args.quiet)
            print(f"{label} h = {grid:g} m: {int((result.status == 'completed').sum())}/{args.members} completed, "
                  f"crossings {float(result.crossings_occurred_total.mean()):.0f} "
                  f"+- {float(result.crossings_occurred_total.std(ddof=1)):.0f}, member CPU "
                  f"{float(result.cpu_time_s.mean()):.1f} s, wall {time.perf_counter() - started:.0f} s", flush=True)


def bootstrap_less(a: np.ndarray, b: np.ndarray, draws: int = 4000) -> float:
    """Share of bootstrap resamples in which a's mean is below b's."""
    rng = np.random.default_rng(0)
    ma = rng.choice(a, size=(draws, len(a)), replace=True).mean(axis=1)
    mb = rng.choice(b, size=(draws, len(b)), replace=True).mean(axis=1)
    return float(np.mean(ma < mb))


def report(args) -> None:
    out = Path(args.out)
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg(), "pynet": pynet.__version__,
              "t_end": T_END, "sets": {}, "findings": {}}
    values, elements = {}, {}
    for path in sorted(out.glob("*_h*/sweep.nc")):
        mode, grid = path.parent.name.rsplit("_h", 1)
        label = {v: k for k, v in SETS.items()}[mode]
        with xr.open_dataset(path, decode_timedelta=False) as result:
            result = result.load()
        result = result.where(result.status == "completed", drop=True)
        values[(label, grid)] = result.crossings_occurred_total.values
        elements[(label, grid)] = set_case(mode, float(grid)).mesh.n_element
        record["sets"][f"{label}, h = {grid} m"] = {
            "members": int(result.sizes["member"]), "cpu_time_s_mean": float(result.cpu_time_s.mean()),
            "elements": elements[(label, grid)],
            **{name: [float(result[name].mean()), float(result[name].std(ddof=1))] for name in INDEXES if name in result}}
    grids = sorted({g for _, g in values}, key=float)
    for fewer, more, text, per_element in COMPARISONS:
        per_grid = {}
        for grid in grids:
            if (fewer, grid) in values and (more, grid) in values:
                a, b = values[(fewer, grid)], values[(more, grid)]
                if per_element:
                    a, b = a / elements[(fewer, grid)], b / elements[(more, grid)]
                per_grid[grid] = {"confidence": bootstrap_less(a, b), fewer: [float(a.mean()), float(a.std(ddof=1))],
                                  more: [float(b.mean()), float(b.std(ddof=1))], "ratio": float(a.mean() / b.mean())}
        if not per_grid:
            continue
        confidences = [v["confidence"] for v in per_grid.values()]
        agree = all(c >= 0.95 for c in confidences) or all(c <= 0.05 for c in confidences)
        confidence = min(confidences) if np.mean(confidences) >= 0.5 else max(confidences)
        verdict = ("holds" if confidence >= 0.95 else "does not hold" if confidence <= 0.05 else "undecided")
        record["findings"][f"entanglement: {text} (crossing watch, 56 m, 0-{T_END:g} s)"] = {
            "numbers": "; ".join(f"h = {g} m: {v[fewer][0]:.4g} ± {v[fewer][1]:.2g} against {v[more][0]:.4g} ± "
                                 f"{v[more][1]:.2g} (ratio {v['ratio']:.2f})" for g, v in per_grid.items()),
            "confidence": confidence, "verdict": verdict if agree or len(per_grid) == 1 else "undecided (grids disagree)",
            "fidelity": "equivalent nets h = " + ", ".join(per_grid) + " m, 12 members each; judged per grid",
            "cpu_time_s": float(sum(record["sets"][k]["cpu_time_s_mean"] * record["sets"][k]["members"]
                                    for k in record["sets"])), "per_grid": per_grid}
        print(f"{text}: " + record["findings"][f"entanglement: {text} (crossing watch, 56 m, 0-{T_END:g} s)"]["numbers"]
              + f" -> {verdict} ({confidence:.3f})")
    out.mkdir(parents=True, exist_ok=True)
    (out / "entanglement_schemes.json").write_text(json.dumps(record, indent=1))
    print(f"wrote {out / 'entanglement_schemes.json'}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    runner = commands.add_parser("run")
    runner.add_argument("--grids", nargs="+", type=float, default=[1.6])
    runner.add_argument("--members", type=int, default=12)
    runner.add_argument("--workers", type=int, default=1)
    runner.add_argument("-q", "--quiet", action="store_true")
    reporter = commands.add_parser("report")
    for sub in (runner, reporter):
        sub.add_argument("--out", default=str(HERE / "results" / "entanglement_schemes"))
    args = parser.parse_args()
    run(args) if args.command == "run" else report(args)


if __name__ == "__main__":
    main()
