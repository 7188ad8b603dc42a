"""Summaries a sweep reports: the Wilson score interval of a success rate, and distributions."""

from __future__ import annotations

import math
from typing import Iterable

#: z of the two-sided 95 % interval
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of ``successes`` out of ``n`` (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or n successes,
    which is where a robot's success rate over a few hundred seeds usually lies.
    """
    if n <= 0:
        return (0.0, 1.0)
    if not 0 <= successes <= n:
        raise ValueError(f"successes must lie in [0, {n}], got {successes}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def distribution(values: Iterable[float | None]) -> dict | None:
    """``n``, ``min``, ``p05``, ``median``, ``mean``, ``p95``, ``max`` of the finite values (None if none)."""
    xs = sorted(float(v) for v in values if v is not None and math.isfinite(float(v)))
    if not xs:
        return None

    def q(p: float) -> float:
        # linear interpolation between order statistics (numpy's default)
        pos = p * (len(xs) - 1)
        lo = int(math.floor(pos))
        hi = min(lo + 1, len(xs) - 1)
        return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)

    return {"n": len(xs), "min": xs[0], "p05": q(0.05), "median": q(0.5), "mean": sum(xs) / len(xs),
            "p95": q(0.95), "max": xs[-1]}
