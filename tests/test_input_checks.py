"""Python-side input checks (issue 14, defects 5, 10, 12, 13, 20, 23).

Bad input to the Python classes and builders is refused with
pynet.InputError naming the parameter and what it may be, at the call that
made the mistake: never padded (a short vector), truncated (a real where an
integer belongs, a complex number), nor left to fail later as a TypeError,
a numpy broadcast error, a ZeroDivisionError or a MemoryError.
"""

import dataclasses
import math
import os
import time

import numpy as np
import pytest

import pynet


def two_nodes(**changes):
    """The arrays of a one-element mesh, with some replaced."""
    arrays = dict(position=[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], element_nodes=[[0, 1]], rest_length=[1.0],
                  diameter=[1e-3], point_mass=[1.0, 1.0])
    arrays.update(changes)
    return arrays


def three_elements(**changes):
    """The arrays of a three-element chain of four nodes, with some replaced."""
    arrays = dict(position=[[float(k), 0.0, 0.0] for k in range(4)], element_nodes=[[0, 1], [1, 2], [2, 3]],
                  rest_length=[1.0, 1.0, 1.0], diameter=[1e-3] * 3, point_mass=[1.0] * 4)
    arrays.update(changes)
    return arrays


def refused(call, *fragments):
    """``call()`` raises pynet.InputError whose message holds every fragment; the message."""
    with pytest.raises(pynet.InputError) as info:
        call()
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


# --------------------------------------------- defect 5: short vectors are refused, not padded

@pytest.mark.parametrize("call, fragments", [
    (lambda: pynet.Scene(gravity=(0.0, -1.0)), ("scene", "gravity", "3 real numbers", "got 2")),
    (lambda: pynet.Scene(gravity=1.0), ("scene", "gravity", "3 real numbers")),
    (lambda: pynet.Scene(wind=(1.0, 2.0, 3.0, 4.0)), ("scene", "wind", "3 real numbers", "got 4")),
    (lambda: pynet.Trigger(node=0, distance=1.0, axis=(1.0, 0.0)), ("trigger", "axis", "3 real numbers")),
    (lambda: pynet.Material(stress_coefficients=(2e11, 0.0, 0.0)), ("stress_coefficients", "4 real numbers")),
    (lambda: pynet.Mesh(**three_elements(stress_coefficients=np.zeros((3, 3)))),
     ("mesh", "stress_coefficients", "(3, 3)", "(3, 4)")),
], ids=["scene gravity 2", "scene gravity scalar", "scene wind 4", "trigger axis 2", "material 3 coefficients",
        "mesh 3 coefficients"])
def test_vector_of_the_wrong_length_is_refused(call, fragments):
    refused(call, *fragments)


def test_vectors_of_the_right_length_are_kept():
    assert pynet.Scene(gravity=[0, -1, -9.0]).gravity == (0.0, -1.0, -9.0)
    assert pynet.Trigger(node=np.int64(2), distance=1, axis=np.array([1, 0, 0])).axis == (1.0, 0.0, 0.0)
    assert pynet.Material(stress_coefficients=[1e11, 0, 0, 0]).coefficients().tolist() == [1e11, 0, 0, 0]
    mesh = pynet.Mesh(**three_elements(stress_coefficients=[1e11, 2e10, 0.0, 0.0]))
    assert mesh.stress_coefficients.shape == (3, 4) and mesh.stress_coefficients[2, 1] == 2e10


# ------------------------------ defect 10: integers are not truncated, reals not made of complex

@pytest.mark.parametrize("call, fragments", [
    (lambda: pynet.Mesh(**three_elements(element_nodes=[[0.0, 1.7], [1.2, 2.9], [2.0, 3.0]])),
     ("mesh", "element_nodes", "integers", "1.7")),
    (lambda: pynet.Mesh(**two_nodes(hold_group=[0.5, 0.0])), ("mesh", "hold_group", "integers", "0.5")),
    (lambda: pynet.Trigger(node=1.5, distance=1.0), ("trigger", "node", "integer", "1.5")),
    (lambda: pynet.Mesh(**two_nodes(position=[[0, 0, 0], [1 + 2j, 0, 0]])), ("mesh", "position", "complex")),
    (lambda: pynet.Mesh(**two_nodes(rest_length=[1.0 + 1e-3j])), ("mesh", "rest_length", "complex")),
    (lambda: pynet.Trigger(node=0, distance=1.0 + 1j), ("trigger", "distance", "real")),
], ids=["element_nodes 1.7", "hold_group 0.5", "trigger node 1.5", "complex position", "complex rest_length",
        "complex distance"])
def test_non_integer_or_complex_value_is_refused(call, fragments):
    refused(call, *fragments)


def test_integral_reals_and_real_complex_values_are_kept():
    """2.0 is the integer 2 and 1+0j the real 1 (as numpy reads them from a file)."""
    mesh = pynet.Mesh(**two_nodes(element_nodes=[[0.0, 1.0]], hold_group=[0.0, -1.0],
                                  position=np.array([[0, 0, 0], [1, 0, 0]], dtype=complex)))
    assert mesh.element_nodes.dtype == np.int64 and mesh.element_nodes.tolist() == [[0, 1]]
    assert mesh.hold_group.tolist() == [0, -1] and mesh.position.dtype == np.float64
    assert pynet.Trigger(node=3.0, distance=1).node == 3


# ------------------------------------ defect 12: InputError, never an internal exception

@pytest.mark.parametrize("call, fragments", [
    (lambda: pynet.rhombic_net(4, "8", 0.4, mass=1.0), ("rhombic_net", "diameter", "(0, inf)", "'8'")),
    (lambda: pynet.rhombic_net(4, None, 0.4, mass=1.0), ("rhombic_net", "diameter", "(0, inf)", "None")),
    (lambda: pynet.rhombic_net(4, np.array([8.0, 9.0]), 0.4, mass=1.0), ("rhombic_net", "diameter")),
    (lambda: pynet.rhombic_net(4, 8.0, "0.4", mass=1.0), ("rhombic_net", "grid", "(0, 4]")),
    (lambda: pynet.rhombic_net(4, 8.0, 0.4, mass="1"), ("rhombic_net", "mass", "(0, inf)")),
    (lambda: pynet.rhombic_net(4, 8.0, 0.4, mass=1.0, material=pynet.Material(density=0.0)),
     ("rhombic_net", "density", "(0, inf)")),
    (lambda: pynet.rhombic_net(4, 8.0, 0.4, mass=1.0, material="kevlar"), ("rhombic_net", "material")),
    (lambda: pynet.two_step(alpha="25"), ("launch", "angle", "[0, 90)", "'25'")),
    (lambda: pynet.two_step(alpha=None), ("launch", "angle", "[0, 90)")),
    (lambda: pynet.two_step(v1="10"), ("launch", "cap_speed", "(0, inf)")),
    (lambda: pynet.one_step(v0=None), ("launch", "speed", "(0, inf)")),
    (lambda: pynet.Canister(radius="0.1"), ("launch", "canister radius")),
    (lambda: pynet.Mesh(**three_elements(rest_length=[1.0, 1.0])), ("mesh", "rest_length", "(2,)", "(3,)")),
    (lambda: pynet.Mesh(**three_elements(density=[1440.0] * 4)), ("mesh", "density", "(4,)", "(3,)")),
    (lambda: pynet.Mesh(**three_elements(stress_coefficients=np.zeros((2, 4)))),
     ("mesh", "stress_coefficients", "(2, 4)", "(3, 4)")),
    (lambda: pynet.Mesh(**three_elements(diameter=["thin"] * 3)), ("mesh", "diameter", "real numbers")),
    (lambda: pynet.Material(density="1440"), ("material", "density", "real number")),
    (lambda: pynet.Case("net.nc"), ("case", "mesh", "pynet.Mesh", "str", "read_mesh", "from_namelist")),
    (lambda: pynet.Case(pynet.Mesh(**two_nodes()), solver="dop853"), ("case", "solver", "pynet.Solver")),
    (lambda: pynet.Case(pynet.Mesh(**two_nodes()), triggers=[1]), ("case", "triggers", "pynet.Trigger")),
])
def test_bad_argument_raises_input_error_naming_it(call, fragments):
    refused(call, *fragments)


def test_scalar_per_element_values_still_stand_for_every_element():
    mesh = pynet.Mesh(**three_elements(rest_length=1.0, diameter=np.float64(2e-3), density=970.0))
    assert mesh.rest_length.tolist() == [1.0] * 3 and mesh.diameter.tolist() == [2e-3] * 3
    assert mesh.density.tolist() == [970.0] * 3


# --------------------------------- defect 13: the size check runs before anything is built

def test_too_fine_a_grid_is_refused_before_it_is_built():
    started = time.perf_counter()
    message = refused(lambda: pynet.rhombic_net(4, 56.0, grid=1e-5, mass=2), "rhombic_net", "grid", "1e-05",
                      f"{pynet.nets.MAX_NODES:.0e}")
    assert time.perf_counter() - started < 1.0
    # the message offers a grid that is accepted
    suggested = float(message.rsplit("at least about ", 1)[1].split(" m")[0])
    assert pynet.nets.node_count(4, pynet.nets.cells_per_side(4, 56.0, suggested * 1.01)) <= pynet.nets.MAX_NODES


@pytest.mark.parametrize("corners", [3, 4, 5, 6, 8])
@pytest.mark.parametrize("diameter, grid", [(14.0, 0.7), (3.0, 0.5), (2.0, 1.0), (10.0, 0.45)])
def test_node_count_in_closed_form_is_that_of_the_built_net(corners, diameter, grid):
    net = pynet.rhombic_net(corners, diameter, grid, mass=1.0)
    assert pynet.nets.node_count(corners, pynet.nets.cells_per_side(corners, diameter, grid)) == net.n_node


# ------------------------------------------ defect 20: paths as str, PathLike or bytes

@pytest.mark.parametrize("kind", ["str", "pathlib", "bytes"])
def test_run_takes_any_path_type(tmp_path, kind, monkeypatch):
    monkeypatch.chdir(tmp_path)
    case = pynet.Case(pynet.Mesh(**two_nodes(velocity=[[0, 0, 0], [1.0, 0, 0]], rest_length=[2.0])),
                      output=pynet.Output(t_end=0.01, interval=0.01))
    path = {"str": "out.nc", "pathlib": tmp_path / "out.nc", "bytes": b"out.nc"}[kind]
    with case.run(path) as ds:
        assert ds.attrs["status"] == "completed" and ds.sizes["time"] == 2
    assert (tmp_path / "out.nc").is_file()
    with pynet.open_dataset(path) as ds:
        assert float(ds.position[-1, 1, 0]) == pytest.approx(1.01, rel=1e-9)


def test_run_refuses_a_path_of_another_type(tmp_path):
    case = pynet.Case(pynet.Mesh(**two_nodes()), output=pynet.Output(t_end=0.01, interval=0.01))
    refused(lambda: case.run(3), "path", "int")


# ------------------------------- defect 19: open_dataset of a file that is not a trajectory

def test_open_dataset_of_a_file_that_is_not_netcdf(tmp_path):
    path = tmp_path / "notes.nc"
    path.write_bytes(b"these are notes, not a NetCDF file\n" * 10)
    refused(lambda: pynet.open_dataset(path), "open_dataset", str(path), "is not a NetCDF file")


def test_open_dataset_of_a_netcdf_file_that_is_not_a_trajectory(tmp_path):
    path = tmp_path / "mesh.nc"
    pynet.write_mesh(pynet.Mesh(**two_nodes()), path)
    refused(lambda: pynet.open_dataset(path), "open_dataset", str(path), "not a pynet trajectory", "pynet info")


# ---------------------------------- defect 23: the net carries the material it was sized for

def test_net_of_another_material_runs_that_material(tmp_path):
    """rhombic_net(mass=0.05, material=M) sizes the tethers for M's density;
    the case of that net runs M: the net weighs 0.05 kg (it weighed 0.0742 kg,
    Kevlar's density on M's diameter), and the tension law is M's. The net
    is stretched by 0.1 % at rest, so every element's tension at t = 0 is
    A E 1e-3 with M's modulus."""
    material = pynet.Material(density=970.0, modulus=100e9, damping_ratio=0.05)
    net = pynet.rhombic_net(4, 2.0, 0.5, mass=0.05, material=material)
    assert net.material == material and net.tether_mass() == pytest.approx(0.05, rel=1e-12)
    stretched = dataclasses.replace(net, position=1.001 * net.position)
    case = pynet.Case(stretched, output=pynet.Output(t_end=1e-5, interval=1e-5))
    assert case.material == material
    with case.run(tmp_path / "m.nc") as ds:
        assert float(ds.node_mass.sum()) == pytest.approx(0.05, rel=1e-12)
        np.testing.assert_allclose(ds.element_density.values, 970.0, rtol=0)
        np.testing.assert_allclose(ds.element_stress_coefficients.values[:, 0], 100e9, rtol=0)
        area = math.pi / 4 * net.attributes["tether_diameter"] ** 2
        np.testing.assert_allclose(ds.tension.values[0], area * 100e9 * 1e-3, rtol=1e-9)


def test_material_given_to_the_case_overrides_the_nets():
    """An explicit Case material is the user's choice (and what a sweep of material.* changes)."""
    net = pynet.rhombic_net(4, 2.0, 0.5, mass=0.05, material=pynet.Material(density=970.0))
    other = pynet.Material(damping_ratio=0.3)
    assert pynet.Case(net, material=other).material == other
    launched = pynet.Case(net, pynet.two_step(ignition_length=0.5, bullet_mass=0.1))
    assert launched.material.density == 970.0 and launched.mesh.material.density == 970.0
    # a mesh of the user's own, with no material, runs Kevlar 49 as before
    assert pynet.Case(pynet.Mesh(**two_nodes())).material == pynet.KEVLAR_49
