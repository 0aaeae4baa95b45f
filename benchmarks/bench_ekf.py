"""What one step of the swing EKF costs: ``python benchmarks/bench_ekf.py``.

Times the pure model's ``advance`` (one 0.01 s prediction and one
measurement update, with the input checks) in plain Python floats, over
``--steps`` steps of a seeded run repeated ``--repeats`` times, and prints the
median per step; beside it, for scale, the same step with numpy 2x2 arrays
and filterpy's ``ExtendedKalmanFilter``.  A printed figure, not a test.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    import _entry

    _entry.start(__file__)
import argparse
import statistics
import sys
import time

from quadpayload_util.files import write_text  # noqa: E402,F401

import numpy as np  # noqa: E402

from fmus.ekf.model import CableAngleEKF, process_noise, rk4_step  # noqa: E402


def inputs(steps, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * 0.01
    return [(float(y), float(th), float(u)) for y, th, u in
            zip(0.3 * np.cos(3.6 * t) + 0.1 * rng.standard_normal(steps), 0.1 * np.sin(2 * t),
                14.715 + np.sin(t))]


def time_pure(data, **settings):
    f = CableAngleEKF(**settings)
    f.start(0.0, *data[0])
    advance = f.advance
    start = time.perf_counter()
    for y, th, u in data:
        advance(0.0, 0.01, y, th, u)
    return (time.perf_counter() - start) / len(data)


def time_numpy(data):
    """The same EKF written with numpy 2x2 arrays."""
    f = CableAngleEKF()
    k, dt = f.k, 0.01
    q00, q01, q11 = process_noise(f.q_w, dt)
    Q, R, H = np.array([[q00, q01], [q01, q11]]), f.r_v, np.array([1.0, 0.0])
    x, P, theta = np.zeros(2), np.eye(2), 0.0
    start = time.perf_counter()
    for y, th, u in data:
        m0, m1, a, b, c, d = rk4_step(k, x[0], x[1], u, theta, th, dt)
        F = np.array([[a, b], [c, d]])
        x, P, theta = np.array([m0, m1]), F @ P @ F.T + Q, th
        S = P[0, 0] + R
        K = P[:, 0] / S
        x = x + K * (y - x[0])
        IKH = np.eye(2) - np.outer(K, H)
        P = IKH @ P @ IKH.T + R * np.outer(K, K)
    return (time.perf_counter() - start) / len(data)


def time_filterpy(data):
    from filterpy.kalman import ExtendedKalmanFilter

    f = CableAngleEKF()
    k, dt = f.k, 0.01
    q00, q01, q11 = process_noise(f.q_w, dt)
    ekf = ExtendedKalmanFilter(dim_x=2, dim_z=1)
    ekf.Q, ekf.R = np.array([[q00, q01], [q01, q11]]), np.array([[f.r_v]])
    H = np.array([[1.0, 0.0]])
    theta = 0.0
    start = time.perf_counter()
    for y, th, u in data:
        m0, m1, a, b, c, d = rk4_step(k, ekf.x[0, 0], ekf.x[1, 0], u, theta, th, dt)
        ekf.F = np.array([[a, b], [c, d]])
        ekf.predict()
        ekf.x = np.array([[m0], [m1]])
        ekf.update(np.array([[y]]), HJacobian=lambda x: H, Hx=lambda x: H @ x)
        theta = th
    return (time.perf_counter() - start) / len(data)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps timed per run (default 20000)")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    if args.steps < 1:
        parser.error(f"--steps must be at least 1, got {args.steps}")
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    data = inputs(args.steps)
    variants = (("pure model, plain floats (the FMU's)", time_pure, args.steps),
                ("the same, kappa estimated (q_kappa = 1e-4)", lambda d: time_pure(d, q_kappa=1e-4), args.steps),
                ("numpy 2x2 arrays", time_numpy, max(1, args.steps // 10)),
                ("filterpy ExtendedKalmanFilter", time_filterpy, max(1, args.steps // 10)))
    print(f"one 0.01 s prediction + one measurement update, median of {args.repeats} runs:")
    for label, timer, steps in variants:
        times = [timer(data[:steps]) for _ in range(args.repeats)]
        print(f"  {label:<40} {statistics.median(times) * 1e6:8.2f} us  "
              f"(min {min(times) * 1e6:.2f}, max {max(times) * 1e6:.2f}; {steps} steps)")


if __name__ == "__main__":
    sys.exit(_entry.run(main))
