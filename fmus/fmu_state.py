"""FMU state as declared data, for both adapters (``fmi_slave.py``, FMI 2.0,
and ``fmi3_slave.py``, FMI 3.0).

Each component declares its state (``STATE``, a tuple of the fields below:
named floats, integers, booleans, fixed-shape float arrays, a random
generator's words), as a Reference-FMU's ``ModelData`` struct does.  A state
is those fields' values in one fixed binary layout (little-endian, no
padding), after a header::

    magic     8 bytes   b"QPSTATE\\0"
    version   uint32    FORMAT_VERSION
    identity  64 bytes  the model identifier, NUL-padded
    layout    32 bytes  SHA-256 of the declaration (names, kinds, shapes)
    length    uint64    the number of bytes after the header

and :class:`Layout.parse` accepts exactly that and nothing else: the exact
length, the magic, identity and layout of this FMU, booleans that are 0 or
1, integers within their declared range, finite times, padding that is
zero.  Parsing yields numbers keyed by the declaration's own paths: no byte
of a state names a class, a module, an attribute or a function, so bytes
from elsewhere can at worst set a declared number to a value the model then
refuses or steps from.  Nothing here imports ``pickle``.

Plain Python and the standard library, no FMI library: each FMU carries it
beside its adapter.
"""
import hashlib
import math
import struct

MAGIC = b"QPSTATE\x00"
#: The layout of the header and of every field below; a change of either is a new version.
FORMAT_VERSION = 1
_HEADER = struct.Struct("<8sI64s32sQ")
#: The bytes of a state's header.
HEADER_SIZE = _HEADER.size
_IDENTITY_WIDTH = 64


class StateError(ValueError):
    """Bytes that are not a state of this FMU; the message says why."""


def _resolve(root, path):
    """The object at ``path`` (attribute names and list indices, all from a declaration)."""
    obj = root
    for part in path:
        obj = obj[part] if isinstance(part, int) else getattr(obj, part)
    return obj


def _assign(root, path, value):
    parent = _resolve(root, path[:-1])
    last = path[-1]
    if isinstance(last, int):
        parent[last] = value
    else:
        setattr(parent, last, value)


def _split(name):
    """``"field.filters.1.x1"`` -> ``("field", "filters", 1, "x1")``."""
    return tuple(int(p) if p.isdigit() else p for p in name.split("."))


class Field:
    """One declared part of a state: ``name`` is its dotted path from the
    object that declares it (a number is a list index)."""

    kind = ""
    fmt = ""

    def __init__(self, name):
        self.name = name
        self.path = _split(name)

    @property
    def size(self):
        return struct.calcsize("<" + self.fmt)

    @property
    def count(self):
        """How many items of the layout's flat tuple the field takes."""
        return len(struct.unpack("<" + self.fmt, bytes(self.size)))

    def describe(self):
        return f"{self.kind} {self.name}"

    # what a field implements
    def pack(self, value):
        """The field's items for struct.pack (a tuple)."""
        raise NotImplementedError

    def unpack(self, items):
        """The value of the field's items; StateError if they are no value of it."""
        raise NotImplementedError

    def get(self, root):
        return _resolve(root, self.path)

    def put(self, root, value):
        _assign(root, self.path, value)


class Float(Field):
    """A float; ``time=True``: a time, which must be finite."""
    kind, fmt = "float", "d"

    def __init__(self, name, time=False):
        super().__init__(name)
        self.time = time

    def describe(self):
        return f"{'time' if self.time else 'float'} {self.name}"

    def pack(self, value):
        return (float(value),)

    def unpack(self, items):
        value = items[0]
        if self.time and not math.isfinite(value):
            raise StateError(f"{self.name} is a time and must be finite, got {value!r}")
        return value


class Maybe(Field):
    """Another field's value or None (a presence byte, then that field's
    bytes, zero when absent): what a model sets only once it has stepped
    (a cache's step size, the last update's time).  An attribute the object
    does not have yet reads as None, and None leaves a missing one missing."""

    def __init__(self, inner):
        super().__init__(inner.name)
        self.inner = inner
        self.kind = f"optional {inner.kind}"
        self.fmt = "?" + inner.fmt

    def describe(self):
        return "optional " + self.inner.describe()

    def get(self, root):
        try:
            return self.inner.get(root)
        except AttributeError:
            return None

    def pack(self, value):
        if value is None:
            return (False, *struct.unpack("<" + self.inner.fmt, bytes(self.inner.size)))
        return (True, *self.inner.pack(value))

    def unpack(self, items):
        if not items[0]:
            if struct.pack("<" + self.inner.fmt, *items[1:]) != bytes(self.inner.size):
                raise StateError(f"{self.name} is absent but its bytes are not zero")
            return None
        return self.inner.unpack(items[1:])

    def put(self, root, value):
        if value is not None:
            self.inner.put(root, value)
            return
        parent = _resolve(root, self.path[:-1])
        if isinstance(self.path[-1], str) and hasattr(parent, self.path[-1]):
            setattr(parent, self.path[-1], None)


class Int(Field):
    """An integer in ``[low, high]`` (stored as int64)."""
    kind, fmt = "int", "q"

    def __init__(self, name, low=-2 ** 63, high=2 ** 63 - 1):
        super().__init__(name)
        self.low, self.high = low, high

    def describe(self):
        return f"int {self.name} [{self.low}, {self.high}]"

    def pack(self, value):
        return (int(value),)

    def unpack(self, items):
        value = items[0]
        if not self.low <= value <= self.high:
            raise StateError(f"{self.name} must be in [{self.low}, {self.high}], got {value}")
        return value


def Int32(name):
    """An FMI Integer (int32)."""
    return Int(name, -2 ** 31, 2 ** 31 - 1)


class Bool(Field):
    """A boolean: one byte, 0 or 1."""
    kind, fmt = "bool", "B"

    def pack(self, value):
        return (1 if value else 0,)

    def unpack(self, items):
        if items[0] not in (0, 1):
            raise StateError(f"{self.name} is a boolean and must be 0 or 1, got {items[0]}")
        return bool(items[0])


class Floats(Field):
    """A fixed-shape array of floats, kept as nested tuples (``container=tuple``)
    or lists (``container=list``; restored in place, so that another
    reference to the list sees the values)."""
    kind = "floats"

    def __init__(self, name, shape, container=tuple):
        super().__init__(name)
        self.shape = (shape,) if isinstance(shape, int) else tuple(shape)
        self.container = container
        self.fmt = "d" * math.prod(self.shape)

    def describe(self):
        return f"floats{list(self.shape)} {self.container.__name__} {self.name}"

    def pack(self, value):
        flat = []

        def walk(v, depth):
            if len(v) != self.shape[depth]:
                raise StateError(f"{self.name}: {len(v)} values where the declaration has {self.shape[depth]}")
            for x in v:
                if depth + 1 < len(self.shape):
                    walk(x, depth + 1)
                else:
                    flat.append(float(x))
        walk(value, 0)
        return tuple(flat)

    def unpack(self, items):
        def build(flat, shape):
            if len(shape) == 1:
                return self.container(flat)
            step = len(flat) // shape[0]
            return self.container(build(flat[i * step:(i + 1) * step], shape[1:]) for i in range(shape[0]))
        return build(list(items), self.shape)

    def put(self, root, value):
        if self.container is list and len(self.shape) == 1:
            target = self.get(root)
            if type(target) is list and len(target) == len(value):
                target[:] = value
                return
        super().put(root, value)


class Buffer(Field):
    """A list (``container=list``, restored in place) or tuple of at most
    ``capacity`` floats (a count, then ``capacity`` floats, the unused ones
    0.0): what is left of a block of draws, the coordinates of the cable's
    current mode."""
    kind = "buffer"

    def __init__(self, name, capacity, container=list):
        super().__init__(name)
        self.capacity, self.container = capacity, container
        self.fmt = "I" + "d" * capacity

    def describe(self):
        return f"buffer[{self.capacity}] {self.container.__name__} {self.name}"

    def pack(self, value):
        if len(value) > self.capacity:
            raise StateError(f"{self.name}: {len(value)} values, more than its capacity {self.capacity}")
        values = [float(x) for x in value]
        return (len(values), *values, *([0.0] * (self.capacity - len(values))))

    def unpack(self, items):
        n = items[0]
        if n > self.capacity:
            raise StateError(f"{self.name}: {n} values, more than its capacity {self.capacity}")
        if struct.pack(f"<{self.capacity - n}d", *items[1 + n:]) != bytes(8 * (self.capacity - n)):
            raise StateError(f"{self.name}: the unused part of the buffer is not zero")
        return self.container(items[1:1 + n])

    def put(self, root, value):
        target = self.get(root)
        if self.container is list and type(target) is list:
            target[:] = value
        else:
            super().put(root, value)


class Generator(Field):
    """numpy's PCG64 generator at ``name`` (the generator or one of its bound
    methods): its 128-bit state and increment (16 bytes each, little-endian),
    ``has_uint32`` (0 or 1) and ``uinteger`` (uint32), the words of
    ``bit_generator.state``.  The increment of PCG64 is odd."""
    kind, fmt = "pcg64", "16s16sBI"

    @staticmethod
    def _generator(obj):
        return getattr(obj, "__self__", obj)  # a bound method (standard_normal) names its generator

    def pack(self, value):
        state = self._generator(value).bit_generator.state
        if state["bit_generator"] != "PCG64":
            raise StateError(f"{self.name}: a {state['bit_generator']} generator, declared PCG64")
        words = state["state"]
        return (words["state"].to_bytes(16, "little"), words["inc"].to_bytes(16, "little"),
                int(state["has_uint32"]), int(state["uinteger"]))

    def unpack(self, items):
        state, inc, has_uint32, uinteger = items
        inc = int.from_bytes(inc, "little")
        if not inc & 1:
            raise StateError(f"{self.name}: the PCG64 increment must be odd")
        if has_uint32 not in (0, 1):
            raise StateError(f"{self.name}: has_uint32 must be 0 or 1, got {has_uint32}")
        return {"bit_generator": "PCG64", "state": {"state": int.from_bytes(state, "little"), "inc": inc},
                "has_uint32": has_uint32, "uinteger": uinteger}

    def put(self, root, value):
        self._generator(self.get(root)).bit_generator.state = value


class Flags(Field):
    """A set of which only the declared ``keys`` may be members (one byte each):
    the episodes of :meth:`fmus.component.Component.warn_on_onset`."""
    kind = "flags"

    def __init__(self, name, keys):
        super().__init__(name)
        self.keys = tuple(keys)
        self.fmt = "B" * len(self.keys)

    def describe(self):
        return f"flags{list(self.keys)} {self.name}"

    def get(self, root):
        try:
            return super().get(root)
        except AttributeError:  # never set: no episode yet
            return set()

    def pack(self, value):
        unknown = set(value) - set(self.keys)
        if unknown:
            raise StateError(f"{self.name}: {sorted(unknown)} not declared")
        return tuple(1 if k in value else 0 for k in self.keys)

    def put(self, root, value):
        parent = _resolve(root, self.path[:-1])
        if value or hasattr(parent, self.path[-1]):  # never set and still empty: left unset
            setattr(parent, self.path[-1], value)

    def unpack(self, items):
        if any(b not in (0, 1) for b in items):
            raise StateError(f"{self.name}: a flag must be 0 or 1")
        return {k for k, b in zip(self.keys, items) if b}


class Text(Field):
    """None or a UTF-8 text of at most ``width`` bytes (a presence byte, the
    length, the bytes NUL-padded); a longer text is cut at a character
    boundary when saved (a message for the user)."""
    kind = "text"

    def __init__(self, name, width):
        super().__init__(name)
        self.width = width
        self.fmt = f"?I{width}s"

    def describe(self):
        return f"text[{self.width}] {self.name}"

    def pack(self, value):
        if value is None:
            return (False, 0, b"")
        data = str(value).encode("utf-8")[:self.width].decode("utf-8", "ignore").encode("utf-8")
        return (True, len(data), data)

    def unpack(self, items):
        present, n, data = items
        if not present:
            if n or data.strip(b"\0"):
                raise StateError(f"{self.name} is absent but its bytes are not zero")
            return None
        if n > self.width or data[n:].strip(b"\0"):
            raise StateError(f"{self.name}: a text of {n} bytes in {self.width}, or its padding is not zero")
        try:
            return data[:n].decode("utf-8")
        except UnicodeDecodeError:
            raise StateError(f"{self.name} is not UTF-8 text") from None


class Layout:
    """The fixed binary layout of a declaration (``fields``) of the FMU
    ``identity``, and its parser.

    ``present``: the index of a :class:`Bool` field that says whether the
    fields from ``tail`` on hold values (the model, which exists only once
    initialization has ended); when it is false they are zero bytes and
    parse as None."""

    def __init__(self, identity, fields, present=None, tail=None):
        self.identity = identity.encode("ascii")
        if len(self.identity) > _IDENTITY_WIDTH:
            raise ValueError(f"model identifier {identity!r} longer than {_IDENTITY_WIDTH} bytes")
        self.fields = tuple(fields)
        self.present, self.tail = present, len(self.fields) if tail is None else tail
        for part in (self.fields[:self.tail], self.fields[self.tail:]):
            names = [f.name for f in part]
            if len(set(names)) != len(names):
                raise ValueError(f"{identity}: a state field declared twice")
        self.body = struct.Struct("<" + "".join(f.fmt for f in self.fields))
        self._tail_offset = struct.calcsize("<" + "".join(f.fmt for f in self.fields[:self.tail]))
        text = f"{identity}\n" + "\n".join(("model " if k >= self.tail else "") + f.describe()
                                            for k, f in enumerate(self.fields))
        self.digest = hashlib.sha256(text.encode("utf-8")).digest()
        self.size = _HEADER.size + self.body.size
        self._header = _HEADER.pack(MAGIC, FORMAT_VERSION, self.identity, self.digest, self.body.size)
        self._counts = tuple(f.count for f in self.fields)

    def pack(self, values):
        """The state's bytes.

        Parameters
        ----------
        values : list
            One value per field, in order; those of the tail are not read
            when the ``present`` field's value is false.

        Returns
        -------
        bytes
            The header and the values, :attr:`size` bytes.
        """
        items = []
        absent = self.present is not None and not values[self.present]
        for field, value in zip(self.fields[:self.tail], values):
            items.extend(field.pack(value))
        head = struct.pack("<" + "".join(f.fmt for f in self.fields[:self.tail]), *items)
        if absent:
            return self._header + head + bytes(self.body.size - len(head))
        items = []
        for field, value in zip(self.fields[self.tail:], values[self.tail:]):
            items.extend(field.pack(value))
        return self._header + head + struct.pack("<" + "".join(f.fmt for f in self.fields[self.tail:]), *items)

    def parse(self, data):
        """The values of a state's bytes.

        Parameters
        ----------
        data : bytes
            What :meth:`pack` wrote, or bytes from elsewhere.

        Returns
        -------
        list
            One value per field, in order (None for an absent tail).

        Raises
        ------
        StateError
            Naming what is wrong, if ``data`` is not exactly a state of this layout.
        """
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise StateError(f"a state is bytes, got {type(data).__name__}")
        data = bytes(data)
        if len(data) < _HEADER.size:
            raise StateError(f"{len(data)} bytes are too few for a state's header ({_HEADER.size})")
        magic, version, identity, digest, length = _HEADER.unpack_from(data)
        if magic != MAGIC:
            raise StateError("not a state of a quadpayload-fmi FMU (wrong magic)")
        if version != FORMAT_VERSION:
            raise StateError(f"state format version {version}, this FMU reads version {FORMAT_VERSION}")
        if identity != self.identity.ljust(_IDENTITY_WIDTH, b"\0"):
            shown = identity.rstrip(b"\0").decode("ascii", "replace")[:64]
            raise StateError(f"a state of {shown!r}, not of {self.identity.decode()}")
        if digest != self.digest:
            raise StateError(f"a state of another build of {self.identity.decode()} (its state declaration differs)")
        if length != self.body.size or len(data) != self.size:
            raise StateError(f"{len(data)} bytes, header length {length}: a state of "
                             f"{self.identity.decode()} is {self.size} bytes")
        items = self.body.unpack_from(data, _HEADER.size)
        values, i = [], 0
        for k, (field, n) in enumerate(zip(self.fields, self._counts)):
            if k == self.tail and self.present is not None and not values[self.present]:
                if data[_HEADER.size + self._tail_offset:].strip(b"\0"):
                    raise StateError(f"{self.fields[self.present].name} is false but the fields after it are not zero")
                return values + [None] * (len(self.fields) - k)
            values.append(field.unpack(items[i:i + n]))
            i += n
        return values


def capture(component):
    """The values of a component's declared state.

    Parameters
    ----------
    component : fmus.component.Component
        A component that has started.

    Returns
    -------
    list
        One value per field of ``type(component).STATE``, in order.
    """
    return [field.get(component) for field in component.STATE]


def rebuild(component_class, parameters, start_time, inputs, values):
    """A component in a saved state.

    Built from ``parameters``, started at ``start_time`` with ``inputs`` (so
    that every object its ``start`` makes exists), then every declared field
    set: what the declaration leaves out is what construction and start make
    from the parameters alone.

    Parameters
    ----------
    component_class : type
        A :class:`fmus.component.Component` subclass with its ``STATE``.
    parameters, inputs : dict
        Every parameter and every input by port name.
    start_time : float
        The time ``start`` is called at (s).
    values : list
        One value per field of ``component_class.STATE`` (:meth:`Layout.parse`, :func:`capture`).

    Returns
    -------
    fmus.component.Component
        The component; whatever construction or start raise is raised.
    """
    component = component_class(**parameters)
    component.start(start_time, inputs)
    component.messages()  # the start's notes were given when the state's run started
    for field, value in zip(component_class.STATE, values):
        field.put(component, value)
    return component
