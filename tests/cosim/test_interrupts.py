"""Ctrl-C: a run stops between two communication steps, never inside an
FMU's Python (where the KeyboardInterrupt became fmi2Fatal or a segmentation
fault), writes the CSV of every completed point and exits with status 130.

Each test sends SIGINT to a child process, as a terminal's Ctrl-C does, at
times spread from the imports to deep into the run, and checks what the
process left against an uninterrupted run of the same case."""
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from helpers import CHECKOUT_ENV, RUN

ROOT = Path(__file__).resolve().parents[2]
INTERRUPTED = re.compile(r"interrupted (at t = (?P<t>[0-9.e+-]+) s|before the first communication point)")


def interrupt_after(command, delay, **kwargs):
    """Start ``command``, send SIGINT after ``delay`` s, return the finished process."""
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=CHECKOUT_ENV,
                             **kwargs)
    time.sleep(delay)
    child.send_signal(signal.SIGINT)
    stdout, stderr = child.communicate(timeout=120)
    return child.returncode, stdout, stderr


@pytest.fixture(scope="module")
def reference(fmu_dir, tmp_path_factory):
    """Case 1's first 20 s, uninterrupted: the lines an interrupted run must begin with."""
    out = tmp_path_factory.mktemp("reference")
    done = subprocess.run([*RUN, "case1", "--stop-time", "20", "--no-plot", "--out", str(out), "--fmus", str(fmu_dir)],
                          capture_output=True, text=True, env=CHECKOUT_ENV)
    assert done.returncode == 0, done.stderr
    return (out / "case1.csv").read_text().splitlines()


def check_interrupted(returncode, stderr, csv, reference):
    """Status 130, one line on stderr and no crash; the CSV (if a point was
    completed) ends at the time that line names and equals the reference."""
    assert returncode == 130, (returncode, stderr)
    assert "Traceback" not in stderr and "fatal" not in stderr.lower(), stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    said = INTERRUPTED.fullmatch(lines[0])
    assert said, stderr
    if said["t"] is None:  # stopped while loading: no CSV yet, or its header alone
        assert not csv.exists() or len(csv.read_text().splitlines()) == 1
        return None
    rows = csv.read_text().splitlines()
    data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    assert data[-1, 0] == pytest.approx(float(said["t"]), abs=1e-9)
    assert np.allclose(data[:, 0], 0.01 * np.arange(len(data)), rtol=0, atol=1e-9)
    assert np.isfinite(data).all()
    common = min(len(rows), len(reference))
    assert rows[:common] == reference[:common]
    return float(said["t"])


def test_ctrl_c_ten_times_in_the_fmpy_master_never_crashes(fmu_dir, tmp_path, reference):
    """SIGINT at ten moments from the imports (0.7 s) to 3 s into a long
    run: every time status 130, the one line, a CSV that is the
    uninterrupted run's beginning; no segmentation fault, no fmi2Fatal.
    (Before that the interpreter may still be in its own startup, site.py,
    before the first line of run.py: that Ctrl-C is Python's.)"""
    reached = []
    for i, delay in enumerate(np.linspace(0.7, 3.0, 10)):
        out = tmp_path / f"run{i}"
        code, _, stderr = interrupt_after([*RUN, "case1", "--stop-time", "3000", "--no-plot", "--out", str(out),
                                           "--fmus", str(fmu_dir)], float(delay))
        reached.append(check_interrupted(code, stderr, out / "case1.csv", reference))
    # the later signals reached the run itself, not only its start
    assert sum(t is not None and t > 0 for t in reached) >= 5, reached


@pytest.mark.parametrize("master", ["libcosim", "ecos"])
def test_ctrl_c_in_an_engine_keeps_its_completed_steps(fmu_dir, tmp_path, master):
    """The engines run in a child process of their own; SIGINT to run.py is
    passed on, and the engine stops at its next step.  Their trajectories
    are Jacobi's, compared with the fmpy master's Jacobi run (libcosim's to
    1e-9, ecos's to 1e-6: the README's agreement)."""
    jacobi = tmp_path / "jacobi"
    done = subprocess.run([*RUN, "case1", "--stop-time", "20", "--no-plot", "--algorithm", "jacobi", "--out",
                           str(jacobi), "--fmus", str(fmu_dir)], capture_output=True, text=True, env=CHECKOUT_ENV)
    assert done.returncode == 0, done.stderr
    expected = np.loadtxt(jacobi / "case1.csv", delimiter=",", skiprows=1)
    out = tmp_path / master
    stepped = 0
    for delay in (1.0, 4.0, 8.0):  # on a busy machine the engine may not have started at the first
        code, _, stderr = interrupt_after([*RUN, "case1", "--stop-time", "3000", "--no-plot", "--master", master,
                                           "--out", str(out), "--fmus", str(fmu_dir)], delay)
        assert code == 130, stderr
        assert "Traceback" not in stderr and "crashed" not in stderr, stderr
        said = INTERRUPTED.search(stderr)
        assert said, stderr
        if said["t"] is None:
            continue
        stepped += 1
        data = np.loadtxt(out / "case1.csv", delimiter=",", skiprows=1, ndmin=2)
        assert data[-1, 0] == pytest.approx(float(said["t"]))
        rows = min(len(data), len(expected))
        # the t = 0 booleans libcosim cannot observe are NaN (cosim/engines): compare the rest
        tolerance = 1e-9 if master == "libcosim" else 1e-6
        assert np.allclose(data[1:rows], expected[1:rows], rtol=0, atol=tolerance)
    assert stepped >= 1


def test_ctrl_c_with_the_figure_writes_a_whole_png(fmu_dir, tmp_path, reference):
    """Without --no-plot the interrupted run's figure is written too, whole."""
    import matplotlib.image

    out = tmp_path / "plotted"
    code, stdout, stderr = interrupt_after([*RUN, "case1", "--stop-time", "3000", "--out", str(out), "--fmus",
                                            str(fmu_dir)], 2.5)
    t = check_interrupted(code, stderr, out / "case1.csv", reference)
    assert t is not None and t > 0
    assert f"wrote {out / 'case1.png'}" in stdout
    assert matplotlib.image.imread(out / "case1.png").shape[2] in (3, 4)  # a complete PNG decodes
    assert not list(out.glob(".*tmp*"))


def test_ctrl_c_during_the_build_leaves_only_complete_fmus(tmp_path):
    """build_fmus.py: status 130, no temporary file, and every .fmu left is
    a complete archive (its zip directory, at the end of the file, reads)."""
    for delay in (1.0, 2.5):
        out = tmp_path / f"build{delay}"
        code, _, stderr = interrupt_after([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out),
                                           "--no-readme"], delay, cwd=ROOT)
        assert code in (0, 130), stderr
        assert "Traceback" not in stderr, stderr
        if code == 130:
            assert stderr.strip().splitlines()[-1].startswith("interrupted")
        left = list(out.rglob("*"))
        assert not [p for p in left if "tmp" in p.name], left
        for fmu in out.rglob("*.fmu"):
            with zipfile.ZipFile(fmu) as archive:
                assert "modelDescription.xml" in archive.namelist()
                assert archive.testzip() is None


@pytest.mark.parametrize("command, delay", [
    (["bench_ekf.py", "--steps", "20000000"], 2.0),
    (["bench_cosim.py", "--repeats", "1", "--skip-growth", "--out", "{out}"], 4.0),
])
def test_ctrl_c_in_a_benchmark_stores_nothing_and_exits_130(fmu_dir, tmp_path, command, delay):
    """A benchmark stopped by Ctrl-C prints one line, exits 130 and leaves
    its results file as it was (bench_cosim runs FMUs through the master and
    outside it)."""
    out = tmp_path / "results.json"
    out.write_text('{"runs": {}}\n')
    command = [sys.executable, str(ROOT / "benchmarks" / command[0])] + [c.format(out=out) for c in command[1:]]
    code, _, stderr = interrupt_after(command, delay, cwd=tmp_path)
    assert code == 130, stderr
    assert "Traceback" not in stderr and "fatal" not in stderr.lower(), stderr
    assert stderr.strip().splitlines()[-1] == "interrupted"
    assert out.read_text() == '{"runs": {}}\n'


def test_ctrl_c_while_the_csv_is_written_leaves_it_whole_then_stops(tmp_path, monkeypatch, capsys):
    """A Ctrl-C that arrives while run.py writes a finished run's CSV: the
    file is written whole (every row the run completed), its name printed,
    and then the command stops (KeyboardInterrupt, status 130 in main)."""
    import os

    import cosim.run as run
    from cosim.results import Result, write_csv

    data = np.column_stack([0.01 * np.arange(2000), np.sin(np.arange(2000.0))])

    def write_interrupted(path, columns, values):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C once the write has begun
        write_csv(path, columns, values)

    monkeypatch.setattr(run, "write_csv", write_interrupted)
    # as in a command that has not taken SIGINT yet (a test before this one may
    # have run a main through run_main, which leaves SIGINT ignored)
    monkeypatch.setattr(run.interrupt, "_STATE", run.interrupt._State())
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    csv = tmp_path / "case.csv"
    try:
        with pytest.raises(KeyboardInterrupt):
            run.report(Result(["time", "x"], data, None, 0.0, []), csv)
    finally:
        signal.signal(signal.SIGINT, previous)
    np.testing.assert_array_equal(np.loadtxt(csv, delimiter=",", skiprows=1), data)
    assert f"wrote {csv}" in capsys.readouterr().out
