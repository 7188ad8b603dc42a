"""The surgeon's gloved fingers in the abdomen, posed from the glove stream being played.

"The gesture you see is the gesture in the data": the fingers are the glove's own hand model
(:func:`gestures.glove.hand_model.joint_frames` with the surgeon's :class:`HandMorphology`), posed
by the joint angles of the glove sample played last (:attr:`gestures.glove.live.LiveGlove.posture`),
the very angles the recogniser's features were computed from.  Each of the 15 bones (the thumb's
metacarpal, proximal and distal phalanx; the fingers' proximal, middle and distal phalanx) is a
kinematic, visual-only box from joint frame ``O_i(j-1)`` to ``O_ij`` along that frame's z axis.

The glove frame ``O_0`` sits at the wrist of the abdomen's palm (:func:`scenes.worlds.abdomen.forearm_pose`),
x towards the thumb, y along the fingers, z out of the back of the hand (towards the wall and the
camera), as the abdomen's palm is placed; so flexed fingers curl away from the camera, under the palm.
The palm and its marker patch stay the abdomen's (``build_abdomen(world, fingers=False)`` leaves its
finger blocks out); the hand's position comes from the scripted surgeon, only the fingers from the glove.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from gestures.glove.hand_model import HandMorphology, PostureFrames, joint_frames

__all__ = ["GloveHand", "BONE_HALF_WIDTH", "BONE_HALF_THICKNESS"]

#: Half width and half thickness of a drawn bone [m] (an adult's finger in a latex glove).
BONE_HALF_WIDTH = 0.0075
BONE_HALF_THICKNESS = 0.0065
_GLOVE_RGBA = (0.80, 0.84, 0.66, 1.0)   # the abdomen's glove colour (no marker colour)


def _quaternion(rotation) -> list[float]:
    """(x, y, z, w) of a 3 x 3 rotation matrix (Shepperd's method), given as rows of floats (nested
    lists: this runs for 15 bones at every camera frame, numpy's per-element indexing cost more)."""
    m = rotation
    t = m[0][0] + m[1][1] + m[2][2]
    if t > 0:
        s = 2.0 * math.sqrt(t + 1.0)
        return [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s]
    diagonal = (m[0][0], m[1][1], m[2][2])
    i = diagonal.index(max(diagonal))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k])
    q = [0.0, 0.0, 0.0, (m[k][j] - m[j][k]) / s]
    q[i] = 0.25 * s
    q[j] = (m[j][i] + m[i][j]) / s
    q[k] = (m[k][i] + m[i][k]) / s
    return q


class GloveHand:
    """The 15 finger bones of ``hand`` (a :class:`HandMorphology`) in ``world``; :meth:`place` poses them."""

    def __init__(self, world, hand: HandMorphology, rest_angles: np.ndarray | None = None):
        self.world = world
        self.hand = hand
        c = world.client
        rest = np.zeros((5, 4)) if rest_angles is None else np.asarray(rest_angles, float)
        frames = joint_frames(rest, hand)
        # bone k of finger f runs from frame (f, k-1) to frame (f, k); its length is fixed
        self.lengths = np.linalg.norm(frames[:, 1:, :3, 3] - frames[:, :-1, :3, 3], axis=-1)   # (5, 3)
        self.bodies: list[list[int]] = []
        for f in range(5):
            row = []
            for k in range(3):
                half = float(self.lengths[f, k]) / 2.0
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=(BONE_HALF_WIDTH, BONE_HALF_THICKNESS, half),
                                          visualFramePosition=(0.0, 0.0, half), rgbaColor=_GLOVE_RGBA,
                                          physicsClientId=c)
                row.append(p.createMultiBody(0.0, -1, vis, physicsClientId=c))
            self.bodies.append(row)
        self.posture: np.ndarray | None = None
        # one posture per camera frame: the single-posture path (the batch code's answers, ~40x cheaper)
        self._posture_frames = PostureFrames(hand)

    def frames(self, wrist, angles) -> np.ndarray:
        """The joint frames (5, 4, 4, 4) in the world for a wrist position and glove joint angles."""
        out = self._posture_frames(angles)
        out[..., :3, 3] += np.asarray(wrist, float)
        return out

    def place(self, wrist, angles) -> None:
        """Pose every bone for the wrist (glove frame O_0's origin) at ``wrist`` and ``angles`` (5, 4) [rad]."""
        c = self.world.client
        frames = self.frames(wrist, angles).tolist()
        self.posture = np.asarray(angles, float).copy()
        for f in range(5):
            for k in range(3):
                start, end = frames[f][k], frames[f][k + 1]   # the bone runs from frame k along frame k+1's z
                p.resetBasePositionAndOrientation(self.bodies[f][k], [row[3] for row in start[:3]],
                                                  _quaternion([row[:3] for row in end[:3]]), physicsClientId=c)

    def fingertips(self) -> np.ndarray:
        """World positions (5, 3) of the drawn fingertips (the far ends of the distal bones), from the physics."""
        c = self.world.client
        tips = []
        for f in range(5):
            pos, orn = p.getBasePositionAndOrientation(self.bodies[f][2], physicsClientId=c)
            rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
            tips.append(np.asarray(pos) + rot[:, 2] * self.lengths[f, 2])
        return np.array(tips)
