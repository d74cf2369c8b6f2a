#!/usr/bin/env python3
"""Checksums of the numbers a refactoring must not change.

Runs the demo, the quick cases and one short case per integrator with the
installed ``pynet-run``, and prints one SHA-256 per file over every data
variable's bytes (not the attributes: they hold the date, the paths and the
wall time). Run it on the build before a change and on the build after it,
on the same machine: equal checksums mean bit-identical results.

    python3 -P studies/bit_identity.py [--out checksums.json] [--compare before.json]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import f90nml
import netCDF4
import numpy as np

REPO = Path(__file__).resolve().parent.parent
CASES = REPO / "cases"
#: name -> (case namelist, integrator or None for the case's own)
RUNS = {
    "demo": ("demo.nml", None),
    "quick": ("quick.nml", None),
    "quick_two_step": ("quick_two_step.nml", None),
    **{f"quick_two_step_{method}": ("quick_two_step.nml", method)
       for method in ("dopri5", "dop853", "rosenbrock", "verlet")},
}


def checksum(path: Path) -> str:
    digest = hashlib.sha256()
    with netCDF4.Dataset(path) as nc:
        for name in sorted(nc.variables):
            values = nc.variables[name][...]
            digest.update(name.encode())
            digest.update(np.ma.getdata(values).tobytes())
    return digest.hexdigest()


def run(name: str, namelist: str, method: str | None, folder: Path, executable: str) -> str:
    case = f90nml.read(CASES / namelist)
    case["mesh"]["file"] = str(CASES / case["mesh"]["file"])
    if method is not None:
        case["solver"]["method"] = method
    path = folder / f"{name}.nml"
    case.write(path, force=True)
    output = folder / f"{name}.nc"
    subprocess.run([executable, str(path), "-q", "-o", str(output)], check=True, cwd=folder)
    return checksum(output)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", help="write the checksums to this JSON file")
    parser.add_argument("--compare", help="a JSON file of checksums to compare with")
    args = parser.parse_args(argv)
    import pynet

    executable = pynet._core.executable()
    sums = {}
    with tempfile.TemporaryDirectory(prefix="pynet-identity-") as tmp:
        for name, (namelist, method) in RUNS.items():
            sums[name] = run(name, namelist, method, Path(tmp), executable)
            print(f"{name:<28} {sums[name]}")
    if args.out:
        Path(args.out).write_text(json.dumps(sums, indent=1))
    if args.compare:
        before = json.loads(Path(args.compare).read_text())
        differ = [name for name in sums if before.get(name) != sums[name]]
        print("bit-identical" if not differ else f"differ: {', '.join(differ)}")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
