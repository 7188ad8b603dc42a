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

A hand cut by the frame (issue 15): over the pads, at the teacher's edge of the view, the
palm and wrist of a holding or releasing hand lie outside the image and the blob is the
fingers and half a palm — 700–950 pixels of a hand whose whole blob has 1,800–2,800.  Its
centre then sits on the fingers, its square root of area is two thirds of the hand's, and the
CNN, trained on whole hands, sees a zoomed-in, shifted hand it never learnt (in a development
demonstration, 102 of the 201 frames whose hand touched the frame were misread, against 9 of
the 146 whose hand did not).  ``transform(..., full_area_px=A)`` completes such a blob before
calibrating it: the blob's row (or column) at each edge it touches is repeated beyond the
frame, as the palm and wrist continue there, until the blob has ``completed_area`` (0.75) of
the area ``A`` of the same hand seen whole (:meth:`HandCalibrator.completed`; a demonstration
gives the median area of its frames whose hand is inside the frame).  Centre, axis and size
then come from the completed hand, so the CNN sees the fingers about where and as large as a
whole hand shows them, and a palm, not a straight cut, below them.  No retraining: the CNN
and its training crops are unchanged (an image alone, with no ``A``, is calibrated as before).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from gestures.errors import AmbiguousHandError, NoHandError
from gestures.hand_images.skin import check_rgb, rgb_to_ycbcr

CROP_SIZE = 28
#: a blob within this many pixels of a frame edge touches it (the opening and closing of
#: :func:`hand_blob` take up to 2 pixels off a blob that runs out of the frame)
EDGE_PX = 3
#: A blob cut by the frame is completed to this fraction of the whole hand's area (see the
#: module docstring).  Chosen on development data, never the benchmark's: 8 development subjects
#: (``make_subjects(8, seed=5)``, images seed 6), the 188 images whose hand points up the image
#: (within 35°, as a hand reaching the pads does), cut by the bottom edge so that 60 / 45 / 30 %
#: of the blob's height stays in view; CNN accuracy (the whole images: 0.979) cut and not
#: completed 0.755 / 0.266 / 0.073; completed to 1.0 of the area 0.713 / 0.532 / 0.302, 0.85:
#: 0.830 / 0.654 / 0.363, 0.75: 0.920 / 0.723 / 0.408, 0.7: 0.899 / 0.676 / 0.413, 0.55:
#: 0.787 / 0.622 / 0.363 (the crop's side from the whole area instead changed little).  A
#: repeated palm row is wider than the wrist it stands for, which may be why less than the whole
#: area does better.  Development demonstration 4 cubes
#: on pads, seed 24 (231 of 347 frames cut): frames misread (before post-processing) 98 -> 61.
COMPLETED_AREA = 0.75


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
                 size_normalise: float | None = None, completed_area: float = COMPLETED_AREA):
        self.crop_px = crop_px
        self.completed_area = completed_area
        self.size_normalise = size_normalise
        self.min_area_px = min_area_px
        self.second_blob_ratio = second_blob_ratio

    def blob(self, mask: np.ndarray) -> np.ndarray:
        return hand_blob(mask, self.min_area_px, self.second_blob_ratio)

    def transform(self, rgb: np.ndarray, mask: np.ndarray, full_area_px: float | None = None,
                  blob: np.ndarray | None = None) -> CalibratedHand:
        """The calibrated hand of one image.  ``full_area_px``: the area of this hand seen whole;
        a blob cut by the frame is first completed to it (:meth:`completed`).  ``blob``: the hand
        blob of ``mask`` if already found (:meth:`blob`)."""
        rgb = check_rgb(rgb)
        if np.shape(mask) != rgb.shape[:2]:
            raise ValueError(f"mask of shape {np.shape(mask)} does not match the image {rgb.shape[:2]}")
        blob = self.blob(mask) if blob is None else np.asarray(blob, bool)
        luma = rgb_to_ycbcr(rgb)[..., 0]
        grey = np.where(blob, luma, 0.0)
        grey = grey / (2.0 * max(float(luma[blob].mean()), 1.0))
        if full_area_px is not None and cut_edges(blob):
            blob, grey, (du, dv) = self.completed(blob, grey, self.completed_area * full_area_px)
        else:
            du = dv = 0
        xb, yb, theta = centre_and_axis(blob)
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
                              centre=(xb - du, yb - dv), theta=theta, area_px=int(blob.sum()))

    @staticmethod
    def completed(blob: np.ndarray, grey: np.ndarray, full_area_px: float):
        """A blob cut by the frame, continued beyond each edge it touches to ``full_area_px``.

        Beyond an edge, the blob's outermost row (column) inside the frame is repeated outwards,
        as a wrist or palm leaving the frame continues, for as many rows as the missing area
        needs (shared between the edges touched by the width of the blob on each); at most the
        side of a square of the full area.  Returns the completed blob and grey image, on a
        canvas padded by that many pixels, and the padding ``(du, dv)`` that turns their pixel
        coordinates back into the frame's.  A blob that touches no edge, or already has the
        full area, is returned as it is (padding 0).
        """
        edges = cut_edges(blob)
        missing = float(full_area_px) - float(blob.sum())
        if not edges or missing <= 0:
            return blob, grey, (0, 0)
        total = float(sum(edges.values()))
        cap = int(np.ceil(np.sqrt(full_area_px)))
        # rows beyond each edge touched: the missing area over the blob's width on all of them
        pad = min(cap, int(round(missing / total)))
        big = np.pad(blob, pad)
        g = np.pad(grey, pad)
        for edge in edges if pad > 0 else ():
            turns = _TURNS[edge]
            b2, g2 = _extend_bottom(np.rot90(big, turns), np.rot90(g, turns), pad, pad)
            big, g = np.rot90(b2, -turns), np.rot90(g2, -turns)
        return np.ascontiguousarray(big), np.ascontiguousarray(g), (pad, pad)


_TURNS = {"bottom": 0, "right": 3, "top": 2, "left": 1}   # np.rot90 turns that bring an edge to the bottom
def _extend_bottom(blob: np.ndarray, grey: np.ndarray, pad: int, n: int):
    """Repeat the blob's lowest row inside the frame (the padded canvas ends ``pad`` rows below
    the frame) for ``n`` rows below it."""
    blob, grey = blob.copy(), grey.copy()
    row = int(np.flatnonzero(blob[: blob.shape[0] - pad].any(axis=1))[-1])
    blob[row + 1:row + 1 + n] = blob[row]
    grey[row + 1:row + 1 + n] = grey[row]
    return blob, grey


def cut_edges(blob: np.ndarray, edge_px: int = EDGE_PX) -> dict[str, int]:
    """The frame edges a blob runs out of, each with the blob's width there (pixels)."""
    blob = np.asarray(blob, bool)
    k = edge_px + 1
    out = {}
    for name, strip in (("top", blob[:k]), ("bottom", blob[-k:]), ("left", blob[:, :k].T),
                        ("right", blob[:, -k:].T)):
        width = int(strip.any(axis=0).sum())
        if width:
            out[name] = width
    return out
