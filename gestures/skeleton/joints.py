"""The skeleton layout: 19 joints, each frame a flat ``(3 * 19,)`` vector of camera coordinates.

Joint ``j`` occupies columns ``3j, 3j+1, 3j+2`` (x, y, z) of a frame.  Camera coordinates
follow seed 003 §III.A: X along the image width, Y up (height), Z the depth away from the
sensor, in metres.  The layout has both a shoulder centre and a neck, which seed 003 eq. (6)
needs (its minor axis is the segment between them).
"""

from __future__ import annotations

JOINTS: tuple[str, ...] = (
    "hip_center", "spine", "shoulder_center", "neck", "head",
    "shoulder_l", "elbow_l", "hand_l",
    "shoulder_r", "elbow_r", "hand_r",
    "hip_l", "knee_l", "foot_l",
    "hip_r", "knee_r", "foot_r",
    "wrist_l", "wrist_r",
)
N_JOINTS = len(JOINTS)
N_CHANNELS = 3 * N_JOINTS
J = {name: i for i, name in enumerate(JOINTS)}

# bones drawn in pictures and used by the simulator (parent, child)
BONES: tuple[tuple[str, str], ...] = (
    ("hip_center", "spine"), ("spine", "shoulder_center"), ("shoulder_center", "neck"), ("neck", "head"),
    ("shoulder_center", "shoulder_l"), ("shoulder_l", "elbow_l"), ("elbow_l", "wrist_l"), ("wrist_l", "hand_l"),
    ("shoulder_center", "shoulder_r"), ("shoulder_r", "elbow_r"), ("elbow_r", "wrist_r"), ("wrist_r", "hand_r"),
    ("hip_center", "hip_l"), ("hip_l", "knee_l"), ("knee_l", "foot_l"),
    ("hip_center", "hip_r"), ("hip_r", "knee_r"), ("knee_r", "foot_r"),
)
