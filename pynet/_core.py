"""The only module that imports the compiled extension.

It converts Fortran status codes and messages into typed exceptions and runs a
case file one output record at a time, so that a progress bar can advance and
Ctrl-C closes the output file cleanly before KeyboardInterrupt propagates.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sys
import sysconfig
import threading
import warnings
from pathlib import Path

import numpy as np

# Threads that wait at a barrier spin briefly, then sleep, unless the user
# chose otherwise: on a shared machine (other jobs on the cores) long-spinning
# waiters made a 2-thread right-hand side 5-30x slower than one thread, while
# sleeping ones kept it at par; but sleeping at once made 2 threads slower
# than 1 on an idle machine too (0.56-0.73x: a futex wake-up per barrier, a few
# barriers a step). A spin of 10,000 rounds (microseconds) gives 1.62-1.69x on
# 2 threads idle and no collapse under load (docs/performance.md, section 1d).
# Read by libgomp when the extension loads, so set before the import below.
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    os.environ.setdefault("GOMP_SPINCOUNT", "10000")

from . import _pynet  # noqa: E402
from .exceptions import AccuracyWarning, InputError, SolverError, from_status

__all__ = ["run_namelist", "check_case", "Session", "version", "threads", "executable", "NETCDF_LOCK",
           "Terminated"]

# netCDF-C and HDF5 are not thread-safe, and a process holds two copies of
# them: the system's, linked by the Fortran core, and the ones netCDF4-python
# bundles (write_mesh, read_mesh, xarray's netcdf4 engine). netCDF4-python
# releases the GIL inside its library calls and api_advance releases it too,
# so two threads could be inside one copy at once: Case.run in two threads
# crashed in write_mesh (SIGSEGV/SIGBUS). Every pynet use of netCDF4-python
# and every extension call therefore takes this one lock. It is xarray's own
# HDF5 lock, so that xarray's lazy reads in another thread queue behind it.
# Not reentrant: take it around leaf calls only.
try:
    from xarray.backends.locks import HDF5_LOCK as NETCDF_LOCK
except ImportError:  # pragma: no cover - xarray is a dependency
    NETCDF_LOCK = threading.Lock()


class _CoreThread:
    """One thread of its own that makes every call into the extension.

    HDF5 keeps its error-printing switch per thread; netCDF-C turns printing
    off only in the thread that first opens a netCDF-4 file. A run opened from
    any other thread printed an HDF5-DIAG block for every optional attribute
    netCDF-C probes (36 per run in a mesh file). With every call made here,
    the core's netCDF-C only ever sees this thread. Re-created after fork."""

    def __init__(self):
        self.thread = None
        self.calls = None

    def call(self, function, *args):
        if threading.current_thread() is self.thread:
            return function(*args)
        if self.thread is None or not self.thread.is_alive():
            import queue

            self.calls = queue.SimpleQueue()
            self.thread = threading.Thread(target=self._serve, args=(self.calls,), name="pynet-core",
                                           daemon=True)
            self.thread.start()
        done = threading.Event()
        box = []
        self.calls.put((function, args, box, done))
        # an Event's wait is interruptible: Ctrl-C raises here while the call
        # finishes in the core thread, and the next call (the close) waits for it
        done.wait()
        result, error = box
        if error is not None:
            raise error
        return result

    @staticmethod
    def _serve(calls):
        while True:
            function, args, box, done = calls.get()
            try:
                box[:] = [function(*args), None]
            except BaseException as error:  # handed to the caller
                box[:] = [None, error]
            done.set()

    def forget(self):
        self.thread = None


_CORE_THREAD = _CoreThread()
os.register_at_fork(after_in_child=_CORE_THREAD.forget)


def _api(name: str, *args):
    """Call the extension's ``name`` in the core thread, under the netCDF lock."""
    with NETCDF_LOCK:
        return _CORE_THREAD.call(getattr(_pynet.pynet_api, name), *args)


def _text(raw) -> str:
    if isinstance(raw, (bytes, np.bytes_)):
        raw = os.fsdecode(bytes(raw).rstrip(b"\x00 "))
    elif isinstance(raw, np.ndarray):
        raw = raw.tobytes().decode("utf-8", "replace")
    return str(raw).strip().rstrip("\x00").strip()


def _check(stat: int, errmsg) -> None:
    if stat != 0:
        raise from_status(int(stat), _text(errmsg))


def version() -> str:
    """The version compiled into the Fortran core."""
    return _text(_api("api_version"))


def check_case(namelist_path: str | os.PathLike, build: bool = True) -> str:
    """Read and check a case file as a run would, without running it, and
    return its effective namelist (every key in effect, defaults included).

    The Fortran reader does it all: the namelist and the mesh file, and with
    ``build`` the model built from them and the solver's knobs against the
    method; a refusal raises as a run's would.
    """
    effective, stat, errmsg = _api("api_check_case", os.fsencode(namelist_path), int(bool(build)))
    _check(stat, errmsg)
    return _text(effective)


def threads(count: int = 0) -> dict:
    """OpenMP of the Fortran core: ``{"openmp": bool, "threads": int, "proc_bind": str}``.

    ``threads`` is the count the core's next parallel region uses: the
    ``OMP_NUM_THREADS`` of the process when the extension was loaded (default:
    one per core). ``count >= 1`` sets it first, for the rest of the process
    and every thread (the core's parallel regions name the count: OpenMP's
    own ``omp_set_num_threads`` holds only for the calling thread); 0 only
    reports. ``proc_bind`` is the
    ``OMP_PROC_BIND`` policy in force ("false" when unset). Results are the
    same to the bit for any count (docs/reliability.md).
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise InputError(f"threads: count must be an integer >= 0 (0 = keep the current count), got {count!r}")
    used, openmp, bind = _api("api_threads", int(count))
    return {"openmp": bool(openmp), "threads": int(used), "proc_bind": _text(bind)}


class Session:
    """A run inside the Fortran core, behind an integer handle.

    Use as a context manager: leaving the block closes the file, marking it
    ``interrupted`` if the run had not reached ``t_end``.
    """

    def __init__(self, namelist_path: str | os.PathLike, output_path: str | os.PathLike = "",
                 overwrite: bool = False):
        self.handle = 0
        self.n_records = 0
        self.output_path = os.fspath(output_path)
        self.done = False
        # Ctrl-C during api_open would surface as KeyboardInterrupt just after
        # the call returns, before its handle is stored, and the run's file
        # would never be closed: hold the signal until the handle is safe
        with _sigint_held() as held:
            # bytes, so that any path the file system takes (non-ASCII too) crosses f2py
            handle, n_records, stat, errmsg = _api(
                "api_open",
                os.fsencode(namelist_path), os.fsencode(output_path), int(bool(overwrite)))
            if stat == 0:
                self.handle = int(handle)
                self.n_records = int(n_records)
        try:
            held.deliver()
        except BaseException:
            self.close()
            raise
        _check(stat, errmsg)

    def advance(self, max_records: int = 1) -> bool:
        """Compute up to ``max_records`` records; True when the run has ended."""
        done, stat, errmsg = _api("api_advance", self.handle, int(max_records))
        if stat != 0:
            self.done = True
            error = from_status(int(stat), _text(errmsg))
            if isinstance(error, SolverError):
                error.path = self.output_path or None
            raise error
        self.done = bool(done)
        return self.done

    def progress(self) -> tuple[int, int, float]:
        """(records written, records in all, integrator time [s])."""
        done, total, t, stat, errmsg = _api("api_progress", self.handle)
        _check(stat, errmsg)
        return int(done), int(total), float(t)

    def statistics(self) -> dict[str, int]:
        """Accepted and rejected steps and right-hand-side evaluations so far."""
        accepted, rejected, rhs, stat, errmsg = _api("api_statistics", self.handle)
        _check(stat, errmsg)
        return {"steps_accepted": int(accepted), "steps_rejected": int(rejected),
                "rhs_evaluations": int(rhs)}

    def energy_closure(self) -> tuple[float, str]:
        """The energy budget's worst drift over the records written, relative
        to the largest kinetic + elastic energy, and its warning ("" if none)."""
        closure, warning, stat, errmsg = _api("api_energy_closure", self.handle)
        _check(stat, errmsg)
        return float(closure), _text(warning)

    def state_size(self) -> int:
        n, stat, errmsg = _api("api_state_size", self.handle)
        _check(stat, errmsg)
        return int(n)

    def rhs(self, t: float, y: np.ndarray, repeat: int = 1) -> np.ndarray:
        """The model's right-hand side at (t, y). y is node-major: positions
        (n, 3) in C order, then velocities, then the three quadratures (the
        core's own state is (n, 3) column-major; docs/architecture.md)."""
        y = np.ascontiguousarray(y, dtype=np.float64)
        dydt, stat, errmsg = _api("api_evaluate_rhs", self.handle, float(t), y, int(repeat))
        _check(stat, errmsg)
        return dydt

    def set_quadratures(self, on: bool) -> None:
        """Compute (True, the default) or skip the energy quadratures' powers in
        the right-hand side; skipping only serves to measure their cost."""
        stat, errmsg = _api("api_set_quadratures", self.handle, int(bool(on)))
        _check(stat, errmsg)

    def close(self) -> None:
        """Close the file (as ``interrupted`` if the run had not ended) and free
        the handle. Raises OutputError if the file could not be closed (a full
        disk): its records synced before stay readable."""
        if self.handle:
            with _sigint_held() as held:  # a Ctrl-C here must neither skip the close nor repeat it
                handle, self.handle = self.handle, 0
                stat, errmsg = _api("api_close", handle)
            held.deliver()
            _check(stat, errmsg)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


class Terminated(KeyboardInterrupt):
    """SIGTERM during a run, taken as Ctrl-C is: the file is closed as
    ``interrupted``. ``signum`` says which (the CLI exits with 128 + it)."""

    signum = signal.SIGTERM


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """For the block, SIGTERM raises Terminated (where Python's default would
    kill the process at once and leave the file ``running``); a second one
    kills. Only in the main thread, and only over the default disposition."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) != signal.SIG_DFL):
        yield
        return

    def terminate(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise Terminated()

    signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


_HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _HeldSigint:
    """SIGINTs and SIGTERMs received while held, and their delivery to the previous handlers."""

    def __init__(self):
        self.previous = {}
        self.received = []

    def hold(self, signum, frame):
        if signum not in self.received:
            self.received.append(signum)

    def deliver(self) -> None:
        received, self.received = self.received, []
        for signum in received:
            previous = self.previous.get(signum)
            if callable(previous):
                previous(signum, None)  # Python's default SIGINT handler raises KeyboardInterrupt
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signum)


@contextlib.contextmanager
def _sigint_held():
    """Hold SIGINT and SIGTERM for the block; call ``deliver()`` after it. Only
    the main thread receives signals (and may set handlers): elsewhere nothing
    is held."""
    held = _HeldSigint()
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    for signum in _HELD_SIGNALS:
        previous = signal.getsignal(signum)
        if previous is not None:  # a handler installed outside Python: leave it alone
            held.previous[signum] = previous
            signal.signal(signum, held.hold)
    try:
        yield held
    finally:
        for signum, previous in held.previous.items():
            signal.signal(signum, previous)


def run_namelist(namelist_path, output_path="", overwrite=False, progress=True) -> dict[str, int]:
    """Run a case file to its end, writing the NetCDF output.

    Returns the solver statistics. A failure raises (SolverError keeps the
    partial file); Ctrl-C closes the file as ``interrupted`` and re-raises,
    and so does SIGTERM (as Terminated, a KeyboardInterrupt).
    """
    with _sigterm_as_interrupt(), Session(namelist_path, output_path, overwrite) as session:
        bar = _progress_bar(session.n_records, progress)
        try:
            done = False
            while not done:
                done = session.advance(1)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(t=f"{session.progress()[2]:.4g} s", refresh=False)
        finally:
            if bar is not None:
                bar.close()
        statistics = session.statistics()
        statistics["energy_closure"], warning = session.energy_closure()
        if warning:
            warnings.warn(AccuracyWarning(warning), stacklevel=2)
        return statistics


def _progress_bar(total, enabled):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=1, unit="record", desc="pynet", file=sys.stderr)


def executable() -> str:
    """Path of the installed ``pynet-run`` executable.

    Looked for beside the interpreter, on PATH, and (editable installs) in the
    meson build folder that holds the extension.
    """
    names = ["pynet-run"]
    folders = (sysconfig.get_path("scripts"), str(Path(sys.executable).parent),
               str(Path(_pynet.__file__).parent))
    for folder in folders:
        for name in names:
            candidate = Path(folder) / name
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return str(candidate)
    found = shutil.which("pynet-run")
    if found:
        return found
    raise FileNotFoundError("pynet-run is not installed (pip install . installs it beside python)")
