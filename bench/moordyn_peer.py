#!/usr/bin/env python3
"""MoorDyn as a peer: the same lumped-mass tether in pynet and in MoorDyn-C,
error against a converged reference and CPU time per node-step.

    python3 -P bench/moordyn_peer.py            # 50-segment line, 1 s
    python3 -P bench/moordyn_peer.py --quick    # 20 segments, 0.5 s, short ladders
    python3 -P bench/moordyn_peer.py --long     # 2,500 segments, 5 ms (about 5 min)

Needs the optional bench extra (``pip install moordyn``, MoorDyn-C 2.7).

Case: a Kevlar tether (d = 1 mm, 200 GPa, 1440 kg/m^3) of 10 m in N
segments, its upper end fixed, a 2 kg point mass on its lower end, released
from rest at 30 degrees from the vertical with the line straight and
stretched by 1e-4; it swings under gravity for t_end. Both models get the
same equations:
- nodes: N + 1 lumped masses, each segment's mass lambda l0 half to each end,
  the point mass on the last node (MoorDyn's line nodes and its free point);
- tension: EA eps + damping on the segment's strain rate, none in compression.
  pynet's c = 2 zeta sqrt(lambda E A) on ldot is MoorDyn's BA = c l0 on the
  strain rate (zeta = 0.1);
- gravity 9.80665 m/s^2 in both (MoorDyn's option g; its log prints the
  line's weight per length with its default 9.81 before reading the option,
  but the dynamics use the option: with 9.81 in pynet the two differ by 2e-5
  of the length, with 9.80665 by 5e-14);
- no water: MoorDyn's water density 0 (no buoyancy), all drag and added-mass
  coefficients 0, the seabed 1 km below; pynet's ground scene without air.
  MoorDyn has no bending stiffness here (EI = 0), like pynet.
Initial node positions are MoorDyn's own (read back after its
initialisation without the static solve), so both start from the same state.

Error: the end mass's position at t_end against a reference (pynet DOPRI5 at
rtol 1e-11; MoorDyn RK4 at its smallest step must agree with it far below the
errors measured, which shows the two models are the same equations), divided
by the line length. Cost: process CPU time of the run (pynet: Case.run, which
includes writing and reading the NetCDF file; MoorDyn: the Step call, without
its file setup; both in this process, so the same clock), right-hand-side
evaluations, steps; per node-step = cpu /
(nodes x steps), per node-RHS = cpu / (nodes x RHS).

Writes bench/results/moordyn_peer_<mode>.csv and .json; prints the table and
the verdict at equal error. Timings on this shared 2-core machine are single
runs: compare rows of one run as ratios (the load is printed).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import pynet

HERE = Path(__file__).resolve().parent
GRAVITY = 9.80665  # both: MoorDyn's g option and pynet's ground scene

TETHER = dict(diameter=1e-3, density=1440.0, modulus=200e9, damping_ratio=0.1, length=10.0, end_mass=2.0,
              angle_deg=30.0, prestrain=1e-4, anchor_depth=1.0)

MODES = {
    "quick": dict(segments=20, t_end=0.5, tolerances=(1e-4, 1e-6, 1e-8), safeties=(0.9, 0.45),
                  moordyn=(("RK2", (2e-5, 1e-5)), ("RK4", (4e-5, 2e-5)))),
    # the long line: the same tether in 2,500 segments over 5 ms (axial waves
    # along it; 0.34 microsecond stable step), a per-node cost at 10^3-10^4 nodes
    "long": dict(segments=2500, t_end=0.005, tolerances=(1e-4, 1e-6, 1e-8), safeties=(0.9, 0.45),
                 moordyn=(("RK2", (2e-7, 1e-7)), ("RK4", (4e-7, 2e-7)))),
    "default": dict(segments=50, t_end=1.0, tolerances=(1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9),
                    safeties=(0.9, 0.45, 0.225, 0.1125, 0.05625),
                    moordyn=(("RK2", (1.6e-5, 8e-6, 4e-6, 2e-6)), ("RK4", (3.2e-5, 1.6e-5, 8e-6, 4e-6)))),
}


@contextlib.contextmanager
def quiet():
    """MoorDyn-C prints its banner and the line summary on the C stdout: silence file descriptor 1."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def tether_properties(p=TETHER):
    area = math.pi * p["diameter"] ** 2 / 4
    linear_density = p["density"] * area
    damping = 2.0 * p["damping_ratio"] * math.sqrt(linear_density * p["modulus"] * area)  # [N s/m] on ldot
    return area, linear_density, damping


def moordyn_input(segments, dt, scheme, p=TETHER):
    """MoorDyn-C v2 input text of the tether (see the module doc for each choice)."""
    area, linear_density, damping = tether_properties(p)
    segment_length = p["length"] / segments
    angle = math.radians(p["angle_deg"])
    reach = p["length"] * (1.0 + p["prestrain"])
    return f"""pynet bench: a tether with a fixed end and a free end mass, swinging in no water
---------------------- LINE TYPES -----------------------------------
TypeName  Diam  Mass/m  EA  BA/-zeta  EI  Cd  Ca  CdAx  CaAx
(name)  (m)  (kg/m)  (N)  (N-s/-)  (N-m^2)  (-)  (-)  (-)  (-)
tether  {p['diameter']!r}  {linear_density!r}  {p['modulus'] * area!r}  {damping * segment_length!r}  0  0  0  0  0
---------------------- POINTS ---------------------------------------
ID  Attachment  X  Y  Z  Mass  Volume  CdA  Ca
(#)  (word/ID)  (m)  (m)  (m)  (kg)  (m^3)  (m^2)  (-)
1  Fixed  0  0  {-p['anchor_depth']!r}  0  0  0  0
2  Free  {reach * math.sin(angle)!r}  0  {-p['anchor_depth'] - reach * math.cos(angle)!r}  {p['end_mass']!r}  0  0  0
---------------------- LINES ----------------------------------------
ID  LineType  AttachA  AttachB  UnstrLen  NumSegs  LineOutputs
(#)  (name)  (ID)  (ID)  (m)  (-)  (-)
1  tether  1  2  {p['length']!r}  {segments}  -
---------------------- OPTIONS -----------------------------------------
0  writeLog
{dt!r}  dtM
{scheme}  tScheme
{GRAVITY!r}  g
0  rho
1000  WtrDpth
1  disableOutput
1  disableOutTime
---------------------- OUTPUTS -----------------------------------------
------------------------- need this line -------------------------------------
"""


class MoorDynRun:
    """One MoorDyn-C system built from the input text; initial node states and the run."""

    def __init__(self, segments, dt, scheme, folder):
        import moordyn

        self.md = moordyn
        path = Path(folder) / f"tether_{scheme}_{dt:g}.txt"
        path.write_text(moordyn_input(segments, dt, scheme))
        with quiet():
            self.system = moordyn.Create(str(path))
            moordyn.SetVerbosity(self.system, moordyn.LEVEL_NONE)
            status = moordyn.Init_NoIC(self.system, [], [])
        if status != moordyn.ERRCODE_SUCCESS:
            raise RuntimeError(f"MoorDyn Init_NoIC failed with code {status}")
        self.line = moordyn.GetLine(self.system, 1)
        self.point = moordyn.GetPoint(self.system, 2)
        self.nodes = moordyn.GetLineNumberNodes(self.line)

    def node_positions(self):
        return np.array([self.md.GetLineNodePos(self.line, k) for k in range(self.nodes)])

    def run(self, t_end, dt):
        start = time.process_time()
        with quiet():
            self.md.Step(self.system, [], [], 0.0, t_end)  # returns the coupled forces (none here)
        cpu = time.process_time() - start
        final = np.array(self.md.GetPointPos(self.point))
        self.md.Close(self.system)
        return final, cpu, int(round(t_end / dt))


def pynet_case(positions, t_end, p=TETHER):
    """The same tether as a pynet mesh: nodes at MoorDyn's initial positions."""
    segments = len(positions) - 1
    area, _, _ = tether_properties(p)
    point_mass = np.zeros(segments + 1)
    point_mass[-1] = p["end_mass"]
    hold = np.zeros(segments + 1, dtype=int)
    hold[0] = -1  # held for the whole run (pynet.mesh.HOLD_FIXED)
    mesh = pynet.Mesh(position=positions, element_nodes=np.stack([np.arange(segments), np.arange(1, segments + 1)], 1),
                      rest_length=np.full(segments, p["length"] / segments), diameter=p["diameter"],
                      point_mass=point_mass, hold_group=hold)
    material = pynet.Material(density=p["density"], modulus=p["modulus"], damping_ratio=p["damping_ratio"])
    scene = pynet.Scene("ground", gravity=(0.0, 0.0, -GRAVITY), air_density=0.0)
    return pynet.Case(mesh, scene=scene, material=material,
                      output=pynet.Output(t_end=t_end, interval=t_end, write_tension=False))


def run_pynet(case, method, **solver):
    case = case.replace(solver=pynet.Solver(method=method, **solver))
    start = time.process_time()
    ds = case.run()
    cpu = time.process_time() - start
    steps = int(ds.attrs["steps_accepted"]) + int(ds.attrs["steps_rejected"])
    return ds.position.values[-1, -1], cpu, steps, int(ds.attrs["rhs_evaluations"])


#: right-hand-side evaluations per step of MoorDyn's schemes used here
MOORDYN_STAGES = {"RK2": 2, "RK4": 4}


#: the tether's damping ratio: 0.1 (pynet's default; the axial ringing dies in
#: a few ms, after which every stable run is exact to 1e-10) and 0 (the axial
#: modes ring for the whole run: the error ladder is the phase of that ringing)
DAMPING_RATIOS = (0.1, 0.0)


def run_case(mode, zeta):
    """Every pynet and MoorDyn setting on the tether with damping ratio zeta; rows of the table."""
    TETHER["damping_ratio"] = zeta
    segments, t_end = mode["segments"], mode["t_end"]
    nodes = segments + 1
    print(f"-- damping ratio {zeta:g}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="pynet-moordyn-") as folder:
        positions = MoorDynRun(segments, 1e-5, "RK4", folder).node_positions()
        case = pynet_case(positions, t_end)
        reference, _, _, _ = run_pynet(case, "dopri5", rtol=1e-11, atol=1e-11)
        length = TETHER["length"]

        def record(code, setting, final, cpu, steps, rhs):
            error = float(np.linalg.norm(final - reference)) / length
            row = dict(zeta=zeta, code=code, setting=setting, error=error, cpu=cpu, steps=steps, rhs=rhs, nodes=nodes,
                       ns_per_node_step=1e9 * cpu / (nodes * steps), ns_per_node_rhs=1e9 * cpu / (nodes * rhs))
            rows.append(row)
            print(f"{code:>14s} {setting:>14s}  error {error:9.2e}  cpu {cpu:8.3f} s  steps {steps:8d}  "
                  f"rhs {rhs:8d}  ns/node-step {row['ns_per_node_step']:8.1f}  ns/node-rhs "
                  f"{row['ns_per_node_rhs']:7.1f}")

        for tolerance in mode["tolerances"]:
            record("pynet-dopri5", f"rtol {tolerance:g}", *run_pynet(case, "dopri5", rtol=tolerance, atol=tolerance))
        for safety in mode["safeties"]:
            record("pynet-verlet", f"safety {safety:g}", *run_pynet(case, "verlet", safety=safety))
        for scheme, steps in mode["moordyn"]:
            for dt in steps:
                run = MoorDynRun(segments, dt, scheme, folder)
                if not np.allclose(run.node_positions(), positions, rtol=0, atol=1e-12):
                    raise RuntimeError("MoorDyn's initial node positions changed between runs")
                try:
                    final, cpu, count = run.run(t_end, dt)
                except Exception as error:  # MoorDyn raises on NaN states (beyond its stability limit)
                    print(f"  moordyn-{scheme} dt {dt:g}: failed ({error})")
                    continue
                if not np.all(np.isfinite(final)):
                    print(f"  moordyn-{scheme} dt {dt:g}: non-finite end position (unstable)")
                    continue
                record(f"moordyn-{scheme}", f"dt {dt:g}", final, cpu, count, count * MOORDYN_STAGES[scheme])
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--long", action="store_true", help="2,500 segments over 5 ms (about 5 min)")
    parser.add_argument("--out", default=str(HERE / "results"))
    args = parser.parse_args()
    name = "quick" if args.quick else "long" if args.long else "default"
    mode = MODES[name]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    segments, t_end = mode["segments"], mode["t_end"]
    # one core thread, as MoorDyn-C has: CPU time then compares the same work
    # (a team's waiting at its barriers would count as CPU time too)
    pynet.threads(1)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; tether of {segments} segments "
          f"({segments + 1} nodes), {t_end:g} s")
    rows = []
    for zeta in DAMPING_RATIOS:
        rows += run_case(mode, zeta)
    agreement = {f"zeta {zeta:g}": min(r["error"] for r in rows if r["code"] == "moordyn-RK4" and r["zeta"] == zeta)
                 for zeta in DAMPING_RATIOS}
    print(f"MoorDyn RK4 at its smallest step agrees with the pynet reference to {agreement} of the length")
    verdict = []
    for zeta in DAMPING_RATIOS:
        verdict += [f"zeta {zeta:g}: {line}" for line in equal_error_verdict([r for r in rows if r["zeta"] == zeta])]
    for line in verdict:
        print(line)
    with open(out / f"moordyn_peer_{name}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / f"moordyn_peer_{name}.json").write_text(json.dumps(
        {"mode": name, "case": {**{k: v for k, v in TETHER.items() if k != "damping_ratio"}, "damping_ratios": DAMPING_RATIOS, "segments": segments, "t_end": t_end, "gravity": GRAVITY},
         "load_average": load, "rows": rows, "reference_agreement_moordyn_rk4": agreement, "verdict": verdict,
         "pynet": pynet.__version__}, indent=1))
    print(f"wrote {out}/moordyn_peer_{name}.csv, .json")


def equal_error_verdict(rows):
    """For each error level MoorDyn reaches, the cheapest pynet run at that error or better, against the
    cheapest MoorDyn run there: CPU time and CPU per node-step ratios."""
    lines = []
    moordyn = [r for r in rows if r["code"].startswith("moordyn")]
    ours = [r for r in rows if r["code"].startswith("pynet")]
    for target in sorted({float(f"{r['error']:.1e}") for r in moordyn}, reverse=True):
        theirs = min((r for r in moordyn if r["error"] <= 1.05 * target), key=lambda r: r["cpu"])
        candidates = [r for r in ours if r["error"] <= 1.05 * target]
        if not candidates:
            lines.append(f"at error <= {target:.1e}: MoorDyn {theirs['code']} {theirs['setting']} "
                         f"{theirs['cpu']:.3f} s; no pynet run reaches it")
            continue
        best = min(candidates, key=lambda r: r["cpu"])
        lines.append(f"at error <= {target:.1e}: pynet {best['code']} {best['setting']} {best['cpu']:.3f} s "
                     f"({best['ns_per_node_step']:.0f} ns/node-step) vs MoorDyn {theirs['code']} "
                     f"{theirs['setting']} {theirs['cpu']:.3f} s ({theirs['ns_per_node_step']:.0f} ns/node-step): "
                     f"{theirs['cpu'] / best['cpu']:.1f}x less CPU time")
    unique = []
    for line in lines:
        if not unique or line.split(": ", 1)[1] != unique[-1].split(": ", 1)[1]:
            unique.append(line)
    return unique


if __name__ == "__main__":
    main()
