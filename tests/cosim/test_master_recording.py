"""What the master records, and how values of each FMI type cross its prebuilt calls."""
import subprocess
import sys

import numpy as np
import pytest

from cosim.cases import get_case
from cosim.master import ConfigurationError, Master
from cosim.system import PLANAR

SUBSET = ["plant.x_Q", "plant.phi_l", "plant.cable_slack", "estimator.phi_l_dot_hat", "trajectory.x_d"]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_recorded_subset_holds_exactly_the_numbers_of_a_full_run(fmu_paths, algorithm):
    """Outputs that are neither recorded nor connected are not read at all;
    that changes no number of those that are."""
    case = get_case("case2")
    full = Master(fmu_paths, PLANAR.connections, PLANAR.order, algorithm=algorithm).run(5.0, case.parameters)
    part = Master(fmu_paths, PLANAR.connections, PLANAR.order, algorithm=algorithm).run(5.0, case.parameters,
                                                                           record=list(reversed(SUBSET)))
    assert full.error is None and part.error is None
    assert part.columns == ["time"] + list(reversed(SUBSET))
    assert part.data.shape == (501, len(SUBSET) + 1)
    for name in part.columns:
        np.testing.assert_array_equal(part.column(name), full.column(name), err_msg=name)


def test_recording_nothing_but_time_and_an_unknown_name(fmu_paths):
    """record=[] keeps the time alone, through the master over the FMUs and
    over the pure components, observed or not (the runner's observing step)."""
    from cosim.runner import Runner

    case = get_case("case1")
    runner = Runner(fmu_paths, PLANAR.connections, PLANAR.order)
    for result in (Master(fmu_paths, PLANAR.connections, PLANAR.order).run(1.0, case.parameters, record=[]),
                   runner.run(1.0, case.parameters, record=[]),
                   runner.run(1.0, case.parameters, record=[], observe=lambda k, models: None)):
        assert result.error is None and result.columns == ["time"]
        np.testing.assert_array_equal(result.data[:, 0], np.arange(101) * 0.01)
    with pytest.raises(ConfigurationError, match="cannot record plant.nothing: not an output"):
        Master(fmu_paths, PLANAR.connections, PLANAR.order).run(1.0, record=["plant.x_Q", "plant.nothing"])


SOURCE = '''
from pythonfmu import Boolean, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Variability


class TypedSource(Fmi2Slave):
    """Outputs of every type, from the step count k: r = k h, i = k mod 7 - 3, b = k odd."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.r, self.i, self.b = 0.0, -3, False
        self.register_variable(Real("r", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        self.register_variable(Integer("i", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("b", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        k = round((current_time + step_size) / step_size)
        self.r, self.i, self.b = k * step_size, k % 7 - 3, k % 2 == 1
        return True


globals().setdefault("_dict_references", []).append(globals())
'''

SINK = '''
from pythonfmu import Boolean, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Variability


class TypedSink(Fmi2Slave):
    """Echoes its inputs of every type to outputs."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.r_in, self.i_in, self.b_in = 0.0, 0, False
        self.r_out, self.i_out, self.b_out = 0.0, 0, False
        for name, kind, variability in (("r", Real, Fmi2Variability.continuous),
                                        ("i", Integer, Fmi2Variability.discrete),
                                        ("b", Boolean, Fmi2Variability.discrete)):
            self.register_variable(kind(name + "_in", causality=Fmi2Causality.input, variability=variability))
            self.register_variable(kind(name + "_out", causality=Fmi2Causality.output, variability=variability))

    def exit_initialization_mode(self):
        self.do_step(0.0, 0.0)

    def do_step(self, current_time, step_size):
        self.r_out, self.i_out, self.b_out = self.r_in, self.i_in, self.b_in
        return True


globals().setdefault("_dict_references", []).append(globals())
'''


@pytest.fixture(scope="module")
def typed_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("typed")
    paths = {}
    for instance, name, text in (("source", "TypedSource", SOURCE), ("sink", "TypedSink", SINK)):
        script = out / f"{name}.py"
        script.write_text(text)
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out)],
                       check=True, capture_output=True, text=True)
        paths[instance] = out / f"{name}.fmu"
    return paths


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_real_integer_and_boolean_values_cross_unchanged(typed_fmus, algorithm):
    connections = [(f"source.{n}", f"sink.{n}_in") for n in ("r", "i", "b")]
    result = Master(typed_fmus, connections, ["source", "sink"], algorithm=algorithm).run(0.5)
    assert result.error is None, result.error
    k = np.arange(51)
    np.testing.assert_array_equal(result.column("source.r"), k * 0.01)
    np.testing.assert_array_equal(result.column("source.i"), k % 7 - 3)
    np.testing.assert_array_equal(result.column("source.b"), k % 2)
    # Gauss-Seidel: the sink sees the source's outputs of the same point;
    # Jacobi: those of the point before (and at t = 0 the start values,
    # which this source's first outputs equal).
    lag = 0 if algorithm == "gauss-seidel" else 1
    for n in ("r", "i", "b"):
        sent, echoed = result.column(f"source.{n}"), result.column(f"sink.{n}_out")
        np.testing.assert_array_equal(echoed[lag:], sent[:len(sent) - lag], err_msg=n)
        assert echoed[0] == sent[0]
