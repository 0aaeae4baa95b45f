"""The planar plant as a component (:mod:`fmus.component`): the Euler-Lagrange model
with its cable, its drag in the wind and its swing-angle sensor."""
import math

from ..air import AIR_PARAMETERS, Drag
from ..cable import (CABLE_PARAMETERS, INITIAL_RANGES, POSITION_LIMIT, TAUT, CablePlant, check_initial_values,
                     hover_thrust)
from ..checks import ModelInputError
from ..ports import Port, parameter_ports
from ..sensors import NOISE_SEED, CableAngleSensor, noise_parameter
from .model import DEFAULTS, PARAMETERS, SLACK_NAMES, STATE_NAMES, SUBSTEPS, PlanarPlant, check_state
from ..fmu_state import Bool, Buffer, Flags, Float, Generator, Int
from ..sensors import DRAWS_PER_CALL

_STATE_UNITS = ("m", "m", "rad", "rad", "m/s", "m/s", "rad/s", "rad/s")
_STATE_MEANING = ("quad position along x", "quad altitude (z up)", "cable swing angle (geometric when slack)",
                  "quad pitch angle", "quad velocity along x", "quad vertical velocity",
                  "cable swing rate (geometric when slack)", "quad pitch rate")
_PAYLOAD = (("x_l", "m", "payload position along x"), ("z_l", "m", "payload altitude"),
            ("vx_l", "m/s", "payload velocity along x"), ("vz_l", "m/s", "payload vertical velocity"),
            ("cable_distance", "m", "distance between quad and payload (l while taut)"))

_INITIAL_UNITS = {f"{name}_0": unit for name, unit in zip(STATE_NAMES, _STATE_UNITS)}
#: each state's unit (the taut and the slack state), and the magnitude of
#: each unit a state compares with when a step fails (see _left_validity):
#: POSITION_LIMIT for positions, the initial ranges' bounds for the others
_UNITS = dict(zip(STATE_NAMES, _STATE_UNITS), x_l="m", z_l="m", vx_l="m/s", vz_l="m/s")
_SCALES = {"m": POSITION_LIMIT, "m/s": INITIAL_RANGES["m/s"][1], "rad": INITIAL_RANGES["rad"][1],
           "rad/s": INITIAL_RANGES["rad/s"][1]}
PORTS = parameter_ports(PARAMETERS) + tuple(
    Port(f"{name}_0", "parameter", 0.0, unit, f"initial {meaning}", min=INITIAL_RANGES[unit][0],
         max=INITIAL_RANGES[unit][1])
    for name, unit, meaning in zip(STATE_NAMES, _STATE_UNITS, _STATE_MEANING)
) + parameter_ports((noise_parameter("phi_l"), NOISE_SEED)) + (
    Port("u1", "input", hover_thrust(DEFAULTS["m_Q"], DEFAULTS["m_l"], DEFAULTS["g"]), "N",
         "total thrust along the body axis"),
    Port("tau_y", "input", 0.0, "N.m", "pitch torque"),
    Port("wind_x", "input", 0.0, "m/s", "wind velocity along x (drag only)"),
    Port("wind_z", "input", 0.0, "m/s", "wind velocity along z (drag only)"),
) + tuple(
    Port(name, "output", 0.0, unit, meaning, depends_on=())
    for name, unit, meaning in zip(STATE_NAMES, _STATE_UNITS, _STATE_MEANING)
) + (
    Port("phi_l_meas", "output", 0.0, "rad", "measured swing angle: true angle plus seeded Gaussian noise", depends_on=()),
    Port("cable_tension", "output", 0.0, "N", "cable tension at the communication point (0 while slack)",
         depends_on=()),
    Port("cable_slack", "output", False, None, "true if the cable was slack at any time in the last step (rigid rod: "
         "if its tension dropped to zero or below, where a cable would go slack)", type="Boolean", depends_on=()),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in _PAYLOAD) + (
    Port("cable_energy_lost", "output", 0.0, "J", "kinetic energy lost in the jerks of the cable so far",
         depends_on=()),
) + parameter_ports(CABLE_PARAMETERS) + parameter_ports(AIR_PARAMETERS)


class QuadPayloadPlant(CablePlant):
    description = "Planar quadcopter with a cable-suspended payload (Euler-Lagrange model, taut/slack cable)"
    PORTS = PORTS
    #: The FMU state (fmus/fmu_state.py): the cable's motion and mode, the
    #: sensor's generator and the draws it holds, the tension outputs' memory.
    STATE = (Buffer("motion.y", 10, tuple), Int("motion.mode", 0, 1), Bool("motion.armed"), Float("phi_ref"),
             Float("cable_energy_lost"), Float("_tension_near"), Float("tension_min"),
             Generator("sensor._normal"), Buffer("sensor._draws", DRAWS_PER_CALL), Flags("_episodes", ("slack",)))

    def __init__(self, **p):
        self.model = PlanarPlant(**{q.name: p[q.name] for q in PARAMETERS + CABLE_PARAMETERS if q.name in p})
        self.initial_state = tuple(float(p.get(f"{name}_0", 0.0)) for name in STATE_NAMES)
        check_state(self.initial_state)
        check_initial_values({name: p.get(name, 0.0) for name in _INITIAL_UNITS}, _INITIAL_UNITS)
        self.sensor = CableAngleSensor(p.get("phi_l_noise_std", 0.1), p.get("noise_seed", 0))
        self.drag = Drag(**{q.name: p[q.name] for q in AIR_PARAMETERS if q.name in p})

    def _forces(self, inputs):
        """The drag on quad and payload in the wind held over the step (None without drag)."""
        return self.drag.forces((inputs["wind_x"], inputs["wind_z"])) if self.drag.active else None

    def start(self, t, inputs):
        state = self.initial_state
        self.motion, self.phi_ref, self.cable_energy_lost = self.model.motion(state), state[2], 0.0
        sys = self.model.system(inputs["u1"], inputs["tau_y"], self._forces(inputs), phi_ref=self.phi_ref)
        return self.start_cable(state, sys, t, lambda: self._state_outputs(sys, t))

    def step(self, t, dt, inputs):
        sys = self.model.system(inputs["u1"], inputs["tau_y"], self._forces(inputs), self.phi_ref)
        events = []
        start = self.motion.y, self.motion.mode, self.motion.armed
        try:
            result = self.motion.advance(sys, t, dt, SUBSTEPS, events)
        except ModelInputError:
            raise
        except (ArithmeticError, ValueError) as error:  # math on an overflowed state: a sin(inf), say
            raise ModelInputError(self._left_validity(sys, t, dt, start, error)) from None
        return self.cable_outputs(result, events, t + dt, self._state_outputs(sys, t + dt))

    def _left_validity(self, sys, t, dt, start, error):
        """Why the step from ``t`` failed inside the integration, in the
        state's terms: the step again from its start, one substep at a time,
        up to the substep that fails or leaves a value non-finite; the
        message names the state farthest beyond its unit's scale there (a
        non-finite one first).  Runs only once, for the message."""
        motion = self.motion
        motion.y, motion.mode, motion.armed = start
        h, reached, why = dt / SUBSTEPS, t, f"{type(error).__name__}: {error}"
        for i in range(SUBSTEPS):
            before = motion.y, motion.mode
            try:
                motion.advance(sys, t + i * h, h, 1, [])
            except (ArithmeticError, ValueError) as failure:
                why = f"{type(failure).__name__}: {failure}"
                break
            reached = t + (i + 1) * h
            if not all(map(math.isfinite, motion.y)):
                before = motion.y, motion.mode
                break
        y, mode = before
        names = STATE_NAMES if mode == TAUT else SLACK_NAMES
        worst = max(zip(names, y), key=lambda item: (abs(item[1]) / _SCALES[_UNITS[item[0]]]
                                                     if math.isfinite(item[1]) else math.inf))
        unit = _UNITS[worst[0]]
        return (f"the state left the model's validity: {worst[0]} = {worst[1]:.6g} {unit} at t = {reached:.6g} s "
                f"(the integration failed: {why}): the run has diverged")

    def _state_outputs(self, sys, t):
        state, payload = self.model.outputs(self.motion, sys.phi_ref)
        values = state + payload
        # one sum first: finite floats sum to a finite one unless it overflows
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
            raise ModelInputError(f"t = {t:.6g} s: the state is no longer finite: {dict(zip(STATE_NAMES, state))}")
        # a dict display, not dict(zip()): half the cost, every step (the order is STATE_NAMES', tested)
        x_Q, z_Q, phi_l, theta, vx_Q, vz_Q, phi_l_dot, omega_y = state
        x_l, z_l, vx_l, vz_l, cable_distance = payload
        self.phi_ref = phi_l
        return {"x_Q": x_Q, "z_Q": z_Q, "phi_l": phi_l, "theta": theta, "vx_Q": vx_Q, "vz_Q": vz_Q,
                "phi_l_dot": phi_l_dot, "omega_y": omega_y, "x_l": x_l, "z_l": z_l, "vx_l": vx_l, "vz_l": vz_l,
                "cable_distance": cable_distance, "phi_l_meas": self.sensor.measure(phi_l)}
