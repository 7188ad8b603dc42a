"""Trocar coordinates: an instrument that pivots about a remote centre of motion (RCM).

A laparoscopic instrument passes through a trocar in the abdominal wall; the shaft must always
pass through the trocar point, so the instrument has four degrees of freedom left.  They are the
*trocar coordinates* ``(pitch, yaw, depth, roll)``:

* ``pitch``, ``yaw`` [rad]: the shaft's direction into the body, ``d = Ry(yaw) Rx(pitch) (0, 0, -1)``
  in the trocar's frame (axes parallel to the world's, origin at the trocar point).  Both zero is
  straight down; the parametrisation has no singularity near there (unlike polar angles);
* ``depth`` [m]: how far the tip lies beyond the trocar point along ``d`` (negative: the tip is
  still outside, above the trocar);
* ``roll`` [rad]: the instrument's turn about its own shaft (it orients the jaws).

The instrument's frame: ``z`` along the shaft towards the tip (``d``), ``x`` the direction in
which the jaws open.  Everything here is plain numpy and knows no robot: a scene maps the
resulting tip pose to joints with its arm's inverse kinematics.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TROCAR_AXES", "shaft_direction", "tool_rotation", "tool_pose", "trocar_coordinates",
           "axis_distance", "roll_for_jaw_axis"]

#: The names of the four trocar coordinates, in order.
TROCAR_AXES = ("pitch", "yaw", "depth", "roll")

_FLIP = np.diag([1.0, -1.0, -1.0])  # z down: the instrument's frame at pitch = yaw = roll = 0


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def shaft_direction(pitch: float, yaw: float) -> np.ndarray:
    """The unit direction of the shaft into the body for ``pitch``, ``yaw`` (world frame)."""
    cp, sp, cy, sy = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    # Ry(yaw) Rx(pitch) (0, 0, -1)
    return np.array([-sy * cp, sp, -cy * cp])


def tool_rotation(pitch: float, yaw: float, roll: float) -> np.ndarray:
    """The instrument frame's rotation (3 × 3): ``z`` along the shaft, ``x`` the jaws' opening axis."""
    return _ry(yaw) @ _rx(pitch) @ _FLIP @ _rz(roll)


def tool_pose(trocar_point, coords, out: np.ndarray | None = None) -> np.ndarray:
    """The 4 × 4 world pose of the instrument's tip for trocar coordinates ``coords``.

    Written out in scalars (it runs at every control step); ``out`` (4 × 4) is filled if given.
    """
    pitch, yaw, depth, roll = (float(c) for c in coords)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    cr, sr = math.cos(roll), math.sin(roll)
    # Ry(yaw) Rx(pitch) diag(1, -1, -1): columns x0, y0, z0; then Rz(roll) mixes x0 and y0
    x0 = (cy, 0.0, -sy)
    y0 = (-sy * sp, -cp, -cy * sp)
    z0 = (-sy * cp, sp, -cy * cp)
    if out is None:
        out = np.eye(4)
    tp = trocar_point
    for i in range(3):
        out[i, 0] = cr * x0[i] + sr * y0[i]
        out[i, 1] = -sr * x0[i] + cr * y0[i]
        out[i, 2] = z0[i]
        out[i, 3] = tp[i] + depth * z0[i]
    return out


def trocar_coordinates(trocar_point, tip, jaw_axis=None) -> np.ndarray:
    """The trocar coordinates that put the tip at ``tip`` (world, below the trocar).

    ``jaw_axis`` (a world direction) chooses the roll that turns the jaws' opening axis as close
    to it as the shaft allows; without it the roll is 0.
    """
    v = np.asarray(tip, dtype=float) - np.asarray(trocar_point, dtype=float)
    depth = float(np.linalg.norm(v))
    if depth < 1e-9:
        raise ValueError("the tip must not sit on the trocar point: the shaft's direction is undefined")
    d = v / depth
    # d = (-sin(yaw) cos(pitch), sin(pitch), -cos(yaw) cos(pitch))
    pitch = math.asin(max(-1.0, min(1.0, float(d[1]))))
    yaw = math.atan2(-float(d[0]), -float(d[2]))
    roll = 0.0 if jaw_axis is None else roll_for_jaw_axis(pitch, yaw, jaw_axis)
    return np.array([pitch, yaw, depth, roll])


def roll_for_jaw_axis(pitch: float, yaw: float, jaw_axis) -> float:
    """The roll that turns the jaws' opening axis (instrument ``x``) towards ``jaw_axis``."""
    base = tool_rotation(pitch, yaw, 0.0)
    a = np.asarray(jaw_axis, dtype=float)
    return math.atan2(float(a @ base[:, 1]), float(a @ base[:, 0]))


def axis_distance(point, axis_point, axis_direction) -> float:
    """Distance [m] of ``point`` from the line through ``axis_point`` along the unit ``axis_direction``."""
    w = np.asarray(point, dtype=float) - np.asarray(axis_point, dtype=float)
    u = np.asarray(axis_direction, dtype=float)
    return float(np.linalg.norm(w - (w @ u) * u))
