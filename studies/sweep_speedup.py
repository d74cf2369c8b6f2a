#!/usr/bin/env python3
"""What a Dask sweep costs and gains here: the per-task overhead, the cluster's
start-up, and the speed-up from 1 to 2 process workers.

    python3 -P studies/sweep_speedup.py            # ~2 min here
    python3 -P studies/sweep_speedup.py --repeat 1 # one round

1. Overhead. 16 tiny runs (4 m square net, 49 nodes, 0.05 s of flight, a few
   hundredths of a second each) done twice: in a plain loop in this process
   (build the case, run it to a file, compute its indexes: what a task does),
   and as a sweep on an already running 1-worker cluster. The difference over
   the count is the cost Dask adds per task (scheduling, shipping the case and
   the indexes, the restart bookkeeping: fingerprint and file stamp).
2. Start-up. Creating a LocalCluster of 1 and of 2 process workers and a
   Client (spawned workers import pynet).
3. Speed-up. 8 runs of the example sweep's 8 m square net (121 nodes, 1.5 s
   of flight, ~2 s each) on a 1-worker and on a 2-worker cluster, start-up
   excluded; rounds alternate 1, 2, 1, 2 so a change of the machine's load
   hits both. speed-up = wall(1 worker) / wall(2 workers).

The machine has 2 cores and is shared: the load average (uptime) is
printed next to every timing. Prints a table; writes
studies/results/sweep_speedup.csv and .json.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import os
import tempfile
import time
from pathlib import Path

import pynet
from pynet.sweep import apply_changes, run_file

HERE = Path(__file__).resolve().parent


def load() -> float:
    return os.getloadavg()[0]


def tiny_case() -> pynet.Case:
    net = pynet.rhombic_net(4, diameter=4.0, grid=0.5, mass=0.02)
    return pynet.Case(net, pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0), scene="vacuum",
                      solver=pynet.Solver(rtol=1e-5, atol=1e-5), output=pynet.Output(t_end=0.05, interval=0.01))


def medium_case(angle: float) -> pynet.Case:
    net = pynet.rhombic_net(4, diameter=8.0, grid=0.5, mass=2.0 * (8.0 / 56.0) ** 2)
    launch = pynet.two_step(10.0, 15.0, angle, 1.0, bullet_mass=1.5, cap_mass=1.0,
                            canister=pynet.Canister(axis=(0.0, 1.0, 0.0)))
    return pynet.Case(net, launch, scene="orbit", solver=pynet.Solver(rtol=1e-4, atol=1e-4),
                      output=pynet.Output(t_end=1.5, interval=0.02))


def cluster(workers):
    from distributed import Client, LocalCluster

    local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, env={"OMP_NUM_THREADS": "1"},
                         dashboard_address=":0", silence_logs=logging.ERROR)
    return local, Client(local)


def timed_sweep(base, grid, client, with_result=False):
    with tempfile.TemporaryDirectory(prefix="pynet-bench-sweep-") as folder:
        started = time.perf_counter()
        result = pynet.sweep(base, grid, folder=folder, scheduler=client)
        wall = time.perf_counter() - started
    assert (result.status == "completed").all(), result.error.values
    return (wall, result) if with_result else wall


def overhead(rows, count=16):
    base = tiny_case()
    grid = {"launch.angle": [20.0 + 0.5 * k for k in range(count)]}
    local, client = cluster(1)
    try:
        client.submit(sum, [1]).result()  # the worker is up
        timed_sweep(base, {"launch.angle": [19.0]}, client)  # warm: pynet and the extension imported there
        with tempfile.TemporaryDirectory(prefix="pynet-bench-loop-") as folder:
            started, before = time.perf_counter(), load()
            for angle in grid["launch.angle"]:
                changes = {"launch.angle": angle}
                path = Path(folder) / run_file(changes)
                apply_changes(base, changes).run(path, overwrite=True).close()
                with pynet.open_dataset(path) as ds:
                    ds.pynet.summary()
            direct = time.perf_counter() - started
        before_sweep = load()
        swept, result = timed_sweep(base, grid, client, with_result=True)
    finally:
        client.close()
        local.close()
    per_task = (swept - direct) / count
    rows.append({"measure": "per-task overhead", "workers": 1, "tasks": count, "wall_s": swept,
                 "reference_s": direct, "value": per_task, "unit": "s/task", "load_1min": (before + before_sweep) / 2})
    print(f"{'per-task overhead':<22s} {count:>3d} runs: loop {direct:7.3f} s, sweep {swept:7.3f} s "
          f"-> {1e3 * per_task:6.1f} ms/task (run {1e3 * direct / count:5.1f} ms)   load {before:.2f}")
    # the same within the sweep alone (immune to a change of load between the loop and the sweep):
    # its wall time less the time its tasks spent building and running their cases
    inside = float(result.wall_time_s.sum())
    per_task = (swept - inside) / count
    rows.append({"measure": "per-task overhead (in-sweep)", "workers": 1, "tasks": count, "wall_s": swept,
                 "reference_s": inside, "value": per_task, "unit": "s/task", "load_1min": before_sweep})
    print(f"{'  within the sweep':<22s} {count:>3d} runs: tasks' run time {inside:7.3f} s of {swept:7.3f} s "
          f"-> {1e3 * per_task:6.1f} ms/task (indexes, scheduling, shipping)   load {before_sweep:.2f}")


def startup(rows):
    for workers in (1, 2):
        before = load()
        started = time.perf_counter()
        local, client = cluster(workers)
        client.submit(sum, [1]).result()
        wall = time.perf_counter() - started
        client.close()
        local.close()
        rows.append({"measure": "cluster start-up", "workers": workers, "tasks": 0, "wall_s": wall,
                     "reference_s": float("nan"), "value": wall, "unit": "s", "load_1min": before})
        print(f"{'cluster start-up':<22s} {workers} worker(s): {wall:6.2f} s   load {before:.2f}")


def speedup(rows, repeat, count=8):
    grid = {"angle": [18.0 + 2.0 * k for k in range(count)]}
    walls = {1: [], 2: []}
    for _ in range(repeat):
        for workers in (1, 2):
            local, client = cluster(workers)
            try:
                client.wait_for_workers(workers)
                timed_sweep(tiny_case(), {"launch.angle": [19.0 + k for k in range(workers)]}, client)  # warm
                before = load()
                wall = timed_sweep(medium_case, grid, client)
            finally:
                client.close()
                local.close()
            walls[workers].append(wall)
            rows.append({"measure": "sweep wall time", "workers": workers, "tasks": count, "wall_s": wall,
                         "reference_s": float("nan"), "value": wall, "unit": "s", "load_1min": before})
            print(f"{'sweep wall time':<22s} {workers} worker(s), {count} runs: {wall:7.2f} s "
                  f"({wall / count:5.2f} s/run)   load {before:.2f}")
    ratios = [one / two for one, two in zip(walls[1], walls[2])]
    best = min(walls[1]) / min(walls[2])
    rows.append({"measure": "speed-up 1 -> 2 workers", "workers": 2, "tasks": count, "wall_s": min(walls[2]),
                 "reference_s": min(walls[1]), "value": best, "unit": "x", "load_1min": load()})
    print(f"{'speed-up 1 -> 2':<22s} per round {', '.join(f'{r:.2f}' for r in ratios)}; "
          f"best wall times {min(walls[1]):.2f} / {min(walls[2]):.2f} s = {best:.2f}x")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=2, help="rounds of the speed-up measure (default 2)")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder")
    args = parser.parse_args(argv)
    print(f"pynet {pynet.__version__}, {os.cpu_count()} cores, load {os.getloadavg()}")
    rows = []
    overhead(rows)
    startup(rows)
    speedup(rows, args.repeat)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "sweep_speedup.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "sweep_speedup.json").write_text(json.dumps({"cores": os.cpu_count(), "rows": rows}, indent=1))
    print(f"wrote {out / 'sweep_speedup.csv'} and {out / 'sweep_speedup.json'}")


if __name__ == "__main__":
    main()
