"""The Barrett WAM (7 DOF), carrying the external magnet that holds the endoscope mini-camera.

Every figure of the model lives in the constants below (sources: ``shared/facts/robots.md``, the
WAM Arm User's Manual); change one there and the numpy kinematics
(:mod:`scenes.robots.wam_kinematics`) and the PyBullet body both follow.  Link bodies are
capsules (see :mod:`scenes.robots.dh`); the tool is a cylindrical permanent magnet on the
flange whose outer face is the TCP, its axis along the flange's ``z``.
"""

from __future__ import annotations

import math

import numpy as np

from scenes.robots.dh import DHChain, DHJoint, inertial_xml, urdf_file, urdf_from_dh
from scenes.robots.model import ArmModel
from skills.robot import JointLimits

__all__ = [
    "WAM_DH",
    "WAM_JOINT_LOWER",
    "WAM_JOINT_UPPER",
    "WAM_MAX_VELOCITY",
    "WAM_MAX_ACCELERATION",
    "WAM_MAX_JERK",
    "WAM_LINK_MASSES",
    "WAM_JOINT_NAMES",
    "WAM_HOME",
    "MAGNET_RADIUS",
    "MAGNET_LENGTH",
    "wam_joints",
    "wam_chain",
    "wam_limits",
    "wam_urdf",
    "wam_urdf_path",
    "wam_model",
    "ROBOT",
]

# --- Published (WAM Arm User's Manual, Spong DH; theta offsets 0) -------------------------
#: (a [m], d [m], alpha [rad]) of joints 1–7.
WAM_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.045, 0.55, -math.pi / 2),
    (-0.045, 0.0, math.pi / 2),
    (0.0, 0.3, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.0, 0.06, 0.0),
)
#: Joint limits [rad] of joints 1–7.
WAM_JOINT_LOWER: tuple[float, ...] = (-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0)
WAM_JOINT_UPPER: tuple[float, ...] = (2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0)

# --- The motion limits: not published per joint; conservative choices of this project ------
# These are the one place the WAM's motion limits live.  Skills plan with them (ruckig) and the
# endoscope benchmark checks every commanded step against them.
#: Joint speed limit [rad/s] (all joints).
WAM_MAX_VELOCITY: float = 1.0
#: Joint acceleration limit [rad/s²] (all joints).
WAM_MAX_ACCELERATION: float = 3.0
#: Joint jerk limit [rad/s³] (all joints).
WAM_MAX_JERK: float = 30.0

# --- Approximate figures (total arm mass about 27 kg; simplified geometry) ------------------
#: Link masses [kg] of links 1–7 (sum 25 kg plus the 2 kg base ≈ the published 27 kg total).
WAM_LINK_MASSES: tuple[float, ...] = (5.0, 4.0, 4.5, 2.5, 4.0, 3.0, 2.0)
#: Capsule radii [m] of links 1–7 (rough outer size of the WAM's links, simulation only).
WAM_LINK_RADII: tuple[float, ...] = (0.07, 0.07, 0.05, 0.05, 0.045, 0.04, 0.035)
#: Maximum joint torque [N m] of the simulated drives (stiff tracking; not the real WAM's).
WAM_SIM_MAX_TORQUE: tuple[float, ...] = (300.0, 300.0, 200.0, 150.0, 60.0, 60.0, 30.0)

#: The external permanent magnet on the flange: a cylinder [m] and its mass [kg].
MAGNET_RADIUS: float = 0.025
MAGNET_LENGTH: float = 0.04
MAGNET_MASS: float = 0.6

WAM_JOINT_NAMES: tuple[str, ...] = (
    "base_yaw", "shoulder_pitch", "shoulder_yaw", "elbow", "wrist_yaw", "wrist_pitch", "wrist_roll",
)

#: A configuration clear of every joint limit, elbow bent, flange pointing down (rad).
WAM_HOME: tuple[float, ...] = (0.0, 0.6, 0.0, 1.9, 0.0, 0.65, 0.0)


def wam_joints() -> tuple[DHJoint, ...]:
    return tuple(
        DHJoint(a=a, d=d, alpha=alpha, lower=lo, upper=hi, max_velocity=WAM_MAX_VELOCITY, max_effort=f,
                mass=m, radius=r)
        for (a, d, alpha), lo, hi, m, r, f in zip(WAM_DH, WAM_JOINT_LOWER, WAM_JOINT_UPPER, WAM_LINK_MASSES,
                                                  WAM_LINK_RADII, WAM_SIM_MAX_TORQUE)
    )


def magnet_flange_from_tcp() -> np.ndarray:
    """The TCP: centre of the magnet's outer face, on the flange's ``z`` axis."""
    out = np.eye(4)
    out[2, 3] = MAGNET_LENGTH
    return out


def wam_chain(world_from_base: np.ndarray | None = None) -> DHChain:
    """The WAM's numpy DH kinematics with the magnet's face as TCP."""
    return DHChain(wam_joints(), world_from_base=world_from_base, flange_from_tcp=magnet_flange_from_tcp())


def wam_limits() -> JointLimits:
    n = len(WAM_DH)
    return JointLimits(
        lower=np.array(WAM_JOINT_LOWER, dtype=float),
        upper=np.array(WAM_JOINT_UPPER, dtype=float),
        max_velocity=np.full(n, WAM_MAX_VELOCITY),
        max_acceleration=np.full(n, WAM_MAX_ACCELERATION),
        max_jerk=np.full(n, WAM_MAX_JERK),
    )


def magnet_urdf() -> str:
    """The magnet link (a cylinder along the flange's ``z``), rooted at ``flange``."""
    r, h, m = MAGNET_RADIUS, MAGNET_LENGTH, MAGNET_MASS
    origin = f'<origin xyz="0 0 {h / 2!r}" rpy="0 0 0"/>'
    ixy = m * (3 * r * r + h * h) / 12.0
    geometry = f'<cylinder radius="{r!r}" length="{h!r}"/>'
    return (f'<link name="magnet">{inertial_xml(m, (ixy, ixy, 0.5 * m * r * r), origin)}'
            f'<visual>{origin}<geometry>{geometry}</geometry>'
            f'<material name="magnet_mat"><color rgba="0.55 0.56 0.6 1"/></material></visual>'
            f"<collision>{origin}<geometry>{geometry}</geometry></collision></link>"
            '<joint name="magnet_joint" type="fixed"><parent link="flange"/><child link="magnet"/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/></joint>')


def wam_urdf() -> str:
    """URDF text of the WAM with its magnet (base at the URDF origin)."""
    return urdf_from_dh("wam", wam_chain(), base_radius=0.1, base_height=0.05, base_mass=2.0,
                        tool_xml=magnet_urdf(), rgba="0.85 0.85 0.87 1")


def wam_urdf_path() -> str:
    """Path of a (cached) URDF file of :func:`wam_urdf`."""
    return urdf_file(wam_urdf(), stem="wam")


def wam_model() -> ArmModel:
    """The WAM with its magnet as one :class:`~scenes.robots.model.ArmModel`.

    Its IK for the magnet rig is :class:`scenes.robots.wam_kinematics.WamKinematics` (null space
    kept away from the joint limits); the generic solver the simulated arm builds also works.
    """
    return ArmModel(
        name="wam",
        title="Barrett WAM",
        home=WAM_HOME,
        joints=wam_joints(),
        joint_names=WAM_JOINT_NAMES,
        limits=wam_limits(),
        flange_from_tcp=magnet_flange_from_tcp(),
        urdf_path=wam_urdf_path,
        max_torque=WAM_SIM_MAX_TORQUE,
        gripper=None,
    )


#: The WAM as the robot registry would list it (``scenes.robots.ROBOTS``; not registered yet).
ROBOT = wam_model()
