"""Installed from its wheel, with no checkout: ``quadpayload build`` writes
the FMUs into the per-user folder (never into site-packages), and
``quadpayload run`` and ``cosim.simulate`` find them there from any folder.

The wheel is built from a copy of this checkout's files with pip (PEP 517,
setuptools from PyPI in pip's isolated build environment) and installed
into a fresh virtual environment whose dependencies are this interpreter's
(``--system-site-packages``: installing numpy, scipy, matplotlib and fmpy
from PyPI into it takes minutes); only the wheel goes into it.  About a
minute and a half on 2 cores, most of it the build of the three FMUs case 1
needs.
"""
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from helpers import RUN

ROOT = Path(__file__).resolve().parents[2]


def _copy_checkout(to):
    """The checkout's files as they are now (tracked and new, none that git
    ignores: no build/, no results/), copied into ``to``."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.split(b"\0")
    for name in filter(None, files):
        source, target = ROOT / os.fsdecode(name), to / os.fsdecode(name)
        if source.is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(source.read_bytes())


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the venv's bin folder, an environment with no checkout in sight, the wheel)."""
    top = tmp_path_factory.mktemp("wheel")
    _copy_checkout(top / "src")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(top / "src"), "-w",
                           str(top / "dist")], capture_output=True, text=True)
    if done.returncode != 0 and "Could not find a version that satisfies the requirement setuptools" in done.stderr:
        pytest.skip("pip's isolated build needs setuptools from PyPI, which is not reachable")
    assert done.returncode == 0, done.stderr
    (wheel,) = (top / "dist").glob("quadpayload_fmi-*.whl")
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(top / "venv")], check=True)
    bin_dir = top / "venv" / "bin"
    # --ignore-installed: the environment's own quadpayload-fmi (this checkout, editable) would
    # otherwise satisfy the requirement and the wheel would not be installed at all
    done = subprocess.run([str(bin_dir / "python"), "-m", "pip", "install", "-q", "--no-deps", "--ignore-installed",
                           str(wheel)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "XDG_DATA_HOME", "QUADPAYLOAD_BUILD_DIR")}
    env["HOME"] = str(top / "home")
    (top / "home").mkdir()
    return bin_dir, env, wheel, top


def test_the_wheel_holds_the_packages_the_build_scripts_and_the_c_layer(installed):
    _, _, wheel, _ = installed
    names = zipfile.ZipFile(wheel).namelist()
    for needed in ("quadpayload_util/locations.py", "quadpayload_util/entry.py", "cosim/run.py", "cosim/assembly.py",
                   "fmus/build.py", "fmus/plant/model.py", "build_fmus.py", "build_fmus3.py",
                   "fmus/native/contract.c", "fmus/native/contract_common.h", "fmus/native/python_loader.c"):
        assert needed in names, needed
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names)
    assert not [n for n in names if n.startswith(("tests/", "build/", "results/", "benchmarks/"))]


def test_build_and_run_from_any_folder_without_a_checkout(installed, tmp_path, fmu_dir):
    bin_dir, env, _, top = installed
    elsewhere = tmp_path / "somewhere"
    elsewhere.mkdir()
    # the installed package, not this checkout's, is what runs
    where = subprocess.run([str(bin_dir / "python"), "-c", "import cosim, cosim.system as s; "
                            "print(cosim.__file__); print(s.FMU_DIR)"], cwd=elsewhere, env=env, capture_output=True,
                           text=True, check=True).stdout.split()
    assert Path(where[0]).is_relative_to(top / "venv")
    user = top / "home" / ".local" / "share" / "quadpayload"
    assert Path(where[1]) == user / "fmus"

    # the four FMUs case 1 runs, FMI 2.0 (the whole build is the same, longer)
    done = subprocess.run([str(bin_dir / "quadpayload"), "build", "--fmi", "2", "plant", "estimator", "trajectory", "controller"],
                          cwd=elsewhere, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert {p.name for p in (user / "fmus").glob("*.fmu")} >= {"QuadPayloadPlant.fmu", "CableAngleCDKF.fmu",
                                                               "PayloadController.fmu", "ReferenceTrajectory.fmu"}
    assert (user / "case1.ssp").is_file()
    site = next((top / "venv" / "lib").glob("python3*/site-packages"))
    assert not (site / "build").exists() and not list(site.rglob("*.fmu"))

    done = subprocess.run([str(bin_dir / "quadpayload"), "run", "case1", "--stop-time", "2"], cwd=elsewhere, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "Case 1" in done.stdout and (elsewhere / "results" / "case1.png").is_file()
    # the same bytes as this checkout's run of the same command (same machine)
    here = subprocess.run([*RUN, "case1", "--stop-time", "2", "--no-plot", "--out", str(tmp_path / "checkout"),
                           "--fmus", str(fmu_dir)], capture_output=True, text=True, cwd=ROOT)
    assert here.returncode == 0, here.stderr
    assert (elsewhere / "results" / "case1.csv").read_bytes() == (tmp_path / "checkout" / "case1.csv").read_bytes()

    # cosim.simulate finds a build folder QUADPAYLOAD_BUILD_DIR names (HOME elsewhere: not the default)
    env_named = dict(env, HOME=str(tmp_path), QUADPAYLOAD_BUILD_DIR=str(user))
    done = subprocess.run([str(bin_dir / "python"), "-c", "import cosim; s = cosim.simulate('case1', stop_time=2); "
                           "print(s.error, len(s.column('time')))"], cwd=elsewhere, env=env_named,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["None", "201"] and not (tmp_path / ".local").exists()
