"""Safe files for the hand-image modules: NPZ without pickle, written atomically."""

from __future__ import annotations

import json
import os

import numpy as np

from common.files import MAX_FILE_BYTES, atomic_replace, parse_json, read_npz
from gestures.errors import ModelFileError


def atomic_save_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """Write a compressed NPZ atomically (an interrupted save leaves the old file intact)."""
    atomic_replace(path, lambda fh: np.savez_compressed(fh, **arrays))


def encode_json(obj) -> np.ndarray:
    return np.frombuffer(json.dumps(obj, sort_keys=True).encode("utf-8"), dtype=np.uint8)


def load_npz(path: str | os.PathLike, required: tuple[str, ...], error: type[ModelFileError] = ModelFileError,
             max_bytes: int = MAX_FILE_BYTES) -> dict[str, np.ndarray]:
    """Every array of an NPZ (never unpickling), or ``error`` saying why not."""
    try:
        arrays = read_npz(path, max_bytes)
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except ValueError as exc:
        raise error(f"{path}: {exc}") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise error(f"{path}: missing arrays {missing}")
    return arrays


def decode_json(arr: np.ndarray, path, error: type[ModelFileError] = ModelFileError) -> dict:
    """Strict JSON (no NaN, at most 64 levels deep) from a uint8 array, or ``error``."""
    a = np.asarray(arr)
    if a.dtype != np.uint8 or a.ndim != 1:
        raise error(f"{path}: metadata must be UTF-8 bytes (a 1-D uint8 array), got {a.dtype} {a.shape}")
    try:
        meta = parse_json(a.tobytes())
    except ValueError as exc:
        raise error(f"{path}: metadata is not valid: {exc}") from None
    if not isinstance(meta, dict):
        raise error(f"{path}: metadata must be a JSON object")
    return meta
