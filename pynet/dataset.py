"""Opening trajectory files as xarray Datasets, and quantities every analysis needs."""

from __future__ import annotations

import math
import os

import numpy as np
import xarray as xr

__all__ = ["open_dataset", "energy_budget", "relative_closure", "momentum", "TIME_UNITS", "TIME_CALENDAR", "time_attributes"]

#: CF units of every ``time`` pynet writes: seconds since the launch, said as
#: CF must, seconds since a date. The date is nominal (a simulated deployment
#: has none); the values are seconds from t = 0. The trajectory writer
#: (fortran/io/pynet_output.f90) holds the same text; a test compares them.
TIME_UNITS = "seconds since 2000-01-01 00:00:00"
#: the calendar of TIME_UNITS (CF's default, spelled out as CF asks)
TIME_CALENDAR = "standard"


def time_attributes(long_name: str = "time since the start of the launch") -> dict:
    """CF attributes of a ``time`` coordinate in float seconds since the launch."""
    return {"units": TIME_UNITS, "calendar": TIME_CALENDAR, "standard_name": "time", "axis": "T",
            "long_name": long_name}


def open_dataset(path: str | os.PathLike, **kwargs) -> xr.Dataset:
    """Open a file pynet wrote: a trajectory, or a sweep's or an ensemble's ``sweep.nc``.

    Always the netCDF4 engine; no time decoding: ``time`` stays float seconds
    since the launch (its units say ``seconds since`` a nominal date, which
    xarray would otherwise turn into datetimes). A trajectory's ``spatial``
    gets the labels x, y, z; a sweep result gets its parameters' own names
    back (``launch.angle``: the file holds CF names, docs/sweeps.md).
    """
    kwargs.setdefault("engine", "netcdf4")
    kwargs.setdefault("decode_times", False)
    kwargs.setdefault("decode_timedelta", False)
    path = os.fsdecode(path)  # bytes would be taken for the file's contents
    dataset = _opened(path, kwargs)
    if "sweep_dimensions" in dataset.attrs:
        from .sweep import from_file

        return from_file(dataset)
    if "node" not in dataset.sizes or "time" not in dataset.sizes:
        dataset.close()
        from .exceptions import InputError

        raise InputError(f"open_dataset: '{path}' is NetCDF but not a pynet trajectory or sweep (it has "
                         "no node and time dimensions; a mesh file: pynet.read_mesh; `pynet info` tells what it is)")
    # the node numbers (the file's trajectory ids, 0-based) as int64, their CF attributes kept
    node_attrs = dict(dataset["node"].attrs) if "node" in dataset.variables else {}
    coords = {"spatial": ["x", "y", "z"],
              "node": ("node", np.arange(dataset.sizes["node"]), node_attrs)}
    if "element" in dataset.sizes:  # a net without elements has no element dimension
        coords["element"] = np.arange(dataset.sizes["element"])
    return dataset.assign_coords(coords)


def _opened(path: str, kwargs: dict) -> xr.Dataset:
    """xarray's Dataset of ``path``; a missing file is an OutputError, a file
    that is not NetCDF an InputError naming it (netCDF-C says only "HDF error")."""
    from .exceptions import InputError, OutputError

    if not os.path.exists(path):
        raise OutputError(f"open_dataset: file '{path}' does not exist")
    try:
        return xr.open_dataset(path, **kwargs)
    except (OSError, ValueError) as error:
        raise InputError(f"open_dataset: '{path}' is not a NetCDF file ({error})") from None


def energy_budget(dataset: xr.Dataset) -> xr.Dataset:
    """Energy terms and the budget's closure over time [J], and the run's energy closure [-].

    ``mechanical`` = kinetic + elastic + gravity; ``total`` = mechanical +
    dissipated by damping - work by air - energy given by launch triggers -
    work by the orbit frame's tidal field;
    ``closure`` = total - its value at t = 0 [J], zero for an exact solution;
    ``energy_closure`` = the largest |closure| over the records relative to
    the largest kinetic + elastic energy [-]: one number per run, the
    definition of the file's ``energy_closure`` attribute (the core's watch,
    fortran/core/pynet_budget.f90) and of ``pynet info``'s.
    """
    mechanical = dataset.energy_kinetic + dataset.energy_elastic + dataset.energy_gravity
    total = mechanical + dataset.energy_damping - dataset.energy_air
    if "energy_input" in dataset:
        total = total - dataset.energy_input
    if "energy_frame" in dataset:
        total = total - dataset.energy_frame
    closure = total - total.isel(time=0)
    out = xr.Dataset({"mechanical": mechanical, "total": total, "closure": closure})
    for name in out:
        out[name].attrs = {"units": "J"}
    out["energy_closure"] = xr.DataArray(relative_closure(closure, dataset.energy_kinetic + dataset.energy_elastic),
                                         attrs={"units": "1", "long_name": "largest |closure| relative to the "
                                                "largest kinetic + elastic energy"})
    out.mechanical.attrs["long_name"] = "kinetic + elastic + gravitational energy"
    out.total.attrs["long_name"] = ("mechanical energy + dissipated by damping - work by air - launch input "
                                    "- work by the orbit frame")
    out.closure.attrs["long_name"] = "change of the total since t = 0 (zero if the budget closes)"
    return out


def relative_closure(closure: xr.DataArray, in_play: xr.DataArray) -> float:
    """Largest |closure| / largest kinetic + elastic energy; 0 while nothing moves, NaN if either is NaN
    (as the core's budget watch computes it)."""
    drift = float(np.abs(closure).max())
    scale = float(in_play.max())
    if math.isnan(drift) or math.isnan(scale):
        return math.nan
    return drift / scale if scale > 0 else 0.0


def momentum(dataset: xr.Dataset) -> xr.DataArray:
    """Linear momentum of the system [kg m/s] over time (needs velocity)."""
    result = (dataset.node_mass * dataset.velocity).sum("node")
    result.attrs = {"units": "kg m s-1", "long_name": "linear momentum"}
    return result
