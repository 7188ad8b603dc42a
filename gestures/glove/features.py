"""The 22 glove features of seed 000 eq. (4), computed from the joint frames T_ij^0.

    l_i    = || P_(i+1)4 - P_i4 ||                      distance of contiguous fingertips
    beta_i = atan2(|| z_i4 x z_(i+1)4 ||, z_i4 . z_(i+1)4)   angle between fingertip directions
    q_ij   = atan2(|| z_ij x z_i(j+1) ||, z_ij . z_i(j+1))   flexion of joint j of finger i

(The cross and dot products are lost in the printed equation; atan2 of |a x b| and a.b is
the numerically robust angle between two vectors, which is the only sensible reading.)
The thumb contributes q_12 and q_13 (its MCP and IP joints), the other fingers q_i1..q_i3:
4 + 4 + 2 + 4 * 3 = 22 features.  Distances are in metres, angles in radians.
"""

from __future__ import annotations

import numpy as np

from gestures.errors import FeatureCountError, InvalidSampleError

# (finger, joint) pairs in code indices of the q features, in the order of eq. (4).
_Q_PAIRS = [(0, 1), (0, 2)] + [(f, j) for f in range(1, 5) for j in range(3)]

FEATURE_NAMES: tuple[str, ...] = (
    tuple(f"l{i}" for i in range(1, 5))
    + tuple(f"beta{i}" for i in range(1, 5))
    + tuple(f"q{f + 1}{j + 1}" for f, j in _Q_PAIRS)
)
FEATURE_KINDS: tuple[str, ...] = ("distance",) * 4 + ("angle",) * 18
N_FEATURES = len(FEATURE_NAMES)

# Relevance thresholds of §2.3.1: "about 1 cm for distance features and 15 degrees for angles".
RELEVANCE_DISTANCE_M = 0.01
RELEVANCE_ANGLE_RAD = float(np.deg2rad(15.0))
RELEVANCE = np.array([RELEVANCE_DISTANCE_M if k == "distance" else RELEVANCE_ANGLE_RAD
                      for k in FEATURE_KINDS])


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.arctan2(cross, dot)


def glove_features(frames: np.ndarray) -> np.ndarray:
    """Feature vectors f_g of eq. (4) from transforms of shape (..., 5, 4, 4, 4) -> (..., 22)."""
    frames = np.asarray(frames, dtype=float)
    if frames.shape[-4:] != (5, 4, 4, 4):
        raise FeatureCountError(
            f"a glove frame must hold 5 x 4 homogeneous transforms (shape (5, 4, 4, 4)); "
            f"got trailing shape {frames.shape[-4:]}")
    if not np.all(np.isfinite(frames)):
        raise InvalidSampleError("a glove frame holds NaN or infinite values")
    tips = frames[..., :, 3, :3, 3]
    z = frames[..., :, :, :3, 2]
    tip_z = z[..., :, 3, :]
    dist = np.linalg.norm(tips[..., 1:, :] - tips[..., :-1, :], axis=-1)
    beta = _angle(tip_z[..., :-1, :], tip_z[..., 1:, :])
    q = np.stack([_angle(z[..., f, j, :], z[..., f, j + 1, :]) for f, j in _Q_PAIRS], axis=-1)
    return np.concatenate([dist, beta, q], axis=-1)
