"""OpenMP in the core: it is on, OMP_NUM_THREADS is respected, and the
results do not depend on the thread count (docs/reliability.md, section 4).

The right-hand side gathers each node's forces from its own elements in a
fixed order and sums powers per block of fixed size, and every stage update
gives each component to one thread: so 1 and 2 threads must give the same
numbers to the bit. Each thread count runs in its own process
(OMP_NUM_THREADS is read when the extension loads). The net is large enough
that every parallel region is active (their thresholds: 2048 elements,
8192 position or state components).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import pynet
import pynet.testing.reference as ref

#: one run and two RHS per process: a flat square net (3025 nodes, 5940
#: elements) with bullets that have bluff drag, stowed nodes near the centre,
#: ground scene with air (every force term); then the orbit scene's RHS
SCRIPT = textwrap.dedent("""
    import json, sys, tempfile
    from pathlib import Path
    import numpy as np
    import pynet

    method, out = sys.argv[1], sys.argv[2]
    # "verlet-air4": Verlet with the air forces held for 4 steps (multirate air)
    method, _, held = method.partition("-air")
    air_interval = int(held or 1)
    mesh = pynet.square_net(diameter=30.0, grid=0.4, mass=0.3, corner_mass=0.5)
    n = mesh.n_node
    centre = mesh.position[mesh.attributes["centre_node"]]
    mesh.velocity = np.zeros_like(mesh.position)
    for corner in mesh.attributes["corner_nodes"]:
        radial = mesh.position[corner] - centre
        mesh.velocity[corner] = 12.0 * radial / np.linalg.norm(radial) + [0.0, 0.0, -4.0]
    mesh.drag_area[mesh.attributes["corner_nodes"]] = 0.01
    near = np.linalg.norm(mesh.position - centre, axis=1) < 1.0
    mesh.hold_group[near] = -2
    rng = np.random.default_rng(3)
    # RHS state: the flat net stretched by 1e-3 (every tether taut), random velocities
    y = np.concatenate([(centre + 1.001 * (mesh.position - centre)).ravel(), rng.normal(0.0, 2.0, 3 * n),
                        [0.0, 0.0, 0.0]])
    result = {"threads": pynet.threads(), "n_node": n, "n_element": mesh.n_element}
    with tempfile.TemporaryDirectory() as tmp:
        case = pynet.Case(mesh=mesh, scene=pynet.Scene(kind="ground"),
                          solver=pynet.Solver(method=method, rtol=1e-5, atol=1e-5, air_interval=air_interval),
                          output=pynet.Output(t_end=0.004, interval=0.002))
        ds = case.run(progress=False)
        arrays = {name: ds[name].values for name in ("position", "velocity", "tension", "energy_damping",
                                                     "energy_air", "energy_kinetic", "energy_elastic")}
        arrays["steps"] = np.array([ds.attrs["steps_accepted"], ds.attrs["steps_rejected"],
                                    ds.attrs["rhs_evaluations"]])
        for kind in ("ground", "orbit"):
            with case.replace(scene=pynet.Scene(kind=kind)).session(Path(tmp) / kind) as session:
                arrays[f"rhs_{kind}"] = session.rhs(0.05, y)
        arrays["y"] = y
    np.savez(out, **arrays)
    print(json.dumps(result))
""")


def run_with_threads(threads: int, method: str, tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    out = tmp_path / f"{method}_{threads}.npz"
    done = subprocess.run([sys.executable, "-P", "-c", SCRIPT, method, str(out)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1]), dict(np.load(out))


@pytest.mark.slow
def test_openmp_is_on_and_follows_omp_num_threads(tmp_path):
    for threads in (1, 2):
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        code = "import json, pynet; print(json.dumps(pynet.threads()))"
        done = subprocess.run([sys.executable, "-P", "-c", code], env=env, capture_output=True, text=True,
                              timeout=60)
        assert done.returncode == 0, done.stderr
        report = json.loads(done.stdout)
        assert report["openmp"] is True
        assert report["threads"] == threads


def test_thread_count_can_be_set_and_is_validated():
    before = pynet.threads()["threads"]
    try:
        assert pynet.threads(2)["threads"] == 2
        assert pynet.threads()["threads"] == 2
        assert pynet.threads(1)["threads"] == 1
    finally:
        pynet.threads(before)
    for bad in (-1, 1.5, "2", True):
        with pytest.raises(pynet.InputError, match="count must be an integer >= 0"):
            pynet.threads(bad)


def test_a_set_thread_count_holds_in_every_python_thread():
    """OpenMP keeps omp_set_num_threads per calling thread; pynet.threads(n)
    holds for runs advanced from any thread (the core's parallel regions
    name the count, num_threads), and every thread reports it."""
    code = textwrap.dedent("""
        import json, threading, pynet
        pynet.threads(1)
        seen = []
        worker = threading.Thread(target=lambda: seen.append(pynet.threads()["threads"]))
        worker.start(); worker.join()
        print(json.dumps([pynet.threads()["threads"], seen[0]]))
    """)
    done = subprocess.run([sys.executable, "-P", "-c", code], env=dict(os.environ, OMP_NUM_THREADS="2"),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == [1, 1]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("threads")
    return {(method, threads): run_with_threads(threads, method, tmp)
            for method in ("dopri5", "verlet", "verlet-air4") for threads in (1, 2)}


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dopri5", "verlet", "verlet-air4"])
def test_one_and_two_threads_give_identical_results(runs, method):
    (info1, one), (info2, two) = runs[(method, 1)], runs[(method, 2)]
    assert info1["threads"]["threads"] == 1 and info2["threads"]["threads"] == 2
    # every parallel region of the core is active at this size
    assert info1["n_element"] >= 2048 and 3 * info1["n_node"] >= 8192
    assert set(one) == set(two)
    for name in one:
        assert one[name].dtype == two[name].dtype and one[name].shape == two[name].shape, name
        assert one[name].tobytes() == two[name].tobytes(), f"{name} differs between 1 and 2 threads"
    # the run went somewhere: the bullets moved and the net's elements took tension
    assert np.ptp(one["position"][:, :, 0]) > 0 and one["tension"].max() > 0


def test_threaded_rhs_matches_the_numpy_reference(runs):
    """The 2-thread gather against the independent numpy model (same mesh, scene)."""
    _, two = runs[("verlet", 2)]
    mesh = pynet.square_net(diameter=30.0, grid=0.4, mass=0.3, corner_mass=0.5)
    centre = mesh.position[mesh.attributes["centre_node"]]
    mesh.drag_area[mesh.attributes["corner_nodes"]] = 0.01
    near = np.linalg.norm(mesh.position - centre, axis=1) < 1.0
    n, m = mesh.n_node, mesh.n_element
    material = pynet.KEVLAR_49
    y = two["y"]
    position, velocity = y[:3 * n].reshape(n, 3), y[3 * n:6 * n].reshape(n, 3)
    for kind in ("ground", "orbit"):
        scene = pynet.Scene(kind=kind)
        model = ref.ReferenceModel(
            element_nodes=mesh.element_nodes, rest_length=mesh.rest_length, diameter=mesh.diameter,
            density=np.full(m, material.density), modulus=np.full(m, material.modulus),
            stress_coefficients=np.broadcast_to(material.coefficients(), (m, 4)),
            damping_ratio=np.full(m, material.damping_ratio), point_mass=mesh.point_mass,
            drag_area=mesh.drag_area, free=np.ones(n, bool), scene=kind, gravity=scene.gravity,
            air_density=scene.air_density, wind=scene.wind, mu=scene.mu, orbit_radius=scene.orbit_radius)
        # the numpy model has no canister: compare where no stowed node takes part
        touched = near.copy()
        for a, b in mesh.element_nodes:
            if near[a] or near[b]:
                touched[a] = touched[b] = True
        a_ref = ref.accelerations(model, 0.05, position, velocity)
        a_fortran = two[f"rhs_{kind}"][3 * n:6 * n].reshape(n, 3)
        scale = np.max(np.abs(a_ref[~touched]))
        assert scale > 0
        assert np.max(np.abs(a_fortran[~touched] - a_ref[~touched])) <= 1e-11 * scale, kind
