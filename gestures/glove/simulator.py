"""Simulated surgeons wearing a data glove (seed 000 §2.5 gestures), streaming at ~75 Hz.

A :class:`Surgeon` has a hand morphology (every bone ±15 %), a personal style (how far each
joint moves in each gesture, the resting posture, tempo, how many pinches/cuts per gesture),
and drifts slowly in style as a session goes on.  A new session (another day) shifts the style
once more and recalibrates the glove.  Each repetition varies in speed, time profile and
amplitude, neighbouring fingers move along (finger enslaving), and the glove adds noise.

Gestures: ``grabbing`` (open then close the hand), ``scissors`` (index and middle extended,
their tips separate and join), ``forceps`` (thumb and index tips approach and retreat); plus
``rest`` (still hand, tremor) and ``unintended`` movements (a few joints twitch), which are not
gestures.

ALL difficulty settings are the constants of :data:`DIFFICULTY` below.  They were fixed from
physiological and sensor orders of magnitude before any recogniser was run, and no benchmark
or test changes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from gestures.glove.features import glove_features
from gestures.glove.hand_model import HandMorphology, joint_frames

GESTURES = ("grabbing", "scissors", "forceps")


@dataclass(frozen=True)
class Difficulty:
    """The simulator's difficulty: one named place, documented, never tuned by a benchmark."""

    rate_hz: float = 75.0                 # glove frame rate (the 5DT Data Glove Ultra streams ~75 Hz)
    morphology_spread: float = 0.15       # each bone length of a surgeon: x U(0.85, 1.15)
    style_spread: float = 0.25            # per surgeon, gesture and joint: amplitude x U(0.75, 1.25)
    posture_offset_deg: float = 6.0       # per surgeon resting posture offsets, std (deg)
    tempo_range_s: tuple = (1.6, 2.6)     # per surgeon mean gesture duration (paper: ~2 s)
    speed_spread: float = 0.25            # per repetition duration x U(0.75, 1.25)
    time_warp: float = 0.15               # per repetition non-linear time profile (fraction)
    amplitude_spread: float = 0.20        # per repetition amplitude x U(0.8, 1.2), per joint 1/2 of it
    enslaving: float = 0.30               # neighbouring fingers follow a flexion by ~30 %
    drift_per_gesture: float = 0.012      # style random walk per performed gesture (relative, std)
    drift_posture_deg: float = 0.25       # posture random walk per performed gesture (deg, std)
    session_shift: float = 0.12           # style change between sessions (relative, std)
    session_posture_deg: float = 3.0      # posture change between sessions (deg, std)
    calibration_offset_deg: float = 2.0   # glove recalibration offset per session, per joint (std)
    noise_deg: float = 1.5                # glove sensor noise per sample, per joint (std)
    tremor_deg: float = 0.3               # physiological tremor amplitude, 8-12 Hz
    glitch_probability: float = 0.08      # a training repetition spoiled by a sensor error
    glitch_deg: float = 45.0              # size of the sensor error (one joint jumps)
    unintended_probability: float = 0.20  # chance of an unintended movement in a pause
    unintended_deg: float = 14.0          # amplitude of unintended joint movements (std)
    pause_range_s: tuple = (1.2, 2.2)     # rest between two gestures


DIFFICULTY = Difficulty()

_DEG = np.pi / 180.0

# Resting posture (deg), rows thumb..pinky, columns as in hand_model (abd/CMC abd, flexions).
_REST = np.array([
    [20.0, 15.0, 15.0, 10.0],
    [5.0, 20.0, 30.0, 15.0],
    [0.0, 22.0, 32.0, 15.0],
    [-5.0, 25.0, 35.0, 15.0],
    [-10.0, 28.0, 35.0, 15.0],
])

# Gesture components (deg): a posture held during the gesture, and a movement performed
# ``cycles`` times on top of it.  Grabbing uses an opening then a closing movement.
_GRAB_OPEN = np.array([
    [10.0, -10.0, -10.0, -8.0],
    [2.0, -18.0, -25.0, -12.0],
    [0.0, -20.0, -28.0, -12.0],
    [-2.0, -22.0, -30.0, -12.0],
    [-4.0, -24.0, -30.0, -12.0],
])
_GRAB_CLOSE = np.array([
    [-10.0, 20.0, 25.0, 20.0],
    [0.0, 45.0, 50.0, 30.0],
    [0.0, 48.0, 52.0, 30.0],
    [0.0, 45.0, 50.0, 30.0],
    [0.0, 42.0, 48.0, 30.0],
])
_SCISSORS_HOLD = np.array([
    [-10.0, 15.0, 20.0, 10.0],
    [0.0, -12.0, -22.0, -10.0],
    [0.0, -14.0, -24.0, -10.0],
    [0.0, 40.0, 50.0, 30.0],
    [0.0, 40.0, 50.0, 30.0],
])
_SCISSORS_MOVE = np.zeros((5, 4))
_SCISSORS_MOVE[1, 0] = 14.0    # index abducts radially
_SCISSORS_MOVE[2, 0] = -12.0   # middle abducts ulnarly: the tips separate
_FORCEPS_HOLD = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 5.0, 0.0, 0.0],
    [0.0, 10.0, 10.0, 5.0],
    [0.0, 12.0, 12.0, 5.0],
    [0.0, 12.0, 12.0, 5.0],
])
_FORCEPS_MOVE = np.array([
    [-25.0, 15.0, 5.0, 5.0],
    [0.0, 35.0, 20.0, 10.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
])


def _bump(u: np.ndarray, a: float, b: float) -> np.ndarray:
    """sin^2 bump rising from 0 at ``a`` to 1 and back to 0 at ``b``."""
    x = np.clip((u - a) / (b - a), 0.0, 1.0)
    return np.sin(np.pi * x) ** 2


def _plateau(u: np.ndarray, rise: float) -> np.ndarray:
    """Smooth 0 -> 1 -> 0 envelope with ramps of length ``rise`` at both ends."""
    up = np.clip(u / rise, 0.0, 1.0)
    down = np.clip((1.0 - u) / rise, 0.0, 1.0)
    s = lambda x: x * x * (3.0 - 2.0 * x)  # noqa: E731 - smoothstep
    return s(up) * s(down)


def _enslave(delta: np.ndarray, k: float) -> np.ndarray:
    """Neighbouring fingers follow a flexion (not abduction) by the fraction ``k``."""
    out = delta.copy()
    flex = delta[1:, 1:]
    out[1:, 1:] += k * (np.vstack([flex[1:], np.zeros((1, 3))])
                        + np.vstack([np.zeros((1, 3)), flex[:-1]])) / 2.0
    return out


@dataclass
class Recording:
    """A glove recording: joint transforms per frame, their features, and the ground truth."""

    rate_hz: float
    features: np.ndarray                     # (T, 22)
    angles: np.ndarray                       # (T, 5, 4) measured joint angles (rad)
    events: list = field(default_factory=list)  # (label, start, stop) sample indices
    glitched: list = field(default_factory=list)  # (start, stop) of repetitions with a sensor error

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self.features)) / self.rate_hz

    def frames(self, hand: HandMorphology) -> np.ndarray:
        """The joint transforms T_ij^0 of every frame, as the glove streams them."""
        return joint_frames(self.angles, hand)


class Surgeon:
    """One simulated surgeon; ``session()`` starts a new day, ``perform()`` records gestures."""

    def __init__(self, seed: int, difficulty: Difficulty = DIFFICULTY):
        self.difficulty = difficulty
        self.rng = np.random.default_rng(seed)
        d, rng = difficulty, self.rng
        self.hand = HandMorphology.scaled(rng, d.morphology_spread)
        self.rest = _REST + rng.normal(0.0, d.posture_offset_deg, size=_REST.shape)
        self.style = {g: rng.uniform(1 - d.style_spread, 1 + d.style_spread, size=(2, 5, 4))
                      for g in GESTURES}
        self.tempo_s = rng.uniform(*d.tempo_range_s)
        self.two_cycles = {g: rng.uniform(0.2, 0.8) for g in ("scissors", "forceps")}
        self.enslaving = d.enslaving * rng.uniform(0.7, 1.3)
        self.calibration = np.zeros((5, 4))
        self.new_session()

    # -- state changes -------------------------------------------------------------------------
    def new_session(self) -> None:
        """Another day: the style shifts and the glove is recalibrated."""
        d, rng = self.difficulty, self.rng
        for g in GESTURES:
            self.style[g] = self.style[g] * np.exp(rng.normal(0.0, d.session_shift, (2, 5, 4)))
        self.rest = self.rest + rng.normal(0.0, d.session_posture_deg, size=self.rest.shape)
        self.calibration = rng.normal(0.0, d.calibration_offset_deg, size=(5, 4))

    def _drift(self) -> None:
        d, rng = self.difficulty, self.rng
        for g in GESTURES:
            self.style[g] = self.style[g] * np.exp(rng.normal(0.0, d.drift_per_gesture, (2, 5, 4)))
        self.rest = self.rest + rng.normal(0.0, d.drift_posture_deg, size=self.rest.shape)

    # -- joint trajectories (deg, relative to rest) --------------------------------------------
    def _gesture(self, name: str) -> np.ndarray:
        d, rng = self.difficulty, self.rng
        duration = self.tempo_s * rng.uniform(1 - d.speed_spread, 1 + d.speed_spread)
        n = max(int(round(duration * d.rate_hz)), 8)
        t = np.linspace(0.0, 1.0, n)
        warp = rng.uniform(-d.time_warp, d.time_warp)
        u = t + warp * np.sin(np.pi * t) / np.pi  # monotone since |warp| < 1
        amp = rng.uniform(1 - d.amplitude_spread, 1 + d.amplitude_spread)
        jitter = rng.uniform(1 - d.amplitude_spread / 2, 1 + d.amplitude_spread / 2, (2, 5, 4))
        style = self.style[name] * amp * jitter
        cycles = 2 if name != "grabbing" and rng.random() < self.two_cycles[name] else 1
        if name == "grabbing":
            a, b = _enslave(_GRAB_OPEN, self.enslaving) * style[0], _GRAB_CLOSE * style[1]
            traj = (_bump(u, 0.0, 0.45)[:, None, None] * a
                    + _bump(u, 0.3, 1.0)[:, None, None] * b)
        else:
            hold, move = ((_SCISSORS_HOLD, _SCISSORS_MOVE) if name == "scissors"
                          else (_FORCEPS_HOLD, _FORCEPS_MOVE))
            hold = hold * style[0]
            move = _enslave(move, self.enslaving) * style[1]
            phase = np.clip((u - 0.2) / 0.6, 0.0, 1.0)
            osc = np.sin(np.pi * cycles * phase) ** 2
            traj = _plateau(u, 0.2)[:, None, None] * hold + osc[:, None, None] * move
        self._drift()
        return traj

    def _unintended(self) -> np.ndarray:
        d, rng = self.difficulty, self.rng
        n = int(rng.uniform(0.4, 1.2) * d.rate_hz)
        u = np.linspace(0.0, 1.0, n)
        delta = np.zeros((5, 4))
        for _ in range(rng.integers(1, 4)):
            delta[rng.integers(0, 5), rng.integers(0, 4)] += rng.normal(0.0, d.unintended_deg)
        return _bump(u, 0.0, 1.0)[:, None, None] * delta

    def _pause(self, allow_unintended: bool) -> tuple[np.ndarray, tuple | None]:
        d, rng = self.difficulty, self.rng
        n = int(rng.uniform(*d.pause_range_s) * d.rate_hz)
        pause = np.zeros((n, 5, 4))
        if allow_unintended and rng.random() < d.unintended_probability:
            move = self._unintended()
            start = (n - len(move)) // 2
            if start >= 0:
                pause[start:start + len(move)] += move
                return pause, (start, start + len(move))
        return pause, None

    # -- recordings ------------------------------------------------------------------------------
    def perform(self, sequence, *, unintended: bool = False, glitches: bool = False,
                lead_s: float = 1.0) -> Recording:
        """Record the gestures of ``sequence`` separated by pauses, as one glove stream.

        ``unintended`` lets unintended movements happen in pauses; ``glitches`` lets a sensor
        error spoil a repetition (the training-session failure DTW must remove).
        """
        d, rng = self.difficulty, self.rng
        parts = [np.zeros((int(lead_s * d.rate_hz), 5, 4))]
        events, glitched, cursor = [], [], len(parts[0])
        for name in sequence:
            traj = self._gesture(name)
            if glitches and rng.random() < d.glitch_probability:
                f, j = rng.integers(0, 5), rng.integers(0, 4)
                a = rng.integers(0, len(traj) // 2)
                b = min(len(traj), a + rng.integers(len(traj) // 3, len(traj) // 2 + 1))
                traj = traj.copy()
                traj[a:b, f, j] += rng.choice([-1.0, 1.0]) * d.glitch_deg
                glitched.append((cursor, cursor + len(traj)))
            parts.append(traj)
            events.append((name, cursor, cursor + len(traj)))
            cursor += len(traj)
            pause, twitch = self._pause(unintended)
            if twitch is not None:
                events.append(("unintended", cursor + twitch[0], cursor + twitch[1]))
            parts.append(pause)
            cursor += len(pause)
        rec = self._record(np.concatenate(parts), events)
        rec.glitched = glitched
        return rec

    def rest_recording(self, seconds: float = 10.0) -> Recording:
        """The hand still in the glove: the experiment that sets the energy thresholds."""
        n = int(seconds * self.difficulty.rate_hz)
        return self._record(np.zeros((n, 5, 4)), [])

    def _record(self, relative_deg: np.ndarray, events: list) -> Recording:
        d, rng = self.difficulty, self.rng
        n = len(relative_deg)
        t = np.arange(n) / d.rate_hz
        freq = rng.uniform(8.0, 12.0)
        tremor = d.tremor_deg * np.sin(2 * np.pi * freq * t + rng.uniform(0, 2 * np.pi))
        true_deg = self.rest + relative_deg + tremor[:, None, None]
        measured = (true_deg + self.calibration
                    + rng.normal(0.0, d.noise_deg, size=true_deg.shape)) * _DEG
        feats = glove_features(joint_frames(measured, self.hand))
        return Recording(d.rate_hz, feats, measured, sorted(events, key=lambda e: e[1]))


def random_session(rng: np.random.Generator, n_gestures: int) -> list[str]:
    """A held-out session: ``n_gestures`` gestures in random order (each equally likely)."""
    return [GESTURES[i] for i in rng.integers(0, len(GESTURES), size=n_gestures)]


def with_difficulty(**changes) -> Difficulty:
    """A modified copy of :data:`DIFFICULTY` (for experiments; benchmarks use the default)."""
    return replace(DIFFICULTY, **changes)
