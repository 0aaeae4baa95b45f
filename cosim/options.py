"""The command lines' text of a run's options (``--set``, ``--swap``,
``--record``) read into values, each with the message the command line
prints for a malformed one (:class:`cosim.ConfigurationError`); and
:func:`merge`, of nested parameter values."""
import numbers
from pathlib import Path

import numpy as np

from quadpayload_util.errors import ConfigurationError


def value_text(value):
    """A parameter's value as the command line takes it back, exactly:
    booleans as true/false, integers as such, reals as their repr (the
    shortest text that reads back as the same double)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    return repr(float(value))


def parse_value(text):
    """A --set value: an integer, a real (nan and inf included) or true/false."""
    text = text.strip()
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    raise ValueError(text)


def parse_set(items):
    """``["plant.m_l=0.3", ...]`` -> ``{"plant": {"m_l": 0.3}}``."""
    out = {}
    for item in items:
        target, eq, text = item.partition("=")
        instance, dot, name = target.partition(".")
        if not eq or not dot or not instance or not name:
            raise ConfigurationError(f"--set {item!r}: expected instance.name=value, e.g. plant.m_l=0.3")
        try:
            value = parse_value(text)
        except ValueError:
            raise ConfigurationError(f"--set {item!r}: {text!r} is not a number or true/false") from None
        out.setdefault(instance, {})[name] = value
    return out


def parse_record(text):
    """``"plant.x_Q,plant.phi_l"`` -> ``["plant.x_Q", "plant.phi_l"]``; None: every output."""
    if text is None:
        return None
    names = list(dict.fromkeys(name.strip() for name in text.split(",") if name.strip()))
    if not names:
        raise ConfigurationError("--record: name at least one output, e.g. --record plant.x_Q,plant.phi_l")
    return names


def parse_swap(items):
    """``["estimator=Other.fmu"]`` -> ``{"estimator": Path("Other.fmu")}``
    (that the instance and the file exist is the run's check)."""
    out = {}
    for item in items:
        instance, eq, path = item.partition("=")
        if not eq or not instance or not path:
            raise ConfigurationError(f"--swap {item!r}: expected instance=path/to/Other.fmu")
        out[instance] = Path(path)
    return out


def merge(base, override):
    """``override``'s values over ``base``'s, both ``{instance: {name: value}}``: a new dict."""
    merged = {k: dict(v) for k, v in base.items()}
    for instance, values in override.items():
        merged.setdefault(instance, {}).update(values)
    return merged


def check_known_options(parser, argv):
    """Name an option ``parser`` does not know before argparse reads the rest:
    argparse reports a missing positional argument first (``run --zzz``
    would say "the following arguments are required: case"), and exits 2
    as ``parser.error`` does."""
    known = list(parser._option_string_actions)
    for token in argv:
        if token == "--":
            return
        name = token.split("=", 1)[0]
        if not name.startswith("-") or name == "-" or parser._negative_number_matcher.match(name):
            continue
        if name in known or (name.startswith("--") and any(k.startswith(name) for k in known)):
            continue  # argparse takes an unambiguous prefix of a long option
        parser.error(f"unrecognized arguments: {token}")
