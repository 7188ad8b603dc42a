"""Input checks shared by the HALS pipeline: finite 2-D sequences with the right width."""

from __future__ import annotations

import numpy as np

from gestures.errors import FeatureCountError, InvalidSampleError, SegmentTooShortError


def as_sequence(x, n_features: int | None = None, min_length: int = 1,
                what: str = "sequence") -> np.ndarray:
    """``x`` as a float (T, D) array, or a specific :class:`GestureError` saying what is wrong.

    A 1-D array is one channel (``(T,)`` becomes ``(T, 1)``) wherever one channel is expected
    or the width is not known yet."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidSampleError(f"{what} is not a numeric array: {exc}") from None
    if arr.ndim == 1 and n_features in (None, 1):
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InvalidSampleError(
            f"{what} must be a 2-D array (samples x features); got shape {arr.shape}")
    if n_features is not None and arr.shape[1] != n_features:
        raise FeatureCountError(
            f"{what} has {arr.shape[1]} features per sample; the library expects {n_features}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise InvalidSampleError(f"{what} holds NaN or infinite values (first at sample {bad})")
    if len(arr) < min_length:
        raise SegmentTooShortError(
            f"{what} has {len(arr)} samples; at least {min_length} are needed to score it")
    return np.ascontiguousarray(arr)


def as_frame(x, n_features: int | None) -> np.ndarray:
    """One sample as a float (D,) array, checked like :func:`as_sequence`."""
    try:
        arr = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidSampleError(f"frame is not numeric: {exc}") from None
    if n_features is not None and arr.shape[0] != n_features:
        raise FeatureCountError(
            f"frame has {arr.shape[0]} features; the recogniser expects {n_features}")
    if not np.all(np.isfinite(arr)):
        raise InvalidSampleError("frame holds NaN or infinite values")
    return arr
