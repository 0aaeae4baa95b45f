"""The spatial plant's FMU: the planar cases through the planar controller
and estimator, its rotor mode, and its errors."""
import math
import re

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosim.cases import CASES
from cosim.master import Master
from cosim.system import PLANAR
from helpers import FMI2_ERROR, FMI2_WARNING, Instance

#: every test here runs with the FMUs' logging on and off
pytestmark = pytest.mark.usefixtures("logging_on")


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_3d_plant_in_the_plane_gives_the_planar_results(fmu_paths, fmu_dir, case):
    """Same controller, estimator and wiring; the 3D plant restricted to the
    plane by zero roll and yaw torques: every shared column within 1e-9 over 10 s."""
    parameters = CASES[case].parameters
    planar = Master(fmu_paths, PLANAR.connections, PLANAR.order).run(10.0, parameters)
    spatial = Master(dict(fmu_paths, plant=fmu_dir / PLANAR.plants["3d"].fmus["plant"]), PLANAR.connections, PLANAR.order).run(10.0, parameters)
    assert planar.error is None and spatial.error is None
    shared = [c for c in planar.columns if c in spatial.columns]
    assert len(shared) >= 20 and "plant.phi_l_meas" in shared and "plant.omega_y" in shared
    worst = max(float(np.max(np.abs(planar.column(c) - spatial.column(c)))) for c in shared)
    assert worst <= 1e-9
    for name in ("plant.y_Q", "plant.theta_l", "plant.phi", "plant.psi"):
        assert np.all(spatial.column(name) == 0.0)


@pytest.fixture
def plant3d(fmu_dir, tmp_path):
    instance = Instance(fmu_dir / PLANAR.plants["3d"].fmus["plant"], tmp_path)
    yield instance
    instance.close()


def test_rotor_mode_mixes_and_reports_saturation(plant3d, logging_on):
    """Equal rotor thrusts summing to the hover thrust hold the quad still;
    a command beyond f_max is clipped, flagged and logged once."""
    hover = 1.5 * 9.81 / 4
    plant3d.set(input_mode=1, phi_l_noise_std=0.0, theta_l_noise_std=0.0, f_max=8.0)
    plant3d.slave.exitInitializationMode()
    saturated_vr = plant3d.vr["rotor_saturated"]
    for k in range(100):
        plant3d.set(f_1=hover, f_2=hover, f_3=hover, f_4=hover)
        plant3d.slave.doStep(k * 0.01, 0.01)
    assert np.max(np.abs(plant3d.get("x_Q", "y_Q", "z_Q", "phi", "theta", "psi"))) < 1e-12
    assert not plant3d.slave.getBoolean([saturated_vr])[0]
    flags = []
    for k in range(100, 110):
        plant3d.set(f_1=20.0, f_2=hover, f_3=hover, f_4=hover)  # rotor 1 beyond f_max
        plant3d.slave.doStep(k * 0.01, 0.01)
        flags.append(plant3d.slave.getBoolean([saturated_vr])[0])
    assert all(flags)
    warnings = [m for s, m in plant3d.messages if s == FMI2_WARNING and "clipped" in m]
    assert len(warnings) == (1 if logging_on else 0)
    # f_1 = 8 N > the others: tau_y = L (f_3 - f_1) < 0 pitches the quad nose down
    assert plant3d.get("theta")[0] < 0.0


def test_euler_singularity_is_an_error_not_nans(plant3d):
    """A steady pitch torque drives theta towards 90 deg: the FMU stops with
    fmi2Error and says why, and its outputs are NaN, not wrong numbers."""
    plant3d.set(phi_l_noise_std=0.0, theta_l_noise_std=0.0)
    plant3d.slave.exitInitializationMode()
    plant3d.set(tau_y=0.05)
    with pytest.raises(FMICallException) as info:
        for k in range(1000):
            plant3d.slave.doStep(k * 0.01, 0.01)
    assert info.value.status == FMI2_ERROR
    errors = [m for s, m in plant3d.messages if s == FMI2_ERROR]
    assert any(re.search(r"(?<!\w)theta = \S+ rad .*\|theta\| must stay below 85 deg", m) for m in errors), errors
    assert math.isnan(plant3d.get("theta")[0])
