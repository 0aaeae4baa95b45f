"""Shared fixtures: FMUs built once per test session, from this checkout."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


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
