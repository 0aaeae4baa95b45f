"""A run that fails or is stopped does not silently replace the last whole
result: run.py keeps the CSV it replaces as ``<case>.previous.csv`` and says so."""
import shutil

from cosim.results import read_csv
from helpers import DATA, build_test_fmu, run_cli


def test_a_failed_run_keeps_the_previous_csv_and_says_so(fmu_dir, tmp_path):
    out = tmp_path / "out"
    done = run_cli("case1", "--stop-time", "2", "--out", str(out), "--fmus", str(fmu_dir), "--no-plot")
    assert done.returncode == 0, done.stderr
    whole = (out / "case1.csv").read_bytes()
    assert "previous" not in done.stderr and not (out / "case1.previous.csv").exists()  # nothing to keep: none made

    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_dir, fmus)
    shutil.copy(fmu_dir.parent / "QuadPayload.ssp", tmp_path)
    shutil.copy(build_test_fmu(DATA / "nan_controller" / "NaNController.py", tmp_path), fmus / "PayloadController.fmu")
    done = run_cli("case1", "--stop-time", "2", "--out", str(out), "--fmus", str(fmus), "--no-plot")
    assert done.returncode == 1
    assert f"kept the previous case1.csv as {out / 'case1.previous.csv'}" in done.stderr, done.stderr
    assert (out / "case1.previous.csv").read_bytes() == whole
    _, data = read_csv(out / "case1.csv")  # the failed run's rows, up to the failure (docs/errors.md)
    assert data[-1, 0] < 2.0

    # a whole run again replaces the CSV as before and leaves what was kept alone
    done = run_cli("case1", "--stop-time", "2", "--out", str(out), "--fmus", str(fmu_dir), "--no-plot")
    assert done.returncode == 0 and "previous" not in done.stderr
    assert (out / "case1.csv").read_bytes() == whole == (out / "case1.previous.csv").read_bytes()
