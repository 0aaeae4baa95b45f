"""The spatial plant as a component (:mod:`fmus.component`): the 8-DOF model with its
cable, its drag, its two swing-angle sensors and, in rotor mode, the rotor mixer.

Its outputs include the planar plant's, under the same names, so that the
planar controller and estimator connect to it unchanged.
"""
import math

from ..air import AIR_PARAMETERS, Drag
from ..cable import CABLE_PARAMETERS, INITIAL_RANGES, TAUT, CablePlant, check_initial_values, hover_thrust
from ..checks import ModelInputError, Parameter, check_parameters
from ..ports import Port, parameter_ports
from ..sensors import NOISE_SEED, CableAngleSensor, noise_parameter
from .model import DEFAULTS, PARAMETERS, SUBSTEPS, SpatialPlant, check_state
from ..fmu_state import Bool, Buffer, Flags, Float, Generator, Int
from ..sensors import DRAWS_PER_CALL

#: (state name, FMU name, unit, meaning); velocities under the planar plant's names
STATES = (
    ("x_Q", "x_Q", "m", "quad position along x"),
    ("y_Q", "y_Q", "m", "quad position along y"),
    ("z_Q", "z_Q", "m", "quad altitude (z up)"),
    ("theta_l", "theta_l", "rad", "lateral swing angle of the cable (about x; geometric when slack)"),
    ("phi_l", "phi_l", "rad", "longitudinal swing angle of the cable (about y; geometric when slack)"),
    ("phi", "phi", "rad", "roll (Z-Y-X Euler angles)"),
    ("theta", "theta", "rad", "pitch"),
    ("psi", "psi", "rad", "yaw"),
    ("x_Q_dot", "vx_Q", "m/s", "quad velocity along x"),
    ("y_Q_dot", "vy_Q", "m/s", "quad velocity along y"),
    ("z_Q_dot", "vz_Q", "m/s", "quad vertical velocity"),
    ("theta_l_dot", "theta_l_dot", "rad/s", "lateral swing rate"),
    ("phi_l_dot", "phi_l_dot", "rad/s", "longitudinal swing rate"),
    ("phi_dot", "phi_dot", "rad/s", "roll-angle rate"),
    ("theta_dot", "theta_dot", "rad/s", "pitch-angle rate"),
    ("psi_dot", "psi_dot", "rad/s", "yaw-angle rate"),
)
_NAMES = tuple(fmu_name for _, fmu_name, _, _ in STATES)
_HOVER = hover_thrust(DEFAULTS["m_Q"], DEFAULTS["m_l"], DEFAULTS["g"])
FORCES, ROTORS = 0, 1

#: The rotor mode's parameters, declared once for the checks and the FMU.
ROTOR_PARAMETERS = (
    Parameter("input_mode", FORCES, None, "0: inputs u1, tau_x, tau_y, tau_z; 1: rotor thrusts f_1..f_4", ">= 0",
              type="Integer"),
    Parameter("L", 0.2, "m", "arm length of the quadcopter (rotor mode)", "> 0"),
    Parameter("k_Q", 0.016, "m", "rotor drag moment per unit thrust, Q_i = k_Q f_i (rotor mode)", ">= 0"),
    Parameter("f_max", 8.0, "N", "largest thrust of one rotor (rotor mode)", "> 0"),
)

_INITIAL_UNITS = {f"{name}_0": unit for _, name, unit, _ in STATES}
PORTS = parameter_ports(PARAMETERS) + tuple(
    Port(f"{name}_0", "parameter", 0.0, unit, f"initial {meaning}", min=INITIAL_RANGES[unit][0],
         max=INITIAL_RANGES[unit][1]) for name, unit, meaning in
    ((n, u, m) for _, n, u, m in STATES)
) + parameter_ports((noise_parameter("phi_l"), noise_parameter("theta_l"), NOISE_SEED) + ROTOR_PARAMETERS) + (
    Port("u1", "input", _HOVER, "N", "total thrust along the body z axis (force mode)"),
    Port("tau_x", "input", 0.0, "N.m", "roll torque, body frame (force mode)"),
    Port("tau_y", "input", 0.0, "N.m", "pitch torque, body frame (force mode)"),
    Port("tau_z", "input", 0.0, "N.m", "yaw torque, body frame (force mode)"),
    Port("wind_x", "input", 0.0, "m/s", "wind velocity along x (drag only)"),
    Port("wind_y", "input", 0.0, "m/s", "wind velocity along y (drag only)"),
    Port("wind_z", "input", 0.0, "m/s", "wind velocity along z (drag only)"),
) + tuple(
    Port(f"f_{i}", "input", _HOVER / 4, "N", f"thrust of rotor {i} (rotor mode)") for i in range(1, 5)
) + tuple(
    Port(name, "output", 0.0, unit, meaning, depends_on=()) for _, name, unit, meaning in STATES
) + (
    Port("omega_x", "output", 0.0, "rad/s", "body roll rate", depends_on=()),
    Port("omega_y", "output", 0.0, "rad/s", "body pitch rate (the planar plant's omega_y)", depends_on=()),
    Port("omega_z", "output", 0.0, "rad/s", "body yaw rate", depends_on=()),
    Port("x_l", "output", 0.0, "m", "payload position along x", depends_on=()),
    Port("y_l", "output", 0.0, "m", "payload position along y", depends_on=()),
    Port("z_l", "output", 0.0, "m", "payload altitude", depends_on=()),
    Port("phi_l_meas", "output", 0.0, "rad", "measured phi_l: true angle plus seeded Gaussian noise", depends_on=()),
    Port("theta_l_meas", "output", 0.0, "rad", "measured theta_l: true angle plus seeded Gaussian noise",
         depends_on=()),
    Port("cable_tension", "output", 0.0, "N", "cable tension at the communication point (0 while slack)",
         depends_on=()),
    Port("cable_slack", "output", False, None, "true if the cable was slack at any time in the last step (rigid rod: "
         "if its tension dropped to zero or below, where a cable would go slack)", type="Boolean", depends_on=()),
    Port("rotor_saturated", "output", False, None, "true if a rotor command was clipped to [0, f_max] in the last step",
         type="Boolean", depends_on=()),
) + tuple(Port(name, "output", 0.0, unit, meaning, depends_on=()) for name, unit, meaning in (
    ("vx_l", "m/s", "payload velocity along x"), ("vy_l", "m/s", "payload velocity along y"),
    ("vz_l", "m/s", "payload vertical velocity"),
    ("cable_distance", "m", "distance between quad and payload (l while taut)"),
    ("cable_energy_lost", "J", "kinetic energy lost in the jerks of the cable so far"))
) + parameter_ports(CABLE_PARAMETERS) + parameter_ports(AIR_PARAMETERS)


class QuadPayloadPlant3D(CablePlant):
    description = "Spatial (8-DOF) quadcopter with a cable-suspended payload (Euler-Lagrange model)"
    PORTS = PORTS
    #: The FMU state (fmus/fmu_state.py): the cable's motion and mode, both
    #: sensors' generators and the draws they hold, the tension outputs' memory.
    STATE = (Buffer("motion.y", 18, tuple), Int("motion.mode", 0, 1), Bool("motion.armed"), Float("phi_ref"),
             Float("cable_energy_lost"), Float("_tension_near"), Float("tension_min"),
             Generator("phi_sensor._normal"), Buffer("phi_sensor._draws", DRAWS_PER_CALL),
             Generator("theta_sensor._normal"), Buffer("theta_sensor._draws", DRAWS_PER_CALL),
             Flags("_episodes", ("slack", "rotors")))
    POSITION = ("x_Q", "y_Q", "z_Q")

    def __init__(self, **p):
        self.model = SpatialPlant(**{q.name: p[q.name] for q in PARAMETERS + CABLE_PARAMETERS if q.name in p})
        rotor = check_parameters(ROTOR_PARAMETERS, {q.name: p[q.name] for q in ROTOR_PARAMETERS if q.name in p})
        if rotor["input_mode"] not in (FORCES, ROTORS):
            raise ModelInputError(f"input_mode must be 0 (forces) or 1 (rotors), got {rotor['input_mode']!r}")
        self.input_mode, self.L, self.k_Q, self.f_max = (rotor[n] for n in ("input_mode", "L", "k_Q", "f_max"))
        self.initial_state = tuple(float(p.get(f"{name}_0", 0.0)) for name in _NAMES)
        check_state(self.initial_state)
        check_initial_values({name: p.get(name, 0.0) for name in _INITIAL_UNITS}, _INITIAL_UNITS)
        self.phi_sensor = CableAngleSensor(p.get("phi_l_noise_std", 0.1), p.get("noise_seed", 0))
        self.theta_sensor = CableAngleSensor(p.get("theta_l_noise_std", 0.1), p.get("noise_seed", 0), channel=1,
                                             name="theta_l_noise_std")
        self.drag = Drag(**{q.name: p[q.name] for q in AIR_PARAMETERS if q.name in p})

    def _forces(self, inputs):
        """The drag on quad and payload in the wind held over the step (None without drag)."""
        return self.drag.forces((inputs["wind_x"], inputs["wind_y"], inputs["wind_z"]))

    def start(self, t, inputs):
        state = self.initial_state
        self.motion, self.phi_ref, self.cable_energy_lost = self.model.motion(state), state[4], 0.0
        commands, saturated = self._commands(inputs, t)
        sys = self.model.system(commands, self._forces(inputs), phi_ref=self.phi_ref)
        return self.start_cable(state, sys, t, lambda: self._state_outputs(sys, t, saturated))

    def step(self, t, dt, inputs):
        commands, saturated = self._commands(inputs, t)
        sys = self.model.system(commands, self._forces(inputs), phi_ref=self.phi_ref)
        events = []
        result = self.motion.advance(sys, t, dt, SUBSTEPS, events)
        return self.cable_outputs(result, events, t + dt, self._state_outputs(sys, t + dt, saturated, result[2:]))

    def _commands(self, inputs, t):
        """``(u1, tau_x, tau_y, tau_z)`` and whether a rotor was clipped, through
        the paper's mixer in rotor mode (with its typo ``f_1 + f_1`` read as ``f_1 + f_2``)."""
        if self.input_mode == FORCES:
            return (inputs["u1"], inputs["tau_x"], inputs["tau_y"], inputs["tau_z"]), False
        commanded = tuple(inputs[f"f_{i}"] for i in range(1, 5))
        f1, f2, f3, f4 = f = tuple(min(max(x, 0.0), self.f_max) for x in commanded)
        saturated = f != commanded
        self.warn_on_onset("rotors", saturated, f"t = {t:.6g} s: rotor thrusts {commanded} clipped to "
                           f"[0, {self.f_max:g}] N")
        return (f1 + f2 + f3 + f4, self.L * (f4 - f2), self.L * (f3 - f1), self.k_Q * (-f1 + f2 - f3 + f4)), saturated

    def _state_outputs(self, sys, t, saturated, tension=()):
        state, payload = self.model.outputs(self.motion, sys.phi_ref)
        if not all(map(math.isfinite, state + payload + tuple(tension))):
            raise ModelInputError(f"t = {t:.6g} s: the state is no longer finite: {dict(zip(_NAMES, state))}")
        if self.motion.mode == TAUT:  # slack, the swing angles are only outputs
            check_state(state)
        outputs = dict(zip(_NAMES, state))
        self.phi_ref = outputs["phi_l"]
        outputs["omega_x"], outputs["omega_y"], outputs["omega_z"] = self.model.body_rates(state)
        outputs.update(zip(("x_l", "y_l", "z_l", "vx_l", "vy_l", "vz_l", "cable_distance"), payload))
        outputs["phi_l_meas"] = self.phi_sensor.measure(outputs["phi_l"])
        outputs["theta_l_meas"] = self.theta_sensor.measure(outputs["theta_l"])
        outputs["rotor_saturated"] = saturated
        return outputs
