"""Reliability: data safety under kills and Ctrl-C, bounded memory,
determinism, the namelist round trip (property-based) and progress output.

1. Data safety: pynet-run killed (SIGKILL, SIGINT) at seeded random moments,
   at the moment its file appears, and (LD_PRELOAD fault injection) after
   each of its write calls; Ctrl-C in Python (case.run, `pynet run`, and
   while the session opens); reading a run in progress; existing files.
2. Peak RSS (ru_maxrss of a pynet-run child) against run length and mesh size;
   heap calls (LD_PRELOAD malloc counter) against the number of steps.
3. Bit-identical results run to run and between the executable and Python.
4. Property-based (hypothesis) namelist round trip, in Python and as the
   Fortran core reads it; file names and trigger axes at the edges.
5. Progress output of both doors and their quiet modes.

Some of these tests fail on purpose: each failure is a defect described in
docs/reliability.md, which also gives the numbers of the one-off
measurements. Reproduce those with

    python3 -P tests/test_reliability.py kills 100         # every kill experiment
    python3 -P tests/test_reliability.py write-kills 100   # the write-bound one only
    python3 -P tests/test_reliability.py memory            # peak RSS table

The tests keep their runs small (the file takes about 50 s on two busy
cores): one 331-node deployment of about 2 s, killed 10 times with each
signal at seeded random moments, and small nets for the rest.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest

import pynet

if __name__ == "__main__":  # run as a script (see above): load tests/conftest.py under pytest's name for it
    import importlib.util

    _spec = importlib.util.spec_from_file_location("tests.conftest", Path(__file__).with_name("conftest.py"))
    sys.modules[_spec.name] = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(sys.modules[_spec.name])
from tests.conftest import small_net  # noqa: E402

EXE = pynet._core.executable()

# ----------------------------------------------------------------- builders


def deployment_case(t_end=0.6, interval=0.015):
    """The README's default case (two-step airdrop of a 14 m hexagonal net,
    331 nodes, 630 elements, ground scene with air), shortened: ~2 s of
    work for the executable, a record every ~50 ms."""
    net = pynet.rhombic_net(corners=6, diameter=14.0, grid=0.7, mass=2.0 * (14.0 / 56.0) ** 2)
    launch = pynet.two_step(v1=10.0, v2=15.0, alpha=25.0, ignition_length=2.0, bullet_mass=1.0, cap_mass=1.0)
    return pynet.Case(net, launch, scene=pynet.Scene(kind="ground"), solver=pynet.Solver(rtol=1e-5, atol=1e-5),
                      output=pynet.Output(t_end=t_end, interval=interval))


def small_case(**changes):
    options = dict(output=pynet.Output(t_end=0.1, interval=0.01))
    options.update(changes)
    return pynet.Case(small_net(), **options)


def spreading_net(cells, speed=2.0):
    """A flat square net of ``cells`` x ``cells`` cells, compacted to 70 % and
    spreading radially (every node moving away from the centre in proportion
    to its distance, so the net snaps taut everywhere at once): the work per
    record and the memory both scale with the mesh."""
    mesh = pynet.square_net(diameter=cells * 0.1 * math.sqrt(2.0), grid=0.1, tether_diameter=1e-3)
    centre = mesh.position[mesh.attributes["centre_node"]]
    offset = mesh.position - centre
    mesh.position = centre + 0.7 * offset
    mesh.velocity = speed * offset / np.abs(offset).max()
    mesh.validate()
    return mesh


def memory_case(cells, t_end, interval=0.002):
    return pynet.Case(spreading_net(cells), solver=pynet.Solver(rtol=1e-4, atol=1e-4),
                      output=pynet.Output(t_end=t_end, interval=interval))


# ------------------------------------------------------------ file checks

#: variables that have one value per record
def record_variables(ds):
    return [name for name, variable in ds.data_vars.items() if "time" in variable.dims]


def load(path):
    """Every variable and the global attributes of a trajectory file, in memory."""
    with pynet.open_dataset(path) as ds:
        values = {name: ds[name].values.copy() for name in list(ds.data_vars) + ["time"]}
        return values, dict(ds.attrs), record_variables(ds)


RECORD_LINE = re.compile(r"^t = +([-+0-9.eE]+) s +record (\d+)/(\d+) +steps (\d+) +rejected (\d+) +"
                         r"elapsed +([-+0-9.eE]+) s +eta +([-+0-9.eE]+) s$")


def records_reported(stdout):
    """How many records the executable had written and synced when it printed
    its last line: the header comes after record 0, each progress line after
    its record's sync."""
    done = 0
    for line in stdout.splitlines():
        if line.startswith("pynet-run: ") and line.endswith(" records)"):
            done = max(done, 1)
        match = RECORD_LINE.match(line)
        if match:
            done = max(done, int(match.group(2)))
    return done


def check_partial_file(path, reference, synced, status):
    """The file left by a stopped run: a valid NetCDF file, status ``status``,
    every record synced before the stop (and at most the one in progress
    besides), time strictly increasing, every record finite and bit-identical
    to the uninterrupted reference run's. Returns the number of records.

    ``status="killed"``: 'running', or 'completed' if the kill came while the
    finished file was being closed (every record there)."""
    ref_values, _, ref_records = reference
    if not os.path.exists(path):
        assert synced == 0, f"no file, but {synced} records were reported written"
        return 0
    try:
        nc = netCDF4.Dataset(path)
    except OSError as error:
        raise AssertionError(f"not a valid NetCDF file ({synced} records reported written): {error}") from None
    with nc:
        has_schema = "node" in nc.dimensions and "time" in nc.variables
        n_time = len(nc.dimensions["time"]) if "time" in nc.dimensions else 0
    # the file gets its final name only once its schema and static data are written
    assert has_schema, "the file lacks its schema"
    try:
        values, attrs, records = load(path)
    except Exception as error:  # netCDF4 raises RuntimeError/OSError "HDF error" on a damaged file
        raise AssertionError(f"the header opens but the data cannot be read ({synced} records reported "
                             f"written): {type(error).__name__}: {error}") from None
    allowed = [status]
    if status in ("killed", "interrupted"):
        allowed = ["running" if status == "killed" else "interrupted"]
        allowed += ["completed"] if n_time == len(ref_values["time"]) else []
    assert attrs["status"] in allowed, f"status {attrs['status']!r}, expected {' or '.join(allowed)}"
    assert synced <= n_time <= synced + 1, f"{n_time} records in the file, {synced} reported written"
    if synced == 0 and n_time == 0:
        return 0
    time_values = values["time"]
    assert np.all(np.isfinite(time_values))
    assert np.all(np.diff(time_values) > 0), f"time not strictly increasing: {time_values}"
    assert sorted(records) == sorted(ref_records)
    for name in records:
        data = values[name]
        assert data.shape[0] == n_time, name
        if data.dtype.kind == "f":
            assert np.all(np.isfinite(data)), f"{name} is not finite in every record"
        np.testing.assert_array_equal(data, ref_values[name][:n_time], err_msg=f"{name} differs from the "
                                      "uninterrupted run")
    np.testing.assert_array_equal(time_values, ref_values["time"][:n_time])
    for name, data in values.items():  # static data: as in the complete run
        if name not in records and name != "time" and name != "trigger_time":
            np.testing.assert_array_equal(data, ref_values[name], err_msg=name)
    return n_time


def run_and_kill(nml, out, sig, delay, cwd):
    """Start pynet-run, send ``sig`` after ``delay`` s; (exit code, stdout, stderr)."""
    process = subprocess.Popen([EXE, "-o", str(out), str(nml)], cwd=cwd, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    process.send_signal(sig)
    stdout, stderr = process.communicate(timeout=60)
    return process.returncode, stdout, stderr


def first_line(error):
    lines = [line for line in str(error).splitlines() if line.strip()]
    return lines[0].strip() if lines else type(error).__name__


def kill_experiment(folder, nml, reference, sig, delays, log=None, prefix="killed"):
    """Kill one run per delay; a list of outcome dicts (no assertion)."""
    outcomes = []
    for k, delay in enumerate(delays):
        out = Path(folder) / f"{prefix}_{sig.name}_{k:03d}.nc"
        code, stdout, stderr = run_and_kill(nml, out, sig, delay, folder)
        synced = records_reported(stdout)
        outcome = dict(delay=float(delay), exit_code=code, synced=synced, stderr=stderr.strip()[-300:])
        try:
            if code == 0:
                outcome["records"] = check_partial_file(out, reference, synced, "completed")
                outcome["result"] = "finished before the signal"
            else:
                expected = "interrupted" if sig == signal.SIGINT else "killed"
                outcome["records"] = check_partial_file(out, reference, synced, expected)
                outcome["result"] = "valid" if out.exists() else "no file yet"
        except AssertionError as error:
            outcome["result"] = "INVALID"
            outcome["error"] = first_line(error)
        outcome["status"] = _status(out)
        outcomes.append(outcome)
        if log:
            log(outcome)
        if outcome["result"] != "INVALID" and out.exists():
            out.unlink()
    return outcomes


def _status(path):
    try:
        with netCDF4.Dataset(path) as nc:
            return getattr(nc, "status", None)
    except Exception:  # missing or damaged file
        return None


# ------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def deployment(tmp_path_factory):
    """The deployment case and its uninterrupted run by the executable:
    (folder, namelist, output, wall time [s], loaded values)."""
    folder = tmp_path_factory.mktemp("deployment")
    nml = deployment_case().write(folder, "deploy")
    out = folder / "reference.nc"
    start = time.perf_counter()
    result = subprocess.run([EXE, "-q", "-o", str(out), str(nml)], cwd=folder, capture_output=True, text=True,
                            timeout=120)
    wall = time.perf_counter() - start
    assert result.returncode == 0, result.stderr
    return folder, nml, out, wall, load(out)


# =============================================================== 1. data safety
#
# pynet-run killed at seeded random moments of a ~2 s run. SIGKILL leaves the
# file as it was (status 'running'); SIGINT is caught: the run stops after the
# record being computed and closes the file as 'interrupted', exit code 130.
# Either way the file must be valid and hold every record the executable had
# reported written.

KILLS_PER_SIGNAL = 10


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_killed_executable_leaves_every_complete_record(deployment, sig):
    folder, nml, _, wall, reference = deployment
    rng = np.random.default_rng(20261214 + int(sig))
    delays = rng.uniform(0.0, 0.95 * wall, KILLS_PER_SIGNAL)
    outcomes = kill_experiment(folder, nml, reference, sig, delays)
    report = "\n".join(f"  kill at {o['delay']:.3f} s: exit {o['exit_code']}, {o['synced']} records reported, "
                       f"{o.get('records', '?')} in the file, status {o['status']!r}: {o['result']}"
                       f"{' (' + o['error'] + ')' if 'error' in o else ''}" for o in outcomes)
    print(f"\n{sig.name}, reference run {wall:.2f} s:\n{report}")
    bad = [o for o in outcomes if o["result"] == "INVALID"]
    assert not bad, f"{len(bad)} of {len(outcomes)} files invalid:\n{report}"
    killed = [o for o in outcomes if o["exit_code"] != 0]
    # the delays follow the reference run's wall time; on a machine whose load
    # drops meanwhile more runs finish first, which proves nothing either way
    assert len(killed) >= 3, f"most runs finished before the signal:\n{report}"
    if sig == signal.SIGKILL:
        assert all(o["exit_code"] == -sig for o in killed), report
    else:  # caught: the exit code a shell gives a death by SIGINT, and a diagnosis
        assert all(o["exit_code"] == 130 for o in killed), report
        assert all("interrupted by signal 2" in o["stderr"] for o in killed), report


def test_a_running_output_can_be_read(deployment, tmp_path):
    """docs/output.md: records are synced as the run goes and "a reader never
    sees a time without its data", so a reader may look at a run in progress.
    Open the file after the executable reported 10 records."""
    _, nml, _, _, reference = deployment
    out = tmp_path / "live.nc"
    process = subprocess.Popen([EXE, "-o", str(out), str(nml)], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        seen = ""
        while records_reported(seen) < 10:
            line = process.stdout.readline()
            assert line, "the run ended early"
            seen += line
        try:
            values, attrs, _ = load(out)
        except OSError as error:
            raise AssertionError(f"a reader cannot open the file of a run in progress: {error}") from None
        assert attrs["status"] == "running"
        n_time = len(values["time"])
        assert n_time >= 10
        np.testing.assert_array_equal(values["position"], reference[0]["position"][:n_time])
    finally:
        process.kill()
        process.communicate(timeout=30)


@pytest.mark.parametrize("moment", ["partial", "final"])
def test_killed_while_the_output_file_is_created(tmp_path, moment):
    """Kill pynet-run the moment its output file appears: under its temporary
    name (the schema is being defined) the final name must not exist yet, and
    an older file of that name (run with --overwrite) must be intact; under its
    final name the file must be a valid NetCDF file with its schema."""
    nml = small_case().write(tmp_path, "case")
    older = b"an older file that --overwrite replaces only with a complete new one"
    results = []
    for k in range(3):
        out = tmp_path / f"created_{k}.nc"
        out.write_bytes(older)
        process = subprocess.Popen([EXE, "--overwrite", "-o", str(out), str(nml)], cwd=tmp_path,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # the temporary name carries the writer's process id
        partial = out.with_name(f"{out.name}.partial-{process.pid}")
        watched = partial if moment == "partial" else out
        deadline = time.monotonic() + 20
        while process.poll() is None and time.monotonic() < deadline:
            if watched.exists() and (moment == "partial" or out.read_bytes()[:3] == b"CDF"):
                break
        process.kill()
        stdout, _ = process.communicate(timeout=30)
        if out.read_bytes() == older:
            assert records_reported(stdout) == 0, "records reported, but the older file is still there"
            results.append("older file intact")
            continue
        try:
            with netCDF4.Dataset(out) as nc:
                assert "node" in nc.dimensions and "position" in nc.variables
                results.append("valid")
        except (OSError, AssertionError) as error:
            results.append(f"INVALID: {error!r}")
    # the window between the two names lasts about a millisecond, so where the
    # kill lands is up to the scheduler; test_killed_after_each_write_call
    # covers every kill point of the creation deterministically
    assert not [r for r in results if r.startswith("INVALID")], results


#: an LD_PRELOAD library that counts the write calls of a process to files
#: (fd > 2: not stdout/stderr) and SIGKILLs it before write number
#: PYNET_KILL_AFTER_WRITES + 1. A kill at any moment leaves on disk exactly
#: what the completed write calls put there, so killing after k writes for
#: every k explores every state a kill can leave (short of a torn write).
WRITE_KILLER_SOURCE = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/types.h>
#include <unistd.h>

static long count = 0, limit = -2;

static void before_write(int fd) {
    if (limit == -2) {
        const char *text = getenv("PYNET_KILL_AFTER_WRITES");
        limit = text ? atol(text) : -1;
    }
    if (fd <= 2) return;
    if (limit >= 0 && count >= limit) raise(SIGKILL);
    count++;
}

ssize_t write(int fd, const void *buf, size_t n) {
    static ssize_t (*real)(int, const void *, size_t);
    if (!real) real = dlsym(RTLD_NEXT, "write");
    before_write(fd);
    return real(fd, buf, n);
}

ssize_t pwrite(int fd, const void *buf, size_t n, off_t offset) {
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real) real = dlsym(RTLD_NEXT, "pwrite");
    before_write(fd);
    return real(fd, buf, n, offset);
}

ssize_t pwrite64(int fd, const void *buf, size_t n, off_t offset) {
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real) real = dlsym(RTLD_NEXT, "pwrite64");
    before_write(fd);
    return real(fd, buf, n, offset);
}

__attribute__((destructor)) static void report(void) {
    const char *path = getenv("PYNET_WRITE_COUNT_FILE");
    FILE *file = path ? fopen(path, "w") : NULL;
    if (file) {
        fprintf(file, "%ld\n", count);
        fclose(file);
    }
}
"""


def preload_library(source, folder, name):
    """Compile ``source`` (C) into the LD_PRELOAD library ``folder/name.so``."""
    import shutil

    # the f2py extension is C: every machine that built pynet has a C compiler
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler is not None, f"no C compiler (cc, gcc) for the LD_PRELOAD {name}"
    (folder / f"{name}.c").write_text(source)
    library = folder / f"{name}.so"
    subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-o", str(library), str(folder / f"{name}.c"), "-ldl"],
                   check=True, capture_output=True)
    return library


@pytest.fixture(scope="module")
def write_killer(tmp_path_factory):
    return preload_library(WRITE_KILLER_SOURCE, tmp_path_factory.mktemp("write_killer"), "write_killer")


@pytest.mark.slow
@pytest.mark.parametrize("size", ["one buffer", "many buffers"])
def test_killed_after_each_write_call(tmp_path, write_killer, size):
    """Every state a kill can leave on disk: pynet-run killed after its k-th
    write call to the output file, for every k. Each file left must be valid
    with every reported record, bit-identical to the complete run's (no fill
    values, no unreadable variable or attribute). 'one buffer': a 3-record
    run of a 9-node net, whose whole file fits netCDF's 4 MiB I/O buffer;
    'many buffers': 21 records of a 3249-node net (8.5 MB), so record data
    and the header's record count sit in different buffers and reach the
    disk in separate writes, whose order is what the test checks."""
    if size == "one buffer":
        case = small_case(output=pynet.Output(t_end=0.02, interval=0.01))
    else:
        case = memory_case(56, t_end=0.04)
    nml = case.write(tmp_path, "case")
    out = tmp_path / "complete.nc"
    older = b"an older file that --overwrite replaces only with a complete new one"
    env = {**os.environ, "LD_PRELOAD": str(write_killer), "PYNET_WRITE_COUNT_FILE": str(tmp_path / "count")}
    subprocess.run([EXE, "-o", str(out), str(nml)], env=env, check=True, capture_output=True, timeout=60)
    total = int((tmp_path / "count").read_text())
    reference = load(out)
    n_records = len(reference[0]["time"])
    phases = {}
    older_kept = 0
    bad = []  # (k, phase, kind of damage)
    for k in range(total + 1):
        out = tmp_path / f"after_{k:03d}.nc"
        out.write_bytes(older)
        env["PYNET_KILL_AFTER_WRITES"] = str(k)
        result = subprocess.run([EXE, "--overwrite", "-o", str(out), str(nml)], env=env, capture_output=True,
                                text=True, timeout=60)
        synced = records_reported(result.stdout)
        if out.read_bytes() == older:  # killed before the new file got its name
            assert synced == 0, f"after write {k}: {synced} records reported, but the older file is still there"
            older_kept += 1
            continue
        phase = ("creating the file and record 0" if synced == 0
                 else "after the last progress line" if synced == n_records
                 else "writing the last record and closing" if synced == n_records - 1
                 else f"writing record {synced}")
        phases.setdefault(phase, [0, 0])[0] += 1
        try:
            check_partial_file(out, reference, synced, "completed" if result.returncode == 0 else "killed")
        except AssertionError as error:
            phases[phase][1] += 1
            message = first_line(error)
            kind = ("not NetCDF" if "not a valid NetCDF" in message
                    else "a variable unreadable (HDF error)" if "HDF error" in message
                    else "an attribute unreadable" if "attribute" in message
                    else "last record filled with fill values" if "Arrays are not equal" in message
                    else message)
            bad.append((k, phase, kind))
        else:
            out.unlink(missing_ok=True)
    summary = "; ".join(f"{phase}: {n_bad} of {n}" for phase, (n, n_bad) in phases.items())
    print(f"\n{total} write calls; {older_kept} kill points left the older file; damaged files by phase "
          f"(of the other kill points): {summary}")
    assert older_kept >= 1, "no kill point fell before the rename"
    groups = []  # consecutive kill points with the same damage
    for k, phase, kind in bad:
        if groups and groups[-1][1] == k - 1 and groups[-1][2] == kind:
            groups[-1][1] = k
        else:
            groups.append([k, k, kind, phase])
    detail = "\n".join(f"  after write {a}{'-' + str(b) if b > a else ''} ({phase}): {kind}"
                       for a, b, kind, phase in groups)
    assert not bad, f"{len(bad)} of {total + 1} kill points leave a damaged file ({summary}):\n{detail}"


CTRL_C_CHILD = r"""
import sys
import pynet
case = pynet.Case.from_namelist(sys.argv[1])
print("ready", flush=True)
case.run(sys.argv[2])
print("finished", flush=True)
"""


def send_sigint_after_ready(command, delay, cwd):
    process = subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = process.stdout.readline()
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    return process.returncode, first + stdout, stderr


def check_interrupted_file(path, reference):
    values, attrs, _ = load(path)
    n_time = len(values["time"])
    assert attrs["status"] == "interrupted", attrs["status"]
    assert attrs["status_message"] == "the run was stopped before t_end"
    # the integrator's own time: records come from its dense output, so it may be past the last one
    assert float(attrs["t_reached_s"]) >= values["time"][-1]
    for key in ("steps_accepted", "steps_rejected", "rhs_evaluations", "wall_time_s"):
        assert key in attrs, key
    assert attrs["steps_accepted"] == values["steps_accepted"][-1]
    check_partial_file(path, reference, n_time, "interrupted")
    return n_time


def test_ctrl_c_in_python_closes_the_file(deployment, tmp_path):
    """Ctrl-C during ``case.run(path)`` in a child interpreter: it raises
    KeyboardInterrupt after closing the file as 'interrupted', whose records
    are those of the uninterrupted run."""
    _, nml, _, _, reference = deployment
    out = tmp_path / "python.nc"
    code, stdout, stderr = send_sigint_after_ready([sys.executable, "-P", "-c", CTRL_C_CHILD, str(nml), str(out)],
                                                   0.6, tmp_path)
    assert stdout.splitlines() == ["ready"], stdout
    assert stderr.rstrip().endswith("KeyboardInterrupt"), stderr[-2000:]
    # an uncaught KeyboardInterrupt ends Python by SIGINT (exit status -2)
    assert code == -signal.SIGINT, (code, stderr[-2000:])
    n_time = check_interrupted_file(out, reference)
    assert 1 < n_time < len(reference[0]["time"])


@pytest.mark.slow
def test_ctrl_c_in_pynet_run_command(deployment, tmp_path):
    """``pynet run CASE -o FILE`` (the Python CLI): exit code 130 and a message."""
    _, nml, _, _, reference = deployment
    out = tmp_path / "cli.nc"
    command = [sys.executable, "-P", "-c", "import sys, pynet.cli, pynet._core; print('ready', flush=True); "
               "sys.exit(pynet.cli.main(sys.argv[1:]))", "run", str(nml), "-o", str(out), "-q"]
    code, stdout, stderr = send_sigint_after_ready(command, 0.6, tmp_path)
    assert code == 130, (code, stderr[-2000:])
    assert "interrupted: the output file was closed with every record written so far" in stderr
    check_interrupted_file(out, reference)


FAULT_CHILD = r"""
import os, signal, sys, types
import pynet, pynet._core as core
real = core._pynet.pynet_api
def api_open(*args):
    result = real.api_open(*args)
    os.kill(os.getpid(), signal.SIGINT)
    return result
api = types.SimpleNamespace(**{name: getattr(real, name) for name in dir(real) if name.startswith("api_")})
api.api_open = api_open
core._pynet = types.SimpleNamespace(pynet_api=api)
try:
    pynet._core.run_namelist(sys.argv[1], sys.argv[2], progress=False)
except KeyboardInterrupt:
    print("KeyboardInterrupt", flush=True)
import gc; gc.collect()
import netCDF4
try:
    with netCDF4.Dataset(sys.argv[2]) as nc:
        print(nc.status, flush=True)
except OSError as error:
    print(f"unreadable while the interpreter runs: {error}", flush=True)
"""


def test_ctrl_c_while_the_session_opens(tmp_path):
    """Ctrl-C that lands while the Fortran core opens the session (reading the
    mesh, creating the file, writing record 0): the file must still be closed
    as 'interrupted' when KeyboardInterrupt reaches the caller. (Fault
    injection: SIGINT sent from a wrapper of api_open just before it returns
    to _core.Session.__init__, which is where a real Ctrl-C surfaces.)"""
    nml = small_case().write(tmp_path, "case")
    out = tmp_path / "opening.nc"
    result = subprocess.run([sys.executable, "-P", "-c", FAULT_CHILD, str(nml), str(out)], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-2000:]
    lines = result.stdout.splitlines()
    assert lines[0] == "KeyboardInterrupt", result.stdout
    after_exit = _status(out)
    assert lines[1] == "interrupted", (f"in the interpreter after the KeyboardInterrupt: {lines[1]!r}; after it "
                                       f"exited: status {after_exit!r}. The handle api_open returned was lost, "
                                       "so the file was never closed.")


# ------------------------------------------- existing output (what test_errors lacks)
#
# tests/test_errors.py covers: case.run / the executable / &output overwrite
# refusing an existing file and replacing it with the flag. Missing: the
# Python CLI, and whether a run that is *refused* (bad input) with the flag
# given destroys the file it would have replaced.


@pytest.mark.slow
def test_pynet_run_command_refuses_existing_output(tmp_path):
    nml = small_case().write(tmp_path, "case")
    out = tmp_path / "out.nc"
    out.write_bytes(b"precious")
    command = [sys.executable, "-P", "-m", "pynet", "run", str(nml), "-o", str(out), "-q"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result.stderr
    assert "exists" in result.stderr and "overwrite" in result.stderr, result.stderr
    assert out.read_bytes() == b"precious"
    result = subprocess.run(command + ["--overwrite"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert load(out)[1]["status"] == "completed"


@pytest.mark.parametrize("door", ["executable", "Case.run", "run_namelist"])
def test_refused_run_keeps_the_file_it_would_overwrite(tmp_path, door):
    """--overwrite / overwrite=True with a case the core refuses (rtol = 0):
    the refusal must leave the existing file alone."""
    out = tmp_path / "out.nc"
    out.write_bytes(b"precious")
    bad = small_case(solver=pynet.Solver(rtol=0.0))
    if door == "executable":
        nml = bad.write(tmp_path, "bad")
        result = subprocess.run([EXE, "-q", "--overwrite", "-o", str(out), str(nml)], cwd=tmp_path,
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 1 and "rtol" in result.stderr, result.stderr
    elif door == "Case.run":
        with pytest.raises(pynet.InputError, match="rtol"):
            bad.run(out, overwrite=True)
    else:
        with pytest.raises(pynet.InputError, match="rtol"):
            pynet._core.run_namelist(bad.write(tmp_path, "bad"), out, overwrite=True, progress=False)
    assert out.exists(), "the refused run deleted the existing file"
    assert out.read_bytes() == b"precious", "the refused run changed the existing file"


# ============================================================ 2. bounded memory

RSS_HELPER = r"""
import json, os, resource, sys
pid = os.fork()
if pid == 0:
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.execv(sys.argv[1], sys.argv[1:])
_, status = os.waitpid(pid, 0)
print(json.dumps({"status": status, "maxrss_kb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}))
"""


def peak_rss_kb(case, folder, name):
    """Peak RSS [KiB] of pynet-run on ``case`` (ru_maxrss of the child).

    Measured through a bare interpreter that forks and execs pynet-run:
    ru_maxrss survives exec, so a child spawned straight from this (large)
    test process would report the parent's size, not pynet-run's."""
    nml = case.write(folder, name)
    out = Path(folder) / f"{name}.nc"
    result = subprocess.run([sys.executable, "-S", "-P", "-c", RSS_HELPER, EXE, "-q", "--overwrite", "-o", str(out),
                             str(nml)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    measured = json.loads(result.stdout)
    assert measured["status"] == 0, f"pynet-run failed on {name}"
    with netCDF4.Dataset(out) as nc:
        assert nc.status == "completed"
        records = len(nc.dimensions["time"])
    size = out.stat().st_size
    out.unlink()
    return measured["maxrss_kb"], records, size


def test_memory_does_not_grow_with_run_length(tmp_path):
    """Same mesh (1681 nodes, 3280 elements), same interval, t_end 1x and 4x
    (51 and 201 records): the peak RSS must barely change."""
    short = peak_rss_kb(memory_case(40, 0.1), tmp_path, "short")
    long = peak_rss_kb(memory_case(40, 0.4), tmp_path, "long")
    growth = long[0] - short[0]
    print(f"\npeak RSS: {short[0]} KiB ({short[1]} records, {short[2] / 1e6:.1f} MB file), "
          f"{long[0]} KiB ({long[1]} records, {long[2] / 1e6:.1f} MB file): +{growth} KiB "
          f"({100 * growth / short[0]:.1f} %)")
    assert (short[1], long[1]) == (51, 201)
    assert growth < max(0.10 * short[0], 2048), (
        f"peak RSS grew by {growth} KiB ({100 * growth / short[0]:.0f} %) from {short[1]} to {long[1]} records: "
        f"{short[0]} -> {long[0]} KiB")


def test_memory_grows_with_the_mesh(tmp_path):
    """Mesh doubled (3249 -> 6561 nodes), same few records: the peak RSS grows."""
    small = peak_rss_kb(memory_case(56, 0.004), tmp_path, "small")
    large = peak_rss_kb(memory_case(80, 0.004), tmp_path, "large")
    growth = large[0] - small[0]
    print(f"\npeak RSS: 3249 nodes {small[0]} KiB, 6561 nodes {large[0]} KiB: +{growth} KiB "
          f"({1024 * growth / (6561 - 3249):.0f} bytes per added node)")
    assert growth > 1024, f"doubling the mesh grew the peak RSS by only {growth} KiB"
    assert large[0] < 3 * small[0]


#: an LD_PRELOAD library that counts a process's malloc and realloc calls
#: (what gfortran's ALLOCATE and reallocation on assignment call) and writes
#: the count to PYNET_MALLOC_COUNT_FILE at exit
MALLOC_COUNTER_SOURCE = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

static unsigned long count = 0;
static int counting = 0;

void *malloc(size_t n) {
    static void *(*real)(size_t);
    if (!real) real = (void *(*)(size_t))dlsym(RTLD_NEXT, "malloc");
    if (counting) count++;
    return real(n);
}

void *realloc(void *p, size_t n) {
    static void *(*real)(void *, size_t);
    if (!real) real = (void *(*)(void *, size_t))dlsym(RTLD_NEXT, "realloc");
    if (counting) count++;
    return real(p, n);
}

__attribute__((constructor)) static void start(void) { counting = 1; }

__attribute__((destructor)) static void report(void) {
    const char *path = getenv("PYNET_MALLOC_COUNT_FILE");
    FILE *file;
    counting = 0;
    file = path ? fopen(path, "w") : NULL;
    if (file) {
        fprintf(file, "%lu\n", count);
        fclose(file);
    }
}
"""


@pytest.fixture(scope="module")
def malloc_counter(tmp_path_factory):
    return preload_library(MALLOC_COUNTER_SOURCE, tmp_path_factory.mktemp("malloc_counter"), "malloc_counter")


def heap_calls_steps_records(case, folder, name, library, threads):
    """(malloc + realloc calls, accepted + rejected steps, records) of pynet-run
    on ``case``. Compare runs whose names have the same length: the count
    depends on it (measured: 12 more calls for 'coarse' than for 'fine',
    5 more for 'short' than for 'long', whatever the step counts)."""
    nml = case.write(folder, name)
    count_file = Path(folder) / f"{name}.count"
    env = dict(os.environ, LD_PRELOAD=str(library), PYNET_MALLOC_COUNT_FILE=str(count_file),
               OMP_NUM_THREADS=str(threads))
    result = subprocess.run([EXE, "-q", "-o", f"{name}.nc", str(nml)], cwd=folder, env=env, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    with netCDF4.Dataset(Path(folder) / f"{name}.nc") as nc:
        assert nc.status == "completed"
        steps = int(nc.steps_accepted) + int(nc.steps_rejected)
        records = len(nc.dimensions["time"])
    return int(count_file.read_text()), steps, records


def two_step_hexagon(method, setting):
    """A 4 m hexagon (61 nodes) whose bullets fire at 0.1 s: steps, rejected
    steps and a trigger in 0.15 s, two records."""
    net = pynet.rhombic_net(corners=6, diameter=4.0, grid=0.5, mass=0.02)
    launch = pynet.two_step(10.0, 15.0, 25.0, 1.0, bullet_mass=1.0, cap_mass=1.0)
    return pynet.Case(net, launch, scene="ground", solver=pynet.Solver(method=method, **setting),
                      output=pynet.Output(t_end=0.15, interval=0.15))


@pytest.mark.parametrize("method, coarse, fine", [
    ("dopri5", dict(rtol=1e-4, atol=1e-4), dict(rtol=1e-7, atol=1e-7)),
    ("dop853", dict(rtol=1e-5, atol=1e-5), dict(rtol=1e-8, atol=1e-8)),
    ("rosenbrock", dict(rtol=1e-3, atol=1e-3), dict(rtol=1e-4, atol=1e-4)),
    ("verlet", dict(safety=0.9), dict(safety=0.3)),
])
def test_a_step_allocates_nothing(tmp_path, malloc_counter, method, coarse, fine):
    """Issue 5: no allocation in a step. The same case and records at two
    settings, one taking several times the steps of the other (rejected
    steps and a trigger included): pynet-run makes exactly as many heap
    calls in both, so none of them is made per step."""
    calls_coarse, steps_coarse, records = heap_calls_steps_records(two_step_hexagon(method, coarse), tmp_path,
                                                                   "run_a", malloc_counter, 1)
    calls_fine, steps_fine, _ = heap_calls_steps_records(two_step_hexagon(method, fine), tmp_path, "run_b",
                                                         malloc_counter, 1)
    assert records == 2
    assert steps_fine > 2 * steps_coarse, (steps_coarse, steps_fine)
    assert calls_coarse > 0, "the counter saw no allocation at all: is LD_PRELOAD in effect?"
    assert calls_fine == calls_coarse, (
        f"{method}: {calls_coarse} heap calls in {steps_coarse} steps, {calls_fine} in {steps_fine}")


def test_a_threaded_step_allocates_nothing(tmp_path, malloc_counter):
    """The same on the OpenMP path: a 3025-node net (5940 elements, above
    the RHS's and Verlet's thread thresholds) at 2 threads, Verlet over
    0.002 and 0.006 s (one record each)."""
    net = pynet.square_net(diameter=30.0, grid=0.4, mass=1.0, corner_mass=1.0)
    runs = []
    for name, t_end in (("run_a", 0.002), ("run_b", 0.006)):
        case = pynet.Case(net, scene="ground", solver=pynet.Solver(method="verlet"),
                          output=pynet.Output(t_end=t_end, interval=t_end))
        runs.append(heap_calls_steps_records(case, tmp_path, name, malloc_counter, 2))
    (calls_short, steps_short, _), (calls_long, steps_long, _) = runs
    assert steps_long > 2 * steps_short, (steps_short, steps_long)
    assert calls_long == calls_short, (calls_short, steps_short, calls_long, steps_long)



# =============================================================== 3. determinism
#
# The core is serial (no OpenMP, no threads): the same case and binary must
# give the same bits. Both doors run the same Fortran, compiled with the same
# flags (-ffp-contract=off), so the executable and Python must agree exactly.

def assert_identical_runs(first, second, label):
    values_a, attrs_a, records_a = first
    values_b, attrs_b, records_b = second
    assert sorted(values_a) == sorted(values_b), label
    for name, data in values_a.items():
        np.testing.assert_array_equal(values_b[name], data, err_msg=f"{label}: {name}")
        assert values_b[name].dtype == data.dtype, f"{label}: {name}"
    for key in ("status", "steps_accepted", "steps_rejected", "rhs_evaluations", "t_reached_s", "last_step_s",
                "integrator", "scene"):
        assert attrs_b[key] == attrs_a[key], f"{label}: attribute {key}: {attrs_a[key]} != {attrs_b[key]}"
    strip = lambda text: [line for line in text.splitlines() if not line.strip().startswith("file = ")]
    assert strip(attrs_a["input_namelist"]) == strip(attrs_b["input_namelist"]), label


@pytest.mark.slow
def test_same_results_run_to_run_and_across_doors(deployment, tmp_path):
    folder, nml, _, _, reference = deployment
    again = tmp_path / "again.nc"
    result = subprocess.run([EXE, "-q", "-o", str(again), str(nml)], cwd=folder, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert_identical_runs(reference, load(again), "executable, second run")
    python = tmp_path / "python.nc"
    stats = pynet._core.run_namelist(nml, python, progress=False)
    python_run = load(python)
    assert_identical_runs(reference, python_run, "Python (run_namelist) against the executable")
    assert stats["steps_accepted"] == int(reference[1]["steps_accepted"])
    assert stats["steps_accepted"] == int(reference[0]["steps_accepted"][-1])
    assert reference[1]["status"] == "completed"


def test_same_results_verlet(tmp_path):
    """The fixed-step Verlet integrator, both doors, twice each."""
    case = small_case(solver=pynet.Solver(method="verlet"))
    nml = case.write(tmp_path, "verlet")
    runs = []
    for k in range(2):
        out = tmp_path / f"exe{k}.nc"
        result = subprocess.run([EXE, "-q", "-o", str(out), str(nml)], cwd=tmp_path, capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 0, result.stderr
        runs.append(load(out))
        out = tmp_path / f"python{k}.nc"
        case.run(out).close()
        runs.append(load(out))
    assert runs[0][1]["integrator"] == "verlet"
    for k, run in enumerate(runs[1:], start=1):
        assert_identical_runs(runs[0], run, f"verlet run {k}")


# ====================================================== 4. the namelist round trip
#
# Random valid values (ranges of docs/namelist.md), floats across magnitudes:
# hypothesis draws boundaries, subnormals and values up to 1e300.

from hypothesis import HealthCheck, assume, given, settings, strategies as st  # noqa: E402

HUGE = 1e300
finite = st.floats(min_value=-HUGE, max_value=HUGE, allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=0.0, max_value=HUGE, exclude_min=True)
non_negative = st.floats(min_value=0.0, max_value=HUGE)
open_unit = st.floats(min_value=0.0, max_value=1.0, exclude_min=True, exclude_max=True)
vector = st.tuples(finite, finite, finite)
#: file names: printable characters (test_file_name_with_a_non_printable_character covers the others)
#: of ASCII, Latin-1, Latin Extended, Greek and Cyrillic, but quotes, '/' and backslash (netCDF-C
#: takes it for a path separator), no blank at either end (both readers strip them)
FILE_CHARACTERS = st.characters(min_codepoint=32, max_codepoint=0x4FF, blacklist_characters="'\"/\\",
                                blacklist_categories=("Cc", "Cs"))
file_name = st.text(FILE_CHARACTERS, min_size=1, max_size=30).filter(
    lambda s: s == s.strip() and s.isprintable() and s not in (".", ".."))

scenes = st.builds(pynet.Scene, kind=st.sampled_from(["vacuum", "ground", "orbit"]), gravity=vector,
                   air_density=st.floats(min_value=0.0, max_value=1e4, exclude_max=True), wind=vector,
                   mu=positive, orbit_radius=positive)
#: the largest beta each method's step-size control is stable with (docs/namelist.md)
BETA_LIMIT = {"dopri5": 0.1, "dop853": 0.0625, "rosenbrock": 0.25, "verlet": 0.2}
solvers = st.sampled_from(pynet.case.METHODS).flatmap(lambda method: st.builds(
    pynet.Solver, method=st.just(method), rtol=open_unit, atol=positive, safety=open_unit, fac_min=open_unit,
    fac_max=st.floats(min_value=1.0, max_value=HUGE, exclude_min=True),
    beta=st.floats(min_value=0.0, max_value=BETA_LIMIT[method]), h_init=non_negative, h_max=non_negative,
    max_steps=st.integers(min_value=1, max_value=2**31 - 1), energy_atol=non_negative))
materials = st.builds(pynet.Material, density=positive, modulus=positive, damping_ratio=non_negative,
                      stress_coefficients=st.none() | st.tuples(finite, finite, finite, finite))


@st.composite
def outputs(draw):
    t_end = draw(positive)
    records = draw(st.floats(min_value=1.0, max_value=1e7))
    interval = t_end / records
    assume(0 < interval <= t_end and t_end / interval <= 1e7)
    return pynet.Output(t_end=t_end, interval=interval, write_velocity=draw(st.booleans()),
                        write_tension=draw(st.booleans()), file=draw(file_name), overwrite=draw(st.booleans()))


@st.composite
def meshes_and_triggers(draw, physical=False):
    """A valid random mesh (1-6 nodes, 0-8 elements, optional per-element
    material) and 0-3 triggers. ``physical``: moderate magnitudes and a point
    mass on every node, so that the core can also build the model."""
    value = st.floats(min_value=-1e3, max_value=1e3) if physical else finite
    size = st.floats(min_value=1e-4, max_value=1e2) if physical else positive
    n = draw(st.integers(1, 6))
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    elements = draw(st.lists(st.sampled_from(pairs), max_size=8)) if pairs else []
    m = len(elements)
    # axis components 0 or of magnitude >= 1e-100 (tiny axes: test_tiny_trigger_axis_is_a_direction)
    component = value.filter(lambda v: v == 0 or abs(v) >= 1e-100)
    triggers = tuple(draw(st.lists(st.builds(pynet.Trigger, node=st.integers(0, n - 1), distance=size,
                                             axis=st.tuples(component, component, component).filter(
                                                 lambda a: any(v != 0 for v in a))), max_size=3)))
    hold = draw(st.lists(st.integers(-2, len(triggers)), min_size=n, max_size=n))
    velocity = np.array(draw(st.lists(st.tuples(value, value, value), min_size=n, max_size=n)))
    held = np.array([h not in (0, -2) for h in hold])
    velocity[held] = 0.0
    array = lambda strategy, shape: np.array(draw(st.lists(strategy, min_size=int(np.prod(shape)),
                                                           max_size=int(np.prod(shape))))).reshape(shape)
    optional = lambda strategy, shape: array(strategy, shape) if draw(st.booleans()) else None
    mesh = pynet.Mesh(
        position=array(value, (n, 3)), element_nodes=np.array(elements, dtype=int).reshape(m, 2),
        rest_length=array(size, (m,)), diameter=array(size, (m,)), velocity=velocity,
        point_mass=array(size if physical else non_negative, (n,)),
        drag_area=array(size if physical else non_negative, (n,)),
        hold_group=np.array(hold), release_velocity=array(value, (n, 3)),
        density=optional(size, (m,)), modulus=optional(size, (m,)),
        stress_coefficients=optional(value, (m, 4)), damping_ratio=optional(size if physical else non_negative, (m,)))
    return mesh, triggers


@st.composite
def cases(draw, physical=False):
    mesh, triggers = draw(meshes_and_triggers(physical))
    return pynet.Case(mesh, scene=draw(scenes), material=draw(materials), triggers=triggers,
                      solver=draw(solvers), output=draw(outputs()))


MESH_ARRAYS = ("position", "element_nodes", "rest_length", "diameter", "velocity", "point_mass", "drag_area",
               "hold_group", "release_velocity", "density", "modulus", "stress_coefficients", "damping_ratio")


def effective_coefficients(material):
    """What the core uses: all-zero (or no) coefficients mean linear, c1 = modulus."""
    c = material.coefficients()
    return np.array([material.modulus, 0, 0, 0]) if not np.any(c) else c


PROPERTY_SETTINGS = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                             suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@PROPERTY_SETTINGS
@given(case=cases(), name=file_name)
def test_namelist_round_trip_in_python(case, name):
    """Case.write -> Case.from_namelist gives back every value, exactly."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="pynet-roundtrip-") as folder:
        back = pynet.Case.from_namelist(case.write(folder, name))
        assert back.scene == case.scene
        assert back.solver == case.solver
        assert back.output == case.output
        assert back.triggers == case.triggers
        for key in ("density", "modulus", "damping_ratio"):
            assert getattr(back.material, key) == getattr(case.material, key), key
        np.testing.assert_array_equal(effective_coefficients(back.material), effective_coefficients(case.material))
        for key in MESH_ARRAYS:
            a, b = getattr(case.mesh, key), getattr(back.mesh, key)
            assert (a is None) == (b is None), key
            if a is not None:
                np.testing.assert_array_equal(b, a, err_msg=key)
        # the text itself is stable: writing the case read back gives the same namelist
        assert str(back.to_namelist(f"{name}_mesh.nc")) == str(case.to_namelist(f"{name}_mesh.nc"))


@pytest.mark.parametrize("name", ["run\u00a01.nc", "it's \"one\".nc"], ids=["no-break space", "quotes"])
def test_file_name_with_a_non_printable_character_or_quotes(tmp_path, name):
    """A no-break space (U+00A0, common in pasted text) or quotes in a file
    name: f90nml writes strings with repr(), which once wrote '\\xa0' for it;
    the namelist must carry the name as it is to both readers."""
    case = small_case(output=pynet.Output(t_end=0.02, interval=0.01, file=name))
    nml = case.write(tmp_path, "case")
    assert pynet.Case.from_namelist(nml).output.file == name, nml.read_text().splitlines()[-4]
    result = subprocess.run([EXE, "-q", str(nml)], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert load(tmp_path / name)[1]["status"] == "completed"


def test_file_name_with_a_control_character_is_refused(tmp_path):
    case = small_case(output=pynet.Output(t_end=0.02, interval=0.01, file="run\n1.nc"))
    with pytest.raises(pynet.InputError, match=r"output: file must not contain control characters"):
        case.write(tmp_path, "case")


def test_non_ascii_paths_at_both_doors(tmp_path):
    """'résultat.nc' and a case folder 'cas_é': the executable runs them; the
    Python door must too (or refuse with a clear error)."""
    folder = tmp_path / "cas_é"
    case = small_case(output=pynet.Output(t_end=0.02, interval=0.01))
    nml = case.write(folder, "case")
    result = subprocess.run([EXE, "-q", "-o", "résultat.nc", str(nml)], cwd=folder, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert load(folder / "résultat.nc")[1]["status"] == "completed"
    try:
        case.run(folder / "résultat_python.nc").close()
    except pynet.PynetError:
        pass  # a refusal naming the problem would be acceptable
    except Exception as error:
        raise AssertionError(f"case.run to a non-ASCII path: {type(error).__name__}: {error}") from None
    else:
        assert load(folder / "résultat_python.nc")[1]["status"] == "completed"


@pytest.mark.parametrize("scale", [1e-160, 1e-200])
def test_tiny_trigger_axis_is_a_direction(tmp_path, scale):
    """docs/namelist.md: trigger_axis is a direction, normalised on use, non-zero.
    (scale, 0, 0) must fire the trigger when (1, 0, 0) does (Python accepts both)."""
    mesh = pynet.Mesh(position=[[0, 0, 0], [1, 0, 0]], element_nodes=[[0, 1]], rest_length=[2.0], diameter=[1e-3],
                      velocity=[[1.0, 0, 0], [0, 0, 0]], point_mass=[1.0, 1.0], hold_group=[0, 1],
                      release_velocity=[[0, 0, 0], [0, 1.0, 0]])
    times = []
    for axis in ((1.0, 0.0, 0.0), (scale, 0.0, 0.0)):
        case = pynet.Case(mesh, triggers=(pynet.Trigger(node=0, distance=0.1, axis=axis),),
                          output=pynet.Output(t_end=0.3, interval=0.1))
        with case.run() as ds:
            times.append(float(ds.trigger_time[0]))
    assert times[1] == pytest.approx(times[0], rel=1e-12), times


def _close(a, b):
    a, b = np.atleast_1d(np.asarray(a, dtype=float)), np.atleast_1d(np.asarray(b, dtype=float))
    return a.shape == b.shape and bool(np.all((a == b) | (np.abs(a - b) <= 1e-15 * np.abs(b))))


@PROPERTY_SETTINGS
@given(case=cases(physical=True), name=file_name)
def test_fortran_reads_the_namelist_as_python_wrote_it(case, name):
    """Session(namelist, "") in a clean working folder: the output file is the
    namelist's &output file, and its input_namelist attribute (the core's
    effective namelist) holds every value of the case (reals to 1e-15
    relative); the mesh arrays in the file are those of the mesh file."""
    import tempfile

    import f90nml

    with tempfile.TemporaryDirectory(prefix="pynet-fortran-") as root:
        nml = case.write(Path(root) / "case", name)
        run = Path(root) / "run"
        run.mkdir()
        cwd = os.getcwd()
        os.chdir(run)
        try:
            with pynet.Session(nml, "") as session:
                assert session.n_records >= 2
            out = run / case.output.file
            assert out.is_file(), f"no output file {case.output.file!r} in the working folder: {os.listdir(run)}"
            with netCDF4.Dataset(out) as nc:
                recorded = f90nml.reads(nc.input_namelist)
                static = {key: nc.variables[key][...].filled() for key in nc.variables
                          if key.startswith(("node_", "element_"))}
                position0 = nc.variables["position"][0].filled()
                velocity0 = nc.variables["velocity"][0].filled() if case.output.write_velocity else None
        finally:
            os.chdir(cwd)

    scene, solver, output, material = case.scene, case.solver, case.output, case.material
    assert recorded["scene"]["kind"] == scene.kind
    for key in ("gravity", "air_density", "wind", "mu", "orbit_radius"):
        assert _close(recorded["scene"][key], getattr(scene, key)), (key, recorded["scene"][key], getattr(scene, key))
    assert recorded["mesh"]["file"] == f"{name}_mesh.nc"
    for key in ("density", "modulus", "damping_ratio"):
        assert _close(recorded["tether"][key], getattr(material, key)), key
    assert _close(recorded["tether"]["stress_coefficients"], effective_coefficients(material))
    launch = recorded.get("launch", {})
    if case.triggers:
        assert list(np.atleast_1d(launch["trigger_node"])) == [t.node for t in case.triggers]
        assert _close(launch["trigger_axis"], [a for t in case.triggers for a in t.axis])
        assert _close(launch["trigger_distance"], [t.distance for t in case.triggers])
    else:
        assert not launch.get("trigger_node")
    assert recorded["solver"]["method"] == solver.method
    assert recorded["solver"]["max_steps"] == solver.max_steps
    for key in ("rtol", "atol", "safety", "fac_min", "fac_max", "beta", "h_init", "h_max", "energy_atol"):
        assert _close(recorded["solver"][key], getattr(solver, key)), (key, recorded["solver"][key])
    assert recorded["output"]["file"] == output.file
    for key in ("t_end", "interval"):
        assert _close(recorded["output"][key], getattr(output, key)), key
    for key in ("write_velocity", "write_tension", "overwrite"):
        assert recorded["output"][key] is getattr(output, key), key
    # the mesh as the core read it
    mesh = case.mesh
    np.testing.assert_array_equal(position0, mesh.position)
    if velocity0 is not None:
        np.testing.assert_array_equal(velocity0, mesh.velocity)
    m = mesh.n_element
    element_keys = (("element_node", "element_nodes"), ("element_rest_length", "rest_length"),
                    ("element_diameter", "diameter"))
    for key, attribute in (("node_point_mass", "point_mass"), ("node_drag_area", "drag_area"),
                           ("node_hold_group", "hold_group"), ("node_release_velocity", "release_velocity"),
                           *(element_keys if m else ())):
        expected = getattr(mesh, attribute)
        np.testing.assert_array_equal(static[key].reshape(expected.shape), expected, err_msg=key)
    if m == 0:  # a classic file has no zero-length dimension: no element variables at all
        assert not [key for key in static if key.startswith("element_")], sorted(static)
        return
    for key, attribute, fallback in (("element_density", "density", material.density),
                                     ("element_modulus", "modulus", material.modulus),
                                     ("element_damping_ratio", "damping_ratio", material.damping_ratio)):
        value = getattr(mesh, attribute)
        expected = np.full(m, fallback) if value is None else value
        np.testing.assert_array_equal(static[key].reshape(-1), expected, err_msg=key)
    coefficients = (np.tile(effective_coefficients(material), (m, 1)) if mesh.stress_coefficients is None
                    else mesh.stress_coefficients)
    if mesh.stress_coefficients is None and mesh.modulus is not None and np.array_equal(
            effective_coefficients(material), [material.modulus, 0, 0, 0]):
        coefficients[:, 0] = mesh.modulus  # the linear law of each element's own modulus
    got = static["element_stress_coefficients"].reshape(-1, 4)
    np.testing.assert_array_equal(got, coefficients, err_msg="element_stress_coefficients")


# ==================================================================== 5. progress


def test_python_progress_bar_and_quiet(tmp_path, capsys):
    nml = small_case().write(tmp_path, "case")
    pynet._core.run_namelist(nml, tmp_path / "bar.nc", progress=True)
    captured = capsys.readouterr()
    assert captured.out == ""
    bar = captured.err
    assert "pynet" in bar and "11/11" in bar and "100%" in bar and "record" in bar, bar
    assert re.search(r"t=0\.1 s", bar), bar
    # tqdm redraws in place: several updates, one bar
    assert bar.count("\r") >= 2, repr(bar)
    pynet._core.run_namelist(nml, tmp_path / "quiet.nc", progress=False)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_executable_progress_lines_and_quiet(tmp_path):
    case = small_case()
    nml = case.write(tmp_path, "case")
    # the thread count set for the child: this process's OMP_NUM_THREADS may
    # have been changed since it started (dask's nanny sets it to 1 for workers)
    env = {**os.environ, "OMP_NUM_THREADS": "2"}
    result = subprocess.run([EXE, "-o", "loud.nc", str(nml)], cwd=tmp_path, capture_output=True, text=True,
                            timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    omp = pynet.threads()
    assert lines[0] == (f"pynet-run: {nml} -> loud.nc (9 nodes, 12 elements, 11 records, "
                        f"OpenMP, 2 threads, bind {omp['proc_bind']})")
    progress = [RECORD_LINE.match(line) for line in lines[1:-2]]
    assert all(progress), lines
    # one line per record after record 0 (the header follows record 0)
    assert [int(m.group(2)) for m in progress] == list(range(2, 12))
    assert {int(m.group(3)) for m in progress} == {11}
    assert [float(m.group(1)) for m in progress] == pytest.approx([0.01 * k for k in range(1, 11)])
    eta = [float(m.group(7)) for m in progress]
    elapsed = [float(m.group(6)) for m in progress]
    assert all(e >= 0 for e in eta) and eta[-1] == 0.0
    assert elapsed == sorted(elapsed)
    assert lines[-2] == "pynet-run: completed: loud.nc"
    assert lines[-1].startswith("  steps accepted ")
    quiet = subprocess.run([EXE, "-q", "-o", "quiet.nc", str(nml)], cwd=tmp_path, capture_output=True, text=True,
                           timeout=60)
    assert quiet.returncode == 0
    assert quiet.stdout == "" and quiet.stderr == ""
    assert load(tmp_path / "quiet.nc")[1]["status"] == "completed"


# ======================================================== one-off measurements


def _reference_run(case, prefix, name):
    """A complete run of ``case`` in a fresh folder: (folder, namelist, wall time, records)."""
    import json
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix=prefix))
    nml = case.write(folder, name)
    out = folder / "reference.nc"
    start = time.perf_counter()
    subprocess.run([EXE, "-q", "-o", str(out), str(nml)], cwd=folder, check=True)
    wall = time.perf_counter() - start
    print(json.dumps({"reference_wall_s": wall, "folder": str(folder)}), flush=True)
    return folder, nml, wall, load(out)


def _measure_kills(n, seed=2024):
    """n kills of each signal of the deployment run, at uniform random moments
    over 1.05 x its wall time, plus n kills in its first 60 ms (startup)."""
    import json

    folder, nml, wall, reference = _reference_run(deployment_case(), "pynet-kills-", "deploy")
    rng = np.random.default_rng(seed)
    plans = [(signal.SIGKILL, rng.uniform(0, 1.05 * wall, n)), (signal.SIGINT, rng.uniform(0, 1.05 * wall, n)),
             (signal.SIGKILL, rng.uniform(0, 0.06, n))]
    for plan, (sig, delays) in enumerate(plans):
        outcomes = kill_experiment(folder, nml, reference, sig, delays, prefix=f"plan{plan}",
                                   log=lambda o, s=sig: print(json.dumps({"signal": s.name, **o}), flush=True))
        counts = {}
        for o in outcomes:
            key = f"{o['result']} (exit {o['exit_code']}, status {o['status']})"
            counts[key] = counts.get(key, 0) + 1
        print(json.dumps({"signal": sig.name, "window_s": [float(delays.min()), float(delays.max())],
                          "summary": counts}), flush=True)


def _measure_write_kills(n, seed=2025):
    """n SIGKILLs of a write-bound run (3249 nodes, 201 records of 0.2 MB in
    about half a second): most kills land inside nf90_put_var / nf90_sync."""
    import json

    folder, nml, wall, reference = _reference_run(memory_case(56, 0.4), "pynet-write-kills-", "writes")
    delays = np.random.default_rng(seed).uniform(0, 1.05 * wall, n)
    outcomes = kill_experiment(folder, nml, reference, signal.SIGKILL, delays,
                               log=lambda o: print(json.dumps({"signal": "SIGKILL", **o}), flush=True))
    counts = {}
    for o in outcomes:
        key = f"{o['result']} (exit {o['exit_code']}, status {o['status']})"
        counts[key] = counts.get(key, 0) + 1
    print(json.dumps({"signal": "SIGKILL", "case": "write-bound", "summary": counts}), flush=True)


def _measure_memory():
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="pynet-rss-"))
    rows = [("deployment (331 nodes), t_end 0.6", deployment_case(), None)]
    for cells in (40, 56, 80):
        for t_end in (0.004, 0.1, 0.4, 1.6):
            rows.append((f"{cells}x{cells} cells, t_end {t_end}", memory_case(cells, t_end), None))
    print("| case | nodes | elements | records | file MB | peak RSS MiB |")
    print("|---|---|---|---|---|---|")
    for label, case, _ in rows:
        rss, records, size = peak_rss_kb(case, folder, "m")
        print(f"| {label} | {case.mesh.n_node} | {case.mesh.n_element} | {records} | {size / 1e6:.1f} | "
              f"{rss / 1024:.1f} |", flush=True)


if __name__ == "__main__":
    if sys.argv[1:2] == ["kills"]:
        _measure_kills(int(sys.argv[2]) if len(sys.argv) > 2 else 100)
        _measure_write_kills(int(sys.argv[2]) if len(sys.argv) > 2 else 100)
    elif sys.argv[1:2] == ["write-kills"]:
        _measure_write_kills(int(sys.argv[2]) if len(sys.argv) > 2 else 100)
    elif sys.argv[1:2] == ["memory"]:
        _measure_memory()
    else:
        sys.exit("usage: python3 -P tests/test_reliability.py kills [N] | write-kills [N] | memory")


# ------------------------------------------------------ runs in Python threads

THREADS_CHILD = r"""
import sys, threading
import numpy as np
import pynet
def case():
    mesh = pynet.square_net(diameter=2.0, grid=0.25, mass=0.01, corner_mass=0.1)
    centre = mesh.position[mesh.attributes["centre_node"]]
    velocity = np.zeros_like(mesh.position)
    for corner in mesh.attributes["corner_nodes"]:
        radial = mesh.position[corner] - centre
        velocity[corner] = 5.0 * radial / np.linalg.norm(radial)
    mesh.velocity = velocity
    return pynet.Case(mesh, output=pynet.Output(t_end=0.05, interval=0.002))
n, folder = int(sys.argv[1]), sys.argv[2]
results, errors = [None] * n, []
def work(k):
    try:
        ds = case().run(f"{folder}/thread{k}.nc")
        results[k] = ds.position.values.copy()
        ds.close()
    except BaseException as error:
        errors.append(repr(error))
threads = [threading.Thread(target=work, args=(k,)) for k in range(n)]
for thread in threads:
    thread.start()
for thread in threads:
    thread.join()
serial = case().run().position.values
print("errors:", errors)
print("equal:", sum(r is not None and np.array_equal(r, serial) for r in results), "of", n)
"""


@pytest.mark.slow
@pytest.mark.parametrize("attempt", range(3))
def test_case_runs_in_threads(tmp_path, attempt):
    """Four threads each running Case.run() (in a child, so that a crash fails
    the test): netCDF-C and HDF5 are not thread-safe, and both the extension
    and netCDF4-python release the GIL inside them. Before: SIGSEGV/SIGBUS in
    write_mesh in 5 of 6 tries, and 108 HDF5-DIAG blocks on stderr (netCDF-C
    silences HDF5 only in the thread that first opened a netCDF-4 file). Each
    run's positions must equal a serial run's, to the bit."""
    result = subprocess.run([sys.executable, "-P", "-X", "faulthandler", "-c", THREADS_CHILD, "4", str(tmp_path)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, (result.returncode, result.stderr[-3000:])
    assert "errors: []" in result.stdout and "equal: 4 of 4" in result.stdout, result.stdout
    assert "HDF5-DIAG" not in result.stderr, result.stderr[:2000]


@pytest.mark.slow
def test_sigterm_in_pynet_run_command(deployment, tmp_path):
    """SIGTERM to ``pynet run`` (in-process): as Ctrl-C, the record in progress
    is finished and the file closed as 'interrupted'; exit code 143 (128 + 15,
    what a shell reports for a death by SIGTERM; pynet-run exits with the same).
    Before: Python's default SIGTERM killed it at once, status 'running'."""
    _, nml, _, _, reference = deployment
    out = tmp_path / "term.nc"
    command = [sys.executable, "-P", "-c", "import sys, pynet.cli, pynet._core; print('ready', flush=True); "
               "sys.exit(pynet.cli.main(sys.argv[1:]))", "run", str(nml), "-o", str(out), "-q"]
    process = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    process.stdout.readline()
    time.sleep(0.6)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143, (process.returncode, stderr[-2000:], _status(out))
    assert "interrupted: the output file was closed with every record written so far" in stderr
    check_interrupted_file(out, reference)


# ------------------------------------------------ a write that fails midway

FSIZE_CHILD = r"""
import resource, signal, subprocess, sys
limit, command = int(sys.argv[1]), sys.argv[2:]
def limited():
    # what a full disk does to write(2), without root: EFBIG past the limit
    # (SIGXFSZ ignored, as Python ignores it; pynet-run ignores it too)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
result = subprocess.run(command, preexec_fn=limited, capture_output=True, text=True)
sys.stderr.write(result.stderr)
sys.exit(result.returncode)
"""


@pytest.mark.parametrize("door", ["pynet-run", "pynet run"])
def test_write_failure_closes_the_file_as_failed(deployment, tmp_path, door):
    """A file-size limit of half the finished file (a full disk): exit code 1,
    the message says why, and the file keeps its records with status 'failed'
    and the diagnosis. Before: the status stayed 'running' (netCDF-C could not
    flush the page of the failed record, and the header went down with it)."""
    _, nml, reference_path, _, reference = deployment
    out = tmp_path / "full.nc"
    limit = os.path.getsize(reference_path) // 2
    command = ([EXE, "-q"] if door == "pynet-run" else
               [sys.executable, "-P", "-c", "import sys, pynet.cli; sys.exit(pynet.cli.main(sys.argv[1:]))",
                "run", "-q"]) + [str(nml), "-o", str(out)]
    result = subprocess.run([sys.executable, "-P", "-c", FSIZE_CHILD, str(limit), *command], cwd=tmp_path,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, (result.returncode, result.stderr[-2000:])
    assert "error: output: writing record failed: File too large" in result.stderr, result.stderr[-2000:]
    with netCDF4.Dataset(out) as nc:
        assert nc.status == "failed", nc.status
        assert nc.status_message == "output: writing record failed: File too large"
        synced = len(nc.dimensions["time"])
    assert 1 < synced < len(reference[0]["time"])
    check_partial_file(out, reference, synced, "failed")


# ------------------------------------------------ a close that fails

#: an LD_PRELOAD library that counts a process's write calls to the files
#: whose path contains PYNET_FAIL_PATH and, once PYNET_FAIL_AFTER_WRITES of
#: them went through, fails every further one with ENOSPC (a disk that fills
#: up at that moment). The count goes to PYNET_WRITE_COUNT_FILE at exit.
WRITE_FAILER_SOURCE = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <unistd.h>

static long count = 0, limit = -2;
static const char *part = NULL;

/* 1: this write must fail */
static int fails(int fd) {
    char link[64], target[4096];
    ssize_t n;
    if (limit == -2) {
        const char *text = getenv("PYNET_FAIL_AFTER_WRITES");
        limit = text ? atol(text) : -1;
        part = getenv("PYNET_FAIL_PATH");
    }
    if (fd <= 2 || part == NULL) return 0;
    snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
    n = readlink(link, target, sizeof target - 1);
    if (n < 0) return 0;
    target[n] = 0;
    if (strstr(target, part) == NULL) return 0;
    if (limit >= 0 && count >= limit) {
        errno = ENOSPC;
        return 1;
    }
    count++;
    return 0;
}

ssize_t write(int fd, const void *buf, size_t n) {
    static ssize_t (*real)(int, const void *, size_t);
    if (!real) real = dlsym(RTLD_NEXT, "write");
    if (fails(fd)) return -1;
    return real(fd, buf, n);
}

ssize_t pwrite(int fd, const void *buf, size_t n, off_t offset) {
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real) real = dlsym(RTLD_NEXT, "pwrite");
    if (fails(fd)) return -1;
    return real(fd, buf, n, offset);
}

ssize_t pwrite64(int fd, const void *buf, size_t n, off_t offset) {
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real) real = dlsym(RTLD_NEXT, "pwrite64");
    if (fails(fd)) return -1;
    return real(fd, buf, n, offset);
}

__attribute__((destructor)) static void report(void) {
    const char *path = getenv("PYNET_WRITE_COUNT_FILE");
    FILE *file = path ? fopen(path, "w") : NULL;
    if (file) {
        fprintf(file, "%ld\n", count);
        fclose(file);
    }
}
"""


@pytest.fixture(scope="module")
def write_failer(tmp_path_factory):
    return preload_library(WRITE_FAILER_SOURCE, tmp_path_factory.mktemp("write_failer"), "write_failer")


#: a Session that writes two records and is closed before t_end (api_close)
CLOSE_CHILD = r"""
import sys
import pynet, pynet._core as core
session = core.Session(sys.argv[1], sys.argv[2])
session.advance(1)
try:
    session.close()
except pynet.OutputError as error:
    print(f"OutputError: {error}", file=sys.stderr)
    sys.exit(1)
"""


@pytest.mark.slow
@pytest.mark.parametrize("door", ["pynet-run", "Session.close"])
def test_a_failed_close_is_reported(tmp_path, write_failer, door):
    """The disk fills up as the file is closed (every write call from the
    last one of a clean run on fails): the close's failure is reported, by
    pynet-run with 'error: ...' and exit code 1 at the end of a complete run,
    by Session.close (api_close, a run stopped midway) as OutputError. The
    records synced before the close stay readable. Before: the close's
    statuses were ignored, exit code 0 and no exception, and the file said
    'running'."""
    case = small_case()
    nml = case.write(tmp_path, "case")
    n_records = 11 if door == "pynet-run" else 2
    out = tmp_path / "closing.nc"
    if door == "pynet-run":
        command = [EXE, "-q", "--overwrite", "-o", str(out), str(nml)]
    else:
        command = [sys.executable, "-P", "-c", CLOSE_CHILD, str(nml), str(out)]
    env = {**os.environ, "LD_PRELOAD": str(write_failer), "PYNET_FAIL_PATH": "closing.nc",
           "PYNET_WRITE_COUNT_FILE": str(tmp_path / "count"), "PYTHONDONTWRITEBYTECODE": "1"}
    clean = subprocess.run(command, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert clean.returncode == 0, clean.stderr[-2000:]
    total = int((tmp_path / "count").read_text())
    with netCDF4.Dataset(out) as nc:
        clean_status = nc.status
    assert clean_status == ("completed" if door == "pynet-run" else "interrupted"), clean_status
    out.unlink()
    # the last write call of the clean run belongs to the close: the records were synced before it
    env["PYNET_FAIL_AFTER_WRITES"] = str(total - 1)
    result = subprocess.run(command, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, (result.returncode, result.stderr[-2000:])
    expected = f"output: closing '{out}' failed: No space left on device"
    prefix = "error: " if door == "pynet-run" else "OutputError: "
    assert prefix + expected in result.stderr, result.stderr[-2000:]
    with netCDF4.Dataset(out) as nc:
        assert len(nc.dimensions["time"]) == n_records
        times = nc["time"][:]
        assert np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)


# -------------------------------------------- two runs claiming one new name

def test_two_runs_on_one_new_name_one_wins(tmp_path):
    """Two different cases started together on one new output name, without
    overwrite: exactly one writes it, the other fails with 'exists' and leaves
    it alone. Before: both exited 0 in 4 of 5 tries (check, then rename), and
    the file held whichever finished last."""
    a = small_case().write(tmp_path, "a")
    b = small_case(solver=pynet.Solver(rtol=1e-7, atol=1e-7)).write(tmp_path, "b")
    outcomes = []
    for attempt in range(5):
        out = tmp_path / f"shared{attempt}.nc"
        runs = [subprocess.Popen([EXE, "-q", "-o", str(out), str(nml)], cwd=tmp_path, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for nml in (a, b)]
        results = [(run.wait(timeout=120), run.stderr.read()) for run in runs]
        for run in runs:
            run.stdout.close()
            run.stderr.close()
        codes = sorted(code for code, _ in results)
        outcomes.append(codes)
        assert codes == [0, 1], (attempt, results)
        winner = [nml for nml, (code, _) in zip((a, b), results) if code == 0][0]
        loser_message = [message for code, message in results if code == 1][0]
        assert "exists" in loser_message and "overwrite" in loser_message, loser_message
        with netCDF4.Dataset(out) as nc:
            assert nc.status == "completed"
            assert nc.mesh_file == f"{winner.stem}_mesh.nc", (nc.mesh_file, winner)  # the winner's own result
        assert not list(tmp_path.glob(f"shared{attempt}.nc.partial-*"))
    print("exit codes per try:", outcomes)
