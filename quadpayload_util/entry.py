"""The start of every command of a checkout: Ctrl-C held from the first line,
then the install checked, then the command's ``main`` run with Ctrl-C as
exit status 130.

A command (``python cosim/run.py``, ``python cosim/sweep.py``, ``python
build_fmus.py``, ``python benchmarks/bench_cosim.py``, ...) begins with::

    if __name__ == "__main__":
        import _entry  # this folder's way to this file (build_fmus.py: from quadpayload_util import entry)

        _entry.start(__file__)

and ends with ``sys.exit(_entry.run(main, message=...))``.  :func:`start`
first holds SIGINT (each Ctrl-C is kept, to be acted on once the command's
``main`` runs: importing the packages loads numpy and fmpy, long enough for
a Ctrl-C), then makes sure the installed packages are this checkout's
(:func:`guard`: one line and exit status 2 if not), then hands SIGINT to
:mod:`quadpayload_util.interrupt`, which holds it until :func:`run` starts
``main``.  Before the preamble only the interpreter's own start and the
loading of this small file run: a Ctrl-C then is still Python's.

A checkout's scripts import the project's packages as installed (``pip
install -e .``), never by editing ``sys.path``; so where nothing is
installed this file cannot be imported as a module of its package.  The
scripts of ``cosim/`` and ``benchmarks/`` therefore load it by its path,
through their folder's ``_entry.py`` (run by path, a script's folder is the
first on ``sys.path``), and it imports only the standard library until the
install is checked.  ``build_fmus.py``, at the top of the checkout, imports
it from its package.
"""
import importlib.util
import os
import signal
import sys

#: the exit status of a script run where the project is not installed (a command that cannot run as given)
EXIT_NOT_INSTALLED = 2
#: the packages a command imports, each checked to be the checkout's own
PACKAGES = ("cosim", "quadpayload_util")


def start(script, ignore_sigint=False):
    """Begin a command: hold Ctrl-C, check the install, then let
    :mod:`quadpayload_util.interrupt` hold Ctrl-C until :func:`run`.

    Parameters
    ----------
    script : str or path-like
        The command's file (``__file__``), in one of the checkout's top
        folders or at its top.
    ignore_sigint : bool, optional
        Ignore SIGINT instead (a worker process that runs the script's top,
        whose parent stops it).

    Raises
    ------
    SystemExit
        With status :data:`EXIT_NOT_INSTALLED` and one line on stderr when
        the project is not installed, or is installed from another checkout.
    """
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        guard(script)
        return
    early = []
    signal.signal(signal.SIGINT, lambda signum, frame: early.append(signum))
    guard(script)
    from quadpayload_util import interrupt

    interrupt.install(early)  # reads the list after its own handler is in place: no signal falls between


def run(main, *args, message="interrupted"):
    """``main(*args)`` as a command: :func:`quadpayload_util.interrupt.run_main`
    (Ctrl-C is ``message`` and exit status 130, a file not written is one
    ``error:`` line and status 1); returns the exit status."""
    from quadpayload_util import interrupt

    return interrupt.run_main(main, *args, message=message)


def checkout_of(script):
    """The folder of the packages ``script`` belongs with: its own folder for
    a script beside them (``build_fmus.py``, in a checkout or in
    site-packages), else its folder's parent (``cosim/run.py``,
    ``benchmarks/bench_cosim.py``)."""
    folder = os.path.dirname(os.path.abspath(script))
    return folder if os.path.isdir(os.path.join(folder, "cosim")) else os.path.dirname(folder)


def installed_root(package="cosim"):
    """The folder ``package`` is imported from (a checkout, or
    site-packages), found without importing it (its import loads numpy);
    raises ModuleNotFoundError if it is not importable."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.origin:
        raise ModuleNotFoundError(f"No module named {package!r}", name=package)
    return os.path.dirname(os.path.dirname(os.path.realpath(spec.origin)))


def problem(root):
    """Why the scripts of checkout ``root`` cannot run, or None: a package
    imported from elsewhere (an editable install of another checkout, or a
    copy installed into site-packages) would run that code, not this
    checkout's."""
    root = os.path.realpath(root)
    for package in PACKAGES:
        try:
            where = installed_root(package)
        except ModuleNotFoundError as error:  # another checkout's, older than this package
            return f"{error} (the installed project is not this checkout's)"
        if where != root:
            return (f"this checkout is {root}, but the package {package} is imported from {where}: "
                    f"run pip install -e . in {root} first")
    return None


def guard(script):
    """Exit with one line (status :data:`EXIT_NOT_INSTALLED`) unless the
    project is installed and is the checkout of ``script``."""
    root = os.path.realpath(checkout_of(script))
    try:
        installed_root()
    except ModuleNotFoundError as error:  # nothing installed: one line, not a traceback
        print(f"error: {error}: run pip install -e . in {root} first", file=sys.stderr)
        raise SystemExit(EXIT_NOT_INSTALLED) from None
    why = problem(root)
    if why is not None:
        print(f"error: {why}" + ("" if why.endswith("first") else f": run pip install -e . in {root} first"),
              file=sys.stderr)
        raise SystemExit(EXIT_NOT_INSTALLED)
