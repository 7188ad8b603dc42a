"""Coloured cubes found in the same top-camera images as the hand (§5.3 needs their positions).

A pixel belongs to a cube of reference colour c when, after smoothing and a white balance on
the desk (the frame's unsaturated, non-skin pixels), it is saturated, has chroma above the
noise of a dark desk, is not skin (nor a hole in the skin: inside the hand's outline), and its
hue lies within ``hue_tolerance_deg`` of c's hue; a cube is seen when at least ``min_pixels``
such pixels form its largest blob.  Chromaticity, not brightness: a cube in the teacher's
forearm shadow keeps its hue and saturation, and the white balance takes out the warm lamp's
tint, which had turned purple 22 degrees towards red (see :class:`CubeFinder`).

Why this is not the robot's detector (:func:`skills.perception.locate_cube`): the
demonstration camera has no depth image, so a sighting is a pixel centroid and a pixel count
(what the spatial rules of §5.3 compare, frame by frame), not a metric pose with a yaw for a
grasp; the cubes share the image with the teacher's hand, so colour inside the hand's outline
must be ignored; and the lamps change from frame to frame, so colours are matched by hue to
the scene's reference colours rather than by a fixed dominant channel.  The layering keeps
the two apart as well (gestures knows nothing of the robot side).  See docs/perception.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from gestures.hand_images.skin import check_rgb


@dataclass(frozen=True)
class CubeSighting:
    centre: tuple[float, float]   # (u, v) pixels
    n_pixels: int


def hue_saturation_value(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = np.asarray(rgb, dtype=np.float32) / 255.0
    mx, mn = x.max(axis=-1), x.min(axis=-1)
    delta = mx - mn
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    safe = np.where(delta > 1e-6, delta, 1.0)
    hue = np.where(mx == r, ((g - b) / safe) % 6.0, np.where(mx == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0))
    hue = np.where(delta > 1e-6, hue * 60.0, 0.0)
    sat = np.where(mx > 1e-6, delta / np.maximum(mx, 1e-6), 0.0)
    return hue, sat, mx


def reference_hue(rgb01) -> float:
    arr = np.asarray(rgb01, dtype=np.float32).reshape(1, 1, 3) * 255.0
    return float(hue_saturation_value(arr)[0][0, 0])


class CubeFinder:
    """Cubes of the reference ``colours`` (name -> RGB in [0, 1]) in a top-camera image.

    Colour is judged by chromaticity, not brightness, so a cube in the teacher's forearm shadow
    or under the warm lamp is still found and still told from its neighbours:

    1. the image is smoothed (Gaussian, ``smoothing_px``): sensor noise is what makes a dark
       pixel's hue wander;
    2. white balance: the illuminant is taken to be the median colour of the frame's
       unsaturated, non-skin pixels (the desk, which is nearly neutral), and each channel is
       divided by it, so the warm lamp no longer turns purple towards red or cyan towards green;
    3. a pixel is a cube's when its saturation (chroma / value) is at least ``min_saturation``,
       its chroma (max - min channel, 0-1) at least ``min_chroma`` (a dark shadowed cube keeps
       a chroma of 0.05-0.1; a neutral desk in the dark has noise far below it), its value at
       least ``min_value``, and its hue within ``hue_tolerance_deg`` of the cube's white-balanced
       reference hue (the six cube colours are 55-70 degrees apart);
    4. the largest such blob of at least ``min_pixels`` pixels is the cube.
    """

    def __init__(self, colours: dict[str, tuple[float, float, float]], hue_tolerance_deg: float = 22.0,
                 min_saturation: float = 0.45, min_value: float = 0.03, min_pixels: int = 12,
                 min_chroma: float = 0.035, smoothing_px: float = 1.0, white_balance: bool = True):
        if not colours:
            raise ValueError("CubeFinder needs at least one reference colour")
        self.colours = dict(colours)
        self.hue_tolerance_deg = hue_tolerance_deg
        self.min_saturation = min_saturation
        self.min_value = min_value
        self.min_pixels = min_pixels
        self.min_chroma = min_chroma
        self.smoothing_px = smoothing_px
        self.white_balance = white_balance
        self.hues_ = {name: reference_hue(c) for name, c in self.colours.items()}

    def illuminant(self, rgb: np.ndarray, skin_mask: np.ndarray | None = None) -> np.ndarray:
        """(3,) RGB gains' inverse: the median colour of the unsaturated, non-skin pixels, scaled
        to a mean of 1 (ones when fewer than a tenth of the pixels are such)."""
        x = np.asarray(rgb, dtype=np.float32)
        mx, mn = x.max(axis=-1), x.min(axis=-1)
        neutral = (mx > 20.0) & ((mx - mn) <= 0.5 * mx)     # the warm-lit desk has a saturation of 0.37
        if skin_mask is not None:
            neutral &= ~np.asarray(skin_mask, bool)
        if neutral.sum() < 0.1 * neutral.size:
            return np.ones(3, np.float32)
        light = np.median(x[neutral], axis=0)
        return (light / max(float(light.mean()), 1e-6)).astype(np.float32)

    def find(self, rgb: np.ndarray, skin_mask: np.ndarray | None = None) -> dict[str, CubeSighting | None]:
        rgb = check_rgb(rgb).astype(np.float32)
        if self.smoothing_px > 0:
            rgb = ndimage.gaussian_filter(rgb, (self.smoothing_px, self.smoothing_px, 0))
        if self.white_balance:
            rgb = np.clip(rgb / self.illuminant(rgb, skin_mask), 0.0, 255.0)
        hue, sat, val = hue_saturation_value(rgb)
        chroma = sat * val
        ok = (sat >= self.min_saturation) & (val >= self.min_value) & (chroma >= self.min_chroma)
        if skin_mask is not None:
            # holes in the skin mask are the hand too (a lit, ruddier patch of the wrist the
            # skin model missed): their saturated pixels would be "seen" as a red cube moving
            # with the hand
            hand = ndimage.binary_fill_holes(np.asarray(skin_mask, bool))
            ok &= ~ndimage.binary_dilation(hand, iterations=1)
        out: dict[str, CubeSighting | None] = {}
        for name, h in self.hues_.items():
            d = np.abs((hue - h + 180.0) % 360.0 - 180.0)
            pix = ok & (d <= self.hue_tolerance_deg)
            labels, n = ndimage.label(pix)
            if n == 0:
                out[name] = None
                continue
            areas = np.bincount(labels.ravel())[1:]
            k = int(areas.argmax())
            if areas[k] < self.min_pixels:
                out[name] = None
                continue
            v, u = np.nonzero(labels == k + 1)
            out[name] = CubeSighting(centre=(float(u.mean()), float(v.mean())), n_pixels=int(areas[k]))
        return out
