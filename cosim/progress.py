"""Progress bars for the steps that take longer than a few seconds (the
animation's frames, a long run's communication steps, the benchmarks).

tqdm draws them where it is installed (it comes with the ``sweep`` and
``test`` extras); without it, or when the output is not a terminal, nothing
is drawn and nothing is printed: a log file or a test's captured output
stays as it was.  A bar shows only once its step has lasted ``delay``
seconds, and tqdm is imported only then: a short run pays nothing for it.
"""
import sys
import time


class _NoBar:
    """What :func:`bar` returns where no bar is drawn: every call does nothing."""

    n = 0

    def update(self, n=1):
        self.n += n

    def set_description_str(self, *args, **kwargs):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class _LaterBar(_NoBar):
    """A bar that draws nothing until ``delay`` seconds have passed, then a
    tqdm bar from the count reached (so a step that ends sooner shows none)."""

    def __init__(self, options, delay):
        self.options, self.delay = options, delay
        self.start = time.perf_counter()
        self.shown = None
        self.n = 0
        self.description = options.pop("desc", None)

    def update(self, n=1):
        self.n += n
        if self.shown is None and time.perf_counter() - self.start >= self.delay:
            try:
                from tqdm import tqdm
            except ImportError:
                self.delay = float("inf")  # no tqdm: never try again
                return
            self.shown = tqdm(initial=self.n, desc=self.description, **self.options)
        elif self.shown is not None:
            self.shown.update(n)

    def set_description_str(self, text, refresh=True):
        self.description = text
        if self.shown is not None:
            self.shown.set_description_str(text, refresh=refresh)

    def close(self):
        if self.shown is not None:
            self.shown.close()


def bar(total=None, desc=None, unit="it", delay=0.0, file=None):
    """A progress bar on stderr (tqdm's), or one that draws nothing where
    tqdm is not installed or ``file`` is not a terminal.

    Parameters
    ----------
    total : float, optional
        The count at the end (frames, steps).
    desc : str, optional
        What is counted, before the bar.
    unit : str
        The unit of the count.
    delay : float
        Seconds before the bar first shows (at an ``update``): a step that
        ends sooner shows none and imports nothing.
    file : file object, optional
        Where the bar goes (default: ``sys.stderr``).

    Returns
    -------
    object
        With tqdm's ``update(n)``, ``set_description_str(text)``, ``close()``
        and ``n``; usable in a ``with`` statement.
    """
    file = sys.stderr if file is None else file
    try:
        terminal = file.isatty()
    except (AttributeError, ValueError):  # no isatty, or a closed file
        terminal = False
    if not terminal:
        return _NoBar()
    return _LaterBar(dict(total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True, file=file), delay)


def write(text, file=None):
    """Print a line (to stdout by default) without breaking a bar on the
    terminal: through tqdm's ``write`` once tqdm is in use, else ``print``."""
    tqdm = sys.modules.get("tqdm")
    if tqdm is not None and getattr(tqdm, "tqdm", None) is not None:
        tqdm.tqdm.write(text, file=file if file is not None else sys.stdout)
        (file or sys.stdout).flush()
    else:
        print(text, file=file, flush=True)
