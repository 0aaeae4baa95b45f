"""The scripts of a checkout (``python cosim/run.py``, ``python
benchmarks/bench_ekf.py``, ...) import the project's packages as installed
(``pip install -e .``), never by editing ``sys.path``; :func:`require` makes
sure the installed ones are this checkout's, and says so in one line if not.

A script runs :func:`guard` before anything of the project: the scripts in
cosim/ as ``import checkout; checkout.guard(__file__)`` (run by path, their
folder is the first on ``sys.path``), the benchmarks by importing
benchmarks/_project.py, which loads this file by its path.  Either way this
module is this checkout's own file, importable where nothing is installed.
"""
import sys
from pathlib import Path

#: the exit status of a script run where the project is not installed (a command that cannot run as given)
EXIT_NOT_INSTALLED = 2


def installed_root():
    """The checkout the imported ``cosim`` package lives in."""
    import cosim

    return Path(cosim.__file__).resolve().parent.parent


def problem(root):
    """Why the scripts of checkout ``root`` cannot run, or None: the
    package ``cosim`` imported from elsewhere (an editable install of
    another checkout, or a copy installed into site-packages) would run
    that code, not this checkout's."""
    root = Path(root).resolve()
    where = installed_root()
    if where == root:
        return None
    return (f"this checkout is {root}, but the package cosim is imported from {where}: "
            f"run pip install -e . in {root} first")


def guard(script):
    """Exit with one line (status :data:`EXIT_NOT_INSTALLED`) unless the
    project is installed and is the checkout of ``script`` (a file in one of
    its top folders)."""
    root = Path(script).resolve().parent.parent
    try:
        import cosim  # noqa: F401
    except ModuleNotFoundError as error:  # nothing installed: one line, not a traceback
        print(f"error: {error}: run pip install -e . in {root} first", file=sys.stderr)
        raise SystemExit(EXIT_NOT_INSTALLED) from None
    require(root)


def require(root):
    """Exit with one line (status :data:`EXIT_NOT_INSTALLED`) unless the
    installed package is checkout ``root``'s."""
    why = problem(root)
    if why is not None:
        print(f"error: {why}", file=sys.stderr)
        raise SystemExit(EXIT_NOT_INSTALLED)
