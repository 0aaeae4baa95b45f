"""A full disk: one message naming the file and the problem, exit status 1,
and no truncated file under a final name; what was there before stays.

The disk is a 64 KiB tmpfs the test mounts (skipped, with the reason, where
mounting is not allowed)."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadpayload_util.files import WriteError, append_line, atomic_open, write_text
from helpers import CHECKOUT_ENV, RUN, SWEEP

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def tiny_disk(tmp_path):
    where = tmp_path / "tiny"
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {done.stderr.strip() or done.returncode}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def leftovers(folder):
    return sorted(p.name for p in Path(folder).rglob("*") if "tmp" in p.name)


def test_run_on_a_full_disk_names_the_file_and_keeps_the_old_csv(fmu_dir, tiny_disk):
    """Case 1 for 2 s is a 97 KB CSV: it does not fit.  The CSV of an earlier
    0.1 s run stays as it was, byte for byte."""
    done = subprocess.run([*RUN, "case1", "--stop-time", "0.1", "--no-plot", "--out", str(tiny_disk), "--fmus",
                           str(fmu_dir)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    before = (tiny_disk / "case1.csv").read_bytes()
    done = subprocess.run([*RUN, "case1", "--stop-time", "2", "--no-plot", "--out", str(tiny_disk), "--fmus",
                           str(fmu_dir)], capture_output=True, text=True)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    message = done.stderr.strip().splitlines()[-1]
    assert message.startswith(f"error: cannot write {tiny_disk / 'case1.csv'}: no space left on device"), message
    assert "bytes needed" in message
    assert (tiny_disk / "case1.csv").read_bytes() == before
    assert leftovers(tiny_disk) == []


def test_a_figure_that_does_not_fit_leaves_the_csv_and_no_png(fmu_dir, tiny_disk):
    done = subprocess.run([*RUN, "case1", "--stop-time", "0.5", "--out", str(tiny_disk), "--fmus", str(fmu_dir)],
                          capture_output=True, text=True)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert f"cannot write {tiny_disk / 'case1.png'}: no space left on device" in done.stderr
    data = np.loadtxt(tiny_disk / "case1.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 51 and data[-1, 0] == pytest.approx(0.5)
    assert not (tiny_disk / "case1.png").exists()
    assert leftovers(tiny_disk) == []


def test_build_on_a_full_disk_leaves_no_fmu(tiny_disk):
    done = subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(tiny_disk), "--no-readme",
                           "plant"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    assert (f"error: cannot write {tiny_disk / 'fmus' / 'QuadPayloadPlant.fmu'}: no space left on device"
            in done.stderr)
    assert list(tiny_disk.rglob("*.fmu")) == []
    assert leftovers(tiny_disk) == []


def test_atomic_open_keeps_the_old_file_on_any_error(tmp_path):
    path = tmp_path / "table.csv"
    write_text(path, "old\n")
    with pytest.raises(RuntimeError):
        with atomic_open(path) as f:
            f.write("new, half")
            raise RuntimeError("stopped half-way")
    assert path.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["table.csv"]


def test_append_line_on_a_full_disk_leaves_whole_lines(tiny_disk):
    """A journal line that does not fit is cut off entirely, not half-written."""
    path = tiny_disk / "journal.jsonl"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        append_line(fd, "first", path)
        with pytest.raises(WriteError, match="no space left on device"):
            append_line(fd, "x" * 100_000, path)
    finally:
        os.close(fd)
    assert path.read_text() == "first\n"


def test_a_sweep_on_a_full_disk_keeps_whole_rows_and_resumes(fmu_dir, tiny_disk, tmp_path):
    """--save-series fills the disk at the first run: one message, exit 1,
    whole rows in runs.csv and the journal, no series.h5 under its name; the
    same sweep with --resume, once there is room, gives the table of a sweep
    that never met a full disk (wall times aside)."""
    spec = ["case1", "--runs", "6", "--stop-time", "1", "--vary", "plant.m_l=uniform:0.3:0.7", "--workers", "1",
            "--save-series", "--no-progress", "--no-plot", "--fmus", str(fmu_dir)]
    done = subprocess.run([*SWEEP, *spec, "--out", str(tiny_disk)], capture_output=True, text=True, env=CHECKOUT_ENV, cwd=ROOT,
                          timeout=300)
    assert done.returncode == 1, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    assert f"error: cannot write {tiny_disk / 'series.h5'}: no space left on device" in done.stderr
    assert not (tiny_disk / "series.h5").exists() and leftovers(tiny_disk) == []
    for name in ("runs.csv", "journal.jsonl"):
        assert (tiny_disk / name).read_bytes().endswith(b"\n")
    # room again: the folder moves to a big disk, and the sweep is resumed there
    roomy = tmp_path / "roomy"
    subprocess.run(["cp", "-a", str(tiny_disk), str(roomy)], check=True)
    resumed = subprocess.run([*SWEEP, *spec, "--out", str(roomy), "--resume"], capture_output=True, text=True, env=CHECKOUT_ENV,
                             cwd=ROOT, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    fresh = tmp_path / "fresh"
    whole = subprocess.run([*SWEEP, *spec, "--out", str(fresh)], capture_output=True, text=True, env=CHECKOUT_ENV, cwd=ROOT,
                           timeout=300)
    assert whole.returncode == 0, whole.stderr[-3000:]

    def without_wall(folder):
        import csv

        rows = list(csv.reader((folder / "runs.csv").open()))
        wall = rows[0].index("wall time s")
        return [r[:wall] + r[wall + 1:] for r in rows]

    assert without_wall(roomy) == without_wall(fresh)
    import h5py

    with h5py.File(roomy / "series.h5") as a, h5py.File(fresh / "series.h5") as b:
        assert sorted(a["runs"]) == sorted(b["runs"]) == [f"{i:07d}" for i in range(6)]
        assert all(np.array_equal(a["runs"][k][()], b["runs"][k][()]) for k in a["runs"])


def test_a_sweep_figure_that_does_not_fit_is_one_message(fmu_dir, tiny_disk):
    done = subprocess.run([*SWEEP, "case1", "--runs", "20", "--stop-time", "0.5", "--vary", "plant.m_l=uniform:0.3:0.7",
                           "--workers", "1", "--no-progress", "--fmus", str(fmu_dir), "--out", str(tiny_disk)],
                          capture_output=True, text=True, env=CHECKOUT_ENV, cwd=ROOT, timeout=300)
    assert done.returncode == 1, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith(
        f"error: cannot write {tiny_disk / 'sweep.png'}: no space left on device")
    assert not (tiny_disk / "sweep.png").exists() and leftovers(tiny_disk) == []
    assert len((tiny_disk / "runs.csv").read_text().splitlines()) == 21


def test_a_script_main_that_cannot_write_says_so_in_one_line(capsys):
    """The scripts' entry (quadpayload_util.interrupt.run_main: the benchmarks) turns a
    file that could not be written into one error line and status 1."""
    from quadpayload_util import interrupt
    from quadpayload_util.files import WriteError

    def main():
        raise WriteError("cannot write /x/r.json: no space left on device (470 bytes needed, 0 bytes free in /x)")

    assert interrupt.run_main(main) == 1
    assert capsys.readouterr().err == ("error: cannot write /x/r.json: no space left on device "
                                       "(470 bytes needed, 0 bytes free in /x)\n")
