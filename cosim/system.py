"""The systems: which FMU plays which role, how their ports connect, and the
variants a run may choose (another plant, another estimator, the true swing).

A :class:`System` is data: its instances and their FMU files, the stepping
order, the wiring, and its named variants.  The master checks every connection
against the modelDescription of the FMU it actually loads; ``build_fmus.py``
writes each system's wiring into its SSP, and ``run.py`` reads it back from
there (and refuses an SSP older than this description: :func:`cosim.ssp.stale`).  A new component joins a system
here, in one place: an instance, its connections, or a variant.
"""
from pathlib import Path
from typing import Dict, NamedTuple, Tuple

from fmus.component import STEP_SIZE  # noqa: F401  (one definition, the components' own)

from quadpayload_util.locations import ROOT, build_dir, fmu_dir  # noqa: E402,F401  (a checkout's build/, or the user's folder)

BUILD_DIR = build_dir()
FMU_DIR = fmu_dir()
#: the same FMUs as FMI 3.0 co-simulation FMUs (build_fmus.py --fmi 3)
FMU3_DIR = BUILD_DIR / "fmus3"


class Variant(NamedTuple):
    """A change of a system for one run: FMUs that replace an instance's, the
    connections it adds, and inputs it feeds from another source."""
    description: str
    fmus: Dict[str, str] = {}
    connections: Tuple[Tuple[str, str], ...] = ()
    #: target input -> the source that replaces its usual one
    sources: Dict[str, str] = {}
    #: connections of the system it takes away (inputs its FMU lacks)
    removes: Tuple[Tuple[str, str], ...] = ()


class System(NamedTuple):
    """One co-simulated system and everything a run of it can vary."""
    name: str
    description: str
    #: instance name -> FMU file (in the build folder)
    fmus: Dict[str, str]
    #: the stepping order of the Gauss-Seidel master
    order: Tuple[str, ...]
    #: (source output, target input), each as "instance.variable"
    connections: Tuple[Tuple[str, str], ...]
    #: the name of the SSP the build writes for the system (beside build/fmus)
    ssp: str
    #: estimator name -> Variant (the first is the default)
    estimators: Dict[str, Variant]
    #: plant name -> Variant (the first is the default)
    plants: Dict[str, Variant]
    #: the name of the figure function in cosim.plots that draws one of its runs
    plot: str

    def variant(self, estimator=None, plant=None):
        """The chosen variants, checked: ``[(kind, name, Variant), ...]``."""
        chosen = []
        for kind, table, name in (("estimator", self.estimators, estimator), ("plant", self.plants, plant)):
            name = next(iter(table)) if name is None else name
            if name not in table:
                raise KeyError(f"{self.name} system: unknown {kind} {name!r}; choose one of {', '.join(table)}")
            chosen.append((kind, name, table[name]))
        return chosen

    def fmu_files(self, estimator=None, plant=None):
        """instance -> FMU file name, with the chosen variants' replacements."""
        files = dict(self.fmus)
        for _, _, variant in self.variant(estimator, plant):
            files.update(variant.fmus)
        return files

    def fmu_paths(self, fmu_dir=FMU_DIR, estimator=None, plant=None):
        return {name: Path(fmu_dir) / file for name, file in self.fmu_files(estimator, plant).items()}

    def wiring(self, connections=None, estimator=None, plant=None):
        """The connections of a run: the system's (or ``connections``, as read
        from its SSP) with the chosen variants' sources and additions."""
        wired = [tuple(c) for c in (self.connections if connections is None else connections)]
        for _, _, variant in self.variant(estimator, plant):
            wired = [(variant.sources.get(target, source), target) for source, target in wired
                     if (source, target) not in variant.removes]
            wired += [tuple(c) for c in variant.connections]
        return wired

    def all_fmu_files(self):
        """Every FMU file the system or one of its variants uses."""
        files = set(self.fmus.values())
        for table in (self.estimators, self.plants):
            for variant in table.values():
                files.update(variant.fmus.values())
        return sorted(files)


#: the commanded trajectory's outputs, each wired to the controller's input of the same name
_REFERENCE_2D = ("x_d", "vx_d", "ax_d", "z_d", "vz_d", "az_d")
_REFERENCE_3D = ("x_d", "vx_d", "ax_d", "y_d", "vy_d", "ay_d", "z_d", "vz_d", "az_d", "psi_d")

_STATES_3D = ("x_Q", "y_Q", "z_Q", "vx_Q", "vy_Q", "vz_Q", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")

PLANAR = System(
    name="planar",
    description="Planar quadcopter with a cable-suspended payload, the CDKF and the payload controller",
    fmus={
        "plant": "QuadPayloadPlant.fmu",
        "estimator": "CableAngleCDKF.fmu",
        "trajectory": "ReferenceTrajectory.fmu",
        "controller": "PayloadController.fmu",
    },
    # The order of a digital controller: the plant steps to t_k and is
    # measured, the estimator takes the measurement at t_k, the trajectory
    # gives the command's target at t_k, then the controller computes the
    # command at t_k from all three; the plant holds it over [t_k, t_k+1].
    order=("plant", "estimator", "trajectory", "controller"),
    connections=(
        ("plant.phi_l_meas", "estimator.phi_l_meas"),
        ("plant.x_Q", "trajectory.x_Q"),
        ("plant.z_Q", "trajectory.z_Q"),
        *((f"trajectory.{name}", f"controller.{name}") for name in _REFERENCE_2D),
        ("plant.x_Q", "controller.x_Q"),
        ("plant.z_Q", "controller.z_Q"),
        ("plant.vx_Q", "controller.vx_Q"),
        ("plant.vz_Q", "controller.vz_Q"),
        ("plant.theta", "controller.theta"),
        ("plant.omega_y", "controller.omega_y"),
        ("estimator.phi_l_hat", "controller.phi_l"),
        ("estimator.phi_l_dot_hat", "controller.phi_l_dot"),
        ("controller.u1", "plant.u1"),
        ("controller.tau_y", "plant.tau_y"),
    ),
    ssp="QuadPayload.ssp",
    estimators={
        "cdkf": Variant("CDKF in the loop"),
        # The paper's comparison: the controller sees the true swing angle and
        # rate (the estimator still runs, so its estimates are recorded beside the truth).
        "truth": Variant("true swing angle and rate",
                         sources={"controller.phi_l": "plant.phi_l", "controller.phi_l_dot": "plant.phi_l_dot"}),
        "eso": Variant("ESO in the loop", fmus={"estimator": "CableAngleESO.fmu"}),
        # The EKF's model is driven by the thrust held over the step and the pitch.
        "ekf": Variant("EKF in the loop", fmus={"estimator": "CableAngleEKF.fmu"},
                       connections=(("controller.u1", "estimator.u1"), ("plant.theta", "estimator.theta"))),
    },
    plants={
        "planar": Variant("the planar plant"),
        # The spatial plant has the planar plant's ports among its own.
        "3d": Variant("the spatial 8-DOF plant, restricted to the plane by the planar controller",
                      fmus={"plant": "QuadPayloadPlant3D.fmu"}),
    },
    plot="plot_case",
)

#: The planar system in the wind: the wind is a component of its own (any FMU
#: with outputs wind_x, wind_z can take its place), stepped last, so that the
#: plant holds the wind of t_k over [t_k, t_k+1] as it holds the command.  With
#: the 3D plant variant only the in-plane wind is connected: the planar
#: controller has no lateral loop.
#: Its estimator is the EKF: the CDKF's pendulum hangs at 0, so at a trailing
#: angle its rate estimate is biased (0.17 rad/s RMS error in the steady wind,
#: the EKF's 0.03; the README's case 5 section); the CDKF is a variant.
_EKF_INPUTS = PLANAR.estimators["ekf"].connections
PLANAR_WIND = PLANAR._replace(
    name="planar_wind",
    description="The planar system in the wind: mean wind and Dryden turbulence, drag on quad and payload, the EKF",
    fmus=dict(PLANAR.fmus, estimator="CableAngleEKF.fmu", wind="WindField.fmu"),
    order=PLANAR.order + ("wind",),
    connections=PLANAR.connections + _EKF_INPUTS
    + (("wind.wind_x", "plant.wind_x"), ("wind.wind_z", "plant.wind_z")),
    ssp="QuadPayloadWind.ssp",
    estimators={
        "ekf": Variant("EKF in the loop"),
        "truth": PLANAR.estimators["truth"],
        "cdkf": Variant("CDKF in the loop", fmus={"estimator": "CableAngleCDKF.fmu"}, removes=_EKF_INPUTS),
        "eso": Variant("ESO in the loop", fmus={"estimator": "CableAngleESO.fmu"}, removes=_EKF_INPUTS),
    },
)

SPATIAL = System(
    name="spatial",
    description="Spatial quadcopter with a cable-suspended payload, one CDKF per swing angle and the 3D controller",
    fmus={
        "plant": "QuadPayloadPlant3D.fmu",
        "estimator": "CableAngleCDKF.fmu",       # phi_l, the longitudinal swing
        "estimator_lat": "CableAngleCDKF.fmu",   # theta_l, the lateral swing: the same filter
        "trajectory": "ReferenceTrajectory3D.fmu",
        "controller": "PayloadController3D.fmu",
    },
    order=("plant", "estimator", "estimator_lat", "trajectory", "controller"),
    connections=(
        ("plant.phi_l_meas", "estimator.phi_l_meas"),
        ("plant.theta_l_meas", "estimator_lat.phi_l_meas"),
        *((f"plant.{name}", f"trajectory.{name}") for name in ("x_Q", "y_Q", "z_Q")),
        *((f"trajectory.{name}", f"controller.{name}") for name in _REFERENCE_3D),
        *((f"plant.{name}", f"controller.{name}") for name in _STATES_3D),
        ("estimator.phi_l_hat", "controller.phi_l"),
        ("estimator.phi_l_dot_hat", "controller.phi_l_dot"),
        ("estimator_lat.phi_l_hat", "controller.theta_l"),
        ("estimator_lat.phi_l_dot_hat", "controller.theta_l_dot"),
        *((f"controller.{name}", f"plant.{name}") for name in ("u1", "tau_x", "tau_y", "tau_z")),
    ),
    ssp="QuadPayload3D.ssp",
    estimators={
        "cdkf": Variant("CDKF in the loop"),
        "truth": Variant("true swing angles and rates",
                         sources={"controller.phi_l": "plant.phi_l", "controller.phi_l_dot": "plant.phi_l_dot",
                                  "controller.theta_l": "plant.theta_l",
                                  "controller.theta_l_dot": "plant.theta_l_dot"}),
        "eso": Variant("ESO in the loop",
                       fmus={"estimator": "CableAngleESO.fmu", "estimator_lat": "CableAngleESO.fmu"}),
        # One EKF of both swings (estimator_lat's CDKF still runs, unused, recorded).
        "ekf": Variant("3D EKF in the loop", fmus={"estimator": "CableAngleEKF3D.fmu"},
                       connections=(("plant.theta_l_meas", "estimator.theta_l_meas"),
                                    ("controller.u1", "estimator.u1"), ("plant.phi", "estimator.phi"),
                                    ("plant.theta", "estimator.theta"), ("plant.psi", "estimator.psi")),
                       sources={"controller.theta_l": "estimator.theta_l_hat",
                                "controller.theta_l_dot": "estimator.theta_l_dot_hat"}),
    },
    plants={"3d": Variant("the spatial 8-DOF plant")},
    plot="plot_case3d",
)

#: The spatial system in the wind: the wind's three components reach the
#: plant, stepped last as in the plane; the 3D EKF is its estimator, as the
#: EKF is in the plane (the CDKFs a variant).
_EKF3D = SPATIAL.estimators["ekf"]
SPATIAL_WIND = SPATIAL._replace(
    name="spatial_wind",
    description="The spatial system in the wind: mean wind and Dryden turbulence, drag on quad and payload, "
                "the 3D EKF",
    fmus=dict(SPATIAL.fmus, wind="WindField.fmu", **_EKF3D.fmus),
    order=SPATIAL.order + ("wind",),
    connections=tuple(SPATIAL.wiring(estimator="ekf"))
    + tuple((f"wind.wind_{a}", f"plant.wind_{a}") for a in "xyz"),
    ssp="QuadPayload3DWind.ssp",
    estimators={
        "ekf": Variant("3D EKF in the loop"),
        "truth": SPATIAL.estimators["truth"],
        "cdkf": Variant("CDKF in the loop", fmus={"estimator": "CableAngleCDKF.fmu"}, removes=_EKF3D.connections,
                        sources={"controller.theta_l": "estimator_lat.phi_l_hat",
                                 "controller.theta_l_dot": "estimator_lat.phi_l_dot_hat"}),
    },
)

#: Every system, by name (a case names its system).
SYSTEMS = {system.name: system for system in (PLANAR, SPATIAL, PLANAR_WIND, SPATIAL_WIND)}


# -- cooperative transport (docs/coop.md) ---------------------------------------
_COOP_PAYLOAD = ("x_l", "y_l", "z_l", "vx_l", "vy_l", "vz_l", "roll_l", "pitch_l", "yaw_l",
                 "omega_x_l", "omega_y_l", "omega_z_l")
_COOP_QUAD = ("x_Q", "y_Q", "z_Q", "vx_Q", "vy_Q", "vz_Q", "phi", "theta", "psi", "omega_x", "omega_y", "omega_z")


def _coop_connections(n):
    """The plant's payload to the allocation, and its start point to the
    trajectory; the trajectory's command to the allocation (which follows it
    with ``reference_mode = 1``); to each vehicle its quad's state and the
    allocation's commands for it; its thrust and torques back."""
    wired = [(f"plant.{name}", f"allocation.{name}") for name in _COOP_PAYLOAD]
    # the trajectory commands the payload: its step starts where the payload starts
    wired += [(f"plant.{a}_l", f"trajectory.{a}_Q") for a in "xyz"]
    wired += [(f"trajectory.{name}", f"allocation.{name}") for name in _REFERENCE_3D]
    for i in range(1, n + 1):
        v = f"vehicle_{i}"
        wired += [(f"plant.{name}_{i}", f"{v}.{name}") for name in _COOP_QUAD]
        wired += [(f"allocation.{a}_Q_d_{i}", f"{v}.{a}_d") for a in "xyz"]
        wired += [(f"allocation.v{a}_Q_d_{i}", f"{v}.v{a}_d") for a in "xyz"]
        wired += [(f"allocation.a{a}_l_d", f"{v}.a{a}_d") for a in "xyz"]
        wired += [(f"allocation.mu_{a}_{i}", f"{v}.mu_{a}") for a in "xyz"]
        wired += [(f"{v}.{name}", f"plant.{name}_{i}") for name in ("u1", "tau_x", "tau_y", "tau_z")]
    return tuple(wired)


#: Two quadcopters carrying RotorTM's bar: the plant steps to t_k, the
#: trajectory gives the payload's command at t_k, the allocation computes
#: the cable forces from the payload and the command at t_k, each vehicle
#: its command from its quad and the allocation at t_k.
COOP2 = System(
    name="coop2",
    description="Two quadcopters carrying a bar on cables: plant, payload trajectory, payload allocation, two "
                "vehicle controllers",
    fmus={"plant": "CoopPlant2.fmu", "trajectory": "ReferenceTrajectory3D.fmu", "allocation": "CoopAllocation2.fmu",
          "vehicle_1": "CoopController.fmu", "vehicle_2": "CoopController.fmu"},
    order=("plant", "trajectory", "allocation", "vehicle_1", "vehicle_2"),
    connections=_coop_connections(2),
    ssp="QuadPayloadCoop2.ssp",
    estimators={"none": Variant("the plant's states, no estimator")},
    plants={"coop2": Variant("two quads and a rigid bar"),
            # the same plant driven by each quad's four rotor thrusts: the vehicles' rotor outputs wired in
            # place of their thrust and torques (docs/coop.md, "Rotor thrusts")
            "coop2-rotors": Variant(
                "two quads and a rigid bar, each quad driven by its four rotor thrusts",
                fmus={"plant": "CoopPlant2Rotors.fmu"},
                removes=tuple((f"vehicle_{i}.{name}", f"plant.{name}_{i}") for i in (1, 2)
                              for name in ("u1", "tau_x", "tau_y", "tau_z")),
                connections=tuple((f"vehicle_{i}.f_{j}", f"plant.f_{j}_{i}") for i in (1, 2) for j in range(1, 5)))},
    plot="plot_coop",
)
#: Three quads and RotorTM's triangular plate: the same wiring.
COOP3 = COOP2._replace(
    name="coop3", description="Three quadcopters carrying a triangular plate on cables of unequal lengths",
    fmus={"plant": "CoopPlant3.fmu", "trajectory": "ReferenceTrajectory3D.fmu", "allocation": "CoopAllocation3.fmu",
          **{f"vehicle_{i}": "CoopController.fmu" for i in (1, 2, 3)}},
    order=("plant", "trajectory", "allocation", "vehicle_1", "vehicle_2", "vehicle_3"),
    connections=_coop_connections(3),
    ssp="QuadPayloadCoop3.ssp", plants={"coop3": Variant("three quads and a rigid triangular plate")})
#: Four quads and RotorTM's box: the same wiring.
COOP4 = COOP2._replace(
    name="coop4", description="Four quadcopters carrying a box",
    fmus={"plant": "CoopPlant4.fmu", "trajectory": "ReferenceTrajectory3D.fmu", "allocation": "CoopAllocation4.fmu",
          **{f"vehicle_{i}": "CoopController.fmu" for i in (1, 2, 3, 4)}},
    order=("plant", "trajectory", "allocation", "vehicle_1", "vehicle_2", "vehicle_3", "vehicle_4"),
    connections=_coop_connections(4),
    ssp="QuadPayloadCoop4.ssp", plants={"coop4": Variant("four quads and a rigid box")})
for _system in (COOP2, COOP3, COOP4):
    SYSTEMS[_system.name] = _system


def get_system(name):
    try:
        return SYSTEMS[name]
    except KeyError:
        raise KeyError(f"unknown system {name!r}; known systems: {', '.join(SYSTEMS)}") from None
