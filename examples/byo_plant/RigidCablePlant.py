"""A plant for the planar quadcopter with a payload on a rigid cable, written
with plain pythonfmu: its own equations of motion (rod_equations.py, derived
from the Lagrangian by derive.py) and its own RK4 integrator.

It has the ports the planar system wires to a plant: inputs ``u1``,
``tau_y``; outputs the state ``x_Q, z_Q, phi_l, theta, vx_Q, vz_Q,
phi_l_dot, omega_y`` and the measured swing ``phi_l_meas``; parameters the
masses, the cable length, gravity, the inertias, the initial state
(``<state>_0``) and the sensor's noise.  It has no drag and no slack cable.

Build it with ``python build.py`` (derives rod_equations.py and runs
``pythonfmu build``) and swap it in with
``python cosim/run.py case1 --swap plant=RigidCablePlant.fmu``.

Each communication step integrates the state with the inputs held, by the
classical fourth-order Runge-Kutta method in ``substeps`` equal substeps.
The sensor: ``phi_l_meas = phi_l + v``, ``v`` drawn from a normal
distribution of standard deviation ``phi_l_noise_std`` by numpy's default
generator seeded with ``noise_seed``, once at each communication point.
"""
import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from rod_equations import derivative

STATE = ("x_Q", "z_Q", "phi_l", "theta", "vx_Q", "vz_Q", "phi_l_dot", "omega_y")
#: name, start value, rule, meaning
PHYSICAL = (
    ("m_Q", 1.0, "> 0", "quadcopter mass (kg)"),
    ("m_l", 0.5, "> 0", "payload mass (kg)"),
    ("l", 0.75, "> 0", "cable length (m)"),
    ("g", 9.81, "> 0", "gravitational acceleration (m/s2)"),
    ("I_yy", 0.02, "> 0", "quad pitch inertia (kg m2)"),
    ("I_l", 0.0, ">= 0", "payload inertia beyond the point mass's m_l l^2 (kg m2)"),
    ("phi_l_noise_std", 0.1, ">= 0", "standard deviation of the swing sensor's noise (rad)"),
)


class RigidCablePlant(Fmi2Slave):
    author = "quadpayload-fmi examples"
    description = "Planar quadcopter with a payload on a rigid cable (own Lagrange equations, RK4)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name, start, _, meaning in PHYSICAL:
            setattr(self, name, start)
            self.register_variable(Real(name, start=start, description=meaning, **fixed))
        for name in STATE:
            setattr(self, f"{name}_0", 0.0)
            self.register_variable(Real(f"{name}_0", start=0.0, description=f"initial {name}", **fixed))
        self.noise_seed, self.substeps = 0, 8
        self.register_variable(Integer("noise_seed", start=0, description="seed of the sensor noise", **fixed))
        self.register_variable(Integer("substeps", start=8, description="RK4 substeps per communication step",
                                       **fixed))
        self.u1, self.tau_y = (self.m_Q + self.m_l) * self.g, 0.0
        self.register_variable(Real("u1", start=self.u1, causality=Fmi2Causality.input,
                                    description="total thrust along the body axis (N)"))
        self.register_variable(Real("tau_y", start=0.0, causality=Fmi2Causality.input,
                                    description="pitch torque (N m)"))
        for name in STATE + ("phi_l_meas", "x_l", "z_l"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self.state = (0.0,) * len(STATE)
        self.noise = None

    def exit_initialization_mode(self):
        for name, _, rule, _ in PHYSICAL:
            value = getattr(self, name)
            if not (math.isfinite(value) and (value > 0 if rule == "> 0" else value >= 0)):
                self.refuse(f"parameter {name} must be {rule}, got {value!r}")
        if self.substeps < 1:
            self.refuse(f"parameter substeps must be >= 1, got {self.substeps!r}")
        if self.noise_seed < 0:
            self.refuse(f"parameter noise_seed must be >= 0, got {self.noise_seed!r}")
        self.state = tuple(float(getattr(self, f"{name}_0")) for name in STATE)
        if not all(map(math.isfinite, self.state)):
            self.refuse(f"the initial state must be finite, got {dict(zip(STATE, self.state))}")
        self.noise = np.random.default_rng(self.noise_seed)
        self._publish()

    def do_step(self, current_time, step_size):
        if not step_size > 0:
            self.refuse(f"the step size must be > 0, got {step_size!r}")
        u1, tau_y = float(self.u1), float(self.tau_y)
        if not (math.isfinite(u1) and math.isfinite(tau_y)):
            self.refuse(f"inputs u1 and tau_y must be finite, got {u1!r} and {tau_y!r}")
        p = (self.m_Q, self.m_l, self.l, self.g, self.I_yy, self.I_l)

        def f(y):
            return derivative(y, u1, tau_y, *p)

        h = step_size / self.substeps
        y = self.state
        for _ in range(self.substeps):
            k1 = f(y)
            k2 = f([a + 0.5 * h * b for a, b in zip(y, k1)])
            k3 = f([a + 0.5 * h * b for a, b in zip(y, k2)])
            k4 = f([a + h * b for a, b in zip(y, k3)])
            y = tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4))
        if not all(map(math.isfinite, y)):
            self.refuse(f"t = {current_time + step_size:.6g} s: the state is no longer finite")
        self.state = y
        self._publish()
        return True

    def _publish(self):
        for name, value in zip(STATE, self.state):
            setattr(self, name, value)
        noise = self.noise.normal(0.0, self.phi_l_noise_std) if self.phi_l_noise_std > 0 else 0.0
        self.phi_l_meas = self.phi_l + noise
        self.x_l = self.x_Q - self.l * math.sin(self.phi_l)
        self.z_l = self.z_Q - self.l * math.cos(self.phi_l)

    def refuse(self, message):
        """Log ``message`` as an error and raise it: the host shows the log, and
        pythonfmu turns the exception into the call's error status."""
        self.log(message, Fmi2Status.error)
        raise ValueError(message)
