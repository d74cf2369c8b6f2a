#!/usr/bin/env python3
"""The whole 3 s deployment of bench_core's net, end to end, with each method.

Run from the repository root::

    python3 -P bench/deployment_methods.py            # 99 x 99 nodes, 3 s; ~25 min of CPU (--jobs 2 halves the wall time)
    python3 -P bench/deployment_methods.py --quick    # 25 x 25 nodes, 1 s; ~1 min
    python3 -P bench/deployment_methods.py --methods verlet dopri5-1e-4
    python3 -P bench/deployment_methods.py --case cases/traction_4.nml --t-end 1 --methods verlet-0.45 dopri5-1e-4

bench_core's deployment (bench/README.md item 3: the net stowed at 0.1 of its
size, 4 corner bullets of 1.5 kg fired outward at 15 m/s, 25 deg off the
downward axis, ground scene with air) is run over [0, t_end] with every
method, each in a process of its own at one core thread, and never
extrapolated: a run that exceeds its CPU budget (``--budget``, by default only
DOP853's and ROS2's) is stopped at the record where it ran out and labelled with the time
it reached. Per run:

- accepted and rejected steps, RHS evaluations, process CPU time
  (``time.process_time`` around each ``Session.advance``, one record at a
  time), and CPU per simulated second by window (0-0.5, 0.5-1, 1-2, 2-3 s
  in the full mode: the cost grows as the tethers go taut);
- the energy budget's closure (``pynet.energy_budget``) at the end and its
  largest value over the records, with the core's warning;
- the **floor**: the CPU of one right-hand side, ``Session.rhs(t, y,
  repeat=R)`` at the run's own recorded states (the median of 3 timings at
  each window's first and last record, averaged over the two ends), in the
  same process right after the run. ``floor x RHS`` = sum over windows of
  the window's RHS evaluations x its RHS cost: what the run would cost if
  the integrator, the output and everything but the RHS were free. The
  ratio CPU / (floor x RHS) is the distance from that floor (issue 16's
  target: <= 1.3). For Verlet, one RHS a step, this is steps x the floor's
  cost per step; for an adaptive method it counts every stage.

``--case NML --t-end T`` runs a case file over [0, T] instead (a window of
it when T is shorter than the case: the table says so; never extrapolated).

Writes ``<out>/deployment_methods_<mode>_<UTC>.json`` (machine, every run's
per-record series) and ``.csv`` (the table, one value a row).
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_core  # noqa: E402

#: the methods and settings, by label; budget: CPU seconds after which the run is stopped (None: never)
METHODS = {
    "verlet": dict(method="verlet"),
    "verlet-0.45": dict(method="verlet", safety=0.45),
    "dopri5-1e-4": dict(method="dopri5", rtol=1e-4, atol=1e-4),
    "dopri5-1e-5": dict(method="dopri5", rtol=1e-5, atol=1e-5),
    "dop853-1e-4": dict(method="dop853", rtol=1e-4, atol=1e-4),
    "rosenbrock-1e-3": dict(method="rosenbrock", rtol=1e-3, atol=1e-3),
}
#: the methods stopped at the CPU budget: ROS2 costs ~17x Verlet (issue 16) and DOP853 ~4.6x DOPRI5 at 1e-4 here
#: (--quick), so their whole runs would take hours on this machine
BUDGETED = ("dop853-1e-4", "rosenbrock-1e-3")

MODES = {
    "full": dict(bench_mode="full", t_end=3.0, interval=0.1, windows=((0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 3.0)),
                 budget_s=200.0, rhs_target_s=0.2),
    "quick": dict(bench_mode="quick", t_end=1.0, interval=0.05, windows=((0.0, 0.25), (0.25, 0.5), (0.5, 1.0)),
                  budget_s=20.0, rhs_target_s=0.05),
}


def state_at(ds, k: int, size: int) -> np.ndarray:
    """The core's state at record k: positions, velocities, zero quadratures."""
    y = np.zeros(size)
    n3 = ds.position.isel(time=k).size
    y[:n3] = ds.position.isel(time=k).values.ravel()
    y[n3:2 * n3] = ds.velocity.isel(time=k).values.ravel()
    return y


def rhs_cpu(session, t: float, y: np.ndarray, target_s: float) -> float:
    """CPU seconds of one RHS at (t, y): median of 3 timings of R evaluations."""
    session.rhs(t, y)  # warm-up
    count = 1
    while True:
        _, cpu, _ = bench_core.timed(lambda: session.rhs(t, y, repeat=count))
        if cpu > 0.02 or count >= 4096:
            break
        count *= 4
    count = max(1, round(count * target_s / max(cpu, 1e-9)))
    times = [bench_core.timed(lambda: session.rhs(t, y, repeat=count))[1] / count for _ in range(3)]
    return float(np.median(times))


def case_mode(path: str, t_end: float) -> dict:
    """The mode of a run of a case file over [0, t_end]: its windows cut at t_end."""
    windows = tuple((a, min(b, t_end)) for a, b in ((0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0),
                                                     (4.0, 5.0), (5.0, 6.0)) if a < t_end)
    return dict(case=path, t_end=t_end, interval=0.1 if t_end >= 1.0 else t_end / 5, windows=windows,
                budget_s=MODES["full"]["budget_s"], rhs_target_s=0.2)


def worker(label: str, mode_name: str, budget_s: float | None, mode: dict | None = None) -> dict:
    """One whole run in this process at one core thread, then the floor at its states."""
    pynet = bench_core.import_pynet()
    pynet.threads(1)
    mode = MODES[mode_name] if mode is None else mode
    solver = pynet.Solver(**METHODS[label])
    output = pynet.Output(t_end=mode["t_end"], interval=mode["interval"], write_tension=False, write_velocity=True)
    if mode.get("case"):
        base = pynet.Case.from_namelist(mode["case"])
    else:
        base = bench_core.deployment_case(pynet, bench_core.MODES[mode["bench_mode"]])
    case = base.replace(solver=solver, output=output)
    records = []
    stopped = None
    with tempfile.TemporaryDirectory(prefix="pynet-methods-") as tmp:
        path = Path(tmp) / "run.nc"
        wall0 = time.perf_counter()
        cpu_total = 0.0
        with case.session(tmp, path) as session:
            done = False
            while not done:
                cpu0 = time.process_time()
                done = session.advance(1)
                cpu = time.process_time() - cpu0
                cpu_total += cpu
                n_done, n_all, t = session.progress()
                # the record's own time (the integrator's t may be a step past it)
                t_record = round(t / mode["interval"]) * mode["interval"]
                records.append({"t": t, "t_record": t_record, "cpu_s": cpu, **session.statistics()})
                if not done and budget_s is not None and cpu_total > budget_s:
                    stopped = t
                    break
            closure_core, warning = session.energy_closure()
        wall = time.perf_counter() - wall0
        ds = pynet.open_dataset(path).load()
        ds.close()
        budget = pynet.energy_budget(ds)
        in_play = float((ds.energy_kinetic + ds.energy_elastic).max())
        closure_series = (budget.closure / in_play).values
        # the floor, at this run's own states (record 0 is t = 0)
        floor_case = case.replace(output=pynet.Output(t_end=mode["t_end"], interval=mode["interval"],
                                                      write_tension=False))
        with floor_case.session(tmp, Path(tmp) / "floor.nc") as fs:
            size = fs.state_size()
            times = ds.time.values.astype(float)
            if np.issubdtype(ds.time.dtype, np.timedelta64):
                times = ds.time.values / np.timedelta64(1, "s")
            floor_at = {}

            def floor(t_want):
                k = int(np.argmin(np.abs(times - t_want)))
                if k not in floor_at:
                    floor_at[k] = rhs_cpu(fs, float(times[k]), state_at(ds, k, size), mode["rhs_target_s"])
                return floor_at[k]

            floors = {}
            for a, b in mode["windows"]:
                reached = [r["t_record"] for r in records if r["t_record"] <= b + 1e-9]
                if reached and reached[-1] > a + 1e-9:
                    floors[(a, b)] = 0.5 * (floor(a) + floor(reached[-1]))
            windows = window_stats(records, mode["windows"], floors)
    last = records[-1]
    floor_total = sum(w["floor_cpu_s"] for w in windows)
    return {"label": label, "solver": METHODS[label], "t_reached": last["t"], "stopped_at": stopped,
            "budget_s": budget_s, "steps_accepted": last["steps_accepted"],
            "steps_rejected": last["steps_rejected"], "rhs_evaluations": last["rhs_evaluations"],
            "cpu_s": cpu_total, "wall_s": wall, "windows": windows, "floor_cpu_s": floor_total,
            "ratio_to_floor": cpu_total / floor_total if floor_total > 0 else None,
            "closure_end": float(closure_series[-1]), "closure_max": float(np.nanmax(np.abs(closure_series))),
            "closure_core": closure_core, "warning": warning,
            "closure_series": [[float(t), float(c)] for t, c in zip(times, closure_series)],
            "records": records, "n_node": case.mesh.n_node, "n_element": case.mesh.n_element,
            "loadavg_end": list(os.getloadavg())}


def window_stats(records: list[dict], windows, floors: dict) -> list[dict]:
    """Steps, RHS, CPU and the floor of each window, from the per-record
    counters (a record belongs to the window its own time ends or lies in)."""
    out = []
    for a, b in windows:
        if (a, b) not in floors:
            continue
        t_of = [r.get("t_record", r["t"]) for r in records]
        inside = [r for r, t in zip(records, t_of) if a + 1e-9 < t <= b + 1e-9]
        if not inside:
            continue
        before = [r for r, t in zip(records, t_of) if t <= a + 1e-9]
        base = before[-1] if before else {"steps_accepted": 0, "steps_rejected": 0, "rhs_evaluations": 0}
        last = inside[-1]
        reached = last.get("t_record", last["t"])
        rhs_here = last["rhs_evaluations"] - base["rhs_evaluations"]
        cpu_here = sum(r["cpu_s"] for r in inside)
        per_rhs = floors[(a, b)]
        out.append({"window": [a, b], "reached": reached,
                    "steps": last["steps_accepted"] - base["steps_accepted"],
                    "rejected": last["steps_rejected"] - base["steps_rejected"],
                    "rhs": rhs_here, "cpu_s": cpu_here, "cpu_per_sim_s": cpu_here / (reached - a),
                    "rhs_floor_s": per_rhs, "floor_cpu_s": rhs_here * per_rhs})
    return out


def _worker_job(job):
    return worker(*job)


def format_table(mode_name, mode, info, runs) -> str:
    what = f"the case {mode['case']}" if mode.get("case") else "bench_core's launch"
    lines = [f"deployment_methods {mode_name}: {runs[0]['n_node']} nodes, {runs[0]['n_element']} elements, "
             f"{what} over [0, {mode['t_end']:g}] s, 1 core thread per run, process CPU time",
             f"CPU {info['cpu_model']}, load {info['loadavg_start']} -> {info.get('loadavg_end')}", ""]
    wnames = [f"{a:g}-{b:g}" for a, b in mode["windows"]]
    head = (f"{'method':<16} {'t reached':>9} {'steps':>9} {'rej':>6} {'RHS':>9} {'CPU s':>8} "
            + " ".join(f"{'CPU/s ' + w:>12}" for w in wnames)
            + f" {'floor/RHS ms':>12} {'CPU/floor':>9} {'closure end':>11} {'max':>9}")
    lines.append(head)
    for r in runs:
        by = {tuple(w["window"]): w for w in r["windows"]}
        cells = []
        for a, b in mode["windows"]:
            w = by.get((a, b))
            cells.append(f"{w['cpu_per_sim_s']:12.1f}" if w else f"{'-':>12}")
        per_rhs = r["floor_cpu_s"] / r["rhs_evaluations"] * 1e3 if r["rhs_evaluations"] else float("nan")
        t_lab = f"{r['t_reached']:.2f}" + ("*" if r["stopped_at"] is not None else "")
        lines.append(f"{r['label']:<16} {t_lab:>9} {r['steps_accepted']:9d} {r['steps_rejected']:6d} "
                     f"{r['rhs_evaluations']:9d} {r['cpu_s']:8.1f} " + " ".join(cells)
                     + f" {per_rhs:12.3f} {r['ratio_to_floor']:9.2f} {r['closure_end']:11.2e} "
                     f"{r['closure_max']:9.2e}")
    if any(r["stopped_at"] is not None for r in runs):
        lines.append("* stopped at its CPU budget (--budget): a shorter run, not extrapolated")
    for r in runs:
        if r["warning"]:
            lines.append(f"{r['label']}: {r['warning']}")
    lines.append("CPU/s = CPU per simulated second in the window; floor/RHS = one Session.rhs at the run's "
                 "states (mean over the run); CPU/floor = CPU / sum(window RHS x window floor)")
    return "\n".join(lines)


def table_rows(runs) -> list[dict]:
    rows = []
    for r in runs:
        def add(name, value, unit, note=""):
            rows.append({"method": r["label"], "name": name, "value": value, "unit": unit, "note": note})
        add("t_reached", r["t_reached"], "s", "stopped at its CPU budget" if r["stopped_at"] is not None else "")
        add("steps_accepted", r["steps_accepted"], "1")
        add("steps_rejected", r["steps_rejected"], "1")
        add("rhs_evaluations", r["rhs_evaluations"], "1")
        add("cpu", r["cpu_s"], "s")
        for w in r["windows"]:
            add(f"cpu_per_sim_s_{w['window'][0]:g}-{w['window'][1]:g}", w["cpu_per_sim_s"], "s/s",
                f"reached {w['reached']:g}")
        add("floor_cpu", r["floor_cpu_s"], "s", "sum over windows of RHS x Session.rhs CPU")
        add("cpu_over_floor", r["ratio_to_floor"], "1")
        add("closure_end", r["closure_end"], "1")
        add("closure_max", r["closure_max"], "1")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="25 x 25 nodes, 1 s")
    parser.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    parser.add_argument("--jobs", type=int, default=1,
                        help="runs at once, one process each (CPU time is per process; default 1)")
    parser.add_argument("--budget", type=float, default=None,
                        help="CPU seconds after which a budgeted method (DOP853, ROS2) is stopped "
                             "(default: 200 full, 20 quick)")
    parser.add_argument("--budget-all", action="store_true", help="apply the budget to every method")
    parser.add_argument("--case", default=None,
                        help="a namelist (cases/*.nml) to run instead of bench_core's launch, with --t-end")
    parser.add_argument("--t-end", type=float, default=None,
                        help="with --case: the end of the run [s] (a window of the case, labelled as such)")
    parser.add_argument("--collect", nargs="+", default=None, metavar="JSON",
                        help="print the table of runs saved earlier (the per-run ..._<method>.json files) and exit")
    parser.add_argument("--out", default=str(HERE / "results"))
    args = parser.parse_args(argv)
    if args.collect:
        runs = [json.loads(Path(f).read_text()) for f in args.collect]
        runs.sort(key=lambda r: list(METHODS).index(r["label"]))
        mode = MODES["quick" if args.quick else "full"]
        for r in runs:
            # runs saved before the records carried their own time: a record's time is the
            # nearest multiple of the interval (the integrator's t may be a step past it)
            for rec in r["records"]:
                rec["t_record"] = round(rec["t"] / mode["interval"]) * mode["interval"]
            saved = {tuple(w["window"]): w["rhs_floor_s"] for w in r["windows"]}
            floors, last_floor = {}, None
            for w in map(tuple, mode["windows"]):
                last_floor = saved.get(w, last_floor)  # a window saved under the old attribution: its neighbour's
                if last_floor is not None:
                    floors[w] = last_floor
            r["windows"] = window_stats(r["records"], mode["windows"], floors)
            r["floor_cpu_s"] = sum(w["floor_cpu_s"] for w in r["windows"])
            r["ratio_to_floor"] = r["cpu_s"] / r["floor_cpu_s"]
        info = {"cpu_model": "(see each run's file)", "loadavg_start": "-", "loadavg_end": "-"}
        print(format_table("collected", mode, info, runs))
        return 0
    mode_name = "quick" if args.quick else "full"
    mode = MODES[mode_name]
    if args.case:
        mode_name = "case_" + Path(args.case).stem
        mode = case_mode(str(Path(args.case).resolve()), args.t_end or 1.0)
    budget = mode["budget_s"] if args.budget is None else args.budget
    pynet = bench_core.import_pynet()
    info = bench_core.machine_info(pynet)
    print(f"deployment_methods {mode_name}: {args.methods}, {args.jobs} job(s), load {info['loadavg_start']}",
          flush=True)
    jobs = [(label, mode_name, budget if (args.budget_all or label in BUDGETED) else None, mode)
            for label in args.methods]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    stem = out / f"deployment_methods_{mode_name}_{stamp}"
    context = multiprocessing.get_context("spawn")
    runs = []
    with context.Pool(args.jobs, maxtasksperchild=1) as pool:
        # each run is saved as it ends (a long run's result survives a later interruption)
        for r in pool.imap_unordered(_worker_job, jobs):
            print(f"  {r['label']}: t {r['t_reached']:.3g} s, {r['steps_accepted']} steps, {r['cpu_s']:.1f} s CPU, "
                  f"closure {r['closure_end']:.2e}, load {os.getloadavg()[0]:.2f}", flush=True)
            Path(f"{stem}_{r['label']}.json").write_text(json.dumps(bench_core.jsonable(r), indent=1) + "\n")
            runs.append(r)
    runs.sort(key=lambda r: list(METHODS).index(r["label"]))
    info["loadavg_end"] = list(os.getloadavg())
    table = format_table(mode_name, mode, info, runs)
    print()
    print(table)
    record = {"benchmark": "deployment_methods", "mode": mode_name, "utc": stamp, "argv": sys.argv,
              "config": mode, "methods": {k: METHODS[k] for k in args.methods}, "machine": info,
              "runs": runs, "table_text": table}
    bench_core.write_results(stem, record, [{"mode": mode_name, **row} for row in table_rows(runs)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
