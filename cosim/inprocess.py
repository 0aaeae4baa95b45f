"""The same system as the FMUs, stepped in-process over the pure model classes.

A plain Python loop with no FMI in between, in exactly the master's
Gauss-Seidel order.  It is the reference the FMU co-simulation is tested
against (same numbers to 1e-12) and the floor the FMI layer adds to.
"""
import numpy as np

from fmus.controller.model import PayloadController
from fmus.estimator.model import CableAngleCDKF
from fmus.plant.model import STATE_NAMES, CableAngleSensor, PlanarPlant

_PLANT_PARAMETERS = ("m_Q", "m_l", "l", "g", "I_yy", "I_l")
COLUMNS = ("time",) + tuple(f"plant.{n}" for n in STATE_NAMES) + (
    "plant.phi_l_meas", "estimator.phi_l_hat", "estimator.phi_l_dot_hat",
    "controller.u1", "controller.tau_y", "controller.theta_d")


def run_inprocess(stop_time, parameters=None, step_size=0.01, estimator="cdkf"):
    """Return an array with the :data:`COLUMNS` at every communication point."""
    parameters = parameters or {}
    p_plant = dict(parameters.get("plant", {}))
    plant = PlanarPlant(**{k: p_plant[k] for k in _PLANT_PARAMETERS if k in p_plant})
    sensor = CableAngleSensor(p_plant.get("phi_l_noise_std", 0.1), p_plant.get("noise_seed", 0))
    cdkf = CableAngleCDKF(**parameters.get("estimator", {}))
    controller = PayloadController(**parameters.get("controller", {}))
    state = tuple(float(p_plant.get(f"{n}_0", 0.0)) for n in STATE_NAMES)
    n = int(round(stop_time / step_size))
    out = np.empty((n + 1, len(COLUMNS)))
    truth = estimator == "truth"

    def measurements(s):
        phi, phi_dot = (s[2], s[6]) if truth else (cdkf.m0, cdkf.m1)
        return (s[0], s[1], s[4], s[5], s[3], s[7], phi, phi_dot)

    y = sensor.measure(state[2])
    cdkf.start(0.0, y)
    u1, tau_y, theta_d = controller.start(0.0, measurements(state))
    out[0] = (0.0,) + state + (y, cdkf.m0, cdkf.m1, u1, tau_y, theta_d)
    for k in range(n):
        t = k * step_size
        state, _ = plant.step(state, u1, tau_y, step_size)
        y = sensor.measure(state[2])
        cdkf.advance(t, step_size, y)
        u1, tau_y, theta_d = controller.control(t + step_size, measurements(state))
        out[k + 1] = ((k + 1) * step_size,) + state + (y, cdkf.m0, cdkf.m1, u1, tau_y, theta_d)
    return out
