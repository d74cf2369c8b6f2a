#!/usr/bin/env python3
"""pynet core benchmark: the right-hand-side kernel and one real deployment.

Run from the repository root::

    python3 -P bench/bench_core.py            # ~10^4-node net, a few minutes at most
    python3 -P bench/bench_core.py --quick    # ~600-node net, seconds

It measures, on one square net (bench/README.md says more):

1. the Fortran right-hand side (``Session.rhs(t, y, repeat=R)``) in the
   vacuum, ground (air on) and orbit scenes: ns per element per evaluation;
2. the same right-hand side in plain numpy (``pynet.testing.reference.rhs``), its
   agreement with the Fortran and the time ratio numpy/Fortran;
3. a real deployment (4 corner bullets fired outward and down, ground scene)
   run by ``Case.run``: wall time, steps, RHS evaluations, node-steps per
   second, ns per element per RHS inside the run and, against item 1, the
   fraction of the run spent outside the kernel (integrator + output).

The machines are small and shared: every number is the median of repeats,
the repeats of different scenes and implementations are interleaved so that
slow phases of the machine hit all of them alike, and comparisons are ratios
measured in the same run, never thresholds on absolute times. Each timing
also records process CPU time / wall time; well below 1 means the process was
descheduled (another job had the core) and that timing is suspect.

Writes ``<out>/bench_core_<mode>_<UTC time>.json`` (machine, every raw timing,
the table) and ``.csv`` (the table, one value a row).
"""

from __future__ import annotations

import os

# Single-threaded numpy (a fair, reproducible baseline on a 2-core machine):
# must be set before numpy is first imported. OMP_NUM_THREADS is left alone:
# it is the Fortran core's; the benchmark sets the core's threads itself
# (pynet.threads) for each measurement.
for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import csv  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
SCENES = ("vacuum", "ground", "orbit")

#: net and run sizes of the two modes
MODES = {
    # 99 x 99 = 9,801 nodes, 19,404 elements (98 cells per edge); 2 kg = the default case's 1.28 g/m^2
    "full": dict(diameter=56.0, grid=0.4, mass=2.0, t_end=0.1,
                 rhs_repeats=11, rhs_target_s=0.15, deploy_repeats=5, deploy_budget_s=150.0,
                 verlet_t=0.02, verlet_repeats=3, window_t=0.1, window_rtols=(1e-3, 1e-4, 1e-5),
                 window_reference_rtol=1e-7, window_check_rtol=1e-6,
                 scipy_t=0.04, scipy_rtols=(1e-6,), scipy_budget_s=300.0),
    # 25 x 25 nodes, 1,200 elements; same areal density (so the same tether diameter)
    "quick": dict(diameter=14.0, grid=0.4, mass=2.0 * (14.0 / 56.0) ** 2, t_end=0.05,
                  rhs_repeats=7, rhs_target_s=0.04, deploy_repeats=5, deploy_budget_s=20.0,
                  verlet_t=0.02, verlet_repeats=3, window_t=0.1, window_rtols=(1e-3, 1e-4, 1e-5),
                  window_reference_rtol=1e-8, window_check_rtol=1e-7,
                  scipy_t=0.05, scipy_rtols=(1e-6,), scipy_budget_s=60.0),
}
CORNER_MASS = 1.5       # kg, each of the 4 bullets
LAUNCH_SPEED = 15.0     # m/s
LAUNCH_ANGLE = 25.0     # degrees off the downward axis
COMPACTION = 0.1        # in-plane scale of the stowed net about its centre
STRETCH = 1.0e-3        # strain of the stretched net of the RHS state
SPEED_SIGMA = 2.0       # m/s, standard deviation of each random velocity component
Z_SIGMA = 2.0e-3        # m, out-of-plane jitter of the stretched net
RHS_TIME = 0.05         # s, time of the RHS evaluations (moves the orbit scene's reference point)


# --------------------------------------------------------------------------- setup

def import_pynet():
    """Import the installed pynet, with a message that says what to do if it is not there."""
    try:
        import pynet
        import pynet.testing.reference
        import pynet._core  # noqa: F401  (the compiled extension)
    except ImportError as error:
        raise SystemExit(f"bench_core: cannot import pynet ({error}); is it installed? "
                         "Run with python3 -P from the repository root so the source "
                         "folder does not shadow the installed package.")
    return pynet


def machine_info(pynet) -> dict:
    cpu_model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = None
    info = {
        "nproc": affinity if affinity is not None else os.cpu_count(),
        "cpu_count": os.cpu_count(),
        "cpu_model": cpu_model,
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "pynet": pynet.__version__,
        "pynet_path": str(Path(pynet.__file__).parent),
        "threads_env": {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                        "MKL_NUM_THREADS")},
        "loadavg_start": list(os.getloadavg()),
    }
    try:
        head = subprocess.run(["git", "-C", str(HERE.parent), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(HERE.parent), "status", "--porcelain", "--",
                                "fortran", "pynet", "meson.build"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        info["git_commit"] = head or None
        info["git_dirty_core"] = bool(dirty)  # source edited since the commit (install may differ)
    except (OSError, subprocess.SubprocessError):
        info["git_commit"] = None
    return info


def make_net(pynet, mode: dict, corner_mass: float = 0.0):
    return pynet.square_net(diameter=mode["diameter"], grid=mode["grid"], mass=mode["mass"],
                            corner_mass=corner_mass)


def stretched_state(mesh, rng) -> np.ndarray:
    """Flat net stretched by STRETCH about its centre (every tether taut), a
    little out-of-plane jitter, random velocities; Session.rhs's node-major layout
    [positions, velocities, 3 energy quadratures]."""
    centre = mesh.position[mesh.attributes["centre_node"]]
    position = centre + (1.0 + STRETCH) * (mesh.position - centre)
    position[:, 2] += rng.normal(0.0, Z_SIGMA, mesh.n_node)
    velocity = rng.normal(0.0, SPEED_SIGMA, (mesh.n_node, 3))
    return np.concatenate([position.ravel(), velocity.ravel(), [0.0, 0.0, 0.0]])


def reference_model(pynet, mesh, scene, material):
    """The numpy model of the same mesh, material and scene."""
    ref = pynet.testing.reference
    m = mesh.n_element
    pick = lambda value, default: np.broadcast_to(default, (m,)) if value is None else value  # noqa: E731
    return ref.ReferenceModel(
        element_nodes=mesh.element_nodes, rest_length=mesh.rest_length, diameter=mesh.diameter,
        density=pick(mesh.density, material.density), modulus=pick(mesh.modulus, material.modulus),
        stress_coefficients=(np.broadcast_to(material.coefficients(), (m, 4))
                             if mesh.stress_coefficients is None else mesh.stress_coefficients),
        damping_ratio=pick(mesh.damping_ratio, material.damping_ratio),
        point_mass=mesh.point_mass, drag_area=mesh.drag_area,
        # stowed nodes (-2) move freely; the support against body forces is not modelled here
        free=(mesh.hold_group == 0) | (mesh.hold_group == -2),
        scene=scene.kind, gravity=scene.gravity, air_density=scene.air_density, wind=scene.wind,
        mu=scene.mu, orbit_radius=scene.orbit_radius)


def deployment_case(pynet, mode: dict):
    """The README default case's launch, on this benchmark's net: corners
    compacted to COMPACTION about the centre (all elements slack), 4 bullets
    fired outward at LAUNCH_SPEED, LAUNCH_ANGLE off the downward axis."""
    mesh = make_net(pynet, mode, corner_mass=CORNER_MASS)
    centre = mesh.position[mesh.attributes["centre_node"]]
    position = centre + COMPACTION * (mesh.position - centre)
    velocity = np.zeros_like(position)
    alpha = math.radians(LAUNCH_ANGLE)
    for corner in mesh.attributes["corner_nodes"]:
        radial = position[corner] - centre
        radial /= np.linalg.norm(radial)
        velocity[corner] = LAUNCH_SPEED * (math.sin(alpha) * radial
                                           + math.cos(alpha) * np.array([0.0, 0.0, -1.0]))
    mesh.position = position
    mesh.velocity = velocity
    mesh.validate()
    return pynet.Case(mesh=mesh, scene=pynet.Scene(kind="ground"),
                      solver=pynet.Solver(rtol=1e-6, atol=1e-6),
                      output=pynet.Output(t_end=mode["t_end"], interval=0.01))


# --------------------------------------------------------------------------- timing

def timed(fn):
    """(wall s, cpu s, result) of one call."""
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = fn()
    wall = time.perf_counter() - wall0
    return wall, time.process_time() - cpu0, result


def median(values):
    return float(np.median(np.asarray(values, dtype=float)))


def iqr_fraction(values):
    """(q75 - q25)/median, a noise measure of repeated timings."""
    q25, q50, q75 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return float((q75 - q25) / q50) if q50 > 0 else float("nan")


def calibrate(call_once, target_s: float) -> int:
    """How many calls make one timing of about ``target_s``."""
    call_once()  # warm-up (first touch, caches)
    count = 1
    while True:
        wall, _, _ = timed(lambda: [call_once() for _ in range(count)])
        if wall > 0.02 or count >= 4096:
            break
        count *= 4
    return max(1, min(100_000, round(count * target_s / max(wall, 1e-9))))


def relative_differences(fortran: np.ndarray, numpy_rhs: np.ndarray, numpy_powers, n: int) -> dict:
    """Normwise relative differences, block by block: max |F - N| / max |N|."""
    def rel(a, b):
        scale = np.max(np.abs(b))
        diff = np.max(np.abs(a - b))
        return float(diff / scale) if scale > 0 else float(diff)

    return {
        "velocity": rel(fortran[:3 * n], numpy_rhs[:3 * n]),
        "acceleration": rel(fortran[3 * n:6 * n], numpy_rhs[3 * n:]),
        "damping_power": rel(fortran[6 * n:6 * n + 1], np.array([numpy_powers[0]])),
        "air_power": rel(fortran[6 * n + 1:6 * n + 2], np.array([numpy_powers[1]])),
    }


def bench_rhs(pynet, mode: dict, workdir: Path, rng) -> dict:
    """Items 1 and 2: the Fortran and numpy RHS of each scene, interleaved repeats."""
    ref = pynet.testing.reference
    mesh = make_net(pynet, mode)
    n, m = mesh.n_node, mesh.n_element
    y = stretched_state(mesh, rng)
    state = y[:6 * n].copy()
    positions, velocities = state[:3 * n].reshape(n, 3), state[3 * n:].reshape(n, 3)
    setups = {}
    for kind in SCENES:
        scene = pynet.Scene(kind=kind)
        case = pynet.Case(mesh=mesh, scene=scene, output=pynet.Output(t_end=0.01, interval=0.01))
        session = case.session(workdir / f"rhs_{kind}")
        if session.state_size() != y.size:
            raise SystemExit(f"bench_core: state size {session.state_size()} != 6n+3 = {y.size}")
        model = reference_model(pynet, mesh, scene, case.material)
        fortran_out = session.rhs(RHS_TIME, y)
        numpy_out = ref.rhs(model, RHS_TIME, state)
        numpy_powers = ref.powers(model, RHS_TIME, positions, velocities)
        diffs = relative_differences(fortran_out, numpy_out, numpy_powers, n)
        calls = {
            "fortran": lambda s=session: s.rhs(RHS_TIME, y, repeat=1),
            "fortran_2threads": lambda s=session: s.rhs(RHS_TIME, y, repeat=1),
            "numpy": lambda mo=model: ref.rhs(mo, RHS_TIME, state),
            "numpy_powers": lambda mo=model: (ref.rhs(mo, RHS_TIME, state),
                                              ref.powers(mo, RHS_TIME, positions, velocities)),
        }
        pynet.threads(1)
        counts = {name: calibrate(call, mode["rhs_target_s"]) for name, call in calls.items()}
        setups[kind] = dict(session=session, model=model, diffs=diffs, counts=counts, calls=calls)

    names = ("fortran", "fortran_2threads", "numpy", "numpy_powers")
    raw = {kind: {name: [] for name in names} for kind in SCENES}
    for _ in range(mode["rhs_repeats"]):
        for kind in SCENES:       # interleaved: scenes and implementations share the noise
            s = setups[kind]
            for name in names:
                count = s["counts"][name]
                if name.startswith("fortran"):  # R evaluations inside the Fortran, one Python call
                    pynet.threads(2 if name == "fortran_2threads" else 1)
                    wall, cpu, _ = timed(lambda: s["session"].rhs(RHS_TIME, y, repeat=count))
                    pynet.threads(1)
                else:
                    call = s["calls"][name]
                    wall, cpu, _ = timed(lambda: [call() for _ in range(count)])
                raw[kind][name].append({"wall_s": wall, "cpu_s": cpu, "evaluations": count,
                                        "ns_per_element": wall / count / m * 1e9})

    results = {}
    for kind in SCENES:
        setups[kind]["session"].close()
        r = raw[kind]
        ns = {name: [t["ns_per_element"] for t in r[name]] for name in r}
        paired = [b / a for a, b in zip(ns["fortran"], ns["numpy"])]
        paired_powers = [b / a for a, b in zip(ns["fortran"], ns["numpy_powers"])]
        results[kind] = {
            "evaluations_per_timing": setups[kind]["counts"],
            "fortran_ns_per_element": median(ns["fortran"]),
            "fortran_iqr_fraction": iqr_fraction(ns["fortran"]),
            "fortran_us_per_rhs": median(ns["fortran"]) * m * 1e-3,
            "fortran_2threads_ns_per_element": median(ns["fortran_2threads"]),
            "speedup_2threads": median([a / b for a, b in zip(ns["fortran"], ns["fortran_2threads"])]),
            "node_rhs_per_s_per_core_1thread": n / (median(ns["fortran"]) * m * 1e-9),
            "node_rhs_per_s_per_core_2threads": n / (median(ns["fortran_2threads"]) * m * 1e-9) / 2,
            "numpy_ns_per_element": median(ns["numpy"]),
            "numpy_iqr_fraction": iqr_fraction(ns["numpy"]),
            "numpy_powers_ns_per_element": median(ns["numpy_powers"]),
            "ratio_numpy_fortran": median(paired),
            "ratio_numpy_fortran_of_medians": median(ns["numpy"]) / median(ns["fortran"]),
            "ratio_numpy_powers_fortran": median(paired_powers),
            "ratio_paired_range": [min(paired), max(paired)],
            "max_rel_diff": max(setups[kind]["diffs"].values()),
            "rel_diff": setups[kind]["diffs"],
            "cpu_over_wall_min": min(t["cpu_s"] / t["wall_s"] for name in r for t in r[name]),
            "raw": r,
        }
    return {"n_node": n, "n_element": m, "state": {"stretch": STRETCH, "speed_sigma_m_s": SPEED_SIGMA,
                                                   "z_sigma_m": Z_SIGMA, "t_s": RHS_TIME},
            "scenes": results}


def kernel_at(pynet, case, y, workdir: Path, mode: dict) -> list[float]:
    """ns per element per RHS of the Fortran kernel at state y of ``case``."""
    with case.replace(output=pynet.Output(t_end=0.01, interval=0.01)).session(workdir) as session:
        count = calibrate(lambda: session.rhs(0.0, y, repeat=1), mode["rhs_target_s"])
        out = []
        for _ in range(max(3, mode["rhs_repeats"] // 2)):
            wall, _, _ = timed(lambda: session.rhs(0.0, y, repeat=count))
            out.append(wall / count / case.mesh.n_element * 1e9)
    return out


def bench_deployment(pynet, mode: dict, workdir: Path, kernel_ground_ns: float) -> dict:
    """Item 3: the deployment run, repeated while the time budget allows."""
    case = deployment_case(pynet, mode)
    n, m = case.mesh.n_node, case.mesh.n_element
    runs = []
    dataset = None
    t_start = time.perf_counter()
    for k in range(mode["deploy_repeats"]):
        wall, cpu, dataset = timed(lambda: case.run(progress=False))
        attrs = dataset.attrs
        if attrs.get("status") != "completed":
            raise SystemExit(f"bench_core: deployment run {attrs.get('status')}: {attrs.get('status_message')}")
        runs.append({"wall_own_s": wall, "cpu_own_s": cpu,
                     "wall_core_s": float(attrs["wall_time_s"]),
                     "steps_accepted": int(attrs["steps_accepted"]),
                     "steps_rejected": int(attrs["steps_rejected"]),
                     "rhs_evaluations": int(attrs["rhs_evaluations"]),
                     "t_reached_s": float(attrs["t_reached_s"])})
        elapsed = time.perf_counter() - t_start
        if elapsed / (k + 1) * (k + 2) > mode["deploy_budget_s"]:
            break
    first = runs[0]
    if any((r["steps_accepted"], r["steps_rejected"], r["rhs_evaluations"])
           != (first["steps_accepted"], first["steps_rejected"], first["rhs_evaluations"]) for r in runs):
        print("bench_core: warning: repeated deployment runs took different steps", file=sys.stderr)

    # the kernel's own cost at the run's first and last states, for comparison
    # with item 1's stretched state (the cost may depend on the state)
    y0 = np.concatenate([case.mesh.position.ravel(), case.mesh.velocity.ravel(), [0.0, 0.0, 0.0]])
    last = dataset.isel(time=-1)
    y1 = np.concatenate([last.position.values.ravel(), last.velocity.values.ravel(),
                         [float(last.energy_damping), float(last.energy_air), float(last.energy_frame)]])
    kernel_initial = kernel_at(pynet, case, y0, workdir / "kernel_initial", mode)
    kernel_final = kernel_at(pynet, case, y1, workdir / "kernel_final", mode)

    wall_core = median([r["wall_core_s"] for r in runs])
    wall_own = median([r["wall_own_s"] for r in runs])
    evaluations = first["rhs_evaluations"]
    in_run = wall_core / (evaluations * m) * 1e9
    kernel_run_states = 0.5 * (median(kernel_initial) + median(kernel_final))
    return {
        "n_node": n, "n_element": m, "scene": "ground", "t_end_s": mode["t_end"],
        "bullets": {"mass_kg": CORNER_MASS, "speed_m_s": LAUNCH_SPEED, "angle_deg": LAUNCH_ANGLE,
                    "compaction": COMPACTION},
        "solver": {"method": "dopri5", "rtol": 1e-6, "atol": 1e-6},
        "runs": runs,
        "repeats": len(runs),
        "wall_core_s": wall_core,
        "wall_own_s": wall_own,
        "steps_accepted": first["steps_accepted"],
        "steps_rejected": first["steps_rejected"],
        "rhs_evaluations": evaluations,
        "rhs_per_step": evaluations / (first["steps_accepted"] + first["steps_rejected"]),
        "node_steps_per_s": n * first["steps_accepted"] / wall_core,
        "cpu_over_wall_min": min(r["cpu_own_s"] / r["wall_own_s"] for r in runs),
        "ns_per_element_rhs_in_run": in_run,
        "ns_per_element_rhs_in_run_own_timer": wall_own / (evaluations * m) * 1e9,
        "kernel_ns_per_element_item1_ground": kernel_ground_ns,
        "overhead_fraction": 1.0 - kernel_ground_ns / in_run,
        "kernel_ns_per_element_initial_state": median(kernel_initial),
        "kernel_ns_per_element_final_state": median(kernel_final),
        "kernel_raw_initial_state": kernel_initial,
        "kernel_raw_final_state": kernel_final,
        "overhead_fraction_vs_run_states": 1.0 - kernel_run_states / in_run,
        "final_max_tension_N": float(last.tension.max()) if "tension" in last else None,
    }


# --------------------------------------------------------------------------- issue 5 targets

def window_case(pynet, mode: dict, t_end: float, solver):
    """The deployment case over [0, t_end], one record at the end."""
    case = deployment_case(pynet, mode)
    return case.replace(solver=solver, output=pynet.Output(t_end=t_end, interval=t_end, write_tension=False))


def run_case(pynet, case, threads: int) -> dict:
    """One run at ``threads`` core threads: final positions and costs."""
    pynet.threads(threads)
    wall, cpu, ds = timed(lambda: case.run(progress=False))
    if ds.attrs.get("status") != "completed":
        raise SystemExit(f"bench_core: run {ds.attrs.get('status')}: {ds.attrs.get('status_message')}")
    return {"final": ds.position.values[-1], "wall_own_s": wall, "cpu_own_s": cpu,
            "wall_core_s": float(ds.attrs["wall_time_s"]), "cpu_core_s": float(ds.attrs["cpu_time_s"]),
            "steps_accepted": int(ds.attrs["steps_accepted"]),
            "steps_rejected": int(ds.attrs["steps_rejected"]), "rhs_evaluations": int(ds.attrs["rhs_evaluations"]),
            "threads": threads}


def relative_error(final: np.ndarray, reference: np.ndarray) -> float:
    """max |r - r_ref| over nodes and axes / the reference net's span."""
    span = float(np.ptp(reference, axis=0).max()) or 1.0
    return float(np.abs(final - reference).max()) / span


def bench_verlet_throughput(pynet, mode: dict) -> dict:
    """Node-steps per second on the fixed-step path: the deployment case with
    Verlet over a short window, 1 and 2 threads interleaved; per core = / threads."""
    t_end = mode["verlet_t"]
    case = window_case(pynet, mode, t_end, pynet.Solver(method="verlet"))
    n = case.mesh.n_node
    runs = {1: [], 2: []}
    for _ in range(mode["verlet_repeats"]):
        for threads in (1, 2):
            r = run_case(pynet, case, threads)
            r.pop("final")
            runs[threads].append(r)
    out = {"n_node": n, "n_element": case.mesh.n_element, "t_end_s": t_end, "runs": runs}
    for threads, rs in runs.items():
        per_s = [n * r["steps_accepted"] / r["wall_core_s"] for r in rs]
        out[f"node_steps_per_s_{threads}t"] = median(per_s)
        out[f"node_steps_per_s_per_core_{threads}t"] = median(per_s) / threads
        out[f"steps_{threads}t"] = rs[0]["steps_accepted"]
        out[f"wall_core_s_{threads}t"] = median([r["wall_core_s"] for r in rs])
        out[f"cpu_over_wall_min_{threads}t"] = min(r["cpu_own_s"] / r["wall_own_s"] for r in rs)
    out["speedup_2threads"] = median([a["wall_core_s"] / b["wall_core_s"] for a, b in zip(runs[1], runs[2])])
    out["target_node_steps_per_s_per_core"] = 1e8
    return out


def bench_deployment_window(pynet, mode: dict) -> dict:
    """The 10^4-node deployment over a window of the 3 s target at 2 threads:
    wall time and final relative error of Verlet and DOPRI5 ladders against a
    tight DOPRI5 reference; the 3 s wall time extrapolated linearly (the
    steps per second of simulated time of a fixed-step method do not change;
    an adaptive one's may, so its extrapolation is rougher)."""
    t_end = mode["window_t"]
    tight, loose = mode["window_reference_rtol"], mode["window_check_rtol"]
    reference = run_case(pynet, window_case(pynet, mode, t_end, pynet.Solver(rtol=tight, atol=tight)), 2)
    check = run_case(pynet, window_case(pynet, mode, t_end, pynet.Solver(rtol=loose, atol=loose)), 2)
    rows = []
    settings = [("verlet", dict(method="verlet", safety=0.9)), ("verlet", dict(method="verlet", safety=0.5))]
    settings += [("dopri5", dict(rtol=r, atol=r)) for r in mode["window_rtols"]]
    for label, knobs in settings:
        r = run_case(pynet, window_case(pynet, mode, t_end, pynet.Solver(**knobs)), 2)
        rows.append({"method": label, "setting": {k: v for k, v in knobs.items() if k != "method"},
                     "wall_core_s": r["wall_core_s"], "steps_accepted": r["steps_accepted"],
                     "steps_rejected": r["steps_rejected"], "rhs_evaluations": r["rhs_evaluations"],
                     "relative_error": relative_error(r["final"], reference["final"]),
                     "wall_3s_extrapolated_s": r["wall_core_s"] * 3.0 / t_end})
    good = [row for row in rows if row["relative_error"] <= 1e-3]
    best = min(good, key=lambda row: row["wall_core_s"]) if good else None
    return {"t_end_s": t_end, "threads": 2, "n_node": reference["final"].shape[0],
            "reference": {"method": "dopri5", "rtol": tight, "wall_core_s": reference["wall_core_s"],
                          "steps_accepted": reference["steps_accepted"]},
            "reference_check": {"rtol": loose, "relative_error": relative_error(check["final"], reference["final"])},
            "rows": rows, "best_at_1e-3": best,
            "target": {"relative_error": 1e-3, "wall_3s_s": 5.0}}


def run_scipy(pynet, case, method: str, rtol: float, budget_s: float, atol: float | None = None) -> dict:
    """solve_ivp on the numpy model (pynet.testing.reference) of the case (atol = rtol
    unless given); None final past the budget."""
    from scipy.integrate import solve_ivp
    import pynet.testing.reference as ref

    model = reference_model(pynet, case.mesh, case.scene, case.material)
    n = case.mesh.n_node
    y0 = np.concatenate([case.mesh.position.ravel(), case.mesh.velocity.ravel()])
    calls = [0]
    start = time.perf_counter()
    cpu_start = time.process_time()

    def rhs(t, y):
        calls[0] += 1
        if time.perf_counter() - start > budget_s:
            raise TimeoutError
        return ref.rhs(model, t, y)

    try:
        result = solve_ivp(rhs, (0.0, case.output.t_end), y0, method=method, rtol=rtol,
                           atol=rtol if atol is None else atol)
    except TimeoutError:
        return {"final": None, "wall_s": float("nan"), "cpu_s": float("nan"), "rhs_evaluations": calls[0],
                "completed": False}
    return {"final": result.y[:3 * n, -1].reshape(n, 3), "wall_s": time.perf_counter() - start,
            "cpu_s": time.process_time() - cpu_start,
            "rhs_evaluations": calls[0], "steps": int(result.t.size - 1), "completed": True}


def bench_scipy_ratio(pynet, mode: dict) -> dict:
    """scipy solve_ivp(DOP853) with the numpy RHS against pynet at equal error,
    on a short window of the deployment (scipy is too slow for the full 3 s):
    the wall time of the cheapest pynet run whose error is at most scipy's."""
    t_end = mode["scipy_t"]
    reference = run_case(pynet, window_case(pynet, mode, t_end, pynet.Solver(rtol=1e-10, atol=1e-10)), 2)
    scipy_runs = []
    for rtol in mode["scipy_rtols"]:
        case = window_case(pynet, mode, t_end, pynet.Solver())
        r = run_scipy(pynet, case, "DOP853", rtol, mode["scipy_budget_s"])
        r["rtol"] = rtol
        r["relative_error"] = relative_error(r.pop("final"), reference["final"]) if r["completed"] else None
        scipy_runs.append(r)
    pynet_runs = []
    settings = [dict(method="verlet", safety=s) for s in (0.9, 0.5, 0.25)]
    settings += [dict(rtol=r, atol=r) for r in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)]
    # the same method as scipy's: the like-for-like pair at equal error
    settings += [dict(method="dop853", rtol=r, atol=r) for r in (1e-5, 1e-6, 1e-7)]
    for knobs in settings:
        case = window_case(pynet, mode, t_end, pynet.Solver(**knobs))
        r2, r1 = run_case(pynet, case, 2), run_case(pynet, case, 1)
        pynet_runs.append({"setting": knobs, "wall_core_s_2t": r2["wall_core_s"], "wall_core_s_1t": r1["wall_core_s"],
                           "cpu_core_s_1t": r1["cpu_core_s"], "rhs_evaluations": r2["rhs_evaluations"],
                           "relative_error": relative_error(r2["final"], reference["final"])})
    pairs = []
    for s in scipy_runs:
        if not s["completed"]:
            continue
        ok = [p for p in pynet_runs if p["relative_error"] <= s["relative_error"]]
        if not ok:
            pairs.append({"scipy_rtol": s["rtol"], "scipy_error": s["relative_error"], "pynet": None})
            continue
        best = min(ok, key=lambda p: p["wall_core_s_2t"])
        cheapest = min(ok, key=lambda p: p["cpu_core_s_1t"])
        pairs.append({"scipy_rtol": s["rtol"], "scipy_error": s["relative_error"], "scipy_wall_s": s["wall_s"],
                      "pynet": best["setting"], "pynet_error": best["relative_error"],
                      "pynet_wall_s_2t": best["wall_core_s_2t"], "pynet_wall_s_1t": best["wall_core_s_1t"],
                      "ratio_2t": s["wall_s"] / best["wall_core_s_2t"],
                      "ratio_1t": s["wall_s"] / best["wall_core_s_1t"],
                      # like with like: process CPU time on both sides, one thread each
                      "scipy_cpu_s": s["cpu_s"], "pynet_cpu": cheapest["setting"],
                      "pynet_cpu_error": cheapest["relative_error"], "pynet_cpu_s_1t": cheapest["cpu_core_s_1t"],
                      "ratio_cpu_1t": s["cpu_s"] / cheapest["cpu_core_s_1t"]})
    return {"t_end_s": t_end, "reference": {"method": "dopri5", "rtol": 1e-10,
                                            "wall_core_s": reference["wall_core_s"]},
            "scipy": scipy_runs, "pynet": pynet_runs, "pairs": pairs, "target_ratio": 50.0}


# --------------------------------------------------------------------------- report

def table_rows(rhs: dict, deploy: dict, targets: dict) -> list[dict]:
    """The table as rows (section, name, value, unit); printed, and written to CSV/JSON."""
    rows = []

    def add(section, name, value, unit, note=""):
        rows.append({"section": section, "name": name, "value": value, "unit": unit, "note": note})

    for kind, r in rhs["scenes"].items():
        sec = f"rhs/{kind}"
        add(sec, "fortran", r["fortran_ns_per_element"], "ns/element/rhs",
            f"median of {len(r['raw']['fortran'])}, R={r['evaluations_per_timing']['fortran']}")
        add(sec, "fortran_iqr", r["fortran_iqr_fraction"], "fraction", "(q75-q25)/median")
        add(sec, "fortran_per_rhs", r["fortran_us_per_rhs"], "us/rhs")
        add(sec, "numpy", r["numpy_ns_per_element"], "ns/element/rhs", "pynet.testing.reference.rhs")
        add(sec, "numpy_iqr", r["numpy_iqr_fraction"], "fraction")
        add(sec, "ratio_numpy_fortran", r["ratio_numpy_fortran"], "x", "median of paired ratios")
        add(sec, "ratio_numpy_powers_fortran", r["ratio_numpy_powers_fortran"], "x",
            "numpy rhs + powers (the Fortran also computes the 2 powers)")
        add(sec, "max_rel_diff", r["max_rel_diff"], "-", "max |F-N| / max |N|, worst block")
        add(sec, "cpu_over_wall_min", r["cpu_over_wall_min"], "-", "< ~0.9: descheduled")
    d = deploy
    sec = "deployment"
    add(sec, "wall_core", d["wall_core_s"], "s", f"ds.attrs wall_time_s, median of {d['repeats']}")
    add(sec, "wall_own", d["wall_own_s"], "s", "perf_counter around case.run")
    add(sec, "steps_accepted", d["steps_accepted"], "-")
    add(sec, "steps_rejected", d["steps_rejected"], "-")
    add(sec, "rhs_evaluations", d["rhs_evaluations"], "-")
    add(sec, "node_steps_per_s", d["node_steps_per_s"], "1/s", "n_node * accepted / wall_core")
    add(sec, "cpu_over_wall_min", d["cpu_over_wall_min"], "-", "< ~0.9: descheduled")
    add(sec, "ns_per_element_rhs_in_run", d["ns_per_element_rhs_in_run"], "ns/element/rhs",
        "wall_core / (rhs_evaluations * n_element)")
    add(sec, "kernel_item1_ground", d["kernel_ns_per_element_item1_ground"], "ns/element/rhs")
    add(sec, "overhead_fraction", d["overhead_fraction"], "fraction",
        "1 - kernel(item 1, ground) / in-run: integrator + output")
    add(sec, "kernel_initial_state", d["kernel_ns_per_element_initial_state"], "ns/element/rhs")
    add(sec, "kernel_final_state", d["kernel_ns_per_element_final_state"], "ns/element/rhs")
    add(sec, "overhead_fraction_vs_run_states", d["overhead_fraction_vs_run_states"], "fraction",
        "same, kernel timed at the run's own first/last states")
    for kind, r in rhs["scenes"].items():
        add(f"rhs/{kind}", "fortran_2threads", r["fortran_2threads_ns_per_element"], "ns/element/rhs")
        add(f"rhs/{kind}", "speedup_2threads", r["speedup_2threads"], "x", "median of paired ratios")
        add(f"rhs/{kind}", "node_rhs_per_s_per_core_1thread", r["node_rhs_per_s_per_core_1thread"], "1/s")
        add(f"rhs/{kind}", "node_rhs_per_s_per_core_2threads", r["node_rhs_per_s_per_core_2threads"], "1/s")
    if "verlet" in targets:
        v = targets["verlet"]
        for threads in (1, 2):
            add("target/verlet", f"node_steps_per_s_per_core_{threads}t", v[f"node_steps_per_s_per_core_{threads}t"],
                "1/s", f"deployment, verlet, {v['t_end_s']} s, {v['steps_1t']} steps; target 1e8")
            add("target/verlet", f"wall_core_{threads}t", v[f"wall_core_s_{threads}t"], "s")
        add("target/verlet", "speedup_2threads", v["speedup_2threads"], "x")
    if "window" in targets:
        w = targets["window"]
        add("target/window", "reference_check", w["reference_check"]["relative_error"], "-",
            f"dopri5 rtol {w['reference_check']['rtol']:g} against the rtol {w['reference']['rtol']:g} reference")
        for row in w["rows"]:
            label = row["method"] + " " + ",".join(f"{k}={v:g}" for k, v in row["setting"].items())
            add("target/window", label + " wall", row["wall_core_s"], "s", f"window {w['t_end_s']} s, 2 threads")
            add("target/window", label + " error", row["relative_error"], "-", "max |dr| / span")
            add("target/window", label + " wall_3s", row["wall_3s_extrapolated_s"], "s", "extrapolated x 3/window")
    if "scipy" in targets:
        for pair in targets["scipy"]["pairs"]:
            if pair.get("pynet") is None:
                continue
            add("target/scipy", f"ratio_2t at scipy rtol {pair['scipy_rtol']:g}", pair["ratio_2t"], "x",
                f"scipy DOP853 wall / pynet {pair['pynet']} wall at error <= {pair['scipy_error']:.2e}")
            add("target/scipy", f"ratio_1t at scipy rtol {pair['scipy_rtol']:g}", pair["ratio_1t"], "x")
            add("target/scipy", f"ratio_cpu_1t at scipy rtol {pair['scipy_rtol']:g}", pair["ratio_cpu_1t"], "x",
                f"scipy DOP853 CPU / CPU of pynet {pair['pynet_cpu']} at 1 thread (the cheapest at error <= "
                f"{pair['scipy_error']:.2e})")
    return rows


def format_table(mode_name: str, info: dict, rhs: dict, deploy: dict, targets: dict) -> str:
    lines = []
    lines.append(f"pynet core benchmark ({mode_name}): {rhs['n_node']} nodes, {rhs['n_element']} elements | "
                 f"{info['cpu_model']}, {info['nproc']} cores | numpy {info['numpy']}, pynet {info['pynet']}")
    lines.append("")
    lines.append("RHS kernel, stretched net + random velocities (ns per element per RHS evaluation, median)")
    head = (f"{'scene':<8} {'fortran':>9} {'iqr':>5} {'us/rhs':>8} {'numpy':>9} {'iqr':>5} "
            f"{'numpy/F':>8} {'+powers':>7} {'max rel diff':>13} {'cpu/wall':>8}")
    lines.append(head)
    lines.append("-" * len(head))
    for kind, r in rhs["scenes"].items():
        lines.append(f"{kind:<8} {r['fortran_ns_per_element']:9.2f} {100 * r['fortran_iqr_fraction']:4.0f}% "
                     f"{r['fortran_us_per_rhs']:8.1f} {r['numpy_ns_per_element']:9.1f} "
                     f"{100 * r['numpy_iqr_fraction']:4.0f}% {r['ratio_numpy_fortran']:7.1f}x "
                     f"{r['ratio_numpy_powers_fortran']:6.1f}x {r['max_rel_diff']:13.2e} "
                     f"{r['cpu_over_wall_min']:8.2f}")
    d = deploy
    lines.append("")
    lines.append(f"Deployment: ground, 4 x {CORNER_MASS} kg bullets at {LAUNCH_SPEED} m/s, {LAUNCH_ANGLE} deg "
                 f"off down, stowed at {COMPACTION}, {d['t_end_s']} s, dopri5 rtol=atol=1e-6 "
                 f"(median of {d['repeats']})")
    rows = [
        ("wall time, core (ds.attrs wall_time_s)", f"{d['wall_core_s']:.3f} s"),
        ("wall time, own timer around case.run", f"{d['wall_own_s']:.3f} s"),
        ("steps accepted / rejected", f"{d['steps_accepted']} / {d['steps_rejected']}"),
        ("RHS evaluations", f"{d['rhs_evaluations']} ({d['rhs_per_step']:.2f} per step tried)"),
        ("node-steps per second", f"{d['node_steps_per_s']:.3e}"),
        ("cpu/wall of the runs (min)", f"{d['cpu_over_wall_min']:.2f}"),
        ("ns per element per RHS inside the run", f"{d['ns_per_element_rhs_in_run']:.2f}"),
        ("  kernel alone, item 1 ground", f"{d['kernel_ns_per_element_item1_ground']:.2f}"),
        ("  integrator + output overhead", f"{100 * d['overhead_fraction']:.1f} % of the run"),
        ("  kernel alone at the run's first / last state",
         f"{d['kernel_ns_per_element_initial_state']:.2f} / {d['kernel_ns_per_element_final_state']:.2f}"),
        ("  overhead against those", f"{100 * d['overhead_fraction_vs_run_states']:.1f} % of the run"),
    ]
    width = max(len(a) for a, _ in rows)
    lines.extend(f"{a:<{width}}  {b}" for a, b in rows)
    lines.append("")
    lines.append("RHS kernel with OpenMP (ns per element per RHS; node-RHS per second per core)")
    head = f"{'scene':<8} {'1 thread':>9} {'2 threads':>10} {'speedup':>8} {'node-rhs/s/core 1t':>19} {'2t':>9}"
    lines += [head, "-" * len(head)]
    for kind, r in rhs["scenes"].items():
        lines.append(f"{kind:<8} {r['fortran_ns_per_element']:9.2f} {r['fortran_2threads_ns_per_element']:10.2f} "
                     f"{r['speedup_2threads']:7.2f}x {r['node_rhs_per_s_per_core_1thread']:19.3e} "
                     f"{r['node_rhs_per_s_per_core_2threads']:9.3e}")
    if "verlet" in targets:
        v = targets["verlet"]
        lines.append("")
        lines.append(f"Target: node-steps/s per core, Verlet, the deployment case ({v['n_node']} nodes), "
                     f"{v['t_end_s']} s = {v['steps_1t']} steps, median of {len(v['runs'][1])} (target 1e8)")
        for threads in (1, 2):
            lines.append(f"  {threads} thread(s): {v[f'node_steps_per_s_per_core_{threads}t']:.3e} per core "
                         f"({v[f'node_steps_per_s_{threads}t']:.3e} in all), wall {v[f'wall_core_s_{threads}t']:.3f} s, "
                         f"cpu/wall min {v[f'cpu_over_wall_min_{threads}t']:.2f}")
        lines.append(f"  2 threads / 1 thread speedup {v['speedup_2threads']:.2f}x")
    if "window" in targets:
        w = targets["window"]
        lines.append("")
        lines.append(f"Target: the deployment over 3 s in <= 5 s at <= 1e-3 relative final error. Measured on "
                     f"[0, {w['t_end_s']}] s at 2 threads, wall extrapolated x{3.0 / w['t_end_s']:.0f}; error "
                     f"against dopri5 rtol {w['reference']['rtol']:g} ({w['reference']['wall_core_s']:.1f} s; rtol "
                     f"{w['reference_check']['rtol']:g} differs by {w['reference_check']['relative_error']:.1e})")
        head = f"  {'method':<26} {'wall [s]':>9} {'steps':>14} {'rhs':>8} {'error':>9} {'3 s wall [s]':>13}"
        lines += [head, "  " + "-" * (len(head) - 2)]
        for row in w["rows"]:
            label = row["method"] + " " + ",".join(f"{k}={v:g}" for k, v in row["setting"].items())
            lines.append(f"  {label:<26} {row['wall_core_s']:9.3f} "
                         f"{str(row['steps_accepted']) + ' +' + str(row['steps_rejected']):>14} "
                         f"{row['rhs_evaluations']:8d} {row['relative_error']:9.2e} {row['wall_3s_extrapolated_s']:13.1f}")
    if "scipy" in targets:
        sc = targets["scipy"]
        lines.append("")
        lines.append(f"Target: >= 50x less wall than scipy solve_ivp(DOP853) + numpy RHS at equal error, on "
                     f"[0, {sc['t_end_s']}] s (error against dopri5 rtol 1e-10)")
        for run in sc["scipy"]:
            err = f"{run['relative_error']:.2e}" if run["relative_error"] is not None else "-"
            wall = f"{run['wall_s']:.1f} s" if run["completed"] else "over budget"
            lines.append(f"  scipy DOP853 rtol {run['rtol']:g}: {wall}, {run['rhs_evaluations']} RHS, error {err}")
        for run in sc["pynet"]:
            lines.append(f"  pynet {run['setting']}: {run['wall_core_s_2t']:.3f} s (2t), {run['wall_core_s_1t']:.3f} s "
                         f"(1t), {run['rhs_evaluations']} RHS, error {run['relative_error']:.2e}")
        for pair in sc["pairs"]:
            if pair.get("pynet") is None:
                lines.append(f"  at scipy rtol {pair['scipy_rtol']:g}: no pynet run reached error "
                             f"{pair['scipy_error']:.2e}")
            else:
                lines.append(f"  at scipy rtol {pair['scipy_rtol']:g} (error {pair['scipy_error']:.2e}): pynet "
                             f"{pair['pynet']} {pair['pynet_error']:.2e}, ratio {pair['ratio_2t']:.1f}x (2 threads), "
                             f"{pair['ratio_1t']:.1f}x (1 thread), by process CPU time {pair['ratio_cpu_1t']:.1f}x "
                             f"(pynet {pair['pynet_cpu']}, 1 thread)")
    return "\n".join(lines)


def jsonable(value):
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    return value


def write_results(stem, record: dict, rows: list[dict]) -> None:
    """``<stem>.json`` (the whole record) and ``<stem>.csv`` (the table's rows)."""
    stem = Path(stem)
    stem.with_suffix(".json").write_text(json.dumps(jsonable(record), indent=1))
    with stem.with_suffix(".csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {stem}.json and .csv")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="pynet core benchmark (RHS kernel, numpy reference, "
                                                 "deployment run)")
    parser.add_argument("--quick", action="store_true", help="~600-node net, 0.05 s deployment: seconds")
    parser.add_argument("--out", default=str(HERE / "results"),
                        help="folder for the JSON and CSV (default bench/results/)")
    parser.add_argument("--seed", type=int, default=20240601, help="random state seed")
    parser.add_argument("--skip-targets", action="store_true",
                        help="skip items 4-6 (Verlet node-steps/s, the deployment window, scipy DOP853)")
    parser.add_argument("--skip-scipy", action="store_true", help="skip item 6 (scipy DOP853 at equal error)")
    args = parser.parse_args(argv)

    wall0 = time.perf_counter()
    pynet = import_pynet()
    mode_name = "quick" if args.quick else "full"
    mode = MODES[mode_name]
    info = machine_info(pynet)
    info["openmp"] = pynet.threads()
    start_threads = info["openmp"]["threads"]
    rng = np.random.default_rng(args.seed)
    print(f"bench_core {mode_name}: pynet {pynet.__version__} from {info['pynet_path']}", flush=True)

    with tempfile.TemporaryDirectory(prefix="pynet-bench-") as tmp:
        workdir = Path(tmp)
        t = time.perf_counter()
        rhs = bench_rhs(pynet, mode, workdir, rng)
        rhs_seconds = time.perf_counter() - t
        print(f"  rhs benchmark done in {rhs_seconds:.1f} s", flush=True)
        t = time.perf_counter()
        pynet.threads(1)  # item 3 compares with item 1's one-thread kernel
        deploy = bench_deployment(pynet, mode, workdir,
                                  rhs["scenes"]["ground"]["fortran_ns_per_element"])
        deploy_seconds = time.perf_counter() - t
        print(f"  deployment benchmark done in {deploy_seconds:.1f} s", flush=True)
        targets = {}
        if not args.skip_targets:
            t = time.perf_counter()
            targets["verlet"] = bench_verlet_throughput(pynet, mode)
            print(f"  verlet throughput done in {time.perf_counter() - t:.1f} s", flush=True)
            t = time.perf_counter()
            targets["window"] = bench_deployment_window(pynet, mode)
            print(f"  deployment window done in {time.perf_counter() - t:.1f} s", flush=True)
            if not args.skip_scipy:
                t = time.perf_counter()
                targets["scipy"] = bench_scipy_ratio(pynet, mode)
                print(f"  scipy DOP853 ratio done in {time.perf_counter() - t:.1f} s", flush=True)
        pynet.threads(start_threads)

    total = time.perf_counter() - wall0
    info["loadavg_end"] = list(os.getloadavg())
    table = format_table(mode_name, info, rhs, deploy, targets)
    rows = table_rows(rhs, deploy, targets)
    print()
    print(table)
    print()
    print(f"total runtime {total:.1f} s (rhs {rhs_seconds:.1f} s, deployment {deploy_seconds:.1f} s)")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    stem = out / f"bench_core_{mode_name}_{stamp}"
    record = {
        "benchmark": "bench_core", "mode": mode_name, "utc": stamp, "argv": sys.argv,
        "seed": args.seed, "config": mode, "machine": info,
        "runtime_s": {"total": total, "rhs": rhs_seconds, "deployment": deploy_seconds},
        "rhs": rhs, "deployment": deploy, "targets": targets, "table": rows, "table_text": table,
    }
    stem.with_suffix(".json").write_text(json.dumps(jsonable(record), indent=1) + "\n")
    with open(stem.with_suffix(".csv"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=["mode", "section", "name", "value", "unit", "note"])
        writer.writeheader()
        for row in rows:
            writer.writerow({"mode": mode_name, **row})
    print(f"wrote {stem}.json and {stem}.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
