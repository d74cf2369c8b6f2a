"""Animations of a run: the net deploying, as MP4 (ffmpeg) or GIF (pillow).

``pynet.animate(ds_or_path)``, ``ds.pynet.animate()`` and ``pynet animate
RUN.nc`` draw the net's elements as line segments at each record (or every
``every``-th), the bullets and the cap as markers, with a time stamp, axes in
metres fixed over the whole run, and optionally each element coloured by its
tension with a colour bar in N. MP4 needs an ffmpeg: the one matplotlib is set
to use when it runs, else the binary of the ``imageio-ffmpeg`` package (a
declared dependency, so MP4 works wherever pynet installs from wheels); GIF
goes through pillow and needs nothing else.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import xarray as xr

from .exceptions import InputError, OutputError

__all__ = ["animate", "trajectory", "find_ffmpeg", "VIEWS", "FORMATS"]

#: views: a 3-D perspective (elevation, azimuth) or a projection on a plane;
#: ``plan`` looks along the canister axis (the plan view of pynet.plot)
VIEWS = ("3d", "xy", "xz", "yz", "plan")
#: animation formats, by file suffix
FORMATS = ("mp4", "gif")

#: records read at once when scanning the whole run (axis limits, tension
#: scale): enough to amortise a read, small enough for any net's memory
_BLOCK = 64


def trajectory(source, caller: str) -> xr.Dataset:
    """The Dataset of a run from a Dataset or a path, checked to be a pynet
    trajectory: ``position(time, node, spatial)`` and ``time``. ``caller``
    names the function in the messages. A path that does not exist raises
    OutputError; anything else that is not a trajectory raises InputError."""
    from .dataset import open_dataset

    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            raise OutputError(f"{caller}: no file '{path}'")
        try:
            dataset = open_dataset(path)
        except (OSError, ValueError, KeyError) as error:
            # a file netCDF cannot read, or a NetCDF file without a node dimension
            raise InputError(f"{caller}: '{path}' is not a pynet trajectory (a NetCDF file written by "
                             f"pynet-run or Case.run): {error}") from None
    elif isinstance(source, xr.Dataset):
        dataset = source
    else:
        raise InputError(f"{caller}: dataset must be an xarray.Dataset of a run or the path of its NetCDF file, "
                         f"got {type(source).__name__}")
    position = dataset.get("position")
    if position is None or position.dims != ("time", "node", "spatial") or "time" not in dataset.coords:
        name = dataset.encoding.get("source", "the dataset")
        raise InputError(f"{caller}: {name} is not a pynet trajectory: it has no position(time, node, spatial) "
                         f"variable (a mesh file or a sweep's sweep.nc has none)")
    if dataset.sizes["time"] == 0:
        raise InputError(f"{caller}: the trajectory has no record")
    return dataset


def default_path(dataset: xr.Dataset, suffix: str, caller: str) -> Path:
    """The run's file name with another suffix, beside it. A Dataset that no
    longer has its file (``Case.run()`` without a path) needs an explicit path."""
    source = dataset.encoding.get("source")
    if not source or not Path(source).is_file():
        raise InputError(f"{caller}: this Dataset has no file on disk to name the output after: give path=")
    return Path(source).with_suffix(suffix)


def find_ffmpeg() -> str | None:
    """The ffmpeg to encode MP4 with: matplotlib's ``animation.ffmpeg_path`` if
    that runs, else imageio-ffmpeg's bundled binary, else None."""
    from matplotlib import animation, rcParams

    if animation.FFMpegWriter.isAvailable():
        return rcParams["animation.ffmpeg_path"]
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):  # not installed, or no binary for this platform
        return None


def _choose(name, value, allowed):
    if value not in allowed:
        raise InputError(f"animate: {name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value


def _positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"animate: {name} must be an integer >= 1, got {value!r}")
    return int(value)


def _real(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise InputError(f"animate: {name} must be a finite real number, got {value!r}")
    return float(value)


def _positive_real(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise InputError(f"animate: {name} must be a real number > 0, got {value!r}")
    return float(value)


def _projection(dataset, view):
    """(matrix 3 x k taking positions to the drawn coordinates, axis labels)."""
    if view == "3d":
        return np.eye(3), ("x [m]", "y [m]", "z [m]")
    if view == "plan":
        from .indexes import _plane_basis, canister_axis

        e1, e2 = _plane_basis(canister_axis(dataset))
        return np.stack([e1, e2], axis=1), ("u [m] (normal to the canister axis)", "w [m]")
    columns = ["xyz".index(c) for c in view]
    return np.eye(3)[:, columns], tuple(f"{c} [m]" for c in view)


def _scan(dataset, frames, *, matrix):
    """Drawn-coordinate limits over every record of the run (so the net stays
    put on screen whatever the stride) and the largest tension over the frames."""
    position = dataset.position
    low = np.full(matrix.shape[1], np.inf)
    high = -low
    for start in range(0, dataset.sizes["time"], _BLOCK):
        block = position.isel(time=slice(start, start + _BLOCK)).values @ matrix
        low = np.fmin(low, np.nanmin(block, axis=(0, 1)))
        high = np.fmax(high, np.nanmax(block, axis=(0, 1)))
    top = 0.0
    if "tension" in dataset:
        for start in range(0, len(frames), _BLOCK):
            top = max(top, float(np.nanmax(dataset.tension.isel(time=frames[start:start + _BLOCK]).values,
                                           initial=0.0)))
    span = high - low
    # a margin, and some depth for a coordinate the net never leaves (a flat net's z)
    pad = np.maximum(0.04 * span, 0.02 * max(span.max(), 1.0))
    return low - pad, high + pad, top


def _figure_size(view, low, high, tension):
    """Figure size [in]: 8 x 6 for 3-D; a projection's width follows its
    aspect ratio (equal scale), so the net fills the frame."""
    if view == "3d":
        return 8.0, 6.0
    span = high - low
    width = 4.6 * span[0] / span[1] + (2.2 if tension else 1.2)
    return float(np.clip(width, 5.0, 12.0)), 6.0


def _time_format(times):
    """Enough decimals to tell the frames' times apart (the record interval's)."""
    steps = np.diff(times)
    step = steps[steps > 0].min() if np.any(steps > 0) else 1.0
    digits = max(0, math.ceil(-math.log10(step)))
    while digits < 9 and np.max(np.abs(np.round(times, digits) - times)) > 0.01 * step:
        digits += 1
    return f"t = {{:.{digits}f}} s"


class _Picture:
    """The figure of one run and how to draw a record on it: elements as
    segments (coloured by tension or not), markers on the bullets and the cap,
    a time stamp; axis limits fixed from the whole run."""

    def __init__(self, dataset, frames, *, view, elevation, azimuth, tension, tension_max, dpi, size, title):
        import matplotlib.pyplot as plt
        from matplotlib import colors
        from matplotlib.ticker import MaxNLocator

        from .indexes import bullet_nodes

        self.dataset, self.view, self.tension = dataset, view, tension
        self.matrix, labels = _projection(dataset, view)
        low, high, top = _scan(dataset, frames, matrix=self.matrix)
        self.limits = low, high
        self.elements = (dataset.element_node.transpose("element", "end").values
                         if "element_node" in dataset else None)
        centre = int(dataset.attrs.get("centre_node", -1))
        cap = [centre] if 0 <= centre < dataset.sizes["node"] and dataset.node_point_mass.values[centre] > 0 else []
        # the collection starts with the first frame's segments: the 3-D axes
        # cannot take an empty one (a net without elements has no collection)
        start = self._drawn(frames[0])[self.elements] if self.elements is not None else None

        self.figure = fig = plt.figure(figsize=size or _figure_size(view, low, high, tension), dpi=dpi)
        if view == "3d":
            from mpl_toolkits.mplot3d.art3d import Line3DCollection

            self.axes = ax = fig.add_subplot(projection="3d")
            ax.view_init(elev=elevation, azim=azimuth)
            self.segments = Line3DCollection(start, linewidths=0.6) if start is not None else None
            if self.segments is not None:
                ax.add_collection3d(self.segments)
            ax.set_zlim(low[2], high[2])
            # metres the same length along every axis; a thin axis keeps some depth
            span = high - low
            ax.set_box_aspect(np.maximum(span, 0.15 * span.max()))
            ax.set_zlabel(labels[2], labelpad=10)
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # the default crowds a foreshortened axis
                axis.set_major_locator(MaxNLocator(5))
        else:
            from matplotlib.collections import LineCollection

            self.axes = ax = fig.add_subplot()
            self.segments = LineCollection(start, linewidths=0.6) if start is not None else None
            if self.segments is not None:
                ax.add_collection(self.segments)
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        self.colorbar = None
        if tension:
            # slack elements (tension 0: a tether carries no compression) in
            # grey, masked out of the colour scale, which is fixed over the run
            self.segments.set_cmap(plt.get_cmap("viridis").with_extremes(bad="0.72"))
            self.segments.set_norm(colors.Normalize(0.0, tension_max or top or 1.0))
            extend = "max" if tension_max is not None and tension_max < top else "neither"
            self.colorbar = fig.colorbar(self.segments, ax=ax, shrink=0.75, pad=0.08 if view == "3d" else 0.04,
                                         extend=extend, label="tension [N] (grey: slack)")
        elif self.segments is not None:
            self.segments.set_color("tab:blue")
        self.markers = []
        for nodes, style, label in (
                (bullet_nodes(dataset), dict(marker="o", color="tab:red", ms=5),
                 "bullets" if "corner_nodes" in dataset.attrs else "point masses"),
                (cap, dict(marker="s", color="black", ms=5), "cap")):
            if len(nodes):
                empty = [[]] * self.matrix.shape[1]
                line = ax.plot(*empty, linestyle="none", label=label, **style)[0]
                self.markers.append((np.asarray(nodes), line))
        if self.markers:  # in a corner of the figure, clear of the net and the axis labels
            fig.legend(loc="lower left", fontsize=8, frameon=False)
        self.stamp = fig.text(0.02, 0.96, "", fontsize=11, family="monospace", va="top")
        self.stamp_format = _time_format(dataset.time.values[frames])
        if title is None:
            source = dataset.encoding.get("source")
            scene = dataset.attrs.get("scene")
            title = ", ".join(([f"{scene} scene"] if scene else []) + [f"{dataset.sizes['node']} nodes"])
            title = f"{Path(source).name if source else 'pynet run'}: {title}"
        fig.suptitle(title, fontsize=10)

    def _drawn(self, record):
        """Positions of a record in the drawn coordinates [m]."""
        return self.dataset.position.isel(time=record).values @ self.matrix

    def draw(self, record):
        drawn = self._drawn(record)
        if self.segments is not None:
            self.segments.set_segments(drawn[self.elements])
            if self.tension:
                values = self.dataset.tension.isel(time=record).values
                self.segments.set_array(np.ma.masked_less_equal(values, 0.0))
        for nodes, line in self.markers:
            if self.view == "3d":
                line.set_data_3d(*drawn[nodes].T)
            else:
                line.set_data(*drawn[nodes].T)
        self.stamp.set_text(self.stamp_format.format(float(self.dataset.time[record])))


def animate(dataset, path=None, *, every: int = 1, fps: float = 10.0, view: str = "3d",
            elevation: float = 25.0, azimuth: float = -60.0, tension: bool = False,
            tension_max: float | None = None, format: str | None = None, dpi: int = 100,
            size: tuple[float, float] | None = None, title: str | None = None, progress: bool = True) -> Path:
    """Write an animation of a run's deployment; return its path.

    ``dataset`` is a run's Dataset or the path of its NetCDF file. One frame
    per record of ``time[::every]`` (so ``ceil(records / every)`` frames) at
    ``fps`` frames per second. ``view`` is ``'3d'`` (perspective from
    ``elevation`` and ``azimuth`` [deg]) or a projection: ``'xy'``, ``'xz'``,
    ``'yz'`` or ``'plan'`` (looking along the canister axis). Axis limits
    cover the whole run, equal scale on every axis. With ``tension`` each
    element is coloured by its tension, 0 to ``tension_max`` [N] (default:
    the largest over the frames), slack ones grey, with a colour bar.
    ``size`` [in] defaults to 8 x 6 in 3-D and to the projection's aspect
    ratio otherwise; ``dpi`` sets the pixels.

    ``path`` defaults to the run's file name with ``.mp4`` (an ffmpeg found,
    see :func:`find_ffmpeg`) or ``.gif``; ``format`` (``'mp4'`` or
    ``'gif'``) defaults to the path's suffix. A GIF holds every frame in
    memory until it is written: use ``every`` on long runs.
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation, rc_context
    from tqdm.auto import tqdm

    dataset = trajectory(dataset, "animate")
    every = _positive_int("every", every)
    fps = _positive_real("fps", fps)
    dpi = _positive_int("dpi", dpi)
    view = _choose("view", view, VIEWS)
    elevation = _real("elevation", elevation)
    azimuth = _real("azimuth", azimuth)
    if tension_max is not None:
        tension_max = _positive_real("tension_max", tension_max)
    if tension and "tension" not in dataset:
        raise InputError("animate: tension=True needs the file's tension variable (the net has no elements, "
                         "or the run was made with write_tension = .false.)")
    if format is not None:
        format = _choose("format", format, FORMATS)
    if path is None:
        format = format or ("mp4" if find_ffmpeg() else "gif")
        path = default_path(dataset, f".{format}", "animate")
    path = Path(path)
    implied = path.suffix.lower().lstrip(".")
    if implied not in FORMATS:
        if format is None:
            raise InputError(f"animate: the file name must end in .mp4 or .gif (or give the format: mp4 or gif), "
                             f"got '{path.name}'")
        path = path.with_name(f"{path.name}.{format}")
    elif format is not None and implied != format:
        raise InputError(f"animate: format {format!r} writes a .{format} file, not '{path.name}'")
    format = format or implied
    ffmpeg = find_ffmpeg() if format == "mp4" else None
    if format == "mp4" and ffmpeg is None:
        raise OutputError("animate: MP4 needs ffmpeg, and none was found (install the imageio-ffmpeg package "
                          "or an ffmpeg on PATH), or write a GIF: format='gif'")

    frames = np.arange(0, dataset.sizes["time"], every)
    picture = _Picture(dataset, frames, view=view, elevation=elevation, azimuth=azimuth, tension=tension,
                       tension_max=tension_max, dpi=dpi, size=size, title=title)
    if format == "mp4":
        writer = animation.FFMpegWriter(fps=fps, codec="h264")
    else:
        writer = animation.PillowWriter(fps=fps)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with rc_context({"animation.ffmpeg_path": ffmpeg} if ffmpeg else {}), \
                writer.saving(picture.figure, os.fspath(path), dpi):
            for record in tqdm(frames, desc=f"animate {path.name}", unit="frame", disable=not progress):
                picture.draw(record)
                writer.grab_frame()
    finally:
        plt.close(picture.figure)
    return path
