"""The slave's side of the contract layer's exchange (fmus/native/contract.c,
"The exchange"; contract3.c for FMI 3.0): the C blocks that hold a
component's inputs and outputs once its initialization has ended, so that
the host's fmi2Set* and fmi2Get* (fmi3Set*, fmi3Get*) of a step are answered
in C and only fmi2DoStep (fmi3DoStep) enters Python.

pythonfmu enters Python for every fmi2Set*/fmi2Get* call (the GIL, a list per
call, a method call, its log queue); three FMUs stepped by a master make ten
such crossings a step, most of the FMI layer's cost.  The blocks are read and
written here with one ``struct`` call per block and step.

Without the layer (pythonfmu's own binaries, a host that copied the binary
elsewhere) :func:`attach` returns None and the slave keeps its values in its
attributes, as pythonfmu does.
"""
import ctypes
import os
import struct
import sys
from operator import itemgetter
from pathlib import Path

#: the layer's type codes (contract.c's VariableType; contract3.c takes the
#: same codes for Float64, Int32 and Boolean) and blocks
_TYPE_CODES = {"Real": 0, "Integer": 1, "Boolean": 2, "Float64": 0, "Int32": 1}
#: the types whose values are C doubles (the real blocks); the others are C ints
_REALS = frozenset({"Real", "Float64"})
#: where the FMU's binary is, by FMI version
_BINARIES = {2: "linux64", 3: "x86_64-linux"}
_REAL_IN, _REAL_OUT, _INT_IN, _INT_OUT = range(4)


def _library(resources, identifier, fmi_version=2):
    """The contract layer this instance runs behind: the FMU's own binary,
    already loaded by the host (never loaded a second time here)."""
    if not resources or not sys.platform.startswith("linux"):
        return None
    binary = Path(resources).parent / "binaries" / _BINARIES[fmi_version] / f"{identifier}.so"
    try:
        library = ctypes.CDLL(str(binary), mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        attach = library.quadpayload_exchange_attach
    except (OSError, AttributeError):  # not loaded from there, or a binary without the exchange
        return None
    attach.restype, attach.argtypes = ctypes.c_void_p, []
    library.quadpayload_exchange_block.restype = ctypes.c_void_p
    library.quadpayload_exchange_block.argtypes = [ctypes.c_void_p, ctypes.c_int]
    library.quadpayload_exchange_slot.restype = ctypes.c_int
    library.quadpayload_exchange_slot.argtypes = [ctypes.c_int, ctypes.c_uint]
    return library


class _Block:
    """One block: the names in slot order and one struct for all of them."""

    def __init__(self, library, address, block, names, code):
        self.names, self.n = tuple(names), len(names)
        self.format = struct.Struct(f"={self.n}{code}")
        kind = ctypes.c_double if code == "d" else ctypes.c_int
        array = (kind * max(self.n, 1)).from_address(library.quadpayload_exchange_block(address, block))
        # a memoryview made once: struct reads and writes it without asking
        # ctypes for a new buffer (and its format string) on every call
        self.array, self.buffer = array, memoryview(array).cast("B")
        self.pick = itemgetter(*self.names) if self.n > 1 else (lambda values: (values[self.names[0]],))

    def read(self):
        return self.format.unpack_from(self.buffer)

    def write(self, values):
        """``values``: a mapping with every name of the block."""
        if self.n:
            self.format.pack_into(self.buffer, 0, *self.pick(values))


class IOBlocks:
    """The attached blocks of one instance (``ports``: ``(name, type,
    causality, value reference)`` of every variable)."""

    def __init__(self, library, address, ports):
        #: the layer's flag (``.value``): whether it answers from the blocks (it
        #: detaches on fmi2Reset and on restoring a state from before
        #: initialization ended)
        self.library, self.flag = library, ctypes.c_int.from_address(address)
        slotted = {}
        for name, kind, causality, vr in ports:
            if kind in _TYPE_CODES and causality in ("input", "output"):
                slot = library.quadpayload_exchange_slot(_TYPE_CODES[kind], vr)
                if slot < 0:
                    raise ValueError(f"{name} has no slot in the contract layer's exchange")
                block = (_REAL_IN if causality == "input" else _REAL_OUT) if kind in _REALS else \
                    (_INT_IN if causality == "input" else _INT_OUT)
                slotted.setdefault(block, {})[slot] = name
        self._booleans = frozenset(name for name, kind, _, _ in ports if kind == "Boolean")
        blocks = []
        for block in range(4):
            by_slot = slotted.get(block, {})
            if sorted(by_slot) != list(range(len(by_slot))):
                raise ValueError("the exchange's slots do not match the variables")
            blocks.append(_Block(library, address, block, [by_slot[i] for i in range(len(by_slot))],
                                 "d" if block in (_REAL_IN, _REAL_OUT) else "i"))
        self.real_in, self.real_out, self.int_in, self.int_out = blocks
        self.inputs, self.publish = self._fast_paths()

    @property
    def attached(self):
        return self.flag.value != 0

    def _fast_paths(self):
        """``inputs()`` and ``publish(outputs)``, once per step each: closures
        over one block's struct and buffer when the component has only Real
        inputs and outputs (all of ours but the plants' Boolean outputs)."""
        real_in, real_out, int_in, int_out = self.real_in, self.real_out, self.int_in, self.int_out
        unpack, in_buffer, in_names = real_in.format.unpack_from, real_in.buffer, real_in.names
        pack, out_buffer, pick = real_out.format.pack_into, real_out.buffer, real_out.pick
        booleans = self._booleans

        def inputs():
            """The inputs by name, as the component takes them, and the Real ones' values."""
            reals = unpack(in_buffer)
            values = dict(zip(in_names, reals))
            if int_in.n:
                values.update((name, bool(v) if name in booleans else v)
                              for name, v in zip(int_in.names, int_in.read()))
            return values, reals

        def publish(outputs):
            """Write the outputs (a mapping with every output) into their blocks."""
            if real_out.n:
                pack(out_buffer, 0, *pick(outputs))
            if int_out.n:
                int_out.format.pack_into(int_out.buffer, 0, *map(int, int_out.pick(outputs)))
        return inputs, publish

    def store(self, attributes):
        """The blocks from the slave's attributes (after initialization, a
        restored state, a failure)."""
        self.real_in.write(attributes)
        if self.int_in.n:
            self.int_in.format.pack_into(self.int_in.buffer, 0, *map(int, self.int_in.pick(attributes)))
        self.publish(attributes)

    def load(self, attributes):
        """The slave's attributes from the blocks (before its state is saved)."""
        for block in (self.real_in, self.real_out, self.int_in, self.int_out):
            for name, value in zip(block.names, block.read()):
                attributes[name] = bool(value) if name in self._booleans else value


def attach(resources, identifier, ports, fmi_version=2):
    """Attach to the layer's exchange of the instance being initialized.

    Parameters
    ----------
    resources : str or None
        The FMU's resources folder (the binary is beside it).
    identifier : str
        The model identifier, the binary's name.
    ports : list of tuple
        ``(name, type, causality, value reference)`` of every variable.
    fmi_version : int
        2 or 3: which binaries folder holds the layer.

    Returns
    -------
    IOBlocks or None
        The attached exchange (call during fmi2ExitInitializationMode or
        fmi3ExitInitializationMode), or None without the layer.
    """
    library = _library(resources, identifier, fmi_version)
    address = library.quadpayload_exchange_attach() if library is not None else None
    if not address:
        return None
    try:
        return IOBlocks(library, address, ports)
    except ValueError:  # a layer built for other variables: both sides keep to the attributes
        ctypes.c_int.from_address(address).value = 0
        return None
