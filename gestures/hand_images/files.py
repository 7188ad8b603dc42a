"""Safe files for the hand-image modules: NPZ without pickle, written atomically."""

from __future__ import annotations

import json
import os
import zipfile

import numpy as np

from gestures.errors import ModelFileError
from gestures.files import atomic_replace


def atomic_save_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """Write a compressed NPZ atomically (an interrupted save leaves the old file intact)."""
    atomic_replace(path, lambda fh: np.savez_compressed(fh, **arrays))


def encode_json(obj) -> np.ndarray:
    return np.frombuffer(json.dumps(obj, sort_keys=True).encode("utf-8"), dtype=np.uint8)


def load_npz(path: str | os.PathLike, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Every array of an NPZ (never unpickling), or a :class:`ModelFileError` saying why not."""
    try:
        with np.load(os.fspath(path), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such file") from None
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError, zipfile.LargeZipFile) as exc:
        raise ModelFileError(f"{path}: not a readable NPZ file (truncated or corrupt?): {exc}") from None
    except Exception as exc:  # zlib.error and friends from a damaged member
        raise ModelFileError(f"{path}: not a readable NPZ file (truncated or corrupt?): {exc}") from None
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
