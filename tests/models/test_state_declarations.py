"""Each component's declared FMU state (``STATE``, fmus/fmu_state.py) is its
whole state: a component rebuilt from its parameters, started, and given the
declared values of another one that has run is, leaf for leaf and bit for
bit, that other one (every float, integer, flag, list length and generator
word reachable from it), and steps on to the same outputs.

The runs are the systems of every case with every estimator over the pure
components (benchmarks/pure_models.py), and each component alone driven with waves
on every input (a plant's cable slack for a while), so that every mode the
declaration must cover is met: the cable slack and taut again, the caches of
a step size, the sensors' blocks of draws part used."""
import math

import pytest

from cosim.cases import CASES
from pure_models import run_system
from cosim.system import get_system
from fmus.fmu_state import Layout, capture, rebuild
from fmus.registry import COMPONENTS, component_class
from state_walk import differences, leaves

IDENTIFIERS = [identifier for identifier, _ in COMPONENTS.values()] + ["FirstOrderLag"]  # and the template
OBSERVED = (0, 1, 2, 57, 150, 277)  # the steps after which each component is rebuilt and compared


def recording(cls, seen):
    """``cls`` that keeps, outside the object, its parameters, its start time
    and its latest inputs (what the FMU adapter rebuilds a component from)."""
    def __init__(self, **parameters):
        seen[id(self)] = [dict(parameters), None, None]
        cls.__init__(self, **parameters)

    def start(self, t, inputs):
        seen[id(self)][1:] = [t, dict(inputs)]
        return cls.start(self, t, inputs)

    def step(self, t, dt, inputs):
        seen[id(self)][2] = dict(inputs)
        return cls.step(self, t, dt, inputs)
    return type(cls.__name__, (cls,), {"__init__": __init__, "start": start, "step": step})


def assert_rebuilt_is_same(cls, component, parameters, t0, inputs, where):
    layout = Layout(cls.__name__, cls.STATE)
    values = layout.parse(layout.pack(capture(component)))  # through the bytes, as a serialized state goes
    twin = rebuild(cls, parameters, t0, inputs, values)
    assert differences(leaves(component), leaves(twin)) == [], f"{cls.__name__} {where}"
    return twin


def case_runs():
    for name, case in CASES.items():
        system = get_system(case.system)
        for estimator in system.estimators:
            yield pytest.param(name, estimator, id=f"{name}-{estimator}")


@pytest.mark.parametrize("case, estimator", list(case_runs()))
def test_every_component_rebuilt_from_its_declared_state_is_the_same(case, estimator):
    system = get_system(CASES[case].system)
    seen, checked = {}, set()
    files = system.fmu_files(estimator=estimator)
    classes = {n: recording(component_class(f.rsplit("/", 1)[-1][:-4]), seen) for n, f in map(
        lambda item: (item[0], str(item[1])), files.items())}

    def observe(k, models):
        if k in OBSERVED:
            for name, model in models.items():
                parameters, t0, inputs = seen[id(model)]
                assert_rebuilt_is_same(type(model).__mro__[1], model, parameters, t0, inputs, f"{name} after step {k}")
                checked.add(name)

    run_system(system, 3.0, parameters=CASES[case].parameters, estimator=estimator, observe=observe, classes=classes)
    assert checked == set(files)


def waves(cls, k):
    """Every Real input its start plus a wave of its own; a plant's thrust
    pushes down for a while (the cable goes slack, then snaps taut)."""
    values = {}
    for i, port in enumerate(cls.ports("input")):
        if port.type == "Real":
            values[port.name] = port.start + (0.2 + 0.1 * abs(port.start)) * math.sin(0.37 * k + i)
        else:
            values[port.name] = port.start
    if cls.__name__.startswith("QuadPayloadPlant") and 15 <= k < 25:
        values["u1" if "u1" in values else "f_z"] = -5.0
    return values


#: What switches on the parts a default component leaves off (the mass
#: estimate, the EKF's swing-gain state), so that the alone runs meet them.
ALONE_PARAMETERS = {"PayloadController": {"tau_M": 0.5}, "PayloadController3D": {"tau_M": 0.5},
                    "CableAngleEKF": {"q_kappa": 0.1},
                    # the waves' torques (0.2 N m) would tip a 6e-4 kg m^2 quad of the four over within the run
                    # (the Euler angles' limit): quads 100 times as heavy to turn
                    "CoopPlant4": {f"I_{a}_{i}": 0.06 for a in ("xx", "yy", "zz") for i in range(1, 5)},
                    # its rotors' waves (0.2 N each, on 0.1075 m arms) tip a quad over as the box's torques do
                    "CoopPlant2Rotors": {f"I_{a}_{i}": 0.06 for a in ("xx", "yy", "zz") for i in (1, 2)}}


def class_of(identifier):
    if identifier == "FirstOrderLag":
        from fmus.template.component import FirstOrderLag
        return FirstOrderLag
    return component_class(identifier)


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_a_component_driven_alone_rebuilt_at_any_step_steps_on_the_same(identifier):
    cls = class_of(identifier)
    parameters = {**cls.defaults(), **ALONE_PARAMETERS.get(identifier, {})}
    component = cls(**parameters)
    start_inputs = waves(cls, 0)
    component.start(0.0, start_inputs)
    t, dt, k = 0.0, 0.01, 1
    while k < 150:
        if k % 7 == 3:
            twin = assert_rebuilt_is_same(cls, component, parameters, 0.0, waves(cls, k - 1), f"after {k} steps")
            for h in (dt, dt / 2, dt / 2, dt, dt / 4):  # both step on alike, another step size for a while (the caches)
                assert twin.step(t, h, waves(cls, k)) == component.step(t, h, waves(cls, k)), f"step {k}"
                t, k = t + h, k + 1
            assert twin.messages() == component.messages()
        else:
            component.step(t, dt, waves(cls, k))
            component.messages()
            t, k = t + dt, k + 1


def test_the_planar_plant_declaration_meets_a_slack_cable():
    """The slack mode is met by the alone run (so its rebuild covers it)."""
    cls = component_class("QuadPayloadPlant")
    component = cls(**cls.defaults())
    component.start(0.0, waves(cls, 0))
    modes = set()
    for k in range(1, 40):
        component.step(k * 0.01, 0.01, waves(cls, k))
        modes.add(component.motion.mode)
    assert modes == {0, 1}
