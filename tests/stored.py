"""The tolerance tier of results stored in the repository.

A result computed now and compared with one stored in the repository (a
reference CSV, ``benchmarks/cases.json``, a table of a page) was stored on
another machine: its last bits passed through libm's transcendental functions
and numpy's and LAPACK's SIMD reductions, whose roundings differ between
processors.  Such a comparison holds within :data:`STORED_RTOL` of the
quantity's scale, never bit for bit (docs/tests.md, "Tolerance tiers", says
how the figure was measured).  Two runs on one machine are still compared
byte for byte, with each other.
"""
import math

import numpy as np

#: Relative tolerance of a stored float: 1e4 times the largest relative move
#: a 1-ulp change of an input gives any case's metrics or trajectories
#: (1.1e-13, measured over cases 1-7: docs/tests.md), far below what a change
#: of the models moves them (1e-6 and more).
STORED_RTOL = 1e-9
#: Absolute floor, in the quantity's SI unit: a metric that is a small
#: difference of large numbers (``|z_Q - z_d|`` at the end, 2e-5 m) keeps
#: the absolute rounding of its terms (1e-16 m), not a relative one.
STORED_ATOL = 1e-12


def stored_close(actual, stored, rtol=STORED_RTOL, atol=STORED_ATOL, where="value"):
    """Where ``actual`` differs from ``stored`` beyond the stored tier.

    Parameters
    ----------
    actual, stored : float, int, bool, str, None, list, tuple or dict
        The result computed now and the one read from the repository, nested
        alike.  Floats compare within ``atol + rtol * |stored|``; everything
        else (labels, units, flags, counts, the nesting) exactly.
    rtol, atol : float
        The tolerances (:data:`STORED_RTOL`, :data:`STORED_ATOL`).
    where : str
        The name of the whole, for the messages.

    Returns
    -------
    list of str
        One line per difference, naming where it is; empty if none.
    """
    if isinstance(stored, bool) or isinstance(actual, bool) or stored is None or isinstance(stored, str):
        return [] if type(actual) is type(stored) and actual == stored else [f"{where}: {actual!r} != {stored!r}"]
    if isinstance(stored, (int, float)) and isinstance(actual, (int, float)):
        if isinstance(stored, int) and isinstance(actual, int):
            return [] if actual == stored else [f"{where}: {actual} != {stored}"]
        if math.isnan(stored) or math.isnan(actual):
            return [] if math.isnan(stored) and math.isnan(actual) else [f"{where}: {actual!r} != {stored!r}"]
        if abs(actual - stored) <= atol + rtol * abs(stored):
            return []
        return [f"{where}: {actual!r} != {stored!r} (relative {abs(actual - stored) / max(abs(stored), 1e-300):.2e}, "
                f"allowed {rtol:g} + {atol:g})"]
    if isinstance(stored, dict) and isinstance(actual, dict):
        if sorted(actual) != sorted(stored):
            return [f"{where}: keys {sorted(actual)} != {sorted(stored)}"]
        return [line for key in stored for line in stored_close(actual[key], stored[key], rtol, atol, f"{where}[{key!r}]")]
    if isinstance(stored, (list, tuple)) and isinstance(actual, (list, tuple)):
        if len(actual) != len(stored):
            return [f"{where}: {len(actual)} items != {len(stored)}"]
        return [line for i, (a, s) in enumerate(zip(actual, stored))
                for line in stored_close(a, s, rtol, atol, f"{where}[{i}]")]
    return [f"{where}: {type(actual).__name__} {actual!r} != {type(stored).__name__} {stored!r}"]


def assert_stored_close(actual, stored, rtol=STORED_RTOL, atol=STORED_ATOL, where="value"):
    """Assert ``actual`` is ``stored`` within the stored tier (:func:`stored_close`)."""
    differences = stored_close(actual, stored, rtol, atol, where)
    assert not differences, "\n".join(differences[:10]) + (f"\n... {len(differences)} in all"
                                                             if len(differences) > 10 else "")


def columns_deviation(actual, stored):
    """The largest ``|actual - stored|`` of each column over the column's
    largest ``|stored|`` (1 where the column is all zero): a trajectory's
    rounding is relative to its scale, not to each sample (a swing angle
    crosses zero)."""
    actual, stored = np.asarray(actual, float), np.asarray(stored, float)
    scale = np.max(np.abs(stored), axis=0)
    scale[scale == 0] = 1.0
    return np.max(np.abs(actual - stored), axis=0) / scale


def assert_columns_close(actual, stored, names, rtol=STORED_RTOL, where="rows"):
    """Assert two tables of rows (same shape) agree column by column within
    ``rtol`` of each column's scale (:func:`columns_deviation`)."""
    actual, stored = np.asarray(actual, float), np.asarray(stored, float)
    assert actual.shape == stored.shape, f"{where}: shape {actual.shape} != {stored.shape}"
    deviation = columns_deviation(actual, stored)
    bad = {name: float(d) for name, d in zip(names, deviation) if not d <= rtol}
    assert not bad, f"{where}: columns beyond {rtol:g} of their scale: {bad}"
