"""Features of Leap frames: hand-shape features for postures, palm trajectories for gestures.

Seed 002 (§3.3.4, damaged) describes posture features built from fingertip distances
(and velocities, which are near zero for a held posture and left out here).  Here every
frame's joints are put into the palm's own frame (palm centre as origin, axes direction /
thumb side / normal) and divided by the hand's size, so that a posture reads the same for a
big or a small hand held at any angle.
"""

from __future__ import annotations

import numpy as np

from gestures.base import check_sequence
from gestures.leap.simulator import N_CHANNELS

__all__ = ["posture_features", "gesture_features", "N_POSTURE_FEATURES", "N_GESTURE_FEATURES", "hand_size"]

_TIPS = np.array([4, 8, 12, 16, 20])
_MCP = np.array([1, 5, 9, 13, 17])
N_POSTURE_FEATURES = 15 + 5 + 4 + 4 + 5
N_GESTURE_FEATURES = 9


def _split(frames):
    x = check_sequence(frames, N_CHANNELS, 1, what="Leap frames")
    palm, normal, direction = x[:, 0:3], x[:, 3:6], x[:, 6:9]
    joints = x[:, 9:].reshape(len(x), 21, 3)
    return palm, normal, direction, joints


def _axes(normal: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` rows: direction, thumb side, normal (orthonormalised)."""
    n = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
    d = direction - np.sum(direction * n, axis=1, keepdims=True) * n
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    side = np.cross(n, d)
    return np.stack([d, side, n], axis=1)


def hand_size(joints: np.ndarray) -> np.ndarray:
    """Per-frame hand size: wrist to middle-finger MCP (a bone, so the posture does not change it)."""
    return np.maximum(np.linalg.norm(joints[:, 9] - joints[:, 0], axis=1), 1e-6)


def posture_features(frames) -> np.ndarray:
    """``(T, 33)`` per frame: fingertips in the palm frame (15), tip-to-palm distances (5),
    neighbouring tip distances (4), thumb-tip to other tips (4), tip-to-own-MCP distances (5),
    all in hand sizes."""
    palm, normal, direction, joints = _split(frames)
    R = _axes(normal, direction)
    size = hand_size(joints)[:, None]
    local = np.einsum("tij,tkj->tki", R, joints - palm[:, None, :]) / size[:, :, None]
    tips = local[:, _TIPS]
    feats = [tips.reshape(len(tips), -1), np.linalg.norm(tips, axis=2),
             np.linalg.norm(tips[:, 1:] - tips[:, :-1], axis=2),
             np.linalg.norm(tips[:, 1:] - tips[:, :1], axis=2),
             np.linalg.norm(tips - local[:, _MCP], axis=2)]
    return np.concatenate(feats, axis=1)


def gesture_features(frames) -> np.ndarray:
    """``(T, 9)`` per frame: palm displacement from the first frame in hand sizes (sensor axes),
    then the palm normal and direction expressed in the first frame's hand axes (so that a
    roll reads as a roll whatever the hand's starting orientation)."""
    palm, normal, direction, joints = _split(frames)
    size = float(np.median(hand_size(joints)))
    R0 = _axes(normal[:1], direction[:1])[0]
    n = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
    d = direction / np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-9)
    return np.concatenate([(palm - palm[0]) / size, n @ R0.T, d @ R0.T], axis=1)
