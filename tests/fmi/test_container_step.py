"""The closed loop's container (cosim/container.py) refuses a communication
step longer than ``cosim.container.MAX_STEP`` with fmi2Error, at once
(fmi2DoStep(0, 1e300) would otherwise never return), and takes one that
long."""
import time

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from cosim.container import CLOSED_LOOP_FMU, MAX_STEP
from test_state_security import FMU2Logged


@pytest.fixture(scope="module")
def container(fmu_dir, tmp_path_factory):
    path = fmu_dir / CLOSED_LOOP_FMU
    if not path.exists():
        pytest.skip("the closed loop is not built (fmu-manipulation-toolbox missing)")
    md = read_model_description(str(path))
    return md, extract(str(path), unzipdir=str(tmp_path_factory.mktemp("container")))


def started(md, unzipped):
    slave = FMU2Logged(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="loop")
    slave.instantiate(loggingOn=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave


@pytest.mark.parametrize("h", [1e300, 1e6, MAX_STEP * 1.001])
def test_a_step_beyond_the_bound_is_refused_at_once(container, h):
    md, unzipped = container
    slave = started(md, unzipped)
    try:
        begin = time.perf_counter()
        with pytest.raises(FMICallException) as refused:
            slave.doStep(0.0, h)
        assert time.perf_counter() - begin < 1.0
        assert refused.value.status == 3  # fmi2Error
        assert f"is longer than the largest step this FMU takes, {MAX_STEP:g} s" in slave.messages[-1]
    finally:
        slave.freeInstance()


def test_a_step_of_the_bound_is_taken(container):
    md, unzipped = container
    slave = started(md, unzipped)
    try:
        slave.doStep(0.0, MAX_STEP)
        x = next(v.valueReference for v in md.modelVariables if v.name == "plant.x_Q")
        assert slave.getReal([x])[0] != 0.0  # the loop flew 100 s
    finally:
        slave.freeInstance()
