"""A Case keeps what it was given: with a launch, ``mesh`` stays the design
net and ``launch`` the launch; the launched state is computed when a run
needs it. So dataclasses.replace of any field gives a consistent case, and
sweeps and ensembles keep every field (the launch, &contact) of the case.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.stats as scipy_stats

import pynet
from pynet.ensemble import Perturbation, member_case
from pynet.sweep import _recorded, case_fingerprint


def launched_case(**fields):
    net = pynet.square_net(diameter=2.0, grid=0.5, mass=0.01, corner_mass=0.1)
    launch = pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0)
    return net, launch, pynet.Case(net, launch, **fields)


def test_the_fields_are_as_given():
    net, launch, case = launched_case()
    assert case.mesh is net and case.launch is launch and case.triggers == ()
    mesh, triggers = case.initial_state()
    expected_mesh, expected_triggers = launch.apply(net)
    np.testing.assert_array_equal(mesh.position, expected_mesh.position)
    np.testing.assert_array_equal(mesh.hold_group, expected_mesh.hold_group)
    assert triggers == expected_triggers and len(triggers) == 1
    # the design net itself is not the launched state: stowed, held, moving
    assert not np.array_equal(mesh.position, net.position)


def test_replace_keeps_the_launch():
    _, _, case = launched_case()
    other = dataclasses.replace(case, scene=pynet.Scene("ground"))
    assert other.launch is case.launch and other.mesh is case.mesh
    np.testing.assert_array_equal(other.initial_mesh.position, case.initial_mesh.position)
    assert case.replace(launch=None).initial_triggers == ()


def test_a_sweep_run_keeps_the_launch_and_the_contact():
    _, _, case = launched_case(contact=pynet.Contact(enabled=True))
    recorded = _recorded(case, {"angle": 25.0}, case_fingerprint(case))
    assert recorded.launch is case.launch and recorded.contact == case.contact
    assert recorded.initial_mesh.attributes["sweep_parameters"] == '{"angle": 25.0}'
    np.testing.assert_array_equal(recorded.initial_mesh.position, case.initial_mesh.position)


def test_an_ensemble_member_keeps_every_other_field():
    _, _, case = launched_case(contact=pynet.Contact(enabled=True), solver=pynet.Solver(rtol=1e-7))
    member = member_case(case, Perturbation(position=1e-3, launch={"angle": scipy_stats.norm(25.0, 1.0)}), 1, 0)
    assert member.contact == case.contact and member.solver == case.solver
    # the member runs the perturbed launched state, with the launch's trigger
    assert member.launch is None and len(member.triggers) == 1
    assert member.mesh.attributes["ensemble_member"] == 0
