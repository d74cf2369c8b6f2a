#!/usr/bin/env python3
"""Entanglement at 56 m: one-step against two-step and N = 4 against N = 6,
as ensembles with the crossing watch, on two grids (issue 18, point 4).

    python3 -P studies/entanglement_schemes.py run [--grids 1.6 0.8] [--members 12]
    python3 -P studies/entanglement_schemes.py run --airdrop [--members 12]   # the 14 m net
    python3 -P studies/entanglement_schemes.py run --airdrop --contact [--members 6]
    python3 -P studies/entanglement_schemes.py report

Sets: the study's square net launched in one step (scheme_one_step) and in
two steps (traction_4), and the hexagon in two steps (traction_6), on the
equivalent nets of ``--grids`` (docs/fidelity.md), in orbit, to 8 s (past
every mode's opening), contact off with the crossing watch on (`&output
crossings`, docs/contact.md): the count of element pairs that passed
through each other between steps. A crossing count is not an equivalent
index (a coarse net has fewer, thicker tethers), so the verdict is judged
per grid and trusted where the grids agree: the count's ratio between two
schemes on one grid, not the count itself.

With ``--airdrop``: the paper's airdrop-size net instead (airdrop_c, the
14 m hexagon on its 0.4 m grid, studies/airdrop_schemes.py's cases: the
airdrop scene, ejection straight down, one step against two steps with
its cap), to that study's 2.5 s, with the crossing watch; with
``--contact`` as well, with self-contact on (its default law, docs/contact.md)
instead of the watch, to CONTACT_T_END = 1 s (the opening, where the
schemes part): the entanglement indexes of tethers that cannot pass
through each other (pairs in contact, clusters, lasting contacts). Its
cost here: 84-908 s of CPU a one-step member for that second (the watch:
29 s for 2.5 s); the two-step launch's steps collapse near contact
(docs/contact.md), so that set does not finish.

Findings: the two-step scheme has fewer crossings than the one-step scheme
(the paper: "the net tethers are effectively segregated ... penetration and
entanglement problems would less probably occur"); the hexagon fewer than
the square. Confidence: bootstrap of the member means (4000 resamples).
Writes studies/results/entanglement_schemes/entanglement_schemes.json and
docs/figures/entanglement_full_scale.png (crossings and contacts against
time, mean and sd band of each set's members).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import xarray as xr

import pynet

HERE = Path(__file__).resolve().parent
FIGURE = HERE.parent / "docs" / "figures" / "entanglement_full_scale.png"
SETS = {"one-step N = 4": "scheme_one_step", "two-step N = 4": "traction_4", "two-step N = 6": "traction_6"}
T_END = 8.0
#: (fewer, more, finding, per element): nets of different sizes compare per element (the hexagon has
#: more elements than the square on the same grid), one net's two launches compare as counts
COMPARISONS = (("two-step N = 4", "one-step N = 4", "the two-step scheme has fewer crossings than the one-step", False),
               ("two-step N = 6", "two-step N = 4", "the hexagon (N = 6) has fewer crossings per element than the square",
                True))
AIRDROP_COMPARISONS = (("two-step 14 m hexagon", "one-step 14 m hexagon",
                        "the two-step scheme has fewer crossings than the one-step", False),)
INDEXES = ("crossings_occurred_total", "first_crossing_occurred_time")
#: the airdrop-size net (issue 17, point 9): label -> (airdrop case, scheme), in the airdrop scene
AIRDROP_NET = "airdrop_c"
AIRDROP_SETS = {"one-step 14 m hexagon": (AIRDROP_NET, "one_step"), "two-step 14 m hexagon": (AIRDROP_NET, "two_step")}
AIRDROP_SCENE = "ground"
#: with contact on: the end of the runs [s]
CONTACT_T_END = 1.0
#: with contact on: the indexes kept per set, and the comparisons (fewer, more, finding, index)
CONTACT_INDEXES = ("max_pairs_in_contact", "final_pairs_in_contact", "max_contact_clusters", "max_contact_node_share",
                   "max_lasting_contacts", "final_lasting_contacts", "max_longest_contact", "crossings_prevented_total")
CONTACT_COMPARISONS = (("two-step 14 m hexagon", "one-step 14 m hexagon",
                        "the two-step scheme has fewer element pairs in contact at the peak", "max_pairs_in_contact"),
                       ("two-step 14 m hexagon", "one-step 14 m hexagon",
                        "the two-step scheme has fewer lasting contacts (tangles)", "max_lasting_contacts"))


def _equivalent_nets():
    spec = importlib.util.spec_from_file_location("equivalent_nets", HERE / "equivalent_nets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def set_case(mode: str, grid: float) -> pynet.Case:
    case = _equivalent_nets().mode_case(mode, grid, T_END)
    return case.replace(output=replace(case.output, crossings=True))


def _airdrop_schemes():
    spec = importlib.util.spec_from_file_location("airdrop_schemes", HERE / "airdrop_schemes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def airdrop_case(net: str, scheme: str, contact: bool = False) -> pynet.Case:
    """The airdrop study's case (its scene, cap, solver and t_end) with the crossing watch on,
    or with self-contact on."""
    case = _airdrop_schemes().scheme_case(net, scheme, AIRDROP_SCENE)
    if contact:
        return case.replace(contact=pynet.Contact(enabled=True), output=replace(case.output, t_end=CONTACT_T_END))
    return case.replace(output=replace(case.output, crossings=True))


def airdrop_folder(out: Path, net: str, scheme: str, contact: bool = False) -> Path:
    return out / f"{net}_{scheme}_{AIRDROP_SCENE}{'_contact' if contact else ''}"


def run_one(case: pynet.Case, folder: Path, label: str, args) -> None:
    started = time.perf_counter()
    result = pynet.ensemble(case, args.members, folder=folder, n_workers=args.workers, progress=not args.quiet)
    count = "crossings_occurred_total" if "crossings_occurred_total" in result else "max_pairs_in_contact"
    print(f"{label}: {int((result.status == 'completed').sum())}/{args.members} completed, "
          f"{count} {float(result[count].mean()):.0f} +- {float(result[count].std(ddof=1)):.0f}, member CPU "
          f"{float(result.cpu_time_s.mean()):.1f} s, wall {time.perf_counter() - started:.0f} s", flush=True)


def run(args) -> None:
    out = Path(args.out)
    if args.airdrop:
        for label, (net, scheme) in AIRDROP_SETS.items():
            run_one(airdrop_case(net, scheme, args.contact), airdrop_folder(out, net, scheme, args.contact),
                    label + (" (contact)" if args.contact else ""), args)
        return
    for grid in args.grids:
        for label, mode in SETS.items():
            run_one(set_case(mode, grid), out / f"{mode}_h{grid:g}", f"{label} h = {grid:g} m", args)


def verdict_of(confidence: float) -> str:
    return "holds" if confidence >= 0.95 else "does not hold" if confidence <= 0.05 else "undecided"


def bootstrap_less(a: np.ndarray, b: np.ndarray, draws: int = 4000) -> float:
    """Share of bootstrap resamples in which a's mean is below b's."""
    rng = np.random.default_rng(0)
    ma = rng.choice(a, size=(draws, len(a)), replace=True).mean(axis=1)
    mb = rng.choice(b, size=(draws, len(b)), replace=True).mean(axis=1)
    return float(np.mean(ma < mb))


def _members(path: Path):
    """An ensemble's completed members (its sweep.nc)."""
    # times as the file's seconds since the launch, not dates
    with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as result:
        result = result.load()
    return result.where(result.status == "completed", drop=True)


def _completed_members(folder: Path):
    """The scalar indexes of an interrupted ensemble's completed member files (member dimension), with
    their CPU time; None without one."""
    summaries = []
    for path in sorted(folder.glob("run-*.nc")):
        with pynet.open_dataset(path) as ds:
            if ds.attrs.get("status") != "completed":
                continue
            summary = ds.pynet.summary().load()
            summary["cpu_time_s"] = float(ds.attrs["cpu_time_s"])
            summaries.append(summary)
    return xr.concat(summaries, dim="member") if summaries else None


def _completed_series(folder: Path, names):
    """The time series ``names`` of an ensemble's completed members (its sweep.nc, or its member files
    when it was interrupted); None without one."""
    if (folder / "sweep.nc").exists():
        return _members(folder / "sweep.nc")
    series = []
    for path in sorted(folder.glob("run-*.nc")):
        with xr.open_dataset(path, decode_times=False) as ds:
            if ds.attrs.get("status") == "completed":
                series.append(ds[list(names)].load())
    return xr.concat(series, dim="member") if series else None


def _set_row(result, n_element: int) -> dict:
    return {"members": int(result.sizes["member"]), "cpu_time_s_mean": float(result.cpu_time_s.mean()),
            "elements": n_element,
            **{name: [float(result[name].mean()), float(result[name].std(ddof=1))] for name in INDEXES if name in result}}


def compare(values: dict, elements: dict, comparisons, grids, context: str, cpu_time_s: float) -> dict:
    """Per comparison and grid: the bootstrap confidence that the first set has fewer crossings
    (per element where the nets differ); the verdict where the grids agree."""
    findings = {}
    for fewer, more, text, per_element in comparisons:
        per_grid = {}
        for grid in grids:
            if (fewer, grid) in values and (more, grid) in values:
                a, b = values[(fewer, grid)], values[(more, grid)]
                if per_element:
                    a, b = a / elements[(fewer, grid)], b / elements[(more, grid)]
                per_grid[grid] = {"confidence": bootstrap_less(a, b), fewer: [float(a.mean()), float(a.std(ddof=1))],
                                  more: [float(b.mean()), float(b.std(ddof=1))], "ratio": float(a.mean() / b.mean()),
                                  "members": [len(a), len(b)]}
        if not per_grid:
            continue
        confidences = [v["confidence"] for v in per_grid.values()]
        agree = all(c >= 0.95 for c in confidences) or all(c <= 0.05 for c in confidences)
        confidence = min(confidences) if np.mean(confidences) >= 0.5 else max(confidences)
        verdict = verdict_of(confidence)
        name = f"entanglement: {text} ({context})"
        findings[name] = {
            "numbers": "; ".join(f"h = {g} m: {v[fewer][0]:.4g} ± {v[fewer][1]:.2g} against {v[more][0]:.4g} ± "
                                 f"{v[more][1]:.2g} (ratio {v['ratio']:.2f})" for g, v in per_grid.items()),
            "confidence": confidence, "verdict": verdict if agree or len(per_grid) == 1 else "undecided (grids disagree)",
            "fidelity": "; ".join(f"h = {g} m, {min(v['members'])}-{max(v['members'])} members a set"
                                  if min(v["members"]) != max(v["members"]) else f"h = {g} m, {v['members'][0]} members a set"
                                  for g, v in per_grid.items()) + "; judged per grid",
            "cpu_time_s": cpu_time_s, "per_grid": per_grid}
        print(f"{name}: {findings[name]['numbers']} -> {findings[name]['verdict']} ({confidence:.3f})")
    return findings


def contact_report(out: Path, sets: dict) -> dict:
    """The 14 m net with contact on: each set's entanglement indexes (into ``sets``) and the
    bootstrap confidence that the two-step scheme has fewer contacts and tangles."""
    results, cpu = {}, 0.0
    for label, (net, scheme) in AIRDROP_SETS.items():
        folder = airdrop_folder(out, net, scheme, contact=True)
        case = airdrop_case(net, scheme, contact=True)
        result = _members(folder / "sweep.nc") if (folder / "sweep.nc").exists() else _completed_members(folder)
        if result is None:
            continue
        results[label] = result
        row = {"members": int(result.sizes["member"]), "cpu_time_s_mean": float(result.cpu_time_s.mean()),
               "elements": case.mesh.n_element,
               **{name: [float(result[name].mean()), float(result[name].std(ddof=1))]
                  for name in CONTACT_INDEXES if name in result}}
        sets[f"{label} ({net}, {AIRDROP_SCENE}, contact on, 0-{case.output.t_end:g} s), h = 0.4 m"] = row
        cpu += row["cpu_time_s_mean"] * row["members"]
    findings = {}
    for fewer, more, text, index in CONTACT_COMPARISONS:
        if (fewer not in results or more not in results or index not in results[fewer]
                or min(results[fewer].sizes["member"], results[more].sizes["member"]) < 2):
            continue
        a, b = results[fewer][index].values, results[more][index].values
        confidence = bootstrap_less(a, b)
        verdict = verdict_of(confidence)
        name = f"entanglement: {text} (self-contact on, 14 m airdrop net {AIRDROP_NET}, {AIRDROP_SCENE})"
        findings[name] = {"numbers": f"{a.mean():.3g} ± {a.std(ddof=1):.2g} against {b.mean():.3g} ± {b.std(ddof=1):.2g}",
                          "confidence": confidence, "verdict": verdict,
                          "fidelity": f"h = 0.4 m, {len(a)} and {len(b)} members, bootstrap", "cpu_time_s": cpu,
                          "index": index}
        print(f"{name}: {findings[name]['numbers']} -> {verdict} ({confidence:.3f})")
    return findings


def _band(ax, result, name, label, scale=1.0, **style):
    """Mean +- sd over the members of the time series ``name`` (times scale), one line and band."""
    times = result.time.values.astype(float)
    value = result[name] * scale
    mean, sd = value.mean("member").values, value.std("member", ddof=1).values
    (line,) = ax.plot(times, mean, label=f"{label} ({result.sizes['member']})", **style)
    ax.fill_between(times, mean - sd, mean + sd, color=line.get_color(), alpha=0.25, lw=0)


def figure(out: Path, path: Path = FIGURE) -> Path | None:
    """The crossings (56 m per element, on each grid; the 14 m net) and, with contact, the pairs in
    contact and the lasting contacts of the 14 m net, against time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = []
    sets56 = sorted(out.glob("*_h*/sweep.nc"))
    airdrop = {label: airdrop_folder(out, net, scheme) / "sweep.nc" for label, (net, scheme) in AIRDROP_SETS.items()}
    contact = {label: airdrop_folder(out, net, scheme, True) for label, (net, scheme) in AIRDROP_SETS.items()}
    contact = {label: _completed_series(folder, ("pairs_in_contact", "lasting_contacts"))
               for label, folder in contact.items()}
    if sets56:
        panels.append("56")
    if any(p.exists() for p in airdrop.values()):
        panels.append("14")
    if any(result is not None for result in contact.values()):
        panels += ["pairs", "lasting"]
    if not panels:
        return None
    columns = min(len(panels), 2)
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.6 * columns, 3.4 * rows), squeeze=False)
    axes = dict(zip(panels, axes.ravel()))
    if "56" in axes:
        ax = axes["56"]
        for sweep in sets56:
            mode, grid = sweep.parent.name.rsplit("_h", 1)
            label = {v: k for k, v in SETS.items()}[mode]
            result = _members(sweep)
            # a colour per set, a line style per grid
            _band(ax, result, "crossings_occurred_cumulative", f"{label}, h = {grid} m",
                  scale=1.0 / set_case(mode, float(grid)).mesh.n_element, ls="-" if grid == "1.6" else "--",
                  color=f"C{list(SETS).index(label)}")
        ax.set_title("56 m: crossings per element (watch)", fontsize=9)
        ax.set_ylabel("crossings / element")
    for key, name, title, sets in (("14", "crossings_occurred_cumulative", "14 m airdrop net: crossings (watch)",
                                    airdrop),
                                   ("pairs", "pairs_in_contact", "14 m, contact on: pairs in contact", contact),
                                   ("lasting", "lasting_contacts", "14 m, contact on: lasting contacts", contact)):
        if key not in axes:
            continue
        for label, source in sets.items():
            if isinstance(source, Path):
                source = _members(source) if source.exists() else None
            if source is not None:
                _band(axes[key], source, name, label)
        axes[key].set_title(title, fontsize=9)
    for ax in axes.values():
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report(args) -> None:
    out = Path(args.out)
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg(), "pynet": pynet.__version__,
              "t_end": T_END, "sets": {}, "findings": {}}
    values, elements = {}, {}
    for path in sorted(out.glob("*_h*/sweep.nc")):
        mode, grid = path.parent.name.rsplit("_h", 1)
        label = {v: k for k, v in SETS.items()}[mode]
        result = _members(path)
        values[(label, grid)] = result.crossings_occurred_total.values
        elements[(label, grid)] = set_case(mode, float(grid)).mesh.n_element
        record["sets"][f"{label}, h = {grid} m"] = _set_row(result, elements[(label, grid)])
    grids = sorted({g for _, g in values}, key=float)
    cpu = float(sum(row["cpu_time_s_mean"] * row["members"] for row in record["sets"].values()))
    record["findings"].update(compare(values, elements, COMPARISONS, grids, f"crossing watch, 56 m, 0-{T_END:g} s", cpu))
    # the 14 m airdrop net, on its own grid
    airdrop_values, airdrop_elements, airdrop_cpu = {}, {}, 0.0
    for label, (net, scheme) in AIRDROP_SETS.items():
        path = airdrop_folder(out, net, scheme) / "sweep.nc"
        if not path.exists():
            continue
        case = airdrop_case(net, scheme)
        result = _members(path)
        airdrop_values[(label, "0.4")] = result.crossings_occurred_total.values
        airdrop_elements[(label, "0.4")] = case.mesh.n_element
        row = _set_row(result, case.mesh.n_element)
        record["sets"][f"{label} ({net}, {AIRDROP_SCENE}, 0-{case.output.t_end:g} s), h = 0.4 m"] = row
        airdrop_cpu += row["cpu_time_s_mean"] * row["members"]
        airdrop_t_end = case.output.t_end
    if airdrop_values:
        record["findings"].update(compare(
            airdrop_values, airdrop_elements, AIRDROP_COMPARISONS, ["0.4"],
            f"crossing watch, 14 m airdrop net {AIRDROP_NET}, {AIRDROP_SCENE}, 0-{airdrop_t_end:g} s", airdrop_cpu))
    record["findings"].update(contact_report(out, record["sets"]))
    out.mkdir(parents=True, exist_ok=True)
    (out / "entanglement_schemes.json").write_text(json.dumps(record, indent=1))
    print(f"wrote {out / 'entanglement_schemes.json'}")
    written = figure(out)
    if written is not None:
        print(f"wrote {written}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    runner = commands.add_parser("run")
    runner.add_argument("--grids", nargs="+", type=float, default=[1.6])
    runner.add_argument("--members", type=int, default=12)
    runner.add_argument("--workers", type=int, default=1)
    runner.add_argument("--airdrop", action="store_true", help="the 14 m airdrop net's two schemes instead")
    runner.add_argument("--contact", action="store_true", help="with --airdrop: self-contact on instead of the watch")
    runner.add_argument("-q", "--quiet", action="store_true")
    reporter = commands.add_parser("report")
    for sub in (runner, reporter):
        sub.add_argument("--out", default=str(HERE / "results" / "entanglement_schemes"))
    args = parser.parse_args()
    run(args) if args.command == "run" else report(args)


if __name__ == "__main__":
    main()
