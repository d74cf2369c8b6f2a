"""The paper's question as a sweep: traction mode x ejection angle x ignition length.

    python3 -P cases/sweep_traction.py                      # local cluster, one worker per core
    python3 -P cases/sweep_traction.py --scheduler tcp://host:8786
    python3 -P cases/sweep_traction.py --folder cases/results/sweep_traction --workers 2

Two-step launches (cap 1 kg at 10 m/s, bullets at 15 m/s with Table 2's
equal-energy masses) of rhombic nets with N = 3, 4, 6, 8 traction points, in
orbit, shooting along-track, for three ejection angles alpha and three
ignition lengths L_s: 36 runs. The nets are the study's shape at a size that
fits this machine: 8 m design diameter, grid 0.5 m (109 to 289 nodes), the
study's areal density, 1.5 s; about 1-4 s a run here. The same command on a
cluster runs the study's 56 m nets by changing DIAMETER and GRID.

Writes the run files and sweep.nc into the folder (a restart reuses the
completed runs) and the index map, max projected area / design area and
opening time over (alpha, L_s) for each N, as sweep_traction_map.png there
(docs/figures/sweep_traction_map.png is this figure).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import pynet
from pynet.sweep import RESULT_FILE

HERE = Path(__file__).resolve().parent
#: the swept values
CORNERS = (3, 4, 6, 8)
ANGLES = (15.0, 25.0, 35.0)  # alpha [deg]
IGNITION_LENGTHS = (0.5, 1.0, 2.0)  # L_s [m]
#: the net at this machine's resolution (the study: 56 m, grid 0.4 m)
DIAMETER = 8.0
GRID = 0.5
#: the study's areal density: 2.0 kg per 56 m net
MASS = 2.0 * (DIAMETER / 56.0) ** 2
ALONG_TRACK = pynet.Canister(axis=(0.0, 1.0, 0.0))


def make_case(corners: int, angle: float, ignition_length: float) -> pynet.Case:
    """One run of the study: N-point two-step launch at alpha [deg], L_s [m]."""
    net = pynet.rhombic_net(corners=corners, diameter=DIAMETER, grid=GRID, mass=MASS)
    launch = pynet.two_step(v1=10.0, v2=15.0, alpha=angle, ignition_length=ignition_length, cap_mass=1.0,
                            bullet_mass=pynet.equal_energy_bullet_mass(corners), canister=ALONG_TRACK)
    return pynet.Case(net, launch, scene="orbit", solver=pynet.Solver(rtol=1e-4, atol=1e-4),
                      output=pynet.Output(t_end=1.5, interval=0.02))


def index_map(result, path):
    """Max projected area / design area and opening time over (alpha, L_s), one column per N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fill = result.max_projected_area / result.design_area
    rows = ((fill, "max projected area / design area [-]", "viridis"),
            (result.opening_time, "opening time [s]", "magma"))
    fig, axes = plt.subplots(2, len(result.corners), figsize=(3.1 * len(result.corners) + 1.5, 6.0), squeeze=False,
                             layout="constrained")
    for row, (values, label, cmap) in enumerate(rows):
        vmin, vmax = float(values.min()), float(values.max())
        for col, corners in enumerate(result.corners.values):
            ax = axes[row, col]
            grid = values.sel(corners=corners).transpose("ignition_length", "angle")
            image = ax.imshow(grid.values, origin="lower", cmap=cmap, vmin=vmin, vmax=vmax, aspect="auto")
            for (i, j), value in np.ndenumerate(grid.values):
                ax.text(j, i, f"{value:.2f}", ha="center", va="center", fontsize=7,
                        color="white" if value < 0.5 * (vmin + vmax) else "black")
            ax.set_xticks(range(len(grid.angle)), [f"{a:g}" for a in grid.angle.values])
            ax.set_yticks(range(len(grid.ignition_length)), [f"{v:g}" for v in grid.ignition_length.values])
            ax.set_xlabel("alpha [deg]")
            if col == 0:
                ax.set_ylabel("L_s [m]")
            if row == 0:
                ax.set_title(f"N = {corners}")
        fig.colorbar(image, ax=axes[row].tolist(), label=label, shrink=0.9)
    fig.suptitle(f"two-step launch, {DIAMETER:g} m nets, grid {GRID:g} m, orbit, 1.5 s")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--folder", default=str(HERE / "results" / "sweep_traction"))
    parser.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster)")
    parser.add_argument("--workers", type=int, help="local cluster workers (default: one per core)")
    args = parser.parse_args(argv)
    grid = {"corners": list(CORNERS), "angle": list(ANGLES), "ignition_length": list(IGNITION_LENGTHS)}
    started = time.perf_counter()
    result = pynet.sweep(make_case, grid, folder=args.folder, scheduler=args.scheduler, n_workers=args.workers,
                         progress=True)
    wall = time.perf_counter() - started
    completed = int((result.status == "completed").sum())
    print(f"{result.status.size} runs, {completed} completed, {int(result.reused.sum())} reused, "
          f"wall time {wall:.1f} s, run time {np.nansum(result.wall_time_s.values):.1f} s")
    fill = (result.max_projected_area / result.design_area).rename("fill")
    table = xr_table(result, fill)
    print(table.to_string(float_format=lambda v: f"{v:.3f}"))
    path = Path(args.folder) / "sweep_traction_map.png"
    index_map(result, path)
    print(f"wrote {Path(args.folder) / RESULT_FILE} and {path}")


def xr_table(result, fill):
    """Per N: the best and worst (alpha, L_s) for the fill ratio, and the range of opening times."""
    import pandas as pd

    rows = {}
    for corners in result.corners.values:
        f = fill.sel(corners=corners).stack(setting=("angle", "ignition_length"))
        opening = result.opening_time.sel(corners=corners)
        if not np.isfinite(f.values).any():  # every run of this N failed
            rows[int(corners)] = {"best fill": np.nan, "worst fill": np.nan}
            continue
        # one (alpha, L_s) pair that holds the extreme (a tie picks the first)
        best = f.isel(setting=int(np.nanargmax(f.values)))
        worst = f.isel(setting=int(np.nanargmin(f.values)))
        rows[int(corners)] = {
            "best fill": float(best), "at alpha": float(best.angle), "at L_s": float(best.ignition_length),
            "worst fill": float(worst), "at alpha ": float(worst.angle),
            "at L_s ": float(worst.ignition_length),
            "opening min [s]": float(opening.min()), "opening max [s]": float(opening.max()),
        }
    return pd.DataFrame(rows).T.rename_axis("N")


if __name__ == "__main__":
    main()
