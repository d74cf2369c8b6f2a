#!/usr/bin/env python3
"""Two git revisions of pynet against each other: one wheel per revision, the
same workloads timed interleaved by process CPU time (a refactoring's "no
slower" check).

Run from the repository root, with the interpreter of an environment that has
pynet's dependencies (a venv made by ``.ci/install`` will do)::

    .venv/bin/python -P bench/ab_builds.py main HEAD            # bench_core's 9,801-node net, 7 rounds
    .venv/bin/python -P bench/ab_builds.py main HEAD --quick    # 625-node net
    .venv/bin/python -P bench/ab_builds.py main HEAD --reuse-wheels --rounds 11

1. Exports each revision with ``git archive`` into a folder of its own and
   builds it with ``pip wheel`` (build isolation, as a user's pip does; the
   default ``-Dcpu``), then installs each wheel into its own folder with
   ``pip install --no-deps --target``. A revision is built from what git
   holds, never from the work tree: commit first.
2. Times, in a fresh subprocess per (round, revision), the workloads of
   ``bench/cpu_targets.py`` (its worker: ``Session.rhs`` in the vacuum and
   ground scenes, the Verlet deployment and the same with DOPRI5, one core
   thread) and ``Session.rhs`` in the orbit scene, each by the subprocess's
   own process CPU time around that call.
3. Rounds alternate which revision goes first. Per workload the table gives
   each revision's minimum over rounds (other jobs only add time), the
   ratio B/A of the minima, and the median and range of the per-round
   ratios B/A (interleaved pairs: the noise of a shared machine shows in
   their range). The results of the two builds are compared too:
   ``max|B - A| / max|A|``, 0 when they agree to the bit.

Writes ``<out>/ab_builds_<mode>_<UTC>.json`` (machine, revisions, every raw
timing, the table); wheels stay in ``<out>/wheels/<commit>/``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
import cpu_targets as targets  # noqa: E402  (the worker, its workloads, machine facts)


#: workloads: cpu_targets.py's, and the RHS in the orbit scene (the tidal field per node)
WORKLOADS = targets.WORKLOADS + ("rhs_orbit",)


def worker(site: Path, mode_name: str, save: Path | None) -> dict:
    """cpu_targets.py's workloads, then the orbit scene's RHS; one JSON dict."""
    import numpy as np

    sys.path.insert(0, str(HERE))
    import bench_core as core  # noqa: E402
    import pynet

    out = targets.worker(site, mode_name, save)
    rng = np.random.default_rng(targets.SEED)
    mesh = core.make_net(pynet, core.MODES[mode_name])
    y = core.stretched_state(mesh, rng)
    case = pynet.Case(mesh=mesh, scene=pynet.Scene(kind="orbit"), output=pynet.Output(t_end=0.01, interval=0.01))
    with tempfile.TemporaryDirectory(prefix="pynet-ab-") as tmp, case.session(Path(tmp) / "rhs_orbit") as session:
        result = session.rhs(targets.RHS_TIME, y, repeat=3)
        count = targets.WORKLOAD[mode_name]["rhs_repeat"]
        cpu0 = time.process_time()
        session.rhs(targets.RHS_TIME, y, repeat=count)
        cpu = time.process_time() - cpu0
    out["rhs_orbit"] = {"cpu_s": cpu, "evaluations": count, "ns_per_element": cpu / count / mesh.n_element * 1e9}
    if save is not None:
        with np.load(save) as saved:
            arrays = {key: saved[key] for key in saved.files}
        np.savez(save, rhs_orbit=result, **arrays)
    return out


def run_worker(site: Path, mode: str, save: Path | None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(site), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    command = [sys.executable, "-P", str(Path(__file__).resolve()), "--worker", str(site), "--mode", mode]
    if save is not None:
        command += ["--save", str(save)]
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise SystemExit(f"ab_builds: worker for {site.name} failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def resolve(revision: str) -> str:
    result = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--verify", revision + "^{commit}"],
                            capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"ab_builds: {revision!r} is not a commit: {result.stderr.strip()}")
    return result.stdout.strip()


def build(commit: str, wheels: Path, jobs: int, reuse: bool) -> dict:
    """git archive + pip wheel of one commit; the wheel, wall and CPU s of the build."""
    folder = wheels / commit[:12]
    existing = sorted(folder.glob("pynet-*.whl"))
    if reuse and existing:
        return {"wheel": str(existing[-1]), "reused": True}
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    with tempfile.TemporaryDirectory(prefix="pynet-ab-src-") as source:
        archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", commit],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", source], input=archive, check=True)
        command = [sys.executable, "-m", "pip", "wheel", source, "--no-deps", "-q", "-w", str(folder),
                   f"-Ccompile-args=-j{jobs}"]
        cpu0, wall0 = targets.children_cpu(), time.perf_counter()
        result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"ab_builds: building {commit[:12]} failed:\n{result.stderr[-3000:]}")
    return {"wheel": str(sorted(folder.glob("pynet-*.whl"))[-1]), "reused": False,
            "build_wall_s": time.perf_counter() - wall0, "build_cpu_s": targets.children_cpu() - cpu0}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="two git revisions of pynet timed interleaved by CPU time")
    parser.add_argument("base", nargs="?", help="revision A (the reference), e.g. main")
    parser.add_argument("head", nargs="?", default="HEAD", help="revision B (default HEAD)")
    parser.add_argument("--rounds", type=int, default=7, help="rounds of both revisions (default 7)")
    parser.add_argument("--quick", action="store_true", help="bench_core's 625-node net")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder (default bench/results/)")
    parser.add_argument("--jobs", type=int, default=2, help="compile jobs of each build (default 2)")
    parser.add_argument("--reuse-wheels", action="store_true", help="use wheels already in <out>/wheels/<commit>/")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--mode", default="full", help=argparse.SUPPRESS)
    parser.add_argument("--save", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(Path(args.worker), args.mode, Path(args.save) if args.save else None)))
        return 0
    if args.base is None:
        parser.error("the base revision is required")

    mode = "quick" if args.quick else "full"
    names = {"A": args.base, "B": args.head}
    commits = {key: resolve(rev) for key, rev in names.items()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    info = {**targets.cpu_facts(), "nproc": os.cpu_count(), "platform": platform.platform(),
            "python": sys.version.split()[0],
            "gfortran": subprocess.run(["gfortran", "--version"], capture_output=True,
                                       text=True).stdout.splitlines()[0],
            "revisions": {key: {"name": names[key], "commit": commits[key]} for key in names},
            "loadavg_start": list(os.getloadavg())}
    print(f"ab_builds {mode}: {info['cpu_model']}; A = {names['A']} ({commits['A'][:12]}), "
          f"B = {names['B']} ({commits['B'][:12]})", flush=True)

    builds, raw, saved, loads = {}, {"A": [], "B": []}, {}, []
    with tempfile.TemporaryDirectory(prefix="pynet-ab-") as tmp:
        tmp = Path(tmp)
        for key in ("A", "B"):
            builds[key] = build(commits[key], out / "wheels", args.jobs, args.reuse_wheels)
            targets.install(builds[key]["wheel"], tmp / f"site-{key}")
            took = ("reused" if builds[key]["reused"] else
                    f"{builds[key]['build_wall_s']:.0f} s wall, {builds[key]['build_cpu_s']:.0f} s CPU")
            print(f"  built {key}: {Path(builds[key]['wheel']).name} ({took})", flush=True)
        for r in range(args.rounds):
            order = ("A", "B") if r % 2 == 0 else ("B", "A")
            for key in order:
                save = tmp / f"result-{key}.npz" if r == 0 else None
                raw[key].append(run_worker(tmp / f"site-{key}", mode, save))
                if save is not None:
                    saved[key] = save
            loads.append(list(os.getloadavg()))
            print(f"  round {r + 1}/{args.rounds} ({', '.join(order)}), load {loads[-1][0]:.2f}", flush=True)
        agreement = targets.differences(saved, "A")["B"]
    info["loadavg_end"] = list(os.getloadavg())
    info["loadavg_rounds"] = loads

    table = {}
    for name in WORKLOADS:
        a = [run[name]["cpu_s"] for run in raw["A"]]
        b = [run[name]["cpu_s"] for run in raw["B"]]
        ratios = [y / x for x, y in zip(a, b)]
        table[name] = {"A_min_s": min(a), "B_min_s": min(b), "ratio_of_minima": min(b) / min(a),
                       "paired_ratio_median": targets.median(ratios),
                       "paired_ratio_min": min(ratios), "paired_ratio_max": max(ratios),
                       "max_relative_difference": agreement.get(name)}
    print(f"\n{'workload':<18} {'A min [s]':>10} {'B min [s]':>10} {'B/A minima':>11} "
          f"{'B/A paired: median [range]':>28} {'max|B-A|/max|A|':>16}")
    for name, row in table.items():
        print(f"{name:<18} {row['A_min_s']:>10.4f} {row['B_min_s']:>10.4f} {row['ratio_of_minima']:>11.3f} "
              f"{row['paired_ratio_median']:>12.3f} [{row['paired_ratio_min']:.3f}, {row['paired_ratio_max']:.3f}]"
              f"{row['max_relative_difference']:>16.1e}")
    print(f"load average {info['loadavg_start'][0]:.2f} at the start, {info['loadavg_end'][0]:.2f} at the end; "
          f"{info['nproc']} CPUs, {info['cpu_model']}")
    path = out / f"ab_builds_{mode}_{stamp}.json"
    path.write_text(json.dumps({"info": info, "builds": builds, "raw": raw, "table": table}, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
