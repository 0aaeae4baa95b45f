"""Case 11's vehicles' attitude gains (cosim/cases.py, BOX_ATTITUDE_GAINS), from the closed loop's
linearisation: four quads holding RotorTM's box in hover, the one-step map of the component classes (the
plant, the trajectory, the allocation and the four vehicle controllers, stepped as the fmpy master steps
them) differentiated by central differences about the settled hover, and its eigenvalues.  With the
controller's default attitude gains (12 rad/s) a pair lies outside the unit circle, at about 1.75 Hz
(the quads pitching in phase with the box); with the case's (30 rad/s) every one lies inside."""
import cmath
import math

import numpy as np
import pytest

from cosim.cases import CASES
from cosim.cases import BOX_ATTITUDE_GAINS
from cosim.system import get_system
from fmus.registry import component_class

DT = 0.01


def _hover_map(vehicle_gains, settle=8.0):
    """``(phi, y0)``: the closed loop's one-step map of the plant's state and the state after ``settle`` s
    of hover (case 11's parameters without its move; the cables taut throughout)."""
    case = CASES["case11"]
    system = get_system(case.system)
    classes = {name: component_class(file[:-len(".fmu")]) for name, file in system.fmus.items()}
    parameters = {name: dict(case.parameters.get(name, {})) for name in classes}
    parameters["trajectory"] = {}  # hover where the payload starts
    for name in classes:
        if name.startswith("vehicle_"):
            parameters[name] = dict(vehicle_gains)
    models = {name: cls(**dict(cls.defaults(), **parameters[name])) for name, cls in classes.items()}
    inputs = {name: cls.start_inputs() for name, cls in classes.items()}
    outputs = {}

    def feed(name):
        for source, target in system.connections:
            s, t = source.split("."), target.split(".")
            if t[0] == name and s[0] in outputs:
                inputs[name][t[1]] = outputs[s[0]][s[1]]
        return dict(inputs[name])

    for name in system.order:
        outputs[name] = models[name].start(0.0, feed(name))
    steps = round(settle / DT)
    for k in range(steps):
        for name in system.order:
            outputs[name] = models[name].step(k * DT, DT, feed(name))
    plant, t, n = models["plant"], steps * DT, models["plant"].N

    def phi(y):
        plant.motion.y, plant.motion.taut, plant.motion.armed = list(y), [True] * n, [False] * n
        outputs["plant"] = plant._outputs(t, [0.0] * n, [False] * n)
        for name in system.order[1:]:
            outputs[name] = models[name].step(t - DT, DT, feed(name))
        outputs["plant"] = plant.step(t, DT, feed("plant"))
        assert all(plant.motion.taut)
        return np.array(plant.motion.y)

    return phi, np.array(plant.motion.y)


def _eigenvalues(vehicle_gains, eps=1e-7):
    phi, y0 = _hover_map(vehicle_gains)
    assert np.max(np.abs(phi(y0) - y0)) < 1e-3  # settled: the hover is (nearly) a fixed point
    J = np.column_stack([(phi(y0 + eps * e) - phi(y0 - eps * e)) / (2 * eps) for e in np.eye(len(y0))])
    return np.linalg.eigvals(J)


def _least_stable_oscillation(lam):
    """``(|lambda|, frequency in Hz)`` of the oscillatory eigenvalue (above 0.3 Hz) of largest modulus."""
    osc = [z for z in lam if abs(cmath.phase(z)) / (2 * math.pi * DT) > 0.3]
    z = max(osc, key=abs)
    return abs(z), abs(cmath.phase(z)) / (2 * math.pi * DT)


def test_the_default_attitude_gains_leave_a_growing_mode_with_the_box():
    defaults = {name: component_class("CoopController").defaults()[name] for name in BOX_ATTITUDE_GAINS}
    modulus, frequency = _least_stable_oscillation(_eigenvalues(defaults))
    assert modulus > 1.01  # grows at more than 1 /s
    assert frequency == pytest.approx(1.75, abs=0.1)


def test_the_case_attitude_gains_make_the_hover_stable():
    assert BOX_ATTITUDE_GAINS["k_Omega"] == pytest.approx(2.0 * math.sqrt(BOX_ATTITUDE_GAINS["k_R"]))  # zeta = 1
    lam = _eigenvalues(BOX_ATTITUDE_GAINS)
    modulus, _ = _least_stable_oscillation(lam)
    assert modulus < math.exp(-1.0 * DT)  # every oscillation decays faster than e^(-t / 1 s)
    assert np.max(np.abs(lam)) < 1.0  # and nothing grows
