"""The FMUs with tools that do not run Python: a C FMU in the estimator's
place, and C hosts that load our Python FMUs.

The C sources are in tests/data/c/ and are compiled with gcc at test time:

- ``AlphaBetaObserver.c``: a fixed-gain alpha-beta observer with the
  estimator's ports, an FMU with no Python in it, swapped in for the CDKF;
- ``host.c``: one FMU, instantiated, initialized, stepped (300 times here,
  for each FMU of the build) and freed, twice in one process, then ``exit(0)``;
- ``cosim_host.c``: plant, estimator and controller in one process, stepped
  as cosim/master.py steps them (Gauss-Seidel), twice, then ``exit(0)``.

The hosts run with an empty environment (no LD_PRELOAD, no PYTHONPATH, no
``--libpython``): our FMUs find a libpython and numpy themselves (the status
shim and fmus/build_python.py; see the README, "Tools that do not run
Python").
"""
import ctypes.util
import json
import math
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmus.build import COMPONENTS
from cosim.cases import CASES
from cosim.loading import extracted as _extracted
from cosim.master import Master
from cosim.results import read_csv
from cosim.system import PLANAR, STEP_SIZE
from fmus.plant.model import PlanarPlant
from helpers import C_SOURCES, GCC, RUN, compile_c, host_plan, parse_runs, real_outputs

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(GCC is None, reason="gcc is not installed: these tests compile C hosts and a C FMU")


# -- building -----------------------------------------------------------------------------




def find_libpython():
    """The shared libpython of the running interpreter (in a venv: of the
    installation the venv was made from)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    names = [sysconfig.get_config_var(n) for n in ("INSTSONAME", "LDLIBRARY")]
    candidates = [Path(libdir, n) for n in names if n and ".so" in n]  # LDLIBRARY is a .a in a static build
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    found = ctypes.util.find_library(f"python{sys.version_info[0]}.{sys.version_info[1]}")
    assert found, (f"no shared libpython found ({', '.join(map(str, candidates))} missing): this Python was "
                   "built without --enable-shared, and a C host cannot run a pythonfmu FMU with it")
    return Path(found)


#: What a C host process gets in its environment: nothing (as under ``env -i``).
EMPTY_ENVIRONMENT = {}


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    where = tmp_path_factory.mktemp("native")
    return {
        "host": compile_c(C_SOURCES / "host.c", where / "host"),
        "cosim_host": compile_c(C_SOURCES / "cosim_host.c", where / "cosim_host"),
        "observer_so": compile_c(C_SOURCES / "AlphaBetaObserver.c", where / "AlphaBetaObserver.so", shared=True),
        "where": where,
    }


# -- the alpha-beta observer FMU ------------------------------------------------------------

ALPHA_BETA_GUID = "{4d1f6c1e-8a51-4e44-9b0c-a1fa7be7a0b5}"  # as in AlphaBetaObserver.c
ALPHA, BETA = 0.3, 0.05
UNIT_DEFINITIONS = {"rad": 'rad="1"', "rad/s": 'rad="1" s="-1"', "deg": 'rad="1" factor="0.017453292519943295"'}
#: name, value reference, causality, unit, start, description
ALPHA_BETA_VARIABLES = [
    ("alpha", 0, "parameter", None, ALPHA, "gain of the angle residual on the angle estimate"),
    ("beta", 1, "parameter", None, BETA, "gain of the angle residual on the rate estimate (times 1/h)"),
    ("phi_l_meas", 2, "input", "rad", 0.0, "measured swing angle"),
    ("phi_l_hat", 3, "output", "rad", None, "estimated swing angle"),
    ("phi_l_dot_hat", 4, "output", "rad/s", None, "estimated swing rate"),
]


def alpha_beta_model_description(variables=ALPHA_BETA_VARIABLES):
    """modelDescription.xml of the observer for a list of variables."""
    rows, index = [], {}
    for i, (name, vr, causality, unit, start, description) in enumerate(variables, start=1):
        index[name] = i
        variability = "fixed" if causality == "parameter" else "continuous"
        attributes = "".join([f' unit="{unit}"' if unit else "", f' start="{start!r}"' if start is not None else ""])
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" description={quoteattr(description)} '
                    f'causality="{causality}" variability="{variability}">\n      <Real{attributes}/>\n'
                    f'    </ScalarVariable>')
    inputs = " ".join(str(index[n]) for n, _, c, *_ in variables if c == "input")
    outputs = [(n, index[n]) for n, _, c, *_ in variables if c == "output"]
    units = sorted({v[3] for v in variables if v[3]})
    unit_xml = "\n".join(f'    <Unit name="{u}"><BaseUnit {UNIT_DEFINITIONS[u]}/></Unit>' for u in units)
    structure_outputs = "\n".join(f'      <Unknown index="{i}" dependencies="{inputs}"/>' for _, i in outputs)
    initial = "\n".join(f'      <Unknown index="{i}" dependencies="{inputs if n == "phi_l_hat" else ""}"/>'
                        for n, i in outputs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="AlphaBetaObserver" guid="{ALPHA_BETA_GUID}"
    description="Fixed-gain alpha-beta observer of the payload swing angle and rate (C, no Python)"
    generationTool="tests/fmi/test_native.py" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="AlphaBetaObserver" needsExecutionTool="false"
      canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
      canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"
      canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <UnitDefinitions>
{unit_xml}
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stepSize="{STEP_SIZE!r}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{structure_outputs}
    </Outputs>
    <InitialUnknowns>
{initial}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def write_alpha_beta_fmu(path, binary, model_description):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as fmu:
        fmu.writestr("modelDescription.xml", model_description)
        fmu.write(binary, "binaries/linux64/AlphaBetaObserver.so")
    return path


@pytest.fixture(scope="module")
def alpha_beta_fmu(native):
    return write_alpha_beta_fmu(native["where"] / "AlphaBetaObserver.fmu", native["observer_so"],
                                alpha_beta_model_description())


def alpha_beta(measurements, alpha, beta, h):
    """The observer in Python: the first measurement starts it, each later one
    is that of the end of the step."""
    x, v = float(measurements[0]), 0.0
    xs, vs = [x], [v]
    for y in measurements[1:]:
        x = x + v * h
        r = float(y) - x
        x = x + alpha * r
        v = v + (beta / h) * r
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


def run_cli(*args):
    return subprocess.run([*RUN, *map(str, args)], capture_output=True, text=True)


def test_alpha_beta_fmu_passes_fmpy_validation(alpha_beta_fmu):
    assert validate_fmu(str(alpha_beta_fmu)) == []


def test_a_c_fmu_takes_the_estimators_place(fmu_paths, alpha_beta_fmu):
    """The master runs case 1 with the C observer as the estimator, and the
    observer's outputs are the filter run on the plant's recorded measurement."""
    fmus = dict(fmu_paths, estimator=alpha_beta_fmu)
    result = Master(fmus, PLANAR.connections, PLANAR.order).run(10.0, CASES["case1"].parameters)
    assert result.error is None, result.error
    assert len(result.data) == 1001
    phi_hat, phi_dot_hat = alpha_beta(result.column("plant.phi_l_meas"), ALPHA, BETA, STEP_SIZE)
    assert np.max(np.abs(result.column("estimator.phi_l_hat") - phi_hat)) <= 1e-12
    assert np.max(np.abs(result.column("estimator.phi_l_dot_hat") - phi_dot_hat)) <= 1e-12
    # the observer actually tracks the swing, and the loop stays closed
    swing_error = result.column("estimator.phi_l_hat") - result.column("plant.phi_l")
    assert math.sqrt(np.mean(swing_error[100:] ** 2)) < 0.1
    assert np.max(np.abs(result.column("plant.x_Q"))) < 1.0


def test_the_c_fmu_swapped_in_by_the_command_line(fmu_dir, alpha_beta_fmu, tmp_path):
    done = run_cli("case1", "--swap", f"estimator={alpha_beta_fmu}", "--fmus", fmu_dir, "--out", tmp_path,
                   "--no-plot", "--stop-time", 5)
    assert done.returncode == 0, done.stderr
    columns, data = read_csv(tmp_path / "case1.csv")
    assert len(data) == 501 and "estimator.phi_l_dot_hat" in columns and "estimator.P_phi_l" not in columns


def test_a_c_fmu_with_the_wrong_ports_is_refused_before_any_step(fmu_dir, native, tmp_path):
    """phi_l_dot_hat missing, phi_l_meas an output, phi_l_hat in degrees: the
    command line says all three at once, exits 2 and writes nothing."""
    wrong = []
    for name, vr, causality, unit, start, description in ALPHA_BETA_VARIABLES:
        if name == "phi_l_dot_hat":
            continue
        if name == "phi_l_meas":
            causality, start = "output", None
        if name == "phi_l_hat":
            unit = "deg"
        wrong.append((name, vr, causality, unit, start, description))
    fmu = write_alpha_beta_fmu(tmp_path / "WrongObserver.fmu", native["observer_so"],
                               alpha_beta_model_description(wrong))
    out = tmp_path / "out"
    done = run_cli("case1", "--swap", f"estimator={fmu}", "--fmus", fmu_dir, "--out", out, "--no-plot")
    assert done.returncode == 2, done.stdout + done.stderr
    assert "Traceback" not in done.stderr
    assert done.stderr.count("error:") == 1, done.stderr
    assert "estimator.phi_l_meas: causality is output, expected input" in done.stderr
    assert "estimator.phi_l_dot_hat" in done.stderr and "no variable 'phi_l_dot_hat'" in done.stderr
    assert "estimator.phi_l_hat -> controller.phi_l: unit deg does not match rad" in done.stderr
    assert done.stdout == ""
    assert not out.exists()  # no CSV, no figure: nothing ran


# -- our FMUs in C hosts ------------------------------------------------------------------------

#: Steps of each FMU's run in the C host (and in fmpy): 3 s, more than one swing period.
STEPS = 300
#: The time of each row of inputs: row 0 at initialization, row j before the j-th step.
T = np.arange(STEPS + 1) * STEP_SIZE
#: The hover thrust of the plants' default masses, (m_Q + m_l) g.
U1_HOVER = PlanarPlant().hover_thrust()


def swing(t, amplitude=0.4, phase=0.0):
    """A swinging angle (rad) at the pendulum's frequency sqrt(g / l) with a
    fixed, noisy-looking ripple: what a swing sensor measures."""
    return (amplitude * np.cos(3.6 * t + phase) + 0.03 * np.sin(47.0 * t + 0.3 + phase)
            + 0.02 * np.cos(131.0 * t + phase))


def wobble(amplitude, omega, phase=0.0):
    """A slow attitude or position excursion and its time derivative."""
    return amplitude * np.sin(omega * T + phase), amplitude * omega * np.cos(omega * T + phase)


def inputs_over_time(**signals):
    """(input names, rows): each signal an array over T, or a constant."""
    columns = [np.broadcast_to(np.asarray(v, dtype=float), T.shape) for v in signals.values()]
    return list(signals), np.column_stack(columns).tolist()


THRUST = U1_HOVER + 0.3 * np.sin(1.7 * T)          # hover thrust, breathing by 2 %
THETA, THETA_DOT = wobble(0.08, 2.1)                # pitch (rad) and its rate
PHI, PHI_DOT = wobble(-0.06, 1.6, 0.4)              # roll
PSI, PSI_DOT = wobble(0.1, 0.7)                     # yaw
X_Q, VX_Q = 0.5 * T + 0.05 * np.sin(2.0 * T), 0.5 + 0.1 * np.cos(2.0 * T)   # a quad cruising along x
Y_Q, VY_Q = wobble(0.15, 1.1)
Z_Q, VZ_Q = wobble(-0.05, 1.2)
PHI_L, PHI_L_DOT = 0.2 * np.cos(3.6 * T), -0.72 * np.sin(3.6 * T)           # a swinging payload
THETA_L, THETA_L_DOT = wobble(0.15, 3.6, 0.5)

#: component of fmus.build.COMPONENTS -> (parameters, input names, rows of
#: input values: row 0 at initialization, row j before step j)
SCENARIOS = {
    # released at 120 deg (the cable goes slack and snaps taut), hover thrust, a
    # small pitch torque and a gusty wind toward -x on the drag
    "plant": ({"phi_l_0": math.radians(120.0), "phi_l_noise_std": 0.1, "noise_seed": 3, "cd_area_Q": 0.02,
               "cd_area_l": 0.01},
              *inputs_over_time(u1=THRUST, tau_y=0.003 * np.sin(2.5 * T), wind_x=-3.0 + 0.5 * np.sin(0.9 * T),
                                wind_z=0.2 * np.cos(1.1 * T))),
    "plant3d": ({"theta_l_0": 0.3, "phi_l_0": -0.2, "psi_0": 0.1, "phi_l_noise_std": 0.1, "theta_l_noise_std": 0.05,
                 "noise_seed": 5, "cd_area_Q": 0.02},
                *inputs_over_time(u1=THRUST, tau_x=0.002 * np.sin(2.3 * T), tau_y=0.003 * np.sin(2.5 * T),
                                  tau_z=0.001 * np.cos(1.9 * T), wind_x=2.0, wind_y=-1.0 + 0.3 * np.sin(0.8 * T),
                                  wind_z=0.0)),
    "estimator": ({"r_v": 0.02, "q_w": 0.5}, *inputs_over_time(phi_l_meas=swing(T))),
    "eso": ({"omega_o": 5.0}, *inputs_over_time(phi_l_meas=swing(T))),
    # the swing gain's factor estimated too (a third state), the model's cable 7 % long
    "ekf": ({"r_v": 0.02, "q_w": 0.001, "P_phi_l_0": 0.5, "q_kappa": 1e-4, "l": 0.8},
            *inputs_over_time(phi_l_meas=swing(T), theta=THETA, u1=THRUST)),
    "ekf3d": ({"r_v": 0.02, "q_w": 0.001},
              *inputs_over_time(phi_l_meas=swing(T), theta_l_meas=swing(T, 0.25, 0.5), u1=THRUST, phi=PHI,
                                theta=THETA, psi=PSI)),
    # the states of a quad cruising with a swinging payload; the cruise ends at t_hover
    # (the commanded trajectory a cruise at 0.5 m/s along x; 3D: at y = 0.5 m, yaw 0.2 rad)
    "controller": ({"tau_d": 0.05},
                   *inputs_over_time(x_Q=X_Q, z_Q=Z_Q, vx_Q=VX_Q, vz_Q=VZ_Q, theta=THETA, omega_y=THETA_DOT,
                                     phi_l=PHI_L, phi_l_dot=PHI_L_DOT, x_d=0.5 * T, vx_d=0.5, ax_d=0.0, z_d=0.0,
                                     vz_d=0.0, az_d=0.0)),
    "controller3d": ({"tau_d": 0.05},
                     *inputs_over_time(x_Q=X_Q, y_Q=Y_Q, z_Q=Z_Q, vx_Q=VX_Q, vy_Q=VY_Q, vz_Q=VZ_Q, phi=PHI,
                                       theta=THETA, psi=PSI, phi_dot=PHI_DOT, theta_dot=THETA_DOT, psi_dot=PSI_DOT,
                                       phi_l=PHI_L, phi_l_dot=PHI_L_DOT, theta_l=THETA_L,
                                       theta_l_dot=THETA_L_DOT, x_d=0.5 * T, vx_d=0.5, ax_d=0.0, y_d=0.5, vy_d=0.0,
                                       ay_d=0.0, z_d=0.0, vz_d=0.0, az_d=0.0, psi_d=0.2)),
    # a shaped step from a start position away from the target, and a cruise that ends at t_hover
    "trajectory": ({"x_ref": 0.4, "z_ref": -0.2, "vx_cruise": 1.0, "t_hover": 1.5, "omega_ref": 2.0},
                   *inputs_over_time(x_Q=0.1 + X_Q, z_Q=Z_Q)),
    "trajectory3d": ({"x_ref": 0.4, "y_ref": 0.5, "z_ref": -0.2, "vx_cruise": 1.0, "t_hover": 1.5, "psi_ref": 0.2},
                     *inputs_over_time(x_Q=0.1 + X_Q, y_Q=Y_Q, z_Q=Z_Q)),
    # no inputs: a mean wind with moderate Dryden turbulence
    "wind": ({"mean_speed": 5.0, "mean_direction": 0.4, "turbulence_level": 2, "altitude": 10.0, "noise_seed": 7},
             [], []),
}

# The cooperative components (docs/coop.md): the bar and the triangle hanging
# on vertical cables, their quads' thrusts breathing out of phase, one cable
# starting 5 cm slack (it snaps taut); the allocation and a vehicle's
# controller on a payload and a quad swaying along a move.
_BAR_HOVER, _TRIANGLE_HOVER = (0.25 + 0.104 / 2) * 9.81, (0.25 + 0.278 / 3) * 9.81
_BOX_HOVER = (0.25 + 0.25 / 4) * 9.81
_PAYLOAD = dict(x_l=X_Q, y_l=Y_Q, z_l=Z_Q, vx_l=VX_Q, vy_l=VY_Q, vz_l=VZ_Q, roll_l=PHI, pitch_l=THETA, yaw_l=PSI,
                omega_x_l=PHI_DOT, omega_y_l=THETA_DOT, omega_z_l=PSI_DOT)
SCENARIOS.update({
    "coop_plant": ({"slack_2_0": 0.05},
                   *inputs_over_time(u1_1=_BAR_HOVER + 0.2 * np.sin(1.7 * T), u1_2=_BAR_HOVER + 0.2 * np.cos(1.7 * T),
                                     tau_x_1=2e-6 * np.sin(2.3 * T), tau_y_2=2e-6 * np.cos(1.9 * T))),
    "coop_plant3": ({"slack_2_0": 0.05},
                    *inputs_over_time(u1_1=_TRIANGLE_HOVER + 0.2 * np.sin(1.7 * T), u1_2=_TRIANGLE_HOVER,
                                      u1_3=_TRIANGLE_HOVER + 0.2 * np.cos(1.7 * T), tau_z_3=2e-6 * np.sin(2.3 * T))),
    "coop_plant4": ({"slack_3_0": 0.05},
                    *inputs_over_time(u1_1=_BOX_HOVER + 0.2 * np.sin(1.7 * T), u1_2=_BOX_HOVER, u1_3=_BOX_HOVER,
                                      u1_4=_BOX_HOVER + 0.2 * np.cos(1.7 * T), tau_y_4=2e-6 * np.sin(2.3 * T))),
    # each quad's four rotors near a quarter of its hover thrust, rotor 4 of quad 1 and rotor 2 of quad 2 a little
    # more (2e-5 N on the 0.1075 m arm: a small roll torque)
    "coop_plant2_rotors": ({"slack_2_0": 0.05},
                           *inputs_over_time(**dict({f"f_{j}_{i}": _BAR_HOVER / 4 + 0.05 * np.sin(1.7 * T + i)
                                                     for i in (1, 2) for j in range(1, 5)},
                                                    f_4_1=_BAR_HOVER / 4 + 0.05 * np.sin(1.7 * T + 1)
                                                    + 2e-5 * np.sin(2.3 * T),
                                                    f_2_2=_BAR_HOVER / 4 + 0.05 * np.sin(1.7 * T + 2)
                                                    + 2e-5 * np.cos(1.9 * T)))),
    "coop_allocation": ({"x_ref": 1.0, "t_move": 0.5}, *inputs_over_time(**_PAYLOAD)),
    "coop_allocation3": ({"x_ref": 1.0, "y_ref": -0.5, "t_move": 0.5}, *inputs_over_time(**_PAYLOAD)),
    "coop_allocation4": ({"x_ref": 1.0, "y_ref": 0.5, "z_ref": 0.3, "t_move": 0.5}, *inputs_over_time(**_PAYLOAD)),
    "coop_controller": ({"psi_d": 0.1},
                        *inputs_over_time(x_Q=X_Q, y_Q=Y_Q, z_Q=Z_Q, vx_Q=VX_Q, vy_Q=VY_Q, vz_Q=VZ_Q, phi=PHI,
                                          theta=THETA, psi=PSI, omega_x=PHI_DOT, omega_y=THETA_DOT, omega_z=PSI_DOT,
                                          x_d=0.5 * T, vx_d=0.5, z_d=0.1, mu_x=0.05 * np.sin(T), mu_y=-0.1,
                                          mu_z=0.5 + 0.05 * np.cos(2.0 * T))),
})


def run_host(program, plan, native, tmp_path, name, env=EMPTY_ENVIRONMENT):
    plan_path = tmp_path / f"{name}.plan"
    plan_path.write_text(plan)
    return subprocess.run([str(native[program]), str(plan_path)], capture_output=True, text=True, env=env,
                          timeout=120)


def fmpy_reference(path, instance, parameters, inputs, rows, steps=STEPS):
    """The same sequence of calls through fmpy, in this process."""
    md = read_model_description(str(path))
    variables = {v.name: v for v in md.modelVariables}
    in_vrs = [variables[n].valueReference for n in inputs]
    out_vrs = [v.valueReference for v in real_outputs(md)]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=_extracted(path),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for name, value in parameters.items():
            if variables[name].type == "Integer":
                slave.setInteger([variables[name].valueReference], [int(value)])
            else:
                slave.setReal([variables[name].valueReference], [float(value)])
        if inputs:
            slave.setReal(in_vrs, rows[0])
        slave.exitInitializationMode()
        result = [[0.0, *slave.getReal(out_vrs)]]
        for k in range(steps):
            if inputs:
                slave.setReal(in_vrs, rows[min(k + 1, len(rows) - 1)])
            slave.doStep(k * STEP_SIZE, STEP_SIZE)
            result.append([(k + 1) * STEP_SIZE, *slave.getReal(out_vrs)])
        slave.terminate()
    finally:
        # free the instance only: fmpy's freeInstance() would unload the library
        slave.fmi2FreeInstance(slave.component)
    return np.array(result)


def plant_copy(fmu_paths, tmp_path, record=None):
    """The plant FMU extracted to ``tmp_path``; ``record``: text to put in
    place of its resources/build_python.txt.  Returns (plan, the record's path)."""
    path = fmu_paths["plant"]
    md = read_model_description(str(path))
    unzipdir = extract(str(path), unzipdir=str(tmp_path / "plant"))
    recorded = Path(unzipdir, "resources", "build_python.txt")
    if record is not None:
        recorded.write_text(record)
    plan = host_plan("plant", md, unzipdir, *SCENARIOS["plant"], runs=1, steps=10)
    return plan, recorded


def recorded_lines(fmu_path):
    with zipfile.ZipFile(fmu_path) as fmu:
        text = fmu.read("resources/build_python.txt").decode()
    return [line for line in text.splitlines() if line and not line.startswith("#")]


def test_the_fmus_record_the_python_that_built_them(fmu_paths):
    """What the shim and the FMU's package search: this interpreter's
    version, its shared libpython, that file's soname, and numpy's site-packages."""
    lines = recorded_lines(fmu_paths["plant"])
    assert f"version {sys.version_info[0]}.{sys.version_info[1]}" in lines
    assert f"libpython {find_libpython().resolve()}" in lines
    assert f"soname {sysconfig.get_config_var('INSTSONAME')}" in lines
    assert f"site-packages {Path(np.__file__).resolve().parent.parent}" in lines
    for path in fmu_paths.values():
        assert recorded_lines(path) == lines


def test_a_c_host_is_told_what_is_missing_when_no_libpython_is_found(fmu_paths, native, tmp_path):
    """The variable names a missing file, and the recorded libpython and
    soname are hidden (a copy of the FMU, edited): fmi2Instantiate returns
    NULL after one message that says where the shim looked and what to do."""
    missing = tmp_path / "nowhere" / "libpython3.11.so.1.0"
    hidden = tmp_path / "hidden" / "libpython3.11.so.1.0"
    version = f"{sys.version_info[0]}.{sys.version_info[1]}"
    plan, recorded = plant_copy(fmu_paths, tmp_path, f"version {version}\nlibpython {hidden}\n"
                                                     f"soname libpython{version}-hidden.so.1.0\n")
    done = run_host("host", plan, native, tmp_path, "plant", env={"QUADPAYLOAD_LIBPYTHON": str(missing)})
    assert done.returncode == 4, done.stderr
    messages = [line for line in done.stderr.splitlines() if line.startswith("log [")]
    assert len(messages) == 1, done.stderr
    message = messages[0]
    assert message.startswith("log [plant] Error logStatusError: cannot start Python for this FMU"), message
    assert f"QUADPAYLOAD_LIBPYTHON={missing} ({missing}: cannot open shared object file" in message
    assert f"{hidden}, the libpython that built the FMU ({hidden}: cannot open" in message
    assert f"libpython{version}-hidden.so.1.0 on the loader's path" in message
    assert f"apt-get install libpython{version}" in message and "or set QUADPAYLOAD_LIBPYTHON" in message
    assert "undefined symbol" not in done.stderr
    assert "fmi2Instantiate returned NULL" in done.stderr


def test_the_variable_comes_first_then_the_recorded_file_then_the_soname(fmu_paths, native, tmp_path):
    """Each step of the search, alone, finds a libpython and the FMU runs."""
    reference = fmpy_reference(fmu_paths["plant"], "plant", *SCENARIOS["plant"], steps=10)
    libpython = find_libpython().resolve()
    version = f"{sys.version_info[0]}.{sys.version_info[1]}"
    site = f"site-packages {Path(np.__file__).resolve().parent.parent}\n"
    trials = {
        # the variable, with nothing recorded
        "variable": (f"version {version}\n{site}", {"QUADPAYLOAD_LIBPYTHON": str(libpython)}),
        # the recorded file, the variable naming a file that is no libpython
        "recorded": (None, {"QUADPAYLOAD_LIBPYTHON": str(native["observer_so"])}),
        # the soname, found on the loader's path
        "soname": (f"version {version}\nlibpython {tmp_path / 'hidden.so'}\nsoname {libpython.name}\n{site}",
                   {"LD_LIBRARY_PATH": str(libpython.parent)}),
    }
    logs = {}
    for name, (record, env) in trials.items():
        where = tmp_path / name
        plan, _ = plant_copy(fmu_paths, where, record)
        done = run_host("host", plan, native, where, "plant", env=env)
        assert done.returncode == 0, (name, done.stderr[-3000:])
        assert np.max(np.abs(parse_runs(done.stdout)[1] - reference)) == 0.0, name
        logs[name] = done.stderr
    # only the model's own messages (the cable goes slack): a file that is no
    # libpython is passed over silently when another loads
    assert logs["recorded"] == logs["variable"] == logs["soname"]
    assert str(native["observer_so"]) not in logs["recorded"]


FACTS = ("import importlib.util, json, os, sys, sysconfig; v = sysconfig.get_config_var; "
         "print(json.dumps({'version': '%d.%d' % sys.version_info[:2], 'shared': bool(v('Py_ENABLE_SHARED')), "
         "'libpython': os.path.join(v('LIBDIR') or '', v('INSTSONAME') or ''), "
         "'numpy': importlib.util.find_spec('numpy') is not None}))")


def another_python(version):
    """Facts of an installation of Python ``version`` other than this one: on
    PATH as python3.X, or beside this one (pyenv, asdf and uv keep versions
    side by side).  Returns (its executable, its facts), or (None, why none
    could be used: where it looked, what each one found said)."""
    beside = Path(sys.base_prefix).parent
    candidates = [shutil.which(f"python{version}")]
    candidates += sorted(str(p) for p in beside.glob(f"{version}*/bin/python{version}"))
    failed = []
    for exe in filter(None, candidates):
        done = subprocess.run([exe, "-c", FACTS], capture_output=True, text=True, timeout=60)
        if done.returncode == 0:
            return exe, json.loads(done.stdout)
        failed.append(f"{exe} exited {done.returncode}: {done.stderr.strip()[-200:]}")
    looked = f"looked for python{version} on PATH and for {beside}/{version}*/bin/python{version}"
    return None, "; ".join([looked, *failed])


def unusable_reason(version, exe, facts):
    """Why the Python found for ``version`` cannot run an FMU, or None."""
    if exe is None:
        return f"no Python {version} on this machine ({facts})"
    if not facts["shared"]:
        return (f"Python {version} at {exe} was built without a shared libpython (Py_ENABLE_SHARED is 0; "
                "pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared)")
    if not Path(facts["libpython"]).is_file():
        return f"Python {version} at {exe}: its shared libpython {facts['libpython']} is not a file"
    return None


@pytest.mark.parametrize("version", ["3.9", "3.10", "3.12", "3.13"])
def test_the_fmus_run_on_another_python_named_by_the_variable(fmu_paths, native, tmp_path, version):
    """pythonfmu's library uses Python's stable ABI only: an FMU built with
    this Python runs on another one's libpython, given numpy for it, with
    the same numbers; without numpy, one message says so.  Skipped, saying
    why, for a version that is not on the machine with a shared libpython."""
    exe, facts = another_python(version)
    reason = unusable_reason(version, exe, facts)
    if reason is not None:
        pytest.skip(f"{reason}: this test needs another Python {version} with a shared libpython")
    plan, _ = plant_copy(fmu_paths, tmp_path)
    done = run_host("host", plan, native, tmp_path, "plant", env={"QUADPAYLOAD_LIBPYTHON": facts["libpython"]})
    if not facts["numpy"]:
        assert done.returncode == 4, done.stderr
        assert f"numpy is missing: the Python {version} that runs this FMU" in done.stderr, done.stderr
        assert f"the build's site-packages are for Python {sys.version_info[0]}.{sys.version_info[1]}" in done.stderr
        return
    assert done.returncode == 0, done.stderr[-3000:]
    reference = fmpy_reference(fmu_paths["plant"], "plant", *SCENARIOS["plant"], steps=10)
    assert np.max(np.abs(parse_runs(done.stdout)[1] - reference)) <= 1e-12


def test_every_component_has_a_c_host_scenario():
    """A component added to the build without a scenario fails here (and in
    the test below, which runs the build's list)."""
    assert sorted(SCENARIOS) == sorted(COMPONENTS)


@pytest.mark.parametrize("component", list(COMPONENTS))
def test_each_fmu_in_a_c_host_twice_in_one_process(fmu_dir, native, tmp_path, component):
    """Instantiated, run 300 steps on time-varying inputs and freed twice in
    one C process with an empty environment, each FMU of the build gives
    fmpy's numbers exactly, and the process exits with status 0."""
    assert component in SCENARIOS, f"no scenario for {component}: add one to SCENARIOS"
    parameters, inputs, rows = SCENARIOS[component]
    path = fmu_dir / f"{COMPONENTS[component][0]}.fmu"
    md = read_model_description(str(path))
    unzipdir = extract(str(path), unzipdir=str(tmp_path / component))
    plan = host_plan(component, md, unzipdir, parameters, inputs, rows, steps=STEPS)
    done = run_host("host", plan, native, tmp_path, component)
    assert "Fatal" not in done.stderr, done.stderr[-3000:]
    assert done.returncode == 0, f"exit status {done.returncode}\n{done.stderr[-3000:]}"
    runs = parse_runs(done.stdout)
    assert sorted(runs) == [1, 2]
    reference = fmpy_reference(path, component, parameters, inputs, rows)
    assert reference.shape == (STEPS + 1, 1 + len(real_outputs(md)))
    assert np.all(np.isfinite(reference))
    for run in (1, 2):
        assert runs[run].shape == reference.shape
        assert np.max(np.abs(runs[run] - reference)) == 0.0, (run, np.max(np.abs(runs[run] - reference)))
    # the scenario exercises the model: its inputs' variation reaches the
    # outputs (held at their first values, the outputs differ), and the wind,
    # which has no inputs, is turbulent
    if component in ("trajectory", "trajectory3d"):  # it reads its inputs, the start position, at the start only
        assert np.ptp(reference[:, 1]) > 0.1  # x_d: the shaped step and the cruise
    elif inputs:
        held = fmpy_reference(path, component, parameters, inputs, rows[:1])
        assert np.max(np.abs(held - reference)) > 1e-3
    else:
        assert np.all(np.ptp(reference[:, 1:], axis=0) > 0.1)


@pytest.mark.parametrize("component", list(SCENARIOS))
def test_many_instantiations_in_a_c_host_leave_nothing_behind(fmu_dir, native, tmp_path, component):
    """50 instantiate .. free cycles of each FMU in one C process: after
    each, sys.path holds the FMU's resources folder once, and from the 10th
    on the number of gc-tracked objects does not change (pythonfmu 0.7.0
    alone adds a sys.path entry and a list of the slave's classes per
    instantiation).  tracemalloc's growth, still falling over the first
    few hundred cycles, is measured over 2,000 by the benchmark."""
    parameters, inputs, rows = SCENARIOS[component]
    path = fmu_dir / f"{COMPONENTS[component][0]}.fmu"
    md = read_model_description(str(path))
    unzipdir = extract(str(path), unzipdir=str(tmp_path / component))
    probe = tmp_path / "probe.jsonl"
    plan = host_plan(component, md, unzipdir, parameters, inputs, rows, runs=50, steps=5, probe=probe)
    done = run_host("host", plan, native, tmp_path, component)
    assert done.returncode == 0, f"exit status {done.returncode}\n{done.stderr[-3000:]}"
    probes = [json.loads(line) for line in probe.read_text().splitlines()]
    assert len(probes) == 50
    resources = str(Path(unzipdir, "resources"))
    assert all(sys_path.count(resources) == 1 for sys_path, _, _ in probes)
    assert probes[49][1] == probes[9][1]


def cosim_plan(fmus, unzipdirs, parameters, stop_time, runs=2):
    mds = {name: read_model_description(str(path)) for name, path in fmus.items()}
    outputs = {name: [v.name for v in real_outputs(md)] for name, md in mds.items()}
    position = {name: i for i, name in enumerate(PLANAR.order)}
    lines = [f"runs {runs}", f"steps {int(round(stop_time / STEP_SIZE))}", f"step_size {STEP_SIZE!r}",
             "start_time 0.0", f"stop_time {float(stop_time)!r}", f"components {len(PLANAR.order)}"]
    for name in PLANAR.order:
        md, unzipdir = mds[name], unzipdirs[name]
        variables = {v.name: v for v in md.modelVariables}
        given = parameters.get(name, {})
        reals = [(variables[n].valueReference, v) for n, v in given.items() if variables[n].type == "Real"]
        ints = [(variables[n].valueReference, v) for n, v in given.items() if variables[n].type == "Integer"]
        lines += [f"component {name}",
                  f"  binary {Path(unzipdir, 'binaries', 'linux64', md.coSimulation.modelIdentifier + '.so')}",
                  f"  guid {md.guid}", f"  resources {Path(unzipdir, 'resources').as_uri()}",
                  f"  real {len(reals)} " + " ".join(f"{vr} {float(v)!r}" for vr, v in reals),
                  f"  integer {len(ints)} " + " ".join(f"{vr} {int(v)}" for vr, v in ints),
                  f"  outputs {len(outputs[name])} " + " ".join(str(variables[n].valueReference) for n in outputs[name])]
    lines.append(f"connections {len(PLANAR.connections)}")
    for source, target in PLANAR.connections:
        (s_inst, s_var), (t_inst, t_var) = source.split("."), target.split(".")
        t_vr = {v.name: v.valueReference for v in mds[t_inst].modelVariables}[t_var]
        lines.append(f"  {position[s_inst]} {outputs[s_inst].index(s_var)} {position[t_inst]} {t_vr}")
    columns = [f"{name}.{n}" for name in PLANAR.order for n in outputs[name]]
    return "\n".join(lines) + "\n", columns


def test_the_three_fmus_in_one_c_process_give_the_masters_numbers(fmu_paths, native, tmp_path):
    """Case 1 for 10 s through a C Gauss-Seidel loop over the three FMUs, twice
    in one process: the same numbers as cosim/master.py, and exit status 0."""
    parameters = CASES["case1"].parameters
    unzipdirs = {name: extract(str(path), unzipdir=str(tmp_path / name)) for name, path in fmu_paths.items()}
    plan, columns = cosim_plan(fmu_paths, unzipdirs, parameters, 10.0)
    done = run_host("cosim_host", plan, native, tmp_path, "case1")
    assert "Fatal" not in done.stderr, done.stderr[-3000:]
    assert done.returncode == 0, f"exit status {done.returncode}\n{done.stderr[-3000:]}"
    runs = parse_runs(done.stdout)
    assert sorted(runs) == [1, 2]

    result = Master(fmu_paths, PLANAR.connections, PLANAR.order).run(10.0, parameters)
    assert result.error is None, result.error
    reference = np.column_stack([result.column("time")] + [result.column(c) for c in columns])
    for run in (1, 2):
        assert runs[run].shape == reference.shape
        assert np.max(np.abs(runs[run] - reference)) == 0.0, (run, np.max(np.abs(runs[run] - reference)))
