"""Ctrl-C in the first seconds of a sweep, under each way in: ``python
cosim/sweep.py``, the ``quadpayload sweep`` console script and
``cosim.sweep()`` from a script of the user's own.

Each test starts the sweep in a process group of its own and sends SIGINT
to the group, as a terminal's Ctrl-C does, at one of three moments: while
the modules import (numpy is loading), as soon as the local cluster has started its first
process, and once a run is in the journal.  Never lost: the sweep stops
(status 130 and "interrupted before the sweep started", no sweep.json,
before the sweep began; status 1 and the ``--resume`` line after, runs.csv
holding whole rows of the runs done), the worker processes are gone, no
traceback.  The sweep (3 runs of 100 s on one worker, a few seconds) is
long enough that a lost Ctrl-C shows as a sweep that ran to its end with
status 0."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from helpers import CHECKOUT_ENV

ROOT = Path(__file__).resolve().parents[2]
RUNS, STOP_TIME = 3, 100.0

#: the script pip writes for the console script ``quadpayload`` (cosim.cli:main)
CONSOLE_SCRIPT = """import re
import sys
from cosim.cli import main
if __name__ == '__main__':
    sys.argv[0] = re.sub(r'(-script\\.pyw|\\.exe)?$', '', sys.argv[0])
    sys.exit(main())
"""

#: a user's script: cosim.sweep() under its own __main__ (status 130 on the KeyboardInterrupt, its folder said)
USER_SCRIPT = """import sys

import cosim

if __name__ == "__main__":
    try:
        cosim.sweep("case1", vary={}, runs=int(sys.argv[3]), stop_time=float(sys.argv[4]), workers=1,
                    fmus=sys.argv[1], out=sys.argv[2], plot=False)
    except KeyboardInterrupt as error:
        print(f"KeyboardInterrupt, folder {getattr(error, 'folder', None)}", file=sys.stderr)
        sys.exit(130)
"""


def command(entry, fmu_dir, out, where):
    options = ["case1", "--runs", str(RUNS), "--stop-time", str(STOP_TIME), "--workers", "1", "--no-progress",
               "--no-plot", "--fmus", str(fmu_dir), "--out", str(out)]
    if entry == "script":
        return [sys.executable, str(ROOT / "cosim" / "sweep.py"), *options]
    if entry == "quadpayload":
        script = where / "quadpayload"
        script.write_text(CONSOLE_SCRIPT)
        return [sys.executable, str(script), "sweep", *options]
    script = where / "my_sweep.py"
    script.write_text(USER_SCRIPT)
    return [sys.executable, str(script), str(fmu_dir), str(out), str(RUNS), str(STOP_TIME)]


def wait_for(moment, child, out):
    """Until ``moment``: numpy loading (the imports; earlier the interpreter
    is still in its own start, where a Ctrl-C is Python's), the cluster's
    first process started, or a run in the journal; False if the sweep
    ended first."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and child.poll() is None:
        if moment == "imports":
            try:
                if "_multiarray_umath" in Path(f"/proc/{child.pid}/maps").read_text():
                    return True
            except OSError:
                return False
        elif moment == "cluster starting":
            try:
                if psutil.Process(child.pid).children():
                    return True
            except psutil.NoSuchProcess:
                return False
        elif (out / "journal.jsonl").exists() and (out / "journal.jsonl").read_text().count("\n") >= 1:
            return True
        time.sleep(0.005)
    return False


@pytest.mark.parametrize("moment", ["imports", "cluster starting", "a run done"])
@pytest.mark.parametrize("entry", ["script", "quadpayload", "api"])
def test_ctrl_c_early_in_a_sweep_stops_it_under_every_entry(fmu_dir, tmp_path, entry, moment):
    out = tmp_path / "out"
    # SIGINT's default disposition, as under a terminal: a background job of a
    # non-interactive shell (pytest started so) has it ignored, and passes that on
    child = subprocess.Popen(command(entry, fmu_dir, out, tmp_path), cwd=str(tmp_path), env=CHECKOUT_ENV,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        reached = wait_for(moment, child, out)
        processes = psutil.Process(child.pid).children(recursive=True) if child.poll() is None else []
        os.killpg(child.pid, signal.SIGINT)
        _, stderr = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            child.communicate()
    assert reached, f"the sweep ended (status {child.returncode}) before the moment {moment!r}: {stderr[-2000:]}"
    assert child.returncode != 0, f"the Ctrl-C was lost: the sweep ran to its end\n{stderr[-2000:]}"
    assert "Traceback" not in stderr, stderr[-3000:]
    last = stderr.strip().splitlines()[-1]
    if (out / "sweep.json").exists():  # the sweep had begun: the runs done are kept
        assert moment != "imports", stderr[-2000:]
        if entry == "api":
            assert child.returncode == 130 and last == f"KeyboardInterrupt, folder {out}", stderr[-2000:]
        else:
            assert child.returncode == 1, stderr[-2000:]
            assert last == (f"interrupted: {out / 'runs.csv'} holds the completed runs; the same command with "
                            "--resume does the rest"), stderr[-2000:]
        with open(out / "runs.csv", newline="") as f:
            header, *rows = list(csv.reader(f))
        assert len(rows) < RUNS and all(len(row) == len(header) for row in rows), rows
        assert [int(row[0]) for row in rows] == sorted(int(row[0]) for row in rows)
    else:  # before the sweep began: nothing ran
        assert moment != "a run done", stderr[-2000:]
        assert child.returncode == 130, stderr[-2000:]
        assert last == ("KeyboardInterrupt, folder None" if entry == "api" else
                        "interrupted before the sweep started"), stderr[-2000:]
        assert not (out / "runs.csv").exists()
    # the workers (and the cluster's other processes) went with the sweep
    gone, alive = psutil.wait_procs(processes, timeout=30)
    assert not alive, alive
