"""Field checks for the loaders: every value read from a file is checked for type, range and
finiteness before it is used, and a refusal names the field.

Each check takes the value, the field's name as the user would look it up in the file, and the
loader's own error class (a :class:`common.errors.TherbligError` subclass); it returns the value
in its Python type or raises that class with one line.  A JSON ``true`` is never a number and
the string ``"5"`` is never an integer: a file that says ``"n_states": "five"`` is refused, not
coerced.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

__all__ = ["real", "integer", "boolean", "text", "real_list", "mapping", "finite_array",
           "stochastic"]


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def real(value, field: str, error: type[Exception], low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False) -> float:
    """A finite number in ``[low, high]`` (``(low, …`` with ``low_open``)."""
    if not _is_number(value) or not math.isfinite(float(value)):
        raise error(f"{field} must be a finite number, got {value!r}"[:300])
    value = float(value)
    if low is not None and (value < low or (low_open and value == low)):
        raise error(f"{field} must be {'>' if low_open else '>='} {low:g}, got {value:g}")
    if high is not None and (value > high or (high_open and value == high)):
        raise error(f"{field} must be {'<' if high_open else '<='} {high:g}, got {value:g}")
    return value


def integer(value, field: str, error: type[Exception], low: int | None = None, high: int | None = None) -> int:
    """A whole number in ``[low, high]`` (a float such as ``5.0`` is refused as well)."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise error(f"{field} must be a whole number, got {value!r}"[:300])
    value = int(value)
    if low is not None and value < low:
        raise error(f"{field} must be >= {low}, got {value}")
    if high is not None and value > high:
        raise error(f"{field} must be <= {high}, got {value}")
    return value


def boolean(value, field: str, error: type[Exception]) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise error(f"{field} must be true or false, got {value!r}"[:300])
    return bool(value)


def text(value, field: str, error: type[Exception], choices: Iterable[str] | None = None) -> str:
    if not isinstance(value, str):
        raise error(f"{field} must be a string, got {value!r}"[:300])
    if choices is not None and value not in tuple(choices):
        raise error(f"{field} must be one of {', '.join(map(str, choices))}, got {value!r}"[:300])
    return value


def real_list(value, field: str, error: type[Exception], length: int | None = None, **bounds) -> list[float]:
    """A list of finite numbers (of ``length`` if given), each within ``bounds`` (see :func:`real`)."""
    if not isinstance(value, (list, tuple)) or (length is not None and len(value) != length):
        raise error(f"{field} must be a list of {length if length is not None else ''} numbers, got {value!r}"[:300])
    return [real(v, f"{field}[{i}]", error, **bounds) for i, v in enumerate(value)]


def mapping(value, field: str, error: type[Exception]) -> dict:
    if not isinstance(value, dict):
        raise error(f"{field} must be a JSON object, got {type(value).__name__}")
    return value


def finite_array(value, field: str, error: type[Exception], shape: tuple | None = None,
                 low: float | None = None, high: float | None = None, low_open: bool = False) -> np.ndarray:
    """A real, finite array of ``shape`` (``None`` in the shape matches any length) within bounds."""
    a = np.asarray(value)
    if a.dtype.kind not in "iuf":
        raise error(f"{field} must be a real array, got dtype {a.dtype}")
    if shape is not None and (a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape))):
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise error(f"{field} has shape {a.shape}, expected {want}")
    if a.size and not np.all(np.isfinite(a)):
        raise error(f"{field} holds NaN or infinity")
    if a.size and low is not None and (a.min() < low or (low_open and a.min() == low)):
        raise error(f"{field} must be {'>' if low_open else '>='} {low:g} everywhere, its least value is {a.min():g}")
    if a.size and high is not None and a.max() > high:
        raise error(f"{field} must be <= {high:g} everywhere, its largest value is {a.max():g}")
    return a


def stochastic(value, field: str, error: type[Exception], shape: tuple | None = None, atol: float = 1e-6) -> np.ndarray:
    """A finite array of probabilities whose last axis sums to 1 (rows of a transition matrix)."""
    a = finite_array(value, field, error, shape, low=0.0, high=1.0 + atol)
    if a.size and not np.allclose(a.sum(axis=-1), 1.0, atol=atol, rtol=0.0):
        worst = float(np.abs(a.sum(axis=-1) - 1.0).max())
        raise error(f"{field}: rows of probabilities must sum to 1 (off by up to {worst:.3g})")
    return a

