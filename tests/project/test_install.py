"""The project is imported as installed (``pip install -e .``), never by
editing ``sys.path``: the scripts run by path from a checkout import this
checkout's packages, and say in one line what to do where the project is not
installed, or is installed from another checkout."""
import ast
import importlib.metadata
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: the FMUs' own bookkeeping of their resources folder on sys.path (see
#: fmus/build.py's ENTRY_SCRIPT and the slaves): the one sys.path that is edited
FMU_BOOKKEEPING = {"fmus/fmi_slave.py", "fmus/fmi3_slave.py", "fmus/build_python.py"}
#: being changed on another branch (issue 20's benchmark half); drop it from here once merged
SCRIPTS = ["cosim/run.py", "cosim/sweep.py", "benchmarks/bench_ekf.py", "benchmarks/case5_wind.py",
           "benchmarks/envelope.py", "benchmarks/report.py", "benchmarks/cases_report.py"]
NOT_INSTALLED = 2
MUTATORS = {"insert", "append", "extend", "remove", "pop", "clear", "reverse", "sort"}


def _sources():
    for folder in ("cosim", "fmus", "benchmarks", "tests", "examples"):
        yield from sorted((ROOT / folder).rglob("*.py"))
    yield from sorted(ROOT.glob("*.py"))


def _edits_sys_path(tree):
    """The lines of code (not of strings: the programs the tests run in
    other interpreters are strings) that change ``sys.path``."""
    lines = []
    for node in ast.walk(tree):
        target = None
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in MUTATORS:
            target = node.func.value  # sys.path.insert(...), .append, ...
        elif isinstance(node, (ast.Assign, ast.AugAssign)):
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                target = t.value if isinstance(t, ast.Subscript) else t
        if (isinstance(target, ast.Attribute) and target.attr == "path" and isinstance(target.value, ast.Name)
                and target.value.id == "sys"):
            lines.append(node.lineno)
    return sorted(lines)


def test_no_module_edits_sys_path():
    found = {}
    for path in _sources():
        name = path.relative_to(ROOT).as_posix()
        if name in FMU_BOOKKEEPING or name.startswith("build/"):
            continue
        lines = _edits_sys_path(ast.parse(path.read_text(), str(path)))
        if lines:
            found[name] = lines
    assert found == {}, f"sys.path edited at {found}: use the install (pyproject.toml) or pytest's pythonpath"


def test_the_check_finds_an_edit():
    assert _edits_sys_path(ast.parse("import sys\nsys.path.insert(0, 'x')\nsys.path[:0] = ['y']\n")) == [2, 3]
    assert _edits_sys_path(ast.parse("code = 'import sys; sys.path.insert(0, root)'\n")) == []
    assert _edits_sys_path(ast.parse("import sys\nn = sys.path.count('x')\nsys.path.append('z')\n")) == [3]


def test_no_module_on_a_scripts_path_shadows_another():
    """``python cosim/run.py`` puts cosim/ first on sys.path (and a benchmark
    benchmarks/, and pytest tests/): none of their modules may take the name
    of a module of the standard library or of an installed distribution."""
    installed = set(importlib.metadata.packages_distributions())
    for folder in ("cosim", "benchmarks", "tests"):
        names = {p.stem for p in (ROOT / folder).glob("*.py")} | {
            p.name for p in (ROOT / folder).iterdir() if (p / "__init__.py").exists()}
        clashes = sorted(n for n in names if n in sys.stdlib_module_names or n in installed)
        assert clashes == [], f"{folder}/ holds {clashes}, which shadow modules of the same names"


def test_the_packaging_installs_what_the_scripts_import(tmp_path):
    """From outside the checkout, the installed packages and modules are this checkout's."""
    code = ("import cosim, fmus, quadpayload_util, build_fmus, build_fmus3\n"
            "for m in (cosim, fmus, quadpayload_util, build_fmus, build_fmus3): print(m.__file__)")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert done.returncode == 0, f"{done.stderr}\n(the project is not installed: pip install -e {ROOT})"
    files = [Path(line).resolve() for line in done.stdout.split()]
    assert files == [ROOT / "cosim" / "__init__.py", ROOT / "fmus" / "__init__.py", ROOT / "quadpayload_util" / "__init__.py",
                     ROOT / "build_fmus.py", ROOT / "build_fmus3.py"], f"installed from elsewhere: pip install -e {ROOT}"


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_script_where_nothing_is_installed_says_what_to_do(script):
    """-S: no site-packages, so neither the install nor numpy: the first
    thing missing is the project's package, said in one line, status 2."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-S", str(ROOT / script)], capture_output=True, text=True, env=env,
                          cwd=ROOT)
    assert done.returncode == NOT_INSTALLED, done.stderr
    assert done.stderr == f"error: No module named 'cosim': run pip install -e . in {ROOT} first\n"
    assert done.stdout == ""


@pytest.mark.parametrize("script", ["cosim/run.py", "benchmarks/bench_ekf.py"])
def test_a_script_where_another_checkout_is_installed_says_so(script, tmp_path):
    """Another checkout's package first on the path (as its editable
    install would put it): the script would run that code; it refuses."""
    other = tmp_path / "other"
    (other / "cosim").mkdir(parents=True)
    (other / "cosim" / "__init__.py").write_text("")
    done = subprocess.run([sys.executable, str(ROOT / script)], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(other)))
    assert done.returncode == NOT_INSTALLED, done.stderr
    assert done.stderr == (f"error: this checkout is {ROOT}, but the package cosim is imported from {other}: "
                           f"run pip install -e . in {ROOT} first\n")
    # its cosim is this checkout's, its utilities another's: one line too
    shutil.rmtree(other / "cosim")
    (other / "quadpayload_util").mkdir()
    (other / "quadpayload_util" / "__init__.py").write_text("")
    done = subprocess.run([sys.executable, str(ROOT / script)], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=os.pathsep.join([str(other), str(ROOT)])))
    assert done.returncode == NOT_INSTALLED, done.stderr
    assert done.stderr == (f"error: this checkout is {ROOT}, but the package quadpayload_util is imported from "
                           f"{other}: run pip install -e . in {ROOT} first\n")
