"""FMU state as bytes, for both adapters (``fmi_slave.py``, FMI 2.0, and
``fmi3_slave.py``, FMI 3.0): a pickle written by the FMU and read back by
an unpickler that accepts nothing that could run code.

Plain Python, no FMI library: each FMU carries it beside its adapter.
"""
import io
import pickle


def _public_getattr(owner, name, *default):
    """getattr without the dunder and private names through which an object
    reaches modules and globals it was not given."""
    if not isinstance(name, str) or name.startswith("_"):
        raise pickle.UnpicklingError(f"attribute {name!r} is not part of an FMU state")
    return getattr(owner, name, *default)


class StateUnpickler(pickle.Unpickler):
    """Unpickles a serialized FMU state, and nothing that could run code.

    The bytes come back from the host; a state holds only builtins, numpy
    arrays and generators, the classes of this FMU's own package and the
    few of its FMI library that a slave keeps (``library_modules``)."""

    _PACKAGE = __name__.rsplit(".", 1)[0]
    _BUILTINS = frozenset({"set", "frozenset", "complex", "slice", "range", "bytearray", "object"})
    _MODULES = frozenset({"collections", "copyreg", "uuid", "enum"})

    def __init__(self, file, library_modules=()):
        super().__init__(file)
        self._allowed = self._MODULES | frozenset(library_modules)

    def find_class(self, module, name):
        if module == "builtins" and name == "getattr":
            return _public_getattr  # how pickle rebuilds bound methods and enum members
        top = module.split(".", 1)[0]
        if (top == "numpy" or module == self._PACKAGE or module.startswith(self._PACKAGE + ".")
                or module in self._allowed or (module == "builtins" and name in self._BUILTINS)):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not part of an FMU state")


def state_to_bytes(state):
    """The pickle of a state; empty bytes if it cannot be pickled (the
    contract layer sees them and says so)."""
    try:
        return pickle.dumps(state, protocol=4)
    except Exception:
        return b""


def state_from_bytes(data, library_modules=()):
    """The state in ``data``; None if it is no state of this FMU (the slave's
    set-state then reports it)."""
    try:
        return StateUnpickler(io.BytesIO(data), library_modules).load()
    except Exception:
        return None
