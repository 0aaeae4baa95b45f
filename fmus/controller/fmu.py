"""The FMU of :class:`.component.PayloadController`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import PayloadController

PayloadController = slave_of(PayloadController)
