"""The FMU of :class:`.component.CableAngleEKF`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CableAngleEKF

CableAngleEKF = slave_of(CableAngleEKF)
