"""pynet: space-net deployment simulator.

A lumped-parameter tether net (Fortran 2008 core, Dormand–Prince 5(4)),
driven from Python or from the ``pynet-run`` namelist executable, writing
NetCDF trajectories analysed with xarray. See README.md.
"""

from ._core import Session, threads, version as _core_version
from .case import Case, Output, Scene, Solver, Trigger
from .dataset import energy_budget, momentum, open_dataset
from . import indexes  # registers the ds.pynet accessor
from .exceptions import AccuracyWarning, InputError, OutputError, PynetError, SolverError
from .launch import Canister, OneStep, TwoStep, equal_energy_bullet_mass, one_step, stow, two_step
from .mesh import KEVLAR_49, Material, Mesh, read_mesh, write_mesh
from .nets import rhombic_net, square_net
from .sweep import sweep
from .ensemble import Perturbation, ensemble, error_against_spread
from .animation import animate
from .paraview import export_paraview

__version__ = _core_version()

__all__ = [
    "Case", "Scene", "Solver", "Output", "Trigger", "Session", "threads",
    "Mesh", "Material", "KEVLAR_49", "square_net", "rhombic_net", "read_mesh", "write_mesh",
    "Canister", "OneStep", "TwoStep", "one_step", "two_step", "stow", "equal_energy_bullet_mass",
    "open_dataset", "energy_budget", "momentum", "indexes", "sweep", "ensemble", "Perturbation",
    "error_against_spread", "animate", "export_paraview",
    "PynetError", "InputError", "OutputError", "SolverError", "AccuracyWarning",
    "__version__",
]
