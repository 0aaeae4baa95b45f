"""QuadPayloadClosedLoop.fmu: the planar system's three FMUs in one
fmu-manipulation-toolbox container (cosim/container.py), against the
project's master in the container's order (Gauss-Seidel, see there)."""
import subprocess

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.cases import CASES
from cosim.container import CLOSED_LOOP_FMU, DEFAULT_CASE, ZERO_AT_INITIALIZATION, default_start_values
from cosim.master import Master
from cosim.system import PLANAR, STEP_SIZE
from helpers import C_SOURCES, GCC, compile_c, host_plan, parse_runs

#: What the container exposes: every parameter a case of the planar system sets, and the noise seed.
PARAMETERS = {f"{instance}.{name}" for case in CASES.values() if case.system == "planar"
              for instance, values in case.parameters.items() for name in values} | {"plant.noise_seed"}


@pytest.fixture(scope="module")
def closed_loop(fmu_dir):
    path = fmu_dir / CLOSED_LOOP_FMU
    assert path.is_file(), f"the build wrote no {CLOSED_LOOP_FMU}"
    return path


def flat(parameters):
    return {f"{instance}.{name}": value for instance, values in parameters.items() for name, value in values.items()}


def case_values(case, fmu_paths):
    """What a host sets to run ``case`` in the container: the case's
    parameters, and the embedded FMUs' own defaults for those of the
    container's default case (case 1, its start values) the case leaves."""
    values = {}
    for name in flat(CASES[DEFAULT_CASE].parameters):
        instance, variable = name.split(".")
        inner = {v.name: v for v in read_model_description(str(fmu_paths[instance])).modelVariables}
        values[name] = float(inner[variable].start)
    return {**values, **flat(CASES[case].parameters)}


def master_run(fmu_paths, case, zero_at_initialization):
    parameters = {instance: dict(values) for instance, values in CASES[case].parameters.items()}
    if zero_at_initialization:
        for instance, values in ZERO_AT_INITIALIZATION.items():
            parameters.setdefault(instance, {}).update(values)
    result = Master(fmu_paths, PLANAR.connections, PLANAR.order).run(CASES[case].stop_time, parameters)
    assert result.error is None, result.error
    return result


def test_the_closed_loop_fmu_passes_fmpy_validation(closed_loop):
    assert validate_fmu(str(closed_loop)) == []


def test_it_exposes_the_case_parameters_and_every_output(closed_loop, fmu_paths):
    md = read_model_description(str(closed_loop))
    variables = {v.name: v for v in md.modelVariables}
    parameters = {name for name, v in variables.items() if v.causality == "parameter"}
    assert parameters == PARAMETERS
    assert {"plant.phi_l_0", "trajectory.vx_cruise", "trajectory.t_hover", "plant.noise_seed"} <= parameters
    expected_outputs = []
    for instance in PLANAR.order:
        inner = {v.name: v for v in read_model_description(str(fmu_paths[instance])).modelVariables}
        expected_outputs += [(f"{instance}.{v.name}", v.type) for v in inner.values() if v.causality == "output"]
        for name in PARAMETERS:
            if name.startswith(instance + "."):
                v = inner[name.split(".", 1)[1]]
                # case 1's parameters start at its values (its default experiment), the others at the FMU's
                start = flat(CASES[DEFAULT_CASE].parameters).get(name, float(v.start))
                assert (variables[name].type, float(variables[name].start)) == (v.type, start), name
    assert default_start_values() == {"plant.phi_l_0": CASES["case1"].parameters["plant"]["phi_l_0"]}
    assert [(v.name, v.type) for v in md.modelVariables if v.causality == "output"] == expected_outputs


def test_its_variables_carry_the_embedded_units_and_it_lists_no_unbuilt_platform(closed_loop, fmu_paths):
    """Every exposed Real variable has its embedded variable's unit, each
    unit is defined, and the FMU holds Linux binaries only (pythonfmu's
    stock Windows library, without the contract layer, is left out)."""
    import zipfile

    md = read_model_description(str(closed_loop))
    defined = {u.name for u in md.unitDefinitions}
    checked = 0
    for v in md.modelVariables:
        if "." in v.name and v.type == "Real" and v.causality in ("parameter", "output"):
            instance, variable = v.name.split(".", 1)
            inner = {w.name: w for w in read_model_description(str(fmu_paths[instance])).modelVariables}
            assert v.unit == inner[variable].unit, v.name
            assert v.unit is None or v.unit in defined, v.name
            checked += v.unit is not None
    assert checked >= 25 and {"m", "rad", "N"} <= defined
    assert md.license == "MIT"
    platforms = {n.split("/")[-2] for n in zipfile.ZipFile(closed_loop).namelist() if "binaries/" in n}
    assert platforms == {"linux64"}
    for path in fmu_paths.values():
        assert not [n for n in zipfile.ZipFile(path).namelist() if n.startswith("binaries/win64/")], path


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_fmpy_runs_the_case_as_the_master_steps_gauss_seidel(closed_loop, fmu_paths, case):
    """Every output, the whole case: the master's Gauss-Seidel run with the
    plant's command inputs 0 at initialization, to 1e-9; the plain master
    from the first step on, to 1e-9 (at t = 0 only the plant's tension and
    slack flag, which use the command, differ).  The container steps its
    FMUs in the master's order at the master's 0.01 s, so the same
    floating-point operations come out: 1e-9 leaves room for nothing but
    rounding (measured: 0.0).  Case 1 is the container's default
    experiment, run as `fmpy simulate` runs it: no start value, no stop time,
    no step size."""
    if case == DEFAULT_CASE:
        experiment = read_model_description(str(closed_loop)).defaultExperiment
        assert (float(experiment.stopTime), float(experiment.stepSize)) == (CASES[case].stop_time, STEP_SIZE)
        res = simulate_fmu(str(closed_loop), output_interval=STEP_SIZE, logger=lambda *a: None)
    else:
        res = simulate_fmu(str(closed_loop), stop_time=CASES[case].stop_time, step_size=STEP_SIZE,
                           output_interval=STEP_SIZE, start_values=case_values(case, fmu_paths),
                           logger=lambda *a: None)
    like_container = master_run(fmu_paths, case, zero_at_initialization=True)
    plain = master_run(fmu_paths, case, zero_at_initialization=False)
    names = res.dtype.names[1:]
    assert set(names) == set(plain.columns[1:])
    assert len(res) == len(plain.data) == int(round(CASES[case].stop_time / STEP_SIZE)) + 1
    assert np.max(np.abs(res["time"] - plain.column("time"))) <= 1e-9
    differ_at_start = set()
    for name in names:
        got = res[name].astype(float)
        assert np.all(np.isfinite(got)), name
        assert np.max(np.abs(got - like_container.column(name))) <= 1e-9, name
        assert np.max(np.abs(got[1:] - plain.column(name)[1:])) <= 1e-9, name
        if abs(got[0] - plain.column(name)[0]) > 1e-9:
            differ_at_start.add(name)
    assert differ_at_start == {"plant.cable_tension", "plant.cable_slack"}
    # the case is the paper's: the swing released (case 1) or the cruise to 150 m (case 2)
    x_Q = res["plant.x_Q"]
    assert (abs(x_Q[-1]) <= 0.1) if case == "case1" else (abs(x_Q[-1] - 150.0) <= 0.2)


@pytest.mark.skipif(GCC is None, reason="gcc is not installed: the test compiles a C host")
def test_a_c_host_with_an_empty_environment_runs_both_cases(closed_loop, fmu_paths, tmp_path):
    """The project's C host (tests/data/c/host.c), no environment at all:
    case 1 twice and case 2 once in one process each, exit status 0, the
    master's numbers (as above) exactly."""
    host = compile_c(C_SOURCES / "host.c", tmp_path / "host")
    md = read_model_description(str(closed_loop))
    unzipdir = extract(str(closed_loop), unzipdir=str(tmp_path / "closed_loop"))
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    for case, runs in (("case1", 2), ("case2", 1)):
        steps = int(round(CASES[case].stop_time / STEP_SIZE))
        plan = tmp_path / f"{case}.plan"
        plan.write_text(host_plan("closed_loop", md, unzipdir, case_values(case, fmu_paths), [], [], runs=runs,
                                  steps=steps))
        done = subprocess.run([str(host), str(plan)], capture_output=True, text=True, env={}, timeout=600)
        assert done.returncode == 0, f"{case}: exit status {done.returncode}\n{done.stderr[-3000:]}"
        assert "Fatal" not in done.stderr and "undefined symbol" not in done.stderr
        reference = master_run(fmu_paths, case, zero_at_initialization=True)
        expected = np.column_stack([reference.column("time")] + [reference.column(n) for n in outputs])
        got = parse_runs(done.stdout)
        assert sorted(got) == list(range(1, runs + 1))
        for run in got.values():
            assert run.shape == expected.shape
            assert np.max(np.abs(run - expected)) <= 1e-9, case


def test_a_hosts_values_override_the_start_values_in_any_order_and_a_reset_restores_them(closed_loop, tmp_path):
    """The start values (case 1's ``plant.phi_l_0``) hold from instantiation
    and again after fmi2Reset, whether or not the host calls
    fmi2SetupExperiment; a value the host sets before or after
    fmi2SetupExperiment is the one the run starts from (fmusim sets its start
    values before that call, fmpy after it).  At t = 0 the plant's
    ``phi_l`` is ``phi_l_0`` (a closed form: the released payload), and a run
    after fmi2Reset gives a fresh instance's outputs to the bit."""
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(closed_loop))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    phi_l_0 = default_start_values()["plant.phi_l_0"]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(closed_loop), unzipdir=str(tmp_path / "loop")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="order")

    def run(setup=True, value=None, before_setup=True, steps=50):
        if value is not None and before_setup:
            slave.setReal([vr["plant.phi_l_0"]], [value])
        if setup:
            slave.setupExperiment(startTime=0.0)
        if value is not None and not before_setup:
            slave.setReal([vr["plant.phi_l_0"]], [value])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        at_start = slave.getReal([vr["plant.phi_l"]])[0]
        for k in range(steps):
            slave.doStep(k * STEP_SIZE, STEP_SIZE)
        return at_start, slave.getReal(outputs)

    slave.instantiate()
    try:
        fresh = run()
        assert fresh[0] == phi_l_0
        slave.reset()
        assert run(setup=False) == fresh
        for value, before_setup in ((0.0, True), (0.1, False)):
            slave.reset()
            assert run(value=value, before_setup=before_setup, steps=1)[0] == value
        slave.reset()
        assert run(setup=False, value=0.2, steps=1)[0] == 0.2
        slave.reset()
        assert run() == fresh
    finally:
        slave.freeInstance()


@pytest.mark.parametrize("name", ["plant.no_such_parameter", "plant.cable_model", "plant.x_Q"])
def test_a_start_value_for_no_real_parameter_is_refused_at_build_naming_it(closed_loop, tmp_path, name):
    """The contract layer's start values are Real parameters or inputs of the
    modelDescription: an unknown name, an Integer and an output are refused
    in one line naming the variable, before anything is compiled."""
    import zipfile

    from fmus.build import Contract, contract_table

    description = tmp_path / "modelDescription.xml"
    description.write_bytes(zipfile.ZipFile(closed_loop).read("modelDescription.xml"))
    with pytest.raises(SystemExit) as refused:
        contract_table(description, Contract(start_values=((name, 1.0),)))
    assert repr(name) in str(refused.value) and "\n" not in str(refused.value)
    table = contract_table(description, Contract(start_values=tuple(default_start_values().items())))
    assert "#define CONTRACT_N_START 1" in table
