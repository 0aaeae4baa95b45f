"""The FMU of :class:`.component.FirstOrderLag`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import FirstOrderLag

FirstOrderLag = slave_of(FirstOrderLag)
