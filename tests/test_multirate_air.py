"""Multirate air (solver air_interval = k, Verlet only): the air forces
evaluated on every k-th step and held in between.

Holding a force that changes smoothly for k steps of size h is a
first-order error in k h: the difference from k = 1 must grow about in
proportion to k - 1 and stay a small part of what air does at all. The
energy budget must stay closed (the air power booked is that of the force
applied, the held one). Refusals (air_interval < 1, or > 1 with an adaptive
method) are in test_errors.py, both doors.
"""

from __future__ import annotations

import numpy as np

import pynet
from tests.conftest import small_net

STEP = 2.0e-5  # the fixed Verlet step [s], well inside the small net's stable step


def final_positions(air_interval, air_density=1.225):
    """The small net thrown through a 10 m/s side wind for 0.05 s on the ground."""
    case = pynet.Case(small_net(speed=5.0), scene=pynet.Scene("ground", air_density=air_density, wind=(10.0, 0.0, 0.0)),
                      solver=pynet.Solver(method="verlet", h_init=STEP, air_interval=air_interval),
                      output=pynet.Output(t_end=0.05, interval=0.05))
    ds = case.run()
    assert ds.attrs["status"] == "completed"
    return ds.position.values[-1], float(ds.attrs["energy_closure"])


def test_held_air_is_a_first_order_error_small_against_air_itself():
    reference, _ = final_positions(1)
    without_air, _ = final_positions(1, air_density=0.0)
    air_effect = np.abs(reference - without_air).max()
    errors = {k: np.abs(final_positions(k)[0] - reference).max() for k in (2, 4, 8)}
    assert air_effect > 1e-3, f"the wind moves the net by only {air_effect:.2e} m: the test would see nothing"
    assert errors[2] > 0, "air_interval = 2 changed nothing: the forces were not held"
    # first order in (k - 1) h: from k = 2 to 4 to 8 the error grows 3- and 7-fold
    # (measured: 2.3e-6, 6.9e-6, 1.6e-5 m against air's 3.4e-2 m)
    assert 2.4 < errors[4] / errors[2] < 3.6, errors
    assert 5.6 < errors[8] / errors[2] < 8.4, errors
    assert errors[8] < 0.005 * air_effect, f"holding for 8 steps moved the net by {errors[8]:.2e} m against " \
                                           f"air's own {air_effect:.2e} m"


def test_budget_stays_closed_with_held_air():
    _, closure_every_step = final_positions(1)
    _, closure_held = final_positions(8)
    assert closure_held < 2 * closure_every_step + 1e-6, (closure_held, closure_every_step)
