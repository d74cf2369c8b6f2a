"""One voice to the user: what pynet prints and says (issue 14 §5).

The command line's summaries (``pynet run``, ``pynet info``, ``pynet demo``),
what ``pynet info`` says of files that are not trajectories, the energy
closure as one measure under one name, the Dask dashboard link of a sweep
or an ensemble, and the error of an import from the source folder.
"""

import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

import pynet


def run_module(*args, cwd):
    """``python -m pynet ...`` from a folder that holds no pynet sources."""
    return subprocess.run([sys.executable, "-m", "pynet", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


# ------------------------------------------------ the source folder shadows the package


def test_import_from_the_source_folder_says_it_shadows_the_installed_package(tmp_path):
    """A copy of the package's sources (no compiled extension) first on the
    path, as the repository root is for `python -c` or `python -m pytest`:
    the import says so and how to get out, not "most likely due to a
    circular import". -S keeps an editable install's finder out of the way;
    site-packages stays on the path for numpy and the installed pynet."""
    sources = Path(pynet.__file__).parent
    shutil.copytree(sources, tmp_path / "pynet", ignore=shutil.ignore_patterns("*.so", "*.pyd", "__pycache__"))
    site = sysconfig.get_paths()["purelib"]
    code = f"import sys; sys.path[:0] = [{str(tmp_path)!r}, {site!r}]; import pynet"
    result = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True, cwd=tmp_path,
                            timeout=60)
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: "), result.stderr
    assert "circular import" not in last
    assert "source folder" in last and str(tmp_path / "pynet") in last and "shadows the installed package" in last
    assert "python -m pytest" in last and "pip install" in last
