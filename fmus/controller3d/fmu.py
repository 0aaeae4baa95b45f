"""The FMU of :class:`.component.PayloadController3D`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import PayloadController3D

PayloadController3D = slave_of(PayloadController3D)
