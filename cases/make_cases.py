"""Write the ready-to-run cases of this folder: namelists and their mesh files.

    python3 -P cases/make_cases.py          # from the repository root

Each case is built in Python (pynet.Case) and written as NAME.nml +
NAME_mesh.nc, which `pynet-run cases/NAME.nml` and `pynet run cases/NAME.nml`
run the same way. Regenerate after changing a builder; the files are small.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

import pynet
from pynet.cli import default_case

HERE = Path(__file__).resolve().parent


def quick_case() -> pynet.Case:
    """A 2 m square net spinning about its axis in vacuum, slightly stretched:
    a fast case for tests (momentum and energy conserve)."""
    mesh = pynet.square_net(diameter=2.0, grid=0.25, mass=0.01, corner_mass=0.05)
    centre = mesh.position[mesh.attributes["centre_node"]]
    offset = mesh.position - centre
    mesh.position = centre + 1.002 * offset
    omega = 2.0 * math.pi  # one turn per second [rad/s]
    mesh.velocity = omega * np.stack([-offset[:, 1], offset[:, 0], np.zeros(len(offset))], axis=1)
    mesh.validate()
    return pynet.Case(mesh=mesh, scene="vacuum", material=pynet.Material(damping_ratio=0.0),
                      solver=pynet.Solver(rtol=1e-8, atol=1e-9),
                      output=pynet.Output(t_end=0.05, interval=0.005, file="quick.nc"))


CASES = {
    "default": lambda: default_case().replace(output=replace(default_case().output, file="default.nc")),
    "quick": quick_case,
}


def main() -> None:
    for name, build in CASES.items():
        path = build().write(HERE, name)
        print(f"wrote {path.relative_to(HERE.parent)} and {name}_mesh.nc")


if __name__ == "__main__":
    main()
