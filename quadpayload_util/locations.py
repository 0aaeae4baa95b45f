"""Where the built FMUs and the systems' SSPs live, with or without a checkout.

In a checkout (``pip install -e .``): its ``build/`` folder, FMUs in
``build/fmus`` and ``build/fmus3``, the SSPs in ``build/``.  Installed from a
wheel there is no checkout, and site-packages is no place to write into: the
build folder is then the per-user data folder, ``$XDG_DATA_HOME/quadpayload``
(``~/.local/share/quadpayload`` when the variable is unset).  Either way
``QUADPAYLOAD_BUILD_DIR`` names another build folder (what ``quadpayload
build --out DIR`` wrote): the default of the build, of ``run.py --fmus`` and
of ``cosim.simulate``.
"""
import os
from pathlib import Path

#: the folder that holds the packages cosim and fmus: a checkout, or site-packages
ROOT = Path(__file__).resolve().parent.parent
#: the environment variable that names the build folder
BUILD_DIR_VARIABLE = "QUADPAYLOAD_BUILD_DIR"


def is_checkout(root=ROOT):
    """Whether ``root`` is the project's source tree (a git checkout or an
    unpacked sdist), not the site-packages a wheel was installed into."""
    root = Path(root)
    return (root / "pyproject.toml").is_file() and (root / "build_fmus.py").is_file()


def user_data_dir(environ=None):
    """``$XDG_DATA_HOME/quadpayload``, or ``~/.local/share/quadpayload``
    (the XDG base directory specification's default)."""
    environ = os.environ if environ is None else environ
    base = environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "quadpayload"


def build_dir(environ=None, root=ROOT):
    """The build folder: the SSPs in it, the FMUs in its ``fmus`` and ``fmus3``.

    Parameters
    ----------
    environ : mapping, optional
        The environment (default ``os.environ``): ``QUADPAYLOAD_BUILD_DIR``
        names the build folder.
    root : Path, optional
        The folder of the packages (default: this installation's).

    Returns
    -------
    Path
        ``QUADPAYLOAD_BUILD_DIR`` if set; else the checkout's ``build/``;
        else :func:`user_data_dir`.
    """
    environ = os.environ if environ is None else environ
    named = environ.get(BUILD_DIR_VARIABLE)
    if named:
        return Path(named).expanduser().absolute()
    return Path(root) / "build" if is_checkout(root) else user_data_dir(environ)


def fmu_dir(environ=None, root=ROOT):
    """The FMI 2.0 FMUs' folder, ``build_dir()/fmus``."""
    return build_dir(environ, root) / "fmus"


def build_command(root=ROOT):
    """The command that builds the FMUs, as a user types it here: the
    checkout's script, or the installed console command."""
    return "python build_fmus.py" if is_checkout(root) else "quadpayload build"
