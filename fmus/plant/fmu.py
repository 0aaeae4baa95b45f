"""The FMU of :class:`.component.QuadPayloadPlant`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import QuadPayloadPlant

QuadPayloadPlant = slave_of(QuadPayloadPlant)
