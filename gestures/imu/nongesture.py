"""Wrist-IMU streams that hold no command: what a recogniser must stay silent through.

Five kinds, each a fixed, documented recipe (``bench imu-false-alarms`` uses them as they are
and never tunes them); the wrist's motion goes through the same sensor model as
:func:`gestures.imu.simulator.simulate_session` (specific force and body rates in the strapped
sensor's frame, a per-stream bias, white noise of :data:`~gestures.imu.simulator.DIFFICULTY`):

``idle``
    the arm at rest, only the sensor's own bias and noise;
``noise``
    at rest, with three times the sensor noise (a cheap or vibrating sensor);
``drift``
    the resting wrist wandering slowly: 5 cm of drift below 0.5 Hz and a slow tilt of up to
    about 0.3 rad (five times the drift of the sessions);
``periodic``
    the sessions' non-gesture arm motions (a reach out and back, 0.5-1.3 s, 5-25 cm, a random
    direction) one every 2.5 s without pause, and walking: a 0.9 Hz forward-backward arm swing
    of 4 cm with a 2 Hz vertical bob of 1 cm;
``sweep``
    the adversarial case: a left-right wave of 8 cm whose frequency sweeps up and down between
    0.5 and 4 Hz (one sweep a minute, logarithmic), so it passes through every user's waving
    frequency.  It *is* gesture-like motion without the start and end of a gesture.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from gestures.errors import GestureError
from gestures.imu.simulator import DIFFICULTY, ideal_readings, make_user

__all__ = ["KINDS", "nongesture_stream"]

KINDS = ("idle", "noise", "drift", "periodic", "sweep")

NOISE_FACTOR = 3.0
DRIFT_M, DRIFT_TILT_RAD = 0.05, 0.3
REACH_EVERY_S = 2.5
WALK_HZ, WALK_SWING_M, WALK_BOB_HZ, WALK_BOB_M = 0.9, 0.04, 2.0, 0.01
SWEEP_AMPLITUDE_M, SWEEP_LOW_HZ, SWEEP_HIGH_HZ, SWEEP_PERIOD_S = 0.08, 0.5, 4.0, 60.0


def _lowpassed(rng, n: int, rate: float, scale: float) -> np.ndarray:
    sos = butter(2, 0.5, fs=rate, output="sos")
    x = sosfiltfilt(sos, rng.normal(size=(n, 3)), axis=0)
    return x * (scale / max(1e-12, x.std()))


def _reaches(rng, n: int, rate: float) -> tuple[np.ndarray, np.ndarray]:
    d = DIFFICULTY
    pos, rot = np.zeros((n, 3)), np.zeros((n, 3))
    every = int(round(REACH_EVERY_S * rate))
    for start in range(0, n - every + 1, every):
        m = int(round(rng.uniform(*d.nongesture_duration_s) * rate))
        shape = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(m) / m)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        pos[start:start + m] = (rng.uniform(*d.nongesture_amplitude_m) * shape)[:, None] * direction
        rot[start:start + m] = (0.3 * shape)[:, None] * axis
    return pos, rot


def _motion(kind: str, n: int, rate: float, rng) -> tuple[np.ndarray, np.ndarray, float]:
    """(position, rotation vector, noise factor) of the wrist for ``kind``."""
    t = np.arange(n) / rate
    pos, rot = np.zeros((n, 3)), np.zeros((n, 3))
    noise = 1.0
    if kind == "noise":
        noise = NOISE_FACTOR
    elif kind == "drift":
        pos = _lowpassed(rng, n, rate, DRIFT_M)
        rot = _lowpassed(rng, n, rate, DRIFT_TILT_RAD / 3.0)
    elif kind == "periodic":
        half = n // 2
        pos[:half], rot[:half] = _reaches(rng, half, rate)
        tw = t[half:] - t[half]
        pos[half:, 0] = WALK_SWING_M * np.sin(2 * np.pi * WALK_HZ * tw)
        pos[half:, 2] = WALK_BOB_M * np.sin(2 * np.pi * WALK_BOB_HZ * tw)
        rot[half:, 1] = 0.1 * np.sin(2 * np.pi * WALK_HZ * tw)
    elif kind == "sweep":
        # log-frequency triangle: low -> high -> low once per period; phase is the integral
        u = (t % SWEEP_PERIOD_S) / SWEEP_PERIOD_S
        tri = 1.0 - np.abs(2.0 * u - 1.0)
        freq = SWEEP_LOW_HZ * (SWEEP_HIGH_HZ / SWEEP_LOW_HZ) ** tri
        phase = 2 * np.pi * np.cumsum(freq) / rate
        envelope = np.minimum(1.0, t / 1.0)          # no step at the start
        pos[:, 1] = SWEEP_AMPLITUDE_M * envelope * np.sin(phase)
        rot[:, 0] = 0.3 * envelope * np.sin(phase)
    elif kind != "idle":
        raise GestureError(f"unknown non-gesture stream {kind!r} (known: {', '.join(KINDS)})")
    return pos, rot, noise


def nongesture_stream(kind: str, minutes: float, seed: int = 0, user: int = 0,
                      population_seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps, samples (n, 6)) of ``minutes`` of stream ``kind`` worn by simulated ``user``."""
    if not (isinstance(minutes, (int, float)) and np.isfinite(minutes) and 0 < minutes <= 600):
        raise GestureError(f"minutes must lie in (0, 600], got {minutes!r}")
    d = DIFFICULTY
    rate = d.sample_rate_hz
    n = int(round(minutes * 60 * rate))
    rng = np.random.default_rng([int(seed), 577, KINDS.index(kind) if kind in KINDS else 99])
    pos, rot, noise = _motion(kind, n, rate, rng)
    profile = make_user(user, population_seed, d)
    accel, gyro = ideal_readings(pos, rot, profile.mount, rate)
    accel += rng.normal(0.0, d.accel_bias, 3) + rng.normal(0.0, noise * d.accel_noise, (n, 3))
    gyro += rng.normal(0.0, d.gyro_bias, 3) + rng.normal(0.0, noise * d.gyro_noise, (n, 3))
    return np.arange(n) / rate, np.hstack([accel, gyro])
