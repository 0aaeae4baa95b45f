"""The built WindField FMU through fmpy: the pure model's numbers, reruns, bad parameters."""
import math
import re

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmus.wind.model import WindField
from helpers import FMI2_ERROR, Instance

#: every test here runs with the FMUs' logging on and off
pytestmark = pytest.mark.usefixtures("logging_on")

CASE5 = dict(mean_speed=5.0, mean_direction=math.pi, airspeed=8.0, turbulence_level=2, altitude=10.0, noise_seed=3)


@pytest.fixture
def wind(fmu_dir, tmp_path):
    instance = Instance(fmu_dir / "WindField.fmu", tmp_path)
    yield instance
    instance.close()


def _run(instance, n=300):
    instance.slave.exitInitializationMode()
    rows = [instance.get("wind_x", "wind_y", "wind_z")]
    for k in range(n):
        instance.slave.doStep(k * 0.01, 0.01)
        rows.append(instance.get("wind_x", "wind_y", "wind_z"))
    return np.array(rows)


def test_fmu_gives_the_pure_models_numbers_exactly(wind, logging_on):
    wind.set(**CASE5)
    rows = _run(wind)
    field = WindField(**CASE5)
    expected = np.array([field.start()] + [field.advance(0.01) for _ in range(300)])
    assert np.array_equal(rows, expected)
    # an information message: it reaches the host only with logging on
    assert any("Dryden turbulence: sigma_u" in m for _, m in wind.messages) == logging_on


def test_defaults_are_no_wind(wind):
    assert np.array_equal(_run(wind, 20), np.zeros((21, 3)))


@pytest.mark.parametrize("values, name, shown", [
    (dict(custom_turbulence=True, sigma_u=-0.5), "sigma_u", "-0.5"),
    (dict(custom_turbulence=True, sigma_w=-2.0), "sigma_w", "-2.0"),
    (dict(custom_turbulence=True, L_v=0.0), "L_v", "0.0"),
    (dict(mean_speed=-5.0), "mean_speed", "-5.0"),
    (dict(airspeed=0.0), "airspeed", "0.0"),
    (dict(turbulence_level=7), "turbulence_level", "7"),
    (dict(turbulence_level=1, altitude=400.0), "altitude", "400.0"),
    (dict(mean_direction=math.nan), "mean_direction", "nan"),
])
def test_bad_parameter_gives_fmi2Error_naming_it(wind, values, name, shown):
    wind.set(**values)
    with pytest.raises(FMICallException) as info:
        wind.slave.exitInitializationMode()
    assert info.value.status == FMI2_ERROR
    errors = [m for s, m in wind.messages if s == FMI2_ERROR]
    assert any(re.search(rf"\b{name} must be .*got {re.escape(shown)}\b", m) for m in errors), wind.messages
