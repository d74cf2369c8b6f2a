#!/usr/bin/env python3
"""Multirate air: what holding the air forces for k Verlet steps costs in
error, against the deployment's own spread, and what it saves.

    python3 -P studies/multirate_air.py            # demo case, 12 members x k = 1, 2, 4, 8, 16, 32 (~4 min)
    python3 -P studies/multirate_air.py --quick    # 4 members x k = 1, 8 (~40 s)

The case is the README's demo (a 14 m hexagonal net, 331 nodes, two-step
airdrop: ground, gravity and air, 1.5 s), Verlet at its stable step. Air
changes on a slower clock than the tethers: the step (about 4e-5 s here) is
set by the tethers' axial waves, the air forces by the net's motion through
the air (milliseconds). With solver air_interval = k the cross-flow and
bluff-drag forces are evaluated every k steps and held in between.

Error against spread (SPEC §7; pynet.error_against_spread): every member
(a 1 mm perturbation of the stowed nodes) runs with each k; for each index
the error is the RMS over members of (index at k - index at k = 1), the
spread the standard deviation over members at k = 1, and the ratio the
largest over time of error / spread (with a floor of 1 % of the spread's
scale where the members still agree). A k whose every ratio stays under 0.1
changes the answer by less than a tenth of what the chaos already makes
uncertain. Past the time the members part, though, any change at all
(rounding) decorrelates a member from itself, and the ratio tends to
sqrt(2) whatever the change: the control setting (Verlet's own step 5 %
shorter, the model unchanged) shows that floor. There the question is
whether the ensemble's statistics move: the shift of the ensemble mean in
units of the spread, largest over time, against what two independent
samples of n members give by chance (sqrt(2/n) rms). Cost: the process CPU
time of the runs (cpu_time_s), mean over members.

Writes studies/results/multirate_air_<mode>.json and .csv; prints the table.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

import numpy as np

import pynet

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# bench_core's result writer, loaded by its path (bench/ is not a package)
_spec = importlib.util.spec_from_file_location("bench_core", ROOT / "bench" / "bench_core.py")
bench_core = importlib.util.module_from_spec(_spec)
sys.modules["bench_core"] = bench_core
_spec.loader.exec_module(bench_core)
MODES = {"full": dict(members=12, intervals=(1, 2, 4, 8, 16, 32)),
         "quick": dict(members=4, intervals=(1, 8)),
         "scaling": dict(members=6, intervals=(1, 2, 4, 8))}
#: the control: Verlet's own step 5 % shorter, air every step (a change of
#: the integrator with no change of the model)
CONTROL = pynet.Solver(method="verlet", safety=0.855)
FRACTION = 0.1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="4 members, k = 1 and 8")
    parser.add_argument("--mode", choices=sorted(MODES), help="full, quick or scaling (6 members, k = 1-8)")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder")
    args = parser.parse_args(argv)
    mode_name = args.mode or ("quick" if args.quick else "full")
    mode = MODES[mode_name]
    case = pynet.Case.from_namelist(ROOT / "cases" / "demo.nml")
    solvers = {f"k{k}": pynet.Solver(method="verlet", air_interval=k) for k in mode["intervals"]}
    solvers["control"] = CONTROL
    with tempfile.TemporaryDirectory(prefix="pynet-multirate-") as folder:
        result = pynet.ensemble(case, mode["members"], folder=folder, solvers=solvers, progress=False)
        checked = pynet.error_against_spread(result, reference="k1", fraction=FRACTION)
        cpu = {name: float(np.mean([xr_cpu(Path(folder), result, name, m) for m in range(mode["members"])]))
               for name in solvers}
    ratios = sorted(v for v in checked.data_vars if v.endswith("_ratio") and v[:-len("_ratio")] in result)
    indexes = [r[:-len("_ratio")] for r in ratios]
    n = mode["members"]
    rows = []
    for name in solvers:
        shifts = {x: mean_shift(result, x, name) for x in indexes}
        row = {"setting": name, "air_interval": 1 if name == "control" else int(name[1:]), "cpu_s_mean": cpu[name],
               "cpu_over_k1": cpu[name] / cpu["k1"], "passes": bool(checked.passes.sel(solver=name)),
               "worst_ratio": float(max(checked[r].sel(solver=name) for r in ratios))}
        row["worst_index"] = max(ratios, key=lambda r: float(checked[r].sel(solver=name)))[:-len("_ratio")]
        row["worst_mean_shift"] = max(shifts.values())
        row["worst_shift_index"] = max(shifts, key=shifts.get)
        for r in ratios:
            row[r] = float(checked[r].sel(solver=name))
        for x, value in shifts.items():
            row[f"{x}_mean_shift"] = value
        rows.append(row)

    print(f"multirate air ({mode_name}): demo case, {n} members, Verlet; ratio = error / spread of the "
          f"same member (pass <= {FRACTION}); shift = |ensemble mean - mean at k = 1| / sd at k = 1, largest over "
          f"time (two independent samples of {n} differ by {np.sqrt(2 / n):.2f} sd by chance, rms)")
    head = (f"{'setting':>8} {'CPU s':>7} {'x k=1':>6} {'worst ratio':>11} {'(index)':<18} {'passes':>6} "
            f"{'worst shift':>11} {'(index)':<18}")
    print(head)
    print("-" * len(head))
    for row in rows:
        print(f"{row['setting']:>8} {row['cpu_s_mean']:7.3f} {row['cpu_over_k1']:6.3f} {row['worst_ratio']:11.3g} "
              f"{row['worst_index']:<18} {str(row['passes']):>6} {row['worst_mean_shift']:11.3g} "
              f"{row['worst_shift_index']:<18}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"multirate_air_{mode_name}"
    bench_core.write_results(stem, {"mode": mode_name, "members": mode["members"], "fraction": FRACTION,
                                    "rows": rows}, rows)
    return 0


def mean_shift(result, index: str, solver: str) -> float:
    """The largest over time of |mean over members at solver - at k1| / the
    sd over members at k1, where that sd is at least 1 % of its largest
    (before the members part, both agree to rounding)."""
    reference = result[index].sel(solver="k1")
    spread = reference.std("member")
    scale = max(float(spread.max()), np.finfo(float).tiny)
    shift = abs(result[index].sel(solver=solver).mean("member") - reference.mean("member"))
    return float((shift / np.maximum(spread, 0.01 * scale)).max())


def xr_cpu(folder: Path, result, solver: str, member: int) -> float:
    """The member's run's cpu_time_s, from its file in the ensemble's folder."""
    path = Path(str(result.file.sel(solver=solver, member=member).values))
    with pynet.open_dataset(path if path.is_absolute() else folder / path) as ds:
        return float(ds.attrs["cpu_time_s"])


if __name__ == "__main__":
    sys.exit(main())
