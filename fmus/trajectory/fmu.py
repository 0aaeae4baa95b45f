"""The FMU of :class:`.component.ReferenceTrajectory`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import ReferenceTrajectory

ReferenceTrajectory = slave_of(ReferenceTrajectory)
