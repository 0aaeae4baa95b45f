"""Progress bars for the steps that take longer than a few seconds (the
animation's frames, a long run's communication steps, the benchmarks).

tqdm draws them where it is installed (it comes with the ``sweep`` and
``test`` extras); without it, or when the output is not a terminal (tqdm's
``disable=None``), nothing is drawn and nothing is printed: a log file or a
test's captured output stays as it was.
"""
import sys


class _NoBar:
    """What :func:`bar` returns where no bar is drawn: every call does nothing."""

    n = 0

    def update(self, n=1):
        self.n += n

    def set_postfix_str(self, *args, **kwargs):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def bar(total=None, desc=None, unit="it", delay=0.0, file=None):
    """A progress bar on stderr (a :class:`tqdm.tqdm`), or one that draws
    nothing where tqdm is not installed.

    Parameters
    ----------
    total : float, optional
        The count at the end (frames, simulated seconds).
    desc : str, optional
        What is counted, before the bar.
    unit : str
        The unit of the count.
    delay : float
        Seconds before the bar first shows: a step that ends sooner shows none.
    file : file object, optional
        Where the bar goes (default: ``sys.stderr``).

    Returns
    -------
    tqdm.tqdm or an object with the same ``update`` and ``close``
    """
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    # disable=None: no bar unless the output is a terminal
    return tqdm(total=total, desc=desc, unit=unit, delay=delay, disable=None, leave=False, dynamic_ncols=True,
                file=file if file is not None else sys.stderr)
