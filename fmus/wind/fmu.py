"""The FMU of :class:`.component.WindField`: the generic adapter bound to it."""
from ..fmi_slave import slave_of
from .component import WindField

WindField = slave_of(WindField)
