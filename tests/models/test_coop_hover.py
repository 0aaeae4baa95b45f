"""The cooperative vehicles' attitude gains (fmus/coop_controller/model.py, ``k_R`` and ``k_Omega``), from the
closed loop's linearisation: N quads holding a payload in hover, the one-step map of the component classes (the
plant, the trajectory, the allocation and the N vehicle controllers, stepped as the fmpy master steps them over
0.01 s) differentiated by central differences about the settled hover, its eigenvalues ``lambda`` taken to
``s = ln(lambda) / 0.01 s``.

With the controller's default gains (a bandwidth of 40 rad/s, critically damped) every eigenvalue of every
cooperative case's hover, and of N = 1..6 on the plant's default payloads (rigid and point mass), has
``Re s <= -0.05 /s``.  At the former default of 12 rad/s the box of case 11 has a pair outside the unit circle
at about 1.75 Hz (the quads pitching in phase with the box): the reason one higher gain serves every N
(docs/coop.md, "The vehicles' attitude gains")."""
import cmath
import math

import numpy as np
import pytest

from cosim.cases import CASES, spread_start
from cosim.system import _coop_connections
from fmus.coop_allocation.component import coop_allocation_class
from fmus.coop_plant.component import coop_plant_class
from fmus.registry import component_class

DT = 0.01
#: Every eigenvalue's real part at most this (1/s): every mode decays at least as e^(-t / 20 s).
MARGIN = -0.05
#: The move's parameters, left out for a hover about where the payload starts.
_MOVE = ("x_ref", "y_ref", "z_ref", "t_move", "omega_ref")
POINT_MASS = 0


def _hover_map(n, parameters, settle=8.0):
    """``(phi, y0)``: the one-step map of the plant's state of the closed loop of ``n`` vehicles with the
    instances' ``parameters`` (by instance name), and the state after ``settle`` s of hover."""
    classes = {"plant": coop_plant_class(n), "trajectory": component_class("ReferenceTrajectory3D"),
               "allocation": coop_allocation_class(n),
               **{f"vehicle_{i}": component_class("CoopController") for i in range(1, n + 1)}}
    order = tuple(classes)  # the systems' stepping order: plant, trajectory, allocation, the vehicles
    connections = _coop_connections(n)
    models = {name: cls(**dict(cls.defaults(), **parameters.get(name, {}))) for name, cls in classes.items()}
    inputs = {name: cls.start_inputs() for name, cls in classes.items()}
    outputs = {}

    def feed(name):
        for source, target in connections:
            s, t = source.split("."), target.split(".")
            if t[0] == name and s[0] in outputs:
                inputs[name][t[1]] = outputs[s[0]][s[1]]
        return dict(inputs[name])

    for name in order:
        outputs[name] = models[name].start(0.0, feed(name))
    steps = round(settle / DT)
    for k in range(steps):
        for name in order:
            outputs[name] = models[name].step(k * DT, DT, feed(name))
    plant, t = models["plant"], steps * DT

    def phi(y):
        plant.motion.y, plant.motion.taut, plant.motion.armed = list(y), [True] * n, [False] * n
        outputs["plant"] = plant._outputs(t, [0.0] * n, [False] * n)
        for name in order[1:]:
            outputs[name] = models[name].step(t - DT, DT, feed(name))
        outputs["plant"] = plant.step(t, DT, feed("plant"))
        assert all(plant.motion.taut)
        return np.array(plant.motion.y)

    return phi, np.array(plant.motion.y)


def _exponents(n, parameters, eps=1e-7):
    """The closed loop's ``s = ln(lambda) / dt`` about the settled hover."""
    phi, y0 = _hover_map(n, parameters)
    assert np.max(np.abs(phi(y0) - y0)) < 1e-3  # settled: the hover is (nearly) a fixed point
    J = np.column_stack([(phi(y0 + eps * e) - phi(y0 - eps * e)) / (2 * eps) for e in np.eye(len(y0))])
    return np.log(np.linalg.eigvals(J).astype(complex)) / DT


def _case_hover(name, vehicle=None):
    """``(n, parameters)``: a cooperative case's instances' parameters without its move (a hover where the
    payload starts), the vehicles' replaced by ``vehicle`` if given."""
    case = CASES[name]
    n = int(case.system[len("coop"):])
    parameters = {k: {p: v for p, v in values.items() if p not in _MOVE} for k, values in case.parameters.items()}
    parameters["trajectory"] = {}
    if vehicle is not None:
        parameters.update({f"vehicle_{i}": dict(vehicle) for i in range(1, n + 1)})
    return n, parameters


def _default_hover(n, payload_model):
    alpha = math.radians(20.0)
    extra = {} if payload_model is None else {"payload_model": payload_model}
    return {"plant": dict(spread_start(n, alpha), **extra), "allocation": dict(alpha=alpha, reference_mode=1, **extra)}


COOP_CASES = [name for name, case in CASES.items() if case.system.startswith("coop")]


def test_every_cooperative_case_is_linearised_here():
    assert COOP_CASES == ["case8", "case9", "case10", "case11"]


@pytest.mark.parametrize("name", COOP_CASES)
def test_the_default_gains_make_every_cooperative_case_hover_stable(name):
    n, parameters = _case_hover(name)
    for i in range(1, n + 1):  # no case sets its own vehicle gains
        assert not {"k_R", "k_Omega"} & set(parameters.get(f"vehicle_{i}", {}))
    s = _exponents(n, parameters)
    assert np.max(s.real) <= MARGIN, s[np.argmax(s.real)]


@pytest.mark.parametrize("n, payload_model", [(1, POINT_MASS), (2, POINT_MASS), (3, POINT_MASS), (4, POINT_MASS),
                                              (5, POINT_MASS), (6, POINT_MASS), (5, None), (6, None)])
def test_the_default_gains_make_every_n_hover_stable(n, payload_model):
    """N = 1..6 on the plant's default payloads: point masses, and the rigid discs of N = 5 and 6 (for
    which RotorTM has no configuration); N = 2..4 rigid are the cases above."""
    s = _exponents(n, _default_hover(n, payload_model))
    assert np.max(s.real) <= MARGIN, s[np.argmax(s.real)]


def test_the_default_gains_are_critically_damped_at_40_rad_s():
    defaults = component_class("CoopController").defaults()
    assert defaults["k_R"] == pytest.approx(40.0 ** 2)
    assert defaults["k_Omega"] == pytest.approx(2.0 * math.sqrt(defaults["k_R"]))  # zeta = 1


def _least_stable_oscillation(s):
    """The oscillatory exponent (above 0.3 Hz) of largest real part, and its frequency in Hz."""
    z = max((z for z in s if abs(z.imag) / (2 * math.pi) > 0.3), key=lambda z: z.real)
    return z, abs(z.imag) / (2 * math.pi)


def test_twelve_rad_s_leaves_a_growing_mode_with_the_box():
    n, parameters = _case_hover("case11", {"k_R": 144.0, "k_Omega": 24.0})
    z, frequency = _least_stable_oscillation(_exponents(n, parameters))
    assert z.real > 1.0  # grows at more than 1 /s
    assert frequency == pytest.approx(1.75, abs=0.1)
