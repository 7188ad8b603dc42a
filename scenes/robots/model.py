"""What a robot file gives: an arm (:class:`ArmModel`) or a mobile base, as plain data.

A robot file (``ur3.py``, ``pioneer.py``, …) builds one of these from its published figures and
exports it as ``ROBOT``; :mod:`scenes.robots` lists every ``ROBOT`` in ``ROBOTS``.  Nothing here
needs PyBullet: the simulator (:mod:`scenes.sim`) and a real-robot driver read the same data.
Field by field, with units and conventions: ``scenes/robots/README.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from scenes.robots.dh import DHChain, DHJoint
from scenes.robots.kinematics import BranchTest, IKSettings
from skills.errors import ConfigurationError

__all__ = ["ArmModel", "CameraMount"]


@dataclass(frozen=True)
class CameraMount:
    """An RGB-D camera the robot carries, fixed to one of its URDF links.

    ``position`` [m] lies in the link's frame and the camera looks at ``look_at`` (same frame);
    ``up`` is the link-frame direction that points up in the image.  ``size`` is (width,
    height) in pixels, ``fov_deg`` the vertical field of view, ``near``/``far`` the depth range [m].
    """

    name: str
    link: str
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    size: tuple[int, int] = (160, 160)
    fov_deg: float = 60.0
    near: float = 0.02
    far: float = 1.5


@dataclass(frozen=True)
class ArmModel:
    """Everything a simulator or a driver needs of one arm.

    ``joints`` are the DH rows (with limits and link bodies), ``joint_names`` their names,
    ``limits`` the position, speed, acceleration and jerk limits (a
    :class:`skills.robot.JointLimits`), ``flange_from_tcp`` the tool centre point in the flange
    frame, ``urdf_path()`` a file whose joints ``joint_1 … joint_n`` follow ``joints``,
    ``max_torque`` the simulated drives' force limits and ``gripper`` the gripper's specification
    (or ``None``).  ``home`` is the start configuration [rad], ``ik`` the IK solver's settings,
    ``branch(floor_z=…)`` builds the IK branch test for a scene whose floor or table top is at
    ``floor_z`` (or is ``None``: any configuration), ``cameras`` the cameras it carries.
    """

    name: str
    joints: tuple[DHJoint, ...]
    joint_names: tuple[str, ...]
    limits: object  # skills.robot.JointLimits
    flange_from_tcp: np.ndarray
    urdf_path: Callable[[], str]
    max_torque: tuple[float, ...]
    gripper: object = None
    title: str = ""
    home: tuple[float, ...] | None = None
    ik: IKSettings = IKSettings()
    branch: Callable[..., BranchTest] | None = None
    cameras: tuple[CameraMount, ...] = field(default_factory=tuple)
    kind: str = "arm"

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def label(self) -> str:
        """How messages name the robot (``title``, else ``name``)."""
        return self.title or self.name

    def chain(self, world_from_base: np.ndarray | None = None) -> DHChain:
        return DHChain(self.joints, world_from_base=world_from_base, flange_from_tcp=self.flange_from_tcp)

    def home_q(self) -> np.ndarray:
        """The home configuration (zeros when the file gives none)."""
        return np.zeros(self.dof) if self.home is None else np.array(self.home, dtype=float)

    def ik_branch(self, floor_z: float = 0.0) -> BranchTest | None:
        """The IK branch test for a floor at ``floor_z`` (``None`` when the robot has none)."""
        return None if self.branch is None else self.branch(floor_z=floor_z)

    def camera(self, name: str) -> CameraMount:
        for mount in self.cameras:
            if mount.name == name:
                return mount
        raise ConfigurationError(f"{self.label} carries no camera {name!r}; it carries "
                                 f"{', '.join(m.name for m in self.cameras) or 'none'}")
