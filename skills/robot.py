"""The robot interface that every skill is written against.

Skills never import PyBullet: they talk to an :class:`Arm` (joint state, limits, forward
and inverse kinematics, non-blocking joint-trajectory execution), its :class:`Gripper`
and its :class:`Camera` objects.  ``scenes`` implements these protocols for simulated
robots; a driver for a real arm would implement the same protocols.

Conventions
-----------
* Units are SI: metres, radians, seconds, newtons.
* Poses are given in the world frame.  Orientation quaternions are ``(x, y, z, w)``.
* The *tool centre point* (TCP) is the point midway between the gripper's fingertips.
* Depth images hold metric depth along the optical axis (``z`` of the camera frame).
  The camera frame follows the computer-vision convention: ``x`` right, ``y`` down,
  ``z`` forward (into the scene).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "JointLimits",
    "Pose",
    "CameraIntrinsics",
    "RGBDImage",
    "Camera",
    "Gripper",
    "Arm",
    "MotionEvent",
    "MotionObserver",
]


@dataclass(frozen=True)
class JointLimits:
    """Position, velocity, acceleration and jerk limits of each joint (arrays of length dof)."""

    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    max_jerk: np.ndarray

    @property
    def dof(self) -> int:
        return int(len(self.lower))

    def contains(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))


@dataclass(frozen=True)
class Pose:
    """A rigid-body pose: ``position`` (3,) in metres and ``orientation`` (x, y, z, w)."""

    position: np.ndarray
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position, dtype=float).reshape(3))
        q = np.asarray(self.orientation, dtype=float).reshape(4)
        object.__setattr__(self, "orientation", q / np.linalg.norm(q))

    def matrix(self) -> np.ndarray:
        """The 4 × 4 homogeneous transform of this pose."""
        x, y, z, w = self.orientation
        rot = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        out = np.eye(4)
        out[:3, :3] = rot
        out[:3, 3] = self.position
        return out


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an image of ``width`` × ``height`` pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass
class RGBDImage:
    """One colour-and-depth frame with the calibration needed to back-project it."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metres along the optical axis
    intrinsics: CameraIntrinsics
    world_from_camera: np.ndarray  # (4, 4); camera frame: x right, y down, z forward
    timestamp: float = 0.0

    def backproject(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
        """World points (N, 3) of pixel columns ``u`` and rows ``v`` (pixel centres at integers)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        v = np.atleast_1d(np.asarray(v, dtype=float))
        if depth is None:
            depth = self.depth[np.clip(np.round(v).astype(int), 0, self.intrinsics.height - 1),
                               np.clip(np.round(u).astype(int), 0, self.intrinsics.width - 1)]
        z = np.atleast_1d(np.asarray(depth, dtype=float))
        k = self.intrinsics
        pts_cam = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z, np.ones_like(z)], axis=0)
        return (self.world_from_camera @ pts_cam)[:3].T


@runtime_checkable
class Camera(Protocol):
    """A calibrated RGB-D camera (fixed in the world or carried by the robot)."""

    name: str

    def capture(self) -> RGBDImage:
        """Render or read one frame; the extrinsics are those at the time of capture."""
        ...


@runtime_checkable
class Gripper(Protocol):
    """A parallel-jaw gripper driven by position with a force limit."""

    max_width: float

    def open(self) -> None:
        """Start opening to ``max_width`` (non-blocking)."""
        ...

    def close(self) -> None:
        """Start closing with the gripper's force limit (non-blocking)."""
        ...

    def width(self) -> float:
        """Current distance between the finger pads in metres."""
        ...

    def is_moving(self) -> bool:
        """True while the fingers are still travelling."""
        ...

    def finger_contact(self) -> bool:
        """True when both finger pads touch an object (as a tactile or force sensor would tell)."""
        ...


@dataclass(frozen=True)
class MotionEvent:
    """What an arm tells its observers (:meth:`Arm.add_observer`), in the robot's clock.

    ``kind`` is one of

    * ``"start"``: the arm starts following ``trajectory`` (``cause`` ``"execute"`` for a
      commanded trajectory, ``"stop"`` for the stop it plans itself); ``time`` is its time 0;
    * ``"step"``: one control step is about to be executed (a physics step in simulation, a
      control cycle on a driver); ``positions`` and ``velocities`` are the joint state measured
      at ``time``, ``trajectory`` the one being followed (``None`` while the arm holds still);
    * ``"end"``: the arm no longer follows ``trajectory``: at the first control step at or after
      its duration, or ``preempted`` when a new command or a stop replaced it before that.

    Each trajectory gets exactly one ``"start"`` and, once it is over, one ``"end"``.
    """

    kind: str
    time: float
    trajectory: object | None = None
    cause: str = ""
    preempted: bool = False
    positions: np.ndarray | None = None
    velocities: np.ndarray | None = None


#: ``observer(event)``; it must not command the arm (it watches, as a benchmark or a safety
#: monitor does).  An exception it raises propagates to whoever advanced the clock.
MotionObserver = Callable[[MotionEvent], None]


@runtime_checkable
class Arm(Protocol):
    """A serial arm with a gripper and cameras.

    Motion is non-blocking: :meth:`execute` starts a trajectory and returns at once; whoever
    owns the clock (the simulation loop or a real-time driver) advances it, and callers poll
    :meth:`is_executing`.  This lets behaviours return RUNNING while the arm moves.
    """

    name: str
    joint_names: tuple[str, ...]
    limits: JointLimits
    gripper: Gripper
    cameras: Mapping[str, Camera]

    def time(self) -> float:
        """The robot's clock in seconds (simulation time in simulation)."""
        ...

    def joint_positions(self) -> np.ndarray:
        ...

    def joint_velocities(self) -> np.ndarray:
        ...

    def forward_kinematics(self, q: np.ndarray) -> Pose:
        """Pose of the TCP in the world frame at configuration ``q``."""
        ...

    def inverse_kinematics(self, pose: Pose, seed: np.ndarray | None = None) -> np.ndarray:
        """A configuration within the joint limits that reaches ``pose``, closest to ``seed``.

        Raises :class:`skills.errors.UnreachableError` when there is none.
        """
        ...

    def execute(self, trajectory) -> None:
        """Start following a :class:`skills.motion.trajectory.JointTrajectory` (non-blocking).

        The trajectory must start at the current joint state; it replaces any motion under way.
        """
        ...

    def is_executing(self) -> bool:
        ...

    def stop(self) -> None:
        """Abandon the current motion and come to rest within the jerk limits."""
        ...

    def add_observer(self, observer: MotionObserver) -> None:
        """Call ``observer(event)`` with a :class:`MotionEvent` per trajectory start and end and
        per executed control step, until :meth:`remove_observer`."""
        ...

    def remove_observer(self, observer: MotionObserver) -> None:
        """Stop calling ``observer`` (it must have been added)."""
        ...
