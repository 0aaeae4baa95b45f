"""The FMU of :class:`.component.CableAngleEKF3D`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CableAngleEKF3D

CableAngleEKF3D = slave_of(CableAngleEKF3D)
