"""Finding coloured cubes in RGB-D images.

The search skills (SH with the camera above the workspace, SHP with the eye-in-hand camera)
share one detector: segment the pixels of a colour by chroma, keep the largest blob,
back-project it with the depth image, and fit the cube's top face.  Only camera data is used;
ground truth from the simulator never enters here.

The demonstration camera has a detector of its own
(:class:`gestures.hand_images.objects.CubeFinder`), on purpose: that camera gives RGB without
depth, so it can only answer "which pixels, centred where", never a pose in the robot's frame;
its cubes share the image with the teacher's hand, whose skin (and the ruddy holes in a skin
mask) must be ignored; and it names colours by hue against the scene's reference colours,
which a warm lamp barely shifts, where this detector, on calibrated robot cameras with fixed
lighting, keys on the dominant channel and fits the top face and yaw the grasp needs.  The
layering also keeps them apart (skills and gestures import nothing of each other).  See
docs/perception.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from .errors import PerceptionError
from .robot import RGBDImage
from .workcell import CUBE_COLOURS

CUBE_SIZE = 0.05  # m, edge of the cubes of the stacking task (seed 004 §5.4)

# Which RGB channel dominates each colour.  Detection is by chroma, not by absolute values, so
# shading and the renderer's lighting change brightness without changing the class.
COLOUR_CHANNELS: dict[str, int] = {"red": 0, "green": 1, "blue": 2}

# The other cube colours (yellow, purple, cyan: two strong channels) are told by hue: within
# ``HUE_TOLERANCE_DEG`` of the reference hue of their rendering colour (skills/workcell.py), with
# the same saturation and brightness floors and a chroma (max - min) of at least MIN_DOMINANCE.
# The primaries keep the dominant-channel rule above (their detection is as it always was); a
# primary's rule excludes the mixed colours since their two strong channels are close.
HUE_TOLERANCE_DEG = 25.0

MIN_SATURATION = 0.55  # (max - min) / max of a pixel's RGB
MIN_VALUE = 0.12  # max channel in [0, 1]; darker pixels are shadows
MIN_DOMINANCE = 0.25  # dominant channel minus the next one, in [0, 1]
MIN_PIXELS = 12  # a smaller blob is noise, not a cube
TOP_FACE_BAND = 0.012  # m; points within this of the highest point belong to the top face


@dataclass(frozen=True)
class CubeEstimate:
    """Where a cube is believed to be: centre in the world frame, yaw about z, and from where."""

    colour: str
    position: np.ndarray
    yaw: float = 0.0
    source: str = "top"
    time: float = 0.0
    pixels: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position, dtype=float).reshape(3))


def _hue_deg(img: np.ndarray) -> np.ndarray:
    """Hue in degrees [0, 360) of RGB values in [0, 1] (last axis)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    mx, mn = img.max(axis=-1), img.min(axis=-1)
    delta = np.where(mx - mn > 1e-6, mx - mn, 1.0)
    hue = np.where(mx == r, ((g - b) / delta) % 6.0, np.where(mx == g, (b - r) / delta + 2.0, (r - g) / delta + 4.0))
    return hue * 60.0


REFERENCE_HUES: dict[str, float] = {
    name: float(_hue_deg(np.asarray(rgb, dtype=np.float32)))
    for name, rgb in CUBE_COLOURS.items() if name not in COLOUR_CHANNELS}


def _chroma_levels() -> int:
    """The 8-bit chroma below which a pixel cannot be a cube's colour.

    A pixel of a cube's colour has a chroma (max - min channel) of at least ``MIN_DOMINANCE`` (0.25,
    63.75 of 255 levels; the dominance of a primary implies it): pixels below this many levels are
    left out before any float test (a margin of four levels for the rounding of the float32 tests).
    Read from ``MIN_DOMINANCE`` at each call, so a changed floor changes the prefilter with it.
    """
    return int(MIN_DOMINANCE * 255) - 4


def colour_mask(rgb: np.ndarray, colour: str) -> np.ndarray:
    """Boolean mask of the pixels whose chroma says ``colour``.

    The float tests run only on the pixels of enough chroma (:func:`_chroma_levels`, in the image's
    own 8-bit levels): the cubes' faces, a small share of a robot camera's image.  Per pixel they are
    the same float32 operations as on the whole image, so the mask is the same.
    """
    if colour not in COLOUR_CHANNELS and colour not in REFERENCE_HUES:
        raise PerceptionError(f"unknown colour {colour!r}; known colours: {', '.join(CUBE_COLOURS)}")
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] < 3:
        raise PerceptionError(f"expected an (H, W, 3) RGB image, got shape {img.shape}")
    img = img[..., :3]
    if img.dtype == np.uint8:
        chroma = img.max(axis=2).astype(np.int16) - img.min(axis=2) >= _chroma_levels()
        rows, cols = np.nonzero(chroma)
        px = img[rows, cols].astype(np.float32) / 255.0
    else:  # another pixel type: every pixel
        rows, cols = np.indices(img.shape[:2]).reshape(2, -1)
        px = img.reshape(-1, 3).astype(np.float32) / 255.0
    vmax = px.max(axis=-1)
    vmin = px.min(axis=-1)
    saturation = (vmax - vmin) / np.maximum(vmax, 1e-6)
    if colour in REFERENCE_HUES:
        off = np.abs((_hue_deg(px) - REFERENCE_HUES[colour] + 180.0) % 360.0 - 180.0)
        keep = ((off <= HUE_TOLERANCE_DEG) & (saturation >= MIN_SATURATION) & (vmax >= MIN_VALUE)
                & (vmax - vmin >= MIN_DOMINANCE))
    else:
        channel = COLOUR_CHANNELS[colour]
        others = np.delete(px, channel, axis=-1).max(axis=-1)
        keep = ((px[:, channel] >= vmax) & (saturation >= MIN_SATURATION) & (vmax >= MIN_VALUE)
                & (px[:, channel] - others >= MIN_DOMINANCE))
    mask = np.zeros(img.shape[:2], dtype=bool)
    mask[rows, cols] = keep
    return mask


def _largest_blob(mask: np.ndarray) -> np.ndarray:
    labels, n = ndimage.label(mask)
    if n == 0:
        return mask
    sizes = ndimage.sum(mask, labels, index=np.arange(1, n + 1))
    return labels == (1 + int(np.argmax(sizes)))


def square_yaw(points_xy: np.ndarray) -> float:
    """Yaw in [-π/4, π/4) of a square from points on its face: the rotation of least bounding box."""
    pts = np.asarray(points_xy, dtype=float)
    pts = pts - pts.mean(axis=0)
    # The box of each rotation touches only the points' convex hull: rotating its corners alone
    # gives the same areas (bit for bit) for a fraction of the work on a close-up face.
    if len(pts) > 16:
        try:
            pts = pts[ConvexHull(pts).vertices]
        except QhullError:  # all on a line: keep every point
            pass
    angles = np.deg2rad(np.arange(-45.0, 45.0, 0.5))
    c, s = np.cos(angles), np.sin(angles)
    # Rotate the points by -angle and measure the axis-aligned box of each rotation.
    xr = pts[:, 0:1] * c + pts[:, 1:2] * s
    yr = -pts[:, 0:1] * s + pts[:, 1:2] * c
    area = (xr.max(0) - xr.min(0)) * (yr.max(0) - yr.min(0))
    best = int(np.argmin(area))
    # Refine with a parabola through the neighbours of the best sample.
    if 0 < best < len(angles) - 1:
        a0, a1, a2 = area[best - 1], area[best], area[best + 1]
        denom = a0 - 2 * a1 + a2
        if denom > 1e-12:
            return float(angles[best] + 0.5 * (a0 - a2) / denom * (angles[1] - angles[0]))
    return float(angles[best])


def locate_cube(image: RGBDImage, colour: str, cube_size: float = CUBE_SIZE,
                source: str = "top") -> CubeEstimate:
    """Estimate the centre and yaw of the ``colour`` cube seen in ``image``.

    Raises :class:`PerceptionError` when the cube is not visible.
    """
    mask = colour_mask(image.rgb, colour)
    valid = np.isfinite(image.depth) & (image.depth > 0)
    blob = _largest_blob(mask & valid)
    n = int(blob.sum())
    if n < MIN_PIXELS:
        raise PerceptionError(f"{colour} cube not visible to the {source} camera ({n} pixels)")
    v, u = np.nonzero(blob)
    points = image.backproject(u, v, image.depth[v, u])
    top = points[points[:, 2] >= points[:, 2].max() - TOP_FACE_BAND]
    if len(top) < 4:
        top = points
    centre_xy = 0.5 * (top[:, :2].min(0) + top[:, :2].max(0)) if len(top) < 8 else None
    yaw = square_yaw(top[:, :2])
    if centre_xy is None:
        # Centre of the face's bounding box in the cube's own frame (robust to partial edges).
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, s], [-s, c]])
        local = top[:, :2] @ rot.T
        centre_local = 0.5 * (local.min(0) + local.max(0))
        centre_xy = centre_local @ rot
    top_z = float(np.median(top[:, 2]))
    position = np.array([centre_xy[0], centre_xy[1], top_z - cube_size / 2.0])
    return CubeEstimate(colour, position, yaw, source, image.timestamp, n)
