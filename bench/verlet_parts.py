#!/usr/bin/env python3
"""Where a Verlet step goes: the parts of the step in ns per node-step.

Run from the repository root (needs Linux ``perf``)::

    python3 -P bench/verlet_parts.py             # 99 x 99 net, vacuum and ground, 0.3 s each (~30 s)
    python3 -P bench/verlet_parts.py --t-end 0.1
    python3 -P bench/verlet_parts.py --executable OTHER_BUILD/pynet-run   # the same for another build

bench_core's launch (the net stowed at 0.1 of its size, four bullets) on
its 99 x 99 net is written as a case and run by ``pynet-run`` at one core
thread under ``perf record``, in vacuum and on the ground with air. Each
part's share of the samples (the functions of the core, grouped below)
times the run's process CPU per node-step gives its ns per node-step: what
the table of docs/performance.md section 1d lists before and after a change
of the kernel. Shares move by a point or two from run to run on a shared
machine; the process CPU is the run's own (``cpu_time_s`` in the file).

Writes ``<out>/verlet_parts_<UTC>.json`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: symbol patterns (perf's names of the Fortran procedures) -> part of the step
PARTS = [
    ("element pass (gather, tension law, air law)", r"element_forces|tension_block|air_block|mean_velocity|"
                                                    r"gather_chunk|end_forces"),
    ("adding element-end forces to nodes", r"add_chunk"),
    ("node pass (body forces, bluff drag)", r"body_forces|bluff_drag"),
    ("division by the mass", r"both_passes|divide_by_mass"),
    ("Verlet kick and next drift", r"verlet_MOD_kick|verlet_MOD_predict|verlet_MOD_step"),
    ("copies and zeroing (libc)", r"memmove|memcpy|memset"),
    ("held air (multirate)", r"air_pass"),
]


def write_cases(folder: Path, t_end: float) -> dict:
    import bench_core
    import pynet

    mode = bench_core.MODES["full"]
    ground = bench_core.window_case(pynet, mode, t_end, pynet.Solver(method="verlet"))
    cases = {"vacuum": ground.replace(scene=pynet.Scene(kind="vacuum")), "ground": ground}
    return {name: case.write(folder / name, "case") for name, case in cases.items()}


def profile(namelist: Path, executable: str) -> dict:
    """perf's self shares by symbol, and the run's CPU, steps and nodes."""
    data = namelist.with_name("perf.data")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    subprocess.run(["perf", "record", "-q", "-o", str(data), executable, str(namelist), "--overwrite", "-q"],
                   check=True, env=env, cwd=namelist.parent, capture_output=True)
    report = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--stdio", "--sort", "symbol"],
                            check=True, capture_output=True, text=True).stdout
    shares = {}
    for line in report.splitlines():
        found = re.match(r"\s+([0-9.]+)%\s+\[[.k]\]\s+(\S+)", line)
        if found:
            shares[found.group(2)] = shares.get(found.group(2), 0.0) + float(found.group(1))
    import xarray as xr

    trajectory = [p for p in namelist.parent.glob("*.nc") if not p.name.endswith("_mesh.nc")][0]
    with xr.open_dataset(trajectory, decode_times=False) as ds:
        run = {"cpu_s": float(ds.attrs["cpu_time_s"]), "steps": int(ds.attrs["steps_accepted"]),
               "nodes": int(ds.sizes["node"])}
    return {"shares": shares, **run}


def parts_of(shares: dict, ns_per_node_step: float) -> list[dict]:
    rows, counted = [], 0.0
    for part, pattern in PARTS:
        share = sum(v for name, v in shares.items() if re.search(pattern, name))
        counted += share
        rows.append({"part": part, "share_percent": share, "ns_per_node_step": share / 100 * ns_per_node_step})
    rest = sum(shares.values()) - counted
    rows.append({"part": "everything else (set-up, output, events, kernel)", "share_percent": rest,
                 "ns_per_node_step": rest / 100 * ns_per_node_step})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--t-end", type=float, default=0.3, help="simulated seconds of each run (default 0.3)")
    parser.add_argument("--executable", help="the pynet-run to profile (default: the installed one), e.g. "
                                             "another build's, for a before-and-after table")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder (default bench/results/)")
    args = parser.parse_args(argv)
    executable = args.executable or shutil.which("pynet-run") or str(Path(sys.executable).with_name("pynet-run"))
    if shutil.which("perf") is None:
        raise SystemExit("verlet_parts: needs Linux perf (apt-get install linux-perf)")
    record = {"utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ"),
              "executable": executable, "load_start": os.getloadavg()[0], "scenes": {}}
    with tempfile.TemporaryDirectory(prefix="pynet-parts-") as tmp:
        for scene, namelist in write_cases(Path(tmp), args.t_end).items():
            run = profile(Path(namelist), executable)
            per = run["cpu_s"] / (run["nodes"] * run["steps"]) * 1e9
            record["scenes"][scene] = {**run, "ns_per_node_step": per, "parts": parts_of(run["shares"], per)}
    record["load_end"] = os.getloadavg()[0]
    lines = [f"Verlet parts, 99 x 99 net, {args.t_end:g} s, 1 thread, load {record['load_start']:.1f} -> "
             f"{record['load_end']:.1f}"]
    csv_rows = []
    for scene, r in record["scenes"].items():
        lines.append(f"\n{scene}: {r['ns_per_node_step']:.2f} ns/node-step ({r['cpu_s']:.2f} s CPU, "
                     f"{r['steps']} steps)")
        for p in r["parts"]:
            lines.append(f"  {p['part']:<52} {p['share_percent']:5.1f} %  {p['ns_per_node_step']:6.2f} ns")
            csv_rows.append({"scene": scene, **p})
    print("\n".join(lines))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"verlet_parts_{record['utc']}"
    for scene in record["scenes"].values():
        scene.pop("shares")
    stem.with_suffix(".json").write_text(json.dumps(record, indent=1))
    with stem.with_suffix(".csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(csv_rows[0]))
        writer.writeheader()
        writer.writerows(csv_rows)
    print(f"wrote {stem}.json and .csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
