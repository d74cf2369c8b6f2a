"""The energy terms of the orbit scene are what the docs say (issue 14, defect 24).

docs/model.md and docs/output.md said energy_kinetic was inertial,
sum m (V.v + v²/2), and left energy_frame out of the variable table and of
the budget. The file holds the kinetic energy of the motion relative to the
frame, the frame's tidal potential, and the frame's work; the budget
closes with those documented terms, and only with energy_frame in it.
"""

import re
from pathlib import Path

import numpy as np
import pytest

import pynet

DOCS = Path(__file__).resolve().parent.parent / "docs"


@pytest.fixture(scope="module")
def orbit_run():
    """Three nodes (one slack element) drifting 100-200 m from the reference
    point for 600 s, a tenth of an orbit at 500 km: the tidal field changes
    enough for the frame's work to matter. Tight tolerances."""
    mesh = pynet.Mesh(position=[[100.0, 0, 0], [0, 200.0, 50.0], [-30.0, 10, 0]], element_nodes=[[0, 2]],
                      rest_length=[500.0], diameter=[1e-3],
                      velocity=[[0, 5.0, 1.0], [-3.0, 0, 2.0], [1.0, 1.0, 0.0]], point_mass=[1.0, 2.0, 0.5])
    case = pynet.Case(mesh, scene="orbit", solver=pynet.Solver(rtol=1e-10, atol=1e-10),
                      output=pynet.Output(t_end=600.0, interval=20.0))
    return case, case.run()


def test_orbit_kinetic_energy_is_that_of_the_relative_velocities(orbit_run):
    _, ds = orbit_run
    relative = 0.5 * (ds.node_mass * (ds.velocity ** 2).sum("spatial")).sum("node")
    np.testing.assert_allclose(ds.energy_kinetic.values, relative.values, rtol=1e-14)


def test_orbit_gravity_is_the_tidal_potential(orbit_run):
    """sum m (mu/R - mu/|R + rho| - mu rho.R/R³), R on the circular reference orbit."""
    case, ds = orbit_run
    mu, radius = case.scene.mu, case.scene.orbit_radius
    angle = np.sqrt(mu / radius**3) * ds.time.values
    reference = radius * np.stack([np.cos(angle), np.sin(angle), 0 * angle], axis=1)[:, None, :]
    rho = ds.position.values
    potential = mu / radius - mu / np.linalg.norm(reference + rho, axis=2) - mu * (rho * reference).sum(2) / radius**3
    # the textbook difference loses about 9 digits of mu/R: 1e-6 J is far below the terms (0.03 to 7 J)
    np.testing.assert_allclose(ds.energy_gravity.values, (ds.node_mass.values * potential).sum(1), rtol=0, atol=1e-6)


def test_orbit_budget_closes_with_the_documented_terms(orbit_run):
    """kinetic + elastic + gravity + damping - air - input - frame is constant;
    without frame it is open by the frame's work, which is large here."""
    _, ds = orbit_run
    total = (ds.energy_kinetic + ds.energy_elastic + ds.energy_gravity + ds.energy_damping - ds.energy_air
             - ds.energy_input - ds.energy_frame)
    scale = float((ds.energy_kinetic + ds.energy_elastic).max())
    drift = float(np.abs(total - total[0]).max())
    assert drift < 1e-8 * scale
    assert abs(float(ds.energy_frame[-1])) > 1e-2 * scale
    without_frame = total + ds.energy_frame
    assert float(np.abs(without_frame - without_frame[0]).max()) > 1e-3 * scale
    budget = pynet.energy_budget(ds)
    np.testing.assert_allclose(budget.closure.values, (total - total[0]).values, rtol=0, atol=1e-12 * scale)
    assert float(budget.energy_closure) == pytest.approx(ds.attrs["energy_closure"], rel=1e-12)


def test_docs_state_the_terms_the_file_holds():
    output = (DOCS / "output.md").read_text()
    model = (DOCS / "model.md").read_text()
    assert "`energy_frame` | time | J |" in output
    assert "kinetic + elastic + gravity + damping - air - input - frame" in output
    assert "V.v" not in output + model and not re.search(r"\| `energy_kinetic` [^\n]*inertial minus", output)
    assert "sum m v²/2" in model and "energy_frame" in model
