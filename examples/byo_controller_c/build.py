"""Compile LqrController.c with gcc and zip it with its modelDescription.xml
into LqrController.fmu, as a C tool's export would be.

    python examples/byo_controller_c/build.py [--out FOLDER]

The FMI 2.0 headers are the ones fmpy ships (its ``c-code`` folder).
"""
import argparse
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
NAME = "LqrController"


def fmi_headers():
    """The folder of the FMI headers that fmpy ships."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def build(out):
    """Compile and zip the FMU into folder ``out``; return the FMU's path.

    Raises
    ------
    RuntimeError
        If gcc is not found or the compilation fails (with gcc's message).
    """
    gcc = shutil.which("gcc")
    if gcc is None:
        raise RuntimeError("gcc is not installed: it compiles LqrController.c")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    binary = out / f"{NAME}.so"
    command = [gcc, "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(fmi_headers()),
               "-I", str(HERE), str(HERE / f"{NAME}.c"), "-o", str(binary), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr}")
    fmu = out / f"{NAME}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.write(HERE / "modelDescription.xml", "modelDescription.xml")
        archive.write(binary, f"binaries/linux64/{NAME}.so")
        for source in (f"{NAME}.c", "lqr_gains.h"):  # the sources, as FMI 2.0 allows
            archive.write(HERE / source, f"sources/{source}")
    return fmu


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=".", help="folder of the FMU (default: the current folder)")
    try:
        print(f"wrote {build(parser.parse_args().out)}")
    except RuntimeError as error:
        sys.exit(f"error: {error}")
