"""Parameter sweeps on Dask: one run per task, the same code on a laptop and on a cluster.

``pynet.sweep(base, grid, folder=...)`` runs one case per combination of
parameter values, each as a ``dask.distributed`` task writing its own
NetCDF file, and returns one ``xarray.Dataset`` of the runs' indexes with the
swept parameters as dimensions (docs/sweeps.md).

- ``base`` is a :class:`pynet.Case` whose fields the parameters change
  (dotted names: ``launch.angle``, ``solver.rtol``, ``scene.air_density``,
  ``material.damping_ratio`` — ``tether.`` is accepted for ``material.``),
  or a function returning a Case whose keyword arguments the parameters are
  (for changes a field cannot express: the net's corner count, a bullet mass
  that follows it).
- By default the tasks run on a ``LocalCluster`` of process workers with one
  thread each (the Fortran run holds the process; threads would only
  compete for the core) and ``OMP_NUM_THREADS=1``; with a scheduler address
  (or a ``distributed.Client``) they run on that cluster.
- A run's file is named by its parameters and records them (global
  attributes ``sweep_parameters``, JSON, and ``sweep_case_fingerprint``, a
  hash of everything the run reads, written when the file is created). A
  sweep started again reuses every file whose ``status`` is ``completed``
  (written when the core closes the file at t_end) and whose fingerprint
  matches, and runs the rest; a failed run is recorded with its error and
  the sweep goes on.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import inspect
import itertools
import json
import logging
import math
import os
import re
import time
from pathlib import Path

import numpy as np
import xarray as xr

from . import _core
from .case import Case
from .exceptions import InputError

__all__ = ["sweep", "apply_changes", "case_fingerprint", "open_trajectories", "run_file", "to_file", "from_file",
           "RESULT_FILE"]

#: the sweep's index Dataset, written into the sweep folder
RESULT_FILE = "sweep.nc"
#: the CF version sweep.nc follows: that of the trajectory files, the newest the checker knows
CONVENTIONS = "CF-1.8"
#: top-level Case fields a dotted parameter may start with (``tether`` is the namelist's name of ``material``)
_CASE_GROUPS = {"launch": "launch", "scene": "scene", "material": "material", "tether": "material",
                "solver": "solver", "output": "output", "contact": "contact"}
#: environment of the default LocalCluster's workers: one OpenMP thread per process worker
WORKER_ENV = {"OMP_NUM_THREADS": "1"}
#: thread-count variables of this process that a LocalCluster would change
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")


# ------------------------------------------------------------------ parameters
def _plain(value):
    """A parameter value as a plain Python scalar (JSON, NetCDF and file names)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return tuple(_plain(v) for v in value)
    return value


def _replaced(obj, path, value, name):
    """``obj`` (a frozen dataclass) with the field at ``path`` set to ``value``."""
    names = [f.name for f in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else []
    if path[0] not in names:
        raise InputError(f"sweep: unknown parameter {name!r}: {type(obj).__name__} has no field {path[0]!r}; "
                         f"its fields are: {', '.join(names)}")
    if len(path) == 1:
        return dataclasses.replace(obj, **{path[0]: value})
    return dataclasses.replace(obj, **{path[0]: _replaced(getattr(obj, path[0]), path[1:], value, name)})


def apply_changes(base, changes: dict) -> Case:
    """The case of one run: ``base(**changes)`` for a function, else ``base``
    with each dotted field changed (the launch applied again to the design net)."""
    if not isinstance(base, Case):
        case = base(**changes)
        if not isinstance(case, Case):
            raise InputError(f"sweep: the base function must return a pynet.Case, got {type(case).__name__}")
        return case
    groups = {}
    for name, value in changes.items():
        group, *path = name.split(".")
        if group not in _CASE_GROUPS or not path:
            raise InputError(f"sweep: unknown parameter {name!r}: a parameter of a Case is "
                             f"'<group>.<field>' with group one of {', '.join(_CASE_GROUPS)}")
        group = _CASE_GROUPS[group]
        current = groups.get(group, getattr(base, group))
        if current is None:
            hint = ("give the base case a pynet.Contact(...) to sweep its fields" if group == "contact" else
                    "a case read from a namelist has no launch object: sweep a function instead")
            raise InputError(f"sweep: parameter {name!r}: the base case has no {group} ({hint})")
        groups[group] = _replaced(current, path, value, name)
    return base.replace(**groups) if groups else base


def _check_names(base, names) -> None:
    """Refuse unknown parameter names before anything is submitted."""
    if isinstance(base, Case):
        for name in names:
            group, *path = name.split(".")
            if group not in _CASE_GROUPS or not path:
                apply_changes(base, {name: None})  # raises the InputError naming it
            obj = getattr(base, _CASE_GROUPS[group])
            if obj is None:
                apply_changes(base, {name: None})  # raises: the base case has no such group
            for part in path:
                if obj is None or not dataclasses.is_dataclass(obj):
                    break
                known = [f.name for f in dataclasses.fields(obj)]
                if part not in known:
                    raise InputError(f"sweep: unknown parameter {name!r}: {type(obj).__name__} has no field "
                                     f"{part!r}; its fields are: {', '.join(known)}")
                obj = getattr(obj, part)
        return
    if not callable(base):
        raise InputError(f"sweep: base must be a pynet.Case or a function returning one, got {type(base).__name__}")
    try:
        signature = inspect.signature(base)
    except (TypeError, ValueError):
        return
    function = getattr(base, '__name__', 'the base')
    if not any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values()):
        for name in names:
            if name not in signature.parameters:
                raise InputError(f"sweep: unknown parameter {name!r}: {function}() "
                                 f"takes {', '.join(signature.parameters)}")
    try:
        signature.bind(**{name: None for name in names})
    except TypeError as error:  # a required argument no swept parameter gives
        raise InputError(f"sweep: {function}() cannot be called with the swept parameters "
                         f"{', '.join(names) or '(none)'}: {error}") from None


def case_fingerprint(case: Case) -> str:
    """SHA-256 of everything a run reads: pynet's version, the effective
    namelist (output file name aside) and every array and attribute of the mesh."""
    digest = hashlib.sha256()
    # the code that ran it: a file written by another version is not this run
    digest.update(f"pynet {_core.version()}".encode())
    namelist = case.to_namelist("mesh.nc")
    namelist["output"]["file"] = "run.nc"
    namelist["output"]["overwrite"] = False
    digest.update(str(namelist).encode())
    mesh = case.initial_mesh  # the mesh file a run reads
    for item in dataclasses.fields(mesh):
        value = getattr(mesh, item.name)
        if isinstance(value, np.ndarray):
            digest.update(f"{item.name}{value.dtype.str}{value.shape}".encode())
            digest.update(np.ascontiguousarray(value).tobytes())
        elif value is None:
            digest.update(f"{item.name}:None".encode())
        else:
            digest.update(f"{item.name}:{json.dumps(value, sort_keys=True, default=str)}".encode())
    return digest.hexdigest()


def run_file(changes: dict) -> str:
    """File name of the run with these parameter values: a hash of them, so a
    grid edited between restarts still finds the runs it shares."""
    text = json.dumps({k: _plain(v) for k, v in changes.items()}, sort_keys=True)
    return f"run-{hashlib.sha256(text.encode()).hexdigest()[:16]}.nc"


# ---------------------------------------------------------------- one task
def _completed_run(path: str, fingerprint: str) -> bool:
    """The file is a complete run of this case (restart validity)."""
    import netCDF4

    if not os.path.isfile(path):
        return False
    try:
        with netCDF4.Dataset(path) as nc:
            return (getattr(nc, "status", "") == "completed"
                    and getattr(nc, "sweep_case_fingerprint", "") == fingerprint)
    except OSError:  # truncated or being written by a run that was killed
        return False


def _recorded(case: Case, changes: dict, fingerprint: str) -> Case:
    """The case with the swept parameters and its fingerprint among the mesh
    attributes, which the core copies into the run's file when it creates it
    (so nothing is written into the file after the core has closed it)."""
    attributes = {**case.mesh.attributes,
                  "sweep_parameters": json.dumps({k: _plain(v) for k, v in changes.items()}, sort_keys=True),
                  "sweep_case_fingerprint": fingerprint}
    # on the net as given: a launch keeps it in the state it makes
    return dataclasses.replace(case, mesh=dataclasses.replace(case.mesh, attributes=attributes))


#: the solver's effort, from a run file's global attributes: the cost of a setting
_EFFORT = {"rhs_evaluations": "right-hand-side evaluations of the run",
           "steps_accepted": "integrator steps accepted in the run",
           "steps_rejected": "integrator steps rejected in the run"}


def _indexes(path, fraction, time_series, indexes=None):
    """The run's scalar indexes (and time series) as plain values, for the client.

    ``indexes``: a function Dataset -> Dataset to use instead of pynet's
    (its variables without dimensions are scalars, those over ``time`` series)."""
    from .dataset import open_dataset
    from .indexes import summary, time_series as series_of

    with open_dataset(path) as ds:
        if indexes is None:
            scalars = summary(ds, fraction)
            series = series_of(ds) if time_series else None
        else:
            computed = indexes(ds)
            scalars = computed[[n for n in computed.data_vars if computed[n].dims == ()]]
            series = computed[[n for n in computed.data_vars if computed[n].dims == ("time",)]]
        out = {"summary": {name: (float(scalars[name]), dict(scalars[name].attrs)) for name in scalars.data_vars},
               "series": None}
        for name, long_name in _EFFORT.items():
            if name in ds.attrs:
                # "_total": the file's own variable of that name is the counter at each record
                out["summary"][f"{name}_total"] = (float(ds.attrs[name]), {"units": "1", "long_name": long_name})
        if "cpu_time_s" in ds.attrs:  # the run's own process CPU time, also when the file is reused
            out["summary"]["cpu_time_s"] = (float(ds.attrs["cpu_time_s"]),
                                            {"units": "s", "long_name": "process CPU time of the run"})
        if series is not None and series.data_vars:
            out["series"] = {"time": ds.time.values.copy(),
                             **{name: (series[name].values.copy(), dict(series[name].attrs))
                                for name in series.data_vars}}
    return out


#: the payloads this worker process has unpickled: sha256 -> (base, indexes)
_PAYLOADS: dict = {}


def _payload(blob: bytes):
    """(base, indexes) from the bytes the client made with cloudpickle (unpickled once per worker)."""
    import cloudpickle

    key = hashlib.sha256(blob).hexdigest()
    payload = _PAYLOADS.get(key)  # one lookup: another thread may clear the cache meanwhile
    if payload is None:
        payload = cloudpickle.loads(blob)
        _PAYLOADS.clear()  # one sweep at a time per worker
        _PAYLOADS[key] = payload
    return payload


def _run_task(blob: bytes, changes: dict, path: str, fraction: float, time_series: bool) -> dict:
    """One run on a worker: build its case, reuse a valid file or run it, return its indexes.

    Never raises for a failed run: the error is returned, so one bad case does
    not stop the sweep (and Dask does not retry what would fail again)."""
    record = {"changes": changes, "file": path, "status": "failed", "error": "", "reused": False,
              "wall_time_s": math.nan, "summary": {}, "series": None}
    started = time.perf_counter()
    try:
        base, indexes = _payload(blob)
        case = apply_changes(base, changes)
        fingerprint = case_fingerprint(case)
        if _completed_run(path, fingerprint):
            record["reused"] = True
        else:
            _recorded(case, changes, fingerprint).run(path, overwrite=True).close()
            record["wall_time_s"] = time.perf_counter() - started
        record.update(_indexes(path, fraction, time_series, indexes))
        record["status"] = "completed"
    except Exception as error:  # recorded, not raised: the sweep goes on
        record["error"] = f"{type(error).__name__}: {error}"
    return record


# ---------------------------------------------------------------- the client
@contextlib.contextmanager
def _client(scheduler, n_workers):
    """A distributed Client: on ``scheduler`` (an address or a Client), else on a
    LocalCluster of ``n_workers`` one-thread process workers made for this sweep."""
    from distributed import Client, LocalCluster

    if scheduler is not None and hasattr(scheduler, "submit"):
        yield scheduler
        return
    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    if n_workers is None:
        n_workers = os.cpu_count() or 1
    if isinstance(n_workers, bool) or not (isinstance(n_workers, (int, np.integer)) and n_workers >= 1):
        raise InputError(f"sweep: n_workers must be an integer >= 1, got {n_workers!r}")
    # dask's nanny sets OMP_NUM_THREADS and its kin to 1 in *this* process's
    # environment to pass them to the workers, and leaves them there: every
    # pynet-run started from this process afterwards would run on one thread
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    try:
        with LocalCluster(n_workers=int(n_workers), threads_per_worker=1, processes=True, env=WORKER_ENV,
                          dashboard_address=":0", silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
            yield client
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _announce_dashboard(kind: str, client) -> None:
    """Where to watch the tasks: the Dask dashboard (served with bokeh, a
    dependency of pynet), on stderr beside the progress bar."""
    import sys

    link = getattr(client, "dashboard_link", None)
    if link:
        print(f"pynet {kind}: Dask dashboard at {link}", file=sys.stderr, flush=True)


def _combinations(grid, changes):
    """(dims, coords, list of change dicts in C order)."""
    if (grid is None) == (changes is None):
        raise InputError("sweep: give a grid (dict name -> values) or changes (list of dicts), one of them")
    if grid is not None:
        if not isinstance(grid, dict) or not grid:
            raise InputError("sweep: grid must be a non-empty dict: parameter name -> list of values")
        coords = {}
        for name, values in grid.items():
            values = [_plain(v) for v in (values.tolist() if isinstance(values, np.ndarray) else list(values))]
            if not values:
                raise InputError(f"sweep: grid parameter {name!r} has no values")
            if len(set(map(repr, values))) != len(values):
                raise InputError(f"sweep: grid parameter {name!r} repeats a value: {values}")
            coords[name] = values
        dims = tuple(coords)
        runs = [dict(zip(dims, combo)) for combo in itertools.product(*coords.values())]
        return dims, coords, runs
    changes = [dict(c) for c in changes]
    if not changes:
        raise InputError("sweep: changes must be a non-empty list of dicts")
    names = list(changes[0])
    for k, item in enumerate(changes):
        if list(item) != names and set(item) != set(names):
            raise InputError(f"sweep: every change must set the same parameters ({', '.join(names)}); "
                             f"change {k} sets {', '.join(item)}")
    runs = [{name: _plain(item[name]) for name in names} for item in changes]
    if len({run_file(r) for r in runs}) != len(runs):
        raise InputError("sweep: two changes set the same parameter values")
    return ("run",), {name: ("run", [r[name] for r in runs]) for name in names}, runs


def sweep(base, grid: dict | None = None, *, changes: list[dict] | None = None,
          folder: str | os.PathLike, scheduler=None, n_workers: int | None = None,
          time_series: bool = False, trajectories: bool = False, fraction: float | None = None,
          indexes=None, units: dict[str, str] | None = None, progress: bool = False) -> xr.Dataset:
    """Run ``base`` once per parameter combination, one Dask task per run.

    ``grid`` (dict name -> values) sweeps the outer product, the parameters
    becoming the result's dimensions in the given order; ``changes`` (list of
    dicts, each setting the same names) runs those, along a ``run`` dimension
    with the parameters as its coordinates. Each run writes
    ``folder/run-<hash>.nc``; the result (also written to ``folder/sweep.nc``)
    holds every scalar index of ``ds.pynet.summary()`` per run, ``status``
    ('completed' or 'failed'), ``error``, ``file``, ``reused`` (the file of
    an earlier sweep was valid and kept) and ``wall_time_s``; with
    ``time_series`` also the indexes over ``time``; with ``trajectories``
    the run files opened lazily (``open_mfdataset``) and merged in.

    ``scheduler``: None (a LocalCluster of ``n_workers`` process workers,
    default one per core, one thread each), a scheduler address
    ('tcp://host:8786') or a ``distributed.Client``. ``indexes``: a function
    Dataset -> Dataset computed on each run instead of pynet's indexes (its
    scalars and its variables over ``time``). The solver's effort
    (``rhs_evaluations_total``, ``steps_accepted_total``,
    ``steps_rejected_total``) is always kept. ``units``: parameter name ->
    its units (UDUNITS text: ``{"launch.angle": "degree"}``), recorded on the
    parameter's coordinate (pynet cannot know the units of a function's
    argument; a parameter without them has no ``units`` attribute). With
    ``progress`` a bar counts the runs and the Dask dashboard's address is printed.
    """
    return _sweep("sweep", base, grid, changes=changes, folder=folder, scheduler=scheduler, n_workers=n_workers,
                  time_series=time_series, trajectories=trajectories, fraction=fraction, indexes=indexes,
                  units=units, progress=progress)


#: what a sweep's runs are called, by what the sweep is for
_RUN_NAMES = {"sweep": "run", "ensemble": "member"}


def _sweep(kind, base, grid=None, *, changes=None, folder, scheduler=None, n_workers=None, time_series=False,
           trajectories=False, fraction=None, indexes=None, units=None, progress=False) -> xr.Dataset:
    """:func:`sweep`, for a parameter sweep or an ensemble (``kind``): the
    progress bar and the dashboard line say which."""
    from distributed import as_completed

    from .indexes import DEFAULT_EFFECTIVE_FRACTION

    fraction = DEFAULT_EFFECTIVE_FRACTION if fraction is None else float(fraction)
    dims, coords, runs = _combinations(grid, changes)
    _check_names(base, runs[0])
    units = _check_units(units, runs[0])
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    paths = [str(folder / run_file(r)) for r in runs]
    records = [None] * len(runs)
    bar = None
    with _client(scheduler, n_workers) as client:
        if progress:
            from tqdm.auto import tqdm

            _announce_dashboard(kind, client)
            bar = tqdm(total=len(runs), desc=f"pynet {kind}", unit=_RUN_NAMES[kind])
        # the base and the index function travel as cloudpickle bytes: functions of a script
        # (__main__) or of a module registered with cloudpickle.register_pickle_by_value go by
        # value, so workers need not import the module that defined them
        import cloudpickle

        [shared] = client.scatter([cloudpickle.dumps((base, indexes))], broadcast=True, hash=False)
        futures = {}
        for k, (r, path) in enumerate(zip(runs, paths)):
            future = client.submit(_run_task, shared, r, path, fraction, time_series, pure=False,
                                   key=f"pynet-run-{Path(path).stem}-{os.urandom(4).hex()}")
            futures[future] = k
        try:
            for future in as_completed(futures):
                k = futures[future]
                if future.status == "error":  # the worker died (KilledWorker) or the task could not start
                    error = future.exception()
                    records[k] = {"changes": runs[k], "file": paths[k], "status": "failed",
                                  "error": f"{type(error).__name__}: {error}", "reused": False,
                                  "wall_time_s": math.nan, "summary": {}, "series": None}
                else:
                    records[k] = future.result()
                future.release()
                if bar is not None:
                    bar.update()
        finally:
            if bar is not None:
                bar.close()
            client.cancel(list(futures))
    result = _assemble(records, dims, coords, folder, units)
    if kind == "ensemble":
        result.attrs["title"] = "pynet ensemble: indexes of each member"
    # written aside and renamed: an older sweep.nc may be open in a notebook
    # (xarray keeps files open), and a Ctrl-C must not leave it truncated
    partial = folder / (RESULT_FILE + ".partial")
    on_disk, encoding = to_file(result)
    on_disk.to_netcdf(partial, engine="netcdf4", encoding=encoding)
    os.replace(partial, folder / RESULT_FILE)
    if trajectories:
        result = xr.merge([result, open_trajectories(result, folder)], combine_attrs="override")
    return result


# ------------------------------------------------------------- the result
def _check_units(units, parameters) -> dict:
    """The ``units`` argument: parameter name -> units text, for swept parameters only."""
    if units is None:
        return {}
    if not isinstance(units, dict):
        raise InputError(f"sweep: units must be a dict parameter name -> units text, got {type(units).__name__}")
    for name, text in units.items():
        if name not in parameters:
            raise InputError(f"sweep: units given for {name!r}, which is not a swept parameter; "
                             f"the parameters are: {', '.join(parameters)}")
        if not isinstance(text, str) or not text.strip():
            raise InputError(f"sweep: the units of {name!r} must be a non-empty string, got {text!r}")
    return dict(units)


def _parameter_attributes(name, units) -> dict:
    attributes = {"long_name": f"swept parameter {name}", "sweep_parameter": name}
    if name in units:
        attributes["units"] = units[name]
    return attributes


def _assemble(records, dims, coords, folder, units=None) -> xr.Dataset:
    """The runs' records as one Dataset over the swept dimensions."""
    from .dataset import time_attributes

    units = {} if units is None else units
    if dims == ("run",):
        shape = (len(records),)
        coordinates = {name: ("run", values, _parameter_attributes(name, units))
                       for name, (_, values) in coords.items()}
    else:
        shape = tuple(len(coords[d]) for d in dims)
        coordinates = {d: (d, coords[d], _parameter_attributes(d, units)) for d in dims}

    def array(values, dtype=None):
        return np.asarray(values, dtype=dtype).reshape(shape)

    data = {
        "status": (dims, array([r["status"] for r in records], str),
                   {"long_name": "status of the run: completed or failed"}),
        "error": (dims, array([r["error"] for r in records], str),
                  {"long_name": "the run's error (empty when completed)"}),
        "file": (dims, array([os.path.relpath(r["file"], folder) for r in records], str),
                 {"long_name": "the run's trajectory file, relative to the sweep folder"}),
        "reused": (dims, array([r["reused"] for r in records], bool),
                   {"units": "1", "long_name": "the file of an earlier sweep was complete and valid, and kept"}),
        "wall_time_s": (dims, array([r["wall_time_s"] for r in records], float),
                        {"units": "s", "long_name": "wall time of the run's task (NaN when reused or failed)"}),
    }
    names = {}
    for r in records:
        for name, (_, attrs) in r["summary"].items():
            names.setdefault(name, attrs)
    for name, attrs in names.items():
        values = [r["summary"].get(name, (math.nan, None))[0] for r in records]
        data[name] = (dims, array(values, float), attrs)
    series = [r["series"] for r in records]
    if any(s is not None for s in series):
        times = np.unique(np.concatenate([s["time"] for s in series if s is not None]))
        series_names = {}
        for s in series:
            for name, value in (s or {}).items():
                if name != "time":
                    series_names.setdefault(name, value[1])
        for name, attrs in series_names.items():
            values = np.full((len(records), len(times)), np.nan)
            for k, s in enumerate(series):
                if s is not None and name in s:
                    values[k, np.searchsorted(times, s["time"])] = s[name][0]
            data[name] = ((*dims, "time"), values.reshape(*shape, len(times)), attrs)
        coordinates = {**coordinates, "time": ("time", times, time_attributes("time since the launch"))}
    result = xr.Dataset(data, coords=coordinates)
    result.attrs = {"Conventions": CONVENTIONS,
                    "title": "pynet parameter sweep: indexes of each run",
                    "source": f"pynet {_core.version()}",
                    "sweep_dimensions": json.dumps(list(dims)),
                    "runs_completed": int((result.status == "completed").sum()),
                    "runs_failed": int((result.status == "failed").sum())}
    return result


def _cf_name(name: str, taken: set) -> str:
    """A name CF accepts for a variable or dimension (CF-1.8 section 2.3: letters,
    digits and underscores, a letter first) made from a parameter's name, unused in ``taken``."""
    valid = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not valid[:1].isalpha():
        valid = "p_" + valid
    while valid in taken:
        valid += "_"
    return valid


def _is_text(values) -> bool:
    return values.dtype.kind in "USO"


def to_file(result: xr.Dataset) -> tuple[xr.Dataset, dict]:
    """The sweep result as ``sweep.nc`` holds it, with the encoding to write it
    with: CF-1.8 (docs/output.md).

    - A parameter's name (``launch.angle``) is no CF name: its dimension and
      coordinate are stored as ``launch_angle``, the name in the coordinate's
      attribute ``sweep_parameter`` (and the global ``sweep_dimensions``).
    - CF coordinate variables are numeric: a dimension of text values (an
      ensemble's ``solver`` names) has none; its values are the auxiliary
      coordinate ``<dimension>_label``.
    - Text is stored as char arrays, not netCDF-4 variable-length strings
      (which CF does not allow).
    - Coordinates get no ``_FillValue``.

    :func:`from_file` (what ``pynet.open_dataset`` calls) undoes the renaming.
    """
    parameters = [name for name in result.coords if "sweep_parameter" in result[name].attrs]
    taken = (set(result.variables) | set(result.dims)) - set(parameters)
    out = result
    for name in parameters:
        coordinate = result[name]
        valid = _cf_name(name, taken)
        taken.add(valid)
        if coordinate.dims != (name,):  # a coordinate along `run` (a list of changes)
            out = out.rename_vars({name: valid})
        elif _is_text(coordinate):
            label = _cf_name(f"{valid}_label", taken)
            taken.add(label)
            out = out.drop_vars(name)
            if valid != name:
                out = out.rename_dims({name: valid})
            out = out.assign_coords({label: (valid, coordinate.values, coordinate.attrs)})
        elif valid != name:
            out = out.rename({name: valid})
    encoding = {}
    for name, variable in out.variables.items():
        entry = {}
        if _is_text(variable):
            entry["dtype"] = "S1"
        if name in out.coords and variable.dtype.kind in "fc":
            entry["_FillValue"] = None
        if entry:
            encoding[name] = entry
    return out, encoding


def from_file(dataset: xr.Dataset) -> xr.Dataset:
    """A ``sweep.nc`` opened with xarray (no time decoding) as :func:`sweep`
    returned it: every parameter under its own name again (:func:`to_file`)."""
    dimensions = json.loads(dataset.attrs.get("sweep_dimensions", "[]"))
    for name in list(dataset.variables):
        parameter = dataset[name].attrs.get("sweep_parameter")
        if parameter is None or parameter == name:
            continue
        variable = dataset[name]
        if variable.dims == (name,):  # a numeric dimension coordinate
            dataset = dataset.rename({name: parameter})
        elif parameter in dimensions:  # the labels of a dimension of text values
            [dimension] = variable.dims
            values = np.asarray(variable.values, dtype=str)
            dataset = dataset.drop_vars(name)
            if dimension != parameter:
                dataset = dataset.rename_dims({dimension: parameter})
            dataset = dataset.assign_coords({parameter: (parameter, values, variable.attrs)})
        else:  # a coordinate along `run`
            dataset = dataset.rename_vars({name: parameter})
    for name in dataset.data_vars:  # text comes back as objects: the str arrays sweep() made
        if dataset[name].dtype.kind == "O":
            dataset[name] = dataset[name].astype(str)
    return dataset


def _label(ds: xr.Dataset) -> xr.Dataset:
    coords = {"spatial": ["x", "y", "z"], "node": np.arange(ds.sizes["node"]),
              "element": np.arange(ds.sizes["element"])}
    return ds.assign_coords(coords)


def open_trajectories(result: xr.Dataset, folder: str | os.PathLike) -> xr.Dataset:
    """The run files of a sweep result opened lazily as one Dataset
    (``xarray.open_mfdataset``), the swept dimensions first. Every run must
    have completed; nets of different sizes are padded with NaN (outer join)."""
    failed = result.status.values != "completed"
    if failed.any():
        bad = result.file.values[failed].ravel().tolist()
        raise InputError(f"sweep: {len(bad)} run(s) did not complete, no trajectories to combine: "
                         + ", ".join(bad[:5]))
    dims = list(json.loads(result.attrs["sweep_dimensions"])) if "sweep_dimensions" in result.attrs \
        else [d for d in result.status.dims]
    paths = np.vectorize(lambda name: str(Path(folder) / name), otypes=[object])(result.file.values).tolist()
    combined = xr.open_mfdataset(paths, combine="nested", concat_dim=dims, engine="netcdf4",
                                 decode_times=False, decode_timedelta=False, preprocess=_label,
                                 join="outer", data_vars="all", coords="different", compat="equals",
                                 combine_attrs="drop_conflicts")
    return combined.assign_coords({name: result[name] for name in result.coords if name != "time"
                                   and set(result[name].dims) <= set(dims)})
