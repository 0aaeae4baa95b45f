"""Many runs in one process: nothing grows per instantiation, and an instance
reused through fmi2Reset gives the same bytes as a fresh one.

pythonfmu 0.7.0's fmi2Instantiate put the FMU's resources folder into
sys.path again on every call and left a list of the slave's classes (and
some strings) behind; the generated entry script undoes it (build_fmus.py,
ENTRY_SCRIPT).  The C host's side is in tests/fmi/test_native.py; the figures
over 2,000 cycles are printed by benchmarks/bench_cosim.py.
"""
import gc
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.cases import CASES
from cosim.loading import extracted as _extracted
from cosim.master import Master
from cosim.system import SYSTEMS

#: our FMUs in system runs: (system, estimator variant, plant variant)
SETUPS = {
    "planar": ("planar", "cdkf", "planar"),
    "eso": ("planar", "eso", "planar"),
    "ekf, 3d plant": ("planar", "ekf", "3d"),
    "spatial": ("spatial", "cdkf", "3d"),
    "wind": ("planar_wind", "cdkf", "planar"),
}


def master_for(fmu_dir, setup, **options):
    system_name, estimator, plant = SETUPS[setup]
    system = SYSTEMS[system_name]
    fmus = system.fmu_paths(fmu_dir, estimator, plant)
    return Master(fmus, system.wiring(estimator=estimator, plant=plant), system.order, **options), fmus


def resources_folders(fmus):
    return {str(Path(_extracted(path)) / "resources") for path in fmus.values()}


@pytest.mark.parametrize("setup", list(SETUPS))
def test_many_runs_through_the_master_leave_nothing_behind(fmu_dir, setup):
    """After warm-up, 60 instantiate .. free cycles of every instance: each
    resources folder is on sys.path once and the number of gc-tracked
    objects is what it was (pythonfmu 0.7.0 alone: one more sys.path entry
    and one more list per instance and cycle).  tracemalloc's growth is the
    benchmark's to measure: over fewer than a few hundred cycles the
    interpreter's caches are still filling."""
    master, fmus = master_for(fmu_dir, setup)
    parameters = {"plant": {"noise_seed": 3}}
    for _ in range(20):
        assert master.run(0.02, parameters).error is None
    folders = resources_folders(fmus)
    objects = []
    for cycle in range(60):
        assert master.run(0.02, parameters).error is None
        if cycle in (9, 59):  # a full collection counts what is left; in between it would only cost time
            gc.collect()
            objects.append(len(gc.get_objects()))
    # from the 10th on: no growth (objects other tests left may still be
    # released meanwhile, so the count may fall, never rise)
    assert objects[-1] <= objects[0], objects
    assert {folder: sys.path.count(folder) for folder in folders} == {folder: 1 for folder in folders}


def test_the_first_run_and_the_fortieth_give_the_same_bytes(fmu_dir):
    """A re-instantiated FMU is a fresh one: the same outputs and the same
    noise for the same seed, and another seed gives other noise."""
    master, _ = master_for(fmu_dir, "planar")
    parameters = {"plant": {"phi_l_0": 0.4, "noise_seed": 11}}
    first = master.run(1.0, parameters)
    for seed in range(40):
        master.run(0.02, {"plant": {"noise_seed": seed}, "controller": {"kp_x": 2.0}})
    again = master.run(1.0, parameters)
    other = master.run(1.0, {"plant": {"phi_l_0": 0.4, "noise_seed": 12}})
    assert first.error is None and again.error is None
    assert first.data.tobytes() == again.data.tobytes()
    assert not np.array_equal(first.column("plant.phi_l_meas"), other.column("plant.phi_l_meas"))


@pytest.mark.parametrize("setup", list(SETUPS))
def test_instances_reused_through_reset_give_the_bytes_of_fresh_ones(fmu_dir, setup):
    """A master that resets its instances between runs gives, run after run,
    what a master that instantiates afresh gives: other parameters, other
    seeds, parameters back to their defaults after a run that changed them,
    and a run after one that failed in initialization."""
    fresh, _ = master_for(fmu_dir, setup)
    reused, _ = master_for(fmu_dir, setup, reuse_instances=True)
    runs = [CASES["case1"].parameters,
            {"plant": {"phi_l_0": 0.3, "noise_seed": 5, "m_l": 0.3}, "controller": {"m_l": 0.3}},
            {},
            {"plant": {"m_l": -1.0}},  # fails: a negative mass
            {"plant": {"noise_seed": 5}}]
    try:
        for parameters in runs:
            a, b = fresh.run(1.0, parameters), reused.run(1.0, parameters)
            assert a.error == b.error
            assert a.columns == b.columns and a.data.tobytes() == b.data.tobytes()
        assert a.error is None and b.error is None
        assert "must be" in fresh.run(0.1, {"plant": {"m_l": -1.0}}).error
    finally:
        reused.close()
