"""The example notebooks run from top to bottom (nbclient, a Jupyter
kernel of this interpreter), and what they show is the command line's."""
import subprocess
from pathlib import Path

import pytest

from helpers import RUN

nbclient = pytest.importorskip("nbclient", reason="the test extra installs nbclient and ipykernel")
nbformat = pytest.importorskip("nbformat", reason="the test extra installs nbformat")

ROOT = Path(__file__).resolve().parents[2]


def execute(notebook, cwd, monkeypatch):
    # the kernel imports this checkout's cosim, as the tests do
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    nb = nbformat.read(notebook, as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(cwd)}}).execute()
    return nb


def _texts(nb):
    """The printed text of each code cell: what a reader sees beside the figures."""
    return ["".join(out.get("text", "") for out in cell.outputs if out.output_type == "stream")
            for cell in nb.cells if cell.cell_type == "code"]


def test_the_quickstart_is_committed_with_its_outputs():
    """A reader on GitHub sees the tables and the figures without running it:
    every code cell has its outputs, two of them figures, none an error, and
    no path of the machine that ran it."""
    nb = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    cells = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert cells and all(cell.outputs for cell in cells), "execute it and commit its outputs: docs/tests.md"
    outputs = [out for cell in cells for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"]
    assert len([out for out in outputs if "image/png" in out.get("data", {})]) == 2
    text = "".join(_texts(nb)) + "".join(out.get("data", {}).get("text/plain", "") for out in outputs)
    assert "every bound holds: True True" in text and str(ROOT) not in text and "/tmp/" not in text


def test_quickstart_compares_the_cdkf_and_the_ekf_as_run_py_does(tmp_path, monkeypatch):
    # the command line first: in a fresh checkout it builds the default build
    # folder, which the notebook then uses as it is (else the notebook's first
    # cell says that it builds, and its printed text is not the committed one)
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # this checkout's cosim, in the commands as in the kernel
    cli = tmp_path / "cli"
    for extra in ([], ["--estimator", "ekf"]):
        done = subprocess.run([*RUN, "case1", "--no-plot", "--out", str(cli), *extra], capture_output=True,
                              text=True, cwd=ROOT)
        assert done.returncode == 0, done.stderr
    nb = execute(ROOT / "examples" / "quickstart.ipynb", tmp_path, monkeypatch)
    # the committed outputs are what it prints now (4 significant digits:
    # a processor's last bits do not reach them); the wall time is no metric
    committed = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    assert _texts(nb) == _texts(committed), "the committed outputs are stale: execute it again (docs/tests.md)"
    outputs = [out for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"]
    images = [out for out in outputs if "image/png" in out.get("data", {})]
    assert len(images) == 2, "the case's figure and the estimators' figure"
    text = "".join(out.get("text", "") for out in outputs if out.output_type == "stream")
    assert "every bound holds: True True" in text
    # the notebook's CSVs are the command line's, byte for byte (the
    # notebook uses the default build folder, as run.py does here)
    for name in ("case1.csv", "case1_ekf.csv"):
        assert (tmp_path / "results" / name).read_bytes() == (cli / name).read_bytes(), name
