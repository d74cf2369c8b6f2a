"""The &contact group: a case with contact runs from both doors and the
tethers bounce instead of passing through each other; bad contact parameters
are refused by both doors, naming the key and its range.

The setup is fortran/tests/test_contact_dynamics.f90's: tether B, 2 mm above
tether A and crossed with it, thrown down at 20 m/s. Over 0.5 ms it would
travel 10 mm: without contact it ends 8 mm below A.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import pynet

EXE = pynet._core.executable()
SPEED = 20.0
DIAMETER = 5.0e-4


def crossed_tethers() -> pynet.Mesh:
    position = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, -0.5, 2.0e-3], [0.0, 0.5, 2.0e-3]])
    velocity = np.zeros_like(position)
    velocity[2:, 2] = -SPEED
    return pynet.Mesh(position=position, element_nodes=np.array([[0, 1], [2, 3]]), rest_length=np.ones(2),
                      diameter=np.full(2, DIAMETER), velocity=velocity,
                      material=pynet.Material(damping_ratio=0.0))


def thrown(contact=None) -> pynet.Case:
    return pynet.Case(crossed_tethers(), contact=contact,
                      solver=pynet.Solver(rtol=1e-9, atol=1e-12),
                      output=pynet.Output(t_end=5.0e-4, interval=1.0e-4))


#: elastic contact, thickness 0: the tethers' diameter
ELASTIC = pynet.Contact(enabled=True, stiffness=4.0e6)


def gap_and_speed(ds):
    """B's height above A at the end [m], and B's vertical speed relative to A
    there [m/s] (equal masses: an elastic bounce swaps their velocities)."""
    z = ds.position.isel(time=-1).values[:, 2]
    vz = ds.velocity.isel(time=-1).values[:, 2]
    return z[2:].mean() - z[:2].mean(), vz[2:].mean() - vz[:2].mean()


def test_contact_bounces_from_python(tmp_path):
    ds = thrown(ELASTIC).run(tmp_path / "contact.nc")
    gap, speed = gap_and_speed(ds)
    assert ds.attrs["status"] == "completed"
    assert gap > 0.5 * DIAMETER, gap
    # elastic: they part at nearly the speed they met
    assert 0.9 * SPEED < speed < 1.01 * SPEED, speed
    # the recorded namelist holds the contact in effect
    assert "enabled = .true." in ds.attrs["input_namelist"]


def test_without_contact_the_tethers_pass_through(tmp_path):
    gap, speed = gap_and_speed(thrown().run(tmp_path / "free.nc"))
    assert gap == pytest.approx(2.0e-3 - SPEED * 5.0e-4, abs=1e-6)
    assert speed == pytest.approx(-SPEED)


def test_contact_bounces_from_the_executable(tmp_path):
    nml = thrown(ELASTIC).write(tmp_path, "case")
    result = subprocess.run([EXE, "-q", "-o", "exe.nc", nml], cwd=tmp_path, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    with pynet.open_dataset(tmp_path / "exe.nc") as ds:
        gap, speed = gap_and_speed(ds)
    assert gap > 0.5 * DIAMETER and speed > 0.9 * SPEED, (gap, speed)


def test_contact_round_trips_through_the_reader(tmp_path):
    contact = pynet.Contact(enabled=True, thickness=1e-3, stiffness=2e5, damping=0.5, friction=0.3,
                            slip_speed=0.02, skin=5e-3)
    back = pynet.Case.from_namelist(thrown(contact).write(tmp_path, "case"))
    assert back.contact == contact
    assert pynet.Case.from_namelist(thrown().write(tmp_path / "none", "case")).contact is None


BAD_CONTACT = {
    "negative thickness": (dict(thickness=-1e-3), ("contact", "thickness", ">= 0")),
    "zero stiffness": (dict(stiffness=0.0), ("contact", "stiffness", "> 0")),
    "negative damping": (dict(damping=-1.0), ("contact", "damping", ">= 0")),
    "negative friction": (dict(friction=-0.1), ("contact", "friction", ">= 0")),
    "zero slip_speed": (dict(slip_speed=0.0), ("contact", "slip_speed", "> 0")),
    "zero skin": (dict(skin=0.0), ("contact", "skin", "> 0")),
}


@pytest.mark.parametrize("name", BAD_CONTACT)
def test_bad_contact_refused_by_python(tmp_path, name):
    changes, fragments = BAD_CONTACT[name]
    case = thrown(pynet.Contact(enabled=True, **changes))
    for attempt in (case.check, lambda: case.run(tmp_path / "out.nc")):
        with pytest.raises(pynet.InputError) as info:
            attempt()
        for fragment in fragments:
            assert fragment in str(info.value), (fragment, str(info.value))
    assert not (tmp_path / "out.nc").exists()


@pytest.mark.parametrize("name", BAD_CONTACT)
def test_bad_contact_refused_by_the_executable(tmp_path, name):
    changes, fragments = BAD_CONTACT[name]
    nml = thrown(pynet.Contact(enabled=True, **changes)).write(tmp_path, "case")
    result = subprocess.run([EXE, "-q", "-o", "out.nc", nml], cwd=tmp_path, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode != 0
    line = result.stderr.splitlines()[0]
    assert line.startswith("error: ")
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    assert not (tmp_path / "out.nc").exists()
