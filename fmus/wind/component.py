"""The wind field as a component (:mod:`fmus.component`): mean wind plus Dryden turbulence."""
from ..component import STEP_SIZE, Component
from ..ports import Port, parameter_ports
from . import model
from ..fmu_state import Float, Floats, Generator

PORTS = parameter_ports(model.PARAMETERS) + (
    Port("wind_x", "output", 0.0, "m/s", "wind velocity along x", depends_on=()),
    Port("wind_y", "output", 0.0, "m/s", "wind velocity along y", depends_on=()),
    Port("wind_z", "output", 0.0, "m/s", "wind velocity along z (up)", depends_on=()),
)


class WindField(Component):
    description = "Wind: mean wind plus Dryden turbulence (MIL-F-8785C), exactly discretized, seeded"
    PORTS = PORTS
    #: The FMU state (fmus/fmu_state.py): the generator, the three Dryden
    #: filters' states and their matrices for the last step size.
    STATE = (Generator("field._normal"), Float("field.dt"),
             *(Float(f"field.filters.0.{n}") for n in ("x", "dt", "_phi", "_q")),
             Floats("field.filters.0.Phi", (1, 1)), Floats("field.filters.0.Q_d", (1, 1)),
             *(f for i in (1, 2) for f in (
                 *(Float(f"field.filters.{i}.{n}") for n in ("x1", "x2", "dt")), Floats(f"field.filters.{i}.Phi", (2, 2)),
                 Floats(f"field.filters.{i}.Q_d", (2, 2)), Floats(f"field.filters.{i}._chol", 3))))

    def __init__(self, **parameters):
        self.field = model.WindField(dt=STEP_SIZE, **parameters)

    def start(self, t, inputs):
        (s_u, s_v, s_w), (L_u, L_v, L_w) = self.field.intensities, self.field.scale_lengths
        self.note(f"Dryden turbulence: sigma_u, sigma_v, sigma_w = {s_u:.4g}, {s_v:.4g}, {s_w:.4g} m/s; "
                  f"L_u, L_v, L_w = {L_u:.4g}, {L_v:.4g}, {L_w:.4g} m")
        return self._outputs(self.field.start())

    def step(self, t, dt, inputs):
        return self._outputs(self.field.advance(dt))

    @staticmethod
    def _outputs(wind):
        return {"wind_x": wind[0], "wind_y": wind[1], "wind_z": wind[2]}
