"""Looking past what hides the followed target, from the camera's own depth image.

The magnetic camera looks straight down from the abdominal wall, so when the surgeon's hand or
forearm comes between the lens and the instrument's tip no zoom shows the tip again: the camera
has to move along the wall until its line of sight passes the occluder.  Everything here is read
from the RGB-D frame the follower already has (no ground truth):

* :func:`occluded` — something lies in front of where the target was: the depth rendered at its
  pixel is nearer than the target by more than a margin (it was not merely lost off the picture);
* :func:`clear_shifts` — from which camera positions, shifted along the wall (the image plane),
  the straight line to the target passes every occluding surface point the frame shows (the
  pixels nearer than the target by the margin, back-projected with their depth) by at least a
  radius: a 2.5-D line-of-sight test against the depth image;
* :func:`look_past` — the shortest such shift to a lens position at most a given distance from the
  target's vertical (so that repeated looks do not walk the camera away) that also keeps the target
  inside a lens of a given field of view;
* :func:`least_bias_scale` — once the target is seen again from the displaced camera, how much of
  the displacement it still needs (the same test for the camera put back part of the way).

Shifts and positions are in the camera's own axes (metres along image x and y, depth along the
optical axis); the follower maps shifts onto the wall with its rig's ``image_axes``.  What the
frame does not show (an occluder outside the picture) is not known, so a shift can still fail:
the follower then tries again from the next frame.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["occluded", "target_point", "clear_shifts", "look_past", "least_bias_scale", "CANDIDATE_RADII",
           "CANDIDATE_DIRECTIONS"]

#: The camera shifts :func:`look_past` tries: these distances [m] ...
CANDIDATE_RADII = (0.01, 0.02, 0.03, 0.045, 0.06, 0.08, 0.10, 0.125, 0.15)
#: ... in this many directions.
CANDIDATE_DIRECTIONS = 16
#: Every how many pixels (in both directions) an occluding pixel is taken as a surface point.
STRIDE = 2


def occluded(frame, pixel, target_depth: float, margin: float) -> bool:
    """Whether something at least ``margin`` [m] nearer than the target covers ``pixel`` (the median
    of the 3 × 3 pixels there, so a single stray pixel does not count)."""
    h, w = frame.depth.shape
    u, v = int(round(pixel[0])), int(round(pixel[1]))
    if not (0 <= u < w and 0 <= v < h):
        return False
    patch = frame.depth[max(0, v - 1):v + 2, max(0, u - 1):u + 2]
    return float(np.median(patch)) < target_depth - margin


def target_point(frame, pixel, depth: float) -> np.ndarray:
    """The camera-frame point (x, y, z) [m] at ``pixel`` and ``depth``."""
    k = frame.intrinsics
    return np.array([(pixel[0] - k.cx) / k.fx * depth, (pixel[1] - k.cy) / k.fy * depth, depth])


def _occluders(frame, target_depth: float, margin: float) -> np.ndarray:
    """The surface points (n, 3) the frame shows nearer than the target by ``margin`` (every STRIDE-th pixel)."""
    k = frame.intrinsics
    depth = frame.depth[::STRIDE, ::STRIDE].astype(float)
    vs, us = np.nonzero(depth < target_depth - margin)
    z = depth[vs, us]
    us, vs = us * STRIDE, vs * STRIDE
    return np.stack([(us - k.cx) / k.fx * z, (vs - k.cy) / k.fy * z, z], axis=1)


def clear_shifts(frame, target, shifts, margin: float, radius: float) -> np.ndarray:
    """For each camera shift ``(dx, dy)`` [m] of ``shifts`` (n, 2), whether the line from the shifted
    lens to ``target`` (camera frame, :func:`target_point`) keeps ``radius`` [m] from every
    occluding point of ``frame`` (nearer than the target by ``margin``)."""
    shifts = np.atleast_2d(np.asarray(shifts, float))
    points = _occluders(frame, float(target[2]), margin)
    if len(points) == 0:
        return np.ones(len(shifts), dtype=bool)
    along = points[:, 2] / float(target[2])  # (m,): how far along the line each point's depth lies
    tx, ty = float(target[0]), float(target[1])
    # the line from (dx, dy, 0) to the target, at each point's depth: d + (t - d) s
    lx = shifts[:, :1] + (tx - shifts[:, :1]) * along[None, :]
    ly = shifts[:, 1:] + (ty - shifts[:, 1:]) * along[None, :]
    gap = (lx - points[None, :, 0]) ** 2 + (ly - points[None, :, 1]) ** 2
    return gap.min(axis=1) > radius * radius


def look_past(frame, target, margin: float, radius: float, fov_deg: float, max_shift: float,
              allowed=None):
    """The shortest camera shift (image axes, [m]) from which the target is in sight and inside a
    lens of ``fov_deg`` (vertical; the image's aspect for the horizontal), to a lens position at
    most ``max_shift`` from the target's vertical (candidates: straight above it and
    :data:`CANDIDATE_RADII` × :data:`CANDIDATE_DIRECTIONS` around it); ``allowed(shifts) -> bool
    array`` may bar some (the magnet's region).  ``None`` when none will do."""
    angles = 2.0 * math.pi * np.arange(CANDIDATE_DIRECTIONS) / CANDIDATE_DIRECTIONS
    radii = np.array([r for r in CANDIDATE_RADII if r <= max_shift + 1e-12])
    around = (radii[:, None, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)[None]).reshape(-1, 2)
    shifts = np.vstack([np.zeros((1, 2)), around]) + np.asarray(target[:2], float)[None, :]
    shifts = shifts[np.argsort(np.hypot(shifts[:, 0], shifts[:, 1]), kind="stable")]
    h, w = frame.depth.shape
    tan_v = math.tan(math.radians(fov_deg) / 2.0)
    tan_u = tan_v * w / h
    z = float(target[2])
    # inside the new picture (with a tenth of it to spare)
    keep = (np.abs(target[0] - shifts[:, 0]) < 0.9 * tan_u * z) & (np.abs(target[1] - shifts[:, 1]) < 0.9 * tan_v * z)
    if allowed is not None:
        keep &= np.asarray(allowed(shifts), dtype=bool)
    if not keep.any():
        return None
    shifts = shifts[keep]
    clear = clear_shifts(frame, target, shifts, margin, radius)
    if not clear.any():
        return None
    return shifts[int(np.argmax(clear))]  # candidates run from the shortest out


def least_bias_scale(frame, target, bias, margin: float, radius: float, scales=(0.0, 0.25, 0.5, 0.75)) -> float:
    """The least share of the camera's displacement ``bias`` (image axes, [m]) it can keep and still
    see ``target`` (camera frame): the first of ``scales`` from which the line is clear when the
    camera moves back by ``(1 - scale) bias``; 1.0 when none is."""
    bias = np.asarray(bias, float)
    shifts = np.array([(scale - 1.0) * bias for scale in scales])
    clear = clear_shifts(frame, target, shifts, margin, radius)
    return float(scales[int(np.argmax(clear))]) if clear.any() else 1.0
