"""The component template (fmus/template/) builds, and its FMU is its model.

The reference is the lag's ODE integrated by scipy at a tight tolerance, not
the template's own formula."""
import math
import re

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

from fmus import build
from fmus.checks import ModelInputError
from fmus.template.model import FirstOrderLag

TAU, Y0, DT = 0.3, 1.5, 0.01


def inputs(t):
    return math.sin(3.0 * math.floor(t / DT + 1e-9) * DT)  # held over each step, as the master holds it


def test_the_template_model_is_the_lags_exact_discretization():
    lag = FirstOrderLag(tau=TAU, y_0=Y0)
    lag.start(0.0, inputs(0.0))
    ys = [Y0]
    for k in range(200):
        ys.append(lag.step(k * DT, DT, inputs(k * DT)))
    reference = [Y0]
    y = Y0
    for k in range(200):
        u = inputs(k * DT)
        y = solve_ivp(lambda t, y: (u - y) / TAU, (0.0, DT), [y], rtol=1e-12, atol=1e-14).y[0, -1]
        reference.append(y)
    assert np.max(np.abs(np.array(ys) - reference)) < 1e-11


@pytest.mark.parametrize("name, value", [("tau", 0.0), ("tau", math.nan), ("y_0", math.inf)])
def test_the_template_refuses_bad_parameters_by_name(name, value):
    with pytest.raises(ModelInputError, match=rf"^{name} must be (> 0|finite), got {re.escape(repr(value))}$"):
        FirstOrderLag(**{name: value})


def test_the_template_builds_into_an_fmu_that_equals_its_model(tmp_path):
    fmu = build.build_one("template", tmp_path, names=("FirstOrderLag", "quadpayload_template"))
    signal = np.array([(k * DT, math.sin(3.0 * k * DT)) for k in range(101)], dtype=[("time", float), ("u", float)])
    result = simulate_fmu(str(fmu), stop_time=1.0, output_interval=DT, start_values={"tau": TAU, "y_0": Y0},
                          input=signal, output=["y"])
    lag = FirstOrderLag(tau=TAU, y_0=Y0)
    expected = [lag.start(0.0, 0.0)] + [lag.step(k * DT, DT, math.sin(3.0 * k * DT)) for k in range(100)]
    np.testing.assert_allclose(result["y"], expected, rtol=0, atol=1e-14)
