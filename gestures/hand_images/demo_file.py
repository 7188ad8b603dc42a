"""The demonstration file: camera frames with timestamps and JSON metadata, in one NPZ.

Format ``therblig-demonstration`` version 1 (no pickle anywhere; read with
``np.load(allow_pickle=False)``):

==================  ==================  ====================================================
array               dtype, shape        meaning
==================  ==================  ====================================================
``frames``          uint8 (N, H, W, 3)  RGB images of the top camera, in time order
``timestamps``      float64 (N,)        seconds since the demonstration began, increasing
``metadata_json``   uint8 (B,)          UTF-8 JSON object (below)
``calibration_*``   (optional)          the teacher's skin-sampling session (below)
==================  ==================  ====================================================

The optional skin-sampling session (§3.1.2) is what the teacher did before demonstrating: an
open hand held over each of the 15 workspace cells, under each light.  Three arrays, all or
none: ``calibration_frames`` uint8 (K, H, W, 3), ``calibration_palm_px`` float64 (K, 2) the
hand centre (u, v) in each, ``calibration_radius_px`` float64 (K,) the radius of the skin
disk sampled round it.  A recogniser adapts its skin model to the teacher from these frames
(never from the demonstration's own frames).  Files without them are still version 1.

Metadata keys: ``format`` and ``version`` (required); ``camera`` with ``intrinsics``
(width, height, fx, fy, cx, cy), ``world_from_camera`` (4 x 4 list) and
``metres_per_pixel`` at the desk (required: the planner turns pixel distances into metres);
``colours`` (cube name -> RGB 0..1, required: cubes are found by colour); optional ``pads``
(marked places on the desk, ``"pad:A"`` -> (u, v) pixel centre in the frames: where a cube
released on the desk counts as put on a pad); optional
``generator`` (how a simulated demonstration was made) and ``truth`` (per-frame ground truth
for evaluation only: shapes, therbligs, the demonstrated order; a planner never reads it).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from gestures.errors import DemonstrationFileError
from gestures.hand_images.files import atomic_save_npz, decode_json, encode_json, load_npz

#: the largest demonstration read (a minute of 640 x 480 frames at 15 Hz is ~800 MB unpacked)
MAX_DEMO_BYTES = 2 << 30

DEMO_FORMAT = "therblig-demonstration"
DEMO_VERSION = 1
_SESSION_ARRAYS = ("frames", "palm_px", "radius_px")


@dataclass
class SkinSession:
    """The teacher's §3.1.2 sampling session: frames, hand centre and sampled radius in each."""

    frames: np.ndarray            # (K, H, W, 3) uint8
    palm_px: np.ndarray           # (K, 2) float64 (u, v)
    radius_px: np.ndarray         # (K,) float64

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames)
        self.palm_px = np.asarray(self.palm_px, dtype=np.float64)
        self.radius_px = np.asarray(self.radius_px, dtype=np.float64)
        f = self.frames
        if f.dtype != np.uint8 or f.ndim != 4 or f.shape[3] != 3 or len(f) == 0:
            raise DemonstrationFileError(f"not a valid skin session: frames must be uint8 (K, H, W, 3), "
                                 f"got {f.dtype} {f.shape}")
        if self.palm_px.shape != (len(f), 2) or self.radius_px.shape != (len(f),):
            raise DemonstrationFileError(f"not a valid skin session: {len(f)} frames but hand centres of shape "
                                 f"{self.palm_px.shape} and radii of shape {self.radius_px.shape}")
        if not (np.all(np.isfinite(self.palm_px)) and np.all(self.radius_px > 0)):
            raise DemonstrationFileError("not a valid skin session: hand centres must be finite and radii positive")

    def __len__(self) -> int:
        return len(self.frames)


@dataclass
class Demonstration:
    frames: np.ndarray            # (N, H, W, 3) uint8
    timestamps: np.ndarray        # (N,) float64 seconds
    metadata: dict = field(default_factory=dict)
    calibration: SkinSession | None = None   # the teacher's skin-sampling session, if recorded

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames)
        problem = _problem(self.frames, np.asarray(self.timestamps), self.metadata)
        self.timestamps = np.asarray(self.timestamps, dtype=np.float64)
        if problem:
            raise DemonstrationFileError(f"not a valid demonstration: {problem}")
        if self.calibration is not None and self.calibration.frames.shape[1:] != self.frames.shape[1:]:
            raise DemonstrationFileError(f"not a valid demonstration: skin-session frames of shape "
                                 f"{self.calibration.frames.shape[1:]} differ from the frames' {self.frames.shape[1:]}")

    @property
    def metres_per_pixel(self) -> float:
        return float(self.metadata["camera"]["metres_per_pixel"])

    @property
    def colours(self) -> dict[str, tuple[float, float, float]]:
        return {k: tuple(v) for k, v in self.metadata["colours"].items()}

    def __len__(self) -> int:
        return len(self.frames)


#: a desk camera sees the desk at millimetres per pixel; a metre per pixel is already absurd
MAX_METRES_PER_PIXEL = 1.0


def _is_real(value) -> bool:
    """A finite JSON number (not a bool, not a string that looks like one)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:   # an integer beyond any float
        return False


def _problem(frames: np.ndarray, timestamps: np.ndarray, meta: dict) -> str | None:
    if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[3] != 3:
        return f"frames must be uint8 (N, H, W, 3), got {frames.dtype} {frames.shape}"
    if len(frames) == 0:
        return "no frames"
    if timestamps.shape != (len(frames),):
        return f"{len(frames)} frames but timestamps of shape {timestamps.shape}"
    if timestamps.dtype.kind not in "iuf":
        return f"timestamps must be real numbers, got {timestamps.dtype}"
    if not np.all(np.isfinite(timestamps)) or np.any(np.diff(timestamps) <= 0):
        return "timestamps must be finite and strictly increasing"
    cam = meta.get("camera")
    if not isinstance(cam, dict) or "metres_per_pixel" not in cam or "intrinsics" not in cam:
        return "metadata lacks camera.intrinsics / camera.metres_per_pixel"
    mpp = cam["metres_per_pixel"]
    if not _is_real(mpp):
        return "camera.metres_per_pixel must be a number"
    if not 0 < mpp <= MAX_METRES_PER_PIXEL:
        return f"camera.metres_per_pixel must lie in (0, {MAX_METRES_PER_PIXEL:g}] m, got {mpp!r}"
    cols = meta.get("colours")
    if not isinstance(cols, dict) or not cols:
        return "metadata lacks the cube colours"
    for name, rgb in cols.items():
        if not (isinstance(rgb, (list, tuple)) and len(rgb) == 3
                and all(_is_real(v) and 0.0 <= v <= 1.0 for v in rgb)):
            return f"colour of {name!r} must be three numbers in [0, 1]"
    return None


def save_demonstration(path: str | os.PathLike, demo: Demonstration) -> None:
    """Write ``demo`` atomically (temp file, fsync, replace)."""
    meta = dict(demo.metadata, format=DEMO_FORMAT, version=DEMO_VERSION)
    arrays = {"frames": demo.frames, "timestamps": demo.timestamps, "metadata_json": encode_json(meta)}
    if demo.calibration is not None:
        arrays.update({f"calibration_{k}": getattr(demo.calibration, k) for k in _SESSION_ARRAYS})
    atomic_save_npz(path, arrays)


def load_demonstration(path: str | os.PathLike) -> Demonstration:
    """Read a demonstration file; a truncated, corrupt or foreign file raises DemonstrationFileError."""
    arrays = load_npz(path, required=("frames", "timestamps", "metadata_json"), error=DemonstrationFileError,
                      max_bytes=MAX_DEMO_BYTES)
    meta = decode_json(arrays["metadata_json"], path, DemonstrationFileError)
    if meta.get("format") != DEMO_FORMAT:
        raise DemonstrationFileError(f"{path}: not a demonstration file (format {meta.get('format')!r})")
    if meta.get("version") != DEMO_VERSION:
        raise DemonstrationFileError(f"{path}: demonstration format version {meta.get('version')!r} "
                             f"is not supported (this reader knows version {DEMO_VERSION})")
    present = [k for k in _SESSION_ARRAYS if f"calibration_{k}" in arrays]
    if present and len(present) != len(_SESSION_ARRAYS):
        raise DemonstrationFileError(f"{path}: the skin session needs all of calibration_{{{', '.join(_SESSION_ARRAYS)}}}, "
                             f"found only {present}")
    try:
        session = SkinSession(*(arrays[f"calibration_{k}"] for k in _SESSION_ARRAYS)) if present else None
        return Demonstration(arrays["frames"], arrays["timestamps"], meta, session)
    except DemonstrationFileError as exc:
        raise DemonstrationFileError(f"{path}: {exc}") from None
