"""What a sweep does to its --out folder: one sweep at a time (a lock a dead
process does not hold), nothing touched before the sweep starts, --resume
only for the same sweep, a journal checked line by line, a scheduler that
does not answer, a run that kills its worker, the worker's private folder,
grid points from the index, and a full disk."""
import json
import os
import signal
import subprocess
import threading
import time
from http.server import HTTPServer, SimpleHTTPRequestHandler
from pathlib import Path

import pytest

from cosim.sweeps import execution as sweep_execution
from cosim.sweeps import draws as sweep_spec
from cosim.sweeps import worker as sweep_worker
from helpers import DATA, build_test_fmu
from helpers import CHECKOUT_ENV, SWEEP
from test_sweep import ROOT, SPEC, N_RUNS, sweep, table

#: the sweep of test_sweep.py, shortened
SHORT = [*SPEC[:4], "0.1", *SPEC[5:]]


@pytest.fixture(scope="module")
def finished(fmu_dir, tmp_path_factory):
    """A finished sweep, and its files' bytes."""
    out = tmp_path_factory.mktemp("finished")
    done = sweep(*SHORT, "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    return out, {name: (out / name).read_bytes() for name in ("runs.csv", "journal.jsonl", "sweep.json")}


def copy_of(finished, tmp_path):
    out, files = finished
    target = tmp_path / "copy"
    target.mkdir()
    for name, data in files.items():
        (target / name).write_bytes(data)
    return target


def unchanged(folder, files):
    return all((folder / name).read_bytes() == data for name, data in files.items())


def test_a_second_sweep_on_the_same_folder_is_refused_at_once(fmu_dir, tmp_path):
    out = tmp_path / "shared"
    # long enough to be running when the second starts; stopped with Ctrl-C after it
    first = subprocess.Popen([*SWEEP, "case1", "--runs", "400", "--stop-time", "30", "--vary",
                              "plant.m_l=uniform:0.3:0.7", "--workers", "1", "--fmus", str(fmu_dir), "--out",
                              str(out), "--no-progress", "--no-plot"], env=CHECKOUT_ENV, cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(600):
            if (out / "journal.jsonl").exists():
                break
            time.sleep(0.05)
        started = time.perf_counter()
        second = sweep(*SHORT, "--seed", "8", "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=out)
        assert time.perf_counter() - started < 30
        assert second.returncode == 2, second.stderr[-3000:]
        assert f"--out {out}: another sweep is writing into it (PID {first.pid} on" in second.stderr
        assert "Traceback" not in second.stderr
        for _ in range(1200):  # a row or more before the Ctrl-C
            if (out / "journal.jsonl").read_text().count("\n") >= 1:
                break
            time.sleep(0.05)
    finally:
        first.send_signal(signal.SIGINT)
        _, stderr = first.communicate(timeout=300)
    assert first.returncode == 1, stderr[-3000:]  # interrupted: the first sweep's own status
    header, rows, _ = table(out)
    indices = [int(r[0]) for r in rows]
    assert indices and indices == sorted(indices) and all(len(r) == len(header) for r in rows)
    assert json.loads((out / "sweep.json").read_text())["seed"] == 0  # the first sweep's, not the second's


def test_a_dead_sweeps_lock_does_not_block(fmu_dir, tmp_path):
    """A lock file whose process is gone (here: never was) is taken over."""
    out = tmp_path / "stale"
    out.mkdir()
    (out / ".sweep.lock").write_text("PID 999999 on elsewhere\n")
    done = sweep(*SHORT, "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    assert len(table(out)[1]) == N_RUNS


def test_a_folder_that_holds_a_sweep_needs_resume_or_overwrite(finished, fmu_dir, tmp_path):
    out = copy_of(finished, tmp_path)
    done = sweep(*SHORT, "--seed", "3", "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 2
    assert f"--out {out} holds a sweep (sweep.json, journal.jsonl, runs.csv): --resume" in done.stderr
    assert unchanged(out, finished[1])
    done = sweep(*SHORT, "--seed", "3", "--workers", 1, "--no-plot", "--overwrite", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads((out / "sweep.json").read_text())["seed"] == 3
    assert table(out)[2] != table(finished[0])[2]  # other seeds, other runs


def test_nothing_is_touched_when_the_scheduler_cannot_be_reached(finished, fmu_dir, tmp_path):
    out = copy_of(finished, tmp_path)
    done = sweep(*SHORT, "--overwrite", "--scheduler", "127.0.0.1:1", "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 2
    assert "--scheduler 127.0.0.1:1: cannot connect" in done.stderr
    assert unchanged(out, finished[1])


def test_resume_needs_the_sweeps_definition_and_the_same_command(finished, fmu_dir, tmp_path):
    out = copy_of(finished, tmp_path)
    done = sweep(*SHORT, "--seed", "3", "--workers", 1, "--resume", "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 2
    assert "describes another sweep: --seed: 7 in the folder, 3 in this sweep" in done.stderr
    (out / "sweep.json").unlink()
    done = sweep(*SHORT, "--workers", 1, "--resume", "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 2
    assert f"--resume: {out} holds no sweep.json" in done.stderr
    assert unchanged(out, {k: v for k, v in finished[1].items() if k != "sweep.json"})


def test_a_truncated_last_journal_line_is_done_again(finished, fmu_dir, tmp_path):
    out = copy_of(finished, tmp_path)
    journal = (out / "journal.jsonl").read_bytes()
    cut = journal.rstrip(b"\n").rfind(b"\n") + 1  # the last line's start
    (out / "journal.jsonl").write_bytes(journal[:cut + 20])  # a crash in the middle of the last line
    done = sweep(*SHORT, "--workers", 1, "--resume", "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    assert table(out)[2] == table(finished[0])[2]
    assert len((out / "journal.jsonl").read_text().splitlines()) == N_RUNS


@pytest.mark.parametrize("line, words", [
    (b'{"index": 3, "cells": [', "line 2: not a JSON record"),
    (b'{"index": 99, "cells": []}', "line 2: run 99 is not a run of this sweep (0 to 9)"),
    (b'{"index": "4", "cells": []}', "line 2: the index '4' is not a whole number"),
    (b'{"index": true, "cells": []}', "line 2: the index True is not a whole number"),
    (b'{"index": 4, "cells": ["4"]}', "line 2: run 4's row is not"),
])
def test_a_bad_journal_line_is_refused_with_its_number(finished, fmu_dir, tmp_path, line, words):
    out = copy_of(finished, tmp_path)
    lines = (out / "journal.jsonl").read_bytes().splitlines(keepends=True)
    lines[1] = line + b"\n"
    (out / "journal.jsonl").write_bytes(b"".join(lines))
    before = (out / "journal.jsonl").read_bytes()
    done = sweep(*SHORT, "--workers", 1, "--resume", "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 2, done.stderr[-3000:]
    assert f"{out / 'journal.jsonl'}, {words}" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
    assert (out / "journal.jsonl").read_bytes() == before


def test_a_server_that_is_not_a_scheduler_times_out_with_a_message(fmu_dir, tmp_path):
    server = HTTPServer(("127.0.0.1", 0), SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        started = time.perf_counter()
        done = sweep(*SHORT, "--scheduler", address, "--connect-timeout", "2", "--no-plot", fmu_dir=fmu_dir,
                     out=tmp_path / "o", timeout=120)
        took = time.perf_counter() - started
    finally:
        server.shutdown()
    assert done.returncode == 2
    assert f"--scheduler {address}: something listens there but sent nothing in 2 s: not a Dask scheduler" \
        in done.stderr
    assert took < 60
    # nothing written but the folder's lock (kept: removing a lock file races with the next sweep's open)
    assert not (tmp_path / "o").exists() or [p.name for p in (tmp_path / "o").iterdir()] in ([], [".sweep.lock"])


def test_the_connect_timeout_has_a_documented_default():
    parser_help = subprocess.run([*SWEEP, "--help"], capture_output=True, text=True, env=CHECKOUT_ENV).stdout
    assert f"(default {sweep_execution.CONNECT_TIMEOUT:g} s)" in " ".join(parser_help.split())
    assert sweep_execution.CONNECT_TIMEOUT == 30.0


def test_a_run_that_kills_its_worker_is_a_failed_row_and_the_rest_complete(fmu_dir, tmp_path):
    """32 grid points on one worker (batches of 4): the run with doom = 31
    aborts its process every time; it becomes a failed row after 3 deaths
    (WORKER_DEATHS), and the other 31 runs, the ones lost with it included,
    are complete."""
    killer = build_test_fmu(DATA / "abort_controller" / "AbortController.py", tmp_path)
    done = sweep("case1", "--stop-time", "0.1", "--vary", "controller.doom=grid:0:31:32", "--swap",
                 f"controller={killer}", "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "o",
                 timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    header, rows, _ = table(tmp_path / "o")
    assert [int(r[0]) for r in rows] == list(range(32))
    errors = {int(r[0]): r[-1] for r in rows}
    assert errors[31] == "the worker process died running it, 3 times"
    assert all(errors[i] == "" for i in range(31))


def test_a_workers_fmu_folder_is_private_and_not_a_predictable_name(tmp_path, monkeypatch):
    """A symlink planted at the old predictable name is not followed."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(sweep_worker, "_FILES", {})
    monkeypatch.setattr(sweep_worker, "_WORKER_FOLDER", [])
    victim = tmp_path / "victim"
    victim.mkdir()
    (tmp_path / f"cosim_sweep_{os.getpid()}").symlink_to(victim)
    path = sweep_worker._fmu_file("ab" * 32, b"fmu bytes")
    assert path.read_bytes() == b"fmu bytes"
    assert path.parent.parent == tmp_path and path.parent.name != f"cosim_sweep_{os.getpid()}"
    assert (path.parent.stat().st_mode & 0o777) == 0o700
    assert list(victim.iterdir()) == []


def test_a_runs_grid_point_comes_from_its_index():
    """A 10^7-point grid: a run's values cost microseconds, not the grid's
    list, and equal the list's points."""
    grid = sweep_spec.check_vary(*sweep_spec.parse_vary("plant.phi_l_0=grid:-0.5:0.5:10000000"), "--vary")
    small = sweep_spec.check_vary(*sweep_spec.parse_vary("plant.m_l=grid:0.3:0.7:5"), "--vary")
    runs = sweep_spec.Sweep([grid, small], 0, 1, [])
    started = time.perf_counter()
    values = [runs.values(i) for i in (0, 7, 49_999_999)]
    assert time.perf_counter() - started < 0.05
    assert values[0] == {"plant.phi_l_0": -0.5, "plant.m_l": 0.3}
    assert values[1] == {"plant.phi_l_0": -0.5 + 1.0 * 1 / 9_999_999, "plant.m_l": small.values[2]}
    assert values[2] == {"plant.phi_l_0": 0.5, "plant.m_l": 0.7}
    assert [small.point(i) for i in range(5)] == [0.3 + (0.7 - 0.3) * i / 4 for i in range(5)]
