#!/usr/bin/env python3
"""pynet scene cost: each force term's share of the right-hand side's time.

Run from the repository root::

    python3 -P studies/scene_cost.py            # 9,801-node net, ~1 min
    python3 -P studies/scene_cost.py --quick    # 625-node net, seconds
    python3 -P studies/scene_cost.py --threads 2

The Fortran RHS (``Session.rhs(t, y, repeat=R)``) is timed on one stretched
square net (every tether taut, random velocities: bench_core's state) in
configurations that add one term at a time, each with the energy
quadratures' powers on and off (``Session.set_quadratures``):

=================  ==========================================================
configuration      terms
=================  ==========================================================
vacuum             tether elastic + damping (the element pass and the gather)
ground, no air     + uniform gravity (``air_density = 0``)
ground             + cross-flow air on every element
ground + bullets   + bluff drag on the 4 corner point masses
ground + all drag  + bluff drag on every node (its cost per node)
orbit              tether + the tidal field relative to the reference orbit
=================  ==========================================================

A term's cost is the difference of two configurations' medians (quadratures
off), a quadrature's the difference on/off within one configuration. The
repeats of all configurations are interleaved so that the machine's slow
phases hit them alike; the table gives each term in ns per element per RHS
and as a share of the full ground and orbit RHS. Differences of noisy
medians can come out slightly negative for terms near zero. With one
thread the times are process CPU times (a shared machine's other jobs do
not inflate them); with more, wall times.

Writes ``<out>/scene_cost_<mode>_<UTC>.json`` and ``.csv``.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import csv  # noqa: E402
import datetime  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
# bench_core (net, state, machine info, timing helpers) stays with the
# benchmarks users rerun, in bench/: loaded from there by its path
_spec = importlib.util.spec_from_file_location("bench_core", HERE.parent / "bench" / "bench_core.py")
bench_core = importlib.util.module_from_spec(_spec)
sys.modules["bench_core"] = bench_core
_spec.loader.exec_module(bench_core)

CONFIGS = ("vacuum", "ground_no_air", "ground", "ground_bullets", "ground_all_drag", "orbit")
MODES = {"full": dict(bench_core.MODES["full"], repeats=9, target_s=0.12),
         "quick": dict(bench_core.MODES["quick"], repeats=7, target_s=0.04)}


def configuration(pynet, mesh, name: str):
    """(mesh, scene) of one configuration."""
    drag = np.zeros(mesh.n_node)
    if name == "ground_bullets":
        drag[mesh.attributes["corner_nodes"]] = 0.01
    elif name == "ground_all_drag":
        drag[:] = 1e-4
    mesh.drag_area = drag
    scene = {"vacuum": pynet.Scene(kind="vacuum"), "ground_no_air": pynet.Scene(kind="ground", air_density=0.0),
             "orbit": pynet.Scene(kind="orbit")}.get(name, pynet.Scene(kind="ground"))
    return mesh, scene


def measure(pynet, mode: dict, threads: int, workdir: Path, rng) -> dict:
    pynet.threads(threads)
    base = bench_core.make_net(pynet, mode, corner_mass=0.5)
    n, m = base.n_node, base.n_element
    y = bench_core.stretched_state(base, rng)
    sessions, counts = {}, {}
    for name in CONFIGS:
        mesh = bench_core.make_net(pynet, mode, corner_mass=0.5)
        mesh, scene = configuration(pynet, mesh, name)
        case = pynet.Case(mesh=mesh, scene=scene, output=pynet.Output(t_end=0.01, interval=0.01))
        session = case.session(workdir / name)
        for quad in (True, False):
            session.set_quadratures(quad)
            key = (name, quad)
            counts[key] = bench_core.calibrate(lambda s=session: s.rhs(bench_core.RHS_TIME, y), mode["target_s"])
        sessions[name] = session
    raw = {f"{name}/{'on' if quad else 'off'}": [] for name, quad in counts}
    for _ in range(mode["repeats"]):
        for (name, quad), count in counts.items():
            session = sessions[name]
            session.set_quadratures(quad)
            wall, cpu, _ = bench_core.timed(lambda: session.rhs(bench_core.RHS_TIME, y, repeat=count))
            # one thread: process CPU time, which a shared machine's other jobs
            # do not inflate (descheduled time is not counted); more: wall time
            spent = cpu if threads == 1 else wall
            raw[f"{name}/{'on' if quad else 'off'}"].append(
                {"ns_per_element": spent / count / m * 1e9, "wall_s": wall, "cpu_s": cpu,
                 "cpu_over_wall": cpu / wall, "evaluations": count})
    for session in sessions.values():
        session.close()
    med = {key: bench_core.median([r["ns_per_element"] for r in values]) for key, values in raw.items()}

    def cost(a, b=None):
        return med[a] - (med[b] if b else 0.0)

    damping_quadrature = cost("vacuum/on", "vacuum/off")
    terms = [
        ("tether elastic + damping (element pass + gather)", cost("vacuum/off"), "vacuum/off"),
        ("energy quadrature: damping", damping_quadrature, "vacuum on - off"),
        ("gravity, ground", cost("ground_no_air/off", "vacuum/off"), "ground no air - vacuum, off"),
        ("cross-flow air (elements)", cost("ground/off", "ground_no_air/off"), "ground - ground no air, off"),
        ("energy quadrature: air", cost("ground/on", "ground/off") - damping_quadrature,
         "ground on - off - damping quadrature"),
        ("bluff drag, 4 bullets", cost("ground_bullets/on", "ground/on"), "ground + 4 bullets - ground, on"),
        ("bluff drag, every node", cost("ground_all_drag/on", "ground/on"), "per node: x n_element / n_node"),
        ("gravity, orbit (tidal)", cost("orbit/off", "vacuum/off"), "orbit - vacuum, off"),
        ("energy quadrature: orbit frame", cost("orbit/on", "orbit/off") - damping_quadrature,
         "orbit on - off - damping quadrature"),
    ]
    full_ground, full_orbit = med["ground/on"], med["orbit/on"]
    rows = []
    for term, ns, how in terms:
        rows.append({"term": term, "ns_per_element": ns, "us_per_rhs": ns * m * 1e-3,
                     "share_ground": ns / full_ground if "orbit" not in term else None,
                     "share_orbit": ns / full_orbit if ("orbit" in term or "tether" in term
                                                        or "damping" in term) else None,
                     "how": how})
    return {"threads": threads, "n_node": n, "n_element": m, "medians_ns_per_element": med,
            "full_ground_ns_per_element": full_ground, "full_orbit_ns_per_element": full_orbit,
            "rows": rows, "raw": raw,
            "cpu_over_wall_min": min(r["cpu_over_wall"] for v in raw.values() for r in v)}


def format_table(mode_name: str, info: dict, result: dict) -> str:
    m = result["n_element"]
    lines = [f"pynet scene cost ({mode_name}): {result['n_node']} nodes, {m} elements, "
             f"{result['threads']} thread(s) | {info['cpu_model']} | load {info['loadavg_start'][0]:.2f}",
             "", "configuration medians (ns per element per RHS; quadratures on / off)"]
    med = result["medians_ns_per_element"]
    for name in CONFIGS:
        lines.append(f"  {name:<16} {med[name + '/on']:8.2f} / {med[name + '/off']:8.2f}")
    lines.append("")
    head = f"{'term':<50} {'ns/elem':>8} {'us/rhs':>8} {'% ground':>9} {'% orbit':>8}"
    lines += [head, "-" * len(head)]
    for r in result["rows"]:
        g = f"{100 * r['share_ground']:8.1f}%" if r["share_ground"] is not None else f"{'':>9}"
        o = f"{100 * r['share_orbit']:7.1f}%" if r["share_orbit"] is not None else f"{'':>8}"
        lines.append(f"{r['term']:<50} {r['ns_per_element']:8.2f} {r['us_per_rhs']:8.1f} {g} {o}")
    lines.append(f"{'full ground RHS (air, quadratures)':<50} {result['full_ground_ns_per_element']:8.2f} "
                 f"{result['full_ground_ns_per_element'] * m * 1e-3:8.1f}")
    lines.append(f"{'full orbit RHS (quadratures)':<50} {result['full_orbit_ns_per_element']:8.2f} "
                 f"{result['full_orbit_ns_per_element'] * m * 1e-3:8.1f}")
    lines.append(f"times: {'process CPU' if result['threads'] == 1 else 'wall'}; cpu/wall min "
                 f"{result['cpu_over_wall_min']:.2f} (well below {result['threads']}: descheduled)")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="pynet scene cost: each force term's share of the RHS")
    parser.add_argument("--quick", action="store_true", help="625-node net: seconds")
    parser.add_argument("--threads", type=int, default=1, help="OpenMP threads of the core (default 1)")
    parser.add_argument("--out", default=str(HERE / "results"), help="folder for the JSON and CSV")
    parser.add_argument("--seed", type=int, default=20240601)
    args = parser.parse_args(argv)
    if args.threads < 1:
        parser.error(f"--threads must be >= 1, got {args.threads}")
    pynet = bench_core.import_pynet()
    mode_name = "quick" if args.quick else "full"
    info = bench_core.machine_info(pynet)
    with tempfile.TemporaryDirectory(prefix="pynet-scene-") as tmp:
        result = measure(pynet, MODES[mode_name], args.threads, Path(tmp), np.random.default_rng(args.seed))
    info["loadavg_end"] = list(os.getloadavg())
    table = format_table(mode_name, info, result)
    print(table)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    stem = out / f"scene_cost_{mode_name}_{stamp}"
    record = {"benchmark": "scene_cost", "mode": mode_name, "utc": stamp, "argv": sys.argv, "machine": info,
              "result": result, "table_text": table}
    stem.with_suffix(".json").write_text(json.dumps(bench_core.jsonable(record), indent=1) + "\n")
    with open(stem.with_suffix(".csv"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=["mode", "threads", "term", "ns_per_element", "us_per_rhs",
                                                    "share_ground", "share_orbit", "how"])
        writer.writeheader()
        for row in result["rows"]:
            writer.writerow({"mode": mode_name, "threads": args.threads, **row})
    print(f"wrote {stem}.json and {stem}.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
