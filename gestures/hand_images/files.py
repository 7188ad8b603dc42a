"""Safe files for the hand-image modules: NPZ without pickle, written atomically."""

from __future__ import annotations

import json
import os

import numpy as np

from gestures.errors import ModelFileError
from common.files import atomic_replace, read_npz


def atomic_save_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """Write a compressed NPZ atomically (an interrupted save leaves the old file intact)."""
    atomic_replace(path, lambda fh: np.savez_compressed(fh, **arrays))


def encode_json(obj) -> np.ndarray:
    return np.frombuffer(json.dumps(obj, sort_keys=True).encode("utf-8"), dtype=np.uint8)


def load_npz(path: str | os.PathLike, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Every array of an NPZ (never unpickling), or a :class:`ModelFileError` saying why not."""
    try:
        arrays = read_npz(path)
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such file") from None
    except ValueError as exc:
        raise ModelFileError(f"{path}: {exc}") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ModelFileError(f"{path}: missing arrays {missing}")
    return arrays


def decode_json(arr: np.ndarray, path) -> dict:
    try:
        meta = json.loads(np.asarray(arr, dtype=np.uint8).tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: metadata is not valid JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise ModelFileError(f"{path}: metadata must be a JSON object")
    return meta
