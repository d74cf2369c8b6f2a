#!/usr/bin/env python3
"""Stiffness facts: steps and right-hand-side evaluations against the tether
modulus E (x1, x10, x100) for each integrator.

    python3 -P studies/stiffness.py

Case: a two-step launch of a 4 m hexagonal net (61 nodes, 1 kg bullets, cap
1 kg) in the ground scene, 0.4 s. The axial frequencies grow as sqrt(E):
Dormand-Prince 5(4) has a short stability interval on the imaginary axis
(|R(i h omega)| <= 1 up to h omega = 1.0; beyond, 1.03 at 2 and 1.75 at 3.3),
so on a lightly damped net its step follows stability, not accuracy, and its
cost grows like sqrt(E) at any tolerance; DOP853's interval is longer
(h omega up to 5.96) but it pays 12 evaluations a step;
Verlet's fixed step follows its bound 2 / omega the same way, at one
evaluation per step. ROS2 ('rosenbrock') treats the taut tethers implicitly:
its step is not bounded by omega, and its cost is counted as RHS evaluations
plus conjugate-gradient iterations (one product with the tethers' Jacobian
each, a fraction of an RHS).
A second case isolates the axial stiffness: a 2 kg point mass on a 1 m,
1 mm Kevlar tether from a fixed node, released at rest length, 2 s, no air,
hanging straight down ("hang": the tether does not turn) and released at 30
degrees ("pendulum": it turns while it rings).
Prints a table; writes studies/results/stiffness.csv.
"""

from __future__ import annotations

import csv
import math
import os
import time
from pathlib import Path

import pynet

HERE = Path(__file__).resolve().parent


def tether_case(scale: float, method: str, tolerance: float, angle: float) -> pynet.Case:
    a = math.radians(angle)
    mesh = pynet.Mesh(position=[[0, 0, 0], [math.sin(a), 0, -math.cos(a)]], element_nodes=[[0, 1]],
                      rest_length=[1.0], diameter=[1e-3], point_mass=[0.0, 2.0], hold_group=[-1, 0])
    return pynet.Case(mesh, scene=pynet.Scene("ground", air_density=0.0),
                      material=pynet.Material(modulus=pynet.KEVLAR_49.modulus * scale),
                      solver=pynet.Solver(method=method, rtol=tolerance, atol=tolerance),
                      output=pynet.Output(t_end=2.0, interval=2.0))


def case(scale: float, method: str, tolerance: float) -> pynet.Case:
    material = pynet.Material(modulus=200e9 * scale)
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    return pynet.Case(net, launch, scene="ground", material=material,
                      solver=pynet.Solver(method=method, rtol=tolerance, atol=tolerance),
                      output=pynet.Output(t_end=0.4, interval=0.4))


def main() -> None:
    rows = []
    builders = {"net": case, "hang": lambda *a: tether_case(*a, 0.0), "pendulum": lambda *a: tether_case(*a, 30.0)}
    print(f"{'case':>8s} {'method':>10s} {'rtol':>7s} {'E x':>5s} {'steps':>8s} {'rejected':>9s} {'rhs':>9s} "
          f"{'cg iter':>9s} {'wall [s]':>9s}")
    for name, build in builders.items():
        for method, tolerance in (("dopri5", 1e-4), ("dopri5", 1e-8), ("dop853", 1e-4), ("dop853", 1e-8),
                                  ("rosenbrock", 1e-3), ("rosenbrock", 1e-4), ("verlet", 0.0)):
            for scale in (1.0, 10.0, 100.0):
                start = time.perf_counter()
                ds = build(scale, method, tolerance or 1e-6).run()
                wall = time.perf_counter() - start
                row = dict(case=name, method=method, rtol=tolerance if method != "verlet" else "",
                           modulus_scale=scale, steps=int(ds.attrs["steps_accepted"]),
                           rejected=int(ds.attrs["steps_rejected"]), rhs=int(ds.attrs["rhs_evaluations"]),
                           cg_iterations=int(ds.attrs["linear_iterations"]), wall=wall)
                rows.append(row)
                print(f"{name:>8s} {method:>10s} {str(row['rtol']):>7s} {scale:5.0f} {row['steps']:8d} "
                      f"{row['rejected']:9d} {row['rhs']:9d} {row['cg_iterations']:9d} {wall:9.3f}", flush=True)
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    with open(out / "stiffness.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {out / 'stiffness.csv'}; load average {os.getloadavg()[0]:.2f} (2 cores)")


if __name__ == "__main__":
    main()
