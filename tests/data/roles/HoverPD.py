"""A controller written from scratch with plain pythonfmu, with exactly the
ports the planar system must connect to a controller: the measurements in,
``u1`` and ``tau_y`` out.  It has none of the optional ports of the
controller's role (no commanded-trajectory inputs, no ``theta_d``): a PD
hover law about the origin with swing damping, and a PD pitch loop."""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

INPUTS = ("x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot")
M, G, I_YY = 1.5, 9.81, 0.02


class HoverPD(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.u1, self.tau_y = M * G, 0.0
        for name in ("u1", "tau_y"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self._command()

    def do_step(self, current_time, step_size):
        self._command()
        return True

    def _command(self):
        s, c = math.sin(self.phi_l), math.cos(self.phi_l)
        u_x = -1.0 * (self.x_Q + 0.5 * s) - 2.0 * (self.vx_Q + 0.5 * c * self.phi_l_dot)
        u_z = -4.0 * self.z_Q - 4.0 * self.vz_Q
        F_x, F_z = M * u_x, M * (G + u_z)
        theta_d = max(-0.5, min(0.5, math.atan2(F_x, F_z)))
        self.u1 = max(0.0, F_x * math.sin(self.theta) + F_z * math.cos(self.theta))
        self.tau_y = I_YY * (-100.0 * (self.theta - theta_d) - 20.0 * self.omega_y)
