"""The system: which FMU plays which role, and how their ports connect.

This is data, not code: swapping a component means changing a path in
``FMUS``, and the master checks every connection below against the
modelDescription of the FMU it actually loads.
"""
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = ROOT / "build" / "fmus"
STEP_SIZE = 0.01

#: instance name -> FMU file (in the build folder)
FMUS = {
    "plant": "QuadPayloadPlant.fmu",
    "estimator": "CableAngleCDKF.fmu",
    "controller": "PayloadController.fmu",
}

#: The second estimator, of another design with the CDKF's ports (--compare-estimators).
ESO_FMU = "CableAngleESO.fmu"

#: The order of a digital controller: the plant steps to t_k and is measured,
#: the estimator takes the measurement at t_k, then the controller computes
#: the command at t_k from both; the plant holds it over [t_k, t_k+1].
ORDER = ("plant", "estimator", "controller")

_PLANT_TO_CONTROLLER = [
    ("plant.x_Q", "controller.x_Q"),
    ("plant.z_Q", "controller.z_Q"),
    ("plant.vx_Q", "controller.vx_Q"),
    ("plant.vz_Q", "controller.vz_Q"),
    ("plant.theta", "controller.theta"),
    ("plant.omega_y", "controller.omega_y"),
]
_COMMANDS = [
    ("controller.u1", "plant.u1"),
    ("controller.tau_y", "plant.tau_y"),
]

#: (source output, target input), each as "instance.variable"
CONNECTIONS = [
    ("plant.phi_l_meas", "estimator.phi_l_meas"),
    *_PLANT_TO_CONTROLLER,
    ("estimator.phi_l_hat", "controller.phi_l"),
    ("estimator.phi_l_dot_hat", "controller.phi_l_dot"),
    *_COMMANDS,
]

#: The paper's comparison: the controller sees the true swing angle and rate
#: (the estimator still runs, so its estimates are recorded beside the truth).
CONNECTIONS_TRUTH = [
    ("plant.phi_l_meas", "estimator.phi_l_meas"),
    *_PLANT_TO_CONTROLLER,
    ("plant.phi_l", "controller.phi_l"),
    ("plant.phi_l_dot", "controller.phi_l_dot"),
    *_COMMANDS,
]


def connections_for(estimator="cdkf"):
    if estimator == "cdkf":
        return list(CONNECTIONS)
    if estimator == "truth":
        return list(CONNECTIONS_TRUTH)
    raise ValueError(f"unknown estimator mode {estimator!r}: use 'cdkf' or 'truth'")
