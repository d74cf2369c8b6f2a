"""Typed errors raised by pynet.

The Fortran core returns a status code and a message; :func:`pynet._core._check`
turns them into one of these. Each maps to a code of ``fortran/core/pynet_error.f90``.
"""


class PynetError(Exception):
    """Base class of every error pynet raises on purpose."""


class InputError(PynetError, ValueError):
    """Bad input: a parameter out of its range, an inconsistent mesh, an unknown key."""


class OutputError(PynetError, OSError):
    """A file could not be read or written (missing mesh file, existing output)."""


class SolverError(PynetError, RuntimeError):
    """The run failed midway: step-size underflow, too many steps, a diverging state.

    The output file is kept; it holds every record written before the failure
    and its ``status`` attribute says ``failed`` with the diagnosis.
    """

    def __init__(self, message, path=None):
        super().__init__(message)
        #: the NetCDF file holding the records written before the failure
        self.path = path


class AccuracyWarning(UserWarning):
    """A run completed, but a check of its result failed: its energy budget
    is open by more than 1e-2 of the largest kinetic + elastic energy
    (fortran/core/pynet_budget.f90), so the integrator did not resolve the
    motion. The file's ``warning`` attribute says the same."""


#: status code of the Fortran core -> exception class
_BY_CODE = {1: InputError, 2: OutputError, 3: SolverError, 4: SolverError, 5: SolverError}


def from_status(code: int, message: str) -> PynetError:
    """The exception for a Fortran status code."""
    return _BY_CODE.get(code, PynetError)(message)
