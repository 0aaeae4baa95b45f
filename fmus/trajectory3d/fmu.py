"""The FMU of :class:`.component.ReferenceTrajectory3D`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import ReferenceTrajectory3D

ReferenceTrajectory3D = slave_of(ReferenceTrajectory3D)
