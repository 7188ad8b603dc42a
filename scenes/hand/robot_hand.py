"""A humanlike robot hand on a stand, and what it does for each Leap sign (seed 002).

The hand is the articulated hand of :mod:`scenes.hand.hand_model` (five fingers, four joints
each) mounted upright on a stand by its wrist, palm towards the viewer.  It is kinematic
(position-controlled joints without dynamics): :meth:`RobotHand.move_towards` moves every
joint towards its target at most :data:`JOINT_SPEED` rad/s and the wrist at most
:data:`WRIST_SPEED` rad/s, as a servo hand would.

The one place that says how each sign is shown:

* :data:`POSTURE_SHAPES` — per posture the curl of each finger (0 straight .. 1 closed, thumb
  first), the spread of the fingers (0 together .. 1 apart) and the thumb's swing (0 across the
  palm .. 1 out to the side); :func:`posture_joints` turns them into joint targets;
* :data:`GESTURE_WRIST_DEG` — per dynamic gesture the wrist's (roll, pitch, yaw) target in
  degrees (roll about the forearm, pitch towards the back of the hand, yaw towards the thumb).
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from scenes.hand.hand_model import FINGERS, PALM_HALF, HandAppearance, HandModel

__all__ = ["POSTURE_SHAPES", "GESTURE_WRIST_DEG", "posture_joints", "RobotHand", "JOINT_SPEED", "WRIST_SPEED"]

JOINT_SPEED = 4.0     # rad/s, each finger joint
WRIST_SPEED = 3.0     # rad/s, each wrist axis
TOLERANCE = np.radians(1.0)

POSTURE_SHAPES: dict[str, tuple[tuple[float, float, float, float, float], float, float]] = {
    "0": ((0.55, 0.5, 0.5, 0.5, 0.5), 0.2, 0.4),
    "1": ((0.9, 0.0, 1.0, 1.0, 1.0), 0.3, 0.1),
    "2": ((0.9, 0.0, 0.0, 1.0, 1.0), 0.9, 0.1),
    "3": ((0.0, 0.0, 0.0, 1.0, 1.0), 0.8, 1.0),
    "4": ((0.9, 0.0, 0.0, 0.0, 0.0), 0.8, 0.0),
    "5": ((0.0, 0.0, 0.0, 0.0, 0.0), 1.0, 1.0),
    "6": ((0.75, 0.0, 0.0, 0.0, 0.65), 0.6, 0.2),
    "7": ((0.75, 0.0, 0.0, 0.65, 0.0), 0.6, 0.2),
    "8": ((0.75, 0.0, 0.65, 0.0, 0.0), 0.6, 0.2),
    "9": ((0.75, 0.65, 0.0, 0.0, 0.0), 0.6, 0.2),
    "A": ((0.1, 1.0, 1.0, 1.0, 1.0), 0.1, 0.35),
    "B": ((0.9, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0),
    "C": ((0.35, 0.35, 0.35, 0.35, 0.35), 0.15, 0.8),
    "L": ((0.0, 0.0, 1.0, 1.0, 1.0), 0.4, 1.0),
    "Y": ((0.0, 1.0, 1.0, 1.0, 0.0), 0.8, 1.0),
    "fist": ((0.8, 1.0, 1.0, 1.0, 1.0), 0.1, 0.0),
}

GESTURE_WRIST_DEG: dict[str, tuple[float, float, float]] = {
    "swipe_left": (0.0, 0.0, 35.0),
    "swipe_right": (0.0, 0.0, -35.0),
    "swipe_up": (0.0, 40.0, 0.0),
    "swipe_down": (0.0, -40.0, 0.0),
    "push": (0.0, 60.0, 0.0),
    "circle": (45.0, 20.0, 0.0),
    "roll_cw": (90.0, 0.0, 0.0),
    "roll_ccw": (-90.0, 0.0, 0.0),
    "wave": (0.0, 0.0, 25.0),
}

# full curl of a long finger's (knuckle, middle, end) joints and of the thumb's three flexions, degrees
_CURL_DEG = np.array([80.0, 95.0, 60.0])
_THUMB_CURL_DEG = np.array([45.0, 35.0, 30.0])
_SPREAD_DEG = {"index": -12.0, "middle": -3.0, "ring": 6.0, "little": 15.0}


def posture_joints(posture: str) -> np.ndarray:
    """The (5, 4) joint targets in radians (rows in ``FINGERS`` order) that show ``posture``."""
    from common.errors import TherbligError

    if posture not in POSTURE_SHAPES:
        raise TherbligError(f"the robot hand has no posture {posture!r}; known: {', '.join(POSTURE_SHAPES)}")
    curls, spread, thumb_out = POSTURE_SHAPES[posture]
    out = np.zeros((5, 4))
    for i, finger in enumerate(FINGERS):
        if finger == "thumb":
            out[i] = [-30.0 + 60.0 * thumb_out, *(curls[0] * _THUMB_CURL_DEG)]
        else:
            out[i] = [spread * _SPREAD_DEG[finger], *(curls[i] * _CURL_DEG)]
    return np.radians(out)


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


class RobotHand:
    """The hand upright on a stand at ``wrist`` (world, m): fingers up, palm facing ``-x``."""

    # hand frame -> world: +x of the hand (thumb side is -x) along world +y, fingers (+y) up,
    # back of the hand (+z) towards world +x
    _MOUNT = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

    def __init__(self, client: int, wrist=(0.0, 0.0, 0.35)):
        self.client = client
        self.wrist = np.asarray(wrist, dtype=float)
        self.model = HandModel(client, HandAppearance(scale=1.0, skin_rgb=(0.78, 0.80, 0.84),
                                                      sleeve_rgb=(0.25, 0.27, 0.30)))
        stand = p.createVisualShape(p.GEOM_CYLINDER, radius=0.03, length=float(self.wrist[2]) - 0.1,
                                    rgbaColor=[0.3, 0.3, 0.32, 1.0], physicsClientId=client)
        self.stand = p.createMultiBody(0.0, -1, stand, [self.wrist[0], self.wrist[1], (self.wrist[2] - 0.1) / 2],
                                       physicsClientId=client)
        self.joints = posture_joints("5")
        self.wrist_angles = np.zeros(3)
        self._apply()

    def _apply(self) -> None:
        R = self._MOUNT @ _rot(1, self.wrist_angles[0]) @ _rot(0, self.wrist_angles[1]) @ _rot(2, self.wrist_angles[2])
        palm = self.wrist + R @ np.array([0.0, PALM_HALF[1] + 0.02, 0.0])
        quat = _quat(R)
        self.model.set_pose(palm, quat)
        self.model.set_joints({f: tuple(self.joints[i]) for i, f in enumerate(FINGERS)})

    def move_towards(self, joints, wrist, dt: float) -> bool:
        """One control period ``dt`` towards the targets; True once every joint is there.

        ``joints``: (5, 4) finger joint targets (radians), or ``None`` to keep the fingers."""
        joints = self.joints if joints is None else np.asarray(joints, dtype=float)
        wrist = np.asarray(wrist, dtype=float)
        def step(q, target, speed):
            return q + np.clip(target - q, -speed * dt, speed * dt)
        self.joints = step(self.joints, joints, JOINT_SPEED)
        self.wrist_angles = step(self.wrist_angles, wrist, WRIST_SPEED)
        self._apply()
        return bool(np.all(np.abs(self.joints - joints) < TOLERANCE)
                    and np.all(np.abs(self.wrist_angles - wrist) < TOLERANCE))

    def remove(self) -> None:
        self.model.remove()
        p.removeBody(self.stand, physicsClientId=self.client)


def _quat(R: np.ndarray) -> list[float]:
    """Quaternion (x, y, z, w) of a rotation matrix."""
    w = np.sqrt(max(0.0, 1.0 + np.trace(R))) / 2.0
    if w > 1e-6:
        return [(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w]
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = np.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k])) * 2.0
    q = np.zeros(4)
    q[i] = s / 4.0
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    q[3] = (R[k, j] - R[j, k]) / s
    return q.tolist()
