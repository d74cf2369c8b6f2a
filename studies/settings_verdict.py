#!/usr/bin/env python3
"""The cheapest solver setting whose ensemble is the reference's, judged on
distributions (issue 16, point 7; pynet.distribution_verdict).

    python3 -P studies/settings_verdict.py            # 8 m and 56 m (h = 1.6 m) sets, ~15 CPU-min here
    python3 -P studies/settings_verdict.py --nets 8   # the 8 m net alone, ~3 CPU-min

Past saturation two settings on one member differ like two members, so a
member-by-member error (pynet.error_against_spread) cannot pass any
setting there. Here every setting is its own ensemble, with its own seed
(independent members, which the verdict's tests assume), of the same
deployment: the two-step square net in orbit. A setting passes when, for
every index, its mean lies within 2 standard errors of the reference's and
its spread inside the F-test bounds (alpha 0.05) at every time; the
cheapest passing one by member CPU is recommended.

- 8 m: docs/ensembles.md's net (grid 0.5 m, 121 nodes, 1.5 kg bullets),
  2 s; reference DOPRI5 at rtol 1e-5; candidates DOPRI5 1e-3 and 1e-4,
  Verlet at safety 0.9 and 0.45.
- 56 m: the study's square net on its equivalent net of h = 1.6 m
  (docs/fidelity.md), 14 s; reference Verlet at safety 0.225; candidates
  Verlet 0.9 and 0.45 (the cases' setting), DOPRI5 1e-4.

Writes studies/results/settings_verdict.json and prints one table per net.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import time
from pathlib import Path

import numpy as np

import pynet

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MEMBERS = 12


def _module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def net_8m() -> tuple[pynet.Case, str, dict]:
    case = _module(ROOT / "docs" / "make_ensembles.py", "make_ensembles").study_case(4)
    settings = {"dopri5 rtol 1e-5": pynet.Solver(rtol=1e-5, atol=1e-5),
                "dopri5 rtol 1e-4": pynet.Solver(rtol=1e-4, atol=1e-4),
                "dopri5 rtol 1e-3": pynet.Solver(rtol=1e-3, atol=1e-3),
                "verlet safety 0.9": pynet.Solver(method="verlet", safety=0.9),
                "verlet safety 0.45": pynet.Solver(method="verlet", safety=0.45)}
    return case, "dopri5 rtol 1e-5", settings


def net_56m() -> tuple[pynet.Case, str, dict]:
    case = pynet.equivalent_case(_module(ROOT / "cases" / "make_cases.py", "make_cases").traction(4), 1.6)
    settings = {"verlet safety 0.225": pynet.Solver(method="verlet", safety=0.225),
                "verlet safety 0.45": pynet.Solver(method="verlet", safety=0.45),
                "verlet safety 0.9": pynet.Solver(method="verlet", safety=0.9),
                "dopri5 rtol 1e-4": pynet.Solver(rtol=1e-4, atol=1e-4)}
    return case, "verlet safety 0.225", settings


NETS = {"8": net_8m, "56": net_56m}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--nets", nargs="+", default=list(NETS), choices=list(NETS))
    parser.add_argument("--members", type=int, default=MEMBERS)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default=str(HERE / "results" / "settings_verdict"))
    args = parser.parse_args()
    out = Path(args.out)
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg(), "pynet": pynet.__version__,
              "members": args.members, "nets": {}}
    for net in args.nets:
        case, reference, settings = NETS[net]()
        results = {}
        for k, (name, solver) in enumerate(settings.items()):
            folder = out / f"{net}m_{name.replace(' ', '_')}"
            # no crossing watch: the verdict's indexes do not use it
            member = case.replace(solver=solver, output=dataclasses.replace(case.output, crossings=False))
            results[name] = pynet.ensemble(member, args.members, seed=1000 * k + 1,
                                           folder=folder, n_workers=args.workers)
        choice = pynet.recommend(results[reference], {n: r for n, r in results.items() if n != reference})
        entry = {"reference": reference, "recommended": choice["overall"], "per_index": choice["per_index"],
                 "cpu_time_s": {n: float(r.cpu_time_s.mean()) for n, r in results.items()}, "settings": {}}
        print(f"\n## {net} m: reference {reference} (member CPU {entry['cpu_time_s'][reference]:.2f} s)")
        print(f"{'setting':<22s} {'CPU [s]':>8s} {'passes':>7s} {'indexes passing':>16s}  failing (mean gap / sd ratio)")
        for name, verdict in choice["verdicts"].items():
            failing = [k[:-len("_passes")] for k in verdict.data_vars if k.endswith("_passes") and not bool(verdict[k])]
            details = ", ".join(f"{f} ({float(verdict[f + '_mean_gap']):.1f} / "
                                f"{float(verdict[f + '_spread_ratio_min']):.2f}-{float(verdict[f + '_spread_ratio_max']):.2f})"
                                for f in failing)
            entry["settings"][name] = {"passes": bool(verdict.attrs["passes"]), "failing": failing,
                                       "indexes_passing": int(verdict.attrs["indexes_passing"]),
                                       "indexes_tested": int(verdict.attrs["indexes_tested"])}
            print(f"{name:<22s} {entry['cpu_time_s'][name]:8.2f} {str(bool(verdict.attrs['passes'])):>7s} "
                  f"{verdict.attrs['indexes_passing']:>7d} / {verdict.attrs['indexes_tested']:<6d}  {details or '-'}")
        print(f"recommended: {choice['overall'] or 'the reference (none passes)'}")
        record["nets"][net] = entry
    out.mkdir(parents=True, exist_ok=True)
    (out / "settings_verdict.json").write_text(json.dumps(record, indent=1))
    print(f"wrote {out / 'settings_verdict.json'}")


if __name__ == "__main__":
    main()
