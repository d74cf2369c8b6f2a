#!/usr/bin/env python3
"""What self-contact and the crossing detector cost, against the right-hand side.

Run from the repository root::

    python3 -P bench/contact_cost.py            # bench_core's 99 x 99 net, ~6 min
    python3 -P bench/contact_cost.py --quick    # 25 x 25 nodes, ~1 min

Issue 17 point 8: at 10^4 nodes, contact detection and forces should cost at
most 1x the RHS on an open net. On bench_core's net (9,801 nodes, 19,404
elements), in three states:

- ``open``: bench_core's stretched flat net (2 mm out-of-plane jitter, random
  velocities, sigma 2 m/s);
- ``stowed``: the net folded in the canister (``pynet.launch.stow``, every
  node free so every element takes part: the hard case), same velocities;
- ``mid``: bench_core's deployment (the net compacted to 0.1, 4 bullets at
  15 m/s), its state after a Verlet run to ``t_mid`` (full: 0.05 s).

For each state, ``bench/contact_cost.f90`` (compiled here against the core's
own contact modules from fortran/core, meson.build's release flags for
-Dcpu=native, one thread) times the parts a run does not report: the
contact pair list's build (broad phase), and the same list by the previous
build (bench/contact_pairs_previous.f90, the hash table of commit 98e3376:
before and after in one run, the lists checked identical), the rebuild
check, the forces of the listed pairs (narrow phase + gather), the crossing
detector's build (new and previous) and step test; and it reports the pair
lists' sizes and capacities. In the same rounds pynet itself times
``Session.rhs`` (ground scene, one core thread) without and with contact
(list valid: no rebuild), which is the denominator.

The skin sweep (states ``open`` and ``mid``): the driver replays
``sweep_steps`` steps of the state's linear motion x + k dt v, dt the
deployment's Verlet step, for each skin in ``SKINS``: contact
(``contact_model%add_forces``: its rebuild checks, builds and forces) and
the crossing test at that skin fixed, and once the crossing detector with
its own adaptive skin. Per step, net of the replay's own cost (timed
alone): detection + forces amortised, against the RHS.

Then whole runs: bench_core's deployment with Verlet over ``window`` (full:
0.02 s) by ``Case.run``, without contact, with ``&output crossings``, and
with contact (which watches crossings too) at each skin of ``SKINS``: steps
and process CPU time, cost per node-step. One run without contact before
the rounds warms up (the first run of a process costs more).

Every time is process CPU time (``time.process_time``, Fortran ``cpu_time``);
each round runs every measurement once, in the same order; the table gives
medians over rounds, and ratios are medians of the per-round ratios.
Writes ``<out>/contact_cost_<mode>_<UTC>.json`` and ``.csv``.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import datetime  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_core  # noqa: E402
import kernel_floor  # noqa: E402

CORE = HERE.parent / "fortran" / "core"
#: the driver's dependencies in compile order
CORE_SOURCES = ("pynet_kinds.f90", "pynet_threads.f90", "pynet_segments.f90", "pynet_contact_law.f90",
                "pynet_contact_pairs.f90", "pynet_contact_history.f90", "pynet_contact.f90", "pynet_crossings.f90")
#: the previous pair list build, timed beside the current one (bench/, not the core)
PREVIOUS_SOURCE = HERE / "contact_pairs_previous.f90"
STATES = ("open", "stowed", "mid")
#: the skins of the sweep and of the runs with contact [m]: the rebuild interval against the list size
SKINS = (2.0e-3, 5.0e-3, 1.0e-2, 2.0e-2, 5.0e-2)
SWEEP_STATES = ("open", "mid")
RUNS = ("off", "crossings") + tuple(f"contact_{skin * 1e3:g}mm" for skin in SKINS)
DRIVER_PARTS = ("build", "build_previous", "check", "forces", "cross_build", "cross_build_previous", "cross_step")
#: the schema's contact defaults (pynet/schema.py): stiffness 1e6 N/m, skin 2 mm, no damping
CONTACT = dict(stiffness=1.0e6, damping=0.0, skin=2.0e-3)
MODES = {"full": dict(bench_mode="full", t_mid=0.05, window=0.02, rounds=3, driver_target_s=0.1,
                      rhs_target_s=0.1, sweep_steps=400),
         "quick": dict(bench_mode="quick", t_mid=0.05, window=0.02, rounds=3, driver_target_s=0.03,
                       rhs_target_s=0.03, sweep_steps=400)}


def build_driver(workdir: Path) -> Path:
    exe = workdir / "contact_cost"
    sources = [str(CORE / name) for name in CORE_SOURCES] + [str(PREVIOUS_SOURCE), str(HERE / "contact_cost.f90")]
    subprocess.run(["gfortran", *kernel_floor.FLAGS, *sources, "-o", str(exe)], check=True, cwd=workdir)
    return exe


def write_state(path: Path, mesh, x, v, thickness: float, dt: float) -> None:
    """The driver's input: sizes, law and step, element ends (1-based), positions, velocities.
    numpy's (n, 3) C order is Fortran's (3, n)."""
    with path.open("wb") as handle:
        np.array([mesh.n_node, mesh.n_element], np.int32).tofile(handle)
        np.array([thickness, CONTACT["skin"], CONTACT["stiffness"], CONTACT["damping"], dt]).tofile(handle)
        np.ascontiguousarray(mesh.element_nodes + 1, dtype=np.int32).tofile(handle)
        np.ascontiguousarray(x, dtype=np.float64).tofile(handle)
        np.ascontiguousarray(v, dtype=np.float64).tofile(handle)


def run_driver(exe: Path, state: Path, target_s: float, sweep_steps: int = 0) -> dict:
    args = [str(exe), str(state), str(target_s)]
    if sweep_steps:
        args += [str(sweep_steps), ",".join(f"{skin:g}" for skin in SKINS)]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    result = {"time_s": {}, "sweep": {}}
    for line in out.splitlines():
        name, *values = line.split()
        if name == "sweep":
            kind = values[0] if values[0] in ("base", "cross_adaptive") else f"{values[0]}_{float(values[1]) * 1e3:g}mm"
            result["sweep"][kind] = dict(skin_m=float(values[1]), s_per_step=float(values[2]), builds=int(values[3]),
                                         pairs=int(values[4]), steps=int(values[5]))
        elif name == "time":
            result["time_s"][values[0]] = float(values[1])
        elif name == "pairs":
            result.update(pairs=int(values[0]), capacity=int(values[1]), first_capacity=int(values[2]))
        elif name == "cross_pairs":
            result.update(cross_pairs=int(values[0]), cross_capacity=int(values[1]),
                          cross_crossings=int(values[2]), cross_skin_m=float(values[3]))
        elif name in ("same", "cross_same"):
            result[name] = values[0] == "1"
        elif name == "force_norm":
            result["force_norm"] = float(values[0])
    return result


def cpu_timed(fn):
    cpu0 = time.process_time()
    result = fn()
    return time.process_time() - cpu0, result


def states(pynet, mode: dict, bench_mode: dict, workdir: Path) -> dict:
    """{name: (mesh, x (n, 3), v (n, 3), step [s])} of the three states."""
    rng = np.random.default_rng(20240601)
    mesh = bench_core.make_net(pynet, bench_mode)
    n = mesh.n_node
    y = bench_core.stretched_state(mesh, rng)
    x_open, v_open = y[:3 * n].reshape(n, 3), y[3 * n:6 * n].reshape(n, 3)
    stowed = pynet.launch.stow(mesh)
    case = bench_core.window_case(pynet, bench_mode, mode["t_mid"], pynet.Solver(method="verlet"))
    pynet.threads(1)
    ds = case.run(progress=False)
    if ds.attrs.get("status") != "completed":
        raise SystemExit(f"contact_cost: the mid-deployment run {ds.attrs.get('status')}")
    # the driver's crossing step: the deployment's own Verlet step
    step = mode["t_mid"] / int(ds.attrs["steps_accepted"])
    return {"open": (mesh, x_open, v_open, step), "stowed": (mesh, stowed, v_open, step),
            "mid": (case.mesh, ds.position.values[-1], ds.velocity.values[-1], step)}


def rhs_sessions(pynet, mesh, x, v, workdir: Path, name: str, target_s: float) -> dict:
    """Session.rhs timers without and with contact at (x, v): {label: (call, count)}."""
    out = {}
    for label, contact in (("rhs", None), ("rhs_contact", pynet.Contact(enabled=True, **CONTACT))):
        case = pynet.Case(mesh=mesh, scene=pynet.Scene(kind="ground"), contact=contact,
                          output=pynet.Output(t_end=0.01, interval=0.01))
        session = case.session(workdir / f"{name}_{label}")
        y = np.concatenate([x.ravel(), v.ravel(), np.zeros(session.state_size() - 6 * mesh.n_node)])
        session.rhs(0.0, y)   # builds the pair list: the timed calls reuse it
        count = bench_core.calibrate(lambda s=session, y=y: s.rhs(0.0, y, repeat=1), target_s)
        out[label] = (session, y, count)
    return out


def run_window(pynet, case) -> dict:
    cpu, ds = cpu_timed(lambda: case.run(progress=False))
    if ds.attrs.get("status") != "completed":
        raise SystemExit(f"contact_cost: run {ds.attrs.get('status')}: {ds.attrs.get('status_message')}")
    steps = int(ds.attrs["steps_accepted"])
    return {"cpu_s": cpu, "steps_accepted": steps, "steps_rejected": int(ds.attrs["steps_rejected"]),
            "rhs_evaluations": int(ds.attrs["rhs_evaluations"]),
            "ns_per_node_step": cpu / (steps * case.mesh.n_node) * 1e9}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="25 x 25 nodes")
    parser.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 3)")
    parser.add_argument("--out", default=str(HERE / "results"), help="results folder (default bench/results/)")
    args = parser.parse_args(argv)
    mode_name = "quick" if args.quick else "full"
    mode = dict(MODES[mode_name])
    if args.rounds:
        mode["rounds"] = args.rounds
    pynet = bench_core.import_pynet()
    info = bench_core.machine_info(pynet)
    print(f"contact_cost ({mode_name}) | {info['cpu_model']} | load average {info['loadavg_start']}", flush=True)
    bench_mode = bench_core.MODES[mode["bench_mode"]]
    pynet.threads(1)
    window = bench_core.window_case(pynet, bench_mode, mode["window"], pynet.Solver(method="verlet"))
    runs = {"off": window,
            "crossings": window.replace(output=dataclasses.replace(window.output, crossings=True))}
    for skin, run in zip(SKINS, RUNS[2:]):
        runs[run] = window.replace(contact=pynet.Contact(enabled=True, **dict(CONTACT, skin=skin)))
    raw = {"driver": {s: [] for s in STATES}, "rhs": {s: [] for s in STATES}, "runs": {r: [] for r in RUNS},
           "loadavg": []}
    with tempfile.TemporaryDirectory(prefix="pynet-contact-") as tmp:
        workdir = Path(tmp)
        exe = build_driver(workdir)
        cases = states(pynet, mode, bench_mode, workdir)
        thickness = float(cases["open"][0].diameter.max())   # the schema's thickness 0: the tether diameter
        sessions = {}
        for name, (mesh, x, v, step) in cases.items():
            write_state(workdir / f"{name}.bin", mesh, x, v, thickness, step)
            sessions[name] = rhs_sessions(pynet, mesh, x, v, workdir, name, mode["rhs_target_s"])
        run_window(pynet, runs["off"])   # warm-up, not counted
        for round_ in range(mode["rounds"]):
            for name in STATES:
                raw["driver"][name].append(run_driver(exe, workdir / f"{name}.bin", mode["driver_target_s"],
                                                      mode["sweep_steps"] if name in SWEEP_STATES else 0))
                timing = {}
                for label, (session, y, count) in sessions[name].items():
                    cpu, _ = cpu_timed(lambda: session.rhs(0.0, y, repeat=count))
                    timing[label] = cpu / count
                raw["rhs"][name].append(timing)
            for run in RUNS:
                raw["runs"][run].append(run_window(pynet, runs[run]))
            raw["loadavg"].append(list(os.getloadavg()))
            print(f"  round {round_ + 1}/{mode['rounds']} done, load average {raw['loadavg'][-1]}", flush=True)
        for pair in sessions.values():
            for session, _, _ in pair.values():
                session.close()

    med = bench_core.median
    rows = []

    def row(section, name, value, unit, note=""):
        rows.append({"mode": mode_name, "section": section, "name": name, "value": value, "unit": unit,
                     "note": note})

    n, m = cases["open"][0].n_node, cases["open"][0].n_element
    lines = [f"contact cost ({mode_name}): {n} nodes, {m} elements, 1 thread, process CPU time, "
             f"medians of {mode['rounds']} rounds | {info['cpu_model']}",
             f"load average at start {info['loadavg_start']}, after each round {raw['loadavg']}",
             f"contact: thickness {thickness:.3g} m (the tether diameter), skin {CONTACT['skin']:.3g} m, "
             f"stiffness {CONTACT['stiffness']:.3g} N/m", "",
             "per state: us per call, and x RHS (per-round ratios, median)",
             f"{'state':<7} {'RHS':>8} {'build':>9} {'x':>7} {'check':>7} {'x':>5} {'forces':>8} {'x':>5} "
             f"{'pynet+c':>8} {'x':>5} {'xbuild':>9} {'x':>7} {'xstep':>7} {'x':>5} "
             f"{'pairs':>7} {'cap':>7} {'xpairs':>7}"]
    for name in STATES:
        d, r = raw["driver"][name], raw["rhs"][name]
        rhs = med([t["rhs"] for t in r])
        ratio = {part: med([dd["time_s"][part] / t["rhs"] for dd, t in zip(d, r)]) for part in DRIVER_PARTS}
        us = {part: med([dd["time_s"][part] for dd in d]) * 1e6 for part in DRIVER_PARTS}
        extra = med([(t["rhs_contact"] - t["rhs"]) * 1e6 for t in r])
        extra_ratio = med([(t["rhs_contact"] - t["rhs"]) / t["rhs"] for t in r])
        last = d[-1]
        lines.append(f"{name:<7} {rhs * 1e6:8.1f} {us['build']:9.1f} {ratio['build']:7.2f} {us['check']:7.1f} "
                     f"{ratio['check']:5.2f} {us['forces']:8.1f} {ratio['forces']:5.2f} {extra:8.1f} "
                     f"{extra_ratio:5.2f} {us['cross_build']:9.1f} {ratio['cross_build']:7.2f} "
                     f"{us['cross_step']:7.1f} {ratio['cross_step']:5.2f} {last['pairs']:7d} "
                     f"{last['capacity']:7d} {last['cross_pairs']:7d}")
        row(name, "rhs_us", rhs * 1e6, "us", "Session.rhs, ground scene, no contact")
        for part in DRIVER_PARTS:
            row(name, f"{part}_us", us[part], "us", "contact_cost.f90")
            row(name, f"{part}_over_rhs", ratio[part], "-", "median of per-round ratios")
        row(name, "pynet_contact_extra_us", extra, "us", "Session.rhs with contact - without, list valid")
        row(name, "pynet_contact_extra_over_rhs", extra_ratio, "-", "")
        row(name, "pairs", last["pairs"], "-", "contact list (reach = thickness)")
        row(name, "capacity", last["capacity"], "-", f"first capacity {last['first_capacity']}")
        row(name, "cross_pairs", last["cross_pairs"], "-", f"crossing list, skin {last['cross_skin_m']:.3g} m")
        row(name, "cross_capacity", last["cross_capacity"], "-", "")
    lines += ["", "RHS: Session.rhs without contact; build: contact pair list; check: needs_rebuild; forces: "
              "add_forces with the list valid; pynet+c: Session.rhs with contact minus without; xbuild, xstep: "
              "the crossing detector's build and step test; pairs, cap: contact list size and capacity; "
              "xpairs: crossing list size", ""]
    lines.append("builds before -> after (previous: bench/contact_pairs_previous.f90, same run): us per call, x RHS, "
                 "speed-up (median of per-round ratios), lists identical")
    lines.append(f"{'state':<7} {'previous':>9} {'x':>6} {'build':>8} {'x':>6} {'gain':>6} {'xprev':>9} {'x':>6} "
                 f"{'xbuild':>8} {'x':>6} {'gain':>6} {'same':>5}")
    for name in STATES:
        d, r = raw["driver"][name], raw["rhs"][name]
        us = {part: med([dd["time_s"][part] for dd in d]) * 1e6 for part in DRIVER_PARTS}
        ratio = {part: med([dd["time_s"][part] / t["rhs"] for dd, t in zip(d, r)]) for part in DRIVER_PARTS}
        gain = med([dd["time_s"]["build_previous"] / dd["time_s"]["build"] for dd in d])
        cross_gain = med([dd["time_s"]["cross_build_previous"] / dd["time_s"]["cross_build"] for dd in d])
        same = all(dd["same"] and dd["cross_same"] for dd in d)
        lines.append(f"{name:<7} {us['build_previous']:9.1f} {ratio['build_previous']:6.1f} {us['build']:8.1f} "
                     f"{ratio['build']:6.2f} {gain:6.1f} {us['cross_build_previous']:9.1f} "
                     f"{ratio['cross_build_previous']:6.1f} {us['cross_build']:8.1f} {ratio['cross_build']:6.2f} "
                     f"{cross_gain:6.1f} {str(same):>5}")
        row(name, "build_gain", gain, "-", "previous build / build, median of per-round ratios")
        row(name, "cross_build_gain", cross_gain, "-", "")
        row(name, "lists_identical", int(same), "-", "previous and current build, every round")
    lines += ["", f"skin sweep: {mode['sweep_steps']} steps of linear motion per skin, us per step net of the "
              "replay (median), x RHS (per-round ratios), builds, pairs at the end"]
    lines.append(f"{'state':<7} {'what':<16} {'skin mm':>7} {'us/step':>9} {'x RHS':>6} {'builds':>6} {'pairs':>8}")
    for name in SWEEP_STATES:
        d, r = raw["driver"][name], raw["rhs"][name]
        kinds = [f"contact_{skin * 1e3:g}mm" for skin in SKINS] + [f"cross_{skin * 1e3:g}mm" for skin in SKINS] \
            + ["cross_adaptive"]
        for kind in kinds:
            net = [dd["sweep"][kind]["s_per_step"] - dd["sweep"]["base"]["s_per_step"] for dd in d]
            over = med([x / t["rhs"] for x, t in zip(net, r)])
            last = d[-1]["sweep"][kind]
            what, _, _ = kind.partition("_") if kind != "cross_adaptive" else (kind, "", "")
            lines.append(f"{name:<7} {what:<16} {last['skin_m'] * 1e3:7.3g} {med(net) * 1e6:9.1f} {over:6.2f} "
                         f"{last['builds']:6d} {last['pairs']:8d}" + ("" if last["steps"] == mode["sweep_steps"]
                                                                   else f"  (stopped after {last['steps']} steps)"))
            row(name, f"sweep_{kind}_us_per_step", med(net) * 1e6, "us", f"skin {last['skin_m']:.3g} m")
            row(name, f"sweep_{kind}_over_rhs", over, "-", f"builds {last['builds']}, pairs {last['pairs']}")
    lines.append("")
    off = raw["runs"]["off"]
    lines.append(f"Verlet window {mode['window']} s (bench_core's deployment, ground, 1 thread):")
    lines.append(f"{'run':<14} {'steps':>6} {'rejected':>8} {'CPU s':>8} {'ns/node-step':>12} {'x off':>6}")
    for run in RUNS:
        rs = raw["runs"][run]
        cpu = med([x["cpu_s"] for x in rs])
        over = med([x["cpu_s"] / o["cpu_s"] for x, o in zip(rs, off)])
        per = med([x["ns_per_node_step"] for x in rs])
        lines.append(f"{run:<14} {rs[-1]['steps_accepted']:6d} {rs[-1]['steps_rejected']:8d} {cpu:8.2f} "
                     f"{per:12.1f} {over:6.2f}")
        row("verlet", f"{run}_cpu_s", cpu, "s", f"window {mode['window']} s")
        row("verlet", f"{run}_steps", rs[-1]["steps_accepted"], "-", "")
        row("verlet", f"{run}_ns_per_node_step", per, "ns", "")
        row("verlet", f"{run}_over_off", over, "-", "median of per-round ratios")
    print("\n".join(lines))

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    stem = out / f"contact_cost_{mode_name}_{stamp}"
    info["loadavg_end"] = list(os.getloadavg())
    record = {"benchmark": "contact_cost", "mode": mode_name, "utc": stamp, "flags": kernel_floor.FLAGS,
              "machine": info, "config": mode, "contact": dict(CONTACT, thickness=thickness),
              "n_node": n, "n_element": m, "raw": raw, "rows": rows, "table": lines}
    bench_core.write_results(stem, record, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
