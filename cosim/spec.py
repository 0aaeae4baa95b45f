"""What a run and a sweep are, as values: :class:`RunSpec`, :class:`SweepSpec`
and the distributions a sweep draws its parameters from.

A spec holds values, never command-line text: ``RunSpec("case1",
parameters={"plant": {"m_l": 0.3}}, stop_time=10.0)``.  Its own checks
are of kinds (a number where a number belongs); what needs the case, the
system or the FMUs (an estimator the system lacks, a parameter no FMU has)
is checked when the spec is run (:func:`cosim.api.configure`).  Only the
command lines (cosim/run.py, cosim/sweeps/cli.py) read text, each into a
spec in one place.

The same checks speak to the API in its keywords (``stop_time``) and to
the command line in its flags (``--stop-time``): :data:`API` and
:data:`COMMAND_LINE` are the two voices a message is written in.
"""
import dataclasses
import math
import numbers
from pathlib import Path
from types import MappingProxyType
from typing import Mapping, Optional, Tuple, Union

from quadpayload_util.errors import ConfigurationError


class SpecTypeError(ConfigurationError, TypeError):
    """A field of a spec of the wrong kind (a text where a number belongs):
    a configuration error, and a TypeError as Python's own checks raise."""

#: a parameter's value: a real, an integer or a boolean (FMI Real, Integer, Boolean)
Value = Union[float, int, bool]

#: the engines a run can go through
MASTERS = ("fmpy", "python", "libcosim", "ecos")
#: the orders in which the fmpy and python masters step the instances
ALGORITHMS = ("gauss-seidel", "jacobi")


class Voice:
    """How a message names an option: ``voice("stop_time")`` is
    ``"stop_time"`` in the API's voice and ``"--stop-time"`` in the
    command line's."""

    def __init__(self, name, spell):
        self.name, self._spell = name, spell

    def __call__(self, option):
        return self._spell(option)

    def __repr__(self):
        return f"<Voice {self.name}>"


_FLAGS = {"parameters": "--set", "swaps": "--swap", "vary": "--vary", "case": "CASE"}

#: the API's voice: options by their keyword (a field of RunSpec or SweepSpec)
API = Voice("api", lambda option: option)
#: the command line's voice: options by their flag
COMMAND_LINE = Voice("command line", lambda option: _FLAGS.get(option, "--" + option.replace("_", "-")))


def _is_value(value):
    return _is_bool(value) or isinstance(value, (numbers.Integral, numbers.Real))


def _is_bool(value):
    # numpy's boolean without importing numpy (``import cosim`` loads none)
    return isinstance(value, bool) or (type(value).__module__ == "numpy" and type(value).__name__ in ("bool_", "bool"))


def _plain(value):
    """numpy scalars as Python's (bool first: a bool is an Integral)."""
    if _is_bool(value):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    return float(value)


def nested_parameters(values, keyword="parameters"):
    """``{"plant.m_l": 0.3}`` or ``{"plant": {"m_l": 0.3}}`` (or both kinds
    of key in one dict) -> ``{"plant": {"m_l": 0.3}}`` of plain Python
    values; ConfigurationError naming ``keyword`` for anything else."""
    if values is None:
        return {}
    if not isinstance(values, Mapping):
        raise SpecTypeError(f"{keyword}: expected a dict such as {{'plant': {{'m_l': 0.3}}}} or "
                                 f"{{'plant.m_l': 0.3}}, got {values!r}")
    out = {}
    for key, value in values.items():
        if not isinstance(key, str) or not key:
            raise SpecTypeError(f"{keyword}: {key!r} is not an instance's name (a text)")
        if isinstance(value, Mapping):
            if "." in key:
                raise ConfigurationError(f"{keyword} {key!r}: an instance's values go under its name alone, "
                                         "e.g. {'plant': {'m_l': 0.3}}")
            for name, item in value.items():
                _put(out, keyword, key, name, item)
        else:
            instance, dot, name = key.partition(".")
            if not dot or not instance or not name:
                raise ConfigurationError(f"{keyword} {key!r}: expected instance.name (e.g. 'plant.m_l') or "
                                         "an instance's dict of values")
            _put(out, keyword, instance, name, value)
    return out


def _put(out, keyword, instance, name, value):
    if not isinstance(name, str) or not name:
        raise SpecTypeError(f"{keyword} {instance}: {name!r} is not a parameter's name (a text)")
    if not _is_value(value):
        raise SpecTypeError(f"{keyword} {instance}.{name}: {value!r} is not a number or a boolean")
    out.setdefault(instance, {})[name] = _plain(value)


def _frozen(parameters):
    return MappingProxyType({instance: MappingProxyType(dict(values)) for instance, values in parameters.items()})


def _thawed(parameters):
    return {instance: dict(values) for instance, values in parameters.items()}


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of a case, as values.

    Parameters
    ----------
    case : str
        A name of :data:`cosim.CASES`, e.g. ``"case2"``.
    parameters : mapping, optional
        Values that override the case's, ``{instance: {name: value}}``
        (``{"plant.m_l": 0.3}`` is taken too); kept read-only.
    estimator, plant : str, optional
        A variant of the case's system (``"ekf"``, ``"truth"``; ``"3d"``);
        None: the system's own.
    swaps : mapping, optional
        ``{instance: path}`` of FMUs that take an instance's place.
    stop_time : float, optional
        Simulated seconds; None: the case's own (its metrics are then judged).
    algorithm : {"gauss-seidel", "jacobi"}
        The order in which the fmpy and python masters step the instances.
    master : {"fmpy", "python", "libcosim", "ecos"}
        The engine: the project's fmpy master over the FMUs, the same
        master over the pure Python models, or an SSP in libcosim or ecos.
    record : sequence of str, optional
        Outputs to record (``["plant.x_Q"]``); None: every output.
    fmi : {2, 3}
        The FMI version of the FMUs.
    fmus : path, optional
        The folder of the FMUs; None: the default build folder
        (build/fmus, or build/fmus3 with ``fmi=3``).

    Raises
    ------
    ConfigurationError
        A field of the wrong kind, named by its keyword.
    """
    case: str
    parameters: Mapping[str, Mapping[str, Value]] = dataclasses.field(default_factory=dict)
    estimator: Optional[str] = None
    plant: Optional[str] = None
    swaps: Mapping[str, Path] = dataclasses.field(default_factory=dict)
    stop_time: Optional[float] = None
    algorithm: str = "gauss-seidel"
    master: str = "fmpy"
    record: Optional[Tuple[str, ...]] = None
    fmi: int = 2
    fmus: Optional[Path] = None

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        if not isinstance(self.case, str):
            raise SpecTypeError(f"case must be the name of a case, such as 'case1', got {self.case!r}; "
                                     "run several cases with one run each")
        put("parameters", _frozen(nested_parameters(self.parameters)))
        for name in ("estimator", "plant"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                raise SpecTypeError(f"{name} must be a variant's name (a text) or None, got {value!r}")
        if self.swaps is None or not isinstance(self.swaps, Mapping):
            raise SpecTypeError(f"swaps: expected a dict such as {{'estimator': 'Other.fmu'}}, got {self.swaps!r}")
        for instance, path in self.swaps.items():
            if not isinstance(instance, str) or not isinstance(path, (str, Path)) or not str(path):
                raise SpecTypeError(f"swaps: expected instance names and FMU paths such as "
                                         f"{{'estimator': 'Other.fmu'}}, got {instance!r}: {path!r}")
        put("swaps", MappingProxyType({instance: Path(path) for instance, path in self.swaps.items()}))
        if self.stop_time is not None:
            if isinstance(self.stop_time, bool) or not isinstance(self.stop_time, numbers.Real):
                raise SpecTypeError(f"stop_time must be a number of seconds or None, got {self.stop_time!r}")
            put("stop_time", float(self.stop_time))
        for name, choices in (("algorithm", ALGORITHMS), ("master", MASTERS)):
            if getattr(self, name) not in choices:
                raise ConfigurationError(f"{name} {getattr(self, name)!r}: choose one of {', '.join(choices)}")
        if self.record is not None:
            if isinstance(self.record, str):
                record = [name.strip() for name in self.record.split(",")]
            else:
                record = list(self.record)
            if not all(isinstance(name, str) for name in record):
                raise SpecTypeError(f"record: expected output names such as ['plant.x_Q'], got {self.record!r}")
            record = tuple(dict.fromkeys(name for name in record if name.strip()))
            if not record:
                raise ConfigurationError("record: name at least one output, e.g. ['plant.x_Q', 'plant.phi_l']")
            put("record", record)
        if isinstance(self.fmi, bool) or str(self.fmi) not in ("2", "3"):
            raise ConfigurationError(f"fmi {self.fmi!r}: choose 2 (FMI 2.0) or 3 (FMI 3.0)")
        put("fmi", int(str(self.fmi)))
        if self.fmus is not None:
            if not isinstance(self.fmus, (str, Path)) or not str(self.fmus):
                raise SpecTypeError(f"fmus must be a folder's path or None, got {self.fmus!r}")
            put("fmus", Path(self.fmus))

    def __repr__(self):
        # the Python that makes this spec, the fields at their defaults left out
        data = self.to_dict()
        fields = [repr(self.case)] + [f"{f.name}={data[f.name]!r}" for f in dataclasses.fields(self)[1:]
                                      if data[f.name] != _DEFAULTS[f.name]]
        return f"RunSpec({', '.join(fields)})"

    def replace(self, **changes):
        """This spec with some fields changed (checked again): a new RunSpec."""
        return dataclasses.replace(self, **changes)

    def to_dict(self):
        """The spec as JSON-ready data (paths as text); :meth:`from_dict` reads it back."""
        return dict(case=self.case, parameters=_thawed(self.parameters), estimator=self.estimator,
                    plant=self.plant, swaps={k: str(v) for k, v in self.swaps.items()}, stop_time=self.stop_time,
                    algorithm=self.algorithm, master=self.master,
                    record=None if self.record is None else list(self.record), fmi=self.fmi,
                    fmus=None if self.fmus is None else str(self.fmus))

    @classmethod
    def from_dict(cls, data):
        """The RunSpec of :meth:`to_dict`'s data."""
        return cls(**data)

    @property
    def whole(self):
        """Whether the run is the case's whole length (its own metrics judge it)."""
        return self.stop_time is None


_DEFAULTS = RunSpec("").to_dict()  # each field's default, as data


def run_spec(case, *, set=None, parameters=None, estimator=None, plant=None, swap=None, swaps=None,
             stop_time=None, algorithm="gauss-seidel", master="fmpy", record=None, fmus=None, fmi=2):
    """A :class:`RunSpec` from :func:`cosim.simulate`'s keywords (``set`` and
    ``swap`` are the spec's ``parameters`` and ``swaps``); a RunSpec given
    as ``case`` with no other keyword is returned as it is."""
    if isinstance(case, RunSpec):
        return case
    if set is not None and parameters is not None:
        raise ConfigurationError("set and parameters are the same option: give one")
    if swap is not None and swaps is not None:
        raise ConfigurationError("swap and swaps are the same option: give one")
    values = nested_parameters(set if parameters is None else parameters, "set" if parameters is None else "parameters")
    swapped = swap if swaps is None else swaps
    if swapped is not None and not isinstance(swapped, Mapping):
        raise ConfigurationError(f"swap: expected a dict such as {{'estimator': 'Other.fmu'}}, got {swapped!r}")
    return RunSpec(case, parameters=values, estimator=estimator, plant=plant, swaps=swapped or {},
                   stop_time=stop_time, algorithm=algorithm, master=master, record=record, fmi=fmi, fmus=fmus)


def check_keywords(function, given, accepted, hint=""):
    """Refuse keywords of ``given`` that are not in ``accepted`` with one
    :class:`SpecTypeError` naming ``function``, the unknown ones and the
    accepted ones (Python's own TypeError would name an inner function)."""
    unknown = sorted(k for k in given if k not in accepted)
    if unknown:
        listed = ", ".join(sorted(accepted))
        raise SpecTypeError(f"{function}() got unexpected keyword{'s' if len(unknown) > 1 else ''} "
                            f"{', '.join(map(repr, unknown))}{hint}; its keywords are: {listed}")


#: :func:`run_spec`'s keywords, those of :func:`cosim.simulate`
RUN_KEYWORDS = ("set", "parameters", "estimator", "plant", "swap", "swaps", "stop_time", "algorithm", "master",
                "record", "fmus", "fmi")


# -- what a sweep draws its parameters from -------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Uniform:
    """Drawn uniformly from ``[a, b)`` per run (numpy's ``Generator.uniform``)."""
    a: float
    b: float

    def check(self, where):
        _finite(where, self.a, self.b)
        _reals(self, "a", "b")
        if not self.a < self.b:
            raise ConfigurationError(f"{where}: uniform needs a < b, got {self.a:g} and {self.b:g}")


@dataclasses.dataclass(frozen=True)
class Normal:
    """Drawn from a normal distribution per run (numpy's ``Generator.normal``)."""
    mean: float
    std: float

    def check(self, where):
        _finite(where, self.mean, self.std)
        _reals(self, "mean", "std")
        if not self.std >= 0:
            raise ConfigurationError(f"{where}: normal's std must be >= 0, got {self.std:g}")


@dataclasses.dataclass(frozen=True)
class Choice:
    """One of ``values``, drawn with equal chances per run."""
    values: Tuple[Value, ...]

    def __post_init__(self):
        if isinstance(self.values, (str, bytes)) or not hasattr(self.values, "__iter__"):
            raise ConfigurationError(f"choice: expected a list of values, got {self.values!r}")
        object.__setattr__(self, "values", tuple(self.values))

    def check(self, where):
        if not self.values:
            raise ConfigurationError(f"{where}: choice needs at least one value")
        for value in self.values:
            if not _is_value(value):
                raise ConfigurationError(f"{where}: choice value {value!r} is not a number or true/false")
        object.__setattr__(self, "values", tuple(_plain(v) for v in self.values))


@dataclasses.dataclass(frozen=True)
class Grid:
    """``n`` evenly spaced points from ``a`` to ``b`` (both included);
    grids combine as a full factorial."""
    a: float
    b: float
    n: int

    def check(self, where):
        import numpy as np

        if isinstance(self.n, bool) or not isinstance(self.n, numbers.Integral):
            raise ConfigurationError(f"{where}: grid's n must be a whole number, got {self.n!r}")
        if self.n < 1:
            raise ConfigurationError(f"{where}: grid's n must be at least 1, got {self.n}")
        _finite(where, self.a, self.b)
        _reals(self, "a", "b")
        a, b, n = self.a, self.b, int(self.n)
        # n points from a to b must be n different doubles: a step below the
        # spacing of doubles there would make runs of the same value
        if n > 1 and not abs(b - a) / (n - 1) >= np.spacing(max(abs(a), abs(b))):
            raise ConfigurationError(f"{where}: {n} points from {a!r} to {b!r} are closer than a double "
                                     f"can tell apart there ({np.spacing(max(abs(a), abs(b))):.3g}): use fewer "
                                     "points, or more runs of one value")


#: the distributions by the name a sweep's folder and the command line give them
DISTRIBUTIONS = {"uniform": Uniform, "normal": Normal, "choice": Choice, "grid": Grid}
Distribution = Union[Uniform, Normal, Choice, Grid]


def _finite(where, *values):
    for value in values:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ConfigurationError(f"{where}: {value!r} is not a number")
    if not all(math.isfinite(v) for v in values):
        raise ConfigurationError(f"{where}: the numbers must be finite")


def _reals(distribution, *names):
    """The fields as Python floats (an integer given is the same real)."""
    for name in names:
        object.__setattr__(distribution, name, float(getattr(distribution, name)))


def distribution_kind(distribution):
    """``"uniform"``, ``"normal"``, ``"choice"`` or ``"grid"``."""
    for name, kind in DISTRIBUTIONS.items():
        if type(distribution) is kind:
            return name
    raise TypeError(distribution)


def distribution_data(distribution):
    """A distribution as JSON-ready data: ``{"uniform": [0.3, 0.7]}``."""
    return {distribution_kind(distribution): list(dataclasses.astuple(distribution)[0]
                                                  if isinstance(distribution, Choice)
                                                  else dataclasses.astuple(distribution))}


def distribution_from_data(data):
    """The distribution of :func:`distribution_data`'s data."""
    (kind, args), = data.items()
    return DISTRIBUTIONS[kind](tuple(args)) if kind == "choice" else DISTRIBUTIONS[kind](*args)


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A sweep over a run, as values.

    Parameters
    ----------
    run : RunSpec
        What every run is before the varied values are set.
    vary : mapping, optional
        ``{"instance.name": distribution}`` (:class:`Uniform`,
        :class:`Normal`, :class:`Choice`, :class:`Grid`); ``{}`` with
        ``runs``: only the noise seeds vary.
    runs : int, optional
        Random runs (per grid point, with grids); None: 1.
    seed : int
        The seed of the draws and of the runs' noise seeds (numpy's SeedSequence).
    workers : int, optional
        Processes of a local Dask cluster; None: the CPUs.
    scheduler : str, optional
        The address of an existing Dask cluster (not with ``workers``).
    out : path, optional
        The sweep's folder; None: ``results/sweep-<case>``.
    save_series : bool
        Keep each run's recorded outputs (``run.record``, or every output) in series.h5.
    resume, overwrite : bool
        Do only the runs missing from ``out``; or start again in it.
    connect_timeout : float
        Seconds to wait for ``scheduler`` to answer.
    progress : bool
        A progress bar on stderr.

    Raises
    ------
    ConfigurationError
        A field of the wrong kind, named by its keyword.
    """
    run: RunSpec
    vary: Mapping[str, Distribution] = dataclasses.field(default_factory=dict)
    runs: Optional[int] = None
    seed: int = 0
    workers: Optional[int] = None
    scheduler: Optional[str] = None
    out: Optional[Path] = None
    save_series: bool = False
    resume: bool = False
    overwrite: bool = False
    connect_timeout: float = 30.0
    progress: bool = False

    def __post_init__(self):
        if not isinstance(self.run, RunSpec):
            raise SpecTypeError(f"run must be a RunSpec, got {self.run!r}")
        if not isinstance(self.vary, Mapping):
            raise SpecTypeError(f"vary: expected a dict such as {{'plant.m_l': Uniform(0.3, 0.7)}}, "
                                     f"got {self.vary!r}")
        for target, distribution in self.vary.items():
            instance, dot, name = str(target).partition(".")
            if not isinstance(target, str) or not dot or not instance or not name:
                raise ConfigurationError(f"vary {target!r}: expected instance.name, e.g. 'plant.m_l'")
            if type(distribution) not in DISTRIBUTIONS.values():
                raise ConfigurationError(f"vary {target!r}: expected Uniform, Normal, Choice or Grid, "
                                         f"got {distribution!r}")
        object.__setattr__(self, "vary", MappingProxyType(dict(self.vary)))
        if self.out is not None:
            object.__setattr__(self, "out", Path(self.out))

    def replace(self, **changes):
        """This spec with some fields changed (checked again): a new SweepSpec."""
        return dataclasses.replace(self, **changes)

    def to_dict(self):
        """What makes two sweeps the same sweep, as JSON-ready data (the
        run, the varied parameters, the runs and the seed: not where or how
        the runs are done)."""
        run = self.run.to_dict()
        for name in ("fmus", "swaps", "master"):  # the FMUs themselves are compared by their digests
            run.pop(name)
        return dict(run=run, vary={target: distribution_data(d) for target, d in self.vary.items()},
                    runs=self.runs, seed=self.seed)
