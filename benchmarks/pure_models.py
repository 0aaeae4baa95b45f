"""The systems of :mod:`cosim.system` over the pure models, in the shapes the
tests and the benchmarks use (both import it: benchmarks/ is on pytest's
pythonpath): thin views of :class:`cosim.runner.Runner`, which steps the
components as the master steps their FMUs (no hand-written loops, which
drift from the FMUs).

The true-force reference (``true_force=True``) is a system of its own: a
controller prototype (:func:`true_force_controller`) whose extra inputs are
wired to the plant's states and the wind's outputs, so that nothing reaches
into another component.
"""
import math

import numpy as np

from cosim.runner import Runner
from cosim.system import PLANAR, PLANAR_WIND, SPATIAL, SPATIAL_WIND
from fmus.air import AIR_PARAMETERS, Drag
from fmus.ports import Port
from fmus.registry import component_class
from fmus.plant3d.model import STATE_NAMES as STATE_NAMES_3D
from fmus.plant.model import STATE_NAMES

COLUMNS = ("time",) + tuple(f"plant.{n}" for n in STATE_NAMES) + (
    "plant.phi_l_meas", "estimator.phi_l_hat", "estimator.phi_l_dot_hat",
    "controller.u1", "controller.tau_y", "controller.theta_d")
_WIND = tuple(f"wind.{n}" for n in ("wind_x", "wind_y", "wind_z"))


def run_system(system, stop_time, parameters=None, estimator=None, plant=None, step_size=0.01, observe=None,
               order=None, classes=None, connections=()):
    """``system`` with the chosen variants over the pure models: its Result
    (every output of every instance, the master's columns).  ``observe``,
    ``classes``: see :class:`cosim.runner.Runner`; ``order``: another
    stepping order; ``connections``: more of them (the extra inputs of a
    prototype in ``classes``)."""
    files = system.fmu_files(estimator=estimator, plant=plant)
    runner = Runner(files, system.wiring(estimator=estimator, plant=plant) + list(connections),
                    order or system.order, step_size=step_size, classes=classes)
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


#: what the true force is computed from, by plant output: the taut cable's
#: payload velocity needs the swing, the drag the velocities (and, in space, the position)
_TRUE_FORCE_STATES = {2: ("vx_Q", "vz_Q", "phi_l", "phi_l_dot"),
                      3: ("x_Q", "y_Q", "z_Q", "vx_Q", "vy_Q", "vz_Q", "theta_l", "theta_l_dot", "phi_l", "phi_l_dot")}


def true_force_controller(base, axes, plant, plant_values):
    """A prototype of controller component ``base`` whose force estimate is
    the drag the plant will apply (:class:`TrueForce`): before each command,
    the drag at the plant's latest state in the wind's latest value, with
    the payload's share in the controller's swing equation.

    Its extra inputs ``true_<output>`` are wired to the plant's states and
    the wind (:func:`true_force_wiring`); ``plant_values`` are the plant's
    parameters (its cable length and drag areas, every one given or its
    default), ``plant`` its component class."""
    plant_ports = {p.name: p for p in plant.PORTS}
    names = _TRUE_FORCE_STATES[axes] + tuple(f"wind_{a}" for a in ("xz" if axes == 2 else "xyz"))
    extra = tuple(Port(f"true_{name}", "input", 0.0, plant_ports[name].unit, f"the plant's {name}")
                  for name in names)
    drag = Drag(**{q.name: plant_values[q.name] for q in AIR_PARAMETERS if q.name in plant_values})
    l = plant_values["l"]

    class TrueForceController(base):
        PORTS = base.PORTS + extra

        def start(self, t, inputs):
            self.controller.disturbance = TrueForce(axes)
            self._true_force(inputs)
            return super().start(t, inputs)

        def step(self, t, dt, inputs):
            self._true_force(inputs)
            return super().step(t, dt, inputs)

        def _true_force(self, v):
            wind = tuple(v[f"true_wind_{a}"] for a in ("xz" if axes == 2 else "xyz"))
            forces = drag.forces(wind)
            if forces is None:
                return
            if axes == 2:  # the taut cable's payload velocity: x_l = x_Q - l sin(phi), z_l = z_Q - l cos(phi)
                phi, phi_dot = v["true_phi_l"], v["true_phi_l_dot"]
                v_Q = (v["true_vx_Q"], v["true_vz_Q"])
                F_Q, F_l = forces(None, v_Q, None, (v_Q[0] - l * math.cos(phi) * phi_dot,
                                                    v_Q[1] + l * math.sin(phi) * phi_dot))
            else:  # l q_dot on the taut cable
                x_Q = (v["true_x_Q"], v["true_y_Q"], v["true_z_Q"])
                v_Q = (v["true_vx_Q"], v["true_vy_Q"], v["true_vz_Q"])
                th, thd = v["true_theta_l"], v["true_theta_l_dot"]
                ph, phd = v["true_phi_l"], v["true_phi_l_dot"]
                st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
                q_dot = (st * sp * thd - ct * cp * phd, ct * thd, st * cp * thd + ct * sp * phd)
                F_Q, F_l = forces(x_Q, v_Q, None, tuple(v_Q[i] + l * q_dot[i] for i in range(3)))
            control = self.controller
            control.disturbance.d_hat = [F_Q[i] + F_l[i] for i in range(axes)]
            control.payload_force = F_l

    TrueForceController.__name__ = f"TrueForce{base.__name__}"
    return TrueForceController


def true_force_wiring(axes):
    """The connections of :func:`true_force_controller`'s extra inputs."""
    return (tuple((f"plant.{name}", f"controller.true_{name}") for name in _TRUE_FORCE_STATES[axes])
            + tuple((f"wind.wind_{a}", f"controller.true_wind_{a}") for a in ("xz" if axes == 2 else "xyz")))


def _true_force(system, parameters, estimator, axes, classes=None):
    """``run_system``'s keywords for the true-force reference of ``system``:
    the controller prototype, its wiring, the wind stepped just before the
    controller (its value is then that of t_k+1, which the plant holds over
    the next step)."""
    files = system.fmu_files(estimator=estimator)
    plant = component_class(files["plant"][:-len(".fmu")])
    plant_values = dict(plant.defaults(), **(parameters or {}).get("plant", {}))
    base = (classes or {}).get("controller") or component_class(files["controller"][:-len(".fmu")])
    return dict(classes=dict(classes or {}, controller=true_force_controller(base, axes, plant, plant_values)),
                connections=true_force_wiring(axes), order=_reference_order(system))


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
    extra = _true_force(system, parameters, estimator, 2, classes) if true_force else dict(classes=classes)
    result = run_system(system, stop_time, parameters, estimator, step_size=step_size, **extra)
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
                        **(_true_force(system, parameters, estimator, 3) if true_force else {}))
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
                        **(_true_force(system, parameters, estimator, 3) if true_force else {}))
    columns = (["time"] + [f"plant.{n}" for n in _STATE_OUTPUTS_3D]
               + [f"controller.{n}" for n in ("u1", "tau_x", "tau_y", "tau_z", "theta_d", "phi_d")]
               + _swing_estimates(system.fmu_files(estimator=estimator)) + (list(_WIND) if wind else []))
    return columns, _columns(result, columns)
