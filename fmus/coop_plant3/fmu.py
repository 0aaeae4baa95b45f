"""The FMU of :class:`CoopPlant3`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopPlant3

CoopPlant3 = slave_of(CoopPlant3)
