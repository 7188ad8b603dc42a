"""An articulated right hand in PyBullet: palm, wrist, sleeve cuff and five jointed fingers.

The hand is purely kinematic (no mass, no collision shapes): the demonstrator places it
with :meth:`HandModel.set_pose` and shapes it with :meth:`HandModel.set_joints`.  Hand
frame: origin at the palm centre, ``+y`` along the fingers, ``+z`` out of the back of the
hand (towards the top camera when the palm faces the desk), thumb on the ``-x`` side.

Each long finger has four joints (abduction, then flexion at the knuckle, middle and end
joints), the thumb likewise (swing, then three flexions).  Positive flexion curls a finger
towards the palm.  Sizes are those of an adult hand times ``scale``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

SLEEVE_LINK = 1   # link index of the shirt cuff (not skin)
FINGERS = ("thumb", "index", "middle", "ring", "little")
JOINTS_PER_FINGER = 4

# Nominal geometry in metres (scale 1.0).
PALM_HALF = (0.0425, 0.0475, 0.0125)
WRIST = dict(radius=0.027, length=0.055)
SLEEVE = dict(radius=0.036, length=0.09)
# finger: (knuckle x, knuckle y, knuckle z), phalanx lengths, radius, base yaw (deg), base roll (deg)
FINGER_GEOMETRY = {
    "index": ((-0.029, 0.046, 0.0), (0.042, 0.025, 0.020), 0.0090, 0.0, 0.0),
    "middle": ((-0.0095, 0.048, 0.0), (0.046, 0.028, 0.022), 0.0092, 0.0, 0.0),
    "ring": ((0.0095, 0.046, 0.0), (0.043, 0.027, 0.021), 0.0087, 0.0, 0.0),
    "little": ((0.029, 0.041, 0.0), (0.034, 0.020, 0.018), 0.0078, 0.0, 0.0),
    "thumb": ((-0.036, -0.018, -0.006), (0.040, 0.032, 0.027), 0.0105, 40.0, -50.0),
}


def _quat_x(deg: float) -> list[float]:
    return list(p.getQuaternionFromEuler([np.radians(deg), 0.0, 0.0]))


@dataclass(frozen=True)
class HandAppearance:
    """What differs between demonstrators: size (x nominal) and skin colour (RGB 0..1)."""

    scale: float = 1.0
    skin_rgb: tuple[float, float, float] = (0.90, 0.69, 0.56)
    sleeve_rgb: tuple[float, float, float] = (0.35, 0.36, 0.38)


class HandModel:
    """One hand in the physics client ``client``; ``remove()`` deletes it."""

    def __init__(self, client: int, appearance: HandAppearance = HandAppearance()):
        if not 0.5 <= appearance.scale <= 1.6:
            raise ValueError(f"hand scale must lie in [0.5, 1.6], got {appearance.scale}")
        self.client = client
        self.appearance = appearance
        self._joint_of: dict[str, list[int]] = {}
        self._tip_link: dict[str, tuple[int, float]] = {}
        self.body = self._build()
        self.n_joints = p.getNumJoints(self.body, physicsClientId=client)

    # -- construction --------------------------------------------------------------------
    def _build(self) -> int:
        s = self.appearance.scale
        c = self.client
        skin = list(self.appearance.skin_rgb) + [1.0]
        sleeve = list(self.appearance.sleeve_rgb) + [1.0]
        palm_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[h * s for h in PALM_HALF],
                                       rgbaColor=skin, physicsClientId=c)
        masses, cols, vis, pos, orn, parents, types, axes = [], [], [], [], [], [], [], []

        def capsule(radius: float, length: float, rgba, vpos, vorn) -> int:
            return p.createVisualShape(p.GEOM_CAPSULE, radius=radius, length=length, rgbaColor=rgba,
                                       visualFramePosition=list(vpos), visualFrameOrientation=list(vorn),
                                       physicsClientId=c)

        def add(parent: int, position, orientation, visual: int, jtype, axis) -> int:
            masses.append(0.0)
            cols.append(-1)
            vis.append(visual)
            pos.append(list(position))
            orn.append(list(orientation))
            parents.append(parent)
            types.append(jtype)
            axes.append(list(axis))
            return len(masses)  # link index + 1 == the parent index children use

        along_minus_y = _quat_x(90.0)   # capsule z axis -> -y
        along_y = _quat_x(-90.0)        # capsule z axis -> +y
        wrist_vis = capsule(WRIST["radius"] * s, WRIST["length"] * s, skin,
                            (0, -WRIST["length"] * s / 2, 0), along_minus_y)
        add(0, (0, -PALM_HALF[1] * s, 0), (0, 0, 0, 1), wrist_vis, p.JOINT_FIXED, (0, 0, 1))
        sleeve_vis = capsule(SLEEVE["radius"] * s, SLEEVE["length"] * s, sleeve,
                             (0, -SLEEVE["length"] * s / 2 - 0.02 * s, 0), along_minus_y)
        add(1, (0, -(WRIST["length"] + 0.01) * s, 0), (0, 0, 0, 1), sleeve_vis, p.JOINT_FIXED, (0, 0, 1))

        for finger in FINGERS:
            knuckle, lengths, radius, yaw, roll = FINGER_GEOMETRY[finger]
            base_orn = p.getQuaternionFromEuler([0.0, np.radians(roll), np.radians(yaw)])
            parent = add(0, [k * s for k in knuckle], base_orn, -1, p.JOINT_REVOLUTE, (0, 0, 1))
            joints = [parent - 1]
            offset = 0.0
            for i, length in enumerate(lengths):
                r = radius * s * (1.0 - 0.07 * i)
                L = length * s
                v = capsule(r, max(L - r, 1e-3), skin, (0, L / 2, 0), along_y)
                parent = add(parent, (0, offset, 0), (0, 0, 0, 1), v, p.JOINT_REVOLUTE, (-1, 0, 0))
                joints.append(parent - 1)
                offset = L
            self._joint_of[finger] = joints
            self._tip_link[finger] = (parent - 1, offset)

        body = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=palm_vis,
            basePosition=[0, 0, 1], baseOrientation=[0, 0, 0, 1],
            linkMasses=masses, linkCollisionShapeIndices=cols, linkVisualShapeIndices=vis,
            linkPositions=pos, linkOrientations=orn,
            linkInertialFramePositions=[[0, 0, 0]] * len(masses),
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * len(masses),
            linkParentIndices=parents, linkJointTypes=types, linkJointAxis=axes,
            physicsClientId=c,
        )
        return body

    # -- posing --------------------------------------------------------------------------
    def set_joints(self, angles: dict[str, tuple[float, float, float, float]]) -> None:
        """Set each finger's four joint angles (radians): abduction, then three flexions."""
        for finger, values in angles.items():
            for j, q in zip(self._joint_of[finger], values):
                p.resetJointState(self.body, j, float(q), physicsClientId=self.client)

    def set_pose(self, position, orientation) -> None:
        """Place the palm centre at ``position`` with quaternion ``orientation`` (x, y, z, w)."""
        p.resetBasePositionAndOrientation(self.body, list(position), list(orientation),
                                          physicsClientId=self.client)

    def fingertip(self, finger: str) -> np.ndarray:
        """World position of a fingertip's pad (the end of its last phalanx)."""
        link, length = self._tip_link[finger]
        state = p.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.asarray(state[4]) + rot @ np.array([0.0, length, 0.0])

    def grasp_point(self) -> np.ndarray:
        """Midpoint of the thumb tip and the index/middle tips: where a held cube sits."""
        fingers = 0.5 * (self.fingertip("index") + self.fingertip("middle"))
        return 0.5 * (self.fingertip("thumb") + fingers)

    def remove(self) -> None:
        p.removeBody(self.body, physicsClientId=self.client)

