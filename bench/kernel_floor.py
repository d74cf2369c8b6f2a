#!/usr/bin/env python3
"""How far pynet's fixed-step path is from what this core can do at all.

Run from the repository root::

    python3 -P bench/kernel_floor.py            # 99 x 99 nodes (the bench_core net), ~1 min
    python3 -P bench/kernel_floor.py --quick    # 25 x 25 nodes, ~20 s

The issue's kernel target is 1e8 node-steps/s per core at 10^4 nodes, i.e.
10 ns per node-step. ``bench/kernel_floor.f90`` (compiled here with the
release flags of meson.build for -Dcpu=native) times kernels that leave out more and more of
what pynet's general kernel must do, on a square net of the same size:

- ``divide``: 1/sqrt(l^2) per element, the divider alone;
- ``law``: the tension law of eq. 2 on contiguous, pre-gathered data;
- ``air_law``: the cross-flow air law of eqs. 4-5 on contiguous data (two
  square roots an element): the fused lattice step plus it is the ground
  step's floor, which the table's last lines compare pynet's ground runs with;
- ``gather_index``, ``gather_runs``: the element pass's gather of both
  ends' positions and velocities from the (3, n) state, through the element
  index in pynet's order, and by index arithmetic on elements sorted into
  runs; ``gather_runs_soa``: the runs' gather from a structure-of-arrays
  (n, 3) state, the saving a SoA state would buy;
- ``lattice``: a complete vacuum velocity-Verlet step, structure-of-arrays,
  elements found by index arithmetic on the structured grid (no index
  arrays), no energy quadrature, no output: the fastest complete step we can
  write; its forces are checked against a plain element loop (printed);
- ``lattice_fused``: the same step with the kick and the next drift in one
  pass over the nodes (the update pynet's Verlet kick makes).

In the same run, interleaved, it times pynet itself at one thread: the
vacuum right-hand side (``Session.rhs``) on bench_core's stretched net and
the Verlet deployment path (``Case.run``, bench_core's launch over 0.1 s,
in vacuum and on the ground with air, evaluated every step and every 8
steps; set-up, integrator and output included: the file's cpu_time_s).

Like with like: every number is process CPU time (not wall: on a loaded
2-core machine the wall clock counts others' time slices), and the same
statistic on both sides, the median (the floor's of 5 trials a round,
pynet's of the rounds).

Prints a table (ns per element, ns per node-step, node-steps/s, the ratios
to the lattice step and to the fused one) and writes (with the share of the 10 ns target too) ``<out>/kernel_floor_<mode>_<UTC>.json``
and ``.csv``.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_core  # noqa: E402

#: meson.build's release flags for the core with -Dcpu=native (plus the
#: free-form line length this one file needs); kept in step by hand
FLAGS = ["-O3", "-march=native", "-funroll-loops", "-mprefer-vector-width=256", "-fno-range-check",
         "-fno-trapping-math", "-ffp-contract=off", "-ffree-line-length-none"]
TARGET_NODE_STEPS_PER_S = 1e8
#: every timed kernel, in the table's order, and its label
LABELS = {
    "divide": "divider: 1/sqrt(l^2), contiguous",
    "law": "tension law (eq. 2), contiguous",
    "air_law": "cross-flow air law (eqs. 4-5), contiguous",
    "gather_index": "gather of both ends, by index",
    "gather_runs": "gather of both ends, by runs",
    "gather_runs_soa": "  the same from a SoA (n, 3) state",
    "lattice": "lattice Verlet step, vacuum, SoA",
    "lattice_fused": "lattice step, kick+drift fused",
    "pynet_rhs": "pynet vacuum RHS (Session.rhs)",
    "pynet_verlet": "pynet vacuum Verlet run (Case.run)",
    "pynet_verlet_ground": "pynet ground Verlet run (Case.run)",
    "pynet_verlet_ground_air8": "  the same, air every 8 steps",
}
#: the multirate air setting timed (studies/multirate_air.py measures its error)
AIR_INTERVAL = 8
MODES = {"full": dict(bench_mode="full", nx=99, repeats=2000, rounds=3, window=0.1),
         "quick": dict(bench_mode="quick", nx=25, repeats=20000, rounds=3, window=0.02)}


def build_floor(workdir: Path) -> Path:
    exe = workdir / "kernel_floor"
    # -J: the module file goes to the work folder, not the caller's current one
    subprocess.run(["gfortran", *FLAGS, "-J", str(workdir), str(HERE / "kernel_floor.f90"), "-o", str(exe)],
                   check=True)
    return exe


def run_floor(exe: Path, nx: int, repeats: int) -> dict:
    """{kernel: (ns per element, ns per node-step)} and the lattice check."""
    out = subprocess.run([str(exe), str(nx), str(repeats)], check=True, capture_output=True, text=True).stdout
    rows, check = {}, None
    for line in out.splitlines():
        name, *values = line.split()
        if name == "lattice_check":
            check = float(values[0])
        else:
            rows[name] = (float(values[0]), float(values[1]))
    return {"rows": rows, "lattice_check": check}


def pynet_rhs_ns(session, y, count: int, n_element: int) -> float:
    """ns per element per RHS of ``count`` evaluations inside the Fortran, by
    process CPU time (the floor's statistic too)."""
    _, cpu, _ = bench_core.timed(lambda: session.rhs(0.0, y, repeat=count))
    return cpu / count / n_element * 1e9


def verlet_sample(pynet, case, n: int, m: int) -> dict:
    """One whole Verlet run by process CPU time per node-step: the core's
    (the file's cpu_time_s: model set-up, integrator, events, output) and,
    for the record, the whole call's (Python's case files and reading back)."""
    run = bench_core.run_case(pynet, case, 1)
    per_node = run["cpu_core_s"] / (n * run["steps_accepted"]) * 1e9
    return {"ns_per_element": per_node * n / m, "ns_per_node_step": per_node,
            "ns_per_node_step_whole_call": run["cpu_own_s"] / (n * run["steps_accepted"]) * 1e9,
            "steps": run["steps_accepted"], "cpu_core_s": run["cpu_core_s"], "cpu_own_s": run["cpu_own_s"],
            "wall_core_s": run["wall_core_s"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="25 x 25 nodes")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder (default bench/results/)")
    args = parser.parse_args(argv)
    mode_name = "quick" if args.quick else "full"
    mode = MODES[mode_name]
    pynet = bench_core.import_pynet()
    info = bench_core.machine_info(pynet)
    bench_mode = bench_core.MODES[mode["bench_mode"]]

    mesh = bench_core.make_net(pynet, bench_mode)
    n, m = mesh.n_node, mesh.n_element
    if n != mode["nx"] ** 2:
        raise SystemExit(f"kernel_floor: bench_core's net has {n} nodes, not {mode['nx']}^2")
    y = bench_core.stretched_state(mesh, np.random.default_rng(20240601))
    ground_case = bench_core.window_case(pynet, bench_mode, mode["window"], pynet.Solver(method="verlet"))
    verlet_case = ground_case.replace(scene=pynet.Scene(kind="vacuum"))
    air_case = ground_case.replace(solver=pynet.Solver(method="verlet", air_interval=AIR_INTERVAL))
    pynet.threads(1)
    raw = {name: [] for name in LABELS}
    checks = []
    with tempfile.TemporaryDirectory(prefix="pynet-floor-") as tmp:
        workdir = Path(tmp)
        exe = build_floor(workdir)
        rhs_case = pynet.Case(mesh=mesh, scene=pynet.Scene(kind="vacuum"),
                              output=pynet.Output(t_end=0.01, interval=0.01))
        with rhs_case.session(workdir / "rhs") as session:
            count = bench_core.calibrate(lambda: session.rhs(0.0, y, repeat=1), 0.3)
            for round_ in range(mode["rounds"]):   # interleaved: the machine's slow phases hit all alike
                floor = run_floor(exe, mode["nx"], mode["repeats"])
                checks.append(floor["lattice_check"])
                for name, (per_element, per_node) in floor["rows"].items():
                    raw[name].append({"ns_per_element": per_element, "ns_per_node_step": per_node})
                per_element = pynet_rhs_ns(session, y, count, m)
                raw["pynet_rhs"].append({"ns_per_element": per_element, "ns_per_node_step": per_element * m / n})
                raw["pynet_verlet"].append(verlet_sample(pynet, verlet_case, n, m))
                raw["pynet_verlet_ground"].append(verlet_sample(pynet, ground_case, n, m))
                raw["pynet_verlet_ground_air8"].append(verlet_sample(pynet, air_case, n, m))
                print(f"  round {round_ + 1}/{mode['rounds']} done", flush=True)

    rows = []
    for name, samples in raw.items():
        per_node = bench_core.median([s["ns_per_node_step"] for s in samples])
        rows.append({"kernel": name, "label": LABELS[name],
                     "ns_per_element": bench_core.median([s["ns_per_element"] for s in samples]),
                     "ns_per_node_step": per_node, "node_steps_per_s": 1e9 / per_node,
                     "share_of_target": (1e9 / TARGET_NODE_STEPS_PER_S) / per_node})
    if not max(checks) <= 1e-12:  # a wrong kernel's time says nothing
        raise SystemExit(f"kernel_floor: the lattice forces differ from the element loop by {max(checks):.1e}")
    lattice = next(r for r in rows if r["kernel"] == "lattice")["ns_per_node_step"]
    fused = next(r for r in rows if r["kernel"] == "lattice_fused")["ns_per_node_step"]
    for row in rows:
        row["over_lattice"] = row["ns_per_node_step"] / lattice
        row["over_fused"] = row["ns_per_node_step"] / fused

    head = (f"{'kernel':<44} {'ns/element':>10} {'ns/node-step':>12} {'node-steps/s':>12} {'x lattice':>9} "
            f"{'x fused':>8}")
    lines = [f"kernel floor ({mode_name}): {n} nodes, {m} elements, 1 thread | {info['cpu_model']} | "
             f"load {os.getloadavg()[0]:.1f}",
             "every row: median over rounds of process CPU time (the floor: median of 5 trials a round)",
             f"target 1e8 node-steps/s per core = {1e9 / TARGET_NODE_STEPS_PER_S:.0f} ns per node-step", "",
             head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['label']:<44} {r['ns_per_element']:10.2f} {r['ns_per_node_step']:12.2f} "
                     f"{r['node_steps_per_s']:12.3e} {r['over_lattice']:9.2f} {r['over_fused']:8.2f}")
    per = {r["kernel"]: r["ns_per_node_step"] for r in rows}
    lines.append("")
    lines.append(f"targets (issue 16): vacuum Verlet <= 1.3x fused: {per['pynet_verlet'] / fused:.2f}x; ground "
                 f"<= 1.6x fused: {per['pynet_verlet_ground'] / fused:.2f}x (air every {AIR_INTERVAL} steps: "
                 f"{per['pynet_verlet_ground_air8'] / fused:.2f}x); ground <= 1.25x vacuum: "
                 f"{per['pynet_verlet_ground'] / per['pynet_verlet']:.2f}x "
                 f"({per['pynet_verlet_ground_air8'] / per['pynet_verlet']:.2f}x)")
    ground_floor = fused + per["air_law"]
    lines.append(f"the ground step's floor (fused lattice + the air law): {ground_floor:.2f} ns/node-step; pynet's "
                 f"ground run {per['pynet_verlet_ground'] / ground_floor:.2f}x it, air every {AIR_INTERVAL} steps "
                 f"{per['pynet_verlet_ground_air8'] / (fused + per['air_law'] / AIR_INTERVAL):.2f}x its own "
                 f"(fused + air law / {AIR_INTERVAL})")
    lines.append(f"lattice forces against a plain element loop: max rel diff {max(checks):.1e}")
    print("\n".join(lines))

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    stem = out / f"kernel_floor_{mode_name}_{stamp}"
    info["loadavg_end"] = list(os.getloadavg())
    record = {"benchmark": "kernel_floor", "mode": mode_name, "utc": stamp, "flags": FLAGS, "machine": info,
              "n_node": n, "n_element": m, "lattice_check": checks, "raw": raw, "rows": rows}
    bench_core.write_results(stem, record, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
