"""Tables, findings and figures of docs/paper_reproduction.md from the study's runs.

    python3 -P docs/make_paper_reproduction.py RESULTS_FOLDER

RESULTS_FOLDER holds traction_3.nc ... traction_8.nc and scheme_one_step.nc,
scheme_two_step.nc (or traction_4.nc stands in for the two-step scheme run,
the same case), made by `pynet-run cases/NAME.nml` (after
`python3 -P cases/make_cases.py`). Prints the Markdown tables and the
findings; writes the figures into docs/figures/paper/.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib
import numpy as np
import xarray as xr

matplotlib.use("Agg")  # figures go to files

import pynet
from pynet.plot import index_curves, net_snapshots, paper_figures

FIGURES = Path(__file__).resolve().parent / "figures" / "paper"
MODES = (3, 4, 6, 8)


def load(folder: Path):
    traction = {f"N = {n}": pynet.open_dataset(folder / f"traction_{n}.nc") for n in MODES}
    two_step = folder / "scheme_two_step.nc"
    if not two_step.exists():
        two_step = folder / "traction_4.nc"
    schemes = {"one-step": pynet.open_dataset(folder / "scheme_one_step.nc"),
               "two-step": pynet.open_dataset(two_step)}
    return traction, schemes


def table(runs) -> tuple[str, dict]:
    rows = {label: ds.pynet.summary() for label, ds in runs.items()}
    columns = [("max_projected_area", "max area [m²]", "{:.0f}"), ("design_area", "design area [m²]", "{:.0f}"),
               ("opening_time", "opening time [s]", "{:.2f}"), ("effective_time", "effective time [s]", "{:.2f}"),
               ("effective_distance", "effective distance [m]", "{:.1f}"),
               ("max_internal_diameter", "max internal diameter [m]", "{:.1f}"),
               ("max_external_diameter", "max external diameter [m]", "{:.1f}"),
               ("max_deployment_radius", "max deployment radius [m]", "{:.1f}"),
               ("force_overall_max", "max force [N]", "{:.1f}"), ("force_overall_mean", "mean force [N]", "{:.3f}"),
               ("force_overall_variance", "force variance [N²]", "{:.2f}"),
               ("final_energy_attenuation", "energy attenuation at t_end", "{:.3f}")]
    lines = ["| run | " + " | ".join(title for _, title, _ in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for label, row in rows.items():
        lines.append(f"| {label} | " + " | ".join(fmt.format(float(row[name])) for name, _, fmt in columns) + " |")
    return "\n".join(lines), rows


def trend(values, increasing=True) -> bool:
    steps = np.diff(values)
    return bool(np.all(steps > 0) if increasing else np.all(steps < 0))


def findings(traction_rows, scheme_rows, traction) -> str:
    lines = ["| finding (paper) | numbers | verdict |", "|---|---|---|"]

    def add(text, numbers, ok):
        lines.append(f"| {text} | {numbers} | {'holds' if ok else 'does not hold'} |")

    one, two = (float(scheme_rows[k]["max_deployment_radius"]) for k in ("one-step", "two-step"))
    add("two-step beats one-step on deployment radius", f"max radius one-step {one:.1f} m, two-step {two:.1f} m",
        two > one)
    reached = []
    ok = True
    for (label, row), n in zip(traction_rows.items(), MODES):
        design = float(traction[label].attrs["design_diameter"])
        inner, outer = float(row["max_internal_diameter"]), float(row["max_external_diameter"])
        reached.append(f"N={n}: {inner / (design * np.cos(np.pi / n)):.2f} / {outer / design:.2f}")
        ok &= inner >= 0.95 * design * np.cos(np.pi / n) and outer >= 0.95 * design
    add("all modes reach the design diameters (max internal / D_d cos(pi/N), max external / D_d; >= 0.95)",
        "; ".join(reached), ok)
    for name, text, increasing, fmt in (
            ("opening_time", "more traction points: longer time to the maximum area", True, "{:.2f} s"),
            ("effective_time", "more traction points: longer effective time", True, "{:.2f} s"),
            ("effective_distance", "more traction points: longer effective distance", True, "{:.1f} m"),
            ("force_overall_max", "more traction points: lower maximum internal force", False, "{:.1f} N"),
            ("force_overall_mean", "more traction points: lower mean internal force", False, "{:.3f} N"),
            ("force_overall_variance", "more traction points: lower variance of internal force", False,
             "{:.2f} N²"),
            ("final_energy_attenuation", "more traction points: more energy attenuation", True, "{:.3f}")):
        values = [float(row[name]) for row in traction_rows.values()]
        add(text, ", ".join(f"N={n}: " + fmt.format(v) for n, v in zip(MODES, values)), trend(values, increasing))
    return "\n".join(lines)


def main(folder: str) -> None:
    folder = Path(folder)
    traction, schemes = load(folder)
    traction_table, traction_rows = table(traction)
    scheme_table, scheme_rows = table(schemes)
    print("## Traction modes\n\n" + traction_table + "\n\n## One-step against two-step\n\n" + scheme_table)
    print("\n## Findings\n\n" + findings(traction_rows, scheme_rows, traction))
    FIGURES.mkdir(parents=True, exist_ok=True)
    for path in paper_figures(traction, FIGURES / "traction"):
        print(f"wrote {path}")
    index_curves(schemes, ("deployment_radius", "D_h", "projected_area"), path=FIGURES / "fig11_schemes.png")
    for label, ds in traction.items():
        n = label.split()[-1]
        times = ds.time.values[np.unique(np.linspace(0, ds.sizes["time"] - 1, 5).round().astype(int))]
        net_snapshots(ds, times=times, path=FIGURES / f"snapshots_traction_{n}.png",
                      title=f"two-step launch, {n} traction points, 56 m net")
    print(f"wrote figures into {FIGURES}")
    xr.concat([row.expand_dims(run=[label]) for label, row in {**traction_rows, **scheme_rows}.items()],
              dim="run").to_netcdf(folder / "paper_indexes.nc")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results")
