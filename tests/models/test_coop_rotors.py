"""The cooperative plant's rotor-thrust form (``CoopPlant2Rotors``, fmus/coop_plant/component.py) and the
vehicle controller's rotor-thrust outputs (fmus/coop_controller/model.py), against the + configuration's
4x4 matrix written here from the geometry: rotor 1 on the body's +x arm, 2 on -y, 3 on -x, 4 on +y, each a
thrust ``f_j`` along body z at ``r_j`` (torque ``r_j x f_j e_3``), rotors 2 and 4 with drag moment
``+k_Q f_j`` about body z, rotors 1 and 3 ``-k_Q f_j`` (docs/coop.md, "Rotor thrusts")."""
import math

import numpy as np
import pytest

from fmus.checks import ModelInputError
from fmus.coop_controller.model import CoopVehicleController, rotor_thrusts
from fmus.coop_plant.component import CoopPlant2, CoopPlant2Rotors
from cosim.cases import CASES

L, K_Q = 0.1075, 0.016
_ARMS = np.array([[L, 0, 0], [0, -L, 0], [-L, 0, 0], [0, L, 0]])
_SPIN = np.array([-1.0, 1.0, -1.0, 1.0])


def _mixer(L=L, k_Q=K_Q):
    """``(u1, tau_x, tau_y, tau_z) = M f``, each column one rotor's thrust and moment from its arm."""
    arms = _ARMS * (L / _ARMS.max())
    columns = [np.concatenate(([1.0], np.cross(r, [0.0, 0.0, 1.0]) + [0.0, 0.0, k_Q * s]))
               for r, s in zip(arms, _SPIN)]
    return np.column_stack(columns)


def test_the_mixer_here_is_the_plus_configuration():
    assert _mixer() == pytest.approx(np.array([[1, 1, 1, 1], [0, -L, 0, L], [-L, 0, L, 0],
                                               [-K_Q, K_Q, -K_Q, K_Q]]), abs=1e-15)


def test_the_defaults_are_rotortm_s_snapdragonfly():
    d = CoopPlant2Rotors.defaults()
    assert d["L"] == 0.1075  # uav_params/snapdragonfly.yaml: arm_length
    assert d["f_max"] == pytest.approx(3.9408732e-9 * 16400 ** 2, rel=1e-6)  # motor_coefficients * max_rpm^2
    assert CoopVehicleController().p["L"] == d["L"] and CoopVehicleController().p["k_Q"] == d["k_Q"]


def test_the_controller_s_rotor_thrusts_give_its_thrust_and_torques():
    rng = np.random.default_rng(31)
    for _ in range(100):
        w = np.concatenate(([rng.uniform(0.5, 4.0)], rng.uniform(-0.05, 0.05, 3)))
        f = np.array(rotor_thrusts(w[0], w[1:], L, K_Q))
        assert np.max(np.abs(f - np.linalg.solve(_mixer(), w))) < 1e-12
    # the controller's own outputs: u1, tau, then the four thrusts of them
    v = {name: 0.0 for name in ("x_Q", "y_Q", "vx_Q", "vy_Q", "vz_Q", "phi", "theta", "psi", "omega_x", "omega_y",
                                "omega_z", "x_d", "y_d", "vx_d", "vy_d", "vz_d", "ax_d", "ay_d", "az_d", "mu_x",
                                "mu_y")}
    v.update(z_Q=1.02, z_d=1.0, mu_z=0.5, phi=0.05, theta=-0.03, psi=0.2, omega_x=0.4, omega_z=-0.3)
    out = np.array(CoopVehicleController().outputs(v))
    assert np.max(np.abs(out[:4] - CoopVehicleController().control(v))) == 0.0
    assert np.max(np.abs(_mixer() @ out[4:] - out[:4])) < 1e-12
    assert max(abs(out[1:4])) > 1e-4  # the torques are not zero: the thrusts differ


def _run(cls, commands, steps=200, dt=0.01):
    """The plant's outputs after each step with ``commands(k)`` as its inputs (by name)."""
    plant = cls(**cls.defaults())
    rows = [plant.start(0.0, dict(cls.start_inputs(), **commands(0)))]
    for k in range(steps):
        rows.append(plant.step(k * dt, dt, dict(cls.start_inputs(), **commands(k))))
    return rows


def test_the_rotor_form_is_the_force_form_when_the_thrusts_are_the_inverse():
    """Random wrenches within the rotors' limits, held over each step for 2 s: the thrusts the hand-written
    matrix inverts them to, through the rotor form, give the force form's run to 1e-12 (the cables taut,
    the quads moving)."""
    rng = np.random.default_rng(8)
    hover = CoopPlant2.start_inputs()["u1_1"]
    wrenches = [[np.concatenate(([hover + rng.uniform(-0.3, 0.3)], rng.uniform(-2e-3, 2e-3, 3))) for _ in range(2)]
                for _ in range(201)]
    inverse = np.linalg.inv(_mixer())

    def forces(k):
        return {f"{name}_{i + 1}": w[j] for i, w in enumerate(wrenches[k])
                for j, name in enumerate(("u1", "tau_x", "tau_y", "tau_z"))}

    def rotors(k):
        return {f"f_{j + 1}_{i + 1}": f for i, w in enumerate(wrenches[k]) for j, f in enumerate(inverse @ w)}

    assert all(0.0 < f < CoopPlant2Rotors.defaults()["f_max"] for k in range(201) for f in rotors(k).values())
    ours, theirs = _run(CoopPlant2Rotors, rotors), _run(CoopPlant2, forces)
    moved = max(abs(row["phi_1"]) for row in ours)
    assert moved > 1e-3  # the torques turn the quads
    for a, b in zip(ours, theirs):
        assert not a["rotor_saturated_1"] and not a["rotor_saturated_2"]
        for name, value in b.items():
            assert a[name] == pytest.approx(value, abs=1e-12, rel=1e-12), name


def test_a_thrust_beyond_the_rotor_s_limits_is_clipped_and_said():
    f_max = CoopPlant2Rotors.defaults()["f_max"]
    commands = {"f_1_1": 2.0 * f_max, "f_2_1": -0.3, "f_3_1": 0.5, "f_4_1": 0.5}
    plant = CoopPlant2Rotors(**CoopPlant2Rotors.defaults())
    plant.start(0.0, dict(CoopPlant2Rotors.start_inputs(), **commands))
    out = plant.step(0.0, 0.01, dict(CoopPlant2Rotors.start_inputs(), **commands))
    assert out["rotor_saturated_1"] and not out["rotor_saturated_2"]
    assert any("quad 1 clipped" in text for _, text in plant.messages())
    # the clipped thrusts: f_max and 0 in place of the commanded ones
    clipped = dict(commands, f_1_1=f_max, f_2_1=0.0)
    reference = CoopPlant2Rotors(**CoopPlant2Rotors.defaults())
    reference.start(0.0, dict(CoopPlant2Rotors.start_inputs(), **clipped))
    assert reference.step(0.0, 0.01, dict(CoopPlant2Rotors.start_inputs(), **clipped))["z_Q_1"] == out["z_Q_1"]


def test_a_non_finite_thrust_is_refused_by_name():
    plant = CoopPlant2Rotors(**CoopPlant2Rotors.defaults())
    with pytest.raises(ModelInputError, match="input f_3_2 must be finite"):
        plant.start(0.0, dict(CoopPlant2Rotors.start_inputs(), f_3_2=math.nan))


@pytest.mark.parametrize("change, message", [(dict(L=0.0), "L"), (dict(f_max=-1.0), "f_max"),
                                             (dict(k_Q=-0.1), "k_Q")])
def test_bad_rotor_parameters_are_refused(change, message):
    with pytest.raises(ModelInputError, match=message):
        CoopPlant2Rotors(**dict(CoopPlant2Rotors.defaults(), **change))


def test_case8_is_the_system_the_rotor_variant_rewires():
    from cosim.system import get_system

    system = get_system(CASES["case8"].system)
    wired = system.wiring(plant="coop2-rotors")
    assert system.fmu_files(plant="coop2-rotors")["plant"] == "CoopPlant2Rotors.fmu"
    assert not [c for c in wired if c[1].startswith(("plant.u1_", "plant.tau_"))]
    assert sorted(t for _, t in wired if t.startswith("plant.f_")) == sorted(
        f"plant.f_{j}_{i}" for i in (1, 2) for j in range(1, 5))
