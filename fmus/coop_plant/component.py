"""The cooperative plant as a component (:mod:`fmus.component`): N quadcopters
and one payload on cables that go slack (:mod:`fmus.coop_plant.model`).

N is fixed per FMU (:func:`coop_plant_class`; ``CoopPlant2`` carries the
two-quad bar of case 8): FMI 2.0 has no arrays, so the ports of each
vehicle are named with its number (``x_Q_1``, ``u1_1``, ``cable_tension_1``),
and an FMU of exactly the N it models carries no unused ports through every
step, master and SSP (a maximum N with an active count would).

The defaults are RotorTM's (arplaboratory/RotorTM, ``rotor_tm_config/config``):
the ``snapdragonfly`` vehicle (``uav_params/snapdragonfly.yaml``: 0.25 kg,
inertia 6.01e-4, 5.89e-4, 1.076e-3 kg m^2) and, for N = 2, the wooden bar
(``load_params/long_bar_wood_payload.yaml``: 0.104 kg, 4.053e-3, 1.3225e-5,
4.053e-3 kg m^2) on 0.5 m cables at ``(0, -+0.19, 0.0097)`` m
(``attach_mechanism/cable/2_robots_long_bar_payload_0-5m.yaml``).
"""
import math

from ..checks import ModelInputError, Parameter, check_parameters
from ..component import Component
from ..fmu_state import Bool, Buffer, Flags, Float
from ..ports import Port, parameter_ports
from ..coop_rotortm import QUAD_INERTIA, QUAD_MASS, ROTORTM, defaults as _defaults  # noqa: F401 (ROTORTM: the tests')
from .model import CoopModel, CoopMotion, rotation

#: RK4 substeps per communication step (0.01 s).
SUBSTEPS = 1

POINT_MASS, RIGID_BODY = 0, 1

#: The rotor-thrust form (``coop_plant_class(n, rotors=True)``): RotorTM's snapdragonfly
#: (``uav_params/snapdragonfly.yaml``) gives the arm, 0.1075 m, and a rotor's largest thrust,
#: ``motor_coefficients * max_rpm**2`` = 3.9408732e-9 N/rpm^2 * 16400^2 = 1.06 N; it has no yaw-moment
#: coefficient, so the spatial plant's (fmus/plant3d/) 0.016 m is kept.
ROTOR_PARAMETERS = (
    Parameter("L", 0.1075, "m", "arm length of each quadcopter: rotor to centre", "> 0", range=(1e-3, 100.0)),
    Parameter("k_Q", 0.016, "m", "rotor drag moment per unit thrust, Q_j = k_Q f_j", ">= 0", range=(0.0, 10.0)),
    Parameter("f_max", round(3.9408732e-9 * 16400.0 ** 2, 6), "N", "largest thrust of one rotor", "> 0",
              range=(1e-3, 1e4)),
)


def rotor_wrench(f, L, k_Q):
    """``(u1, tau_x, tau_y, tau_z)`` of one quad's rotor thrusts ``f = (f_1, f_2, f_3, f_4)``: the
    + configuration of the spatial plant, rotor 1 on the body's +x arm, 2 on -y, 3 on -x, 4 on +y,
    rotors 2 and 4 turning so that their drag moment is +k_Q f_j about body z, 1 and 3 the other way."""
    f1, f2, f3, f4 = f
    return f1 + f2 + f3 + f4, L * (f4 - f2), L * (f3 - f1), k_Q * (-f1 + f2 - f3 + f4)


def parameters(n, rotors=False):
    """The plant's parameters for ``n`` quads (``rotors``: the rotor-thrust form's too), declared once for the
    model and the FMU."""
    m_l, I_l, attach = _defaults(n)
    table = [
        Parameter("payload_model", RIGID_BODY, None, "0: point-mass payload (attachments at its centre); "
                  "1: rigid body", ">= 0", type="Integer"),
        Parameter("m_l", m_l, "kg", "payload mass", "> 0", range=(1e-3, 1000.0)),
        Parameter("I_l_xx", I_l[0], "kg.m2", "payload inertia about its body x axis (rigid body)", "> 0",
                  range=(1e-9, 1000.0)),
        Parameter("I_l_yy", I_l[1], "kg.m2", "payload inertia about its body y axis (rigid body)", "> 0",
                  range=(1e-9, 1000.0)),
        Parameter("I_l_zz", I_l[2], "kg.m2", "payload inertia about its body z axis (rigid body)", "> 0",
                  range=(1e-9, 1000.0)),
        Parameter("g", 9.81, "m/s2", "gravitational acceleration", "> 0", range=(0.1, 100.0)),
        Parameter("restitution", 0.0, "1", "restitution e in [0, 1] of the jerk when a cable snaps taut "
                  "(0: inelastic)", ">= 0", range=(0.0, 1.0)),
    ]
    for i, (r, l) in enumerate(attach, start=1):
        table += [
            Parameter(f"m_Q_{i}", QUAD_MASS, "kg", f"mass of quad {i}", "> 0", range=(0.01, 1000.0)),
            Parameter(f"I_xx_{i}", QUAD_INERTIA[0], "kg.m2", f"roll inertia of quad {i}", "> 0",
                      range=(1e-6, 1000.0)),
            Parameter(f"I_yy_{i}", QUAD_INERTIA[1], "kg.m2", f"pitch inertia of quad {i}", "> 0",
                      range=(1e-6, 1000.0)),
            Parameter(f"I_zz_{i}", QUAD_INERTIA[2], "kg.m2", f"yaw inertia of quad {i}", "> 0",
                      range=(1e-6, 1000.0)),
            Parameter(f"l_{i}", l, "m", f"length of cable {i}", "> 0", range=(0.01, 100.0)),
            Parameter(f"r_x_{i}", r[0], "m", f"attachment point of cable {i} on the payload, body x", "finite",
                      range=(-100.0, 100.0)),
            Parameter(f"r_y_{i}", r[1], "m", f"attachment point of cable {i} on the payload, body y", "finite",
                      range=(-100.0, 100.0)),
            Parameter(f"r_z_{i}", r[2], "m", f"attachment point of cable {i} on the payload, body z", "finite",
                      range=(-100.0, 100.0)),
        ]
    table += [Parameter(name, 0.0, unit, text, "finite", range=valid) for name, unit, text, valid in (
        ("x_l_0", "m", "initial payload position along x", (-1000.0, 1000.0)),
        ("y_l_0", "m", "initial payload position along y", (-1000.0, 1000.0)),
        ("z_l_0", "m", "initial payload altitude (z up)", (-1000.0, 1000.0)),
        ("roll_l_0", "rad", "initial payload roll (Z-Y-X Euler angles)", (-2 * math.pi, 2 * math.pi)),
        ("pitch_l_0", "rad", "initial payload pitch", (-2 * math.pi, 2 * math.pi)),
        ("yaw_l_0", "rad", "initial payload yaw", (-2 * math.pi, 2 * math.pi)),
        ("vx_l_0", "m/s", "initial payload velocity along x (the quads move with their attachment points)",
         (-100.0, 100.0)),
        ("vy_l_0", "m/s", "initial payload velocity along y", (-100.0, 100.0)),
        ("vz_l_0", "m/s", "initial payload vertical velocity", (-100.0, 100.0)),
    )]
    for i in range(1, n + 1):
        table += [
            Parameter(f"theta_l_{i}_0", 0.0, "rad", f"initial lateral angle of cable {i} (about x, as the "
                      "single-cable plant's theta_l)", "finite", range=(-1.5, 1.5)),
            Parameter(f"phi_l_{i}_0", 0.0, "rad", f"initial longitudinal angle of cable {i} (about y, as "
                      "phi_l)", "finite", range=(-2 * math.pi, 2 * math.pi)),
            Parameter(f"slack_{i}_0", 0.0, "m", f"initial slack of cable {i}: quad {i} starts this much nearer "
                      "its attachment point than the cable's length", ">= 0", range=(0.0, 100.0)),
            Parameter(f"psi_{i}_0", 0.0, "rad", f"initial yaw of quad {i}", "finite", range=(-2 * math.pi, 2 * math.pi)),
        ]
    return tuple(table) + (ROTOR_PARAMETERS if rotors else ())


def ports(n, rotors=False):
    """The ports of the plant with ``n`` quads (``rotors``: its inputs each quad's four rotor thrusts)."""
    m_l, _, _ = _defaults(n)
    hover = round((QUAD_MASS + m_l / n) * 9.81, 6)  # a start value FMI 2.0 and 3.0 write with the same digits
    inputs, outputs = [], []
    for i in range(1, n + 1):
        if rotors:
            inputs += [Port(f"f_{j}_{i}", "input", round(hover / 4, 6), "N", f"thrust of rotor {j} of quad {i}")
                       for j in range(1, 5)]
        else:
            inputs += [Port(f"u1_{i}", "input", hover, "N", f"total thrust of quad {i} along its body z axis"),
                       Port(f"tau_x_{i}", "input", 0.0, "N.m", f"roll torque of quad {i}, body frame"),
                       Port(f"tau_y_{i}", "input", 0.0, "N.m", f"pitch torque of quad {i}, body frame"),
                       Port(f"tau_z_{i}", "input", 0.0, "N.m", f"yaw torque of quad {i}, body frame")]
        outputs += [Port(name.format(i=i), "output", 0.0, unit, text.format(i=i), depends_on=())
                    for name, unit, text in QUAD_OUTPUTS]
        outputs += [Port(f"cable_tension_{i}", "output", 0.0, "N", f"tension of cable {i} at the communication "
                         "point (0 while slack)", depends_on=()),
                    Port(f"cable_slack_{i}", "output", False, None, f"true if cable {i} was slack at any time in "
                         "the last step", type="Boolean", depends_on=()),
                    Port(f"cable_distance_{i}", "output", 0.0, "m", f"distance from quad {i} to its attachment "
                         f"point (l_{i} while taut)", depends_on=())]
        outputs += [Port(f"{a}_P_{i}", "output", 0.0, "m", f"attachment point of cable {i} on the payload, {a} "
                         "(world frame)", depends_on=()) for a in "xyz"]
    outputs += [Port(name, "output", 0.0, unit, text, depends_on=()) for name, unit, text in PAYLOAD_OUTPUTS]
    if rotors:
        outputs += [Port(f"rotor_saturated_{i}", "output", False, None, f"true if a rotor thrust of quad {i} was "
                         "clipped to [0, f_max] in the last step", type="Boolean", depends_on=())
                    for i in range(1, n + 1)]
    return parameter_ports(parameters(n, rotors)) + tuple(inputs) + tuple(outputs)


QUAD_OUTPUTS = (
    ("x_Q_{i}", "m", "position of quad {i} along x"), ("y_Q_{i}", "m", "position of quad {i} along y"),
    ("z_Q_{i}", "m", "altitude of quad {i} (z up)"),
    ("phi_{i}", "rad", "roll of quad {i} (Z-Y-X Euler angles)"), ("theta_{i}", "rad", "pitch of quad {i}"),
    ("psi_{i}", "rad", "yaw of quad {i}"),
    ("vx_Q_{i}", "m/s", "velocity of quad {i} along x"), ("vy_Q_{i}", "m/s", "velocity of quad {i} along y"),
    ("vz_Q_{i}", "m/s", "vertical velocity of quad {i}"),
    ("omega_x_{i}", "rad/s", "body roll rate of quad {i}"), ("omega_y_{i}", "rad/s", "body pitch rate of quad {i}"),
    ("omega_z_{i}", "rad/s", "body yaw rate of quad {i}"),
)
PAYLOAD_OUTPUTS = (
    ("x_l", "m", "payload position along x"), ("y_l", "m", "payload position along y"),
    ("z_l", "m", "payload altitude"),
    ("vx_l", "m/s", "payload velocity along x"), ("vy_l", "m/s", "payload velocity along y"),
    ("vz_l", "m/s", "payload vertical velocity"),
    ("roll_l", "rad", "payload roll (Z-Y-X Euler angles; 0 for a point mass)"), ("pitch_l", "rad", "payload pitch"),
    ("yaw_l", "rad", "payload yaw"),
    ("omega_x_l", "rad/s", "payload body roll rate"), ("omega_y_l", "rad/s", "payload body pitch rate"),
    ("omega_z_l", "rad/s", "payload body yaw rate"),
    ("cable_energy_lost", "J", "kinetic energy lost in the jerks of the cables so far"),
)

#: the quad's outputs in the state's order (X, eta, V, w)
_QUAD_STATE = tuple(name for name, _, _ in QUAD_OUTPUTS)
#: The run stops when a quad leaves this distance from the origin (m), as the single-cable plant's.
POSITION_LIMIT = 10_000.0


def initial_state(model, values):
    """The state from the payload's pose and each cable's angles and slack
    (the quads at rest relative to their attachment points, level)."""
    n, y = model.n, [0.0] * model.size
    b = model.base
    XL = [values["x_l_0"], values["y_l_0"], values["z_l_0"]]
    VL = [values["vx_l_0"], values["vy_l_0"], values["vz_l_0"]]
    y[b:b + 3], y[b + 3:b + 6] = XL, VL
    eta = (values["roll_l_0"], values["pitch_l_0"], values["yaw_l_0"]) if model.rigid else (0.0, 0.0, 0.0)
    if model.rigid:
        y[b + 6:b + 9] = eta
    R = rotation(*eta)
    for i in range(n):
        rx, ry, rz = model.r[i]
        s = (R[0] * rx + R[1] * ry + R[2] * rz, R[3] * rx + R[4] * ry + R[5] * rz, R[6] * rx + R[7] * ry + R[8] * rz)
        th, ph = values[f"theta_l_{i + 1}_0"], values[f"phi_l_{i + 1}_0"]
        L = model.l[i] - values[f"slack_{i + 1}_0"]
        if not L > 0.0:
            raise ModelInputError(f"slack_{i + 1}_0 = {values[f'slack_{i + 1}_0']!r} m must be below l_{i + 1} = "
                                  f"{model.l[i]!r} m")
        # the payload hangs at X_Q + R_y(phi_l) R_x(theta_l) (0, 0, -L) from the quad (fmus/plant3d)
        u = (math.cos(th) * math.sin(ph), -math.sin(th), math.cos(th) * math.cos(ph))
        k = 12 * i
        y[k:k + 3] = [XL[a] + s[a] + L * u[a] for a in range(3)]
        y[k + 5] = values[f"psi_{i + 1}_0"]
        y[k + 6:k + 9] = VL  # the payload starts without rotation
    return y


def coop_plant_class(n, rotors=False):
    """The component class of the plant with ``n`` quads (``CoopPlant<n>``); with ``rotors``, its inputs each
    quad's four rotor thrusts ``f_1_<i>`` .. ``f_4_<i>`` (:func:`rotor_wrench`, clipped to ``[0, f_max]``)
    in place of its thrust and torques (``CoopPlant<n>Rotors``)."""
    declared = parameters(n, rotors)

    class CoopPlant(Component):
        description = (f"{n} quadcopters carrying one payload on cables that go slack (Lagrange-multiplier "
                       f"tensions){', driven by rotor thrusts' if rotors else ''}")
        PORTS = ports(n, rotors)
        N = n
        ROTORS = rotors
        #: The FMU state (fmus/fmu_state.py): the bodies' state (12 per quad,
        #: then 6 or, for a rigid payload, 12 of the payload's), each cable's
        #: mode and whether a slack one may snap taut, the energy the jerks
        #: took.  The generated derivatives are made from the parameters
        #: (fmus/coop_plant/model.py keeps them outside the model).
        STATE = ((Buffer("motion.y", 12 * n + 12),)
                 + tuple(Bool(f"motion.taut.{i}") for i in range(n))
                 + tuple(Bool(f"motion.armed.{i}") for i in range(n))
                 + (Float("energy_lost"),)
                 + ((Flags("_episodes", tuple(f"rotors_{i}" for i in range(1, n + 1))),) if rotors else ()))

        def __init__(self, **p):
            values = check_parameters(declared, p, "plant parameter")
            if values["payload_model"] not in (POINT_MASS, RIGID_BODY):
                raise ModelInputError(f"payload_model must be 0 (point mass) or 1 (rigid body), got "
                                      f"{values['payload_model']!r}")
            rigid = values["payload_model"] == RIGID_BODY
            r = [(values[f"r_x_{i}"], values[f"r_y_{i}"], values[f"r_z_{i}"]) for i in range(1, n + 1)]
            self.model = CoopModel(
                [values[f"m_Q_{i}"] for i in range(1, n + 1)],
                [(values[f"I_xx_{i}"], values[f"I_yy_{i}"], values[f"I_zz_{i}"]) for i in range(1, n + 1)],
                [values[f"l_{i}"] for i in range(1, n + 1)], values["m_l"],
                (values["I_l_xx"], values["I_l_yy"], values["I_l_zz"]) if rigid else None,
                r if rigid else None, values["g"])
            self.initial = initial_state(self.model, values)
            self.restitution = values["restitution"]
            self.energy_lost = 0.0
            if rotors:
                self.L, self.k_Q, self.f_max = values["L"], values["k_Q"], values["f_max"]
                self._input_names = [tuple(f"f_{j}_{i}" for j in range(1, 5)) for i in range(1, n + 1)]
            else:
                self._input_names = [(f"u1_{i}", f"tau_x_{i}", f"tau_y_{i}", f"tau_z_{i}") for i in range(1, n + 1)]
            self._saturated = [False] * n

        def _inputs(self, inputs, t=0.0):
            """Each quad's ``(u1, tau_x, tau_y, tau_z)``: the inputs, or the wrench of its clipped rotor thrusts."""
            commands = [tuple(inputs[name] for name in names) for names in self._input_names]
            if not rotors:
                return commands
            wrenches = []
            for i, f in enumerate(commands):
                for name, x in zip(self._input_names[i], f):
                    if not math.isfinite(x):  # clipping would turn it into a thrust
                        raise ModelInputError(f"t = {t:.6g} s: input {name} must be finite, got {x!r}")
                clipped = tuple(min(max(x, 0.0), self.f_max) for x in f)
                self._saturated[i] = clipped != f
                self.warn_on_onset(f"rotors_{i + 1}", self._saturated[i], f"t = {t:.6g} s: rotor thrusts {f} of "
                                   f"quad {i + 1} clipped to [0, {self.f_max:g}] N")
                wrenches.append(rotor_wrench(clipped, self.L, self.k_Q))
            return wrenches

        def start(self, t, inputs):
            self.motion = CoopMotion(self.model, self.initial, self.restitution)
            events = []
            T = self.motion.settle(self._inputs(inputs, t), t, events)
            self._note(events)
            return self._outputs(t, T, [not x for x in self.motion.taut])

        def step(self, t, dt, inputs):
            if len(self.motion.y) != self.model.size:  # a state restored with another payload model's length
                raise ModelInputError(f"t = {t:.6g} s: the state holds {len(self.motion.y)} values, this plant's "
                                      f"{self.model.size}")
            events = []
            _, slack_seen, T = self.motion.advance(self._inputs(inputs, t), t, dt, SUBSTEPS, events)
            self._note(events)
            return self._outputs(t + dt, T, slack_seen)

        def _note(self, events):
            for e in events:
                cables = ", ".join(str(i + 1) for i in e.cables)
                if e.kind == "slack":
                    self.note(f"t = {e.t:.9g} s: cable {cables} went slack")
                else:
                    self.energy_lost += e.energy_lost
                    impulses = ", ".join(f"{e.impulses[i]:.6g}" for i in e.cables)
                    self.note(f"t = {e.t:.9g} s: cable {cables} snapped taut ({e.kind}): impulse {impulses} N s, "
                              f"{e.energy_lost:.6g} J lost")

        def _outputs(self, t, T, slack):
            y, model = self.motion.y, self.model
            if not all(map(math.isfinite, y)):
                raise ModelInputError(f"t = {t:.6g} s: the state is no longer finite")
            out = {}
            cab = model.cables(y)
            for i in range(n):
                k = 12 * i
                if math.hypot(y[k], y[k + 1], y[k + 2]) > POSITION_LIMIT:
                    raise ModelInputError(f"t = {t:.6g} s: quad {i + 1} is beyond {POSITION_LIMIT:g} m from the "
                                          "origin: the run has diverged")
                for j, name in enumerate(_QUAD_STATE):
                    out[name.format(i=i + 1)] = y[k + j]
                out[f"cable_tension_{i + 1}"] = T[i] if self.motion.taut[i] else 0.0
                out[f"cable_slack_{i + 1}"] = bool(slack[i])
                out[f"cable_distance_{i + 1}"] = cab[i][1]
                d = cab[i][0]
                out[f"x_P_{i + 1}"], out[f"y_P_{i + 1}"], out[f"z_P_{i + 1}"] = y[k] - d[0], y[k + 1] - d[1], y[k + 2] - d[2]
            b = model.base
            out.update(zip(("x_l", "y_l", "z_l", "vx_l", "vy_l", "vz_l"), y[b:b + 6]))
            rot = y[b + 6:b + 12] if model.rigid else (0.0,) * 6
            out.update(zip(("roll_l", "pitch_l", "yaw_l", "omega_x_l", "omega_y_l", "omega_z_l"), rot))
            out["cable_energy_lost"] = self.energy_lost
            if rotors:
                for i in range(n):
                    out[f"rotor_saturated_{i + 1}"] = self._saturated[i]
            return out

    CoopPlant.__name__ = CoopPlant.__qualname__ = f"CoopPlant{n}{'Rotors' if rotors else ''}"
    return CoopPlant


CoopPlant2 = coop_plant_class(2)
CoopPlant3 = coop_plant_class(3)
CoopPlant4 = coop_plant_class(4)
CoopPlant2Rotors = coop_plant_class(2, rotors=True)
