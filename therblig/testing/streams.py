"""Sensor streams for streaming recognisers' tests: seeded, smooth, and with the gaps real links have."""

from __future__ import annotations

import numpy as np

from skills.errors import ConfigurationError

__all__ = ["sample_stream"]


def sample_stream(rate: float = 50.0, duration: float = 2.0, dim: int = 3, *, gap: tuple[float, float] | None = None,
                  seed: int = 0) -> list[tuple[float, np.ndarray]]:
    """``(t, sample)`` pairs of a smooth ``dim``-channel signal at ``rate`` Hz with none inside ``gap``
    (a dropped radio link, a sensor restart), to feed a :class:`gestures.base.StreamingFrontEnd` with
    ``front.push(t, sample)``.  Seeded, so a test sees the same stream every run."""
    if rate <= 0 or duration <= 0 or dim < 1:
        raise ConfigurationError(f"sample_stream needs rate > 0, duration > 0 and dim >= 1 "
                                 f"(got {rate}, {duration}, {dim})")
    if gap is not None and not 0 <= gap[0] < gap[1]:
        raise ConfigurationError(f"gap must be (start, end) with 0 <= start < end, got {gap}")
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, dim)
    out = []
    for i in range(int(round(duration * rate))):
        t = i / rate
        if gap is not None and gap[0] <= t < gap[1]:
            continue
        out.append((t, np.sin(2 * np.pi * 0.5 * t + phase) + 0.01 * rng.standard_normal(dim)))
    return out
