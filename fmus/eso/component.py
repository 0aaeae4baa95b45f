"""The swing-angle ESO as a component (:mod:`fmus.component`): the CDKF's ports."""
from ..component import FilterComponent
from ..ports import Port, parameter_ports
from . import model
from ..fmu_state import Float, Floats, Maybe

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("phi_l_meas", "input", 0.0, "rad", "measured swing angle"),
    Port("phi_l_hat", "output", 0.0, "rad", "estimated swing angle", depends_on=()),
    Port("phi_l_dot_hat", "output", 0.0, "rad/s", "estimated swing rate", depends_on=()),
    Port("phi_l_ddot_hat", "output", 0.0, "rad/s2", "estimated swing acceleration, -(g/l) phi_l_hat + d_hat", depends_on=()),
    Port("d_hat", "output", 0.0, "rad/s2", "estimated total disturbance on the swing acceleration", depends_on=()),
)


class CableAngleESO(FilterComponent):
    description = "Extended state observer of the payload swing angle, rate and disturbance"
    PORTS = PORTS
    MODEL = model.CableAngleESO
    #: The FMU state (fmus/fmu_state.py): the observer's state and the
    #: matrices cached for the last step size.
    STATE = (Floats("filter.x", 3, list), Maybe(Float("filter._dt")), Maybe(Floats("filter._Phi", (3, 3))),
             Maybe(Floats("filter._L", 3)))
    FILTER_INPUTS = ("phi_l_meas",)

    @staticmethod
    def output_values(o):
        phi_l_hat, phi_l_dot_hat, d_hat = o.x
        return phi_l_hat, phi_l_dot_hat, o.phi_l_ddot_hat, d_hat

    # FilterComponent's start and step, written out for these ports (see fmus/estimator/component.py)
    def start(self, t, inputs):
        o = self.filter
        o.start(t, inputs["phi_l_meas"])
        return self._outputs(o)

    def step(self, t, dt, inputs):
        o = self.filter
        o.advance(t, dt, inputs["phi_l_meas"])
        return self._outputs(o)

    @staticmethod
    def _outputs(o):
        phi_l_hat, phi_l_dot_hat, d_hat = o.x
        return {"phi_l_hat": phi_l_hat, "phi_l_dot_hat": phi_l_dot_hat, "phi_l_ddot_hat": o.phi_l_ddot_hat,
                "d_hat": d_hat}
