"""The FMU of :class:`CoopAllocation4`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopAllocation4

CoopAllocation4 = slave_of(CoopAllocation4)
