"""Sweeps given what a careless user or a hostile folder gives them: options
out of range, --resume over files that are not the sweep's (nested, a list,
a folder, a FIFO, a forged row), runs that kill their worker or all fail,
Ctrl-C in the first seconds and while the summary prints or the figure is
drawn, a sweep of payloads that fall, and another cluster's dashboard port.

Each sweep is 2-4 runs of a short stop time."""
import json
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from cosim.cases import GENERIC_POSITION_BOUND
from cosim.sweeps import cli as sweep_cli
from cosim.sweeps import execution as sweep_execution
from cosim.sweeps.plan import MAX_CONNECT_TIMEOUT
from helpers import CHECKOUT_ENV, DATA, SWEEP, build_test_fmu
from test_sweep import ROOT, sweep, table

#: four short runs, the payload mass drawn
SMALL = ["case1", "--runs", "4", "--stop-time", "0.1", "--seed", "5", "--vary", "plant.m_l=uniform:0.3:0.7"]


def one_error_line(done):
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, done.stderr[-3000:]
    return errors[0]


@pytest.fixture(scope="module")
def finished(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    done = sweep(*SMALL, "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    return out, {name: (out / name).read_bytes() for name in ("runs.csv", "journal.jsonl", "sweep.json")}


def copy_of(finished, tmp_path):
    out, files = finished
    target = tmp_path / "copy"
    target.mkdir()
    for name, data in files.items():
        (target / name).write_bytes(data)
    return target


# -- options refused before any worker starts -------------------------------------------

@pytest.mark.parametrize("args, words", [
    (["--seed", "-1"], "--seed must be a whole number >= 0 (numpy's SeedSequence), got -1"),
    (["--connect-timeout", "1e12"], f"--connect-timeout must be a number of seconds > 0 and at most "
                                    f"{MAX_CONNECT_TIMEOUT:g}, got 1000000000000.0"),
    (["--connect-timeout", "nan"], "--connect-timeout must be a number of seconds > 0"),
    (["--vary", "plant.m_l=grid:0.3:0.7:1000000000000000000000"],
     "1000000000000000000000 points from 0.3 to 0.7 are closer than a double can tell apart there"),
    (["--vary", "plant.m_l=grid:0.3:0.3:2"], "2 points from 0.3 to 0.3 are closer than a double"),
    (["--vary", "plant.m_l=grid:0.3:inf:2"], "the numbers must be finite"),
])
def test_an_option_out_of_range_exits_2_before_any_worker_starts(fmu_dir, tmp_path, capsys, monkeypatch, args,
                                                                 words):
    def no_cluster(*_):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep_execution, "start_client", no_cluster)
    out = tmp_path / "out"
    status = sweep_cli.main(["case1", "--stop-time", "0.1", *args, "--fmus", str(fmu_dir), "--out", str(out),
                             "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("error:") == 1 and words in err, err
    assert "Traceback" not in err and not out.exists()


def test_a_grid_as_fine_as_doubles_allow_is_accepted():
    from cosim.sweeps.draws import check_vary, parse_vary

    a, b = 0.5, 0.5 + 4 * 2.0 ** -53  # five consecutive doubles
    grid = check_vary(*parse_vary(f"plant.m_l=grid:{a!r}:{b!r}:5"), "--vary")
    assert len(set(grid.values)) == 5


def test_a_wind_direction_beyond_a_turn_fails_every_run_and_the_sweep(fmu_dir, tmp_path):
    """The wind refuses the value at initialization (its declared range):
    each run is a failed row with the wind's message, and a sweep whose every
    run failed exits 1 with the first one's reason."""
    import math

    done = sweep("case5", "--runs", "2", "--stop-time", "0.1", "--set", "wind.mean_direction=1e300", "--workers", 1,
                 "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "o")
    assert done.returncode == 1, done.stderr[-3000:]
    refused = (f"mean_direction = 1e+300 rad is outside the range the model is valid in, "
               f"[{-2 * math.pi!r}, {2 * math.pi!r}] rad")
    assert all(refused in row[-1] for row in table(tmp_path / "o")[1])
    line = one_error_line(done)
    assert line.startswith("error: every run failed (run 0: wind failed during initialization") and refused in line


def test_more_workers_than_cpus_are_capped_with_a_note(fmu_dir, tmp_path):
    cpus = os.cpu_count()
    assert sweep_execution.local_workers(None) == cpus and sweep_execution.local_workers(1) == 1
    started = time.perf_counter()
    done = sweep(*SMALL, "--workers", 10000, "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "o", timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (f"note: --workers 10000: this machine has {cpus} CPUs; the local cluster starts {cpus} workers"
            in done.stderr)
    assert time.perf_counter() - started < 120
    assert len(table(tmp_path / "o")[1]) == 4


# -- --resume over files that are not the sweep's --------------------------------------------

def nested(depth):
    return "[" * depth + "]" * depth


@pytest.mark.parametrize("name, make, words", [
    ("journal.jsonl", lambda p: p.write_text(nested(100_000) + "\n"), "line 1: not a JSON record (nested too deeply)"),
    ("sweep.json", lambda p: p.write_text(nested(100_000)), "cannot be read (nested too deeply)"),
    ("sweep.json", lambda p: p.write_text("[1, 2]"), "holds a JSON list, not a sweep's definition"),
    ("journal.jsonl", lambda p: p.mkdir(), "is a folder, not a file the sweep wrote"),
    (".sweep.lock", lambda p: p.mkdir(), ".sweep.lock is a folder"),
    ("journal.jsonl", lambda p: os.mkfifo(p), "is a FIFO, not a file the sweep wrote"),
])
def test_resume_over_a_file_that_is_not_the_sweeps_is_one_error_line(finished, fmu_dir, tmp_path, name, make,
                                                                     words):
    out = copy_of(finished, tmp_path)
    path = out / name
    if path.exists():
        path.unlink()
    make(path)
    done = sweep(*SMALL, "--workers", 1, "--resume", "--no-plot", fmu_dir=fmu_dir, out=out, timeout=120)
    assert done.returncode == 2, done.stderr[-3000:]
    line = one_error_line(done)
    assert words in line and str(path) in line, line
    assert (out / "runs.csv").read_bytes() == finished[1]["runs.csv"]  # nothing touched


def test_resume_does_again_a_row_whose_values_are_not_the_sweeps(finished, fmu_dir, tmp_path):
    """A journal row of run 2 with another payload mass and metrics that meet
    every bound: refused with a note, run 2 done again; the table is the
    uninterrupted sweep's."""
    out = copy_of(finished, tmp_path)
    lines = (out / "journal.jsonl").read_text().splitlines()
    record = json.loads(lines[2])
    assert record["index"] == 2
    header, _, _ = table(finished[0])
    record["cells"][header.index("plant.m_l")] = "0.5"
    lines[2] = json.dumps(record)
    (out / "journal.jsonl").write_text("\n".join(lines) + "\n")
    done = sweep(*SMALL, "--workers", 1, "--resume", "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (f"note: --resume: {out / 'journal.jsonl'} holds rows of run 2 whose values are not this sweep's for "
            "that run: done again") in done.stderr
    assert table(out)[2] == table(finished[0])[2]


# -- runs that kill their worker, sweeps whose every run fails --------------------------------

def test_runs_that_kill_their_worker_are_failed_rows_and_a_sweep_of_only_failures_exits_1(fmu_dir, tmp_path):
    killer = build_test_fmu(DATA / "abort_controller" / "AbortController.py", tmp_path)
    done = sweep("case1", "--stop-time", "0.1", "--vary", "controller.doom=grid:31:32:2", "--swap",
                 f"controller={killer}", "--workers", 2, "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "o",
                 timeout=600)
    assert done.returncode == 1, done.stderr[-3000:]
    header, rows, _ = table(tmp_path / "o")
    assert [r[0] for r in rows] == ["0", "1"]
    assert all(r[-1] == "the worker process died running it, 3 times" for r in rows)
    assert one_error_line(done) == "error: every run failed (run 0: the worker process died running it, 3 times)"
    assert "distributed" not in done.stderr  # Dask's own log lines are not the user's


def test_a_sweep_with_one_run_that_works_exits_0(fmu_dir, tmp_path):
    killer = build_test_fmu(DATA / "abort_controller" / "AbortController.py", tmp_path)
    done = sweep("case1", "--stop-time", "0.1", "--vary", "controller.doom=grid:30:31:2", "--swap",
                 f"controller={killer}", "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "o",
                 timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    errors = [r[-1] for r in table(tmp_path / "o")[1]]
    assert errors == ["", "the worker process died running it, 3 times"]


def test_the_generic_metrics_of_payloads_that_fall_do_not_meet_every_bound(fmu_dir, tmp_path):
    """Two runs with a 1000 kg payload (the quad falls): the position error
    is far beyond the generic bound in both rows, so 0 of 2 meet every bound."""
    done = sweep("case1", "--runs", "2", "--stop-time", "5", "--set", "plant.m_l=1000", "--workers", 1,
                 "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "o")
    assert done.returncode == 0, done.stderr[-3000:]
    header, rows, _ = table(tmp_path / "o")
    errors = [float(r[header.index("peak |p_Q - p_d|")]) for r in rows]
    assert all(e > GENERIC_POSITION_BOUND for e in errors)
    assert all(r[header.index("ok: peak |p_Q - p_d|")] == "false" and r[header.index("all ok")] == "false"
               for r in rows)
    assert "meet every bound: 0/2 (0.0 %)" in done.stdout


# -- Ctrl-C --------------------------------------------------------------------------------

@pytest.mark.parametrize("delay", [0.5, 1.5, 2.5, 3.5])
def test_ctrl_c_in_the_first_seconds_is_honoured(fmu_dir, tmp_path, delay):
    """SIGINT to the process group, as a terminal sends it, while the modules
    import and the cluster starts: never lost, one line, status 130 before
    sweep.json (nothing ran) or 1 after (the runs done are kept).  The sweep
    is long enough (200 runs of 100 s: a minute or more on one worker) that
    no signal comes after its end, on a quiet machine too."""
    out = tmp_path / "o"
    sweeping = subprocess.Popen([*SWEEP, "case1", "--runs", "200", "--stop-time", "100", "--workers", "1",
                                 "--no-progress", "--no-plot", "--fmus", str(fmu_dir), "--out", str(out)],
                                env=CHECKOUT_ENV, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
    time.sleep(delay)
    os.killpg(sweeping.pid, signal.SIGINT)
    _, stderr = sweeping.communicate(timeout=120)
    assert stderr.strip(), f"status {sweeping.returncode} and nothing on stderr"
    last = stderr.strip().splitlines()[-1]
    if sweeping.returncode == 130:
        assert last == "interrupted before the sweep started", stderr[-3000:]
        assert not (out / "sweep.json").exists()
    else:
        assert sweeping.returncode == 1, stderr[-3000:]
        assert "interrupted:" in last and "--resume" in last, stderr[-3000:]


@pytest.mark.parametrize("when", ["summary", "figure"])
def test_ctrl_c_while_the_summary_prints_or_the_figure_is_drawn_writes_the_figure(finished, fmu_dir, tmp_path,
                                                                                when, monkeypatch, capsys):
    """The sweep is complete: the Ctrl-C takes effect once the summary is
    printed and sweep.png written; one line says so, status 1, no traceback."""
    from quadpayload_util import interrupt
    from cosim.sweeps import report

    out = copy_of(finished, tmp_path)
    if when == "figure":
        real = report.plot

        def plot(*args):
            os.kill(os.getpid(), signal.SIGINT)
            return real(*args)

        monkeypatch.setattr(report, "plot", plot)
    else:
        def printing(*args, **kwargs):
            if args and str(args[0]).startswith("Case 1"):
                os.kill(os.getpid(), signal.SIGINT)
            print(*args, **kwargs)

        monkeypatch.setattr(sweep_cli, "print", printing, raising=False)
    monkeypatch.setattr(interrupt, "_STATE", interrupt._State())
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        status = sweep_cli.main([*SMALL, "--workers", "1", "--resume", "--no-progress", "--fmus", str(fmu_dir),
                                 "--out", str(out)])
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capsys.readouterr().err
    assert status == 1, err
    assert f"interrupted: {out / 'runs.csv'} holds 4 of 4 runs" in err and "Traceback" not in err
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- another cluster's dashboard -----------------------------------------------------------

def test_another_clusters_dashboard_port_is_not_the_users_concern(fmu_dir, tmp_path):
    taken = socket.socket()
    try:
        try:
            taken.bind(("", 8787))
            taken.listen()
        except OSError:
            pass  # in use already: the same situation
        done = sweep(*SMALL[:2], "1", *SMALL[3:], "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "o")
    finally:
        taken.close()
    assert done.returncode == 0, done.stderr[-3000:]
    assert "8787" not in done.stderr and "already in use" not in done.stderr, done.stderr
