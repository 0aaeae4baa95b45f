"""docs/other-tools.md as a user follows it: every ``fmpy`` command of the
page runs as written (fmpy's own command-line script) in a fresh folder
holding the session's build, and gives what the page says it gives; case 1,
the closed loop's default experiment, is the project master's case 1; its
Python snippet runs as a script; the page's ``fmusim`` and FMI Compliance
Checker (``fmuCheck.linux64``) commands run too when the tool is installed
(neither is on a package registry: the page says how each was built)."""
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "other-tools.md"


def text():
    return PAGE.read_text()


def commands(tool):
    """The page's ``sh`` lines that start with ``tool``, continuations joined."""
    found = []
    for block in re.findall(r"```sh\n(.*?)```", text(), re.S):
        for line in block.replace("\\\n", " ").splitlines():
            if line.split()[:1] == [tool]:
                found.append(line.split("#")[0].strip())
    return found


def shown_after(command):
    """The page's plain output block that follows the ``sh`` block of ``command``."""
    match = re.search(r"```sh\n" + re.escape(command) + r"\n```(.*?)```\n(.*?)```", text(), re.S)
    assert match, f"docs/other-tools.md shows no output after {command!r}"
    return match.group(2)


def read_csv(path):
    """A tool's CSV as a structured array of floats (fmpy writes a Boolean as True/False, fmusim as 1/0)."""
    import csv

    with open(path, newline="") as f:
        header, *rows = list(csv.reader(f))
    booleans = {"True": 1.0, "False": 0.0, "true": 1.0, "false": 0.0}
    values = np.array([[booleans.get(v, None) if v in booleans else float(v) for v in row] for row in rows])
    return np.rec.fromarrays(values.T, names=header)


def fmpy_command():
    """fmpy's script beside this Python (what ``pip install fmpy`` puts on the PATH), else its module."""
    script = Path(sys.executable).parent / "fmpy"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "fmpy"]


@pytest.fixture(scope="module")
def page_runs(fmu_dir, tmp_path_factory):
    """Each fmpy command of the page, run once in a folder whose ``build`` is the session's build."""
    folder = tmp_path_factory.mktemp("other_tools")
    (folder / "build").symlink_to(fmu_dir.parent, target_is_directory=True)
    env = dict(os.environ, MPLBACKEND="Agg")
    runs = {}
    for command in commands("fmpy"):
        runs[command] = subprocess.run(fmpy_command() + shlex.split(command)[1:], cwd=folder, env=env,
                                       capture_output=True, text=True, timeout=900)
    return folder, runs


def test_every_fmpy_command_of_the_page_runs_as_written(page_runs):
    _, runs = page_runs
    kinds = sorted({shlex.split(command)[1] for command in runs})
    assert kinds == ["info", "simulate", "validate"], kinds
    for command, done in runs.items():
        assert done.returncode == 0, f"{command}\n{done.stderr[-3000:]}"


def test_fmpy_info_and_validate_print_what_the_page_shows(page_runs):
    """Each line the page shows is in the output (its "..." lines stand for
    lines left out), among them the default experiment and the outputs' units."""
    _, runs = page_runs
    for command, done in runs.items():
        if shlex.split(command)[1] in ("info", "validate"):
            printed = [line.rstrip() for line in done.stdout.splitlines()]
            shown = [line.rstrip() for line in shown_after(command).splitlines()]
            missing = [line for line in shown if line.strip() not in ("", "...") and line not in printed]
            assert not missing, f"{command}: the page shows lines it does not print: {missing}"
    (info,) = [c for c in runs if shlex.split(c)[1] == "info"]
    shown = shown_after(info)
    assert re.search(r"Stop Time\s+30\.0", shown) and re.search(r"plant\.x_Q\s+output\s+m\s", shown)


def _master(fmu_dir, case):
    from cosim.cases import CASES
    from cosim.master import Master
    from cosim.system import PLANAR

    paths = {name: fmu_dir / file for name, file in PLANAR.fmus.items()}
    result = Master(paths, PLANAR.connections, PLANAR.order).run(CASES[case].stop_time, CASES[case].parameters)
    assert result.error is None, result.error
    return result


def test_case_1_with_nothing_set_is_the_masters_case_1(page_runs, fmu_dir):
    """The page's case-1 command sets no start value and no stop time.  From
    the first step on, every output is the project master's (Gauss-Seidel,
    its default) to 1e-9: the container steps the same FMUs in the same order
    at the same 0.01 s, so only rounding could separate them (measured: 0.0).
    At t = 0 only the two outputs the page names differ."""
    folder, runs = page_runs
    (command,) = [c for c in runs if "case1.csv" in c]
    assert "--start-values" not in command and "--stop-time" not in command
    got = read_csv(folder / "case1.csv")
    master = _master(fmu_dir, "case1")
    assert len(got) == len(master.data) == 3001
    names = got.dtype.names[1:]
    assert set(names) == set(master.columns[1:])
    assert np.max(np.abs(got["time"] - master.column("time"))) <= 1e-9
    at_start = set()
    for name in names:
        assert np.max(np.abs(got[name][1:] - master.column(name)[1:])) <= 1e-9, name
        if got[name][0] != master.column(name)[0]:
            at_start.add(name)
    assert at_start == {"plant.cable_tension", "plant.cable_slack"}
    assert "`plant.cable_tension` and `plant.cable_slack` differ" in text()
    peak, end = re.search(r"`plant\.x_Q`\s+peaks at (\S+) m and ends at (\S+) m", text()).groups()
    assert (f"{got['plant.x_Q'].max():.4f}", f"{got['plant.x_Q'][-1]:.4f}") == (peak, end)


def test_case_2_meets_its_bound_and_the_page_says_its_end(page_runs):
    folder, runs = page_runs
    (command,) = [c for c in runs if "case2.csv" in c]
    assert "plant.phi_l_0 0 " in command  # the payload back at rest: case 2 is not the default case
    got = read_csv(folder / "case2.csv")
    assert len(got) == 10001 and got["time"][-1] == 100.0
    (end,) = re.search(r"`plant\.x_Q` at 100 s is (\S+) m", text()).groups()
    assert f"{got['plant.x_Q'][-1]:.4f}" == end
    assert abs(got["plant.x_Q"][-1] - 150.0) <= 0.2


def test_the_python_snippet_runs_as_a_script_and_prints_what_the_page_says(page_runs):
    folder, _ = page_runs
    (code,) = re.findall(r"```python\n(.*?)```", text(), re.S)
    (script := folder / "snippet.py").write_text(code)
    done = subprocess.run([sys.executable, str(script)], cwd=folder, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (printed,) = re.search(r"```\n\nprints `([^`]*)`", text(), re.S).groups()
    assert done.stdout.strip() == printed


def _fmusim():
    found = os.environ.get("QUADPAYLOAD_FMUSIM") or shutil.which("fmusim")
    return Path(found).resolve() if found else None


@pytest.mark.skipif(_fmusim() is None, reason="no fmusim (set QUADPAYLOAD_FMUSIM or put it on the PATH): it is on no "
                                              "package registry; docs/other-tools.md says how to build it")
def test_the_fmusim_commands_run_in_a_plain_environment_and_agree_with_fmpy(page_runs, tmp_path):
    """As the page says: exit status 0 under ``env -i PATH=/usr/bin:/bin``,
    the rows it shows, and fmpy's numbers to 1e-12 (each of its steps is
    0.01 s to a unit in the last place; measured: 5.4e-15 and 5.7e-14)."""
    folder, _ = page_runs
    (tmp_path / "build").symlink_to((folder / "build").resolve(), target_is_directory=True)
    runs = commands("fmusim")
    assert len([c for c in runs if "--version" not in c]) == 2
    for command in runs:
        if "--version" in command:
            continue
        done = subprocess.run([str(_fmusim())] + shlex.split(command)[1:], cwd=tmp_path, env={"PATH": "/usr/bin:/bin"},
                              capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}{done.stderr[-2000:]}"
        assert done.stdout == done.stderr == ""  # "prints nothing"
    for name in ("case1.csv", "case2.csv"):
        got, fmpy_run = read_csv(tmp_path / name), read_csv(folder / name)
        assert set(got.dtype.names) == set(fmpy_run.dtype.names)
        for column in got.dtype.names:
            assert np.max(np.abs(got[column] - fmpy_run[column])) <= 1e-12, (name, column)
    shown = shown_after(commands("fmusim")[0])
    rows = (tmp_path / "case1.csv").read_text().splitlines()
    for line in shown.splitlines():
        if line.endswith(",..."):
            assert any(row.startswith(line[:-3]) for row in rows), line


FMUCHECK = "fmuCheck.linux64"


def _fmucheck():
    found = os.environ.get("QUADPAYLOAD_FMUCHECK") or shutil.which(FMUCHECK)
    return Path(found).resolve() if found else None


needs_fmucheck = pytest.mark.skipif(
    _fmucheck() is None, reason="no FMI Compliance Checker (set QUADPAYLOAD_FMUCHECK or put fmuCheck.linux64 on the "
                                "PATH): it is on no package registry; docs/other-tools.md says how to build it")


def _run_fmucheck(command, cwd):
    """One of the page's checker commands, run in a host's plain environment (no Python of the process's own)."""
    return subprocess.run([str(_fmucheck())] + shlex.split(command)[1:], cwd=cwd, env={"PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True, timeout=900)


def _summary(done):
    """The checker's closing counts: (the FMU's warnings and errors, the checker's warnings, its errors)."""
    found = re.search(r"FMU check summary:\s+FMU reported:\s+(\d+) warning\(s\) and error\(s\)\s+"
                      r"Checker reported:\s+(\d+) Warning\(s\)\s+(\d+) Error\(s\)", done.stderr)
    assert found, f"no summary in the checker's output:\n{done.stderr[-3000:]}"
    return tuple(int(count) for count in found.groups())


@needs_fmucheck
def test_the_compliance_checker_runs_case_1_as_the_page_says(page_runs, tmp_path):
    """Exit status 0 in a plain environment, no warning and no error, the
    lines the page shows, and fmpy's case 1: every output to 1e-12 (the
    container steps at its own 0.01 s whatever the master's clock says;
    measured: 0.0), the times to 1e-9 (the checker adds up its 0.01 s steps;
    measured: 1.9e-12)."""
    folder, _ = page_runs
    (tmp_path / "build").symlink_to((folder / "build").resolve(), target_is_directory=True)
    (command,) = [c for c in commands(FMUCHECK) if "case1.csv" in c]
    done = _run_fmucheck(command, tmp_path)
    assert done.returncode == 0, f"{command}\n{done.stderr[-3000:]}"
    assert done.stdout == ""  # the page: it prints on its standard error
    assert _summary(done) == (0, 0, 0)
    printed = [line.strip() for line in done.stderr.splitlines()]
    missing = [line for line in shown_after(command).splitlines() if line.strip() not in ("", "...")
               and line.strip() not in printed]
    assert not missing, f"{command}: the page shows lines it does not print: {missing}"
    got, fmpy_run = read_csv(tmp_path / "case1.csv"), read_csv(folder / "case1.csv")
    assert len(got) == len(fmpy_run) == 3001
    assert set(got.dtype.names) == set(fmpy_run.dtype.names)
    assert np.max(np.abs(got["time"] - fmpy_run["time"])) <= 1e-9
    for column in got.dtype.names[1:]:
        assert np.max(np.abs(got[column] - fmpy_run[column])) <= 1e-12, column


@needs_fmucheck
def test_the_compliance_checker_reports_no_error_for_any_fmu_and_the_page_lists_each(fmu_dir, tmp_path):
    """The page's command for one FMU, run for every FMU of the build: exit
    status 0, 101 rows, and the summary the page's table gives, which is no
    warning and no error from the FMU or from the checker."""
    assert len(commands(FMUCHECK)) == 3
    (command,) = [c for c in commands(FMUCHECK) if "QuadPayloadPlant.fmu" in c]
    table = {name: tuple(int(count) for count in counts) for name, *counts in
             re.findall(r"^\| `(\w+)\.fmu` \| (\d+) \| (\d+) \| (\d+) \|$", text(), re.M)}
    assert set(table) == {path.stem for path in fmu_dir.glob("*.fmu")}
    assert set(table.values()) == {(0, 0, 0)}
    (tmp_path / "build").symlink_to(fmu_dir.parent, target_is_directory=True)
    for name, counts in sorted(table.items()):
        each = command.replace("build/fmus/QuadPayloadPlant.fmu", f"build/fmus/{name}.fmu")
        each = each.replace("-o out.csv", f"-o {name}.csv")
        done = _run_fmucheck(each, tmp_path)
        assert done.returncode == 0, f"{each}\n{done.stderr[-3000:]}"
        assert _summary(done) == counts, (name, done.stderr[-3000:])
        assert len(read_csv(tmp_path / f"{name}.csv")) == 101, name


@needs_fmucheck
def test_the_compliance_checker_at_its_verbose_level_finds_no_message_to_warn_of(fmu_dir, tmp_path):
    """At log level 5 the checker reads every message the FMUs log against
    FMI 2.0's rules (a ``#`` of the text written ``##``): no FMU gives a
    warning or an error, the closed loop's container (``FMU#0``, as the
    page shows it) included, and its CSV is that of the default log level
    byte for byte."""
    (tmp_path / "build").symlink_to(fmu_dir.parent, target_is_directory=True)
    (command,) = [c for c in commands(FMUCHECK) if "-l 5" in c]
    shown = shown_after(command)
    assert re.search(r"Checker reported:\s+0 Warning\(s\)\s+0 Error\(s\)", shown), shown
    (loading,) = [line.strip() for line in shown.splitlines() if "FMU#0: loading" in line]
    for path in sorted(fmu_dir.glob("*.fmu")):
        each = command.replace("build/fmus/QuadPayloadClosedLoop.fmu", f"build/fmus/{path.name}")
        done = _run_fmucheck(each.replace("-o out.csv", "-o verbose.csv"), tmp_path)
        assert done.returncode == 0, f"{each}\n{done.stderr[-3000:]}"
        warnings = [line for line in done.stderr.splitlines() if line.startswith("[WARNING]")]
        assert _summary(done) == (0, 0, 0) and warnings == [], (path.name, warnings)
        if path.stem == "QuadPayloadClosedLoop":
            said = [line.strip() for line in (done.stdout + done.stderr).splitlines() if "FMU#0: loading" in line]
            assert len(said) == 1 and said[0].split(" from directory ")[0] == loading.split(" from directory ")[0]
            quiet = _run_fmucheck(each.replace(" -l 5", "").replace("-o out.csv", "-o quiet.csv"), tmp_path)
            assert quiet.returncode == 0 and _summary(quiet) == (0, 0, 0)
            assert (tmp_path / "verbose.csv").read_bytes() == (tmp_path / "quiet.csv").read_bytes()
