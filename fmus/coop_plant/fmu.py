"""The FMU of :class:`.component.CoopPlant2`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopPlant2

CoopPlant2 = slave_of(CoopPlant2)
