"""Shared fixtures: FMUs built once per test session, from this checkout."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The FMUs, built by ``build_fmus.py`` into a fresh build folder (the
    SSPs land in its parent, beside this folder)."""
    out = tmp_path_factory.mktemp("build")
    subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out), "--no-readme"],
                   check=True, capture_output=True, text=True)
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
