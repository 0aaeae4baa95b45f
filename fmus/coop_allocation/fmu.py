"""The FMU of :class:`.component.CoopAllocation2`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopAllocation2

CoopAllocation2 = slave_of(CoopAllocation2)
