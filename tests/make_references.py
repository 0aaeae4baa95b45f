"""Regenerate the reference results of the three FMUs: ``python tests/make_references.py``.

Each ``fmus/<component>/reference.csv`` is a short standard run that
``tests/fmi/test_references.py`` compares the *built* FMU against (in the manner of
the Modelica Reference-FMUs).  The numbers here come from computations that are
independent of the project's model code: nothing below imports ``fmus`` or
``cosim``.

- plant: the equations of motion of ``fmus/plant/README.md``, solved for the
  accelerations with ``numpy.linalg.solve`` at every call and integrated by
  scipy's DOP853 at ``rtol = atol = 1e-12``;
- estimator: filterpy's ``KalmanFilter``, with ``Phi`` and ``Q_d`` from
  ``filterpy.common.van_loan_discretization``;
- ekf: filterpy's ``ExtendedKalmanFilter`` with the swing equation
  integrated by scipy's DOP853 (and its variational equations for ``F``);
- controller: the equations of ``fmus/controller/README.md``, implemented here
  from the README alone;
- wind: the README's shaping filters, discretized with scipy's ``expm`` and
  van Loan's construction.

CSV format: one header line of column names, comma separated, values ``%.17g``.
"""
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FMU_SOURCES = ROOT / "fmus"

# --------------------------------------------------------------------------- CSV


def write_csv(path, columns, rows):
    rows = np.asarray(rows, dtype=float)
    assert rows.ndim == 2 and rows.shape[1] == len(columns)
    with open(path, "w", newline="\n") as f:
        f.write(",".join(columns) + "\n")
        for row in rows:
            f.write(",".join("%.17g" % value for value in row) + "\n")


def read_csv(path):
    """``(columns, rows)`` of a reference CSV."""
    with open(path) as f:
        columns = f.readline().strip().split(",")
        rows = np.array([[float(v) for v in line.split(",")] for line in f if line.strip()])
    return columns, rows


# ------------------------------------------------------------------------- plant

PLANT_STATES = ("x_Q", "z_Q", "phi_l", "theta", "vx_Q", "vz_Q", "phi_l_dot", "omega_y")
PLANT_COLUMNS = ("time",) + PLANT_STATES
#: The plant's default parameters (README "Choices the paper does not make").
PLANT_PARAMETERS = dict(m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_yy=0.02, I_l=0.0)
#: The standard run of the plant README's "Reference result".
PLANT_RUN = dict(phi_l_0=0.5, theta_0=0.1, u1=15.0, tau_y=0.001, stop_time=2.0, step=0.01, n_steps=200)


def plant_rhs(t, state, u1, tau_y, m_Q, m_l, l, g, I_yy, I_l):
    """The README's Euler-Lagrange equations, solved numerically for the accelerations.

        M x_ddot - m_l l cos(phi) phi_ddot = u1 sin(theta) - m_l l sin(phi) phi_dot^2
        M z_ddot + m_l l sin(phi) phi_ddot = u1 cos(theta) - M g - m_l l cos(phi) phi_dot^2
        J phi_ddot - m_l l cos(phi) x_ddot + m_l l sin(phi) z_ddot = -m_l g l sin(phi)
        I_yy theta_ddot = tau_y
    """
    x, z, phi, theta, vx, vz, phi_dot, omega = state
    M = m_Q + m_l
    J = m_l * l * l + I_l
    a = m_l * l
    mass = np.array([[M, 0.0, -a * math.cos(phi)],
                     [0.0, M, a * math.sin(phi)],
                     [-a * math.cos(phi), a * math.sin(phi), J]])
    force = np.array([u1 * math.sin(theta) - a * math.sin(phi) * phi_dot ** 2,
                      u1 * math.cos(theta) - M * g - a * math.cos(phi) * phi_dot ** 2,
                      -m_l * g * l * math.sin(phi)])
    x_ddot, z_ddot, phi_ddot = np.linalg.solve(mass, force)
    return [vx, vz, phi_dot, omega, x_ddot, z_ddot, phi_ddot, tau_y / I_yy]


def plant_reference():
    """``(columns, rows)``: DOP853 (rtol = atol = 1e-12) on the README's equations.

    From rest at the origin with ``phi_l_0 = 0.5``, ``theta_0 = 0.1``, constant
    ``u1 = 15 N``, ``tau_y = 0.001 N m``, default parameters, output every
    0.01 s over 2 s (201 rows with t = 0).  The outputs between the solver's
    steps come from DOP853's 7th-order dense output (``t_eval``), whose error
    is of the order of the tolerance, three orders of magnitude below the
    1e-6 the FMU is held to.
    """
    from scipy.integrate import solve_ivp

    run = PLANT_RUN
    times = np.arange(run["n_steps"] + 1) * run["step"]
    state0 = [0.0, 0.0, run["phi_l_0"], run["theta_0"], 0.0, 0.0, 0.0, 0.0]
    solution = solve_ivp(plant_rhs, (0.0, times[-1]), state0, method="DOP853", t_eval=times,
                         rtol=1e-12, atol=1e-12,
                         args=(run["u1"], run["tau_y"]) + tuple(PLANT_PARAMETERS[k] for k in
                                                                ("m_Q", "m_l", "l", "g", "I_yy", "I_l")))
    assert solution.success, solution.message
    return PLANT_COLUMNS, np.column_stack([times, solution.y.T])


# --------------------------------------------------------------------- estimator

ESTIMATOR_COLUMNS = ("time", "phi_l_meas", "phi_l_hat", "phi_l_dot_hat", "P_phi_l", "P_phi_l_dot")
ESTIMATOR_PARAMETERS = dict(g=9.81, l=0.75, q_w=0.25, r_v=0.01)
ESTIMATOR_RUN = dict(n_steps=500, step=0.01, seed=2024, noise_std=0.1,
                     amplitude=0.4, decay=0.1, omega=3.6, P0=(1.0, 1.0))


def estimator_measurements():
    """``(times, measurements)``: ``0.4 exp(-0.1 t) cos(3.6 t)`` plus seeded noise, t = k 0.01, k = 0..500.

    The noise is drawn in one call, ``default_rng(2024).normal(0, 0.1, 501)``,
    in time order (the brief fixes the generator and seed, not the call; this
    is the choice).
    """
    run = ESTIMATOR_RUN
    times = np.arange(run["n_steps"] + 1) * run["step"]
    noise = np.random.default_rng(run["seed"]).normal(0.0, run["noise_std"], times.size)
    swing = run["amplitude"] * np.exp(-run["decay"] * times) * np.cos(run["omega"] * times)
    return times, swing + noise


def estimator_reference():
    """``(columns, rows)``: filterpy's ``KalmanFilter`` on the seeded measurements.

    Model ``phi_ddot = -(g/l) phi + w``, ``E[w w] = q_w delta``; ``Phi`` and
    ``Q_d`` by van Loan with ``G = (0, sqrt(q_w))^T`` (filterpy's
    ``van_loan_discretization`` takes unit white noise, scaled by ``G``).
    Prior mean 0, ``P = diag(1, 1)``; update at t = 0 with the t = 0
    measurement, then per step: predict over dt, update with the measurement
    at the step's end.  Rows hold the posterior after each update (Joseph
    form, filterpy's default).
    """
    from filterpy.common import van_loan_discretization
    from filterpy.kalman import KalmanFilter

    p, run = ESTIMATOR_PARAMETERS, ESTIMATOR_RUN
    A = np.array([[0.0, 1.0], [-p["g"] / p["l"], 0.0]])
    G = np.array([[0.0], [math.sqrt(p["q_w"])]])
    Phi, Q_d = van_loan_discretization(A, G, run["step"])

    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.x = np.zeros((2, 1))
    kf.P = np.diag(run["P0"]).astype(float)
    kf.F = Phi
    kf.Q = Q_d
    kf.H = np.array([[1.0, 0.0]])
    kf.R = np.array([[p["r_v"]]])

    times, measurements = estimator_measurements()
    rows = []
    for k, (t, z) in enumerate(zip(times, measurements)):
        if k > 0:
            kf.predict()
        kf.update(z)
        rows.append([t, z, kf.x[0, 0], kf.x[1, 0], kf.P[0, 0], kf.P[1, 1]])
    return ESTIMATOR_COLUMNS, np.array(rows)


# -------------------------------------------------------------------- controller

CONTROLLER_INPUTS = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot")
CONTROLLER_OUTPUTS = ("u1", "tau_y", "theta_d")
CONTROLLER_COLUMNS = CONTROLLER_INPUTS + CONTROLLER_OUTPUTS
#: The README's defaults ("Gains"; the physical parameters are the plant's).
CONTROLLER_PARAMETERS = dict(m_Q=1.0, m_l=0.5, l=0.75, g=9.81, I_yy=0.02, I_l=0.0,
                             kp_x=1.0, kd_x=2.0, k_swing=0.5, kp_z=4.0, kd_z=4.0,
                             lambda_theta=10.0, lambda_omega=20.0, omega_cmd=20.0,
                             theta_max=math.radians(30.0), omega_ref=1.0)
CONTROLLER_RUN = dict(seed=20240611, n_moderate=45, n_clipped=5)


def controller_at_start(inputs, p=CONTROLLER_PARAMETERS):
    """``(u1, tau_y, theta_d)`` of a fresh controller at t = 0 with measurements ``inputs``.

    Written from ``fmus/controller/README.md`` alone.  At t = 0, with the
    defaults ``x_ref = z_ref = vx_cruise = 0``, the shaped command
    ``omega_ref^3 / (s + omega_ref)^3`` applied to a step from the start
    position has not moved yet: ``x_d = x_Q``, ``z_d = z_Q``, and its first and
    second derivatives are 0 (the unit step response of the shaping filter,
    ``1 - exp(-w t) (1 + w t + (w t)^2 / 2)``, has value, slope and curvature
    0 at t = 0).  So the position errors are zero and only the velocities, the
    swing and the pitch act.

    Choices where the README leaves room (stated here, checked by the FMU test):
    - ``theta`` in ``u1 = F . (sin theta, cos theta)`` is the measured pitch
      (the README: "the projection is right when theta != theta_d").
    - ``F`` is not modified by the pitch clip; only ``theta_d`` is clipped,
      and ``u1`` is clipped below at 0.
    - The command filter starts at the measured pitch at rest:
      ``theta_c = theta``, ``theta_c_dot = 0``; ``theta_c_ddot`` is the
      filter's acceleration with the new (clipped) ``theta_d`` as its input,
      ``omega_cmd^2 (theta_d - theta_c) - 2 omega_cmd theta_c_dot`` (a
      critically damped second-order filter of bandwidth ``omega_cmd`` and
      unit DC gain).
    """
    x_Q, z_Q, vx_Q, vz_Q, theta, omega_y, phi, phi_dot = (float(v) for v in inputs)
    m_Q, m_l, l, g = p["m_Q"], p["m_l"], p["l"], p["g"]
    M = m_Q + m_l
    J = m_l * l * l + p["I_l"]
    lam = m_l * l / M

    # the commanded trajectory at t = 0
    x_d, x_d_dot, x_d_ddot = x_Q, 0.0, 0.0
    z_d, z_d_dot, z_d_ddot = z_Q, 0.0, 0.0

    # outer loop: swing-damped x law, PD z law
    e, e_dot = x_Q - x_d, vx_Q - x_d_dot
    k = p["k_swing"]
    xi = e + k * math.sin(phi)
    xi_dot = e_dot + k * math.cos(phi) * phi_dot
    u_x = x_d_ddot - p["kp_x"] * xi - p["kd_x"] * xi_dot
    u_z = z_d_ddot - p["kp_z"] * (z_Q - z_d) - p["kd_z"] * (vz_Q - z_d_dot)

    # swing equation at the commanded accelerations, then the thrust vector
    phi_ddot = m_l * l * (u_x * math.cos(phi) - (g + u_z) * math.sin(phi)) / J
    f1 = math.cos(phi) * phi_dot ** 2 + math.sin(phi) * phi_ddot
    f2 = math.sin(phi) * phi_dot ** 2 - math.cos(phi) * phi_ddot
    F_x = M * (u_x + lam * f2)
    F_z = M * (g + u_z + lam * f1)
    theta_max = p["theta_max"]
    theta_d = min(max(math.atan2(F_x, F_z), -theta_max), theta_max)
    u1 = max(0.0, F_x * math.sin(theta) + F_z * math.cos(theta))

    # inner loop: command filter at its start state, then backstepping
    w = p["omega_cmd"]
    theta_c, theta_c_dot = theta, 0.0
    theta_c_ddot = w * w * (theta_d - theta_c) - 2.0 * w * theta_c_dot
    lt, lo = p["lambda_theta"], p["lambda_omega"]
    e_theta = theta - theta_c
    omega_yd = -lt * e_theta + theta_c_dot
    e_omega = omega_y - omega_yd
    omega_yd_dot = -lt * (omega_y - theta_c_dot) + theta_c_ddot
    tau_y = p["I_yy"] * (-lo * e_omega + omega_yd_dot)
    return u1, tau_y, theta_d


def controller_inputs():
    """50 seeded states: 45 moderate ones (theta_d mostly inside the +-30 deg bound)
    and 5 with a fast horizontal velocity and swing rate that push ``theta_d``
    onto the bound (alternating signs)."""
    run = CONTROLLER_RUN
    rng = np.random.default_rng(run["seed"])
    n = run["n_moderate"] + run["n_clipped"]
    spans = dict(x_Q=5.0, z_Q=5.0, vx_Q=1.0, vz_Q=1.0, theta=0.3, omega_y=1.0, phi_l=0.4, phi_l_dot=1.0)
    rows = np.column_stack([rng.uniform(-spans[name], spans[name], n) for name in CONTROLLER_INPUTS])
    rows[:, 1] += 5.0  # altitude in 0..10 m
    fast = slice(run["n_moderate"], n)
    sign = np.where(np.arange(run["n_clipped"]) % 2 == 0, 1.0, -1.0)
    rows[fast, 2] = sign * rng.uniform(4.5, 6.0, run["n_clipped"])   # vx_Q
    rows[fast, 7] = sign * rng.uniform(1.0, 2.0, run["n_clipped"])   # phi_l_dot, same sign: both push u_x
    return rows


def controller_reference():
    """``(columns, rows)``: the inputs and this module's controller outputs at t = 0."""
    inputs = controller_inputs()
    outputs = np.array([controller_at_start(row) for row in inputs])
    theta_max = CONTROLLER_PARAMETERS["theta_max"]
    clipped = np.abs(outputs[:, 2]) >= theta_max
    # the brief: theta_d not clipped in most rows, a few clipped ones
    assert 3 <= clipped.sum() <= 10, clipped.sum()
    assert (outputs[:, 0] > 0).all()
    return CONTROLLER_COLUMNS, np.column_stack([inputs, outputs])


# -------------------------------------------------------------------------- main

# ----------------------------------------------------------------------- ESO

ESO_COLUMNS = ("time", "phi_l_meas", "phi_l_hat", "phi_l_dot_hat", "d_hat")
ESO_PARAMETERS = dict(g=9.81, l=0.75, omega_o=4.0)


def eso_reference():
    """``(columns, rows)``: the observer of ``fmus/eso/README.md`` on the
    estimator's measurements, built another way than the FMU's: ``Phi`` by
    scipy's ``expm`` and the gain ``L`` by solving for the coefficients of
    ``det(zI - (I - L C) Phi) = (z - p)^3``, which are affine in ``L``
    (instead of Ackermann's formula)."""
    import numpy as np
    from scipy.linalg import expm

    g, l, omega_o = ESO_PARAMETERS["g"], ESO_PARAMETERS["l"], ESO_PARAMETERS["omega_o"]
    dt = ESTIMATOR_RUN["step"]
    A = np.array([[0.0, 1.0, 0.0], [-g / l, 0.0, 1.0], [0.0, 0.0, 0.0]])
    Phi = expm(A * dt)
    C = np.array([1.0, 0.0, 0.0])
    p = np.exp(-omega_o * dt)

    def coefficients(L):
        return np.poly((np.eye(3) - np.outer(L, C)) @ Phi)[1:]

    base = coefficients(np.zeros(3))
    J = np.column_stack([coefficients(e) - base for e in np.eye(3)])
    L = np.linalg.solve(J, np.poly([p, p, p])[1:] - base)
    times, measurements = estimator_measurements()
    x = np.array([measurements[0], 0.0, 0.0])  # the first measurement is the angle
    rows = [(times[0], measurements[0], *x)]
    for t, y in zip(times[1:], measurements[1:]):
        prior = Phi @ x
        x = prior + L * (y - prior[0])
        rows.append((t, y, *x))
    return ESO_COLUMNS, np.array(rows)


# ---------------------------------------------------------------------- wind

WIND_COLUMNS = ("time", "wind_x", "wind_y", "wind_z")
#: The wind README's standard run: case 5's field (moderate turbulence at 10 m,
#: a 5 m/s wind blowing toward -x, 8 m/s through the field), seed 7.
WIND_RUN = dict(mean_speed=5.0, mean_direction=math.pi, airspeed=8.0, turbulence_level=2, altitude=10.0,
                noise_seed=7, step=0.01, n_steps=500)


def van_loan(A, B, dt):
    """``(Phi, Q_d)`` of ``x' = A x + B eta`` (unit-intensity white noise) over
    ``dt``, from van Loan's block matrix ``expm([[-A, B B^T], [0, A^T]] dt)``."""
    from scipy.linalg import expm

    n = len(A)
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -A, B @ B.T, A.T
    E = expm(block * dt)
    Phi = E[n:, n:].T
    return Phi, Phi @ E[:n, n:]


def wind_reference():
    """``(columns, rows)``: the wind of ``fmus/wind/README.md``, built from its
    transfer functions and MIL-F-8785C's low-altitude formulas, discretized
    with scipy's ``expm`` and van Loan's block matrix (the FMU uses closed
    forms), the noise covariances factored by ``numpy.linalg.cholesky``, the
    stationary start from scipy's Lyapunov solver.  The realization (state
    order, five normals per sample in the order u; v1, v2; w1, w2 from PCG64
    seeded with ``noise_seed``) is the README's."""
    from scipy.linalg import solve_continuous_lyapunov

    run = WIND_RUN
    dt = run["step"]
    h = run["altitude"] / 0.3048
    base = 0.177 + 0.000823 * h
    sigma_w = 0.1 * 30.0 * 1852.0 / 3600.0  # moderate: W_20 = 30 kt
    sigma_uv = sigma_w / base ** 0.4
    L_uv = h / base ** 1.2 * 0.3048
    V = run["airspeed"]
    systems = []
    for kind, sigma, L in (("u", sigma_uv, L_uv), ("v", sigma_uv, L_uv), ("w", sigma_w, run["altitude"])):
        a = V / L
        if kind == "u":  # sigma sqrt(2a) / (s + a)
            A, B, C = np.array([[-a]]), np.array([[sigma * math.sqrt(2 * a)]]), np.array([1.0])
        else:  # sigma sqrt(a) (sqrt(3) s + a) / (s + a)^2
            A, B = np.array([[0.0, 1.0], [-a * a, -2 * a]]), np.array([[0.0], [1.0]])
            C = sigma * math.sqrt(a) * np.array([a, math.sqrt(3.0)])
        Phi, Q_d = van_loan(A, B, dt)
        P = solve_continuous_lyapunov(A, -B @ B.T)
        systems.append((Phi, np.linalg.cholesky(Q_d), np.linalg.cholesky(P), C))
    rng = np.random.Generator(np.random.PCG64(run["noise_seed"]))
    c, s = math.cos(run["mean_direction"]), math.sin(run["mean_direction"])
    states, rows = [None] * 3, []
    for k in range(run["n_steps"] + 1):
        draws = rng.standard_normal(5)
        noise = (draws[0:1], draws[1:3], draws[3:5])
        for i, (Phi, L_q, L_p, C) in enumerate(systems):
            states[i] = L_p @ noise[i] if k == 0 else Phi @ states[i] + L_q @ noise[i]
        u, v, w = (float(C @ x) for (_, _, _, C), x in zip(systems, states))
        along = run["mean_speed"] + u
        rows.append((k * dt, along * c - v * s, along * s + v * c, w))
    return WIND_COLUMNS, np.array(rows)


# ----------------------------------------------------------------------- EKF

EKF_COLUMNS = ("time", "phi_l_meas", "theta", "u1", "phi_l_hat", "phi_l_dot_hat", "P_phi_l", "P_phi_l_dot")
EKF_PARAMETERS = dict(m_Q=1.0, m_l=0.5, l=0.75, I_l=0.0, q_w=3e-4, r_v=0.01)


def ekf_inputs(times):
    """The pitch and the thrust of the EKF's standard run: ``0.1 sin(2 t)`` rad, ``14.715 + 2 sin(t)`` N."""
    return 0.1 * np.sin(2.0 * times), 14.715 + 2.0 * np.sin(times)


def ekf_reference():
    """``(columns, rows)``: filterpy's ``ExtendedKalmanFilter`` on the CDKF's
    measurements, with the swing equation of ``fmus/ekf/README.md``,
    ``phi_ddot = -u1 sin(phi - theta)/(m_Q l)``, integrated over each step by
    scipy's DOP853 (rtol 1e-12) together with its variational equations for
    ``F`` (the FMU takes one RK4 step instead); the pitch linear within a step,
    the thrust of the step's end held over it; ``Q`` from filterpy's
    ``Q_continuous_white_noise``.  Prior mean 0, ``P = diag(1, 1)``; update at
    t = 0, then per step: predict, update with the measurement at its end."""
    from filterpy.common import Q_continuous_white_noise
    from filterpy.kalman import ExtendedKalmanFilter
    from scipy.integrate import solve_ivp

    p, dt = EKF_PARAMETERS, ESTIMATOR_RUN["step"]
    k = 1.0 / (p["m_Q"] * p["l"])
    times, measurements = estimator_measurements()
    thetas, thrusts = ekf_inputs(times)
    ekf = ExtendedKalmanFilter(dim_x=2, dim_z=1)
    ekf.x = np.zeros((2, 1))
    ekf.P = np.diag(ESTIMATOR_RUN["P0"]).astype(float)
    ekf.R = np.array([[p["r_v"]]])
    ekf.Q = Q_continuous_white_noise(2, dt, p["q_w"])
    H = np.array([[1.0, 0.0]])

    def update(y):
        ekf.update(np.array([[y]]), HJacobian=lambda x: H, Hx=lambda x: H @ x)
        return (ekf.x[0, 0], ekf.x[1, 0], ekf.P[0, 0], ekf.P[1, 1])

    rows = [(times[0], measurements[0], thetas[0], thrusts[0], *update(measurements[0]))]
    for n in range(1, times.size):
        ta, tb, u1 = thetas[n - 1], thetas[n], thrusts[n]

        def rhs(t, y):
            theta = ta + (tb - ta) * t / dt
            j = -k * u1 * math.cos(y[0] - theta)
            return [y[1], -k * u1 * math.sin(y[0] - theta), y[4], y[5], j * y[2], j * y[3]]
        sol = solve_ivp(rhs, (0.0, dt), [ekf.x[0, 0], ekf.x[1, 0], 1.0, 0.0, 0.0, 1.0],
                        method="DOP853", rtol=1e-12, atol=1e-14)
        ekf.F = sol.y[2:, -1].reshape(2, 2)
        ekf.predict()
        ekf.x = sol.y[:2, -1].reshape(2, 1)
        rows.append((times[n], measurements[n], tb, u1, *update(measurements[n])))
    return EKF_COLUMNS, np.array(rows)


GENERATORS = {"plant": plant_reference, "estimator": estimator_reference, "controller": controller_reference,
              "eso": eso_reference, "wind": wind_reference, "ekf": ekf_reference}


def reference_path(component):
    return FMU_SOURCES / component / "reference.csv"


def main():
    for component, generate in GENERATORS.items():
        columns, rows = generate()
        path = reference_path(component)
        write_csv(path, columns, rows)
        print(f"{path.relative_to(ROOT)}: {rows.shape[0]} rows x {len(columns)} columns")


if __name__ == "__main__":
    main()
