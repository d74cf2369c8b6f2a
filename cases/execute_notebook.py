"""Run analysis.ipynb as shipped and save it with its outputs.

    python3 -P cases/execute_notebook.py      # from the repository root, ~1 min

The kernel starts in a temporary folder, so the notebook makes its small
study there (as it does on a fresh clone) and nothing is left in cases/.
The saved outputs are those of the small study; tests/test_notebook.py
checks they have the shape of a fresh execution. Needs the test extra
(nbclient, nbformat, ipykernel).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import nbclient
import nbformat

NOTEBOOK = Path(__file__).resolve().parent / "analysis.ipynb"


def main() -> int:
    nb = nbformat.read(NOTEBOOK, as_version=4)
    with tempfile.TemporaryDirectory(prefix="pynet-notebook-") as folder:
        # record_timing=False: no run times in the cells' metadata, so a rerun
        # that changes nothing changes no line of the file
        nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", record_timing=False,
                                resources={"metadata": {"path": folder}}).execute()
    nbformat.write(nb, NOTEBOOK)
    print(f"wrote {NOTEBOOK} ({NOTEBOOK.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
