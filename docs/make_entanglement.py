"""One-step against two-step entanglement, as small ensembles (docs/contact.md).

    python3 -P docs/make_entanglement.py [--members 4] [--workers 2] [--folder studies/results/entanglement]

Square nets (4-point traction) of 8 m design diameter, grid 0.5 m, the
study's areal density, in orbit shooting along-track, 1.5 s, self-contact on
with the default law: the paper's one-step launch (bullets 1.5 kg at 15 m/s,
25 degrees) against its two-step launch (cap 1 kg at 10 m/s, bullets at
15 m/s after L_s = 1 m). Each scheme is an ensemble of members whose stowed
nodes are displaced by 1 mm (sd): the spread of a chaotic deployment
(SPEC §7). Writes the members and sweep.nc per scheme into the folder, the
figure docs/figures/entanglement_schemes.png and prints the numbers that
docs/contact.md quotes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import pynet

HERE = Path(__file__).resolve().parent
DIAMETER, GRID = 8.0, 0.5
MASS = 2.0 * (DIAMETER / 56.0) ** 2
ALONG_TRACK = pynet.Canister(axis=(0.0, 1.0, 0.0))


def scheme_case(scheme: str) -> pynet.Case:
    net = pynet.rhombic_net(corners=4, diameter=DIAMETER, grid=GRID, mass=MASS)
    if scheme == "one_step":
        launch = pynet.one_step(v0=15.0, alpha=25.0, bullet_mass=1.5, canister=ALONG_TRACK)
    else:
        launch = pynet.two_step(v1=10.0, v2=15.0, alpha=25.0, ignition_length=1.0, bullet_mass=1.5,
                                cap_mass=1.0, canister=ALONG_TRACK)
    return pynet.Case(net, launch, scene="orbit", contact=pynet.Contact(enabled=True),
                      solver=pynet.Solver(rtol=1e-4, atol=1e-4), output=pynet.Output(t_end=1.5, interval=0.02))


def member_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("run-*.nc"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--folder", default=str(HERE.parent / "studies" / "results" / "entanglement"))
    parser.add_argument("--analyse", action="store_true", help="only read the members already in the folder")
    args = parser.parse_args()
    folders = {scheme: Path(args.folder) / scheme for scheme in ("one_step", "two_step")}
    if not args.analyse:
        for scheme, folder in folders.items():
            pynet.ensemble(scheme_case(scheme), args.members, pynet.Perturbation(position=1e-3), seed=17,
                           folder=folder, n_workers=args.workers)
    # the members' own files: a member that failed keeps its records up to the failure
    names = ("max_pairs_in_contact", "max_contact_clusters", "max_contact_node_share", "max_lasting_contacts",
             "max_longest_contact", "crossings_prevented_total", "max_D_h")
    series = {}
    print(f"{'scheme':9s} {'status':9s} {'t_reached':>9s} {'steps':>7s} " + " ".join(f"{n:>14s}" for n in names))
    for scheme, folder in folders.items():
        series[scheme] = []
        for path in member_files(folder):
            with pynet.open_dataset(path) as ds:
                s = ds.pynet.summary()
                print(f"{scheme:9s} {ds.attrs['status']:9s} {float(ds.time[-1]):9.3f} {ds.attrs['steps_accepted']:7d} "
                      + " ".join(f"{float(s[n]):14.4g}" for n in names))
                series[scheme].append((ds.time.values.copy(), ds.pairs_in_contact.values.copy(),
                                       ds.contact_clusters.values.copy(), ds.attrs.get("status_message", "")))
    for scheme, members in series.items():
        for *_, message in members:
            if message:
                print(scheme, "failed:", message)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharex=True)
    for (scheme, members), colour in zip(series.items(), ("tab:red", "tab:blue")):
        for k, (t, pairs, clusters, _) in enumerate(members):
            label = scheme.replace("_", "-") if k == 0 else None
            axes[0].plot(t, pairs, color=colour, alpha=0.7, lw=1, label=label)
            axes[1].plot(t, clusters, color=colour, alpha=0.7, lw=1, label=label)
            axes[0].plot(t[-1], pairs[-1], "x", color=colour)
    axes[0].set_ylabel("element pairs in contact")
    axes[1].set_ylabel("contact clusters")
    for axis in axes:
        axis.set_xlabel("time [s]")
    axes[0].legend()
    fig.suptitle("8 m square net, 4-point traction, default contact: each member until its end (x: last record)",
                 fontsize=9)
    fig.tight_layout()
    out = HERE / "figures" / "entanglement_schemes.png"
    fig.savefig(out, dpi=120)
    print("figure", out)


if __name__ == "__main__":
    main()
