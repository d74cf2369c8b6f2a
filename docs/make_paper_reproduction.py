"""Tables, findings, figures and docs/paper_reproduction.json of docs/paper_reproduction.md.

    python3 -P docs/make_paper_reproduction.py --full RESULTS [--studies studies/results]

RESULTS holds the 0.4 m runs of the cases to 14 s: traction_3.nc ...
traction_8.nc and scheme_one_step.nc (traction_4.nc is the two-step scheme
run, the same case), made by `pynet-run cases/NAME.nml -o RESULTS/NAME.nc`
after `python3 -P cases/make_cases.py`. The studies folder holds what
studies/equivalent_nets.py, airdrop_schemes.py, launch_parameters.py and
entanglement_schemes.py wrote (each reads its own ensembles; see their
docstrings for the commands). Every part that is missing is left out.

Each finding of SPEC §5 gets a verdict and a confidence:
- on the ensembles (12 members per mode on the equivalent net of h = 1.6 m),
  the share of bootstrap resamples of the members in which the finding
  holds for the means (as docs/ensembles.md);
- on the 0.4 m runs (one per mode), the share of draws in which it holds
  when each mode's value is drawn from a normal of the run's value and the
  spread the 0.4 m ensemble of the square net measured (its members and the
  case's own run), taken for every mode: a confidence from a measured
  spread, not a bootstrap.
Verdict: "holds" at confidence >= 0.95, "does not hold" at <= 0.05, else
"undecided".

Prints the Markdown tables; writes docs/paper_reproduction.json and the
figures into docs/figures/paper/.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import time
from pathlib import Path

import matplotlib
import numpy as np
import xarray as xr

matplotlib.use("Agg")  # figures go to files

import pynet
from pynet.plot import index_curves, net_snapshots, paper_figures

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FIGURES = HERE / "figures" / "paper"
MODES = (3, 4, 6, 8)
DRAWS = 4000
#: the trends of SPEC §5: index, more traction points make it larger (+1) or smaller (-1), text, format
TRENDS = (("opening_time", +1, "longer time to the maximum area", "{:.2f} s"),
          ("effective_time", +1, "longer effective time", "{:.2f} s"),
          ("effective_distance", +1, "longer effective distance", "{:.1f} m"),
          ("force_overall_max", -1, "lower maximum internal force", "{:.1f} N"),
          ("force_overall_mean", -1, "lower mean internal force", "{:.3f} N"),
          ("force_overall_variance", -1, "lower variance of internal force", "{:.2f} N²"),
          ("final_energy_attenuation", +1, "more energy attenuation", "{:.3f}"))
#: indexes the square net's 0.4 m members (to 10 s) and its 14 s run share (measured_spread)
POOLED = {"opening_time", "max_projected_area", "effective_time", "effective_distance", "max_D_h",
          "max_internal_diameter", "max_external_diameter", "max_deployment_radius", "design_area"}
COLUMNS = [("max_projected_area", "max area [m²]", "{:.0f}"), ("design_area", "design area [m²]", "{:.0f}"),
           ("opening_time", "opening time [s]", "{:.2f}"), ("effective_time", "effective time [s]", "{:.2f}"),
           ("effective_distance", "effective distance [m]", "{:.1f}"),
           ("max_internal_diameter", "max internal diameter [m]", "{:.1f}"),
           ("max_external_diameter", "max external diameter [m]", "{:.1f}"),
           ("max_deployment_radius", "max deployment radius [m]", "{:.2f}"),
           ("force_overall_max", "max force [N]", "{:.1f}"), ("force_overall_mean", "mean force [N]", "{:.3f}"),
           ("force_overall_variance", "force variance [N²]", "{:.2f}"),
           ("final_energy_attenuation", "energy attenuation at t_end", "{:.3f}")]


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def verdict_of(confidence: float) -> str:
    return "holds" if confidence >= 0.95 else "does not hold" if confidence <= 0.05 else "undecided"


# ------------------------------------------------------------------ samples
class Samples:
    """Per mode label, per index: member values (ensembles) or one value with an assumed sd (0.4 m runs)."""

    def __init__(self, values: dict, sd: dict | None = None):
        self.values, self.sd = values, sd

    def mean(self, label, name) -> float:
        return float(np.mean(self.values[label][name]))

    def spread(self, label, name) -> float:
        v = self.values[label][name]
        return float(np.std(v, ddof=1)) if len(v) > 1 else float(self.sd.get(name, math.nan) if self.sd else math.nan)

    def confidence(self, labels, statistic) -> float:
        """Share of draws of the labels' means for which ``statistic(dict label -> {index: mean})`` holds."""
        rng = np.random.default_rng(0)
        hits = 0
        for _ in range(DRAWS):
            means = {}
            for label in labels:
                means[label] = {}
                for name, v in self.values[label].items():
                    v = np.asarray(v, float)
                    if len(v) > 1:
                        means[label][name] = float(np.mean(rng.choice(v, size=len(v), replace=True)))
                    else:
                        sd = self.sd.get(name, 0.0) if self.sd else 0.0
                        means[label][name] = float(v[0] + (rng.normal(0.0, sd) if sd > 0 else 0.0))
            hits += bool(statistic(means))
        return hits / DRAWS


def findings(samples: Samples, design: dict, fidelity: str, cpu: float) -> list[dict]:
    """Every finding of SPEC §5 on one set of samples (labels 'N = n', 'one-step', 'two-step')."""
    out = []

    def add(finding, numbers, confidence, indexes, paper="holds"):
        out.append({"finding": finding, "numbers": numbers, "confidence": round(confidence, 4),
                    "verdict": verdict_of(confidence), "paper": paper, "fidelity": fidelity,
                    "cpu_time_s": round(cpu, 1), "indexes": list(indexes)})

    if "one-step" in samples.values and "two-step" in samples.values:
        for name, text in (("max_deployment_radius", "deployment radius"), ("max_projected_area", "projected area")):
            one, two = samples.mean("one-step", name), samples.mean("two-step", name)
            add(f"two-step beats one-step on {text} (in orbit, 56 m square net)",
                f"one-step {one:.4g} ± {samples.spread('one-step', name):.2g}, "
                f"two-step {two:.4g} ± {samples.spread('two-step', name):.2g}",
                samples.confidence(["one-step", "two-step"], lambda m, n=name: m["two-step"][n] > m["one-step"][n]),
                [name])
    modes = [f"N = {n}" for n in MODES if f"N = {n}" in samples.values]
    if len(modes) == len(MODES):  # a trend needs every mode
        def reached(m):
            return all(m[label]["max_internal_diameter"] >= 0.95 * design[label] * math.cos(math.pi / n)
                       and m[label]["max_external_diameter"] >= 0.95 * design[label]
                       for label, n in ((f"N = {n}", n) for n in MODES if f"N = {n}" in m))
        numbers = "; ".join(
            f"{label}: {samples.mean(label, 'max_internal_diameter') / (design[label] * math.cos(math.pi / int(label[4:]))):.2f}"
            f" / {samples.mean(label, 'max_external_diameter') / design[label]:.2f}" for label in modes)
        add("all modes reach the design diameters (max internal / D_d cos(π/N) and max external / D_d ≥ 0.95)",
            numbers, samples.confidence(modes, reached), ["max_internal_diameter", "max_external_diameter"])
        for name, sign, text, fmt in TRENDS:
            if not all(name in samples.values[label] for label in modes):
                continue
            numbers = ", ".join(f"{label}: {fmt.format(samples.mean(label, name))}" for label in modes)

            def trend(m, name=name, sign=sign):
                return bool(np.all(np.sign(np.diff([m[label][name] for label in modes])) == sign))
            add(f"more traction points: {text}", numbers, samples.confidence(modes, trend), [name])
    return out


def of_record(on_full: list[dict], on_coarse: list[dict]) -> list[dict]:
    """One entry per finding: the 0.4 m runs' verdict, with the equivalent-net ensembles' beside it
    as ``also``; a finding only the ensembles have is theirs. The ensembles are not the record: their
    extents are within 1-4 % of the 0.4 m runs', a grid error many times their members' spread, so a
    bootstrap on them would be overconfident, and the recoil, forces and attenuation they do not
    serve at all (docs/fidelity.md)."""
    coarse = {row["finding"]: row for row in on_coarse}
    out = []
    for row in on_full:
        entry = dict(row)
        other = coarse.pop(row["finding"], None)
        if other is not None:
            entry["also"] = {key: other[key] for key in ("numbers", "verdict", "confidence", "fidelity")}
            entry["also"]["note"] = "the equivalent net does not serve this index (docs/fidelity.md)"
        out.append(entry)
    return out + [dict(row) for row in coarse.values()]


def effective_end(ds) -> float:
    """The last record at which the projected area is at least the effective threshold (half the
    design area), if a later record is below it: when effective deployment ended (NaN: not by t_end)."""
    area = pynet.indexes.projected_area(ds).values
    threshold = pynet.indexes.DEFAULT_EFFECTIVE_FRACTION * float(ds.pynet.summary().design_area)
    above = np.flatnonzero(area >= threshold)
    if len(above) == 0 or above[-1] == len(area) - 1:
        return math.nan
    return float(ds.time.values[above[-1]])


def full_grid_samples(folder: Path, spread: dict) -> tuple[Samples, dict, dict, dict]:
    """The 0.4 m runs as samples of one value each, with the square net's measured 0.4 m spread."""
    runs, values, design, info = {}, {}, {}, {}
    for n in MODES:
        runs[f"N = {n}"] = folder / f"traction_{n}.nc"
    runs["one-step"] = folder / "scheme_one_step.nc"
    runs["two-step"] = folder / "traction_4.nc"
    datasets = {}
    for label, path in runs.items():
        if not path.exists():
            continue
        ds = pynet.open_dataset(path)
        if ds.attrs.get("status") != "completed":
            continue
        datasets[label] = ds
        summary = ds.pynet.summary()
        values[label] = {name: [float(summary[name])] for name in summary.data_vars}
        design[label] = float(ds.attrs["design_diameter"])
        info[label] = {"t_end": float(ds.time[-1]), "cpu_time_s": float(ds.attrs.get("cpu_time_s", math.nan)),
                       "nodes": int(ds.sizes["node"]), "members": 1, "fidelity": "0.4 m (the paper's grid)",
                       "energy_closure": float(ds.attrs.get("energy_closure", math.nan)),
                       "effective_deployment_ended_s": effective_end(ds),
                       "indexes": {name: v[0] for name, v in values[label].items()}}
    return Samples(values, spread), design, info, datasets


def ensemble_samples(folder: Path, grid: float) -> tuple[Samples, dict, dict]:
    """The equivalent-net ensembles of studies/equivalent_nets.py at ``grid``."""
    labels = {f"traction_{n}": f"N = {n}" for n in MODES}
    labels["scheme_one_step"] = "one-step"
    values, design, info = {}, {}, {}
    for mode, label in labels.items():
        path = folder / f"{mode}_h{grid:g}" / "sweep.nc"
        if not path.exists():
            continue
        with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as result:
            result = result.load()
        result = result.where(result.status == "completed", drop=True)
        names = [n for n, v in result.data_vars.items() if v.dims == ("member",) and v.dtype.kind == "f"]
        values[label] = {name: result[name].values for name in names}
        design[label] = 56.0
        info[label] = {"t_end": float(result.time[-1]) if "time" in result.dims else math.nan,
                       "cpu_time_s": float(result.cpu_time_s.sum()), "members": int(result.sizes["member"]),
                       "fidelity": f"equivalent net, h = {grid:g} m (docs/fidelity.md)",
                       "indexes": {name: [float(np.mean(v)), float(np.std(v, ddof=1))] for name, v in values[label].items()}}
    if "N = 4" in values:
        values["two-step"], design["two-step"] = values["N = 4"], 56.0
    return Samples(values), design, info


def measured_spread(folder: Path, full_run: Path) -> dict:
    """sd of every scalar index over the 0.4 m members of the square net and its own run."""
    path = folder / "traction_4_h0.4" / "sweep.nc"
    if not path.exists():
        return {}
    with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as result:
        result = result.load()
    result = result.where(result.status == "completed", drop=True)
    spread = {}
    own = pynet.open_dataset(full_run).pynet.summary() if full_run.exists() else None
    t_end = float(result.time[-1]) if "time" in result.dims else math.nan
    for name, v in result.data_vars.items():
        if v.dims != ("member",) or v.dtype.kind != "f":
            continue
        values = list(v.values)
        # the case's own run (to 14 s) joins for the indexes its longer window does not change: those
        # set by 10 s (the opening at 5.6 s, the end of effective deployment at 8.6 s), not the
        # averages over the records, the forces' largest (a snap may come later) or t_end values
        if own is not None and name in own and name in POOLED:
            values.append(float(own[name]))
        spread[name] = float(np.std(values, ddof=1))
    spread["_members"] = int(result.sizes["member"]) + (own is not None)
    spread["_t_end"] = t_end
    return spread


def markdown_table(info: dict) -> str:
    lines = ["| run | members | " + " | ".join(title for _, title, _ in COLUMNS) + " | CPU [s] |",
             "|---|---|" + "---|" * len(COLUMNS) + "---|"]
    for label, row in info.items():
        cells = []
        for name, _, fmt in COLUMNS:
            value = row["indexes"].get(name)
            if value is None:
                cells.append("")
            elif isinstance(value, list):
                cells.append(f"{fmt.format(value[0])} ± {value[1]:.2g}")
            else:
                cells.append(fmt.format(value))
        lines.append(f"| {label} | {row['members']} | " + " | ".join(cells) + f" | {row['cpu_time_s']:.0f} |")
    return "\n".join(lines)


def findings_table(rows: list[dict]) -> str:
    lines = ["| finding | numbers | verdict | confidence | fidelity |", "|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['finding']} | {row['numbers']} | {row['verdict']} | {row['confidence']:.2f} | "
                     f"{row['fidelity']} |")
    return "\n".join(lines)


def figures(datasets: dict) -> None:
    traction = {label: ds for label, ds in datasets.items() if label.startswith("N =")}
    schemes = {label: datasets[label] for label in ("one-step", "two-step") if label in datasets}
    FIGURES.mkdir(parents=True, exist_ok=True)
    if traction:
        for path in paper_figures(traction, FIGURES / "traction"):
            print(f"wrote {path}")
    if len(schemes) == 2:
        index_curves(schemes, ("deployment_radius", "D_h", "projected_area"), path=FIGURES / "fig11_schemes.png")
    for label, ds in traction.items():
        n = label.split()[-1]
        times = ds.time.values[np.unique(np.linspace(0, ds.sizes["time"] - 1, 6).round().astype(int))]
        net_snapshots(ds, times=times, path=FIGURES / f"snapshots_traction_{n}.png",
                      title=f"two-step launch, {n} traction points, 56 m net, 0.4 m grid")


def _study_json(path: Path):
    return json.loads(path.read_text()) if path.exists() else None


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--full", required=True, help="folder of the 0.4 m runs")
    parser.add_argument("--studies", default=str(ROOT / "studies" / "results"))
    parser.add_argument("--no-figures", action="store_true")
    args = parser.parse_args(argv)
    full, studies = Path(args.full), Path(args.studies)
    equivalent = studies / "equivalent_nets"
    spread = measured_spread(equivalent, full / "traction_4.nc")
    full_samples, full_design, full_info, datasets = full_grid_samples(full, spread)
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "pynet": pynet.__version__,
              "cpu": _module(ROOT / "studies" / "equivalent_nets.py")._cpu_name(),
              "spread_at_0.4_m": spread, "run_sets": {}, "findings": []}
    for label, row in full_info.items():
        record["run_sets"][f"{label}, 0.4 m"] = row
    cpu_full = sum(row["cpu_time_s"] for row in full_info.values())
    on_full = findings(full_samples, full_design,
                       f"0.4 m, one run per mode; confidence from the square net's 0.4 m spread "
                       f"({spread.get('_members', 0)} runs)", cpu_full)
    ens_samples, ens_design, ens_info = ensemble_samples(equivalent, 1.6)
    for label, row in ens_info.items():
        record["run_sets"][f"{label}, h = 1.6 m"] = row
    on_coarse = []
    if ens_info:
        cpu_ens = sum(row["cpu_time_s"] for row in ens_info.values())
        on_coarse = findings(ens_samples, ens_design, "equivalent net h = 1.6 m, 12 members per mode, bootstrap",
                             cpu_ens)
    record["findings"] += of_record(on_full, on_coarse)
    for name, key in (("airdrop_schemes", "airdrop"), ("launch_parameters", "launch_parameters"),
                      ("entanglement_schemes", "entanglement"), ("settings_verdict", "settings")):
        study = _study_json(studies / name / f"{name}.json")
        if study is None:
            continue
        record[key] = study
        for finding, row in study.get("findings", {}).items():
            record["findings"].append({"finding": finding, **row, "paper": "holds"})
    print("## 0.4 m runs\n\n" + markdown_table(full_info))
    if ens_info:
        print("\n## Equivalent nets (h = 1.6 m), 12 members\n\n" + markdown_table(ens_info))
    print("\n## Findings\n\n" + findings_table([f for f in record["findings"] if "fidelity" in f]))
    (HERE / "paper_reproduction.json").write_text(json.dumps(record, indent=1, default=float))
    print(f"\nwrote {HERE / 'paper_reproduction.json'}")
    if not args.no_figures:
        figures(datasets)


if __name__ == "__main__":
    main()
