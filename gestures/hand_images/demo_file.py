"""The demonstration file: camera frames with timestamps and JSON metadata, in one NPZ.

Format ``therblig-demonstration`` version 1 (no pickle anywhere; read with
``np.load(allow_pickle=False)``):

==================  ==================  ====================================================
array               dtype, shape        meaning
==================  ==================  ====================================================
``frames``          uint8 (N, H, W, 3)  RGB images of the top camera, in time order
``timestamps``      float64 (N,)        seconds since the demonstration began, increasing
``metadata_json``   uint8 (B,)          UTF-8 JSON object (below)
==================  ==================  ====================================================

Metadata keys: ``format`` and ``version`` (required); ``camera`` with ``intrinsics``
(width, height, fx, fy, cx, cy), ``world_from_camera`` (4 x 4 list) and
``metres_per_pixel`` at the desk (required: the planner turns pixel distances into metres);
``colours`` (cube name -> RGB 0..1, required: cubes are found by colour); optional
``generator`` (how a simulated demonstration was made) and ``truth`` (per-frame ground truth
for evaluation only: shapes, therbligs, the demonstrated order; a planner never reads it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from gestures.errors import ModelFileError
from gestures.hand_images.files import atomic_save_npz, decode_json, encode_json, load_npz

DEMO_FORMAT = "therblig-demonstration"
DEMO_VERSION = 1


@dataclass
class Demonstration:
    frames: np.ndarray            # (N, H, W, 3) uint8
    timestamps: np.ndarray        # (N,) float64 seconds
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames)
        self.timestamps = np.asarray(self.timestamps, dtype=np.float64)
        problem = _problem(self.frames, self.timestamps, self.metadata)
        if problem:
            raise ModelFileError(f"not a valid demonstration: {problem}")

    @property
    def metres_per_pixel(self) -> float:
        return float(self.metadata["camera"]["metres_per_pixel"])

    @property
    def colours(self) -> dict[str, tuple[float, float, float]]:
        return {k: tuple(v) for k, v in self.metadata["colours"].items()}

    def __len__(self) -> int:
        return len(self.frames)


def _problem(frames: np.ndarray, timestamps: np.ndarray, meta: dict) -> str | None:
    if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[3] != 3:
        return f"frames must be uint8 (N, H, W, 3), got {frames.dtype} {frames.shape}"
    if len(frames) == 0:
        return "no frames"
    if timestamps.shape != (len(frames),):
        return f"{len(frames)} frames but timestamps of shape {timestamps.shape}"
    if not np.all(np.isfinite(timestamps)) or np.any(np.diff(timestamps) <= 0):
        return "timestamps must be finite and strictly increasing"
    cam = meta.get("camera")
    if not isinstance(cam, dict) or "metres_per_pixel" not in cam or "intrinsics" not in cam:
        return "metadata lacks camera.intrinsics / camera.metres_per_pixel"
    try:
        if not float(cam["metres_per_pixel"]) > 0:
            return "camera.metres_per_pixel must be positive"
    except (TypeError, ValueError):
        return "camera.metres_per_pixel must be a number"
    cols = meta.get("colours")
    if not isinstance(cols, dict) or not cols:
        return "metadata lacks the cube colours"
    for name, rgb in cols.items():
        if not (isinstance(rgb, (list, tuple)) and len(rgb) == 3):
            return f"colour of {name!r} must be three numbers"
    return None


def save_demonstration(path: str | os.PathLike, demo: Demonstration) -> None:
    """Write ``demo`` atomically (temp file, fsync, replace)."""
    meta = dict(demo.metadata, format=DEMO_FORMAT, version=DEMO_VERSION)
    atomic_save_npz(path, {"frames": demo.frames, "timestamps": demo.timestamps,
                           "metadata_json": encode_json(meta)})


def load_demonstration(path: str | os.PathLike) -> Demonstration:
    """Read a demonstration file; a truncated, corrupt or foreign file raises ModelFileError."""
    arrays = load_npz(path, required=("frames", "timestamps", "metadata_json"))
    meta = decode_json(arrays["metadata_json"], path)
    if meta.get("format") != DEMO_FORMAT:
        raise ModelFileError(f"{path}: not a demonstration file (format {meta.get('format')!r})")
    if meta.get("version") != DEMO_VERSION:
        raise ModelFileError(f"{path}: demonstration format version {meta.get('version')!r} "
                             f"is not supported (this reader knows version {DEMO_VERSION})")
    try:
        return Demonstration(arrays["frames"], arrays["timestamps"], meta)
    except ModelFileError as exc:
        raise ModelFileError(f"{path}: {exc}") from None
