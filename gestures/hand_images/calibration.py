"""Hand position and orientation calibration (§3.2): moments -> neutral pose -> 28 x 28 crop.

From the binary skin mask f(x, y) we keep the hand blob, take its centre
(x̄, ȳ) = (Σx f / Σf, Σy f / Σf) and its principal axis from the central second moments,
θ = ½ atan2(2 μ11, μ20 − μ02) (the seed's equations are lost; this is the standard
moment-invariant orientation it cites).  The principal axis fixes the hand's direction up to
a half turn; we pick the half turn pointing up the image (away from the teacher, who stands
at the image's bottom edge), which is right for the ±90° of rotation the paper tests (§5.2).
(The sign of the third moment along the axis, which would allow any rotation, proved
unreliable: for a hand with extended fingers, fingers and wrist nearly balance.)  The grey image (luma, background removed,
normalised by the hand's mean luma so that the lighting does not matter) is then resampled
round the centre, rotated to the neutral pose (hand axis pointing up), over a square of
``crop_px`` image pixels, into 28 x 28.

Size: the paper crops a fixed square and reports that hands much smaller or larger than the
training hands fail (Tables 10–11).  With ``size_normalise`` set, the square's side is that
many times the square root of the hand blob's area instead, so the crop scales with the hand
(and with its distance to the camera); the square root of the area varies by about ±8 %
between the seven shapes of one hand, against ±25 % between the hands of the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from gestures.errors import AmbiguousHandError, NoHandError
from gestures.hand_images.skin import check_rgb, rgb_to_ycbcr

CROP_SIZE = 28


@dataclass(frozen=True)
class CalibratedHand:
    """One calibrated hand: the CNN's 28 x 28 input, a finer mask crop and the pose found."""

    grey: np.ndarray      # (28, 28) float32 in [0, 1], background 0
    mask: np.ndarray      # (2*28, 2*28) bool, the calibrated silhouette (for contour features)
    centre: tuple[float, float]  # (u, v) image pixels
    theta: float          # radians; the hand axis direction in the image (u right, v down)
    area_px: int


def hand_blob(mask: np.ndarray, min_area_px: int = 150, second_blob_ratio: float = 0.35,
              max_area_fraction: float = 0.4) -> np.ndarray:
    """The one hand-sized skin blob of a mask (after a small opening), else a clear error."""
    mask = np.asarray(mask, dtype=bool)
    clean = ndimage.binary_opening(mask, structure=np.ones((3, 3), bool))
    clean = ndimage.binary_closing(clean, structure=np.ones((3, 3), bool), iterations=2)
    labels, n = ndimage.label(clean)
    if n == 0:
        raise NoHandError("no skin pixels in the image")
    areas = np.bincount(labels.ravel())[1:]
    order = np.argsort(areas)[::-1]
    if areas[order[0]] > max_area_fraction * mask.size:
        raise NoHandError(f"skin covers {areas[order[0]] / mask.size:.0%} of the image: not a hand "
                          "(is the camera blinded or the skin model wrong for this light?)")
    if areas[order[0]] < min_area_px:
        raise NoHandError(f"largest skin blob has {areas[order[0]]} pixels, fewer than the {min_area_px} of a hand")
    if n > 1 and areas[order[1]] >= max(min_area_px, second_blob_ratio * areas[order[0]]):
        raise AmbiguousHandError(
            f"two hand-sized skin blobs ({areas[order[0]]} and {areas[order[1]]} pixels): which is the hand?")
    blob = labels == order[0] + 1
    return ndimage.binary_fill_holes(blob)


def centre_and_axis(blob: np.ndarray) -> tuple[float, float, float]:
    """(x̄, ȳ, θ) of a blob; θ is the principal axis, taken pointing up the image (−v)."""
    v, u = np.nonzero(blob)
    xb, yb = u.mean(), v.mean()
    du, dv = u - xb, v - yb
    mu20, mu02, mu11 = (du * du).mean(), (dv * dv).mean(), (du * dv).mean()
    theta = 0.5 * np.arctan2(2.0 * mu11, mu20 - mu02)
    if np.sin(theta) > 0.0:          # pointing down the image: turn it round
        theta += np.pi
    return float(xb), float(yb), float(np.arctan2(np.sin(theta), np.cos(theta)))


class HandCalibrator:
    """Skin mask + image -> :class:`CalibratedHand` (translation, rotation, 28 x 28 crop)."""

    def __init__(self, crop_px: float = 110.0, min_area_px: int = 150, second_blob_ratio: float = 0.35,
                 size_normalise: float | None = None):
        self.crop_px = crop_px
        self.size_normalise = size_normalise
        self.min_area_px = min_area_px
        self.second_blob_ratio = second_blob_ratio

    def blob(self, mask: np.ndarray) -> np.ndarray:
        return hand_blob(mask, self.min_area_px, self.second_blob_ratio)

    def transform(self, rgb: np.ndarray, mask: np.ndarray) -> CalibratedHand:
        rgb = check_rgb(rgb)
        if np.shape(mask) != rgb.shape[:2]:
            raise ValueError(f"mask of shape {np.shape(mask)} does not match the image {rgb.shape[:2]}")
        blob = self.blob(mask)
        xb, yb, theta = centre_and_axis(blob)
        luma = rgb_to_ycbcr(rgb)[..., 0]
        grey = np.where(blob, luma, 0.0)
        grey = grey / (2.0 * max(float(luma[blob].mean()), 1.0))
        fine = 2 * CROP_SIZE
        side = self.crop_px if self.size_normalise is None else self.size_normalise * np.sqrt(blob.sum())
        # Output pixel (row i, col j) of the neutral pose: "up" (−row) is the hand axis.
        s = (np.arange(fine) - (fine - 1) / 2.0) * (side / fine)
        rows, cols = np.meshgrid(s, s, indexing="ij")
        axis = np.array([np.cos(theta), np.sin(theta)])      # hand direction in (u, v)
        side = np.array([-np.sin(theta), np.cos(theta)])     # the axis turned 90° clockwise
        # a rotation (no mirror): output right (+col) = side, output up (−row) = axis
        u = xb + cols * side[0] - rows * axis[0]
        v = yb + cols * side[1] - rows * axis[1]
        g = ndimage.map_coordinates(grey, [v, u], order=1, cval=0.0)
        m = ndimage.map_coordinates(blob.astype(np.float32), [v, u], order=1, cval=0.0) > 0.5
        grey28 = g.reshape(CROP_SIZE, 2, CROP_SIZE, 2).mean(axis=(1, 3))
        return CalibratedHand(grey=np.clip(grey28, 0.0, 1.0).astype(np.float32), mask=m,
                              centre=(xb, yb), theta=theta, area_px=int(blob.sum()))
