"""Regenerate the figures of docs/nets.md and print its table.

    python3 -P docs/make_net_figures.py          # all figures, ~10 s
    python3 -P docs/make_net_figures.py --no-run # skip the two-step launch run

Writes docs/figures/*.png (each under ~400 KB) and prints the markdown table
of the 56 m / 0.4 m / 2.0 kg nets to stdout (pasted into docs/nets.md).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection  # noqa: E402

import pynet  # noqa: E402

FIGURES = Path(__file__).resolve().parent / "figures"
CORNERS = (3, 4, 6, 8)
NAMES = {3: "triangle", 4: "square", 6: "hexagon", 8: "octagon"}
DIAMETER, GRID, MASS = 56.0, 0.4, 2.0  # the paper's traction-mode study (§5.2, Fig 13)
COARSE_GRID = 4.0


def save(fig, path, dpi):
    """Save as an optimised 8-bit palette PNG (line drawings need few colours): a third the size."""
    import io

    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=dpi, format="png")
    plt.close(fig)
    buffer.seek(0)
    image = Image.open(buffer).convert("RGB").quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    image.save(path, optimize=True)
    return path


def segments(net, axes=(0, 1)):
    return net.position[net.element_nodes][:, :, list(axes)]


def length_colours(net):
    """One colour per distinct rest length (to 1e-9): sides dark, border elements orange."""
    rest = net.rest_length
    key = np.round(rest / rest.max() * 1e9)
    values = np.unique(key)
    palette = ["#1f3b73", "#e07b00", "#2a9d3f"]
    side = np.argmin(np.abs(values / 1e9 * rest.max() - net.attributes["grid"]))
    order = [side] + [k for k in range(len(values)) if k != side]
    colour_of = {values[k]: palette[n] for n, k in enumerate(order)}
    return [colour_of[k] for k in key]


def mark_corners(ax, net, size=4):
    corner = net.position[net.attributes["corner_nodes"]]
    centre = net.position[net.attributes["centre_node"]]
    ax.plot(corner[:, 0], corner[:, 1], "o", color="#c0392b", ms=size, zorder=3, label="corners (bullets)")
    ax.plot(centre[0], centre[1], "s", color="#8e44ad", ms=size, zorder=3, label="centre (cap)")


def fine_net_figure(corners):
    """A 56 m / 0.4 m net: the whole net and a zoom on the centre, where the patches meet."""
    net = pynet.rhombic_net(corners, DIAMETER, GRID, mass=MASS)
    fig, (whole, zoom) = plt.subplots(1, 2, figsize=(10, 5.2), gridspec_kw={"width_ratios": [1.25, 1]})
    whole.add_collection(LineCollection(segments(net), colors="#1f3b73", linewidths=0.12))
    mark_corners(whole, net, size=4)
    half = 3.2
    whole.add_patch(plt.Rectangle((-half, -half), 2 * half, 2 * half, fill=False, ec="#c0392b", lw=0.8))
    radius = DIAMETER / 2
    whole.set_xlim(-radius * 1.05, radius * 1.05)
    whole.set_ylim(-radius * 1.05, radius * 1.05)
    whole.set_title(f"{NAMES[corners]}: {net.n_node} nodes, {net.n_element} elements")
    middle = net.position[net.element_nodes].mean(axis=1)
    near = np.all(np.abs(middle[:, :2]) < half + 1.0, axis=1)
    zoom.add_collection(LineCollection(segments(net)[near], colors=np.array(length_colours(net), dtype=object)[near],
                                       linewidths=0.8))
    centre = net.position[net.attributes["centre_node"]]
    zoom.plot(centre[0], centre[1], "s", color="#8e44ad", ms=6)
    zoom.set_xlim(-half, half)
    zoom.set_ylim(-half, half)
    zoom.set_title(f"centre, {2 * half:.1f} m wide: cell side {net.attributes['grid']:.4g} m")
    for ax in (whole, zoom):
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    whole.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, fontsize=7)
    fig.suptitle(f"Rhombic {NAMES[corners]} net, D_d = {DIAMETER:g} m, grid {GRID:g} m, {MASS:g} kg "
                 f"({net.attributes['construction']})", fontsize=9)
    fig.tight_layout()
    path = FIGURES / f"net_{corners}_56m_0.4m.png"
    save(fig, path, dpi=150)
    return path, net


def coarse_nets_figure():
    """The four outlines at grid 4 m, like the paper's Fig 13, with rest lengths coloured."""
    fig, axes = plt.subplots(1, 4, figsize=(14, 4.0))
    for ax, corners in zip(axes, CORNERS):
        net = pynet.rhombic_net(corners, DIAMETER, COARSE_GRID, mass=MASS)
        ax.add_collection(LineCollection(segments(net), colors=length_colours(net), linewidths=1.0))
        mark_corners(ax, net, size=5)
        a = net.attributes
        spread = (f"l0 = {a['rest_length_min']:.3g} m" if a["rest_length_distinct"] == 1
                  else f"l0 = {a['rest_length_min']:.3g} / {a['rest_length_max']:.3g} m")
        ax.set_title(f"{corners} corners ({NAMES[corners]})\nM = {a['cells_per_side']}, {spread}", fontsize=9)
        r = DIAMETER / 2 * 1.05
        ax.set_xlim(-r, r)
        ax.set_ylim(-r, r)
        ax.set_aspect("equal")
        ax.set_xticks([-28, 0, 28])
        ax.set_yticks([-28, 0, 28])
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=8)
    fig.suptitle(f"Rhombic nets, D_d = {DIAMETER:g} m, grid {COARSE_GRID:g} m (coarse, to show the cells; "
                 "orange: border elements of the sector construction)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    path = FIGURES / "nets_coarse_4m.png"
    save(fig, path, dpi=110)
    return path


def stowed_figure():
    """A 56 m hexagon (grid 2 m) folded in the default canister: 3-D and side view."""
    canister = pynet.Canister()
    net = pynet.rhombic_net(6, DIAMETER, 2.0, mass=MASS)
    folded = pynet.stow(net, canister)
    r, d = canister.radius, canister.depth
    fig = plt.figure(figsize=(11, 4.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.add_collection3d(Line3DCollection(folded[net.element_nodes], colors="#1f3b73", linewidths=0.25))
    phi = np.linspace(0, 2 * math.pi, 73)
    # the airdrop axis a = -z points out of the mouth (z = 0): the canister is behind it, 0 <= z <= d
    for z in (0.0, d):
        ax.plot(r * np.cos(phi), r * np.sin(phi), z + 0 * phi, color="#7f8c8d", lw=1.0)
    for p in phi[::9]:
        ax.plot([r * math.cos(p)] * 2, [r * math.sin(p)] * 2, [0.0, d], color="#7f8c8d", lw=0.6)
    corner = folded[net.attributes["corner_nodes"]]
    ax.scatter(corner[:, 0], corner[:, 1], corner[:, 2], color="#c0392b", s=18, depthshade=False)
    ax.scatter([0], [0], [0], color="#8e44ad", marker="s", s=22, depthshade=False)
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_zlim(-0.02, d)
    ax.set_box_aspect((2 * r, 2 * r, d + 0.02))
    ax.set_xticks([-r, 0, r])
    ax.set_yticks([-r, 0, r])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=22, azim=-60)
    ax.set_title("3-D view (mouth at z = 0 facing down, axis -z)", fontsize=9)
    side = fig.add_subplot(1, 2, 2)
    side.add_collection(LineCollection(folded[net.element_nodes][:, :, [0, 2]], colors="#1f3b73", linewidths=0.25))
    side.plot([-r, -r, r, r], [0, d, d, 0], color="#7f8c8d", lw=1.2)
    side.plot([-r, r], [0, 0], color="#7f8c8d", lw=0.8, ls="--")
    side.plot(corner[:, 0], corner[:, 2], "o", color="#c0392b", ms=4, label="corners (bullets) on the rim")
    side.plot([0], [0], "s", color="#8e44ad", ms=5, label="centre (cap) at the mouth centre")
    side.set_aspect("equal")
    side.set_xlim(-1.15 * r, 1.15 * r)
    side.set_ylim(-0.06, 1.1 * d)
    side.annotate("mouth, a = -z", (0.0, 0.0), (0.02, -0.045), fontsize=7, color="#555555")
    side.set_xlabel("x [m]")
    side.set_ylabel("z [m]")
    side.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)
    side.set_title("side view (x-z)", fontsize=9)
    fig.suptitle(f"Stowed fold: hexagon D_d = {DIAMETER:g} m (grid 2 m for legibility) in the default canister "
                 f"r = {r} m, d = {d} m; node at flat radius rho -> radius r rho/R, depth d sin(pi rho/R)",
                 fontsize=9)
    fig.tight_layout()
    path = FIGURES / "stowed_hexagon_canister.png"
    save(fig, path, dpi=120)
    return path


def launch_figure():
    """First instants of a two-step airdrop with the default launch parameters:
    56 m hexagon at grid 2 m (631 nodes, ~1.5 s to compute), ground scene."""
    net = pynet.rhombic_net(6, DIAMETER, 2.0, mass=MASS)
    launch = pynet.two_step(bullet_mass=pynet.equal_energy_bullet_mass(6))
    case = pynet.Case(net, launch, scene="ground", output=pynet.Output(t_end=0.8, interval=0.01))
    start = time.perf_counter()
    ds = case.run()
    elapsed = time.perf_counter() - start
    fired = float(ds.trigger_time.values[0])
    times = [0.0, 0.1, 0.2, round(fired, 2), 0.4, 0.6, 0.8]
    elements = ds.element_node.values
    fig, (plan, side) = plt.subplots(1, 2, figsize=(12, 5.2))
    colours = plt.cm.viridis(np.linspace(0, 0.92, len(times)))
    heavy = ds.node_point_mass.values > 0
    for t, colour in zip(times, colours):
        position = ds.position.sel(time=t, method="nearest").values
        for ax, (a, b) in ((plan, (0, 1)), (side, (0, 2))):
            ax.add_collection(LineCollection(position[elements][:, :, [a, b]], colors=[colour], linewidths=0.3))
            ax.plot(position[heavy, a], position[heavy, b], "o", color=colour, ms=3,
                    label=f"t = {t:.2f} s" + (" (trigger)" if abs(t - fired) < 0.006 else "") if a == 0 and b == 1
                    else None)
    for ax, labels in ((plan, ("x [m]", "y [m]")), (side, ("x [m]", "z [m]"))):
        ax.autoscale()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.grid(alpha=0.3)
    plan.set_title("plan view", fontsize=9)
    side.set_title("side view (airdrop: axis -z)", fontsize=9)
    plan.legend(loc="upper right", fontsize=7)
    fig.suptitle(f"Two-step launch, hexagon D_d = 56 m (grid 2 m), ground scene, defaults v1 = 10 m/s, "
                 f"L_s = 3 m, v2 = 15 m/s, alpha = 25 deg, cap 1 kg, bullets 1 kg; trigger at {fired:.4f} s",
                 fontsize=9)
    fig.tight_layout()
    path = FIGURES / "two_step_hexagon_first_instants.png"
    save(fig, path, dpi=110)
    return path, fired, elapsed


def table(nets):
    lines = ["| N | outline | nodes | elements | cells per side M | actual grid [m] | rest length min [m] "
             "| rest length max [m] | distinct | tether length [m] | tether diameter [mm] | net mass [kg] "
             "| outline area [m²] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for corners in CORNERS:
        net = nets[corners]
        a = net.attributes
        area = corners / 2 * (DIAMETER / 2) ** 2 * math.sin(2 * math.pi / corners)
        lines.append(f"| {corners} | {a['outline']} | {net.n_node} | {net.n_element} | {a['cells_per_side']} "
                     f"| {a['grid']:.6f} | {a['rest_length_min']:.6f} | {a['rest_length_max']:.6f} "
                     f"| {a['rest_length_distinct']} | {net.total_tether_length():.1f} "
                     f"| {a['tether_diameter'] * 1e3:.4f} | {net.tether_mass():.12g} | {area:.0f} |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-run", action="store_true", help="skip the two-step launch figure (a 1.5 s run)")
    args = parser.parse_args()
    FIGURES.mkdir(parents=True, exist_ok=True)
    written, nets = [], {}
    for corners in CORNERS:
        path, nets[corners] = fine_net_figure(corners)
        written.append(path)
    written.append(coarse_nets_figure())
    written.append(stowed_figure())
    if not args.no_run:
        path, fired, elapsed = launch_figure()
        written.append(path)
        print(f"two-step launch: trigger at {fired:.6f} s, run {elapsed:.2f} s")
    for path in written:
        size = path.stat().st_size / 1024
        print(f"{path.relative_to(FIGURES.parent.parent)}: {size:.0f} KB" + ("  (over 400 KB!)" if size > 400 else ""))
    print()
    print(table(nets))


if __name__ == "__main__":
    main()
