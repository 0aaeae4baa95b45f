"""The planar plant as a component (:mod:`fmus.component`): the Euler-Lagrange model
with its cable, its drag in the wind and its swing-angle sensor."""
import math

from ..air import AIR_PARAMETERS, Drag
from ..cable import CABLE_PARAMETERS, INITIAL_RANGES, CablePlant, check_initial_values, hover_thrust
from ..checks import ModelInputError
from ..ports import Port, parameter_ports
from ..sensors import NOISE_SEED, CableAngleSensor, noise_parameter
from .model import DEFAULTS, PARAMETERS, STATE_NAMES, SUBSTEPS, PlanarPlant, check_state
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
        result = self.motion.advance(sys, t, dt, SUBSTEPS, events)
        return self.cable_outputs(result, events, t + dt, self._state_outputs(sys, t + dt))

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
