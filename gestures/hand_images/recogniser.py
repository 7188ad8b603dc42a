"""The whole §3 pipeline over a demonstration: skin -> calibration -> CNN -> post-processing.

:class:`HandImageRecogniser` turns each frame into a hand shape (or undetermined, with the
reason), the hand's centre and, for every cube colour, where the cube is and how far it is
from the hand: everything the spatial rules of §5.3 need, computed from the images alone.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage
from sklearn.base import BaseEstimator, ClassifierMixin, clone

from gestures.base import batch_items, check_labels
from gestures.errors import (AmbiguousHandError, FeatureCountError, GestureError, HandModelFileError,
                             ImageFormatError, InvalidSampleError, NoHandError, NotFittedError,
                             SegmentTooShortError, TrainingDataError, UnknownGestureError)
from gestures.hand_images.calibration import CalibratedHand, HandCalibrator, centre_and_axis, cut_edges
from gestures.hand_images.classes import HAND_SHAPES, N_CLASSES, UNDETERMINED
from gestures.hand_images.cnn import CNNClassifier
from gestures.hand_images.demo_file import Demonstration, SkinSession
from gestures.hand_images.objects import CubeFinder
from gestures.hand_images.postprocess import UNDETERMINED_INDEX, resolve_transitive
from gestures.hand_images.skin import GMMSkinModel, session_samples

from gestures.persistence import ModelFile, load_model, save_model

MODELS_DIR = Path(__file__).resolve().parent / "models"
MODEL_FILE = MODELS_DIR / "hand_images.npz"     # the shipped models (kind "hand-images")
KIND = "hand-images"
KIND_VERSION = 1
# The top camera of the desk scene: 2.75 mm a pixel at the desk (scenes/hand/desk.py).
DEFAULT_METRES_PER_PIXEL = 0.0027515761331279435
MIN_IMAGE_PX = 28                               # an image smaller than the CNN's crop holds no usable hand
DEFAULT_CROP_M = 0.30   # side of the calibrated square on the desk, metres (fits a 1.25 hand)
# With size normalisation, the side is this many times sqrt(hand area): 0.30 m for the
# nominal hand (whose blob is about 0.146 m on a side, 53 pixels at 2.75 mm a pixel).
DEFAULT_SIZE_NORMALISE = 2.05
# Weight of a teacher's own skin (their 15-cell session) in the adapted skin mixture.
TEACHER_WEIGHT = 0.5


@dataclass
class Observations:
    """Per-frame results of the pipeline over one demonstration (N frames)."""

    timestamps: np.ndarray
    shapes: np.ndarray                 # (N,) class index after post-processing, -1 undetermined
    scores: np.ndarray                 # (N, 7) O8 scores, NaN where no usable hand
    hand_centre: np.ndarray            # (N, 2) pixels, NaN where no usable hand
    no_hand_reason: list               # (N,) None or why the frame had no usable hand
    cube_centre: dict = field(default_factory=dict)   # name -> (N, 2) pixels, NaN if unseen
    cube_gap_px: dict = field(default_factory=dict)   # name -> (N,) cube centre to nearest hand pixel
    metres_per_pixel: float = 1.0
    cube_pixels: dict = field(default_factory=dict)   # name -> (N,) pixels of the cube seen (0 unseen)
    pads: dict = field(default_factory=dict)          # marked place ("pad:A") -> (u, v) pixels, from the file

    def well_seen(self, name: str, fraction: float = 0.6, first: int = 5,
                  sliver: float = 0.3) -> np.ndarray:
        """Frames where most of the cube is visible, so its centre is not pulled by occlusion.

        "Most" is ``fraction`` of the cube's whole view: the 90th percentile of its pixel counts,
        or, when that percentile is a sliver -- below ``sliver`` (0.3) of the median of its
        ``first`` sightings -- that median.  The percentile alone is a sliver for a cube covered
        for nine tenths of its sightings, the base of a tower started early: development
        demonstration 5 cubes one tower, seed 82 (hand x1.25, which covered the base at the
        start): purple 417 pixels in its first frames, then 15-25-pixel slivers (percentile 0.06
        of it) beside the cube on it, which passed as well seen; its last "well-seen" centre,
        pulled 3 cm out by perspective, put it outside its own tower and the demonstration was
        refused.  The first sightings may only replace a sliver, never a plausible whole view:
        perspective alone makes one cube at most about 1.6-1.7 times larger in one view than in
        another (percentile >= 0.6 of the start), and nothing checks that a demonstration starts
        with every cube free on the desk (a wide-angle camera, a tower built before the start).
        A start view above 1/``fraction`` of the later whole view would leave no later frame well
        seen, switching off the checks of hidden moves and of the final towers (a hidden pick was
        read as a wrong program).  0.3 lies between the covered bases of the cached development
        and stop 14-15 demonstrations (0.05-0.25, then 0.39-0.41, where either view gives the
        same reading) and perspective's 0.6, with no cached cube within 0.05 of it.
        """
        n = np.asarray(self.cube_pixels.get(name, np.zeros(len(self.shapes))), dtype=float)
        seen = n[n > 0]
        if not len(seen):
            return np.zeros(len(n), bool)
        full, start = np.percentile(seen, 90), np.median(seen[:first])
        if full < sliver * start:
            full = start
        return n >= fraction * full

    def shape_names(self) -> list[str]:
        return [HAND_SHAPES[s] if s >= 0 else UNDETERMINED for s in self.shapes]


class HandImageRecogniser(ClassifierMixin, BaseEstimator):
    """Skin model, calibration, CNN and post-processing: a scikit-learn estimator over images.

    ``X`` is a list of top-camera RGB images ``(H, W, 3)`` (uint8, or floats 0-255) of one hand
    on the desk, ``metres_per_pixel`` the camera's scale; ``y`` their hand shapes (names of
    :data:`HAND_SHAPES`).  ``predict`` segments the skin, calibrates the hand (centre, principal
    axis, size) and gives the CNN's most probable shape; ``predict_proba`` its O8 scores, columns
    in the order of ``classes_`` (all of :data:`HAND_SHAPES`).  An image without a usable hand
    raises :class:`NoHandError` / :class:`AmbiguousHandError` naming it.

    ``fit(X, y, skin_pixels=None)`` trains the CNN (a clone of ``cnn``) on the calibrated crops of
    ``X``; images without a usable hand are left out (``n_unusable_``).  The skin model learns
    from a separate calibration session (§3.1.2), not from the shape images: give its pixels as
    ``skin_pixels=(skin_rgb, background_rgb)`` (a clone of ``skin`` is fitted on them), or give a
    fitted ``skin`` model, which is then used as it is.  :meth:`from_stages` builds the recogniser
    from stages trained apart (how the shipped models are assembled); each stage stays usable
    alone (:class:`GMMSkinModel`, :class:`HandCalibrator`, :class:`CNNClassifier`).

    ``observe(demo)`` runs the whole §3 pipeline over a demonstration (post-processing of
    transitive frames, cubes); ``teacher_weight``: a demonstration that carries the teacher's
    skin-sampling session (§3.1.2) is segmented by the trained skin model extended with that
    teacher's skin at this weight (:meth:`GMMSkinModel.adapted`); ``None`` ignores the session.

    Learned state: ``skin_``, ``cnn_``, ``classes_``, ``n_channels_`` (3).
    """

    n_channels = 3

    def __init__(self, skin: GMMSkinModel | None = None, cnn: CNNClassifier | None = None,
                 crop_m: float = DEFAULT_CROP_M, confident: float = 0.9, floor: float = 0.5,
                 max_distance: int = 6, size_normalise: float | None = DEFAULT_SIZE_NORMALISE,
                 teacher_weight: float | None = TEACHER_WEIGHT,
                 metres_per_pixel: float = DEFAULT_METRES_PER_PIXEL, complete_cut_hands: bool = True):
        self.skin = skin
        self.cnn = cnn
        self.crop_m = crop_m
        self.confident = confident
        self.floor = floor
        self.max_distance = max_distance
        self.size_normalise = size_normalise
        self.teacher_weight = teacher_weight
        self.metres_per_pixel = metres_per_pixel
        self.complete_cut_hands = complete_cut_hands

    @classmethod
    def from_stages(cls, skin: GMMSkinModel, cnn: CNNClassifier, **settings) -> "HandImageRecogniser":
        """A fitted recogniser made of a fitted skin model and a trained CNN."""
        if not hasattr(skin, "log_ratio_table_"):
            raise NotFittedError("the skin model is not trained; call fit() or load()")
        model = cls(skin=skin, cnn=cnn, **settings)
        model._set_fitted(skin, cnn)
        return model

    def _set_fitted(self, skin, cnn) -> None:
        self.skin_, self.cnn_ = skin, cnn
        self.classes_ = np.array(HAND_SHAPES)
        self.n_channels_ = self.n_channels

    def _check_fitted(self) -> None:
        if not hasattr(self, "skin_"):
            raise NotFittedError("the hand-image recogniser is not fitted: call fit, from_stages or load")

    # -- the estimator -------------------------------------------------------------------
    def fit(self, X, y, skin_pixels=None) -> "HandImageRecogniser":
        images = self._check_images(X)
        labels = check_labels(y, len(images))
        unknown = sorted({str(v) for v in labels if v not in HAND_SHAPES})
        if unknown:
            raise UnknownGestureError(f"unknown hand shape(s) {unknown}; known: {', '.join(HAND_SHAPES)}")
        if skin_pixels is not None:
            skin = (clone(self.skin, safe=False) if self.skin is not None else GMMSkinModel())
            skin.fit(*skin_pixels)
        elif self.skin is not None and hasattr(self.skin, "log_ratio_table_"):
            skin = self.skin
        else:
            raise TrainingDataError("fit needs skin_pixels=(skin_rgb, background_rgb) or a fitted skin model")
        crops, ok = self._crops(skin, images, strict=False)
        index = np.array([HAND_SHAPES.index(v) for v in labels])
        if len(set(index[ok])) < 2:
            raise TrainingDataError("fewer than two hand shapes have images with a usable hand")
        cnn = clone(self.cnn, safe=False) if self.cnn is not None else CNNClassifier()
        if hasattr(cnn, "members_"):
            del cnn.members_
        cnn.fit(crops[ok], index[ok])
        self._set_fitted(skin, cnn)
        self.n_unusable_ = int((~ok).sum())
        return self

    def predict_proba(self, X) -> np.ndarray:
        """(n, 7) O8 scores of each image's calibrated hand."""
        self._check_fitted()
        crops, _ = self._crops(self.skin_, self._check_images(X), strict=True)
        return np.asarray(self.cnn_.predict_proba(crops), dtype=float)

    def predict(self, X) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def _check_images(self, X) -> list[np.ndarray]:
        out = []
        for i, x in enumerate(batch_items(X, "image", "(H, W, 3)", item_ndim=3)):
            arr = np.asarray(x)
            if arr.ndim != 3:
                raise InvalidSampleError(f"image {i} must be (H, W, 3); got shape {arr.shape}")
            if arr.shape[2] != self.n_channels:
                raise FeatureCountError(f"image {i} has {arr.shape[2]} channels; RGB images have 3")
            if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)):
                raise InvalidSampleError(f"image {i} holds NaN, infinite or non-numeric values")
            if min(arr.shape[:2]) < MIN_IMAGE_PX:
                raise SegmentTooShortError(
                    f"image {i} is {arr.shape[1]} x {arr.shape[0]} pixels; at least {MIN_IMAGE_PX} on a side are needed")
            if arr.dtype != np.uint8:
                if arr.min() < 0 or arr.max() > 255:
                    raise InvalidSampleError(f"image {i} has values outside 0-255")
                arr = np.round(arr).astype(np.uint8)
            out.append(arr)
        return out

    def _crops(self, skin, images, strict: bool):
        calib = self.calibrator(self.metres_per_pixel)
        crops = np.zeros((len(images), 28, 28), np.float32)
        ok = np.zeros(len(images), bool)
        for i, rgb in enumerate(images):
            try:
                crops[i] = calib.transform(rgb, skin.predict_mask(rgb)).grey
                ok[i] = True
            except (NoHandError, AmbiguousHandError) as exc:
                if strict:
                    raise type(exc)(f"image {i}: {exc}") from None
        return crops, ok

    # -- the pipeline --------------------------------------------------------------------
    def calibrator(self, metres_per_pixel: float) -> HandCalibrator:
        return HandCalibrator(crop_px=self.crop_m / metres_per_pixel, size_normalise=self.size_normalise)

    def calibrate(self, rgb: np.ndarray, metres_per_pixel: float) -> CalibratedHand:
        """One frame to its calibrated hand; raises NoHandError / AmbiguousHandError."""
        self._check_fitted()
        return self.calibrator(metres_per_pixel).transform(rgb, self.skin_.predict_mask(rgb))

    def skin_for(self, demo: Demonstration) -> GMMSkinModel:
        """The skin model for this demonstration: adapted to its teacher's session if it has one."""
        self._check_fitted()
        if demo.calibration is None or self.teacher_weight is None:
            return self.skin_
        return adapted_to_session(self.skin_, demo.calibration, self.teacher_weight)

    def observe(self, demo: Demonstration) -> Observations:
        skin = self.skin_for(demo)
        mpp = demo.metres_per_pixel
        calib = self.calibrator(mpp)
        finder = CubeFinder(demo.colours)
        n = len(demo)
        crops = np.zeros((n, 28, 28), np.float32)
        have = np.zeros(n, bool)
        centre = np.full((n, 2), np.nan)
        reasons: list = [None] * n
        cube_c = {k: np.full((n, 2), np.nan) for k in demo.colours}
        gaps = {k: np.full(n, np.nan) for k in demo.colours}
        pixels = {k: np.zeros(n, int) for k in demo.colours}
        masks, blobs = [], []
        for i, rgb in enumerate(demo.frames):
            mask = skin.predict_mask(rgb)
            sightings = finder.find(rgb, mask)
            try:
                blob = calib.blob(mask)
            except GestureError as exc:
                reasons[i] = str(exc)
                blob = None
            masks.append(mask)
            blobs.append(blob)
            dist = ndimage.distance_transform_edt(~blob) if blob is not None else None
            for name, s in sightings.items():
                if s is None:
                    continue
                cube_c[name][i] = s.centre
                pixels[name][i] = s.n_pixels
                if dist is not None:
                    u, v = int(round(s.centre[0])), int(round(s.centre[1]))
                    gaps[name][i] = dist[min(max(v, 0), dist.shape[0] - 1), min(max(u, 0), dist.shape[1] - 1)]
        whole = self.whole_hand_area(blobs) if self.complete_cut_hands else None
        for i, (rgb, mask, blob) in enumerate(zip(demo.frames, masks, blobs)):
            if blob is None:
                continue
            try:
                hand = calib.transform(rgb, mask, full_area_px=whole, blob=blob)
            except GestureError as exc:
                reasons[i] = str(exc)
                continue
            crops[i], have[i] = hand.grey, True
            # the hand's place for the spatial rules: its visible part, as the planner measures it
            centre[i] = centre_and_axis(blob)[:2]
        scores = np.full((n, N_CLASSES), np.nan)
        if have.any():
            scores[have] = self.cnn_.predict_proba(crops[have])
        shapes = resolve_transitive(scores, self.confident, self.floor, self.max_distance)
        pads = {str(k): np.asarray(v, dtype=float).reshape(2) for k, v in (demo.metadata.get("pads") or {}).items()}
        return Observations(demo.timestamps.copy(), shapes, scores, centre, reasons, cube_c, gaps, mpp, pixels, pads)

    @staticmethod
    def whole_hand_area(blobs) -> float | None:
        """The area [pixels] of the demonstration's hand seen whole: the median over the frames
        whose hand blob lies inside the frame (None if there is none).  One teacher's hand keeps
        its size through a demonstration; its shapes vary the area by about ±16 %."""
        areas = [int(b.sum()) for b in blobs if b is not None and not cut_edges(b)]
        return float(np.median(areas)) if areas else None

    # -- files (gestures.persistence, kind "hand-images") ----------------------------------
    def save(self, path: str | os.PathLike = MODEL_FILE, note: str = "") -> Path:
        """Write skin model, CNN and settings to one model file; returns its path."""
        self._check_fitted()
        skin_meta, skin_arrays = self.skin_.to_file()
        cnn_meta, weights = self.cnn_.to_file()
        meta = dict(settings={k: getattr(self, k) for k in _SETTINGS}, skin=skin_meta, cnn=cnn_meta, note=note)
        arrays = {f"skin.{k}": v for k, v in skin_arrays.items()}
        return save_model(path, ModelFile(KIND, KIND_VERSION, meta, arrays, weights))

    @classmethod
    def load(cls, path: str | os.PathLike = MODEL_FILE) -> "HandImageRecogniser":
        path = Path(path)
        if not path.exists():
            raise HandModelFileError(f"{path}: no trained hand models; build them with "
                                     "`therblig models rebuild --only hand-images` or "
                                     "`therblig bench hand-images --save-models FILE`")
        f = load_model(path, KIND, (KIND_VERSION,), HandModelFileError, what="hand-image models")
        spec = f.meta.get("settings")
        if not isinstance(spec, dict):
            raise HandModelFileError(f"{path}: no settings")
        teacher_weight = spec.get("teacher_weight")
        numeric = isinstance(teacher_weight, (int, float)) and not isinstance(teacher_weight, bool)
        if teacher_weight is not None and not (numeric and 0.0 < teacher_weight <= 1.0):
            raise HandModelFileError(f"{path}: teacher_weight must be a number in (0, 1] or absent, "
                                     f"got {teacher_weight!r}")
        try:
            settings = dict(crop_m=float(spec["crop_m"]), confident=float(spec["confident"]),
                            floor=float(spec["floor"]), max_distance=int(spec["max_distance"]),
                            size_normalise=spec.get("size_normalise"), teacher_weight=teacher_weight,
                            metres_per_pixel=float(spec.get("metres_per_pixel", DEFAULT_METRES_PER_PIXEL)))
        except KeyError as exc:
            raise HandModelFileError(f"{path}: missing entry {exc}") from None
        except (TypeError, ValueError) as exc:
            raise HandModelFileError(f"{path}: an entry has the wrong type: {exc}") from None
        skin_arrays = {k[len("skin."):]: v for k, v in f.arrays.items() if k.startswith("skin.")}
        skin = GMMSkinModel.from_file(f.meta.get("skin", {}), skin_arrays, path)
        cnn = CNNClassifier.from_file(f.meta.get("cnn", {}), f.weights, path)
        return cls.from_stages(skin, cnn, **settings)


_SETTINGS = ("crop_m", "confident", "floor", "max_distance", "size_normalise", "teacher_weight", "metres_per_pixel")


def adapted_to_session(skin: GMMSkinModel, session: SkinSession, weight: float) -> GMMSkinModel:
    """``skin`` extended by the skin sampled in one user's §3.1.2 session (15 cells, each light)."""
    skin_px, _ = session_samples(session.frames, session.palm_px, session.radius_px, skin.smoothing)
    try:
        return skin.adapted(skin_px, weight)
    except ImageFormatError as exc:   # e.g. too few skin pixels round the recorded hand centres
        raise ImageFormatError(f"the teacher's skin session cannot adapt the skin model: {exc}") from None


def shape_index(name: str) -> int:
    return HAND_SHAPES.index(name) if name != UNDETERMINED else UNDETERMINED_INDEX
