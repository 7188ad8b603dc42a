"""Seed 003 §III: view-invariant normalisation (eq. 1-4) and Laban body/space/shape features
(eq. 5-8), frame by frame.

Frames are ``(T, 3 * N_JOINTS)`` in the layout of :mod:`gestures.skeleton.joints`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from gestures.base import check_sequence
from gestures.errors import InvalidSampleError
from gestures.skeleton.joints import J, N_CHANNELS, N_JOINTS

__all__ = ["normalise", "lma_features", "FEATURE_NAMES", "N_FEATURES"]

_SHAPING_JOINTS = ("head", "hand_l", "hand_r", "foot_l", "foot_r")
_PLANES = (("x", "y", (0, 1)), ("y", "z", (1, 2)), ("z", "x", (2, 0)))

FEATURE_NAMES: tuple[str, ...] = (
    ("theta1_l", "theta1_r", "theta2_l", "theta2_r", "hip_height")            # body, eq. (5) and d
    + ("torso_nx", "torso_ny", "torso_nz")                                     # space, torso normal
    + ("hull_volume", "flattening")                                            # shape flow, eq. (6)
    + ("curvature_l", "curvature_r")                                           # directional, eq. (7)
    + tuple(f"shaping_{j}_{a}{b}" for j in _SHAPING_JOINTS for a, b, _ in _PLANES)  # shaping, eq. (8)
)
N_FEATURES = len(FEATURE_NAMES)


def _joints(frames) -> np.ndarray:
    x = check_sequence(frames, N_CHANNELS, 1, what="skeleton frames")
    return x.reshape(len(x), N_JOINTS, 3)


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v)
    if n < 1e-9:
        raise InvalidSampleError(f"cannot normalise the skeleton: {what} has zero length at the first frame")
    return v / n


def normalise(frames) -> np.ndarray:
    """Frames in the user's own skeleton frame, scaled by the user's hip-to-neck length.

    Seed 003 eq. (1)-(4), all from the first frame and then applied to every frame (the sensor
    does not move): the origin is the hips' midpoint ``J_m``; coordinates are divided by
    ``|J_n - J_m|`` (neck); the axes are ``i'`` from the right to the left hip, ``j'`` from
    ``J_m`` to the spine joint, ``k' = i' x j'``; a joint becomes ``R^T (J - J_m)`` with
    ``R = [i' j' k']``.  The paper takes ``i'`` and ``j'`` as orthogonal; a real skeleton's are
    not quite, so ``j'`` is made orthogonal to ``i'`` (Gram-Schmidt) to keep ``R`` a rotation.
    Returns ``(T, N_JOINTS, 3)``.
    """
    P = _joints(frames)
    first = P[0]
    jm = 0.5 * (first[J["hip_l"]] + first[J["hip_r"]])
    scale = np.linalg.norm(first[J["neck"]] - jm)
    if scale < 1e-9:
        raise InvalidSampleError("cannot normalise the skeleton: neck and hips coincide at the first frame")
    i_ = _unit(first[J["hip_l"]] - first[J["hip_r"]], "the hip axis")
    j_ = first[J["spine"]] - jm
    j_ = _unit(j_ - (j_ @ i_) * i_, "the spine axis")
    k_ = np.cross(i_, j_)
    R = np.stack([i_, j_, k_], axis=1)
    return ((P - jm) / scale) @ R


def _angle(a, b, c) -> np.ndarray:
    """Angle at ``b`` between ``b->a`` and ``b->c``, per frame (radians)."""
    u, v = a - b, c - b
    nu, nv = np.linalg.norm(u, axis=-1), np.linalg.norm(v, axis=-1)
    cos = np.sum(u * v, axis=-1) / np.maximum(nu * nv, 1e-12)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _curvature(p: np.ndarray, min_step: float) -> np.ndarray:
    """Eq. (7): angle between successive displacements of a joint; 0 where the joint barely moves
    (the angle of two tracker-noise steps is meaningless) and at the two end frames."""
    out = np.zeros(len(p))
    if len(p) < 3:
        return out
    a, b = p[1:-1] - p[:-2], p[2:] - p[1:-1]
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    ok = (na > min_step) & (nb > min_step)
    cos = np.sum(a * b, axis=1) / np.maximum(na * nb, 1e-12)
    out[1:-1] = np.where(ok, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)
    return out


def _hull_volume(points: np.ndarray) -> float:
    try:
        return float(ConvexHull(points).volume)
    except QhullError:  # all joints in a plane (degenerate skeleton): no volume
        return 0.0


def _smooth(P: np.ndarray, width: int) -> np.ndarray:
    if width <= 1 or len(P) < 2:
        return P
    k = np.ones(width) / width
    pad = width // 2
    Q = np.concatenate([np.repeat(P[:1], pad, 0), P, np.repeat(P[-1:], width - 1 - pad, 0)])
    flat = Q.reshape(len(Q), -1)
    out = np.stack([np.convolve(flat[:, i], k, mode="valid") for i in range(flat.shape[1])], axis=1)
    return out.reshape((len(P),) + P.shape[1:])


def lma_features(frames, smooth: int = 5, min_step: float = 0.01) -> np.ndarray:
    """``(T, N_FEATURES)`` Laban features of normalised frames (names in :data:`FEATURE_NAMES`).

    ``smooth``: moving-average width (frames) applied to the normalised joints first, as a
    tracker's own filter would (1 = none).  ``min_step``: smallest per-frame displacement, in
    units of the hip-to-neck length, at which eq. (7)'s angle is computed.

    Readings chosen where the scan is damaged or silent:

    * eq. (5) ``theta2`` is the knee angle between foot and hip of the *same* side (the scan's
      ``hi^{r/l}`` against ``f^{l/r}`` reads as a typo for the leg the knee belongs to);
    * the hip-centre height ``d`` is measured above the lower foot (the floor is not tracked);
    * the torso normal is the unit normal of the triangle (left shoulder, right shoulder, hip
      centre), eq. in §III.B space component;
    * eq. (6): ``a`` = hand-to-hand distance, ``b`` = shoulder-centre-to-neck distance;
    * eq. (8) reads ``S = sqrt(sum_d (p_ad - p_sd)^2)`` (the square is lost in the scan): the
      distance, in each of the planes xy, yz, zx, between joint ``a`` and the spine joint of the
      first frame.
    """
    P = _smooth(normalise(frames), int(smooth))
    hand = {s: P[:, J[f"hand_{s}"]] for s in "lr"}
    feats = [
        _angle(hand["l"], P[:, J["elbow_l"]], P[:, J["shoulder_l"]]),
        _angle(hand["r"], P[:, J["elbow_r"]], P[:, J["shoulder_r"]]),
        _angle(P[:, J["foot_l"]], P[:, J["knee_l"]], P[:, J["hip_l"]]),
        _angle(P[:, J["foot_r"]], P[:, J["knee_r"]], P[:, J["hip_r"]]),
        P[:, J["hip_center"], 1] - np.minimum(P[:, J["foot_l"], 1], P[:, J["foot_r"], 1]),
    ]
    hc = P[:, J["hip_center"]]
    n = np.cross(hc - P[:, J["shoulder_l"]], hc - P[:, J["shoulder_r"]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    feats += [n[:, 0], n[:, 1], n[:, 2]]
    feats.append(np.array([_hull_volume(p) for p in P]))
    a = np.linalg.norm(hand["l"] - hand["r"], axis=1)
    b = np.linalg.norm(P[:, J["shoulder_center"]] - P[:, J["neck"]], axis=1)
    # clipped below: hands touching (a -> 0) would send the index to minus infinity
    feats.append(np.clip((a - b) / np.maximum(a, 1e-9), -5.0, 1.0))
    feats += [_curvature(hand["l"], min_step), _curvature(hand["r"], min_step)]
    spine0 = P[0, J["spine"]]
    for name in _SHAPING_JOINTS:
        p = P[:, J[name]]
        for _, _, (i, k) in _PLANES:
            feats.append(np.sqrt((p[:, i] - spine0[i]) ** 2 + (p[:, k] - spine0[k]) ** 2))
    return np.stack(feats, axis=1)
