"""Hand kinematic model: five fingers and the joint frames O_ij of seed 000 (Fig. 4).

Frames are expressed in the glove's reference frame O_0 at the wrist: x points radially
(towards the thumb), y distally (along the fingers), z dorsally (back of the hand), so the
palm faces -z.  Index ``i`` is the finger (0 thumb, 1 index, 2 middle, 3 ring, 4 pinky in code;
1..5 in the paper) and ``j`` the joint (0 metacarpal-proximal, 1 proximal-middle,
2 middle-distal, 3 fingertip in code; 1..4 in the paper).

Reading of "z_ij has the direction of the j phalanx": frame O_ij sits at the distal end of
bone j of the chain metacarpal -> proximal -> middle -> distal, and its z axis runs along that
bone.  Then the angle between z_ij and z_i(j+1) is exactly the flexion of the joint between
them, which is what eq. (4) calls q_ij.  The thumb has no middle phalanx: its chain is
metacarpal -> proximal -> distal, with O_11 at the carpometacarpal joint (z along the trapezium
direction), O_12 at the MCP joint, O_13 at the IP joint and O_14 at the tip.

Joint angles per finger (radians), array shape (..., 5, 4):
  fingers: [abduction at MCP, MCP flexion, PIP flexion, DIP flexion]
  thumb:   [CMC abduction, CMC flexion, MCP flexion, IP flexion]
Positive flexion bends a bone towards the palm; positive abduction moves it radially.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FINGERS = ("thumb", "index", "middle", "ring", "pinky")

# Average adult hand (metres).  Bone lengths: metacarpal (implied by base -> knuckle for the
# fingers), proximal, middle, distal; the thumb has metacarpal, proximal, distal.
_FINGER_KNUCKLES = np.array([  # MCP joint positions in O_0
    [0.024, 0.094, 0.0],
    [0.004, 0.098, 0.0],
    [-0.015, 0.093, 0.0],
    [-0.032, 0.084, 0.0],
])
_FINGER_BASES = np.array([  # carpal ends of the metacarpals
    [0.012, 0.010, 0.0],
    [0.002, 0.010, 0.0],
    [-0.008, 0.010, 0.0],
    [-0.016, 0.012, 0.0],
])
_FINGER_PHALANGES = np.array([  # proximal, middle, distal
    [0.040, 0.023, 0.018],
    [0.045, 0.027, 0.019],
    [0.042, 0.026, 0.019],
    [0.033, 0.019, 0.017],
])
_THUMB_CMC = np.array([0.022, 0.018, -0.012])
_THUMB_BONES = np.array([0.045, 0.032, 0.024])  # metacarpal, proximal, distal
# Thumb base orientation: z along the metacarpal at zero angles, y the flexion direction
# (palmar and ulnar, across the palm towards the fingers).
_THUMB_Z = np.array([0.62, 0.74, -0.25])
_THUMB_Y = np.array([-0.55, 0.15, -0.82])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _frame(z: np.ndarray, y_hint: np.ndarray) -> np.ndarray:
    """Right-handed rotation whose z column is ``z`` and y column lies near ``y_hint``."""
    z = _unit(z)
    y = _unit(y_hint - np.dot(y_hint, z) * z)
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def _rot_x(theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    o, z = np.ones_like(theta), np.zeros_like(theta)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                     np.stack([z, s, c], -1)], -2)


def _rot_y(theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    o, z = np.ones_like(theta), np.zeros_like(theta)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)


def _flex(theta: np.ndarray) -> np.ndarray:
    """Rotation bending the bone's z axis towards its y axis (the palm) by ``theta``."""
    return _rot_x(-theta)


@dataclass(frozen=True)
class HandMorphology:
    """Bone lengths of one surgeon's hand (metres); ``scaled`` draws a different surgeon."""

    finger_knuckles: np.ndarray = field(default_factory=lambda: _FINGER_KNUCKLES.copy())
    finger_bases: np.ndarray = field(default_factory=lambda: _FINGER_BASES.copy())
    finger_phalanges: np.ndarray = field(default_factory=lambda: _FINGER_PHALANGES.copy())
    thumb_cmc: np.ndarray = field(default_factory=lambda: _THUMB_CMC.copy())
    thumb_bones: np.ndarray = field(default_factory=lambda: _THUMB_BONES.copy())

    @classmethod
    def scaled(cls, rng: np.random.Generator, spread: float) -> "HandMorphology":
        """A hand whose every phalanx and metacarpal length varies by up to ``±spread``."""
        base = cls()
        k = lambda shape: rng.uniform(1.0 - spread, 1.0 + spread, size=shape)  # noqa: E731
        palm = rng.uniform(1.0 - spread, 1.0 + spread)
        return cls(
            finger_knuckles=base.finger_knuckles * palm * k((4, 1)),
            finger_bases=base.finger_bases * palm,
            finger_phalanges=base.finger_phalanges * k((4, 3)),
            thumb_cmc=base.thumb_cmc * palm,
            thumb_bones=base.thumb_bones * k(3),
        )


def joint_frames(angles: np.ndarray, hand: HandMorphology | None = None) -> np.ndarray:
    """Homogeneous transforms T_ij^0 of all joint frames, shape (..., 5, 4, 4, 4).

    ``angles`` has shape (..., 5, 4) (see the module docstring); the leading axes (time)
    are kept, so a whole recording is computed in one vectorised call.
    """
    hand = hand or HandMorphology()
    angles = np.asarray(angles, dtype=float)
    lead = angles.shape[:-2]
    out = np.zeros(lead + (5, 4, 4, 4))
    out[..., 3, 3] = 1.0

    # Four fingers: the metacarpal is rigid in the palm.
    for f in range(4):
        abd, q1, q2, q3 = (angles[..., f + 1, k] for k in range(4))
        finger_knuckle = hand.finger_knuckles[f]
        meta_dir = finger_knuckle - hand.finger_bases[f]
        r_meta = _frame(meta_dir, np.array([0.0, 0.0, -1.0]))
        r_meta = np.broadcast_to(r_meta, lead + (3, 3))
        r_prox = r_meta @ _rot_y(abd) @ _flex(q1)
        r_mid = r_prox @ _flex(q2)
        r_dist = r_mid @ _flex(q3)
        lp, lm, ld = hand.finger_phalanges[f]
        p1 = np.broadcast_to(finger_knuckle, lead + (3,))
        p2 = p1 + lp * r_prox[..., :, 2]
        p3 = p2 + lm * r_mid[..., :, 2]
        p4 = p3 + ld * r_dist[..., :, 2]
        for j, (rot, pos) in enumerate(((r_meta, p1), (r_prox, p2), (r_mid, p3), (r_dist, p4))):
            out[..., f + 1, j, :3, :3] = rot
            out[..., f + 1, j, :3, 3] = pos

    # Thumb: the metacarpal itself moves at the CMC joint.
    cabd, cflex, qm, qi = (angles[..., 0, k] for k in range(4))
    r_base = np.broadcast_to(_frame(_THUMB_Z, _THUMB_Y), lead + (3, 3))
    r_meta = r_base @ _rot_y(cabd) @ _flex(cflex)
    r_prox = r_meta @ _flex(qm)
    r_dist = r_prox @ _flex(qi)
    lmeta, lp, ld = hand.thumb_bones
    p1 = np.broadcast_to(hand.thumb_cmc, lead + (3,))
    p2 = p1 + lmeta * r_meta[..., :, 2]
    p3 = p2 + lp * r_prox[..., :, 2]
    p4 = p3 + ld * r_dist[..., :, 2]
    for j, (rot, pos) in enumerate(((r_base, p1), (r_meta, p2), (r_prox, p3), (r_dist, p4))):
        out[..., 0, j, :3, :3] = rot
        out[..., 0, j, :3, 3] = pos
    return out


class PostureFrames:
    """The joint frames of one posture at a time for one hand: what a scene showing the glove's
    hand needs at every frame (:func:`joint_frames` answers the same, to rounding).

    :func:`joint_frames` is built for a whole recording: its rotations are stacks over the time
    axis, and on a single posture that machinery (``np.stack`` of stacks, broadcasts, a fresh
    metacarpal frame per finger per call) cost ~4 ms a posture.  Here what does not depend on the
    angles — the metacarpals' frames, the knuckles, the thumb's base frame, the bone lengths — is
    computed once per hand, and a call runs the chain in plain floats: an abduction turns the
    base frame's x and z columns about its y, each flexion turns the previous frame's y and z
    columns about its x (the products ``_rot_y`` and ``_flex`` stand for, without their zeros).
    """

    def __init__(self, hand: HandMorphology | None = None):
        hand = hand or HandMorphology()
        self.hand = hand
        chains = [(_frame(_THUMB_Z, _THUMB_Y), np.asarray(hand.thumb_cmc, float), hand.thumb_bones)]
        for f in range(4):
            knuckle = np.asarray(hand.finger_knuckles[f], float)
            chains.append((_frame(knuckle - hand.finger_bases[f], np.array([0.0, 0.0, -1.0])), knuckle,
                           hand.finger_phalanges[f]))
        # per finger: the base frame's columns x, y, z, its origin and the three bone lengths, as floats
        self._chains = [(tuple(tuple(float(v) for v in r[:, k]) for k in range(3)),
                         tuple(float(v) for v in origin), tuple(float(v) for v in lengths))
                        for r, origin, lengths in chains]

    def __call__(self, angles) -> np.ndarray:
        """Homogeneous transforms T_ij^0 (5, 4, 4, 4) for ``angles`` (5, 4) [rad] (a new array)."""
        a = np.asarray(angles, dtype=float)
        if a.shape != (5, 4):
            raise ValueError(f"one posture has 5 x 4 joint angles, got shape {a.shape}")
        cos, sin = np.cos(a).tolist(), np.sin(a).tolist()
        out = []
        for ((x, y, z), origin, lengths), c, s in zip(self._chains, cos, sin):
            frames = [_matrix(x, y, z, origin)]
            # abduction about y (R @ _rot_y): x' = c x - s z, z' = s x + c z
            ca, sa = c[0], s[0]
            x, z = ((ca * x[0] - sa * z[0], ca * x[1] - sa * z[1], ca * x[2] - sa * z[2]),
                    (sa * x[0] + ca * z[0], sa * x[1] + ca * z[1], sa * x[2] + ca * z[2]))
            pos = origin
            for k in range(3):
                # a flexion about x (R @ _flex): y' = c y - s z, z' = s y + c z; the bone runs along z'
                ck, sk, length = c[k + 1], s[k + 1], lengths[k]
                y, z = ((ck * y[0] - sk * z[0], ck * y[1] - sk * z[1], ck * y[2] - sk * z[2]),
                        (sk * y[0] + ck * z[0], sk * y[1] + ck * z[1], sk * y[2] + ck * z[2]))
                pos = (pos[0] + length * z[0], pos[1] + length * z[1], pos[2] + length * z[2])
                frames.append(_matrix(x, y, z, pos))
            out.append(frames)
        return np.array(out)


def _matrix(x, y, z, origin) -> list:
    """A 4 x 4 homogeneous transform (nested lists) from its rotation's columns and its origin."""
    return [[x[0], y[0], z[0], origin[0]], [x[1], y[1], z[1], origin[1]], [x[2], y[2], z[2], origin[2]],
            [0.0, 0.0, 0.0, 1.0]]
