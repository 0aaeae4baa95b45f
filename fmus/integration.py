"""The plants' fixed-step integration: the classical RK4 substep, generated
per state size, and the location of an event inside a substep.

scipy's ``solve_ivp`` is not used inside a step: each call costs tens of
microseconds of setup for a 8- or 16-state system stepped 10,000 times, and
importing scipy at FMU run time is what makes native FMI hosts crash at exit
(the tests check the accuracy against ``solve_ivp``).
"""
import io
import math
import tokenize
from typing import NamedTuple, Tuple

_RK4 = {}


def _rk4_source(n, constant=()):
    """Python source of :func:`rk4_function`'s step unrolled for ``n`` states: per state the
    same operations as the loops it replaces, at half their cost in a
    CPython interpreter (no per-element iteration).  A state in ``constant``
    has a derivative that is constant over the step (the planar pitch rate
    under a held torque): it advances as ``y + h k1``, exactly the RK4 result
    but without the weights' rounding, as the planar plant always did."""
    y = [f"y{i}" for i in range(n)]
    k = lambda j: [f"k{j}_{i}" for i in range(n)]  # noqa: E731

    def stage(h, j):
        return "(" + ", ".join(f"{a} + {h} * {b}" for a, b in zip(y, k(j))) + ",)"

    final = [f"{a} + h * {b}" if i in constant else f"{a} + h6 * ({b} + 2.0 * {c} + 2.0 * {d} + {e})"
             for i, (a, b, c, d, e) in enumerate(zip(y, k(1), k(2), k(3), k(4)))]
    lines = [f"def rk4_{n}(f, y, h, k1):",
             f"    {', '.join(y)}, = y",
             f"    {', '.join(k(1))}, = k1",
             "    h2 = 0.5 * h",
             f"    {', '.join(k(2))}, = f({stage('h2', 1)})",
             f"    {', '.join(k(3))}, = f({stage('h2', 2)})",
             f"    {', '.join(k(4))}, = f({stage('h', 3)})",
             "    h6 = h / 6.0",
             "    return (" + ", ".join(final) + ",)"]
    return "\n".join(lines) + "\n"


def rk4_function(n, constant=()):
    """``step(f, y, h, k1)``: one classical RK4 step of ``y' = f(y)`` for ``n``
    states from ``y`` with ``k1 = f(y)``; ``constant``: the indices of states
    whose derivative is constant (see :func:`_rk4_source`)."""
    key = (n, constant)
    step = _RK4.get(key)
    if step is None:
        namespace = {}
        exec(_rk4_source(*key), namespace)  # a fixed template, no outside input
        step = _RK4[key] = namespace[f"rk4_{key[0]}"]
    return step


def rk4(f, y, h, k1, constant=()):
    """One classical RK4 step (see :func:`rk4_function`)."""
    return rk4_function(len(y), constant)(f, y, h, k1)


def integrate(f, tension, y, dt, substeps, constant=()):
    """``substeps`` RK4 substeps over ``dt``; the tension hook is evaluated at
    every substep boundary from the stage-1 derivative (so it costs nothing).

    Returns ``(y, smallest tension at the boundaries, tension at the end)``."""
    h = dt / substeps
    k = f(y)
    t_min = math.inf
    for _ in range(substeps):
        t = tension(y, k)
        if t < t_min:
            t_min = t
        y = rk4(f, y, h, k, constant)
        k = f(y)
    end = tension(y, k)
    return y, min(t_min, end), end


def locate(G, before, b, gb_value, tol):
    """The event in ``(0, b]``: ``G(s) -> (value, data)``, ``before(value)``
    true at ``s = 0`` and false at ``b``.  Illinois regula falsi on ``[a, b]``;
    returns ``(a, data at a)``, the last point before the event, within
    ``tol`` of it."""
    a, (ga, data_a) = 0.0, G(0.0)
    gb = gb_value
    side = 0
    for _ in range(200):
        if b - a <= tol:
            break
        c = b - gb * (b - a) / (gb - ga) if gb != ga else 0.5 * (a + b)
        if not a < c < b:
            c = 0.5 * (a + b)
        gc, data_c = G(c)
        if before(gc):
            a, ga, data_a = c, gc, data_c
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            b, gb = c, gc
            if side == 1:
                ga *= 0.5
            side = 1
    return a, data_a


class Dynamics(NamedTuple):
    """A system's derivative as source, once: ``lines`` compute, from the
    state's names and the ``constants`` (held over a step), the expressions
    of ``derivative``, one per state.  :func:`derivative_function` makes
    ``f(self, y)`` of it and :func:`fused_substep_function` one whole RK4
    substep with the derivative written into it, for the hot path: the same
    operations in the same order, so the same numbers, without the calls
    and tuples between the stages."""
    state: Tuple[str, ...]
    constants: Tuple[str, ...]
    lines: Tuple[str, ...]
    derivative: Tuple[str, ...]


def _substituted(text, mapping):
    """``text`` with each identifier in ``mapping`` replaced by its value."""
    out = []
    for token in tokenize.generate_tokens(io.StringIO(text).readline):
        out.append((token.type, mapping.get(token.string, token.string) if token.type == tokenize.NAME
                    else token.string))
    return tokenize.untokenize(out).strip()


def _renamed(text, names, suffix):
    """``text`` with each identifier in ``names`` given ``suffix``."""
    return _substituted(text, {name: name + suffix for name in names})


def _identifiers(text):
    return {token.string for token in tokenize.generate_tokens(io.StringIO(text).readline)
            if token.type == tokenize.NAME}


def _locals(dynamics):
    """The names the lines assign, besides the state's.  Each once, and none
    of them a state's: the generated functions substitute and drop
    assignments by name (a ``Dynamics`` that reassigns one is refused)."""
    assigned = []
    for line in dynamics.lines:
        target = line.split("=", 1)[0]
        assigned += [name.strip() for name in target.split(",")]
    again = sorted({name for name in assigned if assigned.count(name) > 1 or name in dynamics.state})
    if again:
        raise ValueError(f"the dynamics' lines assign {', '.join(again)} more than once (a state's name counts as "
                         "assigned): write each name once")
    return (set(assigned) | set(dynamics.state)) - set(dynamics.constants)


class _StraightLine:
    """Straight-line code built one assignment at a time, where an
    assignment of a bare name is not emitted but substituted into what
    follows, and an assignment nothing reads is dropped (:meth:`lines`).
    Why not the obvious tuple assignments: in the plant's substep they and
    the positions no equation reads cost a tenth of its instructions; the
    arithmetic that remains is the same, in the same order."""

    def __init__(self):
        self.alias, self.statements, self.assigned = {}, [], set()

    def resolve(self, text):
        return _substituted(text, self.alias)

    def assign(self, targets, expression):
        """``targets`` (names, several for a tuple assignment) = ``expression``
        (in names as given, resolved through earlier aliases).  Each name is
        assigned once: the substitution and the dead-code pass rely on it."""
        assert not self.assigned.intersection(targets), targets  # _locals refuses such dynamics
        self.assigned.update(targets)
        expression = self.resolve(expression)
        if len(targets) == 1 and expression.isidentifier():
            self.alias[targets[0]] = expression
        else:
            self.statements.append((tuple(targets), expression))

    def lines(self, result):
        """The statements that ``result`` (an expression) needs, then its return."""
        result = self.resolve(result)
        live, kept = _identifiers(result), []
        for targets, expression in reversed(self.statements):
            if live.intersection(targets):
                kept.append(f"{', '.join(targets)} = {expression}")
                live |= _identifiers(expression)
        return kept[::-1] + [f"return {result}"]


def _evaluation(code, dynamics, state_expressions, suffix):
    """Evaluate the derivative at ``state_expressions`` into
    ``k<suffix>_<i>``; the lines' own names carry ``suffix``."""
    names = _locals(dynamics)
    for name, expression in zip(dynamics.state, state_expressions):
        code.assign([name + suffix], expression)
    for line in dynamics.lines:
        target, expression = line.split("=", 1)
        code.assign([_renamed(t.strip(), names, suffix) for t in target.split(",")], _renamed(expression, names, suffix))
    for i, d in enumerate(dynamics.derivative):
        code.assign([f"k{suffix}_{i}"], _renamed(d, names, suffix))


def _compiled(source, name, namespace):
    space = dict(namespace)
    exec(compile(source, f"<{name}>", "exec"), space)  # our own templates, no outside input
    return space[name]


def derivative_function(dynamics, prelude, namespace):
    """``f(self, y)``: the derivative at ``y``; ``prelude``: lines that bind
    the constants from ``self``."""
    body = [*prelude, f"{', '.join(dynamics.state)}, = y", *dynamics.lines,
            f"return ({', '.join(dynamics.derivative)},)"]
    return _compiled("def f(self, y):\n" + "".join(f"    {line}\n" for line in body), "f", namespace)


def _substep(code, dynamics, constant):
    """Into ``code``: one RK4 substep from the state ``y<i>`` with its
    derivative ``k1_<i>`` (``h``, ``h2 = h/2``, ``h6 = h/6`` given): the
    stages, the new state ``Y<i>`` and the derivative there, ``k5_<i>``."""
    n = len(dynamics.state)
    y = [f"y{i}" for i in range(n)]
    k = lambda j: [f"k{j}_{i}" for i in range(n)]  # noqa: E731
    stage = lambda h, j: [f"{a} + {h} * {b}" for a, b in zip(y, k(j))]  # noqa: E731 (as _rk4_source)
    _evaluation(code, dynamics, stage("h2", 1), "2")
    _evaluation(code, dynamics, stage("h2", 2), "3")
    _evaluation(code, dynamics, stage("h", 3), "4")
    final = [f"{a} + h * {b}" if i in constant else f"{a} + h6 * ({b} + 2.0 * {c} + 2.0 * {d} + {e})"
             for i, (a, b, c, d, e) in enumerate(zip(y, k(1), k(2), k(3), k(4)))]
    for i, expression in enumerate(final):
        code.assign([f"Y{i}"], expression)
    _evaluation(code, dynamics, [f"Y{i}" for i in range(n)], "5")


def fused_substep_function(dynamics, constant, prelude, tension, namespace):
    """``substep(self, y, h, k1) -> (y1, k1 at y1, tension at y1)``: what
    ``rk4_function(n, constant)(f, y, h, k1)``, then ``f(y1)`` and the
    tension give, as one function.  ``tension`` is an expression in the
    names of the last evaluation (the state's and the lines', at ``y1``)."""
    n = len(dynamics.state)
    code = _StraightLine()
    code.assign([f"y{i}" for i in range(n)], "y")
    code.assign([f"k1_{i}" for i in range(n)], "k1")
    code.assign(["h2"], "0.5 * h")
    code.assign(["h6"], "h / 6.0")
    _substep(code, dynamics, constant)
    result = (f"({', '.join(f'Y{i}' for i in range(n))},), ({', '.join(f'k5_{i}' for i in range(n))},), "
              f"{_renamed(tension, _locals(dynamics), '5')}")
    body = [*prelude, *code.lines(result)]
    source = "def substep(self, y, h, k1):\n" + "".join(f"    {line}\n" for line in body)
    return _compiled(source, "substep", namespace)


def fused_step_function(dynamics, constant, prelude, tension, namespace):
    """``step(self, y, h, n) -> (y after n substeps of h, smallest tension,
    tension at the end)``, or None as soon as a tension (the start's
    included) is not >= 0: the derivative and tension at ``y``, then ``n``
    times what :func:`fused_substep_function`'s substep does, in one
    function (no calls, tuples or unpacking between the substeps: the
    plant's usual communication step, taut throughout).  The same
    operations in the same order, so the same numbers."""
    n = len(dynamics.state)
    names, carried = _locals(dynamics), [f"y{i}" for i in range(n)] + [f"k1_{i}" for i in range(n)]
    start = _StraightLine()
    start.assign([f"y{i}" for i in range(n)], "y")
    _evaluation(start, dynamics, [f"y{i}" for i in range(n)], "1")
    start_k = [start.resolve(f"k1_{i}") for i in range(n)]
    head = start.lines(f"({', '.join(start_k)}, {_renamed(tension, names, '1')})")[:-1] + [
        f"k1_{i} = {value}" for i, value in enumerate(start_k) if value != f"k1_{i}"] + [
        f"T = {start.resolve(_renamed(tension, names, '1'))}",
        "if not T >= 0.0:", "    return None", "t_min = T", "h2 = 0.5 * h", "h6 = h / 6.0"]
    loop = _StraightLine()
    _substep(loop, dynamics, constant)
    carry = [f"Y{i}" for i in range(n)] + [f"k5_{i}" for i in range(n)]
    tension_end = _renamed(tension, names, "5")
    body = loop.lines(f"({', '.join(carry)}, {tension_end})")[:-1] + [
        f"T = {loop.resolve(tension_end)}",
        "if not T >= 0.0:  # (NaN too)", "    return None", "if T < t_min:", "    t_min = T"]
    body += [f"{target} = {loop.resolve(value)}" for target, value in zip(carried, carry)]
    lines = [*prelude, *head, "for _ in range(n):", *(f"    {line}" for line in body),
             f"return ({', '.join(f'y{i}' for i in range(n))},), t_min, T"]
    source = "def step(self, y, h, n):\n" + "".join(f"    {line}\n" for line in lines)
    return _compiled(source, "step", namespace)
