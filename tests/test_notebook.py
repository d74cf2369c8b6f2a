"""cases/analysis.ipynb runs as shipped, top to bottom, on the small study it
makes itself.

nbclient executes the committed notebook unchanged (no patched or injected
parameter cell) with the kernel's working folder set to a temporary folder:
there the notebook finds none of its trajectory files, runs its small study
(six 4 m nets, 0.4 s, ground scene) into results/small/, and analyses it; the
kernel imports the installed pynet, not the source tree. The findings it
prints are checked against the indexes computed here from the same files.
The notebook ships with the outputs of that study (cases/execute_notebook.py
writes them): they must have the shape of a fresh execution (not its bits:
images and last digits differ from one build to another), and stay small.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import nbclient
import nbformat
import numpy as np
import pytest

import pynet

REPO = Path(__file__).resolve().parent.parent
NOTEBOOK = REPO / "cases" / "analysis.ipynb"
PAPER_JSON = REPO / "docs" / "paper_reproduction.json"
TRACTION = (3, 4, 6, 8)
LABELS = {**{f"{n}-point": f"traction_{n}.nc" for n in TRACTION},
          "one-step": "scheme_one_step.nc", "two-step": "scheme_two_step.nc"}
SMALL = Path("results") / "small"
#: figures of a run without a sweep: index curves (traction, schemes), effective bars, snapshot, 3-D view,
#: the full-scale study's indexes against N
FIGURES = 6
#: the shipped notebook with its outputs (72 dpi images); a bigger one has outputs it should not keep
MAX_BYTES = 1_000_000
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


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """The kernel's working folder: the cases/ folder of a tree with the repository's
    docs/paper_reproduction.json beside it, as in a clone (Jupyter starts in cases/)."""
    root = tmp_path_factory.mktemp("notebook")
    (root / "docs").mkdir()
    shutil.copy(PAPER_JSON, root / "docs")
    (root / "cases").mkdir()
    return root / "cases"


# executing the notebook takes seconds: every test that reads it executed is slow
@pytest.fixture(scope="module")
def executed(workdir):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(workdir)}})
    client.execute()
    return nb


def _code_cells(nb):
    return [cell for cell in nb.cells if cell.cell_type == "code"]


def _text(cell):
    return "".join(output.get("text", "") for output in cell.outputs if output.output_type == "stream")


def _outputs(nb, kind):
    return [output for cell in _code_cells(nb) for output in cell.outputs if kind in output.get("data", {})]


def _shape(nb):
    """Per code cell, the kind of each output (stream name or MIME types);
    consecutive outputs of one stream count once, as the kernel may send a
    cell's printed lines in one message or in several."""
    shapes = []
    for cell in _code_cells(nb):
        kinds = [(output.output_type, output.get("name") or tuple(sorted(output.get("data", {}))))
                 for output in cell.outputs]
        shapes.append([kind for k, kind in enumerate(kinds)
                       if not (k and kind[0] == "stream" and kind == kinds[k - 1])])
    return shapes


def test_notebook_defaults_are_the_small_study():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    parameters = [cell for cell in nb.cells if "parameters" in cell.metadata.get("tags", [])]
    assert len(parameters) == 1, "the notebook has one cell tagged 'parameters'"
    namespace = {}
    exec(parameters[0].source, namespace)  # the parameter cell alone: plain assignments
    assert namespace["STUDY"] == "small" and namespace["RESULTS"] is None and namespace["RUN_MISSING"]
    assert namespace["RUNS"] == LABELS
    # the full study is the paper's: its file names are what cases/*.nml write
    for name in LABELS.values():
        assert f"file = '{name}'" in (REPO / "cases" / name.replace(".nc", ".nml")).read_text()


@pytest.mark.slow
def test_notebook_runs_as_shipped_without_errors(executed, workdir):
    for cell in _code_cells(executed):
        errors = [output for output in cell.outputs if output.output_type == "error"]
        assert not errors, (cell.source, errors)
        assert "Traceback" not in _text(cell)
    execution_counts = [cell.execution_count for cell in _code_cells(executed)]
    assert execution_counts == list(range(1, len(execution_counts) + 1))  # top to bottom, each once
    # it made its small study itself, in the kernel's working folder
    printed = "\n".join(_text(cell) for cell in _code_cells(executed))
    for label, name in LABELS.items():
        assert f"running {label} (small study) -> {SMALL / name}" in printed
        with pynet.open_dataset(workdir / SMALL / name) as ds:
            assert ds.attrs["status"] == "completed" and ds.attrs["scene"] == "ground"
            assert float(ds.attrs["design_diameter"]) == 4.0
            assert float(ds.time[-1]) == pytest.approx(0.4)


@pytest.mark.slow
def test_kernel_imports_the_installed_pynet(executed):
    printed = "\n".join(_text(cell) for cell in _code_cells(executed))
    match = re.search(r"^pynet \S+ from (.+)$", printed, flags=re.M)
    assert match, printed
    used = Path(match.group(1).strip()).resolve()
    assert used == Path(pynet.__file__).resolve().parent
    assert used != (REPO / "pynet").resolve()


@pytest.mark.slow
def test_notebook_shows_the_table_and_each_figure_once(executed):
    tables = [output["data"]["text/plain"] for output in _outputs(executed, "text/plain")]
    summary = next(text for text in tables if "max_projected_area [m2]" in text)
    for label in LABELS:
        assert label in summary
    images = [output["data"]["image/png"] for output in _outputs(executed, "image/png")]
    assert len(images) == FIGURES
    assert len(set(images)) == len(images), "a figure is shown twice"
    for cell in _code_cells(executed):
        if any("image/png" in output.get("data", {}) for output in cell.outputs):
            assert [output.output_type for output in cell.outputs] == ["display_data"], cell.source


@pytest.mark.slow
def test_findings_cell_prints_a_verdict_for_every_finding(executed, workdir):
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

    # the same verdicts from the indexes directly, on the files the notebook made
    runs = {label: pynet.open_dataset(workdir / SMALL / name) for label, name in LABELS.items()}
    try:
        assert [int(runs[f"{n}-point"].attrs["corners"]) for n in TRACTION] == list(TRACTION)
        assert runs["one-step"].attrs["launch_scheme"] == "one_step"
        assert runs["two-step"].attrs["launch_scheme"] == "two_step"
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


@pytest.mark.slow
def test_shipped_outputs_are_a_run_of_the_shipped_notebook(executed):
    """The saved outputs have the shape of a fresh execution: every code cell
    run once, in order, the same kinds of output in the same cells, no error;
    the file stays small."""
    shipped = nbformat.read(NOTEBOOK, as_version=4)
    assert NOTEBOOK.stat().st_size < MAX_BYTES
    counts = [cell.execution_count for cell in _code_cells(shipped)]
    assert counts == list(range(1, len(counts) + 1))
    assert _shape(shipped) == _shape(executed)
    assert len(_outputs(shipped, "image/png")) == FIGURES
    printed = "\n".join(_text(cell) for cell in _code_cells(shipped))
    assert "small study: 6 runs in results/small" in printed


@pytest.mark.slow
def test_the_full_study_cell_prints_every_committed_finding(executed):
    cell = next(cell for cell in executed.cells if "full-study" in cell.metadata.get("tags", []))
    text = _text(cell)
    paper = json.loads(PAPER_JSON.read_text())
    assert paper["findings"], "docs/paper_reproduction.json has no findings"
    for row in paper["findings"]:
        assert f"{row['finding']}: {row['verdict']} ({row['confidence']:.2f})" in text, row["finding"]
