"""The project's components, in one list: folder -> (model identifier, FMU package).

``build_fmus.py`` builds one FMU of each; ``cosim/runner.py`` runs their
classes (``fmus/<folder>/component.py``, the class named as the model
identifier) without FMI.
"""
import importlib

COMPONENTS = {
    "plant": ("QuadPayloadPlant", "quadpayload_plant"),
    "estimator": ("CableAngleCDKF", "quadpayload_cdkf"),
    "controller": ("PayloadController", "quadpayload_controller"),
    "eso": ("CableAngleESO", "quadpayload_eso"),
    "ekf": ("CableAngleEKF", "quadpayload_ekf"),
    "ekf3d": ("CableAngleEKF3D", "quadpayload_ekf3d"),
    "plant3d": ("QuadPayloadPlant3D", "quadpayload_plant3d"),
    "controller3d": ("PayloadController3D", "quadpayload_controller3d"),
    "wind": ("WindField", "quadpayload_wind"),
    "trajectory": ("ReferenceTrajectory", "quadpayload_trajectory"),
    "trajectory3d": ("ReferenceTrajectory3D", "quadpayload_trajectory3d"),
    # cooperative transport (docs/coop.md)
    "coop_plant": ("CoopPlant2", "quadpayload_coop_plant2"),
    "coop_allocation": ("CoopAllocation2", "quadpayload_coop_allocation2"),
    "coop_controller": ("CoopController", "quadpayload_coop_controller"),
    "coop_plant3": ("CoopPlant3", "quadpayload_coop_plant3"),
    "coop_allocation3": ("CoopAllocation3", "quadpayload_coop_allocation3"),
    "coop_plant4": ("CoopPlant4", "quadpayload_coop_plant4"),
    "coop_allocation4": ("CoopAllocation4", "quadpayload_coop_allocation4"),
    "coop_plant2_rotors": ("CoopPlant2Rotors", "quadpayload_coop_plant2_rotors"),
}

_BY_IDENTIFIER = {identifier: folder for folder, (identifier, _) in COMPONENTS.items()}


def component_class(identifier):
    """The component class of a model identifier (``"QuadPayloadPlant"``);
    ``KeyError`` naming the known ones for any other."""
    if identifier not in _BY_IDENTIFIER:
        raise KeyError(f"{identifier!r} is not a component of this project (known: {', '.join(_BY_IDENTIFIER)})")
    module = importlib.import_module(f"fmus.{_BY_IDENTIFIER[identifier]}.component")
    return getattr(module, identifier)
