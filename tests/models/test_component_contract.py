"""Every component keeps the one contract of fmus/component.py: its ports
declared with units and meanings, its constructor taking exactly its
parameter ports, start() and step() returning exactly its outputs, and no
FMI in it (the FMUs are the generic adapter bound to these classes)."""
import inspect

import pytest

from fmus.component import Component
from fmus.ports import UNITS
from fmus.registry import COMPONENTS, component_class

IDENTIFIERS = [identifier for identifier, _ in COMPONENTS.values()] + ["FirstOrderLag"]


def _class(identifier):
    if identifier == "FirstOrderLag":
        from fmus.template.component import FirstOrderLag
        return FirstOrderLag
    return component_class(identifier)


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_the_component_declares_its_ports(identifier):
    cls = _class(identifier)
    assert issubclass(cls, Component) and cls.__name__ == identifier and cls.description
    names = [p.name for p in cls.PORTS]
    assert len(names) == len(set(names)), "a port declared twice"
    for port in cls.PORTS:
        assert port.causality in ("parameter", "input", "output"), port
        assert port.description, port
        if port.type == "Real":
            assert port.unit in UNITS, f"{port.name}: unit {port.unit!r} is not an SI unit of fmus/ports.py"
        if port.causality == "output":
            assert port.depends_on == (), port  # outputs change in start() and step() only


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_start_and_step_return_exactly_the_outputs(identifier):
    cls = _class(identifier)
    outputs = {p.name for p in cls.ports("output")}
    model = cls(**cls.defaults())
    inputs = cls.start_inputs()
    assert set(model.start(0.0, dict(inputs))) == outputs
    for k in range(3):
        assert set(model.step(k * 0.01, 0.01, dict(inputs))) == outputs


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_no_fmi_in_a_component(identifier):
    source = inspect.getsource(inspect.getmodule(_class(identifier)))
    assert "pythonfmu" not in source and "fmpy" not in source and "Fmi2" not in source


def test_every_fmu_adapter_is_the_generic_one_bound_to_its_component():
    """fmus/<name>/fmu.py holds no code of its own: one call of slave_of."""
    import importlib

    from fmus.fmi_slave import ComponentSlave

    for folder, (identifier, _) in COMPONENTS.items():
        slave = getattr(importlib.import_module(f"fmus.{folder}.fmu"), identifier)
        assert slave.__bases__ == (ComponentSlave,) and slave.COMPONENT is component_class(identifier)
        body = [line for line in inspect.getsource(importlib.import_module(f"fmus.{folder}.fmu")).splitlines()
                if line.strip() and not line.startswith(("from ", "import ", '"""', "#"))]
        assert body == [f"{identifier} = slave_of({identifier})"], body


def test_the_planar_plant_outputs_each_state_under_its_own_name():
    """Started from distinct initial values, each state output is its own
    initial value (the component writes its outputs out by name, in
    STATE_NAMES' order), the payload sits a cable length below the quad
    along the swing angle, and a noiseless sensor reads the swing angle."""
    import math

    from fmus.plant.model import STATE_NAMES

    cls = component_class("QuadPayloadPlant")
    initial = dict(zip(STATE_NAMES, (0.11, 0.22, 0.33, 0.044, 0.55, 0.66, 0.077, 0.088)))
    parameters = dict(cls.defaults(), phi_l_noise_std=0.0, **{f"{name}_0": value for name, value in initial.items()})
    outputs = cls(**parameters).start(0.0, cls.start_inputs())
    assert {name: outputs[name] for name in STATE_NAMES} == initial
    l, phi = parameters["l"], initial["phi_l"]
    assert (outputs["x_l"], outputs["z_l"], outputs["cable_distance"]) == (
        initial["x_Q"] - l * math.sin(phi), initial["z_Q"] - l * math.cos(phi), l)
    assert outputs["phi_l_meas"] == phi


def test_a_filter_component_keeps_the_start_and_step_a_subclass_writes():
    """A filter component's start/step read the declarations of the class
    they run on: a subclass that writes its own keeps them (and so do its
    subclasses), and one that only changes the declarations gets start/step
    for its own ports."""
    from fmus.component import FilterComponent

    cdkf = component_class("CableAngleCDKF")

    class Scaled(cdkf):
        def step(self, t, dt, inputs):
            outputs = super().step(t, dt, inputs)
            return dict(outputs, phi_l_hat=2.0 * outputs["phi_l_hat"])

    class ScaledAgain(Scaled):
        pass

    class Renamed(FilterComponent):
        PORTS = tuple(p for p in cdkf.PORTS if p.causality != "input") + tuple(
            p._replace(name="angle") for p in cdkf.PORTS if p.name == "phi_l_meas")
        MODEL, FILTER_INPUTS, output_values = cdkf.MODEL, ("angle",), staticmethod(cdkf.output_values)

    class Direct(FilterComponent):  # its own step over FilterComponent's, through super()
        PORTS, MODEL, FILTER_INPUTS, output_values = (cdkf.PORTS, cdkf.MODEL, cdkf.FILTER_INPUTS,
                                                      staticmethod(cdkf.output_values))

        def step(self, t, dt, inputs):
            outputs = super().step(t, dt, inputs)
            return dict(outputs, phi_l_hat=2.0 * outputs["phi_l_hat"])

    inputs = {"phi_l_meas": 0.2}
    reference = cdkf(**cdkf.defaults())
    reference.start(0.0, inputs)
    expected = reference.step(0.0, 0.01, inputs)
    for cls, scale in ((Scaled, 2.0), (ScaledAgain, 2.0), (Direct, 2.0)):
        model = cls(**cls.defaults())
        model.start(0.0, inputs)
        assert model.step(0.0, 0.01, inputs)["phi_l_hat"] == scale * expected["phi_l_hat"]
    renamed = Renamed(**Renamed.defaults())
    renamed.start(0.0, {"angle": 0.2})
    assert renamed.step(0.0, 0.01, {"angle": 0.2}) == expected


FILTERS = ["CableAngleCDKF", "CableAngleEKF", "CableAngleESO", "CableAngleEKF3D"]


@pytest.mark.parametrize("identifier", FILTERS)
def test_a_filter_components_own_start_and_step_are_its_declarations(identifier):
    """A filter component that writes start/step out for its ports (a dict
    display, the inputs by name) gives what FilterComponent's, read from
    FILTER_INPUTS and output_values, gives: the same outputs, to the bit,
    over a run of random inputs."""
    import struct

    import numpy as np

    from fmus.component import FilterComponent

    cls = component_class(identifier)
    assert issubclass(cls, FilterComponent)
    assert set(cls.FILTER_INPUTS) == {p.name for p in cls.ports("input")}
    own, generic = cls(**cls.defaults()), cls(**cls.defaults())
    r = np.random.default_rng(len(identifier))

    def inputs():
        return {name: float(14.7 + r.uniform(-2.0, 2.0)) if name == "u1" else float(r.uniform(-0.3, 0.3))
                for name in cls.FILTER_INPUTS}

    def packed(outputs):
        assert list(outputs) == list(cls.OUTPUT_NAMES)
        return struct.pack(f"{len(outputs)}d", *outputs.values())

    given = inputs()
    assert packed(own.start(0.0, dict(given))) == packed(FilterComponent.start(generic, 0.0, dict(given)))
    for k in range(50):
        given = inputs()
        assert (packed(own.step(0.01 * k, 0.01, dict(given)))
                == packed(FilterComponent.step(generic, 0.01 * k, 0.01, dict(given))))
