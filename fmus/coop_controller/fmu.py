"""The FMU of :class:`.component.CoopController`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import CoopController

CoopController = slave_of(CoopController)
