"""Run analysis.ipynb as shipped and save it with its outputs.

    python3 -P cases/execute_notebook.py      # from the repository root, ~1 min

The kernel starts in the cases/ folder of a temporary tree (with
docs/paper_reproduction.json beside it, as in the repository), so the notebook makes its small
study there (as it does on a fresh clone) and nothing is left in cases/.
The saved outputs are those of the small study; tests/test_notebook.py
checks they have the shape of a fresh execution. Needs the test extra
(nbclient, nbformat, ipykernel).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import nbclient
import nbformat

NOTEBOOK = Path(__file__).resolve().parent / "analysis.ipynb"


def main() -> int:
    nb = nbformat.read(NOTEBOOK, as_version=4)
    with tempfile.TemporaryDirectory(prefix="pynet-notebook-") as folder:
        # a tree like the repository's: the kernel starts in its cases/, with docs/paper_reproduction.json beside
        (Path(folder) / "docs").mkdir()
        shutil.copy(NOTEBOOK.parent.parent / "docs" / "paper_reproduction.json", Path(folder) / "docs")
        (Path(folder) / "cases").mkdir()
        # record_timing=False: no run times in the cells' metadata, so a rerun
        # that changes nothing changes no line of the file
        nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", record_timing=False,
                                resources={"metadata": {"path": str(Path(folder) / "cases")}}).execute()
    nbformat.write(nb, NOTEBOOK)
    print(f"wrote {NOTEBOOK} ({NOTEBOOK.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
