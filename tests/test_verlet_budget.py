"""Why the Verlet path's energy budget opens, and that it closes as h^2 (issue 16, point 5).

Verlet evaluates the damping force, and the damping power of the budget's
quadrature, at the predicted velocity v + h a (pynet_verlet: one RHS a step).
The force makes a second-order trajectory; the power c (de/dt)^2 taken at
that velocity over-counts the dissipation of the net's fast axial modes
(for a mode at h w = 1 by 57 % of its dissipated energy; a damped oscillator
started from an impulse: docs/performance.md, "Which method for which
case"). The budget's opening is that over-count: it grows while the
tethers dissipate, is O(h^2), and the trajectory itself (the kinetic
energy) agrees between two steps far better than the budget does.

The case is bench_core's launch on a small net: the net stowed at 0.1 of
its size, 4 corner bullets fired outward and down, on the ground (air on).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pynet


def launch_case(safety: float, diameter: float = 8.0, t_end: float = 0.4) -> pynet.Case:
    """bench_core.deployment_case on a small net (8 m: 225 nodes), Verlet at ``safety``."""
    mesh = pynet.square_net(diameter=diameter, grid=0.4, mass=2.0 * (diameter / 56.0) ** 2, corner_mass=1.5)
    centre = mesh.position[mesh.attributes["centre_node"]]
    position = centre + 0.1 * (mesh.position - centre)
    velocity = np.zeros_like(position)
    alpha = math.radians(25.0)
    for corner in mesh.attributes["corner_nodes"]:
        radial = position[corner] - centre
        radial /= np.linalg.norm(radial)
        velocity[corner] = 15.0 * (math.sin(alpha) * radial + math.cos(alpha) * np.array([0.0, 0.0, -1.0]))
    mesh.position = position
    mesh.velocity = velocity
    return pynet.Case(mesh=mesh, scene=pynet.Scene(kind="ground"), solver=pynet.Solver(method="verlet", safety=safety),
                      output=pynet.Output(t_end=t_end, interval=0.02, write_tension=False))


def relative_closure(ds) -> float:
    return float(np.abs(pynet.energy_budget(ds).closure).max()) / float((ds.energy_kinetic + ds.energy_elastic).max())


def test_verlet_budget_opening_is_the_damping_quadrature_and_second_order():
    coarse = launch_case(0.9).run()
    fine = launch_case(0.45).run()
    assert fine.attrs["steps_accepted"] == pytest.approx(2 * coarse.attrs["steps_accepted"], abs=2)
    c_coarse, c_fine = relative_closure(coarse), relative_closure(fine)
    # well above round-off, and second order: h / 2 closes it about 4x (measured 3.6x here and on 28 m nets)
    assert c_coarse > 1e-5, c_coarse
    assert 2.8 < c_coarse / c_fine < 5.0, (c_coarse, c_fine)
    # the closure's change is the damping quadrature's (within 25 %), not the trajectory's
    scale = float((coarse.energy_kinetic + coarse.energy_elastic).max())
    closure_change = float(pynet.energy_budget(coarse).closure[-1] - pynet.energy_budget(fine).closure[-1])
    damping_change = float(coarse.energy_damping[-1] - fine.energy_damping[-1])
    assert closure_change > 0 and damping_change > 0, (closure_change, damping_change)
    assert damping_change == pytest.approx(closure_change, rel=0.25)
    # the trajectory agrees better: while the budget opens (until its change
    # reaches half its final value) the kinetic energies of the two steps
    # stay within a quarter of the budget's final change. Not at the end: by
    # then the deployment's chaos (SPEC §7) has parted the two runs' details,
    # and how far depends on the build's last bits (measured here: 0.038 J
    # by t = 0.2 s against a change of 0.53 J; 0.155 J at t_end)
    opening = (pynet.energy_budget(coarse).closure - pynet.energy_budget(fine).closure).values
    half = int(np.argmax(opening >= 0.5 * closure_change))
    kinetic_change = np.abs((coarse.energy_kinetic - fine.energy_kinetic).values[:half + 1]).max()
    assert half > 0 and kinetic_change < 0.25 * closure_change, (kinetic_change, closure_change, half)
    # the budget opens with the dissipation: positive (damping over-counted), largest at the end
    closure = pynet.energy_budget(coarse).closure.values / scale
    assert closure[-1] > 0.9 * np.abs(closure).max()
