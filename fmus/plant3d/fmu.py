"""The FMU of :class:`.component.QuadPayloadPlant3D`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import QuadPayloadPlant3D

QuadPayloadPlant3D = slave_of(QuadPayloadPlant3D)
