"""The ``quadpayload`` command (cosim/cli.py): each subcommand is its script,
with the same options, the same files and the same messages."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
QUADPAYLOAD = [sys.executable, "-m", "cosim.cli"]
SCRIPTS = {"build": [ROOT / "build_fmus.py"], "run": [ROOT / "cosim" / "run.py"], "sweep": [ROOT / "cosim" / "sweep.py"],
           "bench": [ROOT / "benchmarks" / "bench_cosim.py"], "bench sweep": [ROOT / "benchmarks" / "bench_sweep.py"],
           "bench instances": [ROOT / "benchmarks" / "bench_instances.py"]}


def call(command, *args):
    return subprocess.run([*command, *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=300)


def options(help_text):
    return sorted(set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", help_text)))


def test_help_lists_every_command():
    done = call(QUADPAYLOAD, "--help")
    assert done.returncode == 0
    for command in ("build", "run", "sweep", "bench"):
        assert re.search(rf"^  {command} +\S", done.stdout, re.M), command
    assert call(QUADPAYLOAD).returncode == 2  # no command: the same list, and a failure


@pytest.mark.parametrize("command", list(SCRIPTS))
def test_each_command_has_its_scripts_options(command):
    ours = call(QUADPAYLOAD, *command.split(), "--help")
    script = call([sys.executable, *SCRIPTS[command]], "--help")
    assert ours.returncode == script.returncode == 0, ours.stderr
    assert ours.stdout.startswith(f"usage: quadpayload {command}"), ours.stdout[:80]
    assert options(ours.stdout) == options(script.stdout) and len(options(ours.stdout)) >= 3


def test_run_writes_the_scripts_files_and_prints_its_table(tmp_path, fmu_dir):
    args = ["case4", "--stop-time", "1", "--no-plot", "--fmus", fmu_dir]
    ours = call(QUADPAYLOAD, "run", *args, "--out", tmp_path / "ours")
    script = call([sys.executable, *SCRIPTS["run"]], *args, "--out", tmp_path / "script")
    assert ours.returncode == script.returncode == 0, ours.stderr
    for name in ("case4.csv", "case4_rigid.csv"):
        assert (tmp_path / "ours" / name).read_bytes() == (tmp_path / "script" / name).read_bytes()

    def table(stdout):  # the wall time and the paths differ, nothing else
        return [line.replace("ours", "X").replace("script", "X") for line in stdout.splitlines()
                if not line.startswith(("wall time", "real-time factor"))]

    assert table(ours.stdout) == table(script.stdout)


@pytest.mark.parametrize("command, args", [
    ("run", ["case99"]),
    ("run", ["case1", "--estimator", "kalman"]),
    ("sweep", ["case99"]),
    ("build", ["--out", "/dev/null/build"]),
])
def test_errors_are_the_scripts(command, args):
    ours = call(QUADPAYLOAD, command, *args)
    script = call([sys.executable, *SCRIPTS[command]], *args)
    assert ours.returncode == script.returncode == 2
    # argparse's own errors start with the program's name, and its usage
    # lines wrap at another column when the name is longer: compare the words
    assert ours.stderr.replace(f"quadpayload {command}", "PROG").split() == \
        script.stderr.replace(Path(SCRIPTS[command][0]).name, "PROG").split()
    assert ours.stderr.strip()


def test_unknown_command():
    done = call(QUADPAYLOAD, "simulate")
    assert done.returncode == 2
    assert "unknown command 'simulate'; choose one of build, run, sweep, bench" in done.stderr


def test_the_console_script_is_declared():
    tomllib = pytest.importorskip("tomllib", reason="Python 3.11 reads TOML")

    import cosim.cli

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    module, _, function = scripts["quadpayload"].partition(":")
    assert getattr(__import__(module, fromlist=[function]), function) is cosim.cli.main


@pytest.mark.parametrize("args, message", [
    (["--baseline", "/nonexistent"], "--baseline /nonexistent: not a checkout of this project"),
    (["--baseline", str(ROOT / "docs")], "not a checkout of this project"),
    (["--steps", "100", "50"], "--steps needs 0 < N1 < N2, got 100 50"),
    (["--hash-seeds", "0"], "--hash-seeds must be >= 1, got 0"),
])
def test_bench_instructions_refuses_bad_options_in_one_line(args, message):
    """Before any callgrind run: status 2, one error line naming the option, no traceback."""
    done = call([sys.executable, ROOT / "benchmarks" / "bench_instructions.py"], *args)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and message in errors[0], done.stderr
