"""The payload's controller and its allocation to the cables as a component
(:mod:`fmus.component`): :mod:`fmus.coop_allocation.model` over named ports.

Its payload and attachments are the plant's (RotorTM's, :mod:`fmus.coop_rotortm`),
N fixed per class as the plant's (:func:`coop_allocation_class`;
``CoopAllocation2``: the bar of case 8).  For the bar the gains about its own
long axis (body y) are 0: its attachment points lie on it, 9.7 mm above its
centre, and give almost no moment about it (docs/coop.md).
"""
import math

import numpy as np

from ..checks import ModelInputError, Parameter, check_parameters
from ..component import Component
from ..coop_rotortm import defaults as _defaults
from ..ports import Port, parameter_ports
from .model import INPUTS, INTERNAL, PAYLOAD_INPUTS, REFERENCE_INPUTS, Allocation, ShapedMove, rotation

POINT_MASS, RIGID_BODY = 0, 1


def _long_axis(r):
    """The body axis along which every attachment point lies (a bar's), or None."""
    r = np.array(r)
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        if np.ptp(r[:, others[0]]) < 1e-9 and np.ptp(r[:, others[1]]) < 1e-9 and np.ptp(r[:, axis]) > 0.0:
            return axis
    return None


def parameters(n):
    m_l, I_l, attach = _defaults(n)
    r = [a for a, _ in attach]
    axis = _long_axis(r)
    k_R = [0.0 if a == axis else 16.0 for a in range(3)]
    k_W = [0.0 if a == axis else 8.0 for a in range(3)]
    table = [
        Parameter("payload_model", RIGID_BODY, None, "0: point-mass payload; 1: rigid body", ">= 0", type="Integer"),
        Parameter("m_l", m_l, "kg", "payload mass assumed by the allocation", "> 0", range=(1e-3, 1000.0)),
        Parameter("I_l_xx", I_l[0], "kg.m2", "payload inertia about its body x axis", "> 0", range=(1e-9, 1000.0)),
        Parameter("I_l_yy", I_l[1], "kg.m2", "payload inertia about its body y axis", "> 0", range=(1e-9, 1000.0)),
        Parameter("I_l_zz", I_l[2], "kg.m2", "payload inertia about its body z axis", "> 0", range=(1e-9, 1000.0)),
        Parameter("g", 9.81, "m/s2", "gravitational acceleration", "> 0", range=(0.1, 100.0)),
    ]
    for i, (ri, li) in enumerate(attach, start=1):
        table += [Parameter(f"l_{i}", li, "m", f"length of cable {i}", "> 0", range=(0.01, 100.0))]
        table += [Parameter(f"r_{a}_{i}", ri[k], "m", f"attachment point of cable {i}, payload body {a}", "finite",
                            range=(-100.0, 100.0)) for k, a in enumerate("xyz")]
    table += [
        Parameter("alpha", math.radians(20.0), "rad", "spread of the cables from vertical at rest (internal "
                  "force in the allocation's null space)", ">= 0", below=0.5 * math.pi),
        Parameter("K_x", 1.0, "1/s2", "payload position gain, horizontal", ">= 0"),
        Parameter("K_v", 2.0, "1/s", "payload velocity gain, horizontal", ">= 0"),
        Parameter("K_z", 2.0, "1/s2", "payload altitude gain", ">= 0"),
        Parameter("K_vz", 3.0, "1/s", "payload vertical velocity gain", ">= 0"),
    ]
    table += [Parameter(f"K_R_{a}", k_R[k], "1/s2", f"payload attitude gain about body {a} (per unit inertia)",
                        ">= 0") for k, a in enumerate("xyz")]
    table += [Parameter(f"K_Omega_{a}", k_W[k], "1/s", f"payload body-rate gain about body {a} (per unit "
                        "inertia)", ">= 0") for k, a in enumerate("xyz")]
    table += [
        Parameter("reference_mode", INTERNAL, None, "0: the internal shaped move below; 1: the inputs x_d .. psi_d "
                  "(a trajectory component)", ">= 0", type="Integer"),
        Parameter("x_start", 0.0, "m", "payload position along x before the move (internal reference)"),
        Parameter("y_start", 0.0, "m", "payload position along y before the move"),
        Parameter("z_start", 0.0, "m", "payload altitude before the move"),
        Parameter("x_ref", 0.0, "m", "payload position along x after the move"),
        Parameter("y_ref", 0.0, "m", "payload position along y after the move"),
        Parameter("z_ref", 0.0, "m", "payload altitude after the move"),
        Parameter("yaw_ref", 0.0, "rad", "commanded payload yaw (internal reference)"),
        Parameter("t_move", 5.0, "s", "start time of the move"),
        Parameter("omega_ref", 1.0, "rad/s", "bandwidth of the move's third-order filter", "> 0"),
    ]
    return tuple(table)


_REFERENCE_PORTS = (("x_d", "m", "commanded payload position along x (reference_mode = 1)"),
                    ("y_d", "m", "commanded payload position along y"), ("z_d", "m", "commanded payload altitude"),
                    ("vx_d", "m/s", "commanded payload velocity along x"),
                    ("vy_d", "m/s", "commanded payload velocity along y"),
                    ("vz_d", "m/s", "commanded payload vertical velocity"),
                    ("ax_d", "m/s2", "commanded payload acceleration along x"),
                    ("ay_d", "m/s2", "commanded payload acceleration along y"),
                    ("az_d", "m/s2", "commanded payload vertical acceleration"),
                    ("psi_d", "rad", "commanded payload yaw"))
_PAYLOAD_PORTS = (("x_l", "m", "payload position along x"), ("y_l", "m", "payload position along y"),
                  ("z_l", "m", "payload altitude"), ("vx_l", "m/s", "payload velocity along x"),
                  ("vy_l", "m/s", "payload velocity along y"), ("vz_l", "m/s", "payload vertical velocity"),
                  ("roll_l", "rad", "payload roll (Z-Y-X Euler angles)"), ("pitch_l", "rad", "payload pitch"),
                  ("yaw_l", "rad", "payload yaw"), ("omega_x_l", "rad/s", "payload body roll rate"),
                  ("omega_y_l", "rad/s", "payload body pitch rate"), ("omega_z_l", "rad/s", "payload body yaw rate"))
assert tuple(n for n, _, _ in _PAYLOAD_PORTS) == PAYLOAD_INPUTS
assert tuple(n for n, _, _ in _REFERENCE_PORTS) == REFERENCE_INPUTS
_PER_VEHICLE = (("x_Q_d_{i}", "m", "commanded position of quad {i} along x"),
                ("y_Q_d_{i}", "m", "commanded position of quad {i} along y"),
                ("z_Q_d_{i}", "m", "commanded altitude of quad {i}"),
                ("vx_Q_d_{i}", "m/s", "commanded velocity of quad {i} along x"),
                ("vy_Q_d_{i}", "m/s", "commanded velocity of quad {i} along y"),
                ("vz_Q_d_{i}", "m/s", "commanded vertical velocity of quad {i}"),
                ("mu_x_{i}", "N", "commanded force of cable {i} on the payload, x"),
                ("mu_y_{i}", "N", "commanded force of cable {i} on the payload, y"),
                ("mu_z_{i}", "N", "commanded force of cable {i} on the payload, z"))
_SHARED = (("ax_l_d", "m/s2", "the payload's commanded acceleration along x (the vehicles' feedforward)"),
           ("ay_l_d", "m/s2", "the payload's commanded acceleration along y"),
           ("az_l_d", "m/s2", "the payload's commanded vertical acceleration"),
           ("x_l_ref", "m", "commanded payload position along x"), ("y_l_ref", "m", "commanded payload position along y"),
           ("z_l_ref", "m", "commanded payload altitude"))


def ports(n):
    outputs = [Port(name.format(i=i), "output", 0.0, unit, text.format(i=i), depends_on=())
               for i in range(1, n + 1) for name, unit, text in _PER_VEHICLE]
    outputs += [Port(name, "output", 0.0, unit, text, depends_on=()) for name, unit, text in _SHARED]
    return (parameter_ports(parameters(n)) + tuple(Port(nm, "input", 0.0, u, d) for nm, u, d in _PAYLOAD_PORTS)
            + tuple(Port(nm, "input", 0.0, u, d) for nm, u, d in _REFERENCE_PORTS) + tuple(outputs))


def coop_allocation_class(n):
    """The component class of the allocation for ``n`` vehicles (``CoopAllocation<n>``)."""
    declared = parameters(n)
    names = [[name.format(i=i) for name, _, _ in _PER_VEHICLE] for i in range(1, n + 1)]

    class CoopAllocation(Component):
        description = f"Payload controller and cable-force allocation for {n} vehicles (Lee, Sreenath, Kumar 2013)"
        PORTS = ports(n)
        N = n
        #: The FMU state (fmus/fmu_state.py): none; the commands are a
        #: function of the time, the parameters and the inputs alone.
        STATE = ()

        def __init__(self, **p):
            v = check_parameters(declared, p, "allocation parameter")
            if v["payload_model"] not in (POINT_MASS, RIGID_BODY):
                raise ModelInputError(f"payload_model must be 0 (point mass) or 1 (rigid body), got "
                                      f"{v['payload_model']!r}")
            if v["reference_mode"] not in (INTERNAL, INPUTS):
                raise ModelInputError(f"reference_mode must be 0 (internal) or 1 (inputs), got {v['reference_mode']!r}")
            rigid = v["payload_model"] == RIGID_BODY
            gains = dict(K_x=v["K_x"], K_v=v["K_v"], K_z=v["K_z"], K_vz=v["K_vz"],
                         K_R=tuple(v[f"K_R_{a}"] for a in "xyz"), K_Omega=tuple(v[f"K_Omega_{a}"] for a in "xyz"))
            r = [tuple(v[f"r_{a}_{i}"] for a in "xyz") for i in range(1, n + 1)]
            self.model = Allocation(v["m_l"], tuple(v[f"I_l_{a}{a}"] for a in "xyz") if rigid else None,
                                    r if rigid else None, [v[f"l_{i}"] for i in range(1, n + 1)], v["g"], v["alpha"],
                                    gains)
            self.mode, self.yaw_ref = v["reference_mode"], v["yaw_ref"]
            self.move = ShapedMove((v["x_start"], v["y_start"], v["z_start"]), (v["x_ref"], v["y_ref"], v["z_ref"]),
                                   v["t_move"], v["omega_ref"])

        def start(self, t, inputs):
            return self._outputs(t, inputs)

        def step(self, t, dt, inputs):
            return self._outputs(t + dt, inputs)

        def _outputs(self, t, inputs):
            s = [inputs[name] for name in PAYLOAD_INPUTS]
            X, V, W = s[0:3], s[3:6], s[9:12]
            R = rotation(*s[6:9])
            if self.mode == INTERNAL:
                Xd, Vd, Ad = self.move(t)
                psi = self.yaw_ref
            else:
                d = [inputs[name] for name in REFERENCE_INPUTS]
                Xd, Vd, Ad, psi = d[0:3], d[3:6], d[6:9], d[9]
            vehicles, a = self.model.commands(X, V, R, W, Xd, Vd, Ad, psi)
            out = {}
            for keys, (Xq, Vq, mu) in zip(names, vehicles):
                out.update(zip(keys, (*Xq, *Vq, *mu)))
            out["ax_l_d"], out["ay_l_d"], out["az_l_d"] = a
            out["x_l_ref"], out["y_l_ref"], out["z_l_ref"] = Xd
            return out

    CoopAllocation.__name__ = CoopAllocation.__qualname__ = f"CoopAllocation{n}"
    return CoopAllocation


CoopAllocation2 = coop_allocation_class(2)
CoopAllocation3 = coop_allocation_class(3)
CoopAllocation4 = coop_allocation_class(4)
