#!/usr/bin/env python3
"""What each target CPU of the build costs: one wheel per ``-Dcpu`` choice, the
same workloads timed interleaved across them.

Run from the repository root, with the interpreter of an environment that has
pynet's dependencies (a venv made by ``.ci/install`` will do)::

    .venv/bin/python -P bench/cpu_targets.py            # 5 builds, 9 rounds: ~15 min here under load
    .venv/bin/python -P bench/cpu_targets.py --quick    # 625-node net, 3 rounds: ~4 min
    .venv/bin/python -P bench/cpu_targets.py --targets native,x86-64-v2 --reuse-wheels

1. Builds the package once per target with ``pip wheel . -Csetup-args=-Dcpu=T``
   (build isolation, as a user's pip does) and installs each wheel into its
   own folder with ``pip install --no-deps --target``. Targets this CPU cannot
   run (x86-64-v4 without AVX-512, ...) are left out: they would die with SIGILL.
   The instructions naming ymm and zmm registers in each extension's machine
   code (objdump) show that the option took effect.
2. Times, in a fresh subprocess per (round, target) whose ``sys.path`` starts
   with that target's folder, bench_core.py's workloads through the public
   API on bench_core's net (9,801 nodes; ``--quick`` 625): ``Session.rhs`` in
   the vacuum and ground scenes, the Verlet deployment (bench_core item 4's
   window) and the same deployment with DOPRI5, all on one core thread.
   Each workload's time is the subprocess's own process CPU time
   (``time.process_time``) around that call alone, so import and set-up do
   not count, nor does time spent waiting for a core; other jobs still
   inflate it through the caches and the memory bus.
3. Rounds rotate the order of the targets; a target's figure is its minimum
   over rounds (other jobs only add time) and its ratio to the first
   target's (native) minimum, with the median of the per-round ratios beside
   it; the same statistics for every build. Results are compared across
   builds too: the same source need not give the same bits on another target
   (the instruction set may change what libm or the compiler's contractions
   do), which is why no test compares bits across builds.

Writes ``<out>/cpu_targets_<mode>_<UTC>.json`` (machine, builds, every raw
timing, the table) and ``.csv`` (one value a row); wheels stay in
``<out>/wheels/<target>/``.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
TARGETS = ("native", "x86-64-v4", "x86-64-v3", "x86-64-v2", "generic")
#: /proc/cpuinfo flags each x86-64 psABI level needs beyond the one below it
LEVEL_FLAGS = {
    "x86-64-v2": {"cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3"},
    "x86-64-v3": {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"},
    "x86-64-v4": {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"},
}
#: per mode: RHS evaluations per timing (~0.2 s each here), the Verlet and DOPRI5 windows [s]
WORKLOAD = {
    # DOPRI5 over bench_core item 5's window: its first 0.02 s (all slack) take 2 steps
    "full": dict(rhs_repeat=400, verlet_t=0.02, dopri5_t=0.1, dopri5_rtol=1e-5),
    "quick": dict(rhs_repeat=4000, verlet_t=0.02, dopri5_t=0.1, dopri5_rtol=1e-5),
}
WORKLOADS = ("rhs_vacuum", "rhs_ground", "verlet_deployment", "dopri5_deployment")
SEED = 20240601
RHS_TIME = 0.05  # s, as bench_core


# --------------------------------------------------------------------------- the worker

def worker(site: Path, mode_name: str, save: Path | None) -> dict:
    """Run every workload once with the pynet of ``site``; print JSON."""
    import numpy as np

    sys.path.insert(0, str(HERE))
    import bench_core as core  # noqa: E402  (the workloads' definitions)
    import pynet

    where = Path(pynet.__file__).resolve().parent
    if site.resolve() not in where.parents:
        raise SystemExit(f"cpu_targets worker: pynet came from {where}, not from {site}")
    mode, work = core.MODES[mode_name], WORKLOAD[mode_name]
    pynet.threads(1)
    out = {"pynet_path": str(where), "threads": pynet.threads()["threads"]}
    arrays = {}
    rng = np.random.default_rng(SEED)
    mesh = core.make_net(pynet, mode)
    y = core.stretched_state(mesh, rng)
    with tempfile.TemporaryDirectory(prefix="pynet-cpu-targets-") as tmp:
        for kind in ("vacuum", "ground"):
            case = pynet.Case(mesh=mesh, scene=pynet.Scene(kind=kind),
                              output=pynet.Output(t_end=0.01, interval=0.01))
            with case.session(Path(tmp) / f"rhs_{kind}") as session:
                arrays[f"rhs_{kind}"] = session.rhs(RHS_TIME, y, repeat=3)  # warm-up, and the result
                count = work["rhs_repeat"]
                cpu0 = time.process_time()
                session.rhs(RHS_TIME, y, repeat=count)
                cpu = time.process_time() - cpu0
            out[f"rhs_{kind}"] = {"cpu_s": cpu, "evaluations": count,
                                  "ns_per_element": cpu / count / mesh.n_element * 1e9}
        solvers = {"verlet_deployment": (work["verlet_t"], pynet.Solver(method="verlet")),
                   "dopri5_deployment": (work["dopri5_t"], pynet.Solver(rtol=work["dopri5_rtol"],
                                                                        atol=work["dopri5_rtol"]))}
        for name, (t_end, solver) in solvers.items():
            case = core.window_case(pynet, mode, t_end, solver)
            cpu0 = time.process_time()
            ds = case.run(Path(tmp) / f"{name}.nc", progress=False)
            cpu = time.process_time() - cpu0
            if ds.attrs.get("status") != "completed":
                raise SystemExit(f"cpu_targets worker: {name} {ds.attrs.get('status')}: "
                                 f"{ds.attrs.get('status_message')}")
            arrays[name] = ds.position.values[-1]
            out[name] = {"cpu_s": cpu, "t_end_s": t_end, "n_node": case.mesh.n_node,
                         "steps_accepted": int(ds.attrs["steps_accepted"]),
                         "rhs_evaluations": int(ds.attrs["rhs_evaluations"]),
                         "wall_core_s": float(ds.attrs["wall_time_s"])}
            ds.close()
    if save is not None:
        np.savez(save, **arrays)
    return out


# --------------------------------------------------------------------------- the parent

def cpu_facts() -> dict:
    model, flags = "unknown", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model == "unknown":
                model = value.strip()
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:
        pass
    levels, needed = [], set()
    for level, more in LEVEL_FLAGS.items():
        needed |= more
        if needed <= flags:
            levels.append(level)
    return {"cpu_model": model, "x86_64_levels": levels,
            "avx512f": "avx512f" in flags, "avx2": "avx2" in flags}


def runnable(target: str, facts: dict) -> bool:
    if target in ("native", "generic"):
        return True
    return platform.machine() == "x86_64" and target in facts["x86_64_levels"]


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def build(target: str, wheels: Path, jobs: int, reuse: bool) -> dict:
    """pip wheel for one target; (path, wall s, CPU s of the build)."""
    folder = wheels / target
    existing = sorted(folder.glob("pynet-*.whl"))
    if reuse and existing:
        return {"wheel": str(existing[-1]), "reused": True}
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    command = [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", str(folder),
               f"-Csetup-args=-Dcpu={target}", f"-Ccompile-args=-j{jobs}"]
    cpu0, wall0 = children_cpu(), time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"cpu_targets: building -Dcpu={target} failed:\n{result.stderr[-3000:]}")
    wheel = sorted(folder.glob("pynet-*.whl"))[-1]
    return {"wheel": str(wheel), "reused": False, "build_wall_s": time.perf_counter() - wall0,
            "build_cpu_s": children_cpu() - cpu0}


def install(wheel: str, site: Path) -> None:
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-compile",
                    "--target", str(site), wheel], check=True, capture_output=True, text=True)


def vector_registers(site: Path) -> dict:
    """How many instructions of the extension name xmm, ymm and zmm registers."""
    extension = next((site / "pynet").glob("_pynet*.so"), None)
    if extension is None or shutil.which("objdump") is None:
        return {}
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(extension)],
                          capture_output=True, text=True).stdout
    return {reg: len(re.findall(rf"%{reg}\d", text)) for reg in ("xmm", "ymm", "zmm")}


def run_worker(site: Path, mode: str, save: Path | None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(site), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    command = [sys.executable, "-P", str(Path(__file__).resolve()), "--worker", str(site), "--mode", mode]
    if save is not None:
        command += ["--save", str(save)]
    cpu0, wall0 = children_cpu(), time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise SystemExit(f"cpu_targets: worker for {site.name} failed ({result.returncode}):\n"
                         f"{result.stderr[-3000:]}")
    out = json.loads(result.stdout.strip().splitlines()[-1])
    out["process_cpu_s"] = children_cpu() - cpu0  # the whole subprocess, import and set-up included
    out["process_wall_s"] = time.perf_counter() - wall0
    return out


def median(values):
    values = sorted(values)
    n = len(values)
    return values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2])


def differences(results: dict, base: str) -> dict:
    """max |a - b| / max |b| of every saved result against the base target's."""
    import numpy as np

    with np.load(results[base]) as ref:
        reference = {key: ref[key] for key in ref.files}
    out = {}
    for target, path in results.items():
        with np.load(path) as arrays:
            out[target] = {key: float(np.abs(arrays[key] - reference[key]).max() / np.abs(reference[key]).max())
                           for key in arrays.files}
    return out


def git_commit() -> str | None:
    try:
        return subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="cost of each -Dcpu target: one wheel per target, "
                                                 "the same workloads timed interleaved")
    parser.add_argument("--targets", default=",".join(TARGETS), help="comma-separated (default: all five)")
    parser.add_argument("--rounds", type=int, default=None, help="rounds of every target (default 9, quick 3)")
    parser.add_argument("--quick", action="store_true", help="bench_core's 625-node net")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder (default bench/results/)")
    parser.add_argument("--jobs", type=int, default=2, help="compile jobs of each build (default 2)")
    parser.add_argument("--reuse-wheels", action="store_true", help="use wheels already in <out>/wheels/")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--mode", default="full", help=argparse.SUPPRESS)
    parser.add_argument("--save", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.worker:
        print(json.dumps(worker(Path(args.worker), args.mode, Path(args.save) if args.save else None)))
        return 0

    mode = "quick" if args.quick else "full"
    rounds = args.rounds or (3 if args.quick else 9)
    facts = cpu_facts()
    asked = [t.strip() for t in args.targets.split(",") if t.strip()]
    unknown = [t for t in asked if t not in TARGETS]
    if unknown:
        parser.error(f"unknown targets {unknown}; choose from {', '.join(TARGETS)}")
    targets = [t for t in asked if runnable(t, facts)]
    left_out = [t for t in asked if t not in targets]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    info = {**facts, "nproc": os.cpu_count(), "platform": platform.platform(), "python": sys.version.split()[0],
            "gfortran": subprocess.run(["gfortran", "--version"], capture_output=True,
                                       text=True).stdout.splitlines()[0],
            "git_commit": git_commit(), "loadavg_start": list(os.getloadavg())}
    print(f"cpu_targets {mode}: {info['cpu_model']}, x86-64 levels {', '.join(facts['x86_64_levels']) or '-'}; "
          f"targets {', '.join(targets)}" + (f" (left out, this CPU cannot run them: {', '.join(left_out)})"
                                              if left_out else ""), flush=True)

    builds = {}
    with tempfile.TemporaryDirectory(prefix="pynet-cpu-targets-") as tmp:
        tmp = Path(tmp)
        for target in targets:
            builds[target] = build(target, out / "wheels", args.jobs, args.reuse_wheels)
            site = tmp / f"site-{target}"
            install(builds[target]["wheel"], site)
            builds[target]["vector_registers"] = vector_registers(site)
            took = (f"{builds[target]['build_wall_s']:.0f} s wall, {builds[target]['build_cpu_s']:.0f} s CPU"
                    if not builds[target]["reused"] else "reused")
            print(f"  built {target}: {Path(builds[target]['wheel']).name} ({took}); "
                  f"registers {builds[target]['vector_registers']}", flush=True)

        raw = {target: [] for target in targets}
        loads = []
        saved = {}
        for r in range(rounds):
            order = targets[r % len(targets):] + targets[:r % len(targets)]
            for target in order:
                save = tmp / f"result-{target}.npz" if r == 0 else None
                raw[target].append(run_worker(tmp / f"site-{target}", mode, save))
                if save is not None:
                    saved[target] = save
            loads.append(list(os.getloadavg()))
            print(f"  round {r + 1}/{rounds} ({', '.join(order)}), load {loads[-1][0]:.2f}", flush=True)
        agreement = differences(saved, targets[0])
    info["loadavg_end"] = list(os.getloadavg())
    info["loadavg_rounds"] = loads

    # The table's statistic is the minimum over rounds: on a shared machine
    # other jobs only ever add CPU time (cache and memory-bus contention), so
    # the least-disturbed round is the closest to the code's own cost. The
    # median of the per-round ratios (interleaved pairs) is printed beside it
    # as the check that the ranking does not hang on one lucky round.
    base = targets[0]
    table = {}
    for target in targets:
        row = {}
        for name in WORKLOADS:
            times = [run[name]["cpu_s"] for run in raw[target]]
            ratios = [run[name]["cpu_s"] / ref[name]["cpu_s"] for run, ref in zip(raw[target], raw[base])]
            row[name] = {"min_s": min(times), "median_s": median(times), "max_s": max(times),
                         "min_ratio_to_" + base: min(times) / min(run[name]["cpu_s"] for run in raw[base]),
                         "median_paired_ratio_to_" + base: median(ratios)}
            if name.startswith("rhs"):
                row[name]["min_ns_per_element"] = min(run[name]["ns_per_element"] for run in raw[target])
            else:
                row[name]["steps_accepted"] = raw[target][0][name]["steps_accepted"]
        table[target] = row

    head = (f"{'target':<10} {'ymm/zmm insns':>14} | " + " | ".join(f"{w:>28}" for w in WORKLOADS)
            + f" | {'max rel diff vs ' + base:>22}")
    lines = [f"cpu_targets {mode}, {stamp}: {info['cpu_model']}, {info['nproc']} cores, "
             f"{info['gfortran']}; one core thread, process CPU time, {rounds} interleaved rounds; "
             f"load {info['loadavg_start'][0]:.2f} at start, "
             f"{min(l[0] for l in loads):.2f}-{max(l[0] for l in loads):.2f} over the rounds",
             head, "-" * len(head)]
    for target in targets:
        regs = builds[target]["vector_registers"]
        registers = f"{regs.get('ymm', '?')}/{regs.get('zmm', '?')}"
        cells = []
        for name in WORKLOADS:
            cell = table[target][name]
            value = (f"{cell['min_ns_per_element']:.1f} ns/el" if name.startswith("rhs")
                     else f"{cell['min_s']:.3f} s")
            cells.append(f"{value} {cell['min_ratio_to_' + base]:.2f}x ({cell['median_paired_ratio_to_' + base]:.2f}x)")
        worst = max(agreement[target].values())
        lines.append(f"{target:<10} {registers:>14} | " + " | ".join(f"{c:>28}" for c in cells) + f" | {worst:>22.2e}")
    steps = {name: sorted({table[t][name]["steps_accepted"] for t in targets})
             for name in WORKLOADS if not name.startswith("rhs")}
    lines.append(f"(minimum over rounds, its ratio to {base}'s minimum, in brackets the median of the "
                 f"per-round ratios; rhs = ns per element per evaluation, deployments = s of CPU per run, "
                 f"steps accepted {steps}; ymm/zmm: instructions of the extension naming 256/512-bit "
                 f"registers; last column: worst over the RHS results and final positions)")
    text = "\n".join(lines)
    print()
    print(text)

    stem = out / f"cpu_targets_{mode}_{stamp}"
    record = {"benchmark": "cpu_targets", "mode": mode, "utc": stamp, "argv": sys.argv, "rounds": rounds,
              "workload": WORKLOAD[mode], "machine": info, "targets": targets, "left_out": left_out,
              "builds": builds, "table": table, "agreement_vs_" + base: agreement, "raw": raw, "text": text}
    stem.with_suffix(".json").write_text(json.dumps(record, indent=1))
    with stem.with_suffix(".csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["target", "workload", "statistic", "value", "unit"])
        for target in targets:
            for name in WORKLOADS:
                for key, value in table[target][name].items():
                    unit = {"min_s": "s", "median_s": "s", "max_s": "s", "min_ns_per_element": "ns"}.get(key, "")
                    writer.writerow([target, name, key, value, unit])
            for key, value in agreement[target].items():
                writer.writerow([target, key, "max_rel_diff_vs_" + base, value, ""])
    print(f"wrote {stem}.json and .csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
