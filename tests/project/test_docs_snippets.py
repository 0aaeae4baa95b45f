"""docs/api.md's Python snippets run as written, each as a script file in a
fresh folder (the sweep's as the page says to save it), with the FMUs of
this test session (QUADPAYLOAD_BUILD_DIR: no build of their own)."""
import importlib.util
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "api.md"
#: a snippet's line that needs an optional package, and that package
OPTIONAL = {"to_pandas()": "pandas"}


def snippets():
    return re.findall(r"```python\n(.*?)```", PAGE.read_text(), re.S)


def as_run_here(code):
    """The snippet, less the lines whose optional package is not installed (they say so)."""
    lines = []
    for line in code.splitlines():
        needs = [package for call, package in OPTIONAL.items() if call in line]
        if needs and importlib.util.find_spec(needs[0]) is None:
            assert "only if" in line and needs[0] in line, f"docs/api.md: {line!r} does not say it needs {needs[0]}"
            continue
        lines.append(line)
    return "\n".join(lines) + "\n"


def run_script(code, folder, fmu_dir, name="snippet.py", timeout=900):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results").mkdir(exist_ok=True)
    script = folder / name
    script.write_text(code)
    env = dict(os.environ, QUADPAYLOAD_BUILD_DIR=str(fmu_dir.parent), PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(script)], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=timeout)


def _sweep_script():
    (code,) = [c for c in snippets() if "cosim.sweep(" in c]
    return code


def test_the_simulate_snippets_run_as_written(tmp_path, fmu_dir):
    code, *others = [c for c in snippets() if "cosim.simulate(" in c]
    done = run_script(as_run_here(code), tmp_path / "simulate", fmu_dir)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "peak |x_Q|" in done.stdout
    assert (tmp_path / "simulate" / "results" / "case1.csv").stat().st_size > 0
    assert (tmp_path / "simulate" / "results" / "case1.mp4").stat().st_size > 0
    assert others, "docs/api.md shows a RunSpec run too"
    for i, code in enumerate(others):  # each a script of its own
        done = run_script(as_run_here(code), tmp_path / f"simulate{i}", fmu_dir)
        assert done.returncode == 0, (code, done.stderr[-3000:])


def test_the_sweep_script_runs_as_written_and_its_result_reads(tmp_path, fmu_dir):
    """The page's script, then the lines that read its result, in one file."""
    code = _sweep_script()
    assert 'if __name__ == "__main__":' in code
    (reading,) = [c for c in snippets() if c.startswith("sweep.folder")]
    body = textwrap.indent(as_run_here(reading), "    ")
    done = run_script(code + body, tmp_path / "sweep", fmu_dir, name="sweep_case1.py")
    assert done.returncode == 0, done.stderr[-3000:]
    # the mass estimate on: every run of the varied payloads meets every bound
    assert "20 of 20 runs meet every bound" in done.stdout
    assert (tmp_path / "sweep" / "results" / "sweep-case1" / "runs.csv").is_file()


def test_without_the_guard_a_worker_says_what_to_do(tmp_path, fmu_dir):
    """The same call at the script's top level: each worker that imports the
    script stops with one line naming the script and the guard."""
    code = _sweep_script()
    head, body = code.split('if __name__ == "__main__":\n', 1)
    script = head + textwrap.dedent(body).replace("runs=20", "runs=2")
    done = run_script(script, tmp_path / "unguarded", fmu_dir, name="unguarded.py", timeout=300)
    assert done.returncode != 0
    expected = (f"error: cosim.sweep was called while a worker process imports {tmp_path / 'unguarded' / 'unguarded.py'}"
                ': put the call under if __name__ == "__main__":')
    assert expected in done.stderr, done.stderr[-3000:]


def test_the_guard_check_is_quiet_in_a_script_and_after_a_workers_import():
    from cosim.sweeps.api import worker_import_problem

    main = type(sys)("__main__")
    assert worker_import_problem({"__main__": main}) is None  # a script run by python
    assert worker_import_problem({"__main__": main, "__mp_main__": main}) is None  # a worker, imported
    half = type(sys)("__mp_main__")
    half.__file__ = "/x/run.py"
    assert "imports /x/run.py: put the call under" in worker_import_problem({"__main__": main, "__mp_main__": half})
