"""pynet: space-net deployment simulator.

A lumped-parameter tether net (Fortran 2008 core, Dormand–Prince 5(4)),
driven from Python or from the ``pynet-run`` namelist executable, writing
NetCDF trajectories analysed with xarray. See README.md.
"""

import importlib.util as _importlib_util
from pathlib import Path as _Path

# The compiled extension is built by meson-python into the installed package;
# the source folder has none. Run from the repository root (`python -c`,
# `python -m pytest`), Python imports that folder in place of the installed
# package and then fails deep inside with "most likely due to a circular
# import": say what really happened, and how to get out of it.
if _importlib_util.find_spec(f"{__name__}._pynet") is None:
    raise ImportError(
        f"pynet is imported from the source folder {_Path(__file__).parent}, which has no compiled "
        "extension (pynet._pynet) and shadows the installed package: run from another folder "
        "(run the tests with `pytest`, not `python -m pytest`), or install pynet editable "
        "(pip install --no-build-isolation -e .)", name=f"{__name__}._pynet")

from ._core import Session, threads, version as _core_version
from .case import Case, Contact, Output, Scene, Solver, Trigger
from .dataset import energy_budget, momentum, open_dataset
from . import indexes  # registers the ds.pynet accessor
from .exceptions import AccuracyWarning, InputError, OutputError, PynetError, SolverError
from .launch import Canister, OneStep, TwoStep, equal_energy_bullet_mass, one_step, stow, two_step
from .mesh import KEVLAR_49, Material, Mesh, read_mesh, write_mesh
from .nets import rhombic_net, square_net
from .fidelity import equivalent_case, equivalent_net
from .sweep import sweep
from .ensemble import Perturbation, distribution_verdict, ensemble, error_against_spread, recommend
from .animation import animate
from .paraview import export_paraview

__version__ = _core_version()

__all__ = [
    "Case", "Scene", "Solver", "Output", "Contact", "Trigger", "Session", "threads",
    "Mesh", "Material", "KEVLAR_49", "square_net", "rhombic_net", "read_mesh", "write_mesh",
    "equivalent_net", "equivalent_case",
    "Canister", "OneStep", "TwoStep", "one_step", "two_step", "stow", "equal_energy_bullet_mass",
    "open_dataset", "energy_budget", "momentum", "indexes", "sweep", "ensemble", "Perturbation",
    "error_against_spread", "distribution_verdict", "recommend", "animate", "export_paraview",
    "PynetError", "InputError", "OutputError", "SolverError", "AccuracyWarning",
    "__version__",
]
