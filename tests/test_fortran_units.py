"""The core's Fortran unit tests (fortran/tests/, `meson test`), run from the
suite so that the README's test command covers them: the core library and
the test programs are built from this checkout in a build folder of their
own (the extension is not rebuilt), and each program is one test here. Every
program prints a PASS or FAIL line per check and exits non-zero on a FAIL;
meson's log keeps the lines, shown on failure."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PROGRAMS = sorted(path.stem.removeprefix("test_") for path in (REPO / "fortran" / "tests").glob("test_*.f90"))

# building the units with meson takes most of a minute here
pytestmark = pytest.mark.slow


def _tool(name: str) -> str:
    """meson or ninja of this interpreter's environment (declared in the test extra)."""
    found = Path(sys.executable).parent / name
    return str(found) if found.exists() else shutil.which(name) or name


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meson") / "build"
    setup = subprocess.run([_tool("meson"), "setup", str(folder), str(REPO)], capture_output=True, text=True)
    assert setup.returncode == 0, setup.stdout[-3000:] + setup.stderr[-3000:]
    tests = json.loads(subprocess.run([_tool("meson"), "introspect", "--tests", str(folder)], check=True,
                                      capture_output=True, text=True).stdout)
    targets = [Path(test["cmd"][0]).name for test in tests]
    compiled = subprocess.run([_tool("ninja"), "-C", str(folder), *targets], capture_output=True, text=True)
    assert compiled.returncode == 0, compiled.stdout[-5000:]
    return folder, {test["name"] for test in tests}


def test_every_program_is_a_meson_test(build):
    _, names = build
    assert names == set(PROGRAMS)


@pytest.mark.parametrize("name", PROGRAMS)
def test_fortran_unit(build, name):
    folder, _ = build
    result = subprocess.run([_tool("meson"), "test", "-C", str(folder), "--no-rebuild", "--print-errorlogs", name],
                            capture_output=True, text=True)
    log = (folder / "meson-logs" / "testlog.txt").read_text()
    assert result.returncode == 0, log[-6000:]
    tally = re.findall(r"^(\d+) passed, (\d+) failed$", log, flags=re.M)
    assert tally and int(tally[-1][0]) > 0 and int(tally[-1][1]) == 0, log[-3000:]
