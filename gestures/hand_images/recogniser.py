"""The whole §3 pipeline over a demonstration: skin -> calibration -> CNN -> post-processing.

:class:`HandImageRecogniser` turns each frame into a hand shape (or undetermined, with the
reason), the hand's centre and, for every cube colour, where the cube is and how far it is
from the hand: everything the spatial rules of §5.3 need, computed from the images alone.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from gestures.errors import GestureError, ImageFormatError, ModelFileError
from gestures.hand_images.calibration import CalibratedHand, HandCalibrator
from gestures.hand_images.classes import HAND_SHAPES, N_CLASSES, UNDETERMINED
from gestures.hand_images.cnn import CNNClassifier
from gestures.hand_images.demo_file import Demonstration, SkinSession
from gestures.hand_images.objects import CubeFinder
from gestures.hand_images.postprocess import UNDETERMINED_INDEX, resolve_transitive
from gestures.hand_images.skin import GMMSkinModel, session_samples

MODELS_DIR = Path(__file__).resolve().parent / "models"
MANIFEST = MODELS_DIR / "manifest_v1.json"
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

    def well_seen(self, name: str, fraction: float = 0.6) -> np.ndarray:
        """Frames where most of the cube is visible, so its centre is not pulled by occlusion."""
        n = np.asarray(self.cube_pixels.get(name, np.zeros(len(self.shapes))), dtype=float)
        if not (n > 0).any():
            return np.zeros(len(n), bool)
        full = np.percentile(n[n > 0], 90)
        return n >= fraction * full

    def shape_names(self) -> list[str]:
        return [HAND_SHAPES[s] if s >= 0 else UNDETERMINED for s in self.shapes]


class HandImageRecogniser:
    """Skin model, calibration, CNN and post-processing over a demonstration's frames.

    ``teacher_weight``: a demonstration that carries the teacher's skin-sampling session
    (§3.1.2) is segmented by the trained skin model extended with that teacher's skin at this
    weight (:meth:`GMMSkinModel.adapted`); ``None`` ignores the session.
    """

    def __init__(self, skin: GMMSkinModel, cnn: CNNClassifier, crop_m: float = DEFAULT_CROP_M,
                 confident: float = 0.9, floor: float = 0.5, max_distance: int = 6,
                 size_normalise: float | None = DEFAULT_SIZE_NORMALISE,
                 teacher_weight: float | None = TEACHER_WEIGHT):
        self.size_normalise = size_normalise
        self.teacher_weight = teacher_weight
        self.skin = skin
        self.cnn = cnn
        self.crop_m = crop_m
        self.confident = confident
        self.floor = floor
        self.max_distance = max_distance

    def calibrator(self, metres_per_pixel: float) -> HandCalibrator:
        return HandCalibrator(crop_px=self.crop_m / metres_per_pixel, size_normalise=self.size_normalise)

    def calibrate(self, rgb: np.ndarray, metres_per_pixel: float) -> CalibratedHand:
        """One frame to its calibrated hand; raises NoHandError / AmbiguousHandError."""
        return self.calibrator(metres_per_pixel).transform(rgb, self.skin.predict_mask(rgb))

    def skin_for(self, demo: Demonstration) -> GMMSkinModel:
        """The skin model for this demonstration: adapted to its teacher's session if it has one."""
        if demo.calibration is None or self.teacher_weight is None:
            return self.skin
        return adapted_to_session(self.skin, demo.calibration, self.teacher_weight)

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
        for i, rgb in enumerate(demo.frames):
            mask = skin.predict_mask(rgb)
            sightings = finder.find(rgb, mask)
            try:
                blob = calib.blob(mask)
                hand = calib.transform(rgb, mask)
            except GestureError as exc:
                reasons[i] = str(exc)
                blob = None
            else:
                crops[i], have[i], centre[i] = hand.grey, True, hand.centre
            dist = ndimage.distance_transform_edt(~blob) if blob is not None else None
            for name, s in sightings.items():
                if s is None:
                    continue
                cube_c[name][i] = s.centre
                pixels[name][i] = s.n_pixels
                if dist is not None:
                    u, v = int(round(s.centre[0])), int(round(s.centre[1]))
                    gaps[name][i] = dist[min(max(v, 0), dist.shape[0] - 1), min(max(u, 0), dist.shape[1] - 1)]
        scores = np.full((n, N_CLASSES), np.nan)
        if have.any():
            scores[have] = self.cnn.predict_proba(crops[have])
        shapes = resolve_transitive(scores, self.confident, self.floor, self.max_distance)
        return Observations(demo.timestamps.copy(), shapes, scores, centre, reasons, cube_c, gaps, mpp, pixels)

    # -- the shipped models --------------------------------------------------------------
    def save(self, folder: str | os.PathLike, note: str = "") -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        self.skin.save(folder / "skin_gmm_v1.npz")
        self.cnn.save(folder / "cnn_v1.pt")
        manifest = dict(format="therblig-hand-models", version=1, skin="skin_gmm_v1.npz", cnn="cnn_v1.pt",
                        crop_m=self.crop_m, size_normalise=self.size_normalise,
                        confident=self.confident, floor=self.floor,
                        max_distance=self.max_distance, teacher_weight=self.teacher_weight, note=note)
        from gestures.hand_images.files import atomic_replace

        atomic_replace(folder / "manifest_v1.json", lambda fh: fh.write(json.dumps(manifest, indent=2).encode()))
        return folder / "manifest_v1.json"

    @classmethod
    def load(cls, manifest: str | os.PathLike = MANIFEST) -> "HandImageRecogniser":
        manifest = Path(manifest)
        try:
            spec = json.loads(manifest.read_text())
        except FileNotFoundError:
            raise ModelFileError(f"{manifest}: no trained hand models; train them with "
                                 "`therblig bench hand-images --save-models DIR`") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ModelFileError(f"{manifest}: not valid JSON: {exc}") from None
        if spec.get("format") != "therblig-hand-models" or spec.get("version") != 1:
            raise ModelFileError(f"{manifest}: not a therblig-hand-models v1 manifest")
        teacher_weight = spec.get("teacher_weight")
        numeric = isinstance(teacher_weight, (int, float)) and not isinstance(teacher_weight, bool)
        if teacher_weight is not None and not (numeric and 0.0 < teacher_weight <= 1.0):
            raise ModelFileError(f"{manifest}: teacher_weight must be a number in (0, 1] or absent, "
                                 f"got {teacher_weight!r}")
        try:
            skin_file, cnn_file = manifest.parent / spec["skin"], manifest.parent / spec["cnn"]
            settings = dict(crop_m=float(spec["crop_m"]), confident=float(spec["confident"]),
                            floor=float(spec["floor"]), max_distance=int(spec["max_distance"]),
                            size_normalise=spec.get("size_normalise"), teacher_weight=teacher_weight)
        except KeyError as exc:
            raise ModelFileError(f"{manifest}: missing entry {exc}") from None
        except (TypeError, ValueError) as exc:
            raise ModelFileError(f"{manifest}: an entry has the wrong type: {exc}") from None
        return cls(GMMSkinModel.load(skin_file), CNNClassifier.load(cnn_file), **settings)


def adapted_to_session(skin: GMMSkinModel, session: SkinSession, weight: float) -> GMMSkinModel:
    """``skin`` extended by the skin sampled in one user's §3.1.2 session (15 cells, each light)."""
    skin_px, _ = session_samples(session.frames, session.palm_px, session.radius_px, skin.smoothing)
    try:
        return skin.adapted(skin_px, weight)
    except ImageFormatError as exc:   # e.g. too few skin pixels round the recorded hand centres
        raise ImageFormatError(f"the teacher's skin session cannot adapt the skin model: {exc}") from None


def shape_index(name: str) -> int:
    return HAND_SHAPES.index(name) if name != UNDETERMINED else UNDETERMINED_INDEX
