"""The system: which FMU plays which role, and how their ports connect.

This is data, not code: swapping a component means changing a path in
``FMUS``, and the master checks every connection below against the
modelDescription of the FMU it actually loads.
"""
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = ROOT / "build" / "fmus"
SSP = ROOT / "build" / "QuadPayload.ssp"
STEP_SIZE = 0.01

#: instance name -> FMU file (in the build folder)
FMUS = {
    "plant": "QuadPayloadPlant.fmu",
    "estimator": "CableAngleCDKF.fmu",
    "controller": "PayloadController.fmu",
}

#: The spatial plant, with the planar plant's ports among its own (--plant 3d).
PLANT3D_FMU = "QuadPayloadPlant3D.fmu"

#: The second estimator, of another design with the CDKF's ports (--compare-estimators).
ESO_FMU = "CableAngleESO.fmu"

#: The order of a digital controller: the plant steps to t_k and is measured,
#: the estimator takes the measurement at t_k, then the controller computes
#: the command at t_k from both; the plant holds it over [t_k, t_k+1].
ORDER = ("plant", "estimator", "controller")

#: (source output, target input), each as "instance.variable".  build_fmus.py
#: writes them into build/QuadPayload.ssp, and run.py reads them back from there.
CONNECTIONS = [
    ("plant.phi_l_meas", "estimator.phi_l_meas"),
    ("plant.x_Q", "controller.x_Q"),
    ("plant.z_Q", "controller.z_Q"),
    ("plant.vx_Q", "controller.vx_Q"),
    ("plant.vz_Q", "controller.vz_Q"),
    ("plant.theta", "controller.theta"),
    ("plant.omega_y", "controller.omega_y"),
    ("estimator.phi_l_hat", "controller.phi_l"),
    ("estimator.phi_l_dot_hat", "controller.phi_l_dot"),
    ("controller.u1", "plant.u1"),
    ("controller.tau_y", "plant.tau_y"),
]

#: The paper's comparison: the controller sees the true swing angle and rate
#: (the estimator still runs, so its estimates are recorded beside the truth).
TRUTH_SOURCES = {"controller.phi_l": "plant.phi_l", "controller.phi_l_dot": "plant.phi_l_dot"}

# -- the spatial system (issue 4): 3D plant, one CDKF per swing angle, 3D controller

FMUS_3D = {
    "plant": "QuadPayloadPlant3D.fmu",
    "estimator": "CableAngleCDKF.fmu",       # phi_l, the longitudinal swing
    "estimator_lat": "CableAngleCDKF.fmu",   # theta_l, the lateral swing: the same filter
    "controller": "PayloadController3D.fmu",
}
ORDER_3D = ("plant", "estimator", "estimator_lat", "controller")
_STATES_3D = ("x_Q", "y_Q", "z_Q", "vx_Q", "vy_Q", "vz_Q", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
CONNECTIONS_3D = [
    ("plant.phi_l_meas", "estimator.phi_l_meas"),
    ("plant.theta_l_meas", "estimator_lat.phi_l_meas"),
    *((f"plant.{name}", f"controller.{name}") for name in _STATES_3D),
    ("estimator.phi_l_hat", "controller.phi_l"),
    ("estimator.phi_l_dot_hat", "controller.phi_l_dot"),
    ("estimator_lat.phi_l_hat", "controller.theta_l"),
    ("estimator_lat.phi_l_dot_hat", "controller.theta_l_dot"),
    *((f"controller.{name}", f"plant.{name}") for name in ("u1", "tau_x", "tau_y", "tau_z")),
]
TRUTH_SOURCES_3D = {"controller.phi_l": "plant.phi_l", "controller.phi_l_dot": "plant.phi_l_dot",
                    "controller.theta_l": "plant.theta_l", "controller.theta_l_dot": "plant.theta_l_dot"}


class System(NamedTuple):
    """Instances and their FMU files, stepping order, wiring, the sources the
    truth mode substitutes, and the name of the SSP the build writes."""
    fmus: dict
    order: tuple
    connections: list
    truth_sources: dict
    ssp: str


SYSTEMS = {
    "planar": System(FMUS, ORDER, CONNECTIONS, TRUTH_SOURCES, "QuadPayload.ssp"),
    "spatial": System(FMUS_3D, ORDER_3D, CONNECTIONS_3D, TRUTH_SOURCES_3D, "QuadPayload3D.ssp"),
}


def connections_for(estimator="cdkf", connections=CONNECTIONS, truth_sources=TRUTH_SOURCES):
    """The connections of a mode: 'cdkf' as given, 'truth' with the
    controller's swing inputs taken from the plant instead."""
    if estimator == "cdkf":
        return list(connections)
    if estimator == "truth":
        return [(truth_sources.get(target, source), target) for source, target in connections]
    raise ValueError(f"unknown estimator mode {estimator!r}: use 'cdkf' or 'truth'")
