"""Synthetic units of a fixed amount of work: the scaling benchmark's sweeps and the tests'.

The work is counted in iterations, never in seconds, so a unit's result is a function of its
arguments alone (identical in any process) while its duration depends on the machine:
:func:`iterations_for` measures once how many iterations make about a given number of seconds
here.  The failing units raise, fail once, or end their worker process, as the execution
layer's failure handling must expect.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

_MODULUS = 2_147_483_647     # 2^31 - 1, the Park-Miller generator
_MULTIPLIER = 48_271


def work(seed: int, iterations: int) -> dict:
    """``iterations`` steps of a Park-Miller generator from ``seed``: pure Python on one core."""
    x = int(seed) % (_MODULUS - 1) + 1
    for _ in range(int(iterations)):
        x = (x * _MULTIPLIER) % _MODULUS
    return {"seed": int(seed), "iterations": int(iterations), "state": x}


def noop(seed: int) -> dict:
    """A near-empty unit: what is left of a unit's cost is the execution layer's overhead."""
    return {"seed": int(seed)}


def iterations_for(seconds: float, *, probe: int = 200_000) -> int:
    """About how many :func:`work` iterations take ``seconds`` on this machine (best of three probes)."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        work(0, probe)
        best = min(best, time.perf_counter() - t0)
    return max(1, int(probe * seconds / max(best, 1e-9)))


def fail_for(seed: int, failing: tuple[int, ...] = ()) -> dict:
    """Raise :class:`ValueError` for the seeds in ``failing``, else a near-empty result."""
    if int(seed) in failing:
        raise ValueError(f"unit {seed} fails on purpose")
    return {"seed": int(seed)}


def fail_once(seed: int, marker_dir: str) -> dict:
    """Fail the first attempt of ``seed`` (a marker file in ``marker_dir`` remembers it across processes)."""
    marker = Path(marker_dir) / f"attempted-{int(seed)}"
    if not marker.exists():
        marker.write_text("1")
        raise RuntimeError(f"unit {seed}: first attempt fails on purpose")
    return {"seed": int(seed)}


def die_for(seed: int, dying: tuple[int, ...], driver_pid: int) -> dict:
    """End this worker process at once for the seeds in ``dying`` (never the driver's own process)."""
    if int(seed) in dying and os.getpid() != int(driver_pid):
        os._exit(17)
    return {"seed": int(seed)}


def weighted_sum(seed: int, values) -> float:
    """``seed`` times the sum of ``values``: a unit that reads a large argument shared by many units."""
    return float(int(seed) * sum(float(v) for v in values))
