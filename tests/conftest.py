"""Shared fixtures: FMUs built once per test session, from this checkout."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The FMUs, built by ``build_fmus.py`` into a fresh build folder (the
    SSPs land in its parent, beside this folder): once per test run, which
    pytest-xdist's workers share (the first to come builds, under a lock,
    the others wait for it)."""
    from filelock import FileLock

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the run's folder, above each worker's own
    out = root / "build"
    with FileLock(str(root / "build.lock")):
        if not (out / "built").is_file():
            shutil.rmtree(out, ignore_errors=True)  # a build that another worker left half done
            subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out), "--no-readme"],
                           check=True, capture_output=True, text=True)
            (out / "built").write_text("")
    return out / "fmus"


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir):
    from cosim.system import PLANAR

    return {name: fmu_dir / file for name, file in PLANAR.fmus.items()}


@pytest.fixture(params=[True, False], ids=["logging-on", "logging-off"])
def logging_on(request, monkeypatch):
    """Run a test with the FMUs' logging on and off (helpers.Instance's
    loggingOn): an FMU's errors, and its statuses, must not depend on it."""
    import helpers

    monkeypatch.setattr(helpers, "LOGGING_ON", request.param)
    return request.param


#: ``python -m pytest -m quick``: the first check of an install, about a
#: minute on 2 cores (187 tests): the FMUs built and run against their references, each
#: model against its independent reference, the cases meeting their bounds
#: through fmpy and the command line, the stored tier, the pages' links.
#: Whole files by name, single tests by ``file::name`` (every parameter).
QUICK = (
    "test_references.py", "test_stored.py", "test_docs.py", "test_plant_model.py", "test_estimator_model.py",
    "test_api.py::test_simulate_writes_run_pys_bytes_for_every_case",
    "test_api.py::test_metrics_and_ok_judge_the_run_by_the_cases_bounds",
    "test_cli.py::test_run_writes_the_scripts_files_and_prints_its_table",
    "test_controller_model.py::test_case1_meets_targets", "test_controller_model.py::test_case2_meets_targets",
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        file = Path(str(item.fspath)).name
        name = item.originalname or item.name
        if file in QUICK or f"{file}::{name}" in QUICK:
            item.add_marker(pytest.mark.quick)
