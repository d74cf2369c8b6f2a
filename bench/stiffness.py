#!/usr/bin/env python3
"""Stiffness facts: steps and right-hand-side evaluations against the tether
modulus E (x1, x10, x100) for each integrator.

    python3 -P bench/stiffness.py

Case: a two-step launch of a 4 m hexagonal net (61 nodes, 1 kg bullets, cap
1 kg) in the ground scene, 0.4 s. The axial frequencies grow as sqrt(E):
Dormand-Prince 5(4) has a short stability interval on the imaginary axis
(about 3.3 / h omega), so on a lightly damped net its step follows stability,
not accuracy, and its cost grows like sqrt(E) at any tolerance; Verlet's fixed
step follows its bound 2 / omega the same way, at one evaluation per step.
Prints a table; writes bench/results/stiffness.csv.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import pynet

HERE = Path(__file__).resolve().parent


def case(scale: float, method: str, tolerance: float) -> pynet.Case:
    material = pynet.Material(modulus=200e9 * scale)
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    return pynet.Case(net, launch, scene="ground", material=material,
                      solver=pynet.Solver(method=method, rtol=tolerance, atol=tolerance),
                      output=pynet.Output(t_end=0.4, interval=0.4))


def main() -> None:
    rows = []
    print(f"{'method':>8s} {'rtol':>7s} {'E x':>5s} {'steps':>8s} {'rejected':>9s} {'rhs':>9s} {'wall [s]':>9s}")
    for method, tolerance in (("dopri5", 1e-4), ("dopri5", 1e-8), ("verlet", 0.0)):
        for scale in (1.0, 10.0, 100.0):
            start = time.perf_counter()
            ds = case(scale, method, tolerance or 1e-6).run()
            wall = time.perf_counter() - start
            row = dict(method=method, rtol=tolerance if method == "dopri5" else "", modulus_scale=scale,
                       steps=int(ds.attrs["steps_accepted"]), rejected=int(ds.attrs["steps_rejected"]),
                       rhs=int(ds.attrs["rhs_evaluations"]), wall=wall)
            rows.append(row)
            print(f"{method:>8s} {str(row['rtol']):>7s} {scale:5.0f} {row['steps']:8d} {row['rejected']:9d} "
                  f"{row['rhs']:9d} {wall:9.3f}")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    with open(out / "stiffness.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {out / 'stiffness.csv'}")


if __name__ == "__main__":
    main()
