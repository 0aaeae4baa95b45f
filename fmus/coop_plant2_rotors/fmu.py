"""The FMU of :class:`CoopPlant2Rotors`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopPlant2Rotors

CoopPlant2Rotors = slave_of(CoopPlant2Rotors)
