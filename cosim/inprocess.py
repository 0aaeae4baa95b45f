"""The systems of :mod:`cosim.system`, stepped in-process over the pure model classes.

Plain Python loops with no FMI in between, in exactly the master's
Gauss-Seidel order: plant to t_k+1, measure, estimators, controller.  They are
the references the FMU co-simulation is tested against (same numbers to
1e-12) and the floor the FMI layer adds to.
"""
import math

import numpy as np

from cosim import validate
from fmus.air import AIR_PARAMETERS, Drag
from fmus.controller.model import PayloadController
from fmus.controller3d.model import PayloadController3D
from fmus.ekf.model import CableAngleEKF
from fmus.ekf3d.model import CableAngleEKF3D
from fmus.estimator.model import CableAngleCDKF
from fmus.cable import CABLE_PARAMETERS
from fmus.plant.model import PARAMETERS, STATE_NAMES, SUBSTEPS, PlanarPlant
from fmus.sensors import CableAngleSensor
from fmus.plant3d.model import PARAMETERS as PARAMETERS_3D, STATE_NAMES as STATE_NAMES_3D, SpatialPlant
from fmus.wind.model import WindField

_PLANT_PARAMETERS = tuple(p.name for p in PARAMETERS + CABLE_PARAMETERS)
COLUMNS = ("time",) + tuple(f"plant.{n}" for n in STATE_NAMES) + (
    "plant.phi_l_meas", "estimator.phi_l_hat", "estimator.phi_l_dot_hat",
    "controller.u1", "controller.tau_y", "controller.theta_d")


def run_planar(stop_time, parameters=None, estimator="cdkf"):
    """The planar system: ``(columns, data)`` with the master's column names (a subset of them)."""
    return list(COLUMNS), run_inprocess(stop_time, parameters, estimator=estimator)


def run_planar_wind(stop_time, parameters=None, estimator="ekf"):
    """The planar system in the wind: ``(columns, data)``, :data:`COLUMNS` and the wind."""
    data = run_inprocess(stop_time, parameters, estimator=estimator, wind=True)
    return list(COLUMNS) + [f"wind.{n}" for n in ("wind_x", "wind_y", "wind_z")], data


class TrueForce:
    """In place of the controller's force estimate: the drag the plant will
    apply, set by the loop before each command, with the payload's share in
    the controller's swing equation (the best any estimate of it can do: the
    reference of case 5's bounds)."""
    active = True

    def __init__(self, axes):
        self.d_hat = [0.0] * axes

    def start(self, v):
        pass

    def update(self, *args):
        return self.d_hat


def _payload_velocity(state, l):
    """The taut cable's payload velocity ``(vx_l, vz_l)``: ``x_l = x_Q - l sin(phi)``, ``z_l = z_Q - l cos(phi)``."""
    phi, phi_dot = state[2], state[6]
    return state[4] - l * math.cos(phi) * phi_dot, state[5] + l * math.sin(phi) * phi_dot


def run_inprocess(stop_time, parameters=None, step_size=0.01, estimator="cdkf", wind=False, true_force=False,
                  controller_class=PayloadController):
    """The planar system: an array with the :data:`COLUMNS` at every communication point.

    With ``wind``, the system in the wind (``parameters["wind"]`` for the
    wind field, the drag parameters among the plant's), stepped as the master
    does, wind last: the plant holds the wind of t_k over the step; the
    wind's three outputs are the last columns.  ``true_force``: the
    controller's force estimate replaced by the drag on quad and payload at
    the state and wind of each command, held by the plant over the next step
    (:class:`TrueForce`).  ``controller_class``: another controller with
    the planar one's interface (a prototype)."""
    parameters = parameters or {}
    p_plant = dict(parameters.get("plant", {}))
    plant = PlanarPlant(**{k: p_plant[k] for k in _PLANT_PARAMETERS if k in p_plant})
    forces = None
    if wind:
        field = WindField(**parameters.get("wind", {}))
        drag = Drag(**{p.name: p_plant[p.name] for p in AIR_PARAMETERS if p.name in p_plant})
        gust = field.start()
        forces = drag.forces((gust[0], gust[2]))
    sensor = CableAngleSensor(p_plant.get("phi_l_noise_std", 0.1), p_plant.get("noise_seed", 0))
    ekf = estimator == "ekf"
    # The EKF also takes the pitch and the thrust held over the step.
    filt = (CableAngleEKF if ekf else CableAngleCDKF)(**parameters.get("estimator", {}))
    controller = controller_class(**parameters.get("controller", {}))
    state = tuple(float(p_plant.get(f"{n}_0", 0.0)) for n in STATE_NAMES)
    if true_force:
        if not wind:
            raise ValueError("true_force: the force is the wind's drag (wind=True)")
        controller.disturbance = TrueForce(2)

    def drag_now(s, f):
        F_Q, F_l = f(None, (s[4], s[5]), None, _payload_velocity(s, plant.l))
        controller.disturbance.d_hat = [F_Q[0] + F_l[0], F_Q[1] + F_l[1]]
        controller.payload_force = F_l

    n = validate.number_of_steps(0.0, stop_time, step_size)
    out = np.empty((n + 1, len(COLUMNS) + (3 if wind else 0)))
    truth = estimator == "truth"

    def measurements(s):
        phi, phi_dot = (s[2], s[6]) if truth else (filt.m0, filt.m1)
        return (s[0], s[1], s[4], s[5], s[3], s[7], phi, phi_dot)

    y = sensor.measure(state[2])
    if ekf:  # the controller's u1 at initialization is its output's start value, the hover thrust
        filt.start(0.0, y, state[3], controller.M * controller.g)
    else:
        filt.start(0.0, y)
    if true_force and forces is not None:
        drag_now(state, forces)
    u1, tau_y, theta_d = controller.start(0.0, measurements(state))
    out[0, :len(COLUMNS)] = (0.0,) + state + (y, filt.m0, filt.m1, u1, tau_y, theta_d)
    motion, events = plant.motion(state), []
    motion.settle(plant.system(u1, tau_y, forces, phi_ref=state[2]), 0.0, events)
    if wind:
        out[0, len(COLUMNS):] = gust
    for k in range(n):
        t = k * step_size
        system = plant.system(u1, tau_y, forces, phi_ref=state[2])
        motion.advance(system, t, step_size, SUBSTEPS, events)
        state, _ = plant.outputs(motion, system.phi_ref)
        y = sensor.measure(state[2])
        if ekf:
            filt.advance(t, step_size, y, state[3], u1)
        else:
            filt.advance(t, step_size, y)
        if true_force:  # the wind of t_k+1 first (it depends on nothing else), then the command
            gust = out[k + 1, len(COLUMNS):] = field.advance(step_size)
            forces = drag.forces((gust[0], gust[2]))
            if forces is not None:
                drag_now(state, forces)
        u1, tau_y, theta_d = controller.control(t + step_size, measurements(state))
        out[k + 1, :len(COLUMNS)] = ((k + 1) * step_size,) + state + (y, filt.m0, filt.m1, u1, tau_y, theta_d)
        if wind and not true_force:
            gust = out[k + 1, len(COLUMNS):] = field.advance(step_size)
            forces = drag.forces((gust[0], gust[2]))
    return out


# -- the spatial system --------------------------------------------------------------------
S = {name: i for i, name in enumerate(STATE_NAMES_3D)}
_PLANT_KEYS_3D = tuple(p.name for p in PARAMETERS_3D + CABLE_PARAMETERS)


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
                        noise_std=(0.1, 0.1), step_size=0.01, wind=None, true_force=False):
    """Case 3 (or any initial state, via ``plant``: ``<state>_0`` values and
    plant parameters) with the spatial plant, two CDKF instances (phi_l from
    the plant's channel-0 sensor, theta_l from its channel-1 sensor, as
    ``QuadPayloadPlant3D`` measures them) and the 3D controller, stepped as the
    FMU master does: plant to t_k+1, measure, estimators, controller.

    Returns ``(time, states, commands, estimates, tension_min)``: arrays of
    shape (n+1,), (n+1, 16), (n+1, 6) (:data:`model3d.OUTPUT_NAMES`),
    (n+1, 4) (phi_l_hat, phi_l_dot_hat, theta_l_hat, theta_l_dot_hat) and (n,)
    (smallest taut cable tension within each step).

    ``wind``: the wind field's parameters (the drag's among ``plant``), the
    system in the wind stepped as the master does, wind last; then a sixth
    array, (n+1, 3), the wind at each communication point.  ``true_force``:
    the controller's force estimate replaced by the drag at each command
    (:class:`TrueForce`), as in the plane.
    """
    p_plant = dict(CASE3_PLANT if plant is None else plant)
    spatial = SpatialPlant(**{k: p_plant[k] for k in _PLANT_KEYS_3D if k in p_plant})
    sensor_phi = CableAngleSensor(noise_std[0], noise_seed)
    sensor_theta = CableAngleSensor(noise_std[1], noise_seed, channel=1, name="theta_l_noise_std")
    cdkf_phi, cdkf_theta = CableAngleCDKF(), CableAngleCDKF()
    ctrl = PayloadController3D(**(controller or {}))
    state = tuple(float(p_plant.get(f"{n}_0", 0.0)) for n in STATE_NAMES_3D)
    forces = None
    if wind is not None:
        field = WindField(**wind)
        drag = Drag(**{p.name: p_plant[p.name] for p in AIR_PARAMETERS if p.name in p_plant})
        gust = field.start()
        forces = drag.forces(gust)
    if true_force:
        if wind is None:
            raise ValueError("true_force: the force is the wind's drag (a wind)")
        ctrl.disturbance = TrueForce(3)

    def drag_now(s, f):
        l = spatial.l
        x_Q, v_Q = (s[S["x_Q"]], s[S["y_Q"]], s[S["z_Q"]]), (s[S["x_Q_dot"]], s[S["y_Q_dot"]], s[S["z_Q_dot"]])
        # the payload's velocity on the taut cable, l q_dot
        th, thd, ph, phd = s[S["theta_l"]], s[S["theta_l_dot"]], s[S["phi_l"]], s[S["phi_l_dot"]]
        st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
        q_dot = (st * sp * thd - ct * cp * phd, ct * thd, st * cp * thd + ct * sp * phd)
        F_Q, F_l = f(x_Q, v_Q, None, tuple(v_Q[i] + l * q_dot[i] for i in range(3)))
        ctrl.disturbance.d_hat = [F_Q[i] + F_l[i] for i in range(3)]
        ctrl.payload_force = F_l
    truth = estimator == "truth"
    if estimator not in ("cdkf", "truth", "ekf"):
        raise ValueError(estimator)
    # The 3D EKF estimates both swings from both angles, the thrust and the attitude.
    ekf = CableAngleEKF3D() if estimator == "ekf" else None

    def attitude(s):
        return s[S["phi"]], s[S["theta"]], s[S["psi"]]

    def estimates():
        if ekf is not None:
            return ekf.estimates
        return (cdkf_phi.m0, cdkf_phi.m1, cdkf_theta.m0, cdkf_theta.m1)

    def measurements(s):
        return meas3(s, None if truth else estimates())

    n = validate.number_of_steps(0.0, stop_time, step_size)
    states, commands, est = np.empty((n + 1, 16)), np.empty((n + 1, 6)), np.empty((n + 1, 4))
    tension = np.empty(n)
    gusts = np.empty((n + 1, 3))
    if wind is not None:
        gusts[0] = gust
    y_phi, y_theta = sensor_phi.measure(state[S["phi_l"]]), sensor_theta.measure(state[S["theta_l"]])
    cdkf_phi.start(0.0, y_phi)
    cdkf_theta.start(0.0, y_theta)
    if ekf is not None:  # the controller's u1 at initialization: its output's start value, the hover thrust
        ekf.start(0.0, y_phi, y_theta, (ctrl.m_Q + ctrl.m_l) * ctrl.g, *attitude(state))
    if true_force and forces is not None:
        drag_now(state, forces)
    u = ctrl.start(0.0, measurements(state))
    states[0], commands[0], est[0] = state, u, estimates()
    motion, events = spatial.motion(state), []
    motion.settle(spatial.system(u[:4], forces, phi_ref=state[S["phi_l"]]), 0.0, events)
    for k in range(n):
        t = k * step_size
        system = spatial.system(u[:4], forces, phi_ref=state[S["phi_l"]])
        tension[k] = motion.advance(system, t, step_size, SUBSTEPS, events)[0]
        state, _ = spatial.outputs(motion, system.phi_ref)
        y_phi, y_theta = sensor_phi.measure(state[S["phi_l"]]), sensor_theta.measure(state[S["theta_l"]])
        cdkf_phi.advance(t, step_size, y_phi)
        cdkf_theta.advance(t, step_size, y_theta)
        if ekf is not None:
            ekf.advance(t, step_size, y_phi, y_theta, u[0], *attitude(state))
        if true_force:  # the wind of t_k+1 first (it depends on nothing else), then the command
            gust = gusts[k + 1] = field.advance(step_size)
            forces = drag.forces(gust)
            if forces is not None:
                drag_now(state, forces)
        u = ctrl.control(t + step_size, measurements(state))
        states[k + 1], commands[k + 1], est[k + 1] = state, u, estimates()
        if wind is not None and not true_force:
            gust = gusts[k + 1] = field.advance(step_size)
            forces = drag.forces(gust)
    if wind is not None:
        return np.arange(n + 1) * step_size, states, commands, est, tension, gusts
    return np.arange(n + 1) * step_size, states, commands, est, tension


def run_spatial(stop_time, parameters=None, estimator="cdkf", step_size=0.01, wind=False, true_force=False):
    """The spatial system with the master's column names (a subset of them):
    ``(columns, data)``; with ``wind``, in the wind (``parameters["wind"]``),
    the wind's three outputs the last columns."""
    parameters = parameters or {}
    p_plant = dict(parameters.get("plant", {}))
    seed = int(p_plant.pop("noise_seed", 0))
    noise = (p_plant.pop("phi_l_noise_std", 0.1), p_plant.pop("theta_l_noise_std", 0.1))
    t, states, commands, est, *rest = run_spatial_arrays(
        stop_time, estimator, p_plant, parameters.get("controller"), seed, noise, step_size,
        wind=dict(parameters.get("wind", {})) if wind else None, true_force=true_force)
    fmu_name = {"x_Q_dot": "vx_Q", "y_Q_dot": "vy_Q", "z_Q_dot": "vz_Q"}  # the FMU's output names
    columns = (["time"] + [f"plant.{fmu_name.get(n, n)}" for n in STATE_NAMES_3D]
               + ["controller.u1", "controller.tau_x", "controller.tau_y", "controller.tau_z",
                  "controller.theta_d", "controller.phi_d"]
               + ["estimator.phi_l_hat", "estimator.phi_l_dot_hat"]
               # the 3D EKF reports both swings itself, as its FMU does
               + (["estimator.theta_l_hat", "estimator.theta_l_dot_hat"] if estimator == "ekf"
                  else ["estimator_lat.phi_l_hat", "estimator_lat.phi_l_dot_hat"]))
    if wind:
        return columns + ["wind.wind_x", "wind.wind_y", "wind.wind_z"], np.column_stack([t, states, commands, est,
                                                                                          rest[1]])
    return columns, np.column_stack([t, states, commands, est])
