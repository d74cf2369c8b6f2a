"""Figures of a run: the net's shape over time."""

from __future__ import annotations

import numpy as np


def net_snapshots(dataset, times=None, path=None, title=None):
    """Plan view (x-y) and side view (x-z) of the net at a few times.

    Elements are drawn as line segments; point masses as dots. Returns the
    matplotlib Figure; saves it when ``path`` is given.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    t = dataset.time.values
    if times is None:
        times = t[np.unique(np.linspace(0, len(t) - 1, 4).round().astype(int))]
    elements = dataset.element_node.values.T if dataset.element_node.dims[0] == "end" \
        else dataset.element_node.values
    heavy = dataset.node_point_mass.values > 0
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(times)))
    for time, colour in zip(times, colours):
        position = dataset.position.sel(time=time, method="nearest").values
        for ax, (a, b) in zip(axes, ((0, 1), (0, 2))):
            segments = position[elements][:, :, [a, b]]
            ax.add_collection(LineCollection(segments, colors=[colour], linewidths=0.4))
            ax.plot(position[heavy, a], position[heavy, b], "o", color=colour, ms=3,
                    label=f"t = {time:.3g} s" if a == 0 and b == 1 else None)
    for ax, labels in zip(axes, (("x [m]", "y [m]"), ("x [m]", "z [m]"))):
        ax.autoscale()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.grid(alpha=0.3)
    axes[0].set_title("plan view")
    axes[1].set_title("side view")
    axes[0].legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
