#!/usr/bin/env python3
"""Issue 16's ratios in one table, from the benchmarks' latest results.

Run from the repository root::

    python3 -P bench/summary.py            # the table from bench/results/ as it stands
    python3 -P bench/summary.py --run      # run every benchmark first, one after another (~30 min here)
    python3 -P bench/summary.py --markdown # the table as docs/performance.md shows it

Each row is one ratio the speed issue sets a target for, read from the
newest result file of the benchmark that measures it (every ratio is
measured in one run of that benchmark: both sides in the same process or
interleaved, by process CPU time unless the row says wall):

- ``bench/kernel_floor.py``: the vacuum and ground Verlet runs against the
  fused lattice step, ground against vacuum (air every step and every 8);
- ``bench/moordyn_peer.py`` and ``--long``: CPU against MoorDyn-C at equal
  error, one row per error level the peer reaches;
- ``bench/bench_core.py``: 2 threads against 1 on the 10^4-node Verlet run
  (wall time: that is what threads buy) and scipy's DOP853 against pynet
  at equal error at 10^4 nodes (process CPU, one thread each);
- ``bench/deployment_methods.py``: the whole 3 s deployment of the 10^4-node
  net with each method, its CPU against its steps x the floor's cost per
  right-hand side, and its energy budget at the end.

Prints the table with each file's UTC stamp, CPU model and load, and writes
``<out>/summary_<UTC>.json`` and ``.csv``. A benchmark with no result file
yet gives no rows (the table says which).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import deployment_methods  # noqa: E402  (its METHODS: the order of the table's rows)

#: the commands --run makes, in order (each writes its own result files)
COMMANDS = [
    ["kernel_floor.py"],
    ["moordyn_peer.py"],
    ["moordyn_peer.py", "--long"],
    ["deployment_methods.py"],
    ["bench_core.py"],
]


def newest(folder: Path, pattern: str) -> Path | None:
    found = sorted(folder.glob(pattern), key=lambda p: p.stat().st_mtime)
    return found[-1] if found else None


def row(ratio, value, target, better, source, stamp, cpu, load, note=""):
    """One table row; better = 'low' (value <= target meets it) or 'high'."""
    met = None if value is None or target is None else (value <= target if better == "low" else value >= target)
    return {"ratio": ratio, "value": value, "target": target, "better": better, "met": met, "source": source,
            "utc": stamp, "cpu": cpu, "load": load, "note": note}


def kernel_floor_rows(folder: Path) -> list[dict]:
    path = newest(folder, "kernel_floor_full_*.json")
    if path is None:
        return []
    d = json.loads(path.read_text())
    per = {r["kernel"]: r["ns_per_node_step"] for r in d["rows"]}
    fused = per["lattice_fused"]
    machine = d["machine"]
    load = machine.get("loadavg_start", [None])[0]
    common = dict(source=f"kernel_floor.py ({path.name})", stamp=d["utc"], cpu=machine["cpu_model"], load=load)
    rows = [
        row("vacuum Verlet / fused lattice step", per["pynet_verlet"] / fused, 1.3, "low", **common,
            note=f"{per['pynet_verlet']:.2f} against {fused:.2f} ns/node-step"),
        row("ground Verlet / fused lattice step", per["pynet_verlet_ground"] / fused, 1.6, "low", **common,
            note="air every step"),
        row("ground Verlet, air every 8 steps / fused", per["pynet_verlet_ground_air8"] / fused, 1.6, "low",
            **common),
        row("ground Verlet / vacuum Verlet", per["pynet_verlet_ground"] / per["pynet_verlet"], 1.25, "low",
            **common, note="air every step"),
        row("ground, air every 8 steps / vacuum", per["pynet_verlet_ground_air8"] / per["pynet_verlet"], 1.25,
            "low", **common),
    ]
    if "air_law" in per:  # the ground step's own floor: the fused lattice step plus the air law
        rows.append(row("(the air law alone / fused lattice step)", per["air_law"] / fused, None, "low", **common,
                        note="no target: the floor of what air adds"))
        rows.append(row("(ground Verlet / (fused lattice step + air law))",
                        per["pynet_verlet_ground"] / (fused + per["air_law"]), None, "low", **common,
                        note="no target: the ground run against its own floor"))
    return rows


def moordyn_rows(folder: Path) -> list[dict]:
    rows = []
    for name in ("moordyn_peer_default.json", "moordyn_peer_long.json"):
        path = folder / name
        if not path.exists():
            continue
        d = json.loads(path.read_text())
        stamp = datetime.datetime.fromtimestamp(path.stat().st_mtime, datetime.timezone.utc).strftime(
            "%Y%m%dT%H%M%SZ")
        case = "51-node tether, 1 s" if d["mode"] == "default" else "2,501-node line, 5 ms"
        for verdict in d["verdict"]:
            found = re.search(r"([0-9.]+)x less CPU time", verdict)
            level = re.search(r"^(zeta [0-9.]+): at error <= ([0-9.e+-]+): pynet (\S+) (.*?) [0-9.]+ s", verdict)
            if not found or not level:
                continue
            rows.append(row(f"MoorDyn CPU / pynet CPU, {case}, {level.group(1)}, error <= {level.group(2)}",
                            float(found.group(1)), 10.0, "high", f"moordyn_peer.py ({name})", stamp, "",
                            d["load_average"][0], note=verdict.split(": ", 2)[-1]))
    return rows


def bench_core_rows(folder: Path) -> list[dict]:
    path = newest(folder, "bench_core_full_*.json")
    if path is None:
        return []
    d = json.loads(path.read_text())
    machine = d.get("machine", {})
    common = dict(source=f"bench_core.py ({path.name})", stamp=d.get("utc", path.stem.split("_")[-1]),
                  cpu=machine.get("cpu_model", ""), load=(machine.get("loadavg_start") or [None])[0])
    targets = d.get("targets", {})
    rows = []
    verlet = targets.get("verlet")
    if verlet:
        rows.append(row("2 threads / 1 thread, 10^4-node Verlet run (wall)", verlet["speedup_2threads"], 1.8,
                        "high", **common, note=f"{verlet['n_node']} nodes over {verlet['t_end_s']:g} s"))
    for pair in targets.get("scipy", {}).get("pairs", []):
        if pair.get("pynet") is None:
            continue
        rows.append(row(f"scipy DOP853 CPU / pynet CPU at error <= {pair['scipy_error']:.1e}, 10^4 nodes",
                        pair.get("ratio_cpu_1t", pair["ratio_1t"]), 50.0, "high", **common,
                        note=f"pynet {pair.get('pynet_cpu', pair['pynet'])}, 1 thread each"))
    return rows


def deployment_rows(folder: Path) -> list[dict]:
    path = newest(folder, "deployment_methods_full_*Z_*.json")
    if path is None:
        return []
    stamp = re.search(r"_(\d{8}T\d{6}Z)_", path.name).group(1)
    rows = []
    order = list(deployment_methods.METHODS)  # the benchmark's own order of its methods
    runs = [json.loads(one.read_text()) | {"file": one.name}
            for one in folder.glob(f"deployment_methods_full_{stamp}_*.json")]
    for r in sorted(runs, key=lambda r: order.index(r["label"]) if r["label"] in order else len(order)):
        reached = (f"whole {r['t_reached']:g} s" if r["stopped_at"] is None
                   else f"to {r['t_reached']:.2f} s (CPU budget)")
        common = dict(source=f"deployment_methods.py ({r['file']})", stamp=stamp, cpu="",
                      load=r["loadavg_end"][0])
        rows.append(row(f"{r['label']}: CPU / (RHS x floor), {r['n_node']} nodes, {reached}", r["ratio_to_floor"], 1.3,
                        "low", **common, note=f"{r['cpu_s']:.1f} s CPU, {r['steps_accepted']} steps"))
        rows.append(row(f"{r['label']}: energy budget open at the end", abs(r["closure_end"]), 1e-2, "low",
                        **common))
    return rows


def format_table(rows: list[dict], missing: list[str]) -> str:
    head = f"{'ratio':<78} {'value':>9} {'target':>8} {'met':>4}  {'measured (UTC)':<17} load"
    lines = [head, "-" * len(head)]
    for r in rows:
        sign = "<=" if r["better"] == "low" else ">="
        met = "-" if r["met"] is None else ("yes" if r["met"] else "no")
        value = "-" if r["value"] is None else f"{r['value']:.3g}"
        load = "" if r["load"] is None else f"{r['load']:.1f}"
        target = "-" if r["target"] is None else f"{sign}{r['target']:g}"
        lines.append(f"{r['ratio']:<78} {value:>9} {target:<8} {met:>4}  {r['utc']:<17} {load}")
    for name in missing:
        lines.append(f"(no result yet: {name})")
    return "\n".join(lines)


def markdown_table(rows: list[dict]) -> str:
    """The table as docs/performance.md shows it."""
    lines = ["| ratio | this run | target | met | measured (UTC), load |", "|---|---|---|---|---|"]
    for r in rows:
        sign = "≤" if r["better"] == "low" else "≥"
        met = "-" if r["met"] is None else ("yes" if r["met"] else "**no**")
        value = "-" if r["value"] is None else f"{r['value']:.3g}"
        load = "" if r["load"] is None else f", {r['load']:.1f}"
        target = "-" if r["target"] is None else f"{sign} {r['target']:g}"
        lines.append(f"| {r['ratio']} | {value} | {target} | {met} | {r['utc']}{load} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", action="store_true", help="run every benchmark first (~30 min here)")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder (default bench/results/)")
    parser.add_argument("--markdown", action="store_true", help="print the table as docs/performance.md shows it")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.run:
        for command in COMMANDS:
            print(f"== {' '.join(command)}", flush=True)
            subprocess.run([sys.executable, "-P", str(HERE / command[0]), *command[1:], "--out", str(out)],
                           check=True)
    rows, missing = [], []
    for name, reader in (("kernel_floor.py", kernel_floor_rows), ("moordyn_peer.py", moordyn_rows),
                         ("bench_core.py", bench_core_rows), ("deployment_methods.py", deployment_rows)):
        found = reader(out)
        rows += found
        if not found:
            missing.append(name)
    print(markdown_table(rows) if args.markdown else format_table(rows, missing))
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"summary_{stamp}"
    stem.with_suffix(".json").write_text(json.dumps({"utc": stamp, "rows": rows, "missing": missing}, indent=1))
    if rows:
        with stem.with_suffix(".csv").open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    print(f"wrote {stem}.json and .csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
