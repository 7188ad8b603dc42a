"""Preprocessing of seed 001 §2.2.1: 5 Hz low-pass, 100 ms moving mean, deviation vector, the
fundamental frequency of a gesture (FFT) and the 9-D observation vector of eq. (3).

Every stage is causal and keeps its own state so that the same arithmetic runs on a whole
recording (``transform``) and one sample at a time (``step``); the two agree to rounding.

Any sample rate: the seed's constants are in hertz and seconds (5 Hz cut-off, 100 ms mean,
the 0.3 Hz posture filter) and become samples only here, from the stream's rate.  Where the
seed's value cannot work at a rate -- a 5 Hz cut-off at or above the Nyquist frequency of a
10 Hz stream -- the default is derived from the rate (:func:`signal_cutoff`); a value the user
sets explicitly and that cannot work is refused with a :class:`SampleRateError`.  At the
project's own 150 Hz every default is the seed's value, so nothing changes there.

Any channel count: :class:`FeatureExtractor` takes ``channels`` raw channels (default 6:
accelerometer then gyroscope); the deviation vector is that of the first three (the
accelerometer), or of every channel when there are fewer.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfilt, sosfilt_zi

from gestures.errors import FeatureCountError, GestureError, InvalidSampleError, SampleRateError

__all__ = ["LowPass", "MovingMean", "GravityFrame", "FeatureExtractor", "FRAMES", "fundamental_frequency",
           "stroke_duration", "align_to_vertical", "signal_cutoff", "check_rate", "window_samples"]

CUTOFF_HZ = 5.0        # seed 001 §2.2.1
MEAN_WINDOW_S = 0.100  # seed 001 §2.2.1
FILTER_ORDER = 4
GRAVITY_CUTOFF_HZ = 0.3  # the slow posture of the forearm, far below the waving (1-3 Hz)
GRAVITY_ORDER = 2
FRAMES = ("gravity", "sensor")
#: a derived cut-off is at most this share of the sampling rate (0.8 x Nyquist): a Butterworth
#: design there is still well conditioned, and what it passes is what the stream can hold
MAX_CUTOFF_SHARE = 0.4


def check_rate(rate_hz) -> float:
    """``rate_hz`` as a positive finite float, or a :class:`SampleRateError`."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise SampleRateError(f"sample rate must be a number of hertz, got {rate_hz!r}") from None
    if not np.isfinite(rate) or rate <= 0.0:
        raise SampleRateError(f"sample rate must be a positive, finite number of hertz, got {rate_hz!r}")
    return rate


def signal_cutoff(rate_hz: float, cutoff_hz: float | None = None) -> float:
    """The low-pass cut-off for a stream at ``rate_hz``.

    ``None``: the seed's 5 Hz, or 0.4 x the rate (0.8 x Nyquist) where the stream is too slow
    for 5 Hz (below 12.5 Hz; a 10 Hz stream is filtered at 4 Hz).  An explicit value must lie
    in (0, Nyquist)."""
    rate = check_rate(rate_hz)
    if cutoff_hz is None:
        return min(CUTOFF_HZ, MAX_CUTOFF_SHARE * rate)
    return _check_cutoff(rate, cutoff_hz, "cutoff_hz")


def _check_cutoff(rate: float, cutoff_hz, what: str) -> float:
    try:
        cut = float(cutoff_hz)
    except (TypeError, ValueError):
        raise SampleRateError(f"{what} must be a number of hertz, got {cutoff_hz!r}") from None
    if not (np.isfinite(cut) and 0.0 < cut < rate / 2.0):
        raise SampleRateError(f"{what} {cutoff_hz} Hz must lie between 0 and the Nyquist frequency "
                              f"{rate / 2} Hz of a {rate} Hz stream; set a lower {what}")
    return cut


def window_samples(seconds: float, rate_hz: float, minimum: int = 1) -> int:
    """A duration as a number of samples at ``rate_hz`` (rounded, at least ``minimum``)."""
    try:
        s = float(seconds)
    except (TypeError, ValueError):
        raise GestureError(f"a window must be a duration in seconds, got {seconds!r}") from None
    if not np.isfinite(s) or s <= 0.0:
        raise GestureError(f"a window must last a positive, finite number of seconds, got {seconds!r}")
    return max(int(minimum), int(round(s * check_rate(rate_hz))))


def _check_block(x: np.ndarray, width: int) -> np.ndarray:
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidSampleError(f"samples are not a real numeric array: {exc}") from None
    if x.ndim != 2:
        raise InvalidSampleError(f"expected samples of shape (n, {width}), got {x.shape}")
    if x.shape[1] != width:
        raise FeatureCountError(f"expected samples of shape (n, {width}), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InvalidSampleError("samples hold NaN or infinite values")
    return x


class LowPass:
    """A causal Butterworth low-pass on ``channels`` signals, usable sample by sample.

    The state starts as the steady state of the first sample (``sosfilt_zi``), so a signal
    that starts at rest produces no start-up transient.
    """

    def __init__(self, rate_hz: float, cutoff_hz: float = CUTOFF_HZ, order: int = FILTER_ORDER, channels: int = 6):
        rate_hz = check_rate(rate_hz)
        cutoff_hz = _check_cutoff(rate_hz, cutoff_hz, "cutoff")
        if int(channels) < 1 or int(order) < 1:
            raise GestureError(f"a low-pass needs at least one channel and order 1; got {channels}, {order}")
        self.rate_hz = float(rate_hz)
        self.channels = int(channels)
        self.sos = butter(order, cutoff_hz, fs=rate_hz, output="sos")
        self._zi_unit = sosfilt_zi(self.sos)  # (sections, 2)
        self._zi: np.ndarray | None = None

    def reset(self) -> None:
        self._zi = None

    def _init(self, first: np.ndarray) -> None:
        self._zi = self._zi_unit[:, :, None] * first[None, None, :]

    def transform(self, x: np.ndarray) -> np.ndarray:
        """Filter a block (n, channels), continuing from the current state."""
        x = _check_block(x, self.channels)
        if len(x) == 0:
            return x.copy()
        if self._zi is None:
            self._init(x[0])
        y, self._zi = sosfilt(self.sos, x, axis=0, zi=self._zi)
        return y

    def step(self, sample: np.ndarray) -> np.ndarray:
        """Filter one sample (channels,) -- a direct-form-II transposed update per section."""
        x = np.asarray(sample, dtype=float)
        if self._zi is None:
            self._init(x)
        zi = self._zi
        for s, (b0, b1, b2, _a0, a1, a2) in enumerate(self.sos):
            y = b0 * x + zi[s, 0]
            zi[s, 0] = b1 * x - a1 * y + zi[s, 1]
            zi[s, 1] = b2 * x - a2 * y
            x = y
        return x


class MovingMean:
    """The causal mean of the last ``window`` samples; the window starts filled with the first."""

    def __init__(self, window: int, channels: int = 3):
        if window < 1:
            raise GestureError(f"moving-mean window must hold at least one sample, got {window}")
        self.window = int(window)
        self.channels = int(channels)
        self.reset()

    def reset(self) -> None:
        self._buf: np.ndarray | None = None
        self._pos = 0
        self._sum = np.zeros(self.channels)

    def step(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self._buf is None:
            self._buf = np.tile(x, (self.window, 1))
            self._sum = x * self.window
        self._sum = self._sum + x - self._buf[self._pos]
        self._buf[self._pos] = x
        self._pos = (self._pos + 1) % self.window
        return self._sum / self.window

    def transform(self, x: np.ndarray) -> np.ndarray:
        x = _check_block(x, self.channels)
        if len(x) == 0:
            return x.copy()
        if self._buf is None:
            self._buf = np.tile(x[0], (self.window, 1))
            self._pos = 0
        # Prepend the buffer's contents in time order, then a cumulative-sum window mean.
        history = np.roll(self._buf, -self._pos, axis=0)
        full = np.vstack([history, x])
        csum = np.cumsum(full, axis=0)
        csum = np.vstack([np.zeros((1, self.channels)), csum])
        w = self.window
        out = (csum[w + 1:] - csum[1:len(full) - w + 1]) / w
        tail = full[-w:]
        self._buf = tail.copy()
        self._pos = 0
        self._sum = tail.sum(axis=0)
        return out


def align_to_vertical(gravity: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations ``R`` taking each gravity direction onto ``+z`` by the shortest turn.

    Rodrigues with ``v = u × z``, ``c = u · z``: ``R = I + [v]× + [v]×² / (1 + c)``.  A sensor
    upside down (``c = -1``) turns half a revolution about ``x``.
    """
    g = np.atleast_2d(np.asarray(gravity, dtype=float))
    u = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
    c = u[:, 2]
    v = np.stack([u[:, 1], -u[:, 0], np.zeros(len(u))], axis=1)  # u × (0, 0, 1)
    K = np.zeros((len(u), 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -v[:, 2], v[:, 1]
    K[:, 1, 0], K[:, 1, 2] = v[:, 2], -v[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -v[:, 1], v[:, 0]
    flipped = 1.0 + c < 1e-9
    R = np.eye(3)[None] + K + (K @ K) / np.where(flipped, 1.0, 1.0 + c)[:, None, None]
    R[flipped] = np.diag([1.0, -1.0, -1.0])
    return R


class GravityFrame:
    """Turns sensor-frame vectors into a frame whose ``z`` is the forearm's slow vertical.

    The vertical is the acceleration through a causal 0.3 Hz low-pass (the posture; the waves
    at 1-3 Hz average out).  Each sample's vectors are turned by the shortest rotation that
    takes that vertical onto ``+z``.  What this removes is how the strap sits on the wrist
    (tilt only: the heading about the vertical is unobservable from gravity and stays), so an
    up-down wave is along ``z`` for every user and a front-back wave is horizontal.
    """

    def __init__(self, rate_hz: float, cutoff_hz: float = GRAVITY_CUTOFF_HZ):
        rate = check_rate(rate_hz)
        self.lowpass = LowPass(rate, _check_cutoff(rate, cutoff_hz, "gravity_cutoff_hz"), GRAVITY_ORDER, channels=3)

    def reset(self) -> None:
        self.lowpass.reset()

    def rotations(self, accel: np.ndarray) -> np.ndarray:
        """(n, 3, 3) rotations for a block of accelerations (n, 3), continuing the state."""
        return align_to_vertical(self.lowpass.transform(accel))

    def rotation(self, accel: np.ndarray) -> np.ndarray:
        """(3, 3) rotation for one acceleration sample (3,)."""
        return align_to_vertical(self.lowpass.step(accel)[None])[0]


class FeatureExtractor:
    """Raw samples ``U`` (eq. 2) -> observation vectors ``V`` (eq. 3), causally.

    ``V = [a_x, a_y, a_z, w_x, w_y, w_z, d_x, d_y, d_z]`` where ``a`` and ``w`` are the 5 Hz
    low-passed acceleration and angular velocity and ``d = a - mean_100ms(a)`` the deviation of
    the acceleration from its 100 ms moving mean.  (The seed's sentence reads as if the moving
    mean itself were ``w``; we read it as "subtract the moving mean to remove the DC part",
    which is what makes ``d`` a deviation vector.)

    ``frame="gravity"`` (default) expresses the three vectors in the frame of
    :class:`GravityFrame` instead of the sensor's: §2.2.1 does not say in which frame the
    vectors are, and on a strap that sits differently on every wrist the sensor frame mixes
    up-down with front-back (a 35° tilt of the strap plus a careless 40° tilt of a wave makes a
    front-back wave look up-down).  ``frame="sensor"`` is the raw sensor frame.

    Parameters (defaults: the seed's values; at 150 Hz exactly what they always were):

    * ``rate_hz``: the stream's sampling rate;
    * ``cutoff_hz``: the low-pass cut-off; ``None`` = 5 Hz, or 0.4 x ``rate_hz`` on streams
      slower than 12.5 Hz (:func:`signal_cutoff`); an explicit value at or above Nyquist is refused;
    * ``mean_window_s``: the moving mean of the deviation vector (100 ms; at least 2 samples,
      since the deviation from a one-sample mean is always zero);
    * ``gravity_cutoff_hz``: the posture filter of the gravity frame (0.3 Hz);
    * ``channels``: raw channels per sample (6: accelerometer x, y, z then gyroscope x, y, z).
      Any count works in the sensor frame: ``V`` holds the low-passed channels and the
      deviation of the first three (of all of them when there are fewer), ``channels +
      min(channels, 3)`` values.  The gravity frame turns vector triples, so it needs the
      accelerometer first and a multiple of three channels.
    """

    def __init__(self, rate_hz: float = 150.0, frame: str = "gravity", cutoff_hz: float | None = None,
                 mean_window_s: float = MEAN_WINDOW_S, gravity_cutoff_hz: float = GRAVITY_CUTOFF_HZ,
                 channels: int = 6):
        if frame not in FRAMES:
            raise GestureError(f"feature frame must be one of {FRAMES}, got {frame!r}")
        if isinstance(channels, bool) or not isinstance(channels, (int, np.integer)) or channels < 1:
            raise GestureError(f"channels must be a positive whole number, got {channels!r}")
        if frame == "gravity" and channels % 3:
            raise FeatureCountError(
                f"the gravity frame turns vector triples (accelerometer first); {channels} channels "
                f"are not a multiple of 3: use frame='sensor'")
        self.rate_hz = check_rate(rate_hz)
        self.frame = frame
        self.channels = int(channels)
        self.cutoff_hz = signal_cutoff(self.rate_hz, cutoff_hz)
        self.n_deviation = min(3, self.channels)
        self.n_features = self.channels + self.n_deviation
        self.lowpass = LowPass(self.rate_hz, self.cutoff_hz, channels=self.channels)
        self.mean = MovingMean(window_samples(mean_window_s, self.rate_hz, minimum=2), channels=self.n_deviation)
        self.gravity = GravityFrame(self.rate_hz, gravity_cutoff_hz) if frame == "gravity" else None

    def reset(self) -> None:
        self.lowpass.reset()
        self.mean.reset()
        if self.gravity is not None:
            self.gravity.reset()

    def step(self, sample: np.ndarray) -> np.ndarray:
        x = np.asarray(sample, dtype=float).reshape(-1)
        if x.shape != (self.channels,):
            raise FeatureCountError(f"a sample has {x.size} channels; the features expect {self.channels}")
        if not np.all(np.isfinite(x)):
            raise InvalidSampleError("a sample holds NaN or infinite values")
        k = self.n_deviation
        f = self.lowpass.step(x)
        dev = f[:k] - self.mean.step(f[:k])
        if self.gravity is None:
            return np.concatenate([f, dev])
        R = self.gravity.rotation(f[:3])
        return np.concatenate([*(R @ f[i:i + 3] for i in range(0, self.channels, 3)), R @ dev])

    def transform(self, samples: np.ndarray) -> np.ndarray:
        k = self.n_deviation
        f = self.lowpass.transform(samples)
        dev = f[:, :k] - self.mean.transform(f[:, :k])
        if self.gravity is None:
            return np.hstack([f, dev])
        R = self.gravity.rotations(f[:, :3])
        turn = lambda x: np.einsum("nij,nj->ni", R, x)  # noqa: E731
        return np.hstack([*(turn(f[:, i:i + 3]) for i in range(0, self.channels, 3)), turn(dev)])


def fundamental_frequency(deviation: np.ndarray, rate_hz: float, min_hz: float = 0.3) -> float:
    """The fundamental frequency of a gesture from the FFT of its deviation vectors (n, 3).

    The seed takes "the maximum frequency among d_x, d_y and d_z"; we read that as the
    frequency of the strongest spectral peak over the three axes (the dominant axis decides),
    searched above ``min_hz`` so that what is left of the DC part cannot win.
    """
    rate_hz = check_rate(rate_hz)
    d = np.asarray(deviation, dtype=float)
    if d.ndim != 2 or len(d) < 8:
        raise GestureError(f"need at least 8 deviation vectors of shape (n, 3), got {d.shape}")
    d = d - d.mean(axis=0)
    spectrum = np.abs(np.fft.rfft(d * np.hanning(len(d))[:, None], axis=0))
    freqs = np.fft.rfftfreq(len(d), 1.0 / rate_hz)
    spectrum[freqs < min_hz] = 0.0
    k, _axis = np.unravel_index(int(np.argmax(spectrum)), spectrum.shape)
    return float(freqs[k])


def stroke_duration(deviation: np.ndarray, rate_hz: float) -> float:
    """The duration of one stroke (one period of the fundamental) in seconds."""
    f0 = fundamental_frequency(deviation, rate_hz)
    if f0 <= 0.0:
        raise GestureError("the gesture has no fundamental frequency above the DC part")
    return 1.0 / f0
