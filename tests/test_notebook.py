"""cases/analysis.ipynb runs top to bottom on a small study made here.

Six small runs (4 m nets, 0.4 s, ground scene): two-step launches with 3, 4,
6 and 8 traction points and the 4-point net launched in one step and in two,
written under the file names of the paper's studies. The notebook's
parameter cell is rebased on that folder, the kernel starts there (so it
imports the installed pynet, not the source tree), and nbclient executes it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import pynet

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

REPO = Path(__file__).resolve().parent.parent
NOTEBOOK = REPO / "cases" / "analysis.ipynb"
TRACTION = (3, 4, 6, 8)
LABELS = {**{f"{n}-point": f"traction_{n}.nc" for n in TRACTION},
          "one-step": "scheme_one_step.nc", "two-step": "scheme_two_step.nc"}
#: SPEC §5, in the notebook's words: finding -> (summary variable, +1 more / -1 less with more traction points)
TRENDS = {
    "more traction points -> longer time to maximum area": ("opening_time", +1),
    "more traction points -> longer effective time": ("effective_time", +1),
    "more traction points -> longer effective distance": ("effective_distance", +1),
    "more traction points -> lower maximum internal force": ("force_overall_max", -1),
    "more traction points -> lower mean internal force": ("force_overall_mean", -1),
    "more traction points -> lower variance of internal force": ("force_overall_variance", -1),
    "more traction points -> more energy attenuation": ("final_energy_attenuation", +1),
}
FINDINGS = ["two-step beats one-step on deployment radius", "all traction modes reach the design diameters",
            *TRENDS]


def _small_case(corners, launch):
    net = pynet.rhombic_net(corners, diameter=4.0, grid=0.5, mass=0.02)
    return pynet.Case(net, launch, scene="ground", solver=pynet.Solver(rtol=1e-5, atol=1e-5),
                      output=pynet.Output(t_end=0.4, interval=0.01))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    cases = {f"traction_{n}.nc": _small_case(n, pynet.two_step(10, 15, 25, 1.0,
                                                                bullet_mass=pynet.equal_energy_bullet_mass(n)))
             for n in TRACTION}
    cases["scheme_one_step.nc"] = _small_case(4, pynet.one_step(15, 25, bullet_mass=1.5))
    cases["scheme_two_step.nc"] = _small_case(4, pynet.two_step(10, 15, 25, 1.0, bullet_mass=1.5))
    for name, case in cases.items():
        case.run(folder / name).close()
    return folder


@pytest.fixture(scope="module")
def executed(study):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    parameters = [cell for cell in nb.cells if "parameters" in cell.metadata.get("tags", [])]
    assert len(parameters) == 1, "the notebook has one cell tagged 'parameters'"
    # keep the notebook's defaults (labels, file names), rebased on the study folder
    parameters[0].source += (f"\nRESULTS = Path({str(study)!r})\n"
                             "RUNS = {label: RESULTS / Path(path).name for label, path in RUNS.items()}\n")
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(study)}})
    client.execute()
    return nb


def _text(cell):
    return "".join(output.get("text", "") for output in cell.outputs if output.output_type == "stream")


def _outputs(nb, kind):
    return [output for cell in nb.cells if cell.cell_type == "code" for output in cell.outputs
            if kind in output.get("data", {})]


def test_notebook_defaults_are_the_studies_files():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    source = next(cell.source for cell in nb.cells if "parameters" in cell.metadata.get("tags", []))
    namespace = {}
    exec(source, namespace)  # the parameter cell alone: plain assignments
    assert namespace["RESULTS"] == Path("results")
    assert {label: Path(path).name for label, path in namespace["RUNS"].items()} == LABELS
    assert all(Path(path).parent == Path("results") for path in namespace["RUNS"].values())
    # nothing ran: no outputs kept in the committed notebook
    assert all(not cell.get("outputs") for cell in nb.cells if cell.cell_type == "code")


def test_notebook_runs_without_errors(executed):
    for cell in executed.cells:
        if cell.cell_type == "code":
            errors = [output for output in cell.outputs if output.output_type == "error"]
            assert not errors, (cell.source, errors)
            assert "Traceback" not in _text(cell)
    execution_counts = [cell.execution_count for cell in executed.cells if cell.cell_type == "code"]
    assert execution_counts == list(range(1, len(execution_counts) + 1))  # top to bottom, each once


def test_kernel_imports_the_installed_pynet(executed):
    printed = "\n".join(_text(cell) for cell in executed.cells if cell.cell_type == "code")
    match = re.search(r"^pynet \S+ from (.+)$", printed, flags=re.M)
    assert match, printed
    used = Path(match.group(1).strip()).resolve()
    assert used == Path(pynet.__file__).resolve().parent
    assert used != (REPO / "pynet").resolve()


def test_notebook_shows_the_table_and_the_figures(executed, study):
    tables = [output["data"]["text/plain"] for output in _outputs(executed, "text/plain")]
    summary = next(text for text in tables if "max_projected_area [m2]" in text)
    for label in LABELS:
        assert label in summary
    # index curves (traction, schemes), effective bars, snapshot, 3-D view
    assert len(_outputs(executed, "image/png")) >= 5


def test_findings_cell_prints_a_verdict_for_every_finding(executed, study):
    cell = next(cell for cell in executed.cells if "findings" in cell.metadata.get("tags", []))
    lines = _text(cell).splitlines()
    printed = {}
    for finding in FINDINGS:
        matches = [line for line in lines if line.startswith(f"{finding}: ")]
        assert len(matches) == 1, (finding, lines)
        verdict = re.match(rf"{re.escape(finding)}: (holds|does not hold) -- (.+)$", matches[0])
        assert verdict, matches[0]
        assert re.search(r"\d", verdict.group(2)), matches[0]  # with the numbers
        printed[finding] = verdict.group(1) == "holds"

    # the same verdicts from the indexes directly
    runs = {label: pynet.open_dataset(study / name) for label, name in LABELS.items()}
    try:
        summary = {label: ds.pynet.summary() for label, ds in runs.items()}
        expected = {"two-step beats one-step on deployment radius":
                    float(summary["two-step"].max_deployment_radius) > float(summary["one-step"].max_deployment_radius)}
        reached = []
        for n in TRACTION:
            ds, s = runs[f"{n}-point"], summary[f"{n}-point"]
            diameter = float(ds.attrs["design_diameter"])
            reached.append(float(s.max_internal_diameter) >= 0.99 * diameter * np.cos(np.pi / n)
                           and float(s.max_external_diameter) >= 0.99 * diameter)
        expected["all traction modes reach the design diameters"] = all(reached)
        for finding, (name, sign) in TRENDS.items():
            values = np.array([float(summary[f"{n}-point"][name]) for n in TRACTION])
            expected[finding] = bool(np.all(np.sign(np.diff(values)) == sign))
    finally:
        for ds in runs.values():
            ds.close()
    assert printed == expected
