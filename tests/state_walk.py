"""The leaves of a component's object tree, for comparing two components
bit for bit (tests/models/test_state_declarations.py)."""
import struct
import types

import numpy as np


def leaves(obj, path="", out=None, seen=None):
    """``{path: (type name, value key)}`` of every number, string, None and
    generator state reachable from ``obj`` through attributes, lists,
    tuples, dicts and sets; floats keyed by their bits (NaN equals NaN)."""
    out = {} if out is None else out
    seen = set() if seen is None else seen
    if isinstance(obj, (bool, int, str, type(None), np.integer, np.bool_)):
        out[path] = (type(obj).__name__, obj)
    elif isinstance(obj, (float, np.floating)):
        out[path] = (type(obj).__name__, struct.pack("<d", float(obj)))
    elif isinstance(obj, np.ndarray):
        out[path] = ("ndarray", obj.dtype.str, obj.shape, obj.tobytes())
    elif id(obj) in seen:
        return out  # a shared constant, compared where first met
    elif isinstance(obj, np.random.Generator):
        out[path] = ("Generator", repr(obj.bit_generator.state))
    elif callable(obj) and hasattr(obj, "__self__") and isinstance(obj.__self__, np.random.Generator):
        out[path] = ("Generator method", obj.__name__, repr(obj.__self__.bit_generator.state))
    elif isinstance(obj, types.MethodType):  # a strategy chosen at construction (the EKF's predict)
        out[path] = ("method", obj.__func__.__qualname__, id(obj.__self__) in seen)
    elif isinstance(obj, (list, tuple)):
        seen.add(id(obj))
        out[path] = (type(obj).__name__, len(obj))
        for i, v in enumerate(obj):
            leaves(v, f"{path}.{i}", out, seen)
    elif isinstance(obj, (set, frozenset)):
        out[path] = (type(obj).__name__, tuple(sorted(map(repr, obj))))
    elif isinstance(obj, dict):
        seen.add(id(obj))
        out[path] = ("dict", tuple(map(repr, obj)))
        for k, v in obj.items():
            leaves(v, f"{path}[{k!r}]", out, seen)
    elif hasattr(obj, "__dict__") and _project_class(obj) is not None:
        seen.add(id(obj))
        cls = _project_class(obj)
        out[path] = ("object", f"{cls.__module__}.{cls.__qualname__}")
        for k, v in vars(obj).items():
            leaves(v, f"{path}.{k}" if path else k, out, seen)
    else:
        out[path] = ("other", repr(obj))
    return out


def _project_class(obj):
    """The first class of ``obj``'s that is the project's (a test's subclass of a component is that component)."""
    return next((c for c in type(obj).__mro__ if c.__module__.split(".")[0] == "fmus"), None)


def differences(a, b):
    """The paths whose leaves differ between two ``leaves`` maps."""
    return sorted(p for p in set(a) | set(b) if a.get(p) != b.get(p))
