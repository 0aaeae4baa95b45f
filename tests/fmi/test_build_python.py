"""fmus/build_python.py: numpy for an interpreter started without the build's
site-packages.  Each case runs in a fresh ``python -I -S`` (no site module,
no environment variables, no user site): an interpreter that cannot import
numpy, as one started from a bare libpython in a venv-less host may be."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SITE = str(Path(np.__file__).resolve().parent.parent)
VERSION = f"{sys.version_info[0]}.{sys.version_info[1]}"

PROBE = """
import importlib.util, json, sys
sys.path.insert(0, {fmus!r})
import build_python
before = importlib.util.find_spec("numpy") is not None
try:
    added = build_python.find_numpy({resources!r})
    import numpy
    print(json.dumps({{"before": before, "added": added, "numpy": numpy.__file__}}))
except ImportError as error:
    print(json.dumps({{"before": before, "error": str(error)}}))
"""


def probe(tmp_path, record):
    resources = tmp_path / "resources"
    resources.mkdir()
    if record is not None:
        (resources / "build_python.txt").write_text(record)
    code = PROBE.format(fmus=str(ROOT / "fmus"), resources=str(resources))
    done = subprocess.run([sys.executable, "-I", "-S", "-c", code], capture_output=True, text=True, timeout=60,
                          env={})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), resources


def test_the_recorded_site_packages_make_numpy_importable(tmp_path):
    result, _ = probe(tmp_path, f"version {VERSION}\nsite-packages {tmp_path / 'gone'}\nsite-packages {SITE}\n")
    assert result["before"] is False  # the premise: this interpreter cannot import numpy
    assert result["added"] == [SITE]  # the missing folder is not added
    assert result["numpy"] == np.__file__


def test_another_pythons_site_packages_are_not_used(tmp_path):
    result, _ = probe(tmp_path, f"version 2.7\nsite-packages {SITE}\n")
    assert result["error"].startswith(f"numpy is missing: the Python {VERSION} that runs this FMU"), result
    assert "the build's site-packages are for Python 2.7, not this Python" in result["error"]
    assert "-m pip install numpy" in result["error"] and "or set QUADPAYLOAD_LIBPYTHON" in result["error"]


@pytest.mark.parametrize("record", ["missing site-packages", "no record"])
def test_the_message_says_where_it_looked(tmp_path, record):
    gone = tmp_path / "gone"
    result, resources = probe(tmp_path, f"version {VERSION}\nsite-packages {gone}\n"
                              if record == "missing site-packages" else None)
    if record == "missing site-packages":
        assert f"it is not in the build's site-packages either ({gone}: missing)" in result["error"], result
    else:
        assert f"the FMU records no site-packages ({resources / 'build_python.txt'})" in result["error"], result


def test_nothing_changes_where_numpy_is_importable(tmp_path):
    """Normal interpreter (site on): numpy is found, nothing is added."""
    resources = tmp_path / "resources"
    resources.mkdir()
    (resources / "build_python.txt").write_text(f"version {VERSION}\nsite-packages {tmp_path}\n")
    code = (f"import sys; sys.path.insert(0, {str(ROOT / 'fmus')!r}); import build_python; "
            f"before = list(sys.path); print(build_python.find_numpy({str(resources)!r}), sys.path == before)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.split() == ["[]", "True"], done.stdout + done.stderr
