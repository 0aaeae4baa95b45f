"""The FMU of :class:`CoopPlant4`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopPlant4

CoopPlant4 = slave_of(CoopPlant4)
