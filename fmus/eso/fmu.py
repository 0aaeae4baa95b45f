"""The FMU of :class:`.component.CableAngleESO`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CableAngleESO

CableAngleESO = slave_of(CableAngleESO)
