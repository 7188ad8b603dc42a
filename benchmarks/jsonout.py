"""Strict JSON for benchmark results: what ``--json`` prints and ``report.json`` holds.

A benchmark's figures may be undefined (a class with no test image, no demonstrations run):
those are written as ``null``, never as ``NaN``, which is not JSON and which many readers
refuse.  numpy scalars become plain numbers.
"""

from __future__ import annotations

import json
import math

import numpy as np


def json_safe(value):
    """``value`` with numpy scalars and arrays made plain and NaN/infinite floats made ``None``."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def to_json(value, **kwargs) -> str:
    """``value`` as strict JSON text (undefined figures as null)."""
    return json.dumps(json_safe(value), allow_nan=False, **kwargs)
