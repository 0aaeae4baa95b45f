"""The systems of :mod:`cosim.system` over the pure models, in the shapes the
tests and benchmarks use: thin views of :class:`cosim.runner.Runner`, which
steps the components as the master steps their FMUs (no hand-written loops,
which drift from the FMUs).
"""
import math

import numpy as np

from cosim.runner import Runner
from cosim.system import PLANAR, PLANAR_WIND, SPATIAL, SPATIAL_WIND
from fmus.plant3d.model import STATE_NAMES as STATE_NAMES_3D
from fmus.plant.model import STATE_NAMES

COLUMNS = ("time",) + tuple(f"plant.{n}" for n in STATE_NAMES) + (
    "plant.phi_l_meas", "estimator.phi_l_hat", "estimator.phi_l_dot_hat",
    "controller.u1", "controller.tau_y", "controller.theta_d")
_WIND = tuple(f"wind.{n}" for n in ("wind_x", "wind_y", "wind_z"))


def run_system(system, stop_time, parameters=None, estimator=None, plant=None, step_size=0.01, observe=None,
               before=None, order=None, classes=None):
    """``system`` with the chosen variants over the pure models: its Result
    (every output of every instance, the master's columns).  ``observe``,
    ``before``, ``classes``: see :class:`cosim.runner.Runner`; ``order``: another
    stepping order."""
    files = system.fmu_files(estimator=estimator, plant=plant)
    runner = Runner(files, system.wiring(estimator=estimator, plant=plant), order or system.order,
                    step_size=step_size, classes=classes)
    parameters = {name: values for name, values in (parameters or {}).items() if name in files}
    result = runner.run(stop_time, parameters, observe=observe, before=before)
    if result.error is not None:
        raise ValueError(result.error)
    return result


def _columns(result, names):
    return np.column_stack([result.column(name) for name in names])


def run_planar(stop_time, parameters=None, estimator="cdkf"):
    """The planar system: ``(columns, data)`` with the master's column names (a subset of them)."""
    return list(COLUMNS), run_inprocess(stop_time, parameters, estimator=estimator)


def run_planar_wind(stop_time, parameters=None, estimator="ekf"):
    """The planar system in the wind: ``(columns, data)``, :data:`COLUMNS` and the wind."""
    data = run_inprocess(stop_time, parameters, estimator=estimator, wind=True)
    return list(COLUMNS) + list(_WIND), data


class TrueForce:
    """In place of the controller's force estimate: the drag the plant will
    apply, set before each command, with the payload's share in the
    controller's swing equation (the best any estimate of it can do: the
    reference of case 5's and case 7's bounds)."""
    active = True

    def __init__(self, axes):
        self.d_hat = [0.0] * axes

    def start(self, v):
        pass

    def update(self, *args):
        return self.d_hat


def _true_force_hook(axes):
    """The ``before`` hook of a true-force run: before the controller starts
    and steps, the drag at the plant's latest state in the wind's latest
    value, which the plant then holds over the next step (the wind steps
    before the controller in such a run, so its value is that of t_k+1)."""
    def before(name, models, v):
        if name != "controller":
            return
        control, plant = models["controller"].controller, models["plant"]
        if not isinstance(control.disturbance, TrueForce):
            control.disturbance = TrueForce(axes)
        wind = tuple(v[f"wind.wind_{a}"] for a in ("xz" if axes == 2 else "xyz"))
        forces = plant.drag.forces(wind)
        if forces is None:
            return
        l = plant.model.l
        if axes == 2:  # the taut cable's payload velocity: x_l = x_Q - l sin(phi), z_l = z_Q - l cos(phi)
            phi, phi_dot = v["plant.phi_l"], v["plant.phi_l_dot"]
            v_Q = (v["plant.vx_Q"], v["plant.vz_Q"])
            F_Q, F_l = forces(None, v_Q, None, (v_Q[0] - l * math.cos(phi) * phi_dot,
                                                v_Q[1] + l * math.sin(phi) * phi_dot))
        else:  # l q_dot on the taut cable
            x_Q = (v["plant.x_Q"], v["plant.y_Q"], v["plant.z_Q"])
            v_Q = (v["plant.vx_Q"], v["plant.vy_Q"], v["plant.vz_Q"])
            th, thd, ph, phd = v["plant.theta_l"], v["plant.theta_l_dot"], v["plant.phi_l"], v["plant.phi_l_dot"]
            st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
            q_dot = (st * sp * thd - ct * cp * phd, ct * thd, st * cp * thd + ct * sp * phd)
            F_Q, F_l = forces(x_Q, v_Q, None, tuple(v_Q[i] + l * q_dot[i] for i in range(3)))
        control.disturbance.d_hat = [F_Q[i] + F_l[i] for i in range(axes)]
        control.payload_force = F_l
    return before


def _reference_order(system):
    """The system's order with the wind moved just before the controller."""
    order = [name for name in system.order if name != "wind"]
    order.insert(order.index("controller"), "wind")
    return tuple(order)


def run_inprocess(stop_time, parameters=None, step_size=0.01, estimator="cdkf", wind=False, true_force=False,
                  controller_class=None):
    """The planar system (``wind``: in the wind): an array with the :data:`COLUMNS`
    (and the wind's three outputs last) at every communication point.

    ``true_force``: the controller's force estimate replaced by the drag on
    quad and payload at the state and wind of each command (:class:`TrueForce`).
    ``controller_class``: another control law with the planar one's interface
    (a prototype), in the controller component's place."""
    if true_force and not wind:
        raise ValueError("true_force: the force is the wind's drag (wind=True)")
    system = PLANAR_WIND if wind else PLANAR
    classes = None
    if controller_class is not None:
        from fmus.controller.component import PayloadController

        classes = {"controller": type(f"{controller_class.__name__}Component", (PayloadController,),
                                      {"MODEL": controller_class})}
    result = run_system(system, stop_time, parameters, estimator, step_size=step_size, classes=classes,
                        before=_true_force_hook(2) if true_force else None,
                        order=_reference_order(system) if true_force else None)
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


def _swing_estimates(files):
    """The four swing estimates the controller of a spatial run gets, as columns."""
    if files["estimator"] == "CableAngleEKF3D.fmu":  # one filter of both swings
        return ["estimator.phi_l_hat", "estimator.phi_l_dot_hat", "estimator.theta_l_hat", "estimator.theta_l_dot_hat"]
    return ["estimator.phi_l_hat", "estimator.phi_l_dot_hat", "estimator_lat.phi_l_hat", "estimator_lat.phi_l_dot_hat"]


def run_spatial_arrays(stop_time=30.0, estimator="cdkf", plant=None, controller=None, noise_seed=0,
                       noise_std=(0.1, 0.1), step_size=0.01, wind=None, true_force=False):
    """Case 3 (or any initial state, via ``plant``: ``<state>_0`` values and
    plant parameters) with the spatial plant, two CDKF instances and the 3D
    controller (or the chosen estimator).

    Returns ``(time, states, commands, estimates, tension_min)``: arrays of
    shape (n+1,), (n+1, 16), (n+1, 6) (the controller's u1, tau_x, tau_y,
    tau_z, theta_d, phi_d), (n+1, 4) (the swing estimates: phi_l_hat,
    phi_l_dot_hat, theta_l_hat, theta_l_dot_hat) and (n,) (smallest taut
    cable tension within each step).

    ``wind``: the wind field's parameters (the drag's among ``plant``): the
    system in the wind, and a sixth array, (n+1, 3), the wind at each
    communication point.  ``true_force``: the controller's force estimate
    replaced by the drag at each command (:class:`TrueForce`), as in the plane.
    """
    if true_force and wind is None:
        raise ValueError("true_force: the force is the wind's drag (a wind)")
    system = SPATIAL if wind is None else SPATIAL_WIND
    p_plant = dict(CASE3_PLANT if plant is None else plant)
    p_plant.update(noise_seed=noise_seed, phi_l_noise_std=noise_std[0], theta_l_noise_std=noise_std[1])
    parameters = {"plant": p_plant, "controller": dict(controller or {})}
    if wind is not None:
        parameters["wind"] = dict(wind)
    tension = []
    result = run_system(system, stop_time, parameters, estimator, step_size=step_size,
                        observe=lambda k, models: tension.append(models["plant"].tension_min),
                        before=_true_force_hook(3) if true_force else None,
                        order=_reference_order(system) if true_force else None)
    states = _columns(result, [f"plant.{n}" for n in _STATE_OUTPUTS_3D])
    commands = _columns(result, [f"controller.{n}" for n in ("u1", "tau_x", "tau_y", "tau_z", "theta_d", "phi_d")])
    estimates = _columns(result, _swing_estimates(system.fmu_files(estimator=estimator)))
    arrays = (result.column("time"), states, commands, estimates, np.array(tension))
    return arrays + (_columns(result, _WIND),) if wind is not None else arrays


def run_spatial(stop_time, parameters=None, estimator="cdkf", step_size=0.01, wind=False, true_force=False):
    """The spatial system with the master's column names (a subset of them):
    ``(columns, data)``; with ``wind``, in the wind (``parameters["wind"]``),
    the wind's three outputs the last columns."""
    if true_force and not wind:
        raise ValueError("true_force: the force is the wind's drag (wind=True)")
    system = SPATIAL_WIND if wind else SPATIAL
    result = run_system(system, stop_time, parameters, estimator, step_size=step_size,
                        before=_true_force_hook(3) if true_force else None,
                        order=_reference_order(system) if true_force else None)
    columns = (["time"] + [f"plant.{n}" for n in _STATE_OUTPUTS_3D]
               + [f"controller.{n}" for n in ("u1", "tau_x", "tau_y", "tau_z", "theta_d", "phi_d")]
               + _swing_estimates(system.fmu_files(estimator=estimator)) + (list(_WIND) if wind else []))
    return columns, _columns(result, columns)
