"""bench_cosim.py's targets: a miss on a busy machine says the load may be why."""
import pytest

import bench_cosim  # benchmarks/, on pytest's pythonpath (pyproject.toml)


def test_a_miss_under_load_says_so_and_a_quiet_miss_does_not():
    targets = {"(a) real-time factor >= 200": (150, False), "growth": (1.0, True), "fmi3": None}
    busy = {"cpus": 2, "load_average_before": (3.5, 3.0, 2.0), "load_average_after": (4.25, 3.1, 2.1)}
    note = bench_cosim.busy_note(busy, targets)
    assert note.startswith("1 target(s) not met while the machine was busy: load average 4.25 on 2 CPUs")
    quiet = {"cpus": 2, "load_average_before": (0.4, 0.3, 0.2), "load_average_after": (0.9, 0.5, 0.3)}
    assert bench_cosim.busy_note(quiet, targets) is None  # the miss is the code's
    met = {name: (1, True) for name in targets}
    assert bench_cosim.busy_note(busy, met) is None  # nothing to explain
    assert bench_cosim.busy_note({"cpus": 2, "load_average_before": (1.5, 1, 1)}, targets)  # before alone
