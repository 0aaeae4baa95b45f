"""The FMU of :class:`.component.CableAngleCDKF`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CableAngleCDKF

CableAngleCDKF = slave_of(CableAngleCDKF)
