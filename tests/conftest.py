"""What several test files share: the Dask cluster of the sweep and ensemble
tests, the small net of the error and reliability tests, and the ``slow``
marker's meaning.

``slow`` marks the tests that take more than about 2 s each here (a Dask
cluster, a notebook, kill or memory experiments, the Fortran unit build):
``pytest -q -m "not slow"`` is the everyday command, CI (``.ci/run``) runs
everything. The marker is registered in pyproject.toml. Most carry it by
``@pytest.mark.slow``; every test that uses a ``cluster`` fixture (this
file's, or test_cf.py's own) gets it here, in pytest_collection_modifyitems:
starting the workers alone takes seconds, and a cluster test left in the
quick run would pay the start-up another one had been marked for.

The builders are plain functions, imported by the files that use them
(``from tests.conftest import small_net``: pytest's importlib mode registers
this file in sys.modules as ``tests.conftest``), because they are also
called at import time and inside other builders, where a fixture cannot be.
"""

from __future__ import annotations

import numpy as np
import pytest

import pynet


def small_net(speed=5.0, shrink=0.5):
    """A 3x3-node square net (12 elements), compacted about its centre so
    every element is slack, with the corners moving outward at ``speed``
    [m/s]: a cheap run that snaps taut."""
    mesh = pynet.square_net(diameter=2.0, grid=0.5, mass=0.01, corner_mass=0.1)
    centre = mesh.position[mesh.attributes["centre_node"]]
    mesh.position = centre + shrink * (mesh.position - centre)
    velocity = np.zeros_like(mesh.position)
    for corner in mesh.attributes["corner_nodes"]:
        radial = mesh.position[corner] - centre
        velocity[corner] = speed * radial / np.linalg.norm(radial)
    mesh.velocity = velocity
    mesh.validate()
    return mesh


@pytest.fixture(scope="module")
def cluster():
    """A local Dask cluster (2 process workers, 1 thread each), one per test
    module, reached by its address as an existing cluster would be."""
    # a declared dependency: missing, the tests that use the cluster fail, not skip
    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as local:
        yield local


def pytest_collection_modifyitems(items):
    for item in items:
        if "cluster" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)
