"""Figures of a run: the net's shape over time."""

from __future__ import annotations

import numpy as np


def net_snapshots(dataset, times=None, path=None, title=None):
    """Plan view (normal to the canister axis) and side view (across it) of the
    net at a few times. Elements are drawn as line segments; point masses as
    dots. Returns the matplotlib Figure; saves it when ``path`` is given."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from .indexes import _plane_basis, canister_axis

    t = dataset.time.values
    if times is None:
        times = t[np.unique(np.linspace(0, len(t) - 1, 4).round().astype(int))]
    elements = dataset.element_node.transpose("element", "end").values
    heavy = dataset.node_point_mass.values > 0
    axis = canister_axis(dataset)
    e1, e2 = _plane_basis(axis)
    views = ((e1, e2, "plan view (normal to the axis)", ("u [m]", "w [m]")),
             (e1, axis, "side view", ("u [m]", "out of the canister, along its axis [m]")))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(times)))
    for time, colour in zip(times, colours):
        position = dataset.position.sel(time=time, method="nearest").values
        for ax, (a, b, _, _) in zip(axes, views):
            flat = np.stack([position @ a, position @ b], axis=1)
            ax.add_collection(LineCollection(flat[elements], colors=[colour], linewidths=0.4))
            ax.plot(flat[heavy, 0], flat[heavy, 1], "o", color=colour, ms=3,
                    label=f"t = {time:.3g} s" if ax is axes[0] else None)
    for ax, (_, _, name, labels) in zip(axes, views):
        ax.autoscale()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_title(name)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def net_3d(dataset, times=None, path=None, title=None):
    """3-D view of the net at a few times (elements as segments, bullets as dots)."""
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    t = dataset.time.values
    if times is None:
        times = t[np.unique(np.linspace(0, len(t) - 1, 4).round().astype(int))]
    elements = dataset.element_node.transpose("element", "end").values
    heavy = dataset.node_point_mass.values > 0
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(times)))
    for time, colour in zip(times, colours):
        position = dataset.position.sel(time=time, method="nearest").values
        ax.add_collection3d(Line3DCollection(position[elements], colors=[colour], linewidths=0.3))
        ax.scatter(*position[heavy].T, color=colour, s=8, label=f"t = {time:.3g} s")
    everything = dataset.position.sel(time=list(times), method="nearest").values.reshape(-1, 3)
    low, high = everything.min(axis=0), everything.max(axis=0)
    centre, half = (low + high) / 2, (high - low).max() / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


#: curves of the paper's figures: (index function, label); Figs 9-11, 14-15, 18-21
CURVES = {
    "D_h": ("horizontal_distance", "Fig 9: horizontal distance between diagonal bullets D_h"),
    "D_v": ("vertical_descent", "Fig 9: descent of the bullets D_v"),
    "deployment_radius": ("deployment_radius", "Fig 11: deployment radius"),
    "internal_diameter": ("internal_diameter", "Fig 14: internal diameter"),
    "external_diameter": ("external_diameter", "Fig 15: external diameter"),
    "projected_area": ("projected_area", "projected area"),
    "force_max": ("internal_force:max", "Fig 18: maximum internal force"),
    "force_mean": ("internal_force:mean", "Fig 19: mean internal force"),
    "force_variance": ("internal_force:variance", "Fig 20: variance of internal force"),
    "energy_attenuation": ("energy_attenuation", "Fig 21: energy attenuation"),
}


def _curve(dataset, key):
    from . import indexes

    name, _ = CURVES[key]
    function, _, part = name.partition(":")
    value = getattr(indexes, function)(dataset)
    return value[part] if part else value


def _seconds(times) -> np.ndarray:
    """Times as seconds, whether a file decoded them as dates (since the launch), timedeltas or floats."""
    times = np.asarray(times)
    if times.dtype.kind == "M":
        times = times - times[0]
    return times / np.timedelta64(1, "s") if times.dtype.kind == "m" else times.astype(float)


def _checked_bands(bands, runs) -> dict:
    """``bands`` as a dict, after checking that every label is a run's and every entry has members."""
    bands = dict(bands or {})
    unknown = sorted(set(bands) - set(runs))
    if unknown:
        raise ValueError(f"bands: labels {unknown} are not among the runs' labels {sorted(runs)}")
    for label, ensemble in bands.items():
        if "member" not in getattr(ensemble, "dims", ()):
            raise ValueError(f"bands[{label!r}] must be an ensemble's result with a 'member' dimension "
                             f"(pynet.ensemble), not {type(ensemble).__name__}")
    return bands


def _band(ax, ensemble, key, colour):
    """Mean +- sd over ``member`` of ``ensemble[key]``, filled behind the curves; None if it lacks ``key``."""
    if ensemble is None or key not in ensemble:
        return None
    value = ensemble[key]
    mean, sd = value.mean("member"), value.std("member", ddof=1)
    return ax.fill_between(_seconds(value.time.values), (mean - sd).values, (mean + sd).values, color=colour,
                           alpha=0.25, lw=0, zorder=1)


def index_curves(runs, keys=tuple(CURVES), path=None, columns=3, bands=None, band_label="mean ± sd over the members"):
    """Index curves of several runs overlaid, one panel per index.

    ``runs`` maps a label to a Dataset. Axes carry the index's long name and
    units. ``bands`` (optional) maps a run's label to an ensemble's result
    (dims ``member`` and ``time``, the curves under CURVES' keys, as
    ``pynet.ensemble`` gives them): its mean +- sd over the members is drawn
    behind that run's curve, in its colour, for each key it has; the legend
    names them ``band_label``. A label that is not a run's, or an entry
    without a ``member`` dimension, raises ValueError. Returns the Figure; saves it when ``path`` is
    given.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    keys = list(keys)
    bands = _checked_bands(bands, runs)
    rows = -(-len(keys) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.6 * columns, 3.4 * rows), squeeze=False)
    banded = False
    for ax, key in zip(axes.ravel(), keys):
        for label, dataset in runs.items():
            value = _curve(dataset, key)
            (line,) = ax.plot(dataset.time.values, value.values, label=label, lw=1.2, zorder=2)
            banded |= _band(ax, bands.get(label), key, line.get_color()) is not None
        ax.set_title(CURVES[key][1], fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"[{value.attrs.get('units', '')}]")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(keys):]:
        ax.set_visible(False)
    first = axes.ravel()[0]
    handles, labels = first.get_legend_handles_labels()
    if banded:
        handles.append(Patch(color="grey", alpha=0.25, lw=0))
        labels.append(f"bands: {band_label}")
    first.legend(handles, labels, fontsize=8)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def effective_bars(runs, fraction=None, path=None, bands=None, band_label="mean ± sd over the members"):
    """Figs 16-17: effective time and effective distance of each run, as bars.

    ``bands`` (optional, as in index_curves) adds each ensemble's mean +- sd of
    its members' ``effective_time`` and ``effective_distance`` as an error bar
    on the run's bar; only at the default fraction, the one the ensembles'
    summaries use."""
    import matplotlib.pyplot as plt

    from .indexes import DEFAULT_EFFECTIVE_FRACTION, effective_deployment

    fraction = DEFAULT_EFFECTIVE_FRACTION if fraction is None else fraction
    bands = _checked_bands(bands, runs) if fraction == DEFAULT_EFFECTIVE_FRACTION else {}
    values = {label: effective_deployment(ds, fraction) for label, ds in runs.items()}
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    labels = list(values)
    for ax, name, title in zip(axes, ("effective_time", "effective_distance"),
                               ("Fig 16: effective time", "Fig 17: effective distance")):
        ax.bar(labels, [float(v[name]) for v in values.values()], color="tab:blue")
        marked = [(k, bands[label][name]) for k, label in enumerate(labels)
                  if label in bands and name in bands[label]]
        if marked:
            ax.errorbar([k for k, _ in marked], [float(v.mean()) for _, v in marked],
                        yerr=[float(v.std(ddof=1)) for _, v in marked], fmt="o", color="k", ms=3, capsize=3,
                        label=band_label)
            ax.legend(fontsize=7)
        ax.set_title(f"{title} (area >= {fraction:g} x design)", fontsize=9)
        ax.set_ylabel(f"[{values[labels[0]][name].attrs['units']}]")
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def paper_figures(runs, folder, fraction=None, bands=None, band_label="mean ± sd over the members"):
    """Write the figures of the paper's kind (Figs 9-11, 14-21) for a set of runs
    into ``folder``; return the list of files. ``bands`` and ``band_label``: as
    in index_curves (ensemble bands behind the runs' curves)."""
    from pathlib import Path

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    groups = {"fig09_11_bullets": ("D_h", "D_v", "deployment_radius"),
              "fig14_15_diameters": ("internal_diameter", "external_diameter", "projected_area"),
              "fig18_20_internal_force": ("force_max", "force_mean", "force_variance"),
              "fig21_energy_attenuation": ("energy_attenuation",)}
    for name, keys in groups.items():
        path = folder / f"{name}.png"
        index_curves(runs, keys, path=path, columns=len(keys), bands=bands, band_label=band_label)
        files.append(path)
    path = folder / "fig16_17_effective.png"
    effective_bars(runs, fraction, path=path, bands=bands, band_label=band_label)
    files.append(path)
    import matplotlib.pyplot as plt

    plt.close("all")
    return files
