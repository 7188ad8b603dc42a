"""The Universal Robots UR3 (CB3) with a parallel-jaw gripper, from its published DH table.

Every figure of the model lives in the constants below (see scenes/robots/README.md for their
sources); change one there and both the numpy kinematics and the PyBullet body follow.
:data:`ROBOT` is the arm as the registry (:data:`scenes.robots.ROBOTS`) lists it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenes.robots.dh import DHChain, DHJoint, inertial_xml, urdf_file, urdf_from_dh
from scenes.robots.kinematics import IKSettings
from scenes.robots.model import ArmModel, CameraMount
from skills.robot import JointLimits

__all__ = [
    "UR3_DH",
    "UR3_LINK_MASSES",
    "UR3_JOINT_RANGE",
    "UR3_MAX_VELOCITY",
    "UR3_MAX_ACCELERATION",
    "UR3_MAX_JERK",
    "UR3_JOINT_NAMES",
    "GRIPPER",
    "GripperSpec",
    "UR3_HOME",
    "UR3_IK",
    "WRIST_CAMERA",
    "ROBOT",
    "ur3_joints",
    "ur3_chain",
    "ur3_limits",
    "ur3_urdf",
    "ur3_urdf_path",
    "ur3_model",
    "ur3_branch",
]

# --- Published by Universal Robots (CB3 UR3): standard DH, theta offsets 0 ----------------
#: (a [m], d [m], alpha [rad]) of joints 1–6.
UR3_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.1519, math.pi / 2),
    (-0.24365, 0.0, 0.0),
    (-0.21325, 0.0, 0.0),
    (0.0, 0.11235, math.pi / 2),
    (0.0, 0.08535, -math.pi / 2),
    (0.0, 0.0819, 0.0),
)
#: Link masses [kg] of links 1–6.
UR3_LINK_MASSES: tuple[float, ...] = (2.0, 3.42, 1.26, 0.8, 0.8, 0.35)
#: Joint range: ±360° on every joint [rad].
UR3_JOINT_RANGE: float = 2.0 * math.pi
#: Maximum joint speed [rad/s]: 180 °/s on joints 1–3, 360 °/s on joints 4–6.
UR3_MAX_VELOCITY: tuple[float, ...] = (math.pi,) * 3 + (2.0 * math.pi,) * 3

# --- Not published as joint figures: conservative choices of this project ----------------
#: Joint acceleration limit [rad/s²] (all joints).
UR3_MAX_ACCELERATION: float = 5.0
#: Joint jerk limit [rad/s³] (all joints).
UR3_MAX_JERK: float = 50.0

# --- Simulation-only figures (simplified geometry, actuator strength) --------------------
#: Capsule radii [m] of links 1–6 (rough outer size of the UR3's tubes and joint housings).
UR3_LINK_RADII: tuple[float, ...] = (0.045, 0.04, 0.035, 0.032, 0.032, 0.032)
#: Maximum joint torque [N m] the simulated drives may apply.  Deliberately stronger than the
#: real UR3 (56/56/28/12/12/12 N m) so that trajectory tracking is stiff; PyBullet's position
#: control is a velocity-level constraint, so this bounds forces, not accuracy.
UR3_SIM_MAX_TORQUE: tuple[float, ...] = (150.0, 150.0, 150.0, 50.0, 50.0, 50.0)

#: Home configuration [rad]: on the IK branch of :func:`ur3_branch` (elbow up), tool pointing
#: down at about (-0.12, -0.12, 0.30) m from the base, behind a workspace in front of the arm
#: (+x), so that a camera above that workspace sees all of it.
UR3_HOME: tuple[float, ...] = (0.0619, -2.2153, 1.7260, -1.0815, -1.5708, 1.6327)

#: Inverse-kinematics settings (damped least squares with seeded restarts, see
#: :class:`scenes.robots.kinematics.IKSettings`): 10 µm and 0.1 mrad; 60 iterations per attempt,
#: 12 restarts drawn in ±π, 30 draws per restart to start on the branch, damping 1e-3, joint
#: steps of at most 0.4 rad; a solution within 1 rad of the seed is taken at once; an attempt
#: still 1 cm off after 25 iterations is abandoned.
UR3_IK = IKSettings(position_tolerance=1e-5, orientation_tolerance=1e-4, max_iterations=60, restarts=12,
                    branch_draws=30, damping=1e-3, max_step=0.4, near_seed=1.0, give_up_after=25,
                    give_up_error=0.01, restart_range=math.pi, seed=0)

UR3_JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3",
)


@dataclass(frozen=True)
class GripperSpec:
    """A two-finger parallel-jaw gripper mounted on the flange (flange frame: z out of the tool).

    Each finger slides on a prismatic joint from 0 (pads touching) to ``max_width / 2``; the
    inner faces of the finger boxes are the pads.  All lengths in metres.
    """

    max_width: float = 0.085  # opening between the pads (a 5 cm cube leaves 17.5 mm each side)
    force: float = 30.0  # N, force limit of each finger's position drive
    finger_speed: float = 0.08  # m/s of each finger (closing speed of the jaw: twice that)
    pad_friction: float = 1.2  # lateral friction coefficient of the finger pads
    palm_size: tuple[float, float, float] = (0.05, 0.11, 0.03)  # x, y (opening axis), z
    palm_mass: float = 0.4
    finger_size: tuple[float, float, float] = (0.022, 0.012, 0.05)  # x, y (thickness), z (length)
    finger_mass: float = 0.05
    tcp_above_tip: float = 0.015  # the TCP sits this far above the fingertips, between the pads

    @property
    def tcp_offset(self) -> float:
        """Distance from the flange to the TCP along the flange's z axis."""
        return self.palm_size[2] + self.finger_size[2] - self.tcp_above_tip

    def flange_from_tcp(self) -> np.ndarray:
        out = np.eye(4)
        out[2, 3] = self.tcp_offset
        return out


#: The gripper every UR3 of this project carries.
GRIPPER = GripperSpec()

#: Eye-in-hand camera mount in the flange frame: position [m] and the point on the tool axis it
#: looks at (it sits beside the palm, off the finger axis, tilted towards the jaw).
WRIST_CAMERA_POSITION: tuple[float, float, float] = (0.05, 0.0, 0.035)
WRIST_CAMERA_LOOK_AT: tuple[float, float, float] = (0.0, 0.0, 0.20)
#: The eye-in-hand RGB-D camera: 160 × 160 pixels, 60° vertical field of view, depth 0.02–1.5 m;
#: image "up" is the flange's +x side (the side the camera sits on).
WRIST_CAMERA = CameraMount("wrist", link="flange", position=WRIST_CAMERA_POSITION, look_at=WRIST_CAMERA_LOOK_AT,
                           up=(1.0, 0.0, 0.0), size=(160, 160), fov_deg=60.0, near=0.02, far=1.5)


def ur3_joints() -> tuple[DHJoint, ...]:
    return tuple(
        DHJoint(a=a, d=d, alpha=alpha, lower=-UR3_JOINT_RANGE, upper=UR3_JOINT_RANGE,
                max_velocity=v, max_effort=f, mass=m, radius=r)
        for (a, d, alpha), m, v, r, f in zip(UR3_DH, UR3_LINK_MASSES, UR3_MAX_VELOCITY, UR3_LINK_RADII,
                                             UR3_SIM_MAX_TORQUE)
    )


def ur3_chain(world_from_base: np.ndarray | None = None, gripper: GripperSpec = GRIPPER) -> DHChain:
    """The UR3's numpy kinematics with the gripper's TCP."""
    return DHChain(ur3_joints(), world_from_base=world_from_base, flange_from_tcp=gripper.flange_from_tcp())


def ur3_limits() -> JointLimits:
    n = len(UR3_DH)
    return JointLimits(
        lower=np.full(n, -UR3_JOINT_RANGE),
        upper=np.full(n, UR3_JOINT_RANGE),
        max_velocity=np.array(UR3_MAX_VELOCITY),
        max_acceleration=np.full(n, UR3_MAX_ACCELERATION),
        max_jerk=np.full(n, UR3_MAX_JERK),
    )


def _box_link(name: str, size, centre, mass: float, rgba: str) -> str:
    sx, sy, sz = size
    origin = f'<origin xyz="{centre[0]!r} {centre[1]!r} {centre[2]!r}" rpy="0 0 0"/>'
    inertia = (mass * (sy * sy + sz * sz) / 12, mass * (sx * sx + sz * sz) / 12, mass * (sx * sx + sy * sy) / 12)
    geometry = f'<box size="{sx!r} {sy!r} {sz!r}"/>'
    return (f'<link name="{name}">{inertial_xml(mass, inertia, origin)}'
            f'<visual>{origin}<geometry>{geometry}</geometry>'
            f'<material name="{name}_mat"><color rgba="{rgba}"/></material></visual>'
            f"<collision>{origin}<geometry>{geometry}</geometry></collision></link>")


def gripper_urdf(spec: GripperSpec = GRIPPER) -> str:
    """Links ``palm``, ``finger_left``, ``finger_right`` and their joints, rooted at ``flange``."""
    px, py, pz = spec.palm_size
    fx, fy, fz = spec.finger_size
    half = spec.max_width / 2.0
    parts = [
        _box_link("palm", spec.palm_size, (0.0, 0.0, pz / 2), spec.palm_mass, "0.2 0.2 0.22 1"),
        '<joint name="palm_joint" type="fixed"><parent link="flange"/><child link="palm"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/></joint>',
    ]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        parts.append(_box_link(f"finger_{side}", spec.finger_size, (0.0, sign * fy / 2, fz / 2),
                               spec.finger_mass, "0.35 0.35 0.38 1"))
        parts.append(
            f'<joint name="finger_{side}_joint" type="prismatic"><parent link="palm"/><child link="finger_{side}"/>'
            f'<origin xyz="0 0 {pz!r}" rpy="0 0 0"/><axis xyz="0 {sign!r} 0"/>'
            f'<limit lower="0" upper="{half!r}" effort="{spec.force!r}" velocity="{spec.finger_speed!r}"/>'
            f'<dynamics damping="0" friction="0"/></joint>'
        )
    return "\n".join(parts)


def ur3_urdf(gripper: GripperSpec = GRIPPER) -> str:
    """URDF text of the UR3 with its gripper (base at the URDF origin)."""
    return urdf_from_dh("ur3", ur3_chain(gripper=gripper), base_radius=0.064, base_height=0.04,
                        base_mass=2.0, tool_xml=gripper_urdf(gripper))


def ur3_urdf_path(gripper: GripperSpec = GRIPPER) -> str:
    """Path of a (cached) URDF file of :func:`ur3_urdf`."""
    return urdf_file(ur3_urdf(gripper), stem="ur3")


def ur3_branch(floor_z: float = 0.0, elbow_clearance: float = 0.10, wrist_clearance: float = 0.10,
               wrist_sign: float = -1.0, shoulder_sign: float = -1.0):
    """The UR3's IK branch test (``ArmModel.branch``; ``ik_branch`` of the simulated arm).

    The UR3 reaches a pose in up to eight ways (shoulder × elbow × wrist).  Keeping IK on one of
    them makes consecutive answers continuous, so no move swings the arm through the workspace.
    Accepted configurations have

    * the elbow above the line from shoulder to wrist 1 in the arm's vertical plane (elbow up);
    * ``wrist_sign * sin(q5) > 0`` and the arm on the ``shoulder_sign`` side of the joint-2 axis
      (the sign of ``(z1 × outward) · z``).  The default pair (-1, -1) keeps wrist 1 on the base
      side of the tool: tool-down poses 0.20–0.40 m from the base axis and up to 0.275 m above
      the table are all on it (the two mixed pairs lose the far, high part of that workspace);
    * the elbow (DH frame 2) ``elbow_clearance`` and wrist joints (frames 3–5)
      ``wrist_clearance`` above ``floor_z`` (metres, world z).
    """

    def on_branch(q: np.ndarray, frames) -> bool:
        if wrist_sign * math.sin(q[4]) <= 1e-3:
            return False
        s, e, w = frames[1][:3, 3], frames[2][:3, 3], frames[3][:3, 3]
        out = w[:2] - s[:2]
        norm = math.hypot(out[0], out[1])
        if norm < 1e-6:  # wrist straight above the shoulder: measure along the upper arm
            out, norm = e[:2] - s[:2], max(math.hypot(*(e[:2] - s[:2])), 1e-9)
        h = out / norm
        if shoulder_sign:
            z1 = frames[1][:3, 2]
            if shoulder_sign * (z1[0] * h[1] - z1[1] * h[0]) <= 0.0:
                return False
        # 2-D cross product in the arm plane (outward, up): positive when the elbow is above the line
        wx, wz = float(h @ (w[:2] - s[:2])), w[2] - s[2]
        ex, ez = float(h @ (e[:2] - s[:2])), e[2] - s[2]
        elbow_up = wx * ez - wz * ex > 0.0
        return bool(elbow_up and e[2] >= floor_z + elbow_clearance
                    and min(frames[k][2, 3] for k in (3, 4, 5)) >= floor_z + wrist_clearance)

    on_branch.__doc__ = (f"elbow up, wrist on the base side, elbow {elbow_clearance} m and wrist "
                         f"{wrist_clearance} m above z = {floor_z}")
    return on_branch


def ur3_model(gripper: GripperSpec = GRIPPER) -> ArmModel:
    """The UR3 with its gripper as one :class:`~scenes.robots.dh.ArmModel`."""
    return ArmModel(
        name="ur3",
        joints=ur3_joints(),
        joint_names=UR3_JOINT_NAMES,
        limits=ur3_limits(),
        flange_from_tcp=gripper.flange_from_tcp(),
        urdf_path=lambda: ur3_urdf_path(gripper),
        max_torque=UR3_SIM_MAX_TORQUE,
        gripper=gripper,
        title="UR3",
        home=UR3_HOME,
        ik=UR3_IK,
        branch=ur3_branch,
        cameras=(WRIST_CAMERA,),
    )


#: The UR3 with its gripper, as the registry lists it.
ROBOT = ur3_model()
