"""Sweeps on Dask distributed (cosim/sweep.py): the table against the same
runs done one by one through run.py, determinism over worker counts and
clusters, a worker killed mid-sweep, an interrupted sweep resumed, and every
bad specification refused before any worker starts.

Short runs (0.5 s simulated) and few of them keep this quick."""
import csv
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.cases import GENERIC_METRICS, evaluate
from cosim.results import read_csv
from cosim.sweeps import cli as sweep_cli
from cosim.sweeps import execution as sweep_execution
from helpers import CHECKOUT_ENV, SWEEP, run_case

ROOT = Path(__file__).resolve().parents[2]
#: 2 grid points x 5 random runs; m_l drawn, the cable length chosen, noise seeds derived
SPEC = ["case1", "--runs", "5", "--stop-time", "0.5", "--seed", "7", "--vary", "plant.m_l=uniform:0.3:0.7",
        "--vary", "plant.l=choice:0.5,0.75,1.0", "--vary", "plant.phi_l_0=grid:0.2:0.5:2"]
N_RUNS = 10
#: the children (workers, scheduler) import this checkout, not the installed copy


def sweep(*args, fmu_dir, out, timeout=300, **popen):
    return subprocess.run([*SWEEP, *map(str, args), "--fmus", str(fmu_dir), "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=timeout, env=CHECKOUT_ENV, cwd=ROOT, **popen)


def table(out):
    """runs.csv as (header, rows), and the rows without the wall-time column."""
    with open(Path(out) / "runs.csv", newline="") as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall time s")
    return rows[0], rows[1:], [r[:wall] + r[wall + 1:] for r in rows[1:]]


@pytest.fixture(scope="module")
def reference(fmu_dir, tmp_path_factory):
    """The sweep on a local cluster of 2 workers, with the series saved."""
    out = tmp_path_factory.mktemp("sweep_reference")
    done = sweep(*SPEC, "--workers", 2, "--save-series", "--record", "plant.x_Q,plant.phi_l", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    return out, done.stdout


def test_the_table_has_a_row_per_run_with_the_case_metrics(reference):
    out, stdout = reference
    header, rows, _ = table(out)
    labels = [m.label for m in GENERIC_METRICS]  # a shortened run is judged by the generic metrics
    assert header == (["index", "plant.m_l", "plant.l", "plant.phi_l_0", "plant.noise_seed"] + labels
                      + [f"ok: {m.label}" for m in GENERIC_METRICS if m.bound is not None]
                      + ["all ok", "wall time s", "error"])
    assert [int(r[0]) for r in rows] == list(range(N_RUNS))
    m_l = [float(r[1]) for r in rows]
    assert all(0.3 <= v <= 0.7 for v in m_l) and len(set(m_l)) == N_RUNS
    assert {float(r[2]) for r in rows} <= {0.5, 0.75, 1.0}
    assert [float(r[3]) for r in rows] == [0.2] * 5 + [0.5] * 5  # the grid, full factorial with the runs
    assert len({r[4] for r in rows}) == N_RUNS  # a noise seed of its own per run
    assert all(r[-1] == "" for r in rows)
    assert (out / "sweep.png").stat().st_size > 10_000
    assert f"{N_RUNS} of {N_RUNS} runs" in stdout and "meet every bound" in stdout


def test_the_rows_are_the_runs_done_one_by_one_through_run_py(reference, fmu_dir, tmp_path):
    """The worst run of each metric, with the command the summary prints:
    run.py gives the same numbers to the last digit; and the saved series
    of that run is run.py's CSV."""
    import h5py

    out, stdout = reference
    header, rows, _ = table(out)
    commands = [line.split(": ", 2)[2] for line in stdout.splitlines() if line.startswith("  worst ")]
    assert len(commands) == len(GENERIC_METRICS)
    for k, command in enumerate(sorted(set(commands))):
        argv = shlex.split(command)
        assert argv[:2] == ["python", "cosim/run.py"]
        run_out = tmp_path / f"run{k}"
        run_case(*argv[2:], "--no-plot", fmu_dir=fmu_dir, out=run_out, env=CHECKOUT_ENV)
        columns, data = read_csv(run_out / "case1.csv")
        values = {a.split("=")[0]: a.split("=")[1] for a in argv[argv.index("case1") + 1:] if "=" in a}
        row = next(r for r in rows if all(r[header.index(name)] == text for name, text in values.items()))
        for metric, value, _ in evaluate(GENERIC_METRICS, columns, data):
            assert row[header.index(metric.label)] == repr(value), metric.label
        with h5py.File(out / "series.h5") as series:
            assert series.attrs["columns"] == "time,plant.x_Q,plant.phi_l"
            saved = series["runs"][f"{int(row[0]):07d}"][()]
        expected = data[:, [columns.index(c) for c in ("time", "plant.x_Q", "plant.phi_l")]]
        assert saved.shape == expected.shape and np.array_equal(saved, expected)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two workers as separate processes on 127.0.0.1, as
    on other machines (``dask scheduler``, ``dask worker``)."""
    where = tmp_path_factory.mktemp("cluster")
    scheduler_file = where / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    processes = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", "0", "--dashboard-address", ":0",
                                   "--scheduler-file", str(scheduler_file)],
                                  env=CHECKOUT_ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(300):
            if scheduler_file.exists() and scheduler_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        for i in range(2):
            processes.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                 "--dashboard-address", ":0", "--local-directory", str(where / f"worker{i}")],
                env=CHECKOUT_ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address, processes[1:]
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()


def test_a_cluster_of_separate_processes_gives_the_same_table(reference, cluster, fmu_dir, tmp_path):
    address, _ = cluster
    done = sweep(*SPEC, "--scheduler", address, fmu_dir=fmu_dir, out=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert table(tmp_path)[2] == table(reference[0])[2]


def _workers_of(processes):
    """The worker processes the ``dask worker`` nannies started."""
    import psutil

    return [child for p in processes for child in psutil.Process(p.pid).children(recursive=True)]


LONG = ["case1", "--runs", "16", "--stop-time", "2.0", "--seed", "3", "--vary", "plant.m_l=uniform:0.3:0.7"]


def test_a_worker_killed_mid_sweep_loses_nothing(cluster, fmu_dir, tmp_path):
    """SIGKILL one worker process when a few runs are in: its runs are done
    again elsewhere, and the table equals that of one local worker (so two
    workers and one give the same table, too)."""
    address, processes = cluster
    out = tmp_path / "killed"
    sweeping = subprocess.Popen([*SWEEP, *LONG, "--scheduler", address, "--fmus", str(fmu_dir), "--out", str(out),
                                 "--no-progress", "--no-plot"], env=CHECKOUT_ENV, cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "journal.jsonl"
    for _ in range(600):
        if journal.exists() and len(journal.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    victims = _workers_of(processes)
    assert victims
    os.kill(victims[0].pid, signal.SIGKILL)
    stdout, stderr = sweeping.communicate(timeout=300)
    assert sweeping.returncode == 0, stderr[-3000:]
    alone = sweep(*LONG, "--workers", 1, "--no-plot", fmu_dir=fmu_dir, out=tmp_path / "alone")
    assert alone.returncode == 0, alone.stderr[-3000:]
    assert table(out)[2] == table(tmp_path / "alone")[2]
    assert len(table(out)[1]) == 16


#: SPEC with twice the runs, each longer: time to interrupt it
LONGER = [*SPEC, "--runs", "10", "--stop-time", "2.0"]


@pytest.fixture(scope="module")
def uninterrupted(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    done = sweep(*LONGER, "--workers", 2, "--no-plot", fmu_dir=fmu_dir, out=out)
    assert done.returncode == 0, done.stderr[-3000:]
    return out


@pytest.mark.parametrize("how", ["ctrl-c", "killed"])
def test_an_interrupted_sweep_leaves_a_valid_table_and_resumes_to_the_same_one(uninterrupted, fmu_dir, tmp_path,
                                                                               how):
    """After a few runs, Ctrl-C (SIGINT to the process group, as a terminal
    sends it: exit status 1, one message) or SIGKILL to the client and its
    local workers: runs.csv holds completed runs, whole rows in index order;
    --resume does only the rest and ends with the uninterrupted table."""
    out = tmp_path / "interrupted"
    sweeping = subprocess.Popen([*SWEEP, *LONGER, "--workers", "1", "--fmus", str(fmu_dir), "--out", str(out),
                                 "--no-progress", "--no-plot"], env=CHECKOUT_ENV, cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    journal = out / "journal.jsonl"
    for _ in range(600):
        if journal.exists() and len(journal.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    os.killpg(sweeping.pid, signal.SIGINT if how == "ctrl-c" else signal.SIGKILL)
    _, stderr = sweeping.communicate(timeout=120)
    header, rows, _ = table(out)
    indices = [int(r[0]) for r in rows]
    if how == "ctrl-c":
        assert sweeping.returncode == 1, stderr[-3000:]
        assert "--resume" in stderr and "Traceback" not in stderr
        assert 2 <= len(rows)
    else:
        assert sweeping.returncode == -signal.SIGKILL
    assert len(rows) < 2 * N_RUNS and indices == sorted(indices)
    assert all(len(r) == len(header) for r in rows)

    resumed = sweep(*LONGER, "--workers", 1, "--resume", "--no-plot", fmu_dir=fmu_dir, out=out)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert table(out)[2] == table(uninterrupted)[2]
    # the runs done before the interruption were not done again
    assert len(journal.read_text().splitlines()) == 2 * N_RUNS


def test_a_run_that_fails_is_a_row_with_its_message(fmu_dir, tmp_path):
    """Negative payload masses drawn for some runs: those rows carry the
    FMU's message, the others their metrics, and the sweep goes on."""
    done = sweep("case1", "--runs", "6", "--stop-time", "0.5", "--vary", "plant.m_l=uniform:-0.5:0.5",
                 "--workers", 1, "--no-plot", "--seed", "2", fmu_dir=fmu_dir, out=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    header, rows, _ = table(tmp_path)
    bad = [r for r in rows if float(r[1]) < 0]
    good = [r for r in rows if float(r[1]) >= 0]
    assert bad and good
    assert all("m_l must be >= 0" in r[-1] and r[header.index("all ok")] == "false" for r in bad)
    assert all(r[-1] == "" and math.isfinite(float(r[header.index("peak |theta|")])) for r in good)


@pytest.mark.parametrize("args, words", [
    (["--vary", "nosuch.m_l=uniform:0.3:0.7"], "no instance named 'nosuch'"),
    (["--vary", "plant.nosuch=uniform:0.3:0.7"], "plant.nosuch"),
    (["--vary", "plant.m_l=uniform:0.3"], "uniform needs two numbers"),
    (["--vary", "plant.m_l=uniform:0.7:0.3"], "uniform needs a < b"),
    (["--vary", "plant.m_l=normal:0.5:-1"], "std must be >= 0"),
    (["--vary", "plant.m_l=beta:1:2"], "unknown distribution 'beta'"),
    (["--vary", "plant.m_l=choice:"], "choice needs values"),
    (["--vary", "plant.m_l=choice:0.3,heavy"], "'heavy' is not a number"),
    (["--vary", "plant.m_l=grid:0.3:0.7:0"], "grid's n must be at least 1, got 0"),
    (["--vary", "plant.m_l=grid:0.3:0.7"], "grid needs a:b:n"),
    (["--vary", "plant.noise_seed=uniform:0:9"], "Integer parameter takes whole numbers"),
    (["--vary", "plant.m_l"], "expected instance.name=distribution"),
    (["--vary", "plant.m_l=grid:0.3:0.7:3", "--set", "plant.noise_seed=1", "--runs", "4"],
     "nothing varies from run to run"),
    (["--vary", "plant.m_l=grid:0.3:0.7:3", "--set", "plant.m_l=0.5"], "plant.m_l: both --set and --vary"),
    (["--runs", "0"], "--runs must be at least 1"),
    (["--stop-time", "0.005"], "not a whole number"),
    (["--estimator", "nosuch"], "unknown estimator 'nosuch'"),
])
def test_a_bad_specification_exits_2_before_any_worker_starts(fmu_dir, tmp_path, capsys, monkeypatch, args, words):
    def no_cluster(*_):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep_execution, "start_client", no_cluster)
    out = tmp_path / "out"
    status = sweep_cli.main(["case1", *args, "--fmus", str(fmu_dir), "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert status == 2
    assert captured.err.count("error:") == 1 and words in captured.err, captured.err
    assert "Traceback" not in captured.err
    assert not out.exists()


def test_an_unknown_case_exits_2(fmu_dir, tmp_path, capsys):
    assert sweep_cli.main(["case99", "--fmus", str(fmu_dir), "--out", str(tmp_path / "o")]) == 2
    assert "unknown case 'case99'" in capsys.readouterr().err


def test_a_malformed_scheduler_address_exits_2_with_one_message(fmu_dir, tmp_path, capsys):
    status = sweep_cli.main(["case1", "--runs", "2", "--stop-time", "0.1", "--scheduler", "nonsense",
                             "--fmus", str(fmu_dir), "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and "Traceback" not in err
    assert err.strip().startswith("error: --scheduler nonsense: cannot connect (missing port number"), err
