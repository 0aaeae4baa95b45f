"""pythonfmu adapter of the planar plant: ports, initialization, stepping."""
import math

from pythonfmu.enums import Fmi2Status

from ..checks import ModelInputError
from ..fmi_slave import ComponentSlave, Port
from .model import DEFAULTS, STATE_NAMES, CableAngleSensor, PlanarPlant, check_state

_STATE_UNITS = ("m", "m", "rad", "rad", "m/s", "m/s", "rad/s", "rad/s")
_STATE_MEANING = ("quad position along x", "quad altitude (z up)", "cable swing angle",
                  "quad pitch angle", "quad velocity along x", "quad vertical velocity",
                  "cable swing rate", "quad pitch rate")
_HOVER_THRUST = (DEFAULTS["m_Q"] + DEFAULTS["m_l"]) * DEFAULTS["g"]

PORTS = (
    Port("m_Q", "parameter", DEFAULTS["m_Q"], "kg", "quadcopter mass", min=0.0),
    Port("m_l", "parameter", DEFAULTS["m_l"], "kg", "payload mass", min=0.0),
    Port("l", "parameter", DEFAULTS["l"], "m", "cable length", min=0.0),
    Port("g", "parameter", DEFAULTS["g"], "m/s2", "gravitational acceleration", min=0.0),
    Port("I_yy", "parameter", DEFAULTS["I_yy"], "kg.m2", "quad pitch inertia (not in the paper)", min=0.0),
    Port("I_l", "parameter", DEFAULTS["I_l"], "kg.m2", "payload inertia about the suspension point", min=0.0),
) + tuple(
    Port(f"{name}_0", "parameter", 0.0, unit, f"initial {meaning}")
    for name, unit, meaning in zip(STATE_NAMES, _STATE_UNITS, _STATE_MEANING)
) + (
    Port("phi_l_noise_std", "parameter", 0.1, "rad", "standard deviation of the swing-angle sensor noise", min=0.0),
    Port("noise_seed", "parameter", 0, None, "seed of the sensor noise generator", type="Integer", min=0),
    Port("u1", "input", _HOVER_THRUST, "N", "total thrust along the body axis"),
    Port("tau_y", "input", 0.0, "N.m", "pitch torque"),
) + tuple(
    Port(name, "output", 0.0, unit, meaning, depends_on=())
    for name, unit, meaning in zip(STATE_NAMES, _STATE_UNITS, _STATE_MEANING)
) + (
    Port("phi_l_meas", "output", 0.0, "rad", "measured swing angle: true angle plus seeded Gaussian noise", depends_on=()),
    Port("cable_tension", "output", 0.0, "N", "cable tension at the communication point", depends_on=()),
    Port("cable_slack", "output", False, None, "true if the tension dropped to zero or below during the last step: the taut-cable model no longer holds", type="Boolean", depends_on=()),
    Port("x_l", "output", 0.0, "m", "payload position along x", depends_on=()),
    Port("z_l", "output", 0.0, "m", "payload altitude", depends_on=()),
)


class QuadPayloadPlant(ComponentSlave):
    description = "Planar quadcopter with a cable-suspended payload (Euler-Lagrange model)"
    PORTS = PORTS

    def start(self):
        self.model = PlanarPlant(m_Q=self.m_Q, m_l=self.m_l, l=self.l, g=self.g, I_yy=self.I_yy, I_l=self.I_l)
        state = tuple(float(getattr(self, f"{name}_0")) for name in STATE_NAMES)
        check_state(state)
        self.sensor = CableAngleSensor(self.phi_l_noise_std, self.noise_seed)
        self._slack_episode = False
        self._publish(state, self.model.cable_tension(state, self.u1, self.tau_y), self.start_time)

    def step(self, t, dt):
        state, tension_min = self.model.step(self.state, self.u1, self.tau_y, dt)
        self._publish(state, tension_min, t + dt, self.model.end_tension)

    def _publish(self, state, tension_min, t, tension=None):
        self.state = state
        (self.x_Q, self.z_Q, self.phi_l, self.theta,
         self.vx_Q, self.vz_Q, self.phi_l_dot, self.omega_y) = state
        if not all(map(math.isfinite, state)):
            raise ModelInputError(f"t = {t:.6g} s: the state is no longer finite: {dict(zip(STATE_NAMES, state))}")
        self.phi_l_meas = self.sensor.measure(self.phi_l)
        self.cable_tension = self.model.cable_tension(state, self.u1, self.tau_y) if tension is None else tension
        self.x_l, self.z_l = self.model.payload_position(state)
        slack = tension_min <= 0.0
        if slack and not self._slack_episode:
            self.log(f"t = {t:.6g} s: cable tension {tension_min:.4g} N <= 0: the cable went slack and "
                     "the taut-cable model no longer holds", Fmi2Status.warning)
        self._slack_episode = slack
        self.cable_slack = slack
