"""What a sweep draws: the text of a ``--vary`` read into a distribution
(parse_vary), a distribution checked into what the draws use (Vary), and
what every run of the sweep is, computed from its index alone (Sweep)."""
import dataclasses
import math
from typing import NamedTuple, Tuple

import numpy as np

from quadpayload_util.errors import ConfigurationError
from cosim.options import parse_value
from cosim.spec import DISTRIBUTIONS, Choice, Grid, distribution_kind

SEED_PARAMETER = "noise_seed"


class Vary(NamedTuple):
    """One varied parameter: ``kind`` in DISTRIBUTIONS, ``args`` its numbers."""
    target: str  # "instance.name"
    kind: str
    args: Tuple

    @property
    def values(self):
        """A grid's points."""
        return [self.point(i) for i in range(self.size)]

    @property
    def size(self):
        """A grid's number of points."""
        return self.args[2]

    def point(self, i):
        """A grid's point ``i``, without the list of them all (a 10^7-point
        grid would cost seconds a run); the same arithmetic as ``values``."""
        a, b, n = self.args
        return a if n == 1 else a + (b - a) * i / (n - 1)


def parse_vary(item):
    """``"plant.m_l=uniform:0.3:0.7"`` -> ``("plant.m_l", Uniform(0.3, 0.7))``;
    ConfigurationError naming the problem (not yet checked: see :func:`check_vary`)."""
    target, eq, text = item.partition("=")
    instance, dot, name = target.partition(".")
    if not eq or not dot or not instance or not name:
        raise ConfigurationError(f"--vary {item!r}: expected instance.name=distribution, e.g. plant.m_l=uniform:0.3:0.7")
    return target, parse_distribution(text, f"--vary {item!r}")


def parse_distribution(text, where):
    """``"uniform:0.3:0.7"`` -> ``Uniform(0.3, 0.7)`` (``where``: how a
    message names the text), values parsed, not yet checked."""
    kind, _, rest = text.partition(":")
    if kind not in DISTRIBUTIONS:
        raise ConfigurationError(f"{where}: unknown distribution {kind!r}; use one of "
                                 "uniform:a:b, normal:mean:std, choice:v1,v2,..., grid:a:b:n")

    def numbers(texts, what):
        try:
            return [float(t) for t in texts]
        except ValueError:
            raise ConfigurationError(f"{where}: {kind} needs {what}, got {rest!r}") from None

    if kind == "choice":
        texts = [t for t in rest.split(",")]
        if not rest or any(not t.strip() for t in texts):
            raise ConfigurationError(f"{where}: choice needs values v1,v2,..., got {rest!r}")
        try:
            return Choice(tuple(parse_value(t) for t in texts))
        except ValueError as bad:
            raise ConfigurationError(f"{where}: choice value {bad.args[0]!r} is not a number or true/false") from None
    parts = rest.split(":") if rest else []
    if kind == "grid":
        if len(parts) != 3:
            raise ConfigurationError(f"{where}: grid needs a:b:n, got {rest!r}")
        a, b = numbers(parts[:2], "numbers a:b:n")
        try:
            n = int(parts[2])
        except ValueError:
            raise ConfigurationError(f"{where}: grid's n must be a whole number, got {parts[2]!r}") from None
        return Grid(a, b, n)
    if len(parts) != 2:
        raise ConfigurationError(f"{where}: {kind} needs two numbers "
                                 f"({'a:b' if kind == 'uniform' else 'mean:std'}), got {rest!r}")
    return DISTRIBUTIONS[kind](*numbers(parts, "two numbers"))


def check_vary(target, distribution, where):
    """``distribution``'s values checked (ConfigurationError prefixed by
    ``where``); the :class:`Vary` the sweep draws from."""
    distribution.check(where)
    kind = distribution_kind(distribution)
    if kind == "choice":
        return Vary(target, kind, distribution.values)
    if kind == "grid":
        return Vary(target, kind, (distribution.a, distribution.b, int(distribution.n)))
    return Vary(target, kind, dataclasses.astuple(distribution))


class Sweep:
    """What every run of the sweep is, computed from its index alone (so the
    client holds no list of runs, and any worker count gives the same runs)."""

    def __init__(self, varies, seed, runs, seed_targets):
        self.varies, self.seed = list(varies), int(seed)
        self.grids = [v for v in self.varies if v.kind == "grid"]
        self.random = [v for v in self.varies if v.kind != "grid"]
        self.seed_targets = list(seed_targets)  # "instance.noise_seed" not varied explicitly
        self.runs = runs if runs is not None else 1
        self.points = math.prod(v.size for v in self.grids)
        self.size = self.points * self.runs

    def values(self, index):
        """{"instance.name": value} of the run: its varied values, then its seeds."""
        point, _ = divmod(index, self.runs)
        out = {}
        for vary, value in zip(self.grids, _grid_point(self.grids, point)):
            out[vary.target] = value
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(index,))))
        for vary in self.random:
            if vary.kind == "uniform":
                out[vary.target] = float(rng.uniform(*vary.args))
            elif vary.kind == "normal":
                out[vary.target] = float(rng.normal(*vary.args))
            else:
                out[vary.target] = vary.args[int(rng.integers(len(vary.args)))]
        for k, target in enumerate(self.seed_targets):
            state = np.random.SeedSequence(self.seed, spawn_key=(index, k + 1)).generate_state(1)[0]
            out[target] = int(state % 2**31)  # an FMI Integer, >= 0
        return {target: out[target] for target in self.columns}

    @property
    def columns(self):
        return [v.target for v in self.varies] + self.seed_targets


def _grid_point(grids, point):
    """The values of grid point ``point`` (the last --vary grid varies fastest)."""
    values = []
    for vary in reversed(grids):
        point, i = divmod(point, vary.size)
        values.append(vary.point(i))
    return list(reversed(values))


def nested(flat):
    """``{"instance.name": value}`` -> ``{instance: {name: value}}``, the
    shape of the master's parameters."""
    out = {}
    for target, value in flat.items():
        instance, name = target.split(".", 1)
        out.setdefault(instance, {})[name] = value
    return out

