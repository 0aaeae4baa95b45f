"""The options of a run as the command line and the API take them: ``--set``
values and items, ``--swap``, ``--record``; each parsed with the message the
command line prints for a malformed one (:class:`cosim.ConfigurationError`)."""
import math

import numpy as np

from quadpayload_util.errors import ConfigurationError


def _set_items(values):
    """``{"plant.m_l": 0.3}`` or ``{"plant": {"m_l": 0.3}}`` -> run.py's
    ``--set`` items, so that they are checked by the command line's own
    parser, with its messages."""
    if values is None:
        return []
    if not isinstance(values, dict):
        raise ConfigurationError(f"set: expected a dict such as {{'plant.m_l': 0.3}}, got {values!r}")
    items = []
    for key, value in values.items():
        if isinstance(value, dict):
            if "." in str(key):
                raise ConfigurationError(f"set {key!r}: an instance's values go under its name alone, e.g. "
                                         "{'plant': {'m_l': 0.3}}")
            items += [f"{key}.{name}={_text(value[name])}" for name in value]
        else:
            items.append(f"{key}={_text(value)}")
    return items


def _text(value):
    """A value as the command line would take it back, exactly (repr of a
    float is the shortest text that reads back as the same double)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return "nan" if math.isnan(value) else repr(float(value))
    return str(value)


def _swap_items(swap):
    if swap is None:
        return []
    if not isinstance(swap, dict):
        raise ConfigurationError(f"swap: expected a dict such as {{'estimator': 'Other.fmu'}}, got {swap!r}")
    return [f"{instance}={path}" for instance, path in swap.items()]


def _record_text(record):
    if record is None or isinstance(record, str):
        return record
    return ",".join(record)


# -- one run: the checks, the build, the wiring and the run (run.py prints and exits) --------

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


def merge(base, override):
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
