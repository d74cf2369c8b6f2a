"""Tables, findings, figures and docs/paper_reproduction.json of docs/paper_reproduction.md.

    python3 -P docs/make_paper_reproduction.py --full RESULTS [--studies studies/results]

RESULTS holds the 0.4 m runs of the cases to 14 s: traction_3.nc ...
traction_8.nc and scheme_one_step.nc (traction_4.nc is the two-step scheme
run, the same case), made by `pynet-run cases/NAME.nml -o RESULTS/NAME.nc`
after `python3 -P cases/make_cases.py`. The studies folder holds what
studies/equivalent_nets.py, airdrop_schemes.py, launch_parameters.py and
entanglement_schemes.py wrote (each reads its own ensembles; see their
docstrings for the commands). Every part that is missing is left out.
The equivalent-net ensembles are read by studies/equivalent_nets.py's own
functions (``_ensembles``: forces per unit width, on the net's actual grid).

Forces are compared per unit width of net (tension / grid, N/m; the
variance in N²/m²), so that grids compare (docs/fidelity.md); x 0.4 m gives
the force of one 0.4 m element.

Each finding of SPEC §5 is a conjunction of conditions on (mode, index)
values: an order (the values strictly increase or decrease along the modes;
two-step > one-step is an order of two) or a threshold (a diameter over its
design value >= 0.95). It is judged on two sets of samples:
- the 0.4 m runs (one per mode): each mode's value is drawn from a normal of
  the run's value and a measured sd. For the extents and times (POOLED) it
  is the square net's 0.4 m spread (its 2 perturbed members, run to 10 s,
  and the case's own run), taken for every mode. For the forces and the
  energy attenuation, which depend on the window and are chaotic samples,
  the 2 members alone measure it; so each mode takes the larger of that and
  its own h = 0.8 m members' sd (widen_spread; per unit width, so grids
  compare);
- the 12-member ensembles on the equivalent net of h = 0.8 m: bootstrap
  resamples of each mode's members (as docs/ensembles.md), each resample's
  mean with a grid-bias allowance (below).
Confidence: the share of 4000 draws in which the finding holds. Verdict:
"holds" at confidence >= 0.95, "does not hold" at <= 0.05, else "undecided".

Which is the record. The h = 0.8 m ensembles are the record of a finding
when h = 0.8 m serves every (mode, index) the finding involves: its
ensemble mean lies within 5 % (SERVED_GAP) of the 0.4 m run's value, and
the index is not one h = 0.8 m serves on no mode (NEVER_SERVED: the
largest force and the force's variance, whose gap to one 0.4 m run lies
inside that run's own chaotic spread, so that a small gap there proves
nothing). With that, the rule gives docs/fidelity.md's verdicts: served
are the extents, times, effective distance and energy attenuation on
every mode (gaps 0-4 %) and the mean force on the square and the hexagon
(1-2 %); not served the mean force on the triangle (-6 %) and the octagon
(-23 %), the largest force and the variance. Elsewhere the 0.4 m runs are
the record. The other set is shown as ``also``. A finding whose ensemble
is the record without a 0.4 m run to measure its gap is judged without an
allowance and says so in its fidelity.

The grid-bias allowance. The 0.8 m net's gap to the 0.4 m run (1-4 %) is
many times its members' spread, so a bootstrap alone would be
overconfident. Each (mode, index) on h = 0.8 m gets an allowance: its
measured gap |mean(0.8 m) - value(0.4 m)|, the grid error the 0.8 m value
may carry, of either sign. A draw counts 1 if the finding holds for every
offset of its values within their allowances, 0 if it fails for every
one, and 1/2 if the offsets decide it (neither verdict can claim that
draw). So a finding whose decision hinges, in most draws, on a difference
smaller than the allowances is "undecided" near 0.5, however small the
members' spread; ``confidence_bootstrap`` gives the members-only value.
``grid_bias_note`` lists, at the ensemble means, the comparisons the
allowances can flip (difference against allowance), and says whether the
verdict hinges on them (it does when the means' own outcome is decided by
the offsets). The same rule is applied to the 0.8 m ensembles shown as
``also``, where the allowances are those of indexes h = 0.8 m does not serve.

Each finding records its fidelity, the members per mode, the CPU time of
the runs it used (the modes involved; for the 0.4 m record with the 2
members of the spread), and the 0.8 m net's relative gap per mode and index.
The h = 1.6 m ensembles stay run sets (the launch-parameter and
entanglement studies run on that net; docs/fidelity.md judges it) and are
not judged here.

Prints the Markdown tables; writes docs/paper_reproduction.json and the
figures into docs/figures/paper/ (the 0.4 m runs' curves with the 0.8 m
ensembles' mean ± sd as bands behind them).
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
#: the equivalent net whose ensembles can be the record, and the largest gap to the 0.4 m runs that serves
RECORD_GRID, SERVED_GAP = 0.8, 0.05
#: indexes h = 0.8 m serves on no mode, whatever one run's gap (docs/fidelity.md): the largest force and
#: the force's variance are chaotic extremes whose gap to a single 0.4 m run lies within that run's own
#: spread (the square net's largest force: 0.4 m members 113.8 +- 15.2 N/m), so a small gap proves nothing
NEVER_SERVED = {"force_overall_max", "force_overall_variance"}
#: the study's modes (studies/equivalent_nets.py's names) by label; the two-step run is traction_4
MODE_OF = {**{f"N = {n}": f"traction_{n}" for n in MODES}, "one-step": "scheme_one_step", "two-step": "traction_4"}
#: the trends of SPEC §5: index, more traction points make it larger (+1) or smaller (-1), text, format
TRENDS = (("opening_time", +1, "longer time to the maximum area", "{:.2f} s"),
          ("effective_time", +1, "longer effective time", "{:.2f} s"),
          ("effective_distance", +1, "longer effective distance", "{:.1f} m"),
          ("force_overall_max", -1, "lower maximum internal force", "{:.1f} N/m"),
          ("force_overall_mean", -1, "lower mean internal force", "{:.4f} N/m"),
          ("force_overall_variance", -1, "lower variance of internal force", "{:.3f} N²/m²"),
          ("final_energy_attenuation", +1, "more energy attenuation", "{:.4f}"))
#: indexes the square net's 0.4 m members (to 10 s) and its 14 s run share (measured_spread)
POOLED = {"opening_time", "max_projected_area", "effective_time", "effective_distance", "max_D_h",
          "max_internal_diameter", "max_external_diameter", "max_deployment_radius", "design_area"}
COLUMNS = [("max_projected_area", "max area [m²]", "{:.0f}"), ("design_area", "design area [m²]", "{:.0f}"),
           ("opening_time", "opening time [s]", "{:.2f}"), ("effective_time", "effective time [s]", "{:.2f}"),
           ("effective_distance", "effective distance [m]", "{:.1f}"),
           ("max_internal_diameter", "max internal diameter [m]", "{:.1f}"),
           ("max_external_diameter", "max external diameter [m]", "{:.1f}"),
           ("max_deployment_radius", "max deployment radius [m]", "{:.2f}"),
           ("force_overall_max", "max force [N/m]", "{:.1f}"), ("force_overall_mean", "mean force [N/m]", "{:.4f}"),
           ("force_overall_variance", "force variance [N²/m²]", "{:.3f}"),
           ("final_energy_attenuation", "energy attenuation at t_end", "{:.4f}")]
#: the scalar indexes a run set records
INDEXES = [name for name, _, _ in COLUMNS]
FULL_FIDELITY = "0.4 m, one run per mode; confidence from the square net's 0.4 m spread ({} runs)"
FULL_FIDELITY_UNPOOLED = ("0.4 m, one run per mode; confidence from each mode's sd: the larger of the square "
                          "net's 0.4 m spread ({} perturbed members, to 10 s) and the mode's h = 0.8 m members' sd "
                          "(the force and attenuation indexes depend on the window and on the chaotic sample)")
ENSEMBLE_FIDELITY = (f"equivalent net h = {RECORD_GRID:g} m, {{}} members per mode, bootstrap with the grid-bias "
                     f"allowance; {{}}")
SERVED = (f"h = {RECORD_GRID:g} m serves every mode and index involved (gap to the 0.4 m runs "
          f"<= {100 * SERVED_GAP:.0f} %)")
NOT_SERVED = f"h = {RECORD_GRID:g} m does not serve every mode and index involved (record_because)"


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


EQUIVALENT = _module(ROOT / "studies" / "equivalent_nets.py")


def verdict_of(confidence: float) -> str:
    return "holds" if confidence >= 0.95 else "does not hold" if confidence <= 0.05 else "undecided"


# --------------------------------------------------------------- conditions
class Order:
    """The values of ``index`` strictly increase (``sign`` +1) or decrease (-1) along ``labels``."""

    def __init__(self, labels, index, sign):
        self.labels, self.index, self.sign = list(labels), index, sign

    def keys(self):
        return [(label, self.index) for label in self.labels]

    def outcome(self, values, allowance):
        """(holds for every offset within the allowances, holds for some offset)."""
        x = [self.sign * values[key] for key in self.keys()]
        g = [allowance.get(key, 0.0) for key in self.keys()]
        every = all(x[k + 1] - g[k + 1] > x[k] + g[k] for k in range(len(x) - 1))
        some, y = True, -math.inf  # the lowest strictly increasing choice inside the intervals
        for xk, gk in zip(x, g):
            y = xk - gk if xk - gk > y else float(np.nextafter(y, math.inf))
            if y > xk + gk:
                some = False
                break
        return every, some

    def within(self, values, allowance, fmt):
        """The consecutive comparisons the allowances can flip: text per pair."""
        out = []
        for a, b in zip(self.labels, self.labels[1:]):
            diff = values[(b, self.index)] - values[(a, self.index)]
            allow = allowance.get((a, self.index), 0.0) + allowance.get((b, self.index), 0.0)
            if abs(diff) <= allow:
                out.append(f"{a} -> {b}: {fmt.format(values[(a, self.index)])} -> "
                           f"{fmt.format(values[(b, self.index)])} (difference {fmt.format(diff)} against an "
                           f"allowance of {fmt.format(allow)})")
        return out


class AtLeast:
    """``value(label, index) / scale >= threshold``."""

    def __init__(self, label, index, scale, threshold):
        self.label, self.index, self.scale, self.threshold = label, index, scale, threshold

    def keys(self):
        return [(self.label, self.index)]

    def outcome(self, values, allowance):
        v, g = values[(self.label, self.index)], allowance.get((self.label, self.index), 0.0)
        return (v - g) / self.scale >= self.threshold, (v + g) / self.scale >= self.threshold

    def within(self, values, allowance, fmt):
        v, g = values[(self.label, self.index)], allowance.get((self.label, self.index), 0.0)
        if abs(v / self.scale - self.threshold) <= g / self.scale:
            return [f"{self.label} {self.index}: {v / self.scale:.3f} of the design against "
                    f"{self.threshold:g} (allowance {g / self.scale:.3f})"]
        return []


def score(conditions, values, allowance) -> float:
    """1 if the conjunction holds for every offset within the allowances, 0 if for none, 1/2 otherwise.
    The conditions of one finding bear on disjoint (mode, index) values, so each is checked alone."""
    outcomes = [c.outcome(values, allowance) for c in conditions]
    if all(every for every, _ in outcomes):
        return 1.0
    if not all(some for _, some in outcomes):
        return 0.0
    return 0.5


# ------------------------------------------------------------------ samples
class Samples:
    """Per mode label, per index: member values (ensembles) or one value with an assumed sd (0.4 m runs)."""

    def __init__(self, values: dict, sd: dict | None = None):
        self.values, self.sd = values, sd

    def has(self, keys) -> bool:
        return all(label in self.values and index in self.values[label] for label, index in keys)

    def mean(self, label, name) -> float:
        return float(np.mean(self.values[label][name]))

    def assumed_sd(self, label, name, default=0.0) -> float:
        """The sd assumed for a one-run value: the mode's own where given ((label, name) keys), else
        the index's."""
        if not self.sd:
            return default
        return float(self.sd.get((label, name), self.sd.get(name, default)))

    def spread(self, label, name) -> float:
        v = self.values[label][name]
        return float(np.std(v, ddof=1)) if len(v) > 1 else self.assumed_sd(label, name, math.nan)

    def means(self, keys) -> dict:
        return {(label, index): self.mean(label, index) for label, index in keys}

    def confidence(self, conditions, allowance=None) -> dict:
        """Share of draws of the modes' means in which the conditions hold: bootstrap resamples of the
        members (ensembles) or normal draws of the measured spread (one run); with ``allowance``
        ((label, index) -> half-width) a draw the offsets decide counts 1/2 (see the docstring).
        Returns the confidence, the members-only one (``bootstrap``) and the share of draws the
        offsets decide (``open``)."""
        rng = np.random.default_rng(0)
        keys = sorted({key for c in conditions for key in c.keys()})
        draws = {}
        for label, name in keys:
            v = np.asarray(self.values[label][name], float)
            if len(v) > 1:
                draws[(label, name)] = rng.choice(v, size=(DRAWS, len(v)), replace=True).mean(axis=1)
            else:
                sd = self.assumed_sd(label, name)
                draws[(label, name)] = v[0] + (rng.normal(0.0, sd, DRAWS) if sd > 0 else np.zeros(DRAWS))
        scores, plain = np.empty(DRAWS), np.empty(DRAWS)
        for d in range(DRAWS):
            values = {key: draws[key][d] for key in keys}
            scores[d] = score(conditions, values, allowance or {})
            plain[d] = score(conditions, values, {})
        return {"confidence": float(scores.mean()), "bootstrap": float(plain.mean()),
                "open": float(np.mean(scores == 0.5))}


def specs(design: dict) -> list[dict]:
    """Every finding of SPEC §5: its text, conditions, number formats and a function of the samples
    that writes its numbers (labels 'N = n', 'one-step', 'two-step')."""
    out = []
    for name, text in (("max_deployment_radius", "deployment radius"), ("max_projected_area", "projected area")):
        def numbers(s, name=name):
            return (f"one-step {s.mean('one-step', name):.4g} ± {s.spread('one-step', name):.2g}, "
                    f"two-step {s.mean('two-step', name):.4g} ± {s.spread('two-step', name):.2g}")
        out.append({"finding": f"two-step beats one-step on {text} (in orbit, 56 m square net)",
                    "conditions": [Order(["one-step", "two-step"], name, +1)], "numbers": numbers,
                    "format": "{:.4g}", "indexes": [name]})
    modes = [f"N = {n}" for n in MODES]
    if all(label in design for label in modes):
        cos = {label: math.cos(math.pi / int(label[4:])) for label in modes}
        conditions = [c for label in modes for c in
                      (AtLeast(label, "max_internal_diameter", design[label] * cos[label], 0.95),
                       AtLeast(label, "max_external_diameter", design[label], 0.95))]

        def numbers(s):
            return "; ".join(f"{label}: {s.mean(label, 'max_internal_diameter') / (design[label] * cos[label]):.3f}"
                             f" / {s.mean(label, 'max_external_diameter') / design[label]:.3f}" for label in modes)
        out.append({"finding": "all modes reach the design diameters (max internal / D_d cos(π/N) and max external "
                               "/ D_d ≥ 0.95)", "conditions": conditions, "numbers": numbers, "format": "{:.3g}",
                    "indexes": ["max_internal_diameter", "max_external_diameter"]})
    for name, sign, text, fmt in TRENDS:
        def numbers(s, name=name, fmt=fmt):
            return ", ".join(f"{label}: {fmt.format(s.mean(label, name))}" for label in modes)
        out.append({"finding": f"more traction points: {text}", "conditions": [Order(modes, name, sign)],
                    "numbers": numbers, "format": fmt, "indexes": [name]})
    return out


def judge(spec: dict, samples: Samples, allowance: dict | None, fidelity: str, members: dict, cpu: float) -> dict:
    """The verdict of one finding on one set of samples."""
    result = samples.confidence(spec["conditions"], allowance)
    row = {"numbers": spec["numbers"](samples), "verdict": verdict_of(result["confidence"]),
           "confidence": round(result["confidence"], 4), "fidelity": fidelity, "members": members,
           "cpu_time_s": round(cpu, 1)}
    if allowance is not None:
        row["confidence_bootstrap"] = round(result["bootstrap"], 4)
        row["grid_bias_open_share"] = round(result["open"], 4)
        keys = [key for c in spec["conditions"] for key in c.keys()]
        means = samples.means(keys)
        within = [text for c in spec["conditions"] for text in c.within(means, allowance, spec["format"])]
        if within:
            hinges = score(spec["conditions"], means, allowance) == 0.5
            row["grid_bias_note"] = (("the verdict hinges on" if hinges else "within the grid bias, but the verdict "
                                      "does not hinge on it:") + " " + "; ".join(within))
    return row


def findings(full: Samples, full_runs: dict, spread: dict, ensemble: Samples | None, ensemble_runs: dict,
             design: dict) -> list[dict]:
    """One entry per finding: the record (h = 0.8 m where it serves every mode and index involved, else the
    0.4 m runs), the other as ``also``."""
    gap = {}  # (label, index) -> mean(0.8 m) - value(0.4 m)
    if ensemble is not None:
        for label in full.values:
            for name in INDEXES:
                if ensemble.has([(label, name)]) and full.has([(label, name)]):
                    gap[(label, name)] = ensemble.mean(label, name) - full.mean(label, name)
    allowance = {key: abs(g) for key, g in gap.items()}

    def served(key):
        value = abs(full.mean(*key)) if full.has([key]) else 0.0
        return key[1] not in NEVER_SERVED and key in gap and value > 0 and abs(gap[key]) <= SERVED_GAP * value

    def cpu_of(runs, labels):
        files = {runs[label]["source"]: runs[label]["cpu_time_s"] for label in labels}
        return sum(files.values())

    out = []
    for spec in specs(design):
        keys = [key for c in spec["conditions"] for key in c.keys()]
        labels = list(dict.fromkeys(label for label, _ in keys))
        entry = {"finding": spec["finding"], "paper": "holds", "indexes": spec["indexes"]}
        judged = {}
        if full.has(keys):
            pooled = all(name in POOLED for _, name in keys)
            fidelity = (FULL_FIDELITY.format(spread.get("_members", 0)) if pooled
                        else FULL_FIDELITY_UNPOOLED.format(spread.get("_members_unpooled", 0)))
            judged["full"] = judge(spec, full, None, fidelity,
                                   {label: 1 for label in labels},
                                   cpu_of(full_runs, labels) + spread.get("_cpu_time_s", 0.0))
        unserved = [key for key in keys if not served(key)]
        if ensemble is not None and ensemble.has(keys):
            members = {label: len(ensemble.values[label][spec["indexes"][0]]) for label in labels}
            judged["ensemble"] = judge(spec, ensemble, allowance, ENSEMBLE_FIDELITY.format(
                "/".join(str(n) for n in sorted(set(members.values()))), NOT_SERVED if unserved else SERVED),
                members, cpu_of(ensemble_runs, labels))
            entry["gap_0.8_to_0.4"] = {label: {name: round(gap[(label, name)] / full.mean(label, name), 4)
                                               for l, name in keys if l == label and (label, name) in gap}
                                       for label in labels}
        if not judged:
            continue
        record = "ensemble" if "ensemble" in judged and (not unserved or "full" not in judged) else "full"
        entry.update(judged[record])
        if record == "full" and "ensemble" in judged:
            def gap_of(label, name):
                return f" ({100 * gap[(label, name)] / full.mean(label, name):+.0f} %)" if (label, name) in gap else ""
            entry["record_because"] = f"h = {RECORD_GRID:g} m does not serve " + "; ".join(
                f"{name} on " + ", ".join(f"{label}{gap_of(label, n)}" for label, n in unserved if n == name)
                for name in dict.fromkeys(n for _, n in unserved))
        elif record == "ensemble" and unserved:
            entry["record_because"] = "no 0.4 m run measures the 0.8 m net's gap"
            entry["fidelity"] = entry["fidelity"].replace("bootstrap with the grid-bias allowance",
                                                          "bootstrap without a grid-bias allowance (none measured)")
        other = "full" if record == "ensemble" else "ensemble"
        if other in judged:
            entry["also"] = judged[other]
        out.append(entry)
    return out


def _effective_end(times, area, threshold: float) -> float:
    """The last time at which ``area`` is at least ``threshold``, if a later record is below it:
    when effective deployment ended (NaN: not by the last record)."""
    above = np.flatnonzero(np.asarray(area) >= threshold)
    if len(above) == 0 or above[-1] == len(area) - 1:
        return math.nan
    return float(times[above[-1]])


def effective_end(ds) -> float:
    """When a run's effective deployment ended: its projected area against half the design area."""
    threshold = pynet.indexes.DEFAULT_EFFECTIVE_FRACTION * float(ds.pynet.summary().design_area)
    return _effective_end(ds.time.values, pynet.indexes.projected_area(ds).values, threshold)


def full_grid_samples(folder: Path, spread: dict) -> tuple[Samples, dict, dict, dict]:
    """The 0.4 m runs as samples of one value each (forces per unit width), with the square net's
    measured 0.4 m spread."""
    runs, values, design, info = {}, {}, {}, {}
    for label, mode in MODE_OF.items():
        runs[label] = folder / f"{mode}.nc"
    datasets = {}
    for label, path in runs.items():
        if not path.exists():
            continue
        ds = pynet.open_dataset(path)
        if ds.attrs.get("status") != "completed":
            continue
        datasets[label] = ds
        grid = float(ds.attrs["grid"])
        summary = EQUIVALENT._per_width(ds.pynet.summary(), grid)
        values[label] = {name: [float(summary[name])] for name in INDEXES if name in summary}
        design[label] = float(ds.attrs["design_diameter"])
        info[label] = {"source": path.name, "t_end": float(ds.time[-1]),
                       "cpu_time_s": float(ds.attrs.get("cpu_time_s", math.nan)), "nodes": int(ds.sizes["node"]),
                       "grid": grid, "members": 1, "fidelity": "0.4 m (the paper's grid)",
                       "energy_closure": float(ds.attrs.get("energy_closure", math.nan)),
                       "effective_deployment_ended_s": effective_end(ds),
                       "indexes": {name: v[0] for name, v in values[label].items()}}
    return Samples(values, spread), design, info, datasets


def _ended(result: xr.Dataset) -> np.ndarray:
    """Per member, when its effective deployment ended (NaN: not by t_end)."""
    times = EQUIVALENT._seconds(result.time.values)
    return np.array([_effective_end(times, result.projected_area.isel(member=member).values,
                                    pynet.indexes.DEFAULT_EFFECTIVE_FRACTION
                                    * float(result.design_area.isel(member=member)))
                     for member in range(result.sizes["member"])])


def ensemble_samples(ensembles: dict, grid: float) -> tuple[Samples | None, dict, dict]:
    """The equivalent-net ensembles at ``grid`` (EQUIVALENT._ensembles: forces per unit width)."""
    values, design, info = {}, {}, {}
    for label, mode in MODE_OF.items():
        if label == "two-step" or (mode, grid) not in ensembles:
            continue
        result = ensembles[(mode, grid)]
        values[label] = {name: result[name].values for name in INDEXES if name in result}
        design[label] = 56.0
        cpu, ended = result.cpu_time_s.values, _ended(result)
        case = EQUIVALENT.mode_case(mode, grid)
        info[label] = {"source": EQUIVALENT.folder_of(Path(), mode, grid).name,
                       "t_end": float(EQUIVALENT._seconds(result.time.values)[-1]),
                       "opening_time": [float(np.mean(values[label]["opening_time"])),
                                        float(np.std(values[label]["opening_time"], ddof=1))],
                       "members": int(result.sizes["member"]),
                       "fidelity": f"equivalent net, h = {grid:g} m (docs/fidelity.md)",
                       "grid": float(case.mesh.attributes["grid"]), "nodes": int(case.mesh.n_node),
                       "cpu_time_s": float(cpu.sum()),
                       "cpu_time_s_per_member": [float(cpu.mean()), float(cpu.std(ddof=1))],
                       "effective_deployment_ended_s": [float(np.mean(ended)), float(np.std(ended, ddof=1))],
                       "indexes": {name: [float(np.mean(v)), float(np.std(v, ddof=1))]
                                   for name, v in values[label].items()}}
    if "N = 4" in values:
        values["two-step"], design["two-step"], info["two-step"] = values["N = 4"], 56.0, dict(info["N = 4"])
    return (Samples(values) if values else None), design, info


def widen_spread(spread: dict, ensemble: Samples | None) -> dict:
    """The spread with, for each index outside POOLED (measured on 2 members to 10 s only), each
    mode's sd raised to its h = 0.8 m members' sd where that is larger: the forces' largest values
    and variance are chaotic samples whose 0.8 m spread is up to 80x the 2 members' ((label, name) keys)."""
    out = dict(spread)
    if ensemble is None:
        return out
    for label, indexes in ensemble.values.items():
        for name, v in indexes.items():
            if name in POOLED or name.startswith("_") or name not in spread or len(v) < 2:
                continue
            out[(label, name)] = max(spread[name], float(np.std(v, ddof=1)))
    return out


def measured_spread(ensembles: dict, full_run: Path) -> dict:
    """sd of every scalar index (forces per unit width) over the 0.4 m members of the square net and
    its own run."""
    result = ensembles.get(("traction_4", 0.4))
    if result is None:
        return {}
    spread = {}
    own = None
    if full_run.exists():
        with pynet.open_dataset(full_run) as ds:
            own = EQUIVALENT._per_width(ds.pynet.summary(), float(ds.attrs["grid"]))
    for name in INDEXES:
        if name not in result:
            continue
        values = list(result[name].values)
        # the case's own run (to 14 s) joins for the indexes its longer window does not change: those
        # set by 10 s (the opening at 5.6 s, the end of effective deployment at 8.6 s), not the
        # averages over the records, the forces' largest (a snap may come later) or t_end values
        if own is not None and name in own and name in POOLED:
            values.append(float(own[name]))
        spread[name] = float(np.std(values, ddof=1))
    spread["_members"] = int(result.sizes["member"]) + (own is not None)
    spread["_members_unpooled"] = int(result.sizes["member"])
    spread["_t_end"] = float(EQUIVALENT._seconds(result.time.values)[-1])
    spread["_cpu_time_s"] = float(result.cpu_time_s.sum())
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
            elif isinstance(value, list):  # mean, sd; an sd at rounding level (a quantised index) is 0
                sd = value[1] if value[1] > 1e-9 * abs(value[0]) else 0.0
                cells.append(f"{fmt.format(value[0])} ± {sd:.2g}")
            else:
                cells.append(fmt.format(value))
        lines.append(f"| {label} | {row['members']} | " + " | ".join(cells) + f" | {row['cpu_time_s']:.0f} |")
    return "\n".join(lines)


def _short(fidelity: str) -> str:
    return fidelity.split(";")[0].replace("equivalent net ", "").replace(", bootstrap with the grid-bias allowance", "")


def findings_table(rows: list[dict]) -> str:
    lines = ["| finding | numbers | verdict | confidence | record | also |", "|---|---|---|---|---|---|"]
    notes = []
    for row in rows:
        also = row.get("also")
        other = (f"{_short(also['fidelity'])}: {also['numbers']}; {also['verdict']} ({also['confidence']:.2f})"
                 if also else "")
        lines.append(f"| {row['finding']} | {row['numbers']} | {row['verdict']} | {row['confidence']:.2f} | "
                     f"{_short(row['fidelity'])} | {other} |")
        for where, entry in (("record", row), ("also", also or {})):
            if "grid_bias_note" in entry:
                notes.append(f"- {row['finding']} ({where}, h = {RECORD_GRID:g} m): {entry['grid_bias_note']}")
    return "\n".join(lines) + ("\n\nGrid bias:\n" + "\n".join(notes) if notes else "")


def _bands(ensembles: dict, datasets: dict) -> dict:
    """Per 0.4 m run, its mode's 0.8 m ensemble with the forces per 0.4 m element (per width x the run's
    grid), the unit of the run's own curves."""
    bands = {}
    for label, ds in datasets.items():
        result = ensembles.get((MODE_OF[label], RECORD_GRID))
        if result is None:
            continue
        grid = float(ds.attrs["grid"])
        result = result.copy()
        for names, power in ((EQUIVALENT.PER_WIDTH, 1), (EQUIVALENT.PER_WIDTH_SQUARED, 2)):
            for name in names:
                if name in result:
                    result[name] = result[name] * grid**power
        bands[label] = result
    return bands


def figures(datasets: dict, ensembles: dict) -> None:
    bands = _bands(ensembles, datasets)
    members = sorted({int(b.sizes["member"]) for b in bands.values()})
    band_label = (f"h = {RECORD_GRID:g} m, mean ± sd of {'/'.join(map(str, members))} members" if bands else "")
    traction = {label: ds for label, ds in datasets.items() if label.startswith("N =")}
    schemes = {label: datasets[label] for label in ("one-step", "two-step") if label in datasets}
    FIGURES.mkdir(parents=True, exist_ok=True)
    if traction:
        for path in paper_figures(traction, FIGURES / "traction", bands=bands, band_label=band_label):
            print(f"wrote {path}")
    if len(schemes) == 2:
        index_curves(schemes, ("deployment_radius", "D_h", "projected_area"), path=FIGURES / "fig11_schemes.png",
                     bands=bands, band_label=band_label)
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
    ensembles = EQUIVALENT._ensembles(equivalent) if equivalent.is_dir() else {}
    spread = measured_spread(ensembles, full / "traction_4.nc")
    full_samples, full_design, full_info, datasets = full_grid_samples(full, spread)
    record = {"date": time.strftime("%Y-%m-%d %H:%M"), "pynet": pynet.__version__, "cpu": EQUIVALENT._cpu_name(),
              "forces": "per unit width of net: tension / grid [N/m], variance [N²/m²]",
              "record_rule": {"record_grid": RECORD_GRID, "served_gap": SERVED_GAP,
                              "rule": "the h = 0.8 m ensembles are a finding's record where their mean is within "
                                      "served_gap of the 0.4 m run on every mode and index involved, else the "
                                      "0.4 m runs; on h = 0.8 m each value carries its measured gap as a "
                                      "grid-bias allowance (docs/make_paper_reproduction.py)"},
              "spread_at_0.4_m": spread, "run_sets": {}, "findings": []}
    for label, row in full_info.items():
        record["run_sets"][f"{label}, 0.4 m"] = row
    sets = {}
    for grid in (RECORD_GRID, 1.6):
        sets[grid] = ensemble_samples(ensembles, grid)
        for label, row in sets[grid][2].items():
            record["run_sets"][f"{label}, h = {grid:g} m"] = row
    ens_samples, _, ens_info = sets[RECORD_GRID]
    full_samples.sd = widen_spread(spread, ens_samples)
    record["assumed_sd_of_0.4_m_runs"] = {f"{label}: {name}": value for key, value in full_samples.sd.items()
                                          if isinstance(key, tuple) for label, name in [key]}
    record["findings"] += findings(full_samples, full_info, spread, ens_samples, ens_info, full_design)
    for name, key in (("airdrop_schemes", "airdrop"), ("launch_parameters", "launch_parameters"),
                      ("entanglement_schemes", "entanglement"), ("settings_verdict", "settings")):
        study = _study_json(studies / name / f"{name}.json")
        if study is None:
            continue
        record[key] = study
        for finding, row in study.get("findings", {}).items():
            record["findings"].append({"finding": finding, **row, "paper": "holds"})
    print("## 0.4 m runs\n\n" + markdown_table(full_info))
    for grid, (_, _, info) in sets.items():
        if info:
            print(f"\n## Equivalent nets (h = {grid:g} m)\n\n" + markdown_table(info))
    print("\n## Findings\n\n" + findings_table([f for f in record["findings"] if "fidelity" in f]))
    (HERE / "paper_reproduction.json").write_text(json.dumps(record, indent=1, default=float))
    print(f"\nwrote {HERE / 'paper_reproduction.json'}")
    if not args.no_figures:
        figures(datasets, ensembles)


if __name__ == "__main__":
    main()
