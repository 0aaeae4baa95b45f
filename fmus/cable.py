"""What both plants share: the cable's two modes and its events, and the one
loop that integrates them (the RK4 step and the event location:
fmus/integration.py).

The cable is either a rigid rod (``cable_model = 0``, the paper's: it pushes
as well as pulls) or a taut/slack cable (``cable_model = 1``):

* **taut**: the plant's Euler-Lagrange equations in its swing coordinates,
  while the tension they imply is >= 0;
* **slack**: the quad flies alone under thrust, torques and gravity, the
  payload ballistically (both under the external forces, if any); the cable
  carries nothing.  The state holds the payload's own position and velocity.

Taut -> slack when the taut tension would go negative; slack -> taut when the
quad-payload distance comes back to ``l`` while they separate.  Then an
impulse ``P`` along the cable (:func:`jerk`) removes the separating velocity,
or reverses ``restitution`` times it.  Both events are located inside the RK4
substep: the substep is re-integrated from its start with a shorter step
until the event function changes sign within :data:`EVENT_TIME_TOL`
(Illinois regula falsi), the rest of the substep is integrated in the new mode,
and the substep grid is kept, so a step without an event is exactly the rigid
model's step.  Events are seen at substep ends: a slack interval or a
tension dip shorter than a substep (3.3 ms) that begins and ends inside one
substep goes unnoticed.

A plant provides a *system* object per step (inputs and external forces
bound) with: ``taut_f(y)``, ``tension(y, dy)``, ``slack_f(z)``,
``to_slack(y)``, ``to_taut(z)``, ``split(z) -> (X_Q, V_Q, X_l, V_l)``,
``join(z, V_Q, V_l)``, the masses ``m_Q``, ``m_l`` and length ``l``,
``constant_rates`` (the indices of taut states whose derivative is constant
over a step, see :func:`fmus.integration.rk4_plain`) and ``taut_step``:
None, or ``taut_step(y, h, n)``, ``n`` taut RK4 substeps of ``h`` in one
call, the same numbers as the loop of :meth:`Motion.advance` would give
(``(y, smallest tension, tension at the end)``, or None at the first
negative tension: the planar plant's, fmus/plant/derive.py).
"""
import math
import operator
from typing import NamedTuple

from .checks import ModelInputError, Parameter, check_parameters, check_range
from .component import Component
from .integration import integrate, locate, rk4  # noqa: F401 (integrate: the plants')

RIGID, HYBRID = 0, 1
TAUT, SLACK = 0, 1

#: Where both plants are valid (fmus/plant/README.md, "Valid ranges"): a
#: quadcopter of 10 g to 1 t, a payload up to 1 t, a cable of 1 cm to 100 m,
#: gravity from a tenth of the Moon's to four times Jupiter's.  Outside
#: them the numbers stop meaning anything (a 1e-12 m cable swings at 1e6
#: rad/s, far beyond what 0.01 s steps resolve) rather than the physics.
MASS_RANGE, PAYLOAD_RANGE, LENGTH_RANGE, GRAVITY_RANGE = (0.01, 1000.0), (0.0, 1000.0), (0.01, 100.0), (0.1, 100.0)
#: inertias of 1e-6 to 1000 kg m^2 (a 10 g quad's is ~1e-6)
INERTIA_RANGE = (1e-6, 1000.0)

#: What both plants' parameters begin with: the paper's masses, length and gravity.
MASS_PARAMETERS = (
    Parameter("m_Q", 1.0, "kg", "quadcopter mass", "> 0", range=MASS_RANGE),
    Parameter("m_l", 0.5, "kg", "payload mass", ">= 0", range=PAYLOAD_RANGE),
    Parameter("l", 0.75, "m", "cable length", "> 0", range=LENGTH_RANGE),
    Parameter("g", 9.81, "m/s2", "gravitational acceleration", "> 0", range=GRAVITY_RANGE),
)
#: ... and end with: the payload's inertia (0, a point mass, by default).
I_L_PARAMETER = Parameter("I_l", 0.0, "kg.m2", "payload inertia about the suspension point", ">= 0",
                          range=(0.0, INERTIA_RANGE[1]))

#: The initial values' ranges, by unit: the quad within POSITION_LIMIT / 10 of
#: the origin, speeds up to 100 m/s, angles within one turn either way (an
#: angle of 1e10 rad is a typo, not a state), rates up to 100 rad/s.
INITIAL_RANGES = {"m": (-1000.0, 1000.0), "m/s": (-100.0, 100.0), "rad": (-2 * math.pi, 2 * math.pi),
                  "rad/s": (-100.0, 100.0)}


def check_initial_values(values, units):
    """Each ``<state>_0`` within INITIAL_RANGES of its unit (ModelInputError otherwise)."""
    for name, value in values.items():
        check_range(name, value, INITIAL_RANGES[units[name]], units[name])


#: The state's validity, checked after every step: a quad farther than
#: POSITION_LIMIT from the origin has left any scenario of this model (it
#: was seen at 6.7e8 m after a 1e-12 m cable), and a cable tension above
#: TENSION_LIMIT times the payload's weight is a numerical blow-up, not a
#: load any cable carries.
POSITION_LIMIT = 10_000.0  # m
#: below this fraction of a limit a state is inside it, whatever the rounding
_NEAR = 1.0 - 1e-9
TENSION_LIMIT = 1000.0  # payload weights
_POSITION_NEAR = _NEAR * POSITION_LIMIT


def check_validity(t, position, tension, m_l, g):
    """Stop a run whose state left the model's validity, with a message."""
    distance = math.sqrt(sum(x * x for x in position))
    if distance > POSITION_LIMIT:
        raise ModelInputError(f"t = {t:.6g} s: the quad is {distance:.6g} m from the origin, beyond the "
                              f"{POSITION_LIMIT:g} m the model is valid for: the run has diverged")
    if m_l > 0.0 and tension > TENSION_LIMIT * m_l * g:
        raise ModelInputError(f"t = {t:.6g} s: cable tension {tension:.6g} N is more than {TENSION_LIMIT:g} times "
                              f"the payload's weight ({m_l * g:.4g} N): the run has diverged")

#: The cable's parameters (both plants').
CABLE_PARAMETERS = (
    Parameter("cable_model", HYBRID, None, "0: rigid rod (the paper's model); 1: a cable that can go slack "
              "and snaps taut with a jerk", ">= 0", type="Integer"),
    Parameter("restitution", 0.0, "1", "restitution e in [0, 1] of the jerk when the cable snaps taut "
              "(0: inelastic, 1: elastic rebound)", ">= 0"),
)


def hover_thrust(m_Q, m_l, g):
    """The thrust that holds quad and payload still: (m_Q + m_l) g."""
    return (m_Q + m_l) * g


def check_cable(values):
    """The cable's parameters, and what the slack model needs of the payload."""
    model, e = values["cable_model"], values["restitution"]
    if model not in (RIGID, HYBRID):
        raise ModelInputError(f"cable_model must be 0 (rigid rod) or 1 (taut/slack cable), got {model!r}")
    if not 0.0 <= e <= 1.0:
        raise ModelInputError(f"restitution must be in [0, 1], got {e!r}")
    if model == HYBRID:
        # A slack cable leaves a point mass flying on its own; a payload with
        # rotational inertia about the suspension point, or none at all, has
        # no free flight in this model.
        if values["I_l"] != 0.0:
            raise ModelInputError(f"I_l must be 0 with cable_model = 1 (a point-mass payload), got {values['I_l']!r}")
        if not values["m_l"] > 0.0:
            raise ModelInputError(f"m_l must be > 0 with cable_model = 1, got {values['m_l']!r}")


def unwrap(angle, reference):
    """``angle`` plus the multiple of 2 pi that brings it nearest ``reference``."""
    return angle + 2.0 * math.pi * round((reference - angle) / (2.0 * math.pi))


#: Events are located to this width in time (s).
EVENT_TIME_TOL = 1e-12
#: A slack phase may end only after the distance has been this much (relative,
#: on ``d^2 - l^2``) inside the cable's length, or when it goes this far beyond
#: it: right after the cable slackens the distance equals ``l`` to round-off,
#: and without the margin round-off would snap it taut at once.
GAP_TOL = 1e-10
#: Rebounds (``restitution > 0``) per communication step before the remaining
#: jerks of the step are made inelastic; a jerk slower than MIN_REBOUND_SPEED
#: is inelastic too.  Together they end the endless chain of ever smaller
#: rebounds (a Zeno chain, as of a bouncing ball) in finite time.
MAX_REBOUNDS = 8
MIN_REBOUND_SPEED = 1e-4
#: Any further event in one communication step is an error, not a hang.
MAX_EVENTS = 64


class CableEvent(NamedTuple):
    t: float  # s
    kind: str  # "slack", "taut" (inelastic jerk) or "rebound"
    impulse: float  # N s, along the cable
    energy_lost: float  # J


def jerk(X_Q, V_Q, X_l, V_l, m_Q, m_l, e):
    """The impulse along the cable when it snaps taut.

    ``n = (X_Q - X_l)/|X_Q - X_l|``, separating speed ``s = n . (V_Q - V_l)``;
    an impulse ``P = (1 + e) mu s`` (``mu = m_Q m_l/(m_Q + m_l)``, the reduced
    mass along the cable) pulls the payload along ``+n`` and the quad along
    ``-n``, so that the separating speed becomes ``-e s``.  Momentum is
    conserved by construction; the kinetic energy lost is
    ``1/2 mu s^2 (1 - e^2)``.  Returns ``(V_Q', V_l', P, energy lost)``."""
    r = [a - b for a, b in zip(X_Q, X_l)]
    d = math.sqrt(sum(c * c for c in r))
    n = [c / d for c in r]
    s = sum(a * (b - c) for a, b, c in zip(n, V_Q, V_l))
    mu = m_Q * m_l / (m_Q + m_l)
    P = (1.0 + e) * mu * s
    V_Q = tuple(v - P / m_Q * c for v, c in zip(V_Q, n))
    V_l = tuple(v + P / m_l * c for v, c in zip(V_l, n))
    return V_Q, V_l, P, 0.5 * mu * s * s * (1.0 - e * e)


def gap_and_rate(sys, z):
    """``(|X_Q - X_l|^2 - l^2, (X_Q - X_l) . (V_Q - V_l))``: the event function
    of the slack phase and its sign of separation."""
    X_Q, V_Q, X_l, V_l = sys.split(z)
    r = [a - b for a, b in zip(X_Q, X_l)]
    return sum(c * c for c in r) - sys.l * sys.l, sum(a * (b - c) for a, b, c in zip(r, V_Q, V_l))


class Motion:
    """The plant's state in its current mode, stepped by :meth:`advance`.

    ``mode`` is TAUT (``y`` in the plant's swing coordinates) or SLACK (``y``
    holds the payload's own position and velocity).  ``armed`` says whether a
    slack phase may end (see :data:`GAP_TOL`)."""

    def __init__(self, y, model, restitution=0.0, mode=TAUT):
        self.y, self.model, self.e = tuple(y), model, restitution
        self.mode, self.armed = mode, False

    def advance(self, sys, t0, dt, substeps, events):
        """Advance by ``dt`` (inputs held in ``sys``), appending the events to
        ``events``.  Returns ``(smallest taut tension seen, slack at any time
        in the step, tension at the end (0 if slack))``."""
        y, mode = self.y, self.mode
        if self.model == RIGID:
            self.y, t_min, end = integrate(sys.taut_f, sys.tension, y, dt, substeps, sys.constant_rates)
            return t_min, t_min <= 0.0, end
        h = dt / substeps
        if mode == TAUT and sys.taut_step is not None:
            # Taut throughout, the usual step: the loop below without its event
            # machinery, in one call.  At the first negative tension the step is
            # taken again by the loop, from the same start: the same substeps to
            # the bit.
            done = sys.taut_step(y, h, substeps)
            if done is not None:
                self.y, t_min, T = done
                return t_min, False, T
        t_min, slack_seen, rebounds, count = math.inf, mode == SLACK, 0, len(events)
        # looked up once: a step with an event takes many substeps
        taut_f, tension, constant = sys.taut_f, sys.tension, sys.constant_rates
        k = taut_f(y) if mode == TAUT else None
        T_next = None  # the tension at the end of the last taut substep, the next one's start
        for i in range(substeps):
            t, rem = t0 + i * h, h
            while rem > 0.0:
                if len(events) - count > MAX_EVENTS:
                    raise ModelInputError(f"more than {MAX_EVENTS} cable events in the step from t = {t0:.6g} s")
                if mode == TAUT:
                    T = tension(y, k) if T_next is None else T_next
                    T_next = None
                    if T < 0.0:  # the cable would push: it goes slack here
                        y, mode, self.armed, slack_seen = sys.to_slack(y), SLACK, False, True
                        events.append(CableEvent(t, "slack", 0.0, 0.0))
                        continue
                    if T < t_min:
                        t_min = T
                    y1 = rk4(taut_f, y, rem, k, constant)
                    k1 = taut_f(y1)
                    T1 = tension(y1, k1)
                    if T1 >= 0.0:
                        y, k, rem, T_next = y1, k1, 0.0, T1
                        continue

                    def G(s, y=y, k=k):
                        ys = rk4(taut_f, y, s, k, constant) if s > 0.0 else y
                        ks = taut_f(ys) if s > 0.0 else k
                        return tension(ys, ks), ys

                    s, y = locate(G, lambda T: T >= 0.0, rem, T1, EVENT_TIME_TOL)
                    t, rem = t + s, rem - s
                    y, mode, self.armed, slack_seen = sys.to_slack(y), SLACK, False, True
                    events.append(CableEvent(t, "slack", 0.0, 0.0))
                    continue
                # slack
                f = sys.slack_f
                kz = f(y)
                y1 = rk4(f, y, rem, kz)
                gap1, rate1 = gap_and_rate(sys, y1)
                tol = GAP_TOL * sys.l * sys.l
                if not (gap1 >= 0.0 and rate1 > 0.0 and (self.armed or gap1 > tol)):
                    if gap1 < -tol:
                        self.armed = True
                    y, rem = y1, 0.0
                    continue
                gap0 = gap_and_rate(sys, y)[0]
                if gap0 < 0.0:
                    def G(s, y=y, kz=kz):
                        ys = rk4(f, y, s, kz) if s > 0.0 else y
                        return gap_and_rate(sys, ys)[0], ys

                    s, y = locate(G, lambda g: g < 0.0, rem, gap1, EVENT_TIME_TOL)
                else:  # taut already at the substep's start: jerk there
                    s = 0.0
                t, rem = t + s, rem - s
                X_Q, V_Q, X_l, V_l = sys.split(y)
                gap, rate = gap_and_rate(sys, y)
                speed = rate / math.sqrt(gap + sys.l * sys.l)  # the separating speed
                e = self.e if rebounds < MAX_REBOUNDS and self.e * speed >= MIN_REBOUND_SPEED else 0.0
                V_Q1, V_l1, P, lost = jerk(X_Q, V_Q, X_l, V_l, sys.m_Q, sys.m_l, e)
                y = sys.join(y, V_Q1, V_l1)
                if e > 0.0:  # the payload bounces back into the cable's circle
                    rebounds += 1
                    self.armed = False
                    events.append(CableEvent(t, "rebound", P, lost))
                else:
                    y, mode = sys.to_taut(y), TAUT
                    k = sys.taut_f(y)
                    events.append(CableEvent(t, "taut", P, lost))
        self.y, self.mode = y, mode
        if mode == SLACK:
            return t_min, slack_seen, 0.0
        end = sys.tension(y, k) if T_next is None else T_next
        # a jerk that ends the step taut at a negative tension slackens at the next step's start
        return min(t_min, end), slack_seen, max(end, 0.0)

    def settle(self, sys, t, events):
        """At initialization: a taut start whose tension is negative is slack."""
        if self.model == HYBRID and self.mode == TAUT and sys.tension(self.y, sys.taut_f(self.y)) < 0.0:
            self.y, self.mode, self.armed = sys.to_slack(self.y), SLACK, False
            events.append(CableEvent(t, "slack", 0.0, 0.0))


class CablePlantModel:
    """What both plants' models share: the checks of the parameters they
    have in common, the cable's :class:`Motion`, the taut model's
    derivatives and tension, and the hover thrust.  A plant implements
    ``system(*inputs, forces, phi_ref=...)``: the planar plant's inputs are
    ``(u1, tau_y)``, the spatial plant's one tuple ``(u1, tau_x, tau_y, tau_z)``."""

    def _checked(self, declarations, parameters):
        p = check_parameters(declarations, parameters, "plant parameter")
        if p["m_l"] == 0.0 and p["I_l"] == 0.0:
            # The swing coordinates would carry no inertia at all.
            raise ModelInputError("m_l and I_l are both 0: the payload has no inertia")
        check_cable(p)
        self.cable_model, self.restitution = p["cable_model"], float(p["restitution"])
        return p

    def derivatives(self, state, *inputs, forces=None):
        """The taut state's time derivative with the inputs held."""
        return self.system(*inputs, forces).taut_f(state)

    def cable_tension(self, state, *inputs, forces=None):
        """Axial force in the cable (N) in the taut model; zero or less means
        the cable cannot be taut."""
        sys = self.system(*inputs, forces)
        return sys.tension(state, sys.taut_f(state))

    def motion(self, state):
        """A :class:`Motion` from a taut ``state`` (the swing coordinates)."""
        return Motion(state, self.cable_model, self.restitution)

    def hover_thrust(self):
        return hover_thrust(self.m_Q, self.m_l, self.g)


class CablePlant(Component):
    """What both plants share: the cable's outputs and messages, and the
    check that the state stays where the model is valid, from what
    :meth:`fmus.cable.Motion.advance` returns and the events of the step:
    ``cable_tension``, ``cable_slack`` and ``cable_energy_lost``, a note for
    each jerk, and a warning once per episode when the rigid rod pushes
    (where a cable would have gone slack)."""

    #: the outputs that place the quad (for check_validity)
    POSITION = ("x_Q", "z_Q")

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls._position = staticmethod(operator.itemgetter(*cls.POSITION))

    def start_cable(self, state, sys, t, state_outputs):
        """At the start time: the cable's mode from the initial ``state``
        (slack if the taut tension would be negative), then the outputs
        (``state_outputs()``: the state's, in that mode) and the cable's."""
        events = []
        # the validity check's thresholds (cable_outputs), once
        self._tension_near = _NEAR * TENSION_LIMIT * self.model.m_l * self.model.g
        self.motion.settle(sys, t, events)
        tension = 0.0 if self.motion.mode == SLACK else sys.tension(state, sys.taut_f(state))
        return self.cable_outputs((tension, self.motion.mode == SLACK or tension <= 0.0, tension), events, t,
                                  state_outputs())

    def cable_outputs(self, result, events, t, outputs):
        t_min, slack, tension = result
        self.tension_min = t_min  # the smallest taut tension within the step (not a port)
        outputs["cable_tension"] = tension
        outputs["cable_slack"] = slack
        for event in events:
            if event.kind == "slack":
                self.note(f"t = {event.t:.9g} s: the cable went slack")
            else:
                self.cable_energy_lost += event.energy_lost
                self.note(f"t = {event.t:.9g} s: the cable snapped taut ({event.kind}): impulse "
                          f"{event.impulse:.6g} N s, {event.energy_lost:.6g} J lost")
        outputs["cable_energy_lost"] = self.cable_energy_lost
        if self.model.cable_model == RIGID:
            self.warn_on_onset("slack", slack, f"t = {t:.6g} s: cable tension {t_min:.4g} N <= 0: the rigid rod "
                               "pushes here, where a cable would go slack (cable_model = 1 models that)")
        position = self._position(outputs)
        # check_validity only near its limits (it runs every step: one C call here)
        if math.hypot(*position) > _POSITION_NEAR or tension > self._tension_near:
            check_validity(t, position, tension, self.model.m_l, self.model.g)
        return outputs
