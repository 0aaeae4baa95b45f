"""Output options of the command-line tools: a folder that cannot be created
or written is refused up front, with one message and exit status 2."""
import subprocess
import sys
from pathlib import Path

import pytest

from quadpayload_util.files import OutputError, output_file, output_folder

ROOT = Path(__file__).resolve().parents[2]
#: a folder no one can create: /proc takes no new entries, even from root
PROC = Path("/proc/no_such_folder")


def bad_outputs(tmp_path):
    """(value, what the message must say): a file where a folder is wanted,
    a folder below a file, and (on Linux) a folder in /proc and /proc itself,
    which exists but takes no new file."""
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder")
    cases = [(a_file, "not a folder"), (a_file / "below" / "deeper", f"cannot be created ({a_file} is not a folder)")]
    if Path("/proc/self").is_dir():
        cases += [(PROC, "cannot be created (No such file or directory)"),
                  (Path("/proc"), "cannot be written (No such file or directory)")]
    return cases


def test_output_folder_accepts_a_new_or_existing_folder_and_creates_nothing(tmp_path):
    folder = tmp_path / "a" / "b"
    assert output_folder(folder) == folder
    assert list(tmp_path.iterdir()) == []  # not created (the writer creates it), no probe left
    folder.mkdir(parents=True)
    assert output_folder(folder) == folder and list(folder.iterdir()) == []


def test_output_folder_refuses_what_cannot_be_written(tmp_path):
    for value, says in bad_outputs(tmp_path):
        with pytest.raises(OutputError) as info:
            output_folder(value, "--out")
        assert str(info.value) == f"--out {value}: {says}"


def test_output_file_checks_without_changing_anything(tmp_path):
    existing = tmp_path / "results.json"
    existing.write_bytes(b'{"runs": {}}\n')
    assert output_file(existing) == existing and existing.read_bytes() == b'{"runs": {}}\n'
    new = tmp_path / "sub" / "new.json"
    assert output_file(new) == new and not new.parent.exists()
    with pytest.raises(OutputError, match=r"^--out .*: a folder, not a file$"):
        output_file(tmp_path)
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    with pytest.raises(OutputError, match=r"^--out .*/a_file/r\.json: its folder .*/a_file not a folder$"):
        output_file(a_file / "r.json")


def _run(*command):
    # a timeout: a tool that failed to refuse would go on building or benchmarking for minutes
    return subprocess.run([sys.executable, *map(str, command)], capture_output=True, text=True, cwd=ROOT, timeout=60)


def _refused(done, value, says):
    """Exit status 2, no traceback, and the message names the option, the value and the problem."""
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert "Traceback" not in done.stderr
    assert f"--out {value}: {says}" in done.stderr, done.stderr


def test_run_py_refuses_a_bad_out_before_loading_any_fmu(tmp_path):
    """An empty --fmus folder would be refused too ("lacks ..."): that the
    --out message comes instead shows the check runs before the FMUs are
    looked at, let alone loaded or built."""
    empty = tmp_path / "no_fmus"
    empty.mkdir()
    for value, says in bad_outputs(tmp_path):
        done = _run(ROOT / "cosim" / "run.py", "case1", "--out", value, "--fmus", empty, "--no-plot")
        _refused(done, value, says)
        assert done.stderr.strip().splitlines() == [f"error: --out {value}: {says}"]
        assert done.stdout == ""


def test_build_fmus_refuses_a_bad_out_before_building(tmp_path):
    for value, says in bad_outputs(tmp_path):
        done = _run(ROOT / "build_fmus.py", "--out", value, "--no-readme")
        _refused(done, value, says)
        assert "built" not in done.stdout and "building" not in done.stderr


def test_benchmark_refuses_a_bad_results_file_before_running(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    done = _run(ROOT / "benchmarks" / "bench_cosim.py", "--out", a_file / "results.json", "--repeats", "1")
    _refused(done, a_file / "results.json", f"its folder {a_file} not a folder")
    assert done.stdout == ""
    done = _run(ROOT / "benchmarks" / "bench_cosim.py", "--out", tmp_path, "--repeats", "1")
    _refused(done, tmp_path, "a folder, not a file")


def test_benchmark_compare_names_a_missing_results_file_or_label(tmp_path):
    done = _run(ROOT / "benchmarks" / "bench_cosim.py", "--compare", "committed", "--out", tmp_path / "none.json")
    _refused(done, tmp_path / "none.json", "no such results file to compare runs from")
    results = tmp_path / "results.json"
    results.write_text('{"runs": {"before": {}}}\n')
    done = _run(ROOT / "benchmarks" / "bench_cosim.py", "--compare", "after", "--out", results)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip() == f"error: {results} has no run labelled after; it has before"


def test_derive_refuses_a_bad_out_before_deriving(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    done = _run(ROOT / "fmus" / "plant3d" / "derive.py", "--out", a_file / "equations.py")
    _refused(done, a_file / "equations.py", f"its folder {a_file} not a folder")
    assert a_file.read_text() == ""
