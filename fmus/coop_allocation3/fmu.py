"""The FMU of :class:`CoopAllocation3`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopAllocation3

CoopAllocation3 = slave_of(CoopAllocation3)
