"""What the FMI 2.0 and the FMI 3.0 adapters (``fmi_slave.py``, pythonfmu;
``fmi3_slave.py``, pythonfmu3) share: the guarded accessors, initialization,
``_fail``, the FMU state of the whole slave, and the parts of the
modelDescription the libraries leave out (units, bounds, capabilities).

Plain Python, no FMI library: each FMU carries it beside its adapter.  An
adapter mixes :class:`SlaveCommon` in before its library's slave class and
says, in class attributes, how its FMI version spells things:
``_PREFIX`` ("fmi2"), ``_STATE_WORD`` ("FMUstate"), the statuses its
``log`` takes (``_OK``, ``_WARNING``, ``_ERROR``) and ``_TIME``, the
attribute that holds the time the model started at.

No exception may leave an FMI call (the top of ``fmi_slave.py`` and
``fmi3_slave.py``: both libraries then release the Python instance twice):
what fails here is logged as an error, and the contract layer
(fmus/native/contract.c, contract3.c), which always sees the slave's log,
makes the call return the error status.
"""
import ctypes
import math
import sys
import traceback
from xml.etree.ElementTree import Element, SubElement

from .checks import ModelInputError
from .component import WARNING, check_parameter_values
from .fmu_state import Bool, Float, Int32, Layout, StateError, Text, capture, rebuild
from .ports import UNITS


class SlaveCommon:
    """The version-independent part of a component's slave."""

    _PREFIX = None       # "fmi2" or "fmi3": how the messages name the FMI functions
    _STATE_WORD = None   # "FMUstate" or "FMUState": as the functions spell it
    _OK = _WARNING = _ERROR = None  # the library's statuses, for self.log
    _TIME = None  # "start_time" or "time": where the slave keeps the time its model starts at
    #: The contract layer's exchange (fmus/io_blocks.py), set in the instance
    #: when it attaches; None: the values are attributes.
    _exchange = None

    def _index_ports(self, classes):
        """After the variables are registered: the names by causality, and
        value reference -> attribute per FMI type (``classes``: pairs of type
        name and library class).  The contract layer lets only known
        references of the right type through, so one dict lookup per value is
        all a getter needs (the libraries' own getters look the variable up
        and call a closure)."""
        self._parameter_names = tuple(p.name for p in self.PORTS if p.causality == "parameter")
        self._input_names = tuple(p.name for p in self.PORTS if p.causality == "input")
        self._names = {kind: {vr: v.name for vr, v in self.vars.items() if type(v) is cls} for kind, cls in classes}
        self._error = None
        self.model = None

    # -- FMI calls ----------------------------------------------------------------

    def _initialize(self, start_time):
        """fmiXExitInitializationMode: build the model from the parameters
        and start it at ``start_time``; then ``_attach``, unless the
        parameters were refused."""
        self._error = None
        component = self.COMPONENT
        try:
            values = {name: getattr(self, name) for name in self._parameter_names}
            check_parameter_values(component, values)
        except ModelInputError as error:
            return self._fail(str(error))
        try:
            self.model = component(**values)
            self._publish(self.model.start(start_time, self._inputs_now()))
        except ModelInputError as error:
            self._fail(f"invalid parameter or initial value: {error}")
        except Exception as error:  # a bug: say so rather than crash the host
            self._fail(f"internal error during initialization: {error!r}\n{traceback.format_exc()}")
        finally:
            self._pass_on_messages()
            self._attach()

    def _attach(self):
        """At the end of initialization (each adapter attaches to the exchange)."""

    def _inputs_now(self):
        return {name: getattr(self, name) for name in self._input_names}

    def _publish(self, outputs):
        self.__dict__.update(outputs)

    def _pass_on_messages(self):
        if self.model is not None:
            for level, text in self.model.messages():
                self.log(text, self._WARNING if level == WARNING else self._OK)

    def _fail(self, message):
        """Log an error and refuse to step from now on.  With the contract
        layer the FMI call returns the error status.  The Real outputs become
        NaN, so that a host that ignores status codes (ecos 0.7.2 does) still
        sees that the results are not valid."""
        self._error = message
        self.log(message, self._ERROR)
        shared = self._exchange if self._exchange is not None and self._exchange.attached else None
        if shared is not None:
            shared.load(self.__dict__)
        for port in self.PORTS:
            if port.causality == "output" and port.type == "Real":
                setattr(self, port.name, math.nan)
        if shared is not None:
            shared.store(self.__dict__)

    # -- values and FMU state ---------------------------------------------------
    # The contract layer lets through only known value references of the
    # right type, so the accessors cannot meet a bad one; these make sure that
    # nothing else they meet can raise into the library either.

    def _guarded(self, what, call, fallback):
        try:
            return call()
        except Exception as error:
            self.log(f"internal error in {what}: {error!r}", self._ERROR)
            return fallback

    def _get(self, kind, vrs, convert, fallback):
        # one value per reference, whatever happens: pythonfmu3 reads exactly
        # nValues items from what a getter returns (PyList_GetItem, unchecked)
        try:
            names, values = self._names[kind], self.__dict__
            return [convert(values[names[vr]]) for vr in vrs]
        except Exception as error:
            self.log(f"internal error in {self._PREFIX}Get{kind}: {error!r}", self._ERROR)
            return [fallback] * len(vrs)

    def _set(self, kind, vrs, values):
        try:
            names, attributes = self._names[kind], self.__dict__
            for vr, value in zip(vrs, values):
                attributes[names[vr]] = value
        except Exception as error:
            self.log(f"internal error in {self._PREFIX}Set{kind}: {error!r}", self._ERROR)

    # -- FMU state (fmus/fmu_state.py) ----------------------------------------------------
    # A state is bytes: the slave's port values, its time and error, then,
    # once initialization has ended, its component's declared STATE.  The
    # model is rebuilt from the state's parameters, started at its time with
    # its inputs, and given the declared values (fmus.fmu_state.rebuild).

    @classmethod
    def _state_layout(cls):
        layout = cls.__dict__.get("_layout")
        if layout is None:
            head = [_PORT_FIELDS[p.type](p.name) for p in cls.PORTS]
            head += [Float(cls._TIME, time=True), Text("_error", ERROR_TEXT_WIDTH), Bool("model")]
            layout = Layout(cls.__name__, head + list(cls.COMPONENT.STATE), present=len(head) - 1, tail=len(head))
            cls._layout = layout
        return layout

    def _state_bytes(self):
        layout = self._state_layout()
        model = self.model
        values = [field.get(self) for field in layout.fields[:layout.present]] + [model is not None]
        return layout.pack(values + (capture(model) if model is not None else []))

    @classmethod
    def _state_values(cls, data):
        """The slave's attributes and its model in the state ``data``;
        StateError saying why if ``data`` is not a state of this FMU, or its
        values do not make a model."""
        layout = cls._state_layout()
        values = layout.parse(data)
        n = layout.present
        attributes = {field.name: value for field, value in zip(layout.fields[:n], values[:n])}
        model = None
        if values[n]:
            parameters = {p.name: attributes[p.name] for p in cls.PORTS if p.causality == "parameter"}
            inputs = {p.name: attributes[p.name] for p in cls.PORTS if p.causality == "input"}
            try:
                check_parameter_values(cls.COMPONENT, parameters)
                model = rebuild(cls.COMPONENT, parameters, attributes[cls._TIME], inputs, values[n + 1:])
            except Exception as error:  # whatever the values, the state is refused, never half restored
                raise StateError(f"its values do not make a {cls.COMPONENT.__name__}: {error}") from None
        return attributes, model

    def _get_fmu_state(self):
        """The whole state as bytes (they are also the serialized state)."""
        def save():
            if self._exchange is not None and self._exchange.attached:
                self._exchange.load(self.__dict__)
            return self._state_bytes()
        return self._guarded(f"{self._PREFIX}Get{self._STATE_WORD}", save, None)

    def _set_fmu_state(self, state):
        try:
            attributes, model = self._state_values(state)
        except StateError as error:
            self.log(f"{self._PREFIX}Set{self._STATE_WORD}: not a state of this FMU: {error}", self._ERROR)
            return
        except Exception as error:  # a bug: said, never raised into the library
            self.log(f"internal error in {self._PREFIX}Set{self._STATE_WORD}: {error!r}", self._ERROR)
            return

        def restore():
            self.__dict__.update(attributes)
            self.model = model
            if self._exchange is not None:
                # the layer detaches if the state is from before initialization ended
                self._exchange.store(self.__dict__)
        self._guarded(f"{self._PREFIX}Set{self._STATE_WORD}", restore, None)

    @classmethod
    def _fmu_state_to_bytes(cls, state):
        # the state is its bytes; anything else gives empty bytes, which the contract layer refuses
        return state if isinstance(state, bytes) else b""

    @classmethod
    def _fmu_state_from_bytes(cls, data):
        """``data`` if it is a state of this FMU (everything a set would check,
        checked now); else the reason as a str, which the contract layer
        refuses at once (fmiXDeSerializeFMUstate returns the error status)."""
        try:
            cls._state_values(data)
        except Exception as error:
            return str(error) or type(error).__name__
        return bytes(data)

    # -- modelDescription ---------------------------------------------------------

    def _add_capabilities(self, co_simulation):
        """What the contract layer and _get_fmu_state provide."""
        co_simulation.set(f"canGetAndSet{self._STATE_WORD}", "true")
        co_simulation.set(f"canSerialize{self._STATE_WORD}", "true")
        co_simulation.set("canHandleVariableCommunicationStepSize", "true")

    def _add_units(self, root):
        """The UnitDefinitions of the ports' units (Real ports only have
        units), after the CoSimulation element."""
        used = sorted({p.unit for p in self.PORTS if p.unit and p.type == "Real"})
        if used:
            units = Element("UnitDefinitions")
            for name in used:
                unit = SubElement(units, "Unit", name=name)
                SubElement(unit, "BaseUnit", UNITS[name])
            root.insert(list(root).index(root.find("CoSimulation")) + 1, units)


#: port type -> its field in a state
_PORT_FIELDS = {"Real": Float, "Integer": Int32, "Boolean": Bool}
#: The bytes of the error message a state keeps (a longer one is cut).
ERROR_TEXT_WIDTH = 1024


def bound_text(port, bound):
    """A port's ``min`` or ``max`` as the modelDescription writes it."""
    return str(int(bound)) if port.type == "Integer" else repr(float(bound))


def drop_duplicate_path_entry(first=None):
    """The library's instance constructor has just put the resources folder
    in front of sys.path, as a new string it keeps a reference to: if the
    folder is there already (and is ``first``, if given), drop the new entry
    and that reference, so that nothing grows with the number of instances."""
    path = sys.path
    if len(path) > 1 and isinstance(path[0], str) and (first is None or path[0] == first) and path[0] in path[1:]:
        inserted = path.pop(0)
        # Held by this frame, getrefcount's argument and the library's leak only.
        if sys.getrefcount(inserted) == 3:
            ctypes.pythonapi.Py_DecRef(ctypes.py_object(inserted))
