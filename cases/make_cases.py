"""Write the ready-to-run cases of this folder: namelists and their mesh files.

    python3 -P cases/make_cases.py            # every case (from the repository root)
    python3 -P cases/make_cases.py quick demo # some of them

Each case is built in Python (pynet.Case) and written as NAME.nml +
NAME_mesh.nc, which `pynet-run cases/NAME.nml` and `pynet run cases/NAME.nml`
run the same way. The mesh files of the 56 m nets (1-3 MB each) are not kept
in git: this command writes them. Parameters the paper does not give (its
Table 1, the cap's speed and mass, the ignition length) are our choices,
listed in cases/README.md.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import pynet
from pynet.cli import default_case

HERE = Path(__file__).resolve().parent

#: the paper's traction-mode study (§5.2): 56 m rhombic nets of 2.0 kg, grid 0.4 m,
#: Kevlar 49, bullets at 15 m/s and 25 degrees, masses of Table 2
STUDY = dict(diameter=56.0, grid=0.4, mass=2.0)
#: two-step parameters the paper does not give: cap 1 kg at 10 m/s, ignition at 3 m
TWO_STEP = dict(v1=10.0, v2=15.0, alpha=25.0, ignition_length=3.0, cap_mass=1.0)
#: in orbit the canister shoots along-track (+y of the non-rotating frame at t = 0)
ALONG_TRACK = pynet.Canister(axis=(0.0, 1.0, 0.0))
#: solver for the 56 m nets: Verlet at safety 0.45 sits on the chaos floor with DOPRI5 at
#: rtol 1e-4 (every index's error against the spread of 1 mm ensembles), for less CPU, and
#: keeps the energy budget closed where safety 0.9 opens it (its damping quadrature is
#: O(h^2)): docs/performance.md, "Which method for which case"
STUDY_SOLVER = pynet.Solver(method="verlet", safety=0.45, rtol=1e-4, atol=1e-4)
#: the comment the 56 m namelists carry above &solver
STUDY_SOLVER_COMMENT = (
    "! Verlet at safety 0.45 (issue 16): on the chaos floor with DOPRI5 at rtol 1e-4 for less CPU, and the\n"
    "! energy budget closed (at safety 0.9 Verlet's damping quadrature opens it, O(h^2)); rtol and atol are\n"
    "! unused by Verlet. Evidence: docs/performance.md, \"Which method for which case\".\n")
#: to the end of effective deployment: coarse equivalent nets (h = 1.6 m) keep half the design area
#: until 9-13.4 s and peak at 5.9-7.7 s (issue 18), so 14 s sees both in every mode
STUDY_OUTPUT = dict(t_end=14.0, interval=0.1)


def traction(corners: int) -> pynet.Case:
    """(a) Two-step launch of the 56 m net with `corners` traction points, in orbit."""
    net = pynet.rhombic_net(corners=corners, **STUDY)
    launch = pynet.two_step(**TWO_STEP, bullet_mass=pynet.equal_energy_bullet_mass(corners), canister=ALONG_TRACK)
    return pynet.Case(net, launch, scene="orbit", solver=STUDY_SOLVER,
                      output=pynet.Output(**STUDY_OUTPUT, file=f"traction_{corners}.nc"))


def scheme(kind: str) -> pynet.Case:
    """(b) One-step against two-step on the same 56 m square net, in orbit."""
    net = pynet.rhombic_net(corners=4, **STUDY)
    if kind == "one_step":
        launch = pynet.one_step(15.0, 25.0, bullet_mass=1.5, canister=ALONG_TRACK)
    else:
        launch = pynet.two_step(**TWO_STEP, bullet_mass=1.5, canister=ALONG_TRACK)
    return pynet.Case(net, launch, scene="orbit", solver=STUDY_SOLVER,
                      output=pynet.Output(**STUDY_OUTPUT, file=f"scheme_{kind}.nc"))


#: (c) airdrop validation (paper §4.4; its Table 1 is not in our copy, these are ours):
#: name -> (corners, design diameter [m], bullet speed [m/s])
AIRDROPS = {"airdrop_a": (4, 10.0, 15.0), "airdrop_b": (4, 10.0, 20.0), "airdrop_c": (6, 14.0, 20.0)}


def airdrop(name: str) -> pynet.Case:
    """(c) One-step airdrop test, straight down, ground scene with air: 1.5 kg
    bullets, grid 0.4 m, Kevlar 49, the study's areal density."""
    corners, diameter, speed = AIRDROPS[name]
    net = pynet.rhombic_net(corners=corners, diameter=diameter, grid=0.4, mass=2.0 * (diameter / 56.0) ** 2)
    launch = pynet.one_step(speed, 25.0, bullet_mass=1.5)
    return pynet.Case(net, launch, scene="ground", solver=pynet.Solver(rtol=1e-5, atol=1e-5),
                      output=pynet.Output(t_end=1.5, interval=0.02, file=f"{name}.nc"))


def quick_case() -> pynet.Case:
    """(d) A 2 m square net spinning about its axis in vacuum, slightly
    stretched: a fast case for tests (momentum and energy conserve)."""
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


def quick_two_step() -> pynet.Case:
    """(d) A 4 m hexagonal net, two-step airdrop: the launch machinery in seconds."""
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    return pynet.Case(net, launch, scene="ground", solver=pynet.Solver(rtol=1e-6, atol=1e-6),
                      output=pynet.Output(t_end=0.4, interval=0.01, file="quick_two_step.nc"))


def _with_file(case: pynet.Case, file: str) -> pynet.Case:
    from dataclasses import replace

    return case.replace(output=replace(case.output, file=file))


CASES = {
    "demo": lambda: _with_file(default_case(), "demo.nc"),
    "quick": quick_case,
    "quick_two_step": quick_two_step,
    **{name: (lambda name=name: airdrop(name)) for name in AIRDROPS},
    **{f"traction_{n}": (lambda n=n: traction(n)) for n in (3, 4, 6, 8)},
    "scheme_one_step": lambda: scheme("one_step"),
    "scheme_two_step": lambda: scheme("two_step"),
}


def main(names) -> None:
    unknown = set(names) - set(CASES)
    if unknown:
        raise SystemExit(f"unknown case {sorted(unknown)[0]!r}; cases: {', '.join(CASES)}")
    for name in names or CASES:
        path = CASES[name]().write(HERE, name)
        if name.startswith(("traction_", "scheme_")):
            text = path.read_text()
            path.write_text(text.replace("&solver", STUDY_SOLVER_COMMENT + "&solver", 1))
        print(f"wrote {path.relative_to(HERE.parent)} and {name}_mesh.nc")


if __name__ == "__main__":
    main(sys.argv[1:])
