"""The trajectory components (fmus/trajectory/, fmus/trajectory3d/) against
the closed form of their filter, derived here from its definition: the raw
command (a step, a ramp, the cruise as a ramp less a delayed ramp) through
``omega^3 / (s + omega)^3``, inverted from the Laplace domain by sympy."""
import functools
import math

import numpy as np
import pytest
import sympy
from fmpy import simulate_fmu

from fmus.checks import ModelInputError
from fmus.trajectory.component import ReferenceTrajectory
from fmus.trajectory3d.component import ReferenceTrajectory3D


@functools.lru_cache(maxsize=None)
def _responses():
    """The unit step's and the unit ramp's responses of w^3/(s+w)^3 and their
    first two derivatives, as numpy functions of (t, w), for t >= 0."""
    s, t, w = sympy.symbols("s t omega", positive=True)
    shaping = w ** 3 / (s + w) ** 3
    out = {}
    for name, raw in (("step", 1 / s), ("ramp", 1 / s ** 2)):
        y = sympy.inverse_laplace_transform(shaping * raw, s, t).subs(sympy.Heaviside(t), 1)
        y = sympy.simplify(y)
        out[name] = [sympy.lambdify((t, w), sympy.diff(y, t, k), "numpy") for k in range(3)]
    return out


def _response(name, t, w):
    """(value, rate, acceleration) of the step or ramp response at the times ``t`` (0 before 0)."""
    t = np.asarray(t, dtype=float)
    after = t > 0.0
    values = []
    for f in _responses()[name]:
        v = np.zeros_like(t)
        v[after] = np.broadcast_to(f(t[after], w), t[after].shape)
        values.append(v)
    return values


def _expected(t, start, target, vx_cruise, t_hover, w, t0=0.0):
    """Per axis (value, rate, acceleration): the shaped step from start to
    target, and along x the shaped cruise, ramp(t - t0) - ramp(t - t0 - t_hover)."""
    tau = np.asarray(t) - t0
    step = _response("step", tau, w)
    axes = []
    for i, (a, b) in enumerate(zip(start, target)):
        axis = [a + (b - a) * step[0], (b - a) * step[1], (b - a) * step[2]]
        if i == 0 and vx_cruise:
            r1, r2 = _response("ramp", tau, w), _response("ramp", tau - t_hover, w)
            axis = [axis[k] + vx_cruise * (r1[k] - r2[k]) for k in range(3)]
        axes.append(axis)
    return axes


def _component_run(cls, parameters, start_inputs, t0, times):
    component = cls(**parameters)
    rows = [component.start(t0, start_inputs)]
    for a, b in zip(times[:-1], times[1:]):
        rows.append(component.step(a, b - a, {name: math.nan for name in start_inputs}))  # read at start only
    return {name: np.array([r[name] for r in rows]) for name in rows[0]}


CASES = [  # (parameters, start position, t0)
    ({"x_ref": 2.0, "z_ref": -1.0, "omega_ref": 1.5}, (0.5, 0.2), 0.0),                     # shaped step
    ({"vx_cruise": 3.0, "t_hover": 1000.0, "omega_ref": 1.0}, (0.0, 0.0), 0.0),             # shaped ramp
    ({"vx_cruise": 3.0, "t_hover": 5.0, "omega_ref": 2.0, "x_ref": 1.0, "z_ref": 0.5}, (-0.3, 0.0), 0.25),  # cruise
]


@pytest.mark.parametrize("parameters, start, t0", CASES, ids=["step", "ramp", "cruise"])
def test_planar_trajectory_is_the_closed_form(parameters, start, t0):
    times = t0 + np.arange(0, 1501) * 0.01
    got = _component_run(ReferenceTrajectory, parameters, {"x_Q": start[0], "z_Q": start[1]}, t0, times)
    target = (parameters.get("x_ref", 0.0), parameters.get("z_ref", 0.0))
    (x, vx, ax), (z, vz, az) = _expected(times, start, target, parameters.get("vx_cruise", 0.0),
                                         parameters.get("t_hover", 0.0), parameters["omega_ref"], t0)
    for name, expected in (("x_d", x), ("vx_d", vx), ("ax_d", ax), ("z_d", z), ("vz_d", vz), ("az_d", az)):
        np.testing.assert_allclose(got[name], expected, rtol=1e-12, atol=1e-12, err_msg=name)


def test_spatial_trajectory_is_the_closed_form_on_each_axis_and_holds_the_yaw():
    parameters = {"x_ref": 1.0, "y_ref": -2.0, "z_ref": 0.5, "vx_cruise": 2.0, "t_hover": 4.0, "omega_ref": 1.2,
                  "psi_ref": 0.7}
    start = (0.1, 0.3, -0.2)
    times = np.arange(0, 1201) * 0.01
    got = _component_run(ReferenceTrajectory3D, parameters, dict(zip(("x_Q", "y_Q", "z_Q"), start)), 0.0, times)
    axes = _expected(times, start, (1.0, -2.0, 0.5), 2.0, 4.0, 1.2)
    for axis, names in zip(axes, (("x_d", "vx_d", "ax_d"), ("y_d", "vy_d", "ay_d"), ("z_d", "vz_d", "az_d"))):
        for name, expected in zip(names, axis):
            np.testing.assert_allclose(got[name], expected, rtol=1e-12, atol=1e-12, err_msg=name)
    assert np.all(got["psi_d"] == 0.7)


def test_the_fmu_is_the_closed_form(fmu_dir):
    """The built FMU, run alone by fmpy: the cruise case."""
    parameters, start, _ = CASES[2]
    result = simulate_fmu(str(fmu_dir / "ReferenceTrajectory.fmu"), stop_time=10.0, output_interval=0.01,
                          start_values={**parameters, "x_Q": start[0], "z_Q": start[1]},
                          output=["x_d", "vx_d", "ax_d", "z_d", "vz_d", "az_d"])
    (x, vx, ax), (z, vz, az) = _expected(result["time"], start, (1.0, 0.5), 3.0, 5.0, 2.0)
    assert len(result) == 1001
    for name, expected in (("x_d", x), ("vx_d", vx), ("ax_d", ax), ("z_d", z), ("vz_d", vz), ("az_d", az)):
        np.testing.assert_allclose(result[name], expected, rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_cruise_ends_at_the_hover_point_without_overshoot():
    """Case 2's command: 3 m/s until 50 s, then hover at 150 m; never past it."""
    times = np.arange(0, 12001) * 0.01
    got = _component_run(ReferenceTrajectory, {"vx_cruise": 3.0, "t_hover": 50.0}, {"x_Q": 0.0, "z_Q": 0.0}, 0.0,
                         times)
    assert np.max(got["x_d"]) <= 150.0 and got["x_d"][-1] == pytest.approx(150.0, abs=1e-6)
    assert np.all(np.diff(got["x_d"]) >= 0.0)


@pytest.mark.parametrize("name, value", [("omega_ref", 0.0), ("t_hover", -1.0), ("x_ref", math.nan)])
def test_bad_parameters_are_refused_by_name(name, value):
    with pytest.raises(ModelInputError, match=name):
        ReferenceTrajectory(**{name: value})


def test_a_non_finite_start_position_is_refused_by_name():
    with pytest.raises(ModelInputError, match="z_Q"):
        ReferenceTrajectory().start(0.0, {"x_Q": 0.0, "z_Q": math.inf})
