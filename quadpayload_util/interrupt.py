"""Ctrl-C that stops a run cleanly instead of inside an FMU.

Our FMUs run Python in the process's own interpreter, and Python delivers
SIGINT as a KeyboardInterrupt in whatever Python code runs next on the main
thread: often an FMU's ``do_step``.  pythonfmu turns that exception into
fmi2Fatal and, on the way, corrupts the interpreter's heap (see the note
above the FMI calls in fmus/fmi_slave.py): a segmentation fault a moment
later.  So while FMUs may run, SIGINT only sets a flag (:func:`deferred`),
and the master looks at it between communication steps; it then stops,
releases the FMUs and raises :class:`Interrupted` (a KeyboardInterrupt)
carrying the rows completed so far.  Outside those regions Ctrl-C raises
KeyboardInterrupt as usual, in the project's own code.

The command-line tools call :func:`install` first, so that a Ctrl-C while
they import is held too, and run their ``main`` through :func:`run_main`,
which turns any KeyboardInterrupt that reaches it into exit status 130
(128 + SIGINT, what a shell reports for a process that SIGINT ended)
without a traceback.
"""
import signal
import sys
import threading
from contextlib import contextmanager

#: the exit status of an interrupted command (128 + SIGINT, as a shell reports it)
EXIT_INTERRUPTED = 130


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run between two steps; ``result`` holds what it completed."""

    def __init__(self, result=None):
        super().__init__()
        self.result = result


class _State:
    def __init__(self):
        self.pending = False  # a SIGINT arrived that nobody has acted on yet
        self.depth = 0  # nested deferred() regions active
        self.forward = []  # callables told of each SIGINT (a child process to pass it to)
        self.installed = False


_STATE = _State()


def _handler(signum, frame):
    _STATE.pending = True
    for forward in list(_STATE.forward):
        forward()
    if _STATE.depth == 0:
        _STATE.pending = False
        raise KeyboardInterrupt


def _main_thread():
    return threading.current_thread() is threading.main_thread()


def install(early=()):
    """Take SIGINT for the rest of the process (a command-line tool's first
    call): held while its modules import, until :func:`run_main` starts.
    ``early``: the list a script's own first lines appended each SIGINT to,
    before it could import this module (importing the cosim package loads
    numpy and fmpy, long enough for a Ctrl-C); read after the handler is
    in place, so that no signal falls between the two."""
    if _main_thread() and not _STATE.installed:
        signal.signal(signal.SIGINT, _handler)
        _STATE.installed = True
        _STATE.depth += 1  # the imports count as a region; run_main ends it
    if early:
        _STATE.pending = True


def run_main(main, *args, message="interrupted"):
    """``main(*args)`` with Ctrl-C as exit status 130 and one line
    (``message``), never a traceback; SIGINT is ignored from then on,
    because the interpreter's exit frees the FMUs (Python code again).  A
    file that could not be written (a full disk: :class:`quadpayload_util.files.WriteError`,
    nothing half-written left) is one ``error:`` line and status 1, as
    docs/errors.md says."""
    from quadpayload_util.files import WriteError

    install()
    _STATE.depth -= 1
    try:
        if _STATE.pending:
            _STATE.pending = False
            raise KeyboardInterrupt
        status = main(*args)
    except KeyboardInterrupt:
        print(message, file=sys.stderr)
        status = EXIT_INTERRUPTED
    except WriteError as error:
        print(f"error: {error}", file=sys.stderr)
        status = 1
    finally:
        if _main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


@contextmanager
def deferred():
    """While the block runs, SIGINT only sets ``pending`` on the state this
    yields (FMUs run Python here: see the module's doc).  In the main thread
    only: elsewhere signals are not delivered anyway.  Nestable."""
    if not _main_thread():
        yield _State()
        return
    previous = None
    if not _STATE.installed:
        previous = signal.signal(signal.SIGINT, _handler)
    _STATE.depth += 1
    try:
        yield _STATE
    finally:
        _STATE.depth -= 1
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


@contextmanager
def held():
    """Hold SIGINT while the block runs, then act on it: a Ctrl-C that came
    meanwhile raises KeyboardInterrupt once the block is done, unless an
    enclosing region holds SIGINT (a command's imports, a run), which then
    finds it pending.  For imports that a user's own script sets off: a
    KeyboardInterrupt inside an extension module's import (numpy's) comes
    out as an ImportError with a traceback, not as the Ctrl-C it was."""
    outermost = _STATE.depth == 0
    with deferred():
        yield
    if outermost:
        check()


def pending():
    """A SIGINT arrived during a deferred region and nobody has acted on it yet."""
    return _STATE.pending


def take():
    """True, once, if a SIGINT arrived that nobody has acted on."""
    if _STATE.pending:
        _STATE.pending = False
        return True
    return False


def check():
    """Raise KeyboardInterrupt if a SIGINT arrived during a deferred region
    (a checkpoint between FMU calls, for loops outside the master)."""
    if take():
        raise KeyboardInterrupt


@contextmanager
def forwarding(callback):
    """Call ``callback()`` on each SIGINT while the block runs (to pass it to a child)."""
    _STATE.forward.append(callback)
    try:
        yield
    finally:
        _STATE.forward.remove(callback)
