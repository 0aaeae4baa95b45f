"""The stored tier (tests/stored.py): what it lets through and what it catches."""
import gzip

import numpy as np
import pytest

from helpers import DATA
from stored import STORED_RTOL, assert_columns_close, assert_stored_close, stored_close


def test_a_last_bit_passes_and_a_model_change_is_caught():
    row = ["peak |x_Q|", 0.3875174590366839, "m", "<= 1", True]
    assert_stored_close(["peak |x_Q|", 0.387517459036684, "m", "<= 1", True], row)  # a processor's last bit
    with pytest.raises(AssertionError, match=r"\[1\]: 0.38751747 != 0.3875174590366839 \(relative 2.83e-08"):
        assert_stored_close(["peak |x_Q|", 0.38751747, "m", "<= 1", True], row)
    assert stored_close({"a": [1.0, 2]}, {"a": [1.0 + 1e-15, 2]}) == []


def test_what_is_not_a_float_compares_exactly():
    assert stored_close(["m", True, 3, None], ["m", True, 3, None]) == []
    assert stored_close(["deg"], ["m"]) == ["value[0]: 'deg' != 'm'"]
    assert stored_close([1], [True]) and stored_close([True], [1])  # a flag is not a count
    assert stored_close([3], [4]) == ["value[0]: 3 != 4"]
    assert stored_close({"a": 1.0}, {"b": 1.0}) == ["value: keys ['a'] != ['b']"]
    assert stored_close([1.0, 2.0], [1.0]) == ["value: 2 items != 1"]
    assert stored_close(float("nan"), float("nan")) == [] and stored_close(0.0, float("nan"))


def test_a_small_difference_of_large_numbers_keeps_its_absolute_floor():
    """|z_Q - z_d| at the end, 2.2e-5 m, moves by 1e-13 of itself when an
    input moves by one ulp: the absolute floor lets it, a micrometre is caught."""
    assert_stored_close(2.2254388361329553e-05 * (1 + 1e-10), 2.2254388361329553e-05)
    with pytest.raises(AssertionError):
        assert_stored_close(2.2254388361329553e-05 + 1e-6, 2.2254388361329553e-05)


def test_columns_compare_to_their_scale():
    """A swing angle crossing zero: its rounding is relative to the column's
    largest value, not to the sample's (which is 0 at the crossing)."""
    stored = np.array([[0.0, 0.5], [1.0, 1e-17], [2.0, -0.5]])
    assert_columns_close(stored + np.array([0.0, 1e-16]), stored, ["time", "phi_l"])
    moved = stored.copy()
    moved[1, 1] = 0.5 * STORED_RTOL * 10
    with pytest.raises(AssertionError, match="phi_l"):
        assert_columns_close(moved, stored, ["time", "phi_l"])


def test_the_stored_samples_are_the_header_and_every_50th_row():
    with gzip.open(DATA / "tau_d_off" / "case1.csv.gz", "rt") as f:
        lines = f.read().splitlines()
    assert lines[0].startswith("time,plant.x_Q,")
    times = [float(line.split(",", 1)[0]) for line in lines[1:]]
    assert times == pytest.approx(np.arange(0.0, 30.0 + 1e-9, 0.5), abs=1e-12)
