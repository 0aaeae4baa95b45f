"""Case 8 (two quads carry a bar) through the built FMUs and the fmpy master:
its bounds, its figures, and the same run over the component classes wired
by the system's own connections (no FMI) to the bit."""
import numpy as np
import pytest

from cosim.cases import CASES
from cosim.system import COOP2
from fmus.registry import component_class
from helpers import assert_meets_case, csv_columns, run_case

IDENTIFIER = {"CoopPlant2.fmu": "CoopPlant2", "CoopAllocation2.fmu": "CoopAllocation2",
              "CoopController.fmu": "CoopController"}


@pytest.fixture(scope="module")
def case8(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("case8")
    run_case("case8", fmu_dir=fmu_dir, out=out)
    return out


def _over_the_components(case, stop_time, dt=0.01):
    """The system stepped as the Gauss-Seidel master steps it, over the
    component classes: each instance in order, its inputs from the
    connections' sources as they stand (already stepped, or still at t_k)."""
    system = COOP2
    instances = {name: component_class(IDENTIFIER[file]) for name, file in system.fmus.items()}
    models = {name: cls(**dict(cls.defaults(), **case.parameters.get(name, {}))) for name, cls in instances.items()}
    inputs = {name: cls.start_inputs() for name, cls in instances.items()}
    outputs = {}

    def feed(name):
        for source, target in system.connections:
            s, t = source.split("."), target.split(".")
            if t[0] == name and s[0] in outputs:
                inputs[name][t[1]] = outputs[s[0]][s[1]]
        return dict(inputs[name])

    for name in system.order:
        outputs[name] = models[name].start(0.0, feed(name))
    rows = [dict(outputs["plant"])]
    for k in range(round(stop_time / dt)):
        for name in system.order:
            outputs[name] = models[name].step(k * dt, dt, feed(name))
        rows.append(dict(outputs["plant"]))
    return rows


def test_case8_meets_its_bounds(case8):
    c = csv_columns(case8 / "case8.csv")
    assert c["time"][-1] == pytest.approx(CASES["case8"].stop_time)
    assert_meets_case("case8", c)
    assert c["plant.x_l"][-1] == pytest.approx(3.0, abs=0.02)
    assert (case8 / "case8.png").stat().st_size > 0 and (case8 / "case8_path.png").stat().st_size > 0


def test_case8_through_fmi_is_the_components_run_to_the_bit(case8):
    c = csv_columns(case8 / "case8.csv")
    rows = _over_the_components(CASES["case8"], 2.0)
    for name in ("x_l", "z_l", "pitch_l", "x_Q_1", "z_Q_2", "phi_1", "cable_tension_2"):
        ours = np.array([row[name] for row in rows])
        assert np.array_equal(c[f"plant.{name}"][:len(ours)], ours), name
