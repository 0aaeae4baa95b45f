"""The EKF in the closed loop against the issue's targets (a subset of the
seeds of ``benchmarks/ekf_closed_loop.py``, which prints all of them): the
residual swing and the swing-rate error with the paper's 0.1 rad sensor noise,
every bound of both cases, and plants whose cable and payload differ from the
estimator's and controller's."""

import numpy as np
import pytest

from ekf_closed_loop import evaluate  # benchmarks/, on pytest's pythonpath (pyproject.toml)


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_residual_swing_and_rate_error_over_seeds(case):
    """Seeds 1-5: every bound of the case; residual swing <= 0.3 deg on
    average and <= 0.45 deg in every seed; rate error <= 0.05 rad/s on
    average; and far below the CDKF's on the same seeds."""
    ekf = [evaluate(case, "ekf", seed) for seed in range(1, 6)]
    assert all(ok for _, _, ok, _ in ekf), [rows for *_, rows in ekf]
    rate, swing = np.array([r[0] for r in ekf]), np.array([r[1] for r in ekf])
    assert swing.mean() <= 0.3 and swing.max() <= 0.45, swing
    assert rate.mean() <= 0.05, rate
    cdkf = [evaluate(case, "cdkf", seed) for seed in range(1, 6)]
    assert swing.mean() < 0.5 * np.mean([r[1] for r in cdkf])


@pytest.mark.parametrize("case,l,m_l", [("case1", 1.0, 0.25), ("case2", 1.0, 0.25), ("case1", 0.5, 0.8),
                                        ("case2", 0.5, 0.8)])
def test_other_plants_keep_every_bound(case, l, m_l):
    """The far corners of the issue's plant set (the estimator and controller
    nominal, the controller's mass estimate on): every bound holds and the
    residual swing is <= 0.6 deg."""
    _, swing, ok, rows = evaluate(case, "ekf", 1, dict(l=l, m_l=m_l), dict(tau_M=0.1))
    assert ok, rows
    assert swing <= 0.6


def test_estimated_swing_gain_brings_the_worst_seed_under_the_bound():
    """The worst seed of the far corner (l = 1 m, m_l = 0.25 kg, case 1,
    seed 14 of 1-20): 0.64 deg with the swing gain known, under 0.6 deg with
    it estimated (q_kappa = 1e-4)."""
    plant, controller = dict(l=1.0, m_l=0.25), dict(tau_M=0.1)
    _, known, ok_known, _ = evaluate("case1", "ekf", 14, plant, controller)
    _, estimated, ok, rows = evaluate("case1", "ekf", 14, plant, controller, {"q_kappa": 1e-4})
    assert ok and ok_known, rows
    assert known > 0.6 and estimated <= 0.6, (known, estimated)
