"""The robots the simulator knows by name, and where their URDF files are.

A robot is a URDF plus what URDF cannot say: reflected rotor inertia
(armature), spring gravity compensation, elastic transmissions, compliant drives
(transmission modes), defaults for the control period and the initial configuration. Angles
are in rad, torques in N m, all in the joint coordinates of the paper the robot comes from.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import Iterable, List, Mapping, Optional, Sequence, Tuple

from .elastic import ElasticArmCoefficients, TransmissionMode
from .errors import SimulatorInputError, UrdfNotFoundError

PYBULLET_DATA_PREFIX = "pybullet_data:"
PACKAGE_NAME = "sim_bridge"


@dataclasses.dataclass(frozen=True)
class ElasticTransmission:
    """A spring k (theta - q) between a link joint (q) and its motor (theta = phi / n).

    The motor joint in the URDF is in rotor coordinates phi; the simulator
    publishes theta = phi / gear_ratio and takes motor torques u at that side.
    """

    link_joint: str
    motor_joint: str
    stiffness: float     # N m / rad
    gear_ratio: float


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    name: str
    urdf: str                      # file in the package's urdf/ folder, or "pybullet_data:<path>"
    summary: str
    angle_convention: str
    control_period: float          # s, default
    substeps: int                  # physics steps per control period, default
    initial_positions: Tuple[Tuple[str, float], ...] = ()
    # Target inertia J_i seen at each joint at the reference configuration (all
    # joints 0). The difference to the URDF's own M_ii(0) is added as armature.
    joint_inertia: Tuple[Tuple[str, float], ...] = ()
    gravity_compensation_fraction: float = 0.0
    elastic: Tuple[ElasticTransmission, ...] = ()
    reference: str = ""
    # compliant drives: modes between the commanded and the acting torque (none on the shipped
    # robots; ArmSimulator(..., transmission_modes=...) adds them)
    transmission_modes: Tuple[TransmissionMode, ...] = ()


_ELASTIC = ElasticArmCoefficients()

ROBOTS = {
    spec.name: spec for spec in (
        RobotSpec(
            name="deluca_1989",
            urdf="deluca_1989.urdf",
            summary="De Luca, Paesano, Ulivi 1989 geared arm, joints 2 and 3 in a vertical plane: "
                    "J = 82.5, 26 kg m^2, D = 130, 100 N m s/rad (Table 1), "
                    "90 % spring gravity compensation",
            angle_convention="0 = links stretched upward; positive leans the arm to +x (axis +y)",
            control_period=400e-6,
            substeps=1,
            joint_inertia=(("joint2", 82.5), ("joint3", 26.0)),
            gravity_compensation_fraction=0.9,
            reference="De Luca, Paesano, Ulivi 1989, eq. (13)-(16), Table 1",
        ),
        RobotSpec(
            name="oh_1988",
            urdf="oh_1988.urdf",
            summary="Oh, Bien, Suh 1988 two-link arm, eq. (27), Table I true values "
                    "(m1 = m2 = 2 kg, l = 0.5 m, uniform thin links), "
                    "vertical plane under gravity",
            angle_convention="0 = links horizontal; positive turns a link DOWN toward gravity, "
                             "as the gravity terms -(1/2) m g l cos(theta) of eq. (27) require",
            control_period=2.5e-3,
            substeps=1,
            initial_positions=(("joint1", 0.0), ("joint2", -5.0 / 6.0)),  # theta_D(0) of eq. (28)
            reference="Oh, Bien, Suh 1988, eq. (27), Table I",
        ),
        RobotSpec(
            name="deluca_ulivi_1992_elastic",
            urdf="deluca_ulivi_1992_elastic.urdf",
            summary="De Luca & Ulivi 1992 two-link arm with elastic joints, eq. (13), (16)-(17), "
                    "vertical plane, no damping; links joint1/joint2, motors motor1/motor2",
            angle_convention="q from the horizontal, positive lifts the link against gravity "
                             "(e1 = [a7 c1 + a8 c12, a8 c12]); motor angles theta link-referred",
            control_period=2.5e-3,
            substeps=10,
            elastic=(ElasticTransmission("joint1", "motor1", _ELASTIC.k1, _ELASTIC.gear_ratio),
                     ElasticTransmission("joint2", "motor2", _ELASTIC.k2, _ELASTIC.gear_ratio)),
            reference="De Luca & Ulivi 1992, eq. (13), (16), (17)",
        ),
        RobotSpec(
            name="kuka_iiwa",
            urdf=PYBULLET_DATA_PREFIX + "kuka_iiwa/model.urdf",
            summary="KUKA LBR iiwa 7-joint arm from pybullet_data "
                    "(URDF joint damping 0.5 N m s/rad kept)",
            angle_convention="as in pybullet_data kuka_iiwa/model.urdf; 0 = arm straight up",
            control_period=10e-3,
            substeps=4,
            initial_positions=(("lbr_iiwa_joint_2", 0.5), ("lbr_iiwa_joint_4", -1.0),
                               ("lbr_iiwa_joint_6", 0.5)),
            reference="pybullet_data",
        ),
    )
}


def robot_names() -> List[str]:
    return sorted(ROBOTS)


def get_robot(name: str) -> RobotSpec:
    try:
        return ROBOTS[name]
    except KeyError:
        raise SimulatorInputError(f"unknown robot {name!r}; known robots: {robot_names()} "
                                  "(or give a path to a .urdf file)") from None


def looks_like_path(robot: str) -> bool:
    return robot.endswith(".urdf") or os.sep in robot or robot.startswith(PYBULLET_DATA_PREFIX)


def urdf_search_dirs(extra: Iterable[str] = ()) -> List[pathlib.Path]:
    """Where the package's URDF files may be: given folders, the source tree, the
    ament install space (share/sim_bridge/urdf on AMENT_PREFIX_PATH)."""
    dirs = [pathlib.Path(d) for d in extra]
    dirs.append(pathlib.Path(__file__).resolve().parents[1] / "urdf")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(pathlib.Path(prefix) / "share" / PACKAGE_NAME / "urdf")
    return dirs


def resolve_urdf(urdf: str, search_dirs: Sequence[str] = ()) -> pathlib.Path:
    """Absolute path of ``urdf``; raises UrdfNotFoundError naming every path tried."""
    if urdf.startswith(PYBULLET_DATA_PREFIX):
        from .bullet import pybullet_data_path

        candidates = [pathlib.Path(pybullet_data_path()) / urdf[len(PYBULLET_DATA_PREFIX):]]
    elif os.path.isabs(urdf) or os.sep in urdf:
        candidates = [pathlib.Path(urdf).expanduser()]
    else:
        candidates = [folder / urdf for folder in urdf_search_dirs(search_dirs)]
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    tried = ", ".join(str(c) for c in candidates)
    raise UrdfNotFoundError(f"URDF file {urdf!r} not found (tried: {tried})")


def mapping(pairs: Optional[Tuple[Tuple[str, float], ...]]) -> Mapping[str, float]:
    return dict(pairs or ())
