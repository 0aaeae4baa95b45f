"""The systems of :mod:`cosim.system` over the pure models, in the shapes the
tests and benchmarks use: thin views of :class:`cosim.runner.Runner`, which
steps the components as the master steps their FMUs (no hand-written loops:
the ones that were here had drifted from the FMUs, see the architecture issue).
"""
import math

import numpy as np

from cosim.runner import Runner
from cosim.system import PLANAR, PLANAR_WIND, SPATIAL
from fmus.plant3d.model import STATE_NAMES as STATE_NAMES_3D
from fmus.plant.model import STATE_NAMES

COLUMNS = ("time",) + tuple(f"plant.{n}" for n in STATE_NAMES) + (
    "plant.phi_l_meas", "estimator.phi_l_hat", "estimator.phi_l_dot_hat",
    "controller.u1", "controller.tau_y", "controller.theta_d")
_WIND = tuple(f"wind.{n}" for n in ("wind_x", "wind_y", "wind_z"))


def run_system(system, stop_time, parameters=None, estimator=None, plant=None, step_size=0.01, observe=None):
    """``system`` with the chosen variants over the pure models: its Result
    (every output of every instance, the master's columns)."""
    files = system.fmu_files(estimator=estimator, plant=plant)
    runner = Runner(files, system.wiring(estimator=estimator, plant=plant), system.order, step_size=step_size)
    parameters = {name: values for name, values in (parameters or {}).items() if name in files}
    result = runner.run(stop_time, parameters, observe=observe)
    if result.error is not None:
        raise ValueError(result.error)
    return result


def _columns(result, names):
    return np.column_stack([result.column(name) for name in names])


def run_planar(stop_time, parameters=None, estimator="cdkf"):
    """The planar system: ``(columns, data)`` with the master's column names (a subset of them)."""
    return list(COLUMNS), run_inprocess(stop_time, parameters, estimator=estimator)


def run_planar_wind(stop_time, parameters=None, estimator="cdkf"):
    """The planar system in the wind: ``(columns, data)``, :data:`COLUMNS` and the wind."""
    data = run_inprocess(stop_time, parameters, estimator=estimator, wind=True)
    return list(COLUMNS) + list(_WIND), data


def run_inprocess(stop_time, parameters=None, step_size=0.01, estimator="cdkf", wind=False):
    """The planar system (``wind``: in the wind): an array with the :data:`COLUMNS`
    (and the wind's three outputs last) at every communication point."""
    result = run_system(PLANAR_WIND if wind else PLANAR, stop_time, parameters, estimator, step_size=step_size)
    return _columns(result, COLUMNS + (_WIND if wind else ()))


# -- the spatial system --------------------------------------------------------------------
S = {name: i for i, name in enumerate(STATE_NAMES_3D)}
#: the spatial plant's output names of its states (velocities under the planar plant's names)
_STATE_OUTPUTS_3D = tuple({"x_Q_dot": "vx_Q", "y_Q_dot": "vy_Q", "z_Q_dot": "vz_Q"}.get(n, n) for n in STATE_NAMES_3D)


def meas3(state, swing=None):
    """The controller's 16 inputs from a spatial plant state; ``swing`` =
    (phi_l, phi_l_dot, theta_l, theta_l_dot) replaces the true swing."""
    s = state
    if swing is None:
        swing = (s[S["phi_l"]], s[S["phi_l_dot"]], s[S["theta_l"]], s[S["theta_l_dot"]])
    return (s[S["x_Q"]], s[S["y_Q"]], s[S["z_Q"]], s[S["x_Q_dot"]], s[S["y_Q_dot"]], s[S["z_Q_dot"]],
            s[S["phi"]], s[S["theta"]], s[S["psi"]], s[S["phi_dot"]], s[S["theta_dot"]], s[S["psi_dot"]]) \
        + tuple(swing)


CASE3_PLANT = {"theta_l_0": math.radians(20.0), "phi_l_0": math.radians(30.0)}


def run_spatial_arrays(stop_time=30.0, estimator="cdkf", plant=None, controller=None, noise_seed=0,
                       noise_std=(0.1, 0.1), step_size=0.01):
    """Case 3 (or any initial state, via ``plant``: ``<state>_0`` values and
    plant parameters) with the spatial plant, two CDKF instances and the 3D
    controller (or the chosen estimator).

    Returns ``(time, states, commands, estimates, tension_min)``: arrays of
    shape (n+1,), (n+1, 16), (n+1, 6) (the controller's u1, tau_x, tau_y,
    tau_z, theta_d, phi_d), (n+1, 4) (the swing estimates the controller
    gets: phi_l_hat, phi_l_dot_hat, theta_l_hat, theta_l_dot_hat) and (n,)
    (smallest taut cable tension within each step).
    """
    p_plant = dict(CASE3_PLANT if plant is None else plant)
    p_plant.update(noise_seed=noise_seed, phi_l_noise_std=noise_std[0], theta_l_noise_std=noise_std[1])
    parameters = {"plant": p_plant, "controller": dict(controller or {})}
    tension = []
    result = run_system(SPATIAL, stop_time, parameters, estimator, step_size=step_size,
                        observe=lambda k, models: tension.append(models["plant"].tension_min))
    states = _columns(result, [f"plant.{n}" for n in _STATE_OUTPUTS_3D])
    commands = _columns(result, [f"controller.{n}" for n in ("u1", "tau_x", "tau_y", "tau_z", "theta_d", "phi_d")])
    lateral = "estimator" if estimator == "ekf" else "estimator_lat"
    lateral_names = ("theta_l_hat", "theta_l_dot_hat") if estimator == "ekf" else ("phi_l_hat", "phi_l_dot_hat")
    estimates = _columns(result, ["estimator.phi_l_hat", "estimator.phi_l_dot_hat"]
                         + [f"{lateral}.{n}" for n in lateral_names])
    return result.column("time"), states, commands, estimates, np.array(tension)


def run_spatial(stop_time, parameters=None, estimator="cdkf", step_size=0.01):
    """The spatial system with the master's column names (a subset of them):
    ``(columns, data)``."""
    result = run_system(SPATIAL, stop_time, parameters, estimator, step_size=step_size)
    columns = (["time"] + [f"plant.{n}" for n in _STATE_OUTPUTS_3D]
               + [f"controller.{n}" for n in ("u1", "tau_x", "tau_y", "tau_z", "theta_d", "phi_d")]
               + ["estimator.phi_l_hat", "estimator.phi_l_dot_hat",
                  "estimator_lat.phi_l_hat", "estimator_lat.phi_l_dot_hat"])
    return columns, _columns(result, columns)
