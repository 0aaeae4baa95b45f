"""Derive the equations (derive.py) and build RigidCablePlant.fmu with pythonfmu.

    python examples/byo_plant/build.py [--out FOLDER]
"""
import argparse
import importlib.util
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _derive():
    """derive.py beside this script, loaded by its path (so that this script runs from anywhere)."""
    spec = importlib.util.spec_from_file_location("byo_plant_derive", HERE / "derive.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build(out, equations=None):
    """Derive rod_equations.py afresh (or take its text, ``equations``, as
    derive.py's ``source()`` gave it) and build the FMU into folder ``out``;
    return the FMU's path.

    Raises
    ------
    RuntimeError
        If ``pythonfmu build`` fails (with its message).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as staging:
        staging = Path(staging)
        shutil.copy(HERE / "RigidCablePlant.py", staging)
        (staging / "rod_equations.py").write_text(_derive().source() if equations is None else equations)
        done = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(staging / "RigidCablePlant.py"),
                               "-d", str(out), str(staging / "rod_equations.py")], capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"pythonfmu build failed:\n{done.stdout}{done.stderr}")
    return out / "RigidCablePlant.fmu"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=".", help="folder of the FMU (default: the current folder)")
    try:
        print(f"wrote {build(parser.parse_args().out)}")
    except RuntimeError as error:
        sys.exit(f"error: {error}")
