"""A simulated wrist IMU (3-D acceleration, 3-D angular velocity) for the five commands of
seed 001 §3.3, recorded as continuous interaction sessions.

The wrist moves in the user's frame (``x`` forward, ``y`` left, ``z`` up); the sensor, strapped
on with a per-user misalignment, reports the specific force ``R^T (p̈ + g ẑ)`` and its body
angular velocity, plus a per-session bias and white noise.  A session holds 20 gestures drawn
from a user's command habits (a command is rarely repeated, a stop usually separates forward
and backward), rests of about 2 s, slow non-gesture arm motions in some rests and a
physiological drift everywhere.

How hard the data are is set by :data:`DIFFICULTY` alone (one frozen dataclass); benchmarks
and tests use it as it is and never tune it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from gestures.errors import GestureError, UnknownCommandError

__all__ = [
    "COMMANDS",
    "GESTURE_OF_COMMAND",
    "NON_GESTURE",
    "Difficulty",
    "DIFFICULTY",
    "UserProfile",
    "GestureSegment",
    "ImuSession",
    "make_user",
    "simulate_session",
    "command_index",
]

#: The five commands of seed 001 §3.3, in the order used for class indices everywhere.
COMMANDS: tuple[str, ...] = ("forward", "backward", "stop", "turn_left", "turn_right")

#: The gesture that signals each command (seed 001 §3.3, Fig. 9).
GESTURE_OF_COMMAND: dict[str, str] = {
    "forward": "waving front and back",
    "backward": "waving left and right",
    "stop": "waving up and down",
    "turn_left": "swing counter-clockwise (as the user sees it)",
    "turn_right": "swing clockwise (as the user sees it)",
}

#: Per-sample label of frames that belong to no gesture.
NON_GESTURE = -1

GRAVITY = 9.81  # m/s²


def command_index(command: str | int) -> int:
    """The class index of a command name (or a checked index); unknown ones raise."""
    if isinstance(command, (int, np.integer)) and not isinstance(command, bool):
        if 0 <= int(command) < len(COMMANDS):
            return int(command)
        raise UnknownCommandError(f"command index {command} is not in 0..{len(COMMANDS) - 1}")
    if isinstance(command, str) and command in COMMANDS:
        return COMMANDS.index(command)
    raise UnknownCommandError(f"unknown command {command!r}; known commands: {', '.join(COMMANDS)}")


# The users' command habits when driving: P(next command | previous command), rows and columns
# in COMMANDS order.  A command is rarely repeated; forward <-> backward without a stop in
# between is rarer still; after a turn people drive on or stop, seldom turn the other way.
_CONTEXT = (
    # fwd    back   stop   left   right
    (0.03, 0.02, 0.45, 0.25, 0.25),    # after forward
    (0.02, 0.03, 0.55, 0.20, 0.20),    # after backward
    (0.40, 0.28, 0.02, 0.15, 0.15),    # after stop
    (0.50, 0.10, 0.30, 0.03, 0.07),    # after turn left
    (0.50, 0.10, 0.30, 0.07, 0.03),    # after turn right
)


@dataclass(frozen=True)
class Difficulty:
    """Every constant that makes the simulated data easy or hard, in one place.

    Ranges ``(lo, hi)`` are drawn uniformly; ``*_jitter`` values are relative standard
    deviations; noises and biases are standard deviations in SI units.
    """

    sample_rate_hz: float = 150.0
    # -- per user (what differs between people) --------------------------------------------
    user_frequency_hz: tuple[float, float] = (1.3, 2.1)      # a user's waving frequency
    user_amplitude_m: tuple[float, float] = (0.06, 0.14)     # wrist displacement amplitude
    user_rotation_rad: tuple[float, float] = (0.2, 0.5)      # wrist rotation during a wave
    user_misalignment_deg: float = 35.0                      # strap misalignment, up to
    user_cross_axis: float = 0.5                             # off-axis share of a wave, up to
    user_ellipse: tuple[float, float] = (0.3, 1.0)           # aspect ratio of swings
    # -- per gesture (what differs between repetitions) ------------------------------------
    gesture_frequency_jitter: float = 0.12
    gesture_amplitude_jitter: float = 0.3
    gesture_axis_wobble_deg: float = 20.0
    gesture_cycles: tuple[float, float] = (2.5, 4.5)         # strokes in one gesture
    taper_s: float = 0.25                                    # fade in/out of a gesture
    sloppy_probability: float = 0.2       # share of gestures made carelessly (tired arm):
    sloppy_tilt_deg: tuple[float, float] = (25.0, 50.0)      # a wave's axis tilts this much,
    sloppy_flatten: float = 0.3                              # a swing's ellipse flattens this much
    # -- per session and per sample --------------------------------------------------------
    accel_bias: float = 0.3       # m/s²
    gyro_bias: float = 0.05       # rad/s
    accel_noise: float = 0.5      # m/s²
    gyro_noise: float = 0.15      # rad/s
    drift_m: float = 0.01         # physiological drift of the resting wrist (below 0.5 Hz)
    # -- rests and non-gesture motion ------------------------------------------------------
    rest_s: tuple[float, float] = (1.5, 2.5)
    nongesture_probability: float = 0.6                      # share of rests with an arm motion
    nongesture_amplitude_m: tuple[float, float] = (0.05, 0.25)
    nongesture_duration_s: tuple[float, float] = (0.5, 1.3)
    # -- sessions --------------------------------------------------------------------------
    gestures_per_session: int = 20
    context: tuple[tuple[float, ...], ...] = _CONTEXT


#: The difficulty every benchmark and test uses.
DIFFICULTY = Difficulty()


@dataclass(frozen=True)
class UserProfile:
    """How one person makes the gestures."""

    user: int
    frequency_hz: float
    amplitude_m: float
    rotation_rad: float
    mount: Rotation                   # sensor-in-wrist misalignment
    cross_axis: np.ndarray            # (5, 3) off-axis direction share of each gesture
    ellipse: float
    phase_lag: np.ndarray             # (5,) rotation-vs-translation phase habit per gesture


@dataclass(frozen=True)
class GestureSegment:
    """Ground truth of one gesture: samples ``start`` (inclusive) to ``end`` (exclusive)."""

    start: int
    end: int
    command: int

    @property
    def name(self) -> str:
        return COMMANDS[self.command]


@dataclass
class ImuSession:
    """One continuous recording with its ground truth."""

    samples: np.ndarray          # (n, 6): ax, ay, az [m/s²], wx, wy, wz [rad/s]
    timestamps: np.ndarray       # (n,) seconds
    labels: np.ndarray           # (n,) command index or NON_GESTURE
    segments: list[GestureSegment]
    user: int
    session: int
    sample_rate_hz: float
    frequencies_hz: list[float] = field(default_factory=list)  # waving frequency of each gesture

    @property
    def commands(self) -> list[int]:
        return [s.command for s in self.segments]


def _rng(*keys: int) -> np.random.Generator:
    return np.random.default_rng([int(k) & 0xFFFFFFFF for k in keys])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def make_user(user: int, population_seed: int = 0, difficulty: Difficulty = DIFFICULTY) -> UserProfile:
    """The deterministic profile of ``user`` in the population drawn from ``population_seed``."""
    if int(user) < 0:
        raise GestureError(f"user must be a non-negative integer, got {user}")
    d = difficulty
    rng = _rng(population_seed, 7919, user)
    axis = _unit(rng.normal(size=3))
    angle = np.deg2rad(rng.uniform(0.0, d.user_misalignment_deg))
    cross = rng.normal(size=(len(COMMANDS), 3))
    cross *= rng.uniform(0.0, d.user_cross_axis, size=(len(COMMANDS), 1)) / np.linalg.norm(cross, axis=1, keepdims=True)
    return UserProfile(
        user=int(user),
        frequency_hz=float(rng.uniform(*d.user_frequency_hz)),
        amplitude_m=float(rng.uniform(*d.user_amplitude_m)),
        rotation_rad=float(rng.uniform(*d.user_rotation_rad)),
        mount=Rotation.from_rotvec(axis * angle),
        cross_axis=cross,
        ellipse=float(rng.uniform(*d.user_ellipse)),
        phase_lag=rng.uniform(-0.6, 0.6, size=len(COMMANDS)),
    )


def _envelope(n: int, taper: int) -> np.ndarray:
    env = np.ones(n)
    taper = max(1, min(taper, n // 2))
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(taper) / taper)
    env[:taper] = ramp
    env[n - taper:] = ramp[::-1]
    return env


def _gesture_motion(command: int, user: UserProfile, rng: np.random.Generator, d: Difficulty):
    """Wrist displacement (n, 3) and rotation vector (n, 3) of one gesture, and its frequency."""
    rate = d.sample_rate_hz
    freq = user.frequency_hz * max(0.5, 1.0 + d.gesture_frequency_jitter * rng.normal())
    cycles = rng.uniform(*d.gesture_cycles)
    n = int(round(cycles / freq * rate))
    t = np.arange(n) / rate
    phi = 2.0 * np.pi * freq * t + rng.uniform(0.0, 2.0 * np.pi)
    env = _envelope(n, int(round(d.taper_s * rate)))
    amp = user.amplitude_m * max(0.3, 1.0 + d.gesture_amplitude_jitter * rng.normal())
    rot = user.rotation_rad * max(0.3, 1.0 + d.gesture_amplitude_jitter * rng.normal())
    lag = user.phase_lag[command]
    wobble = Rotation.from_rotvec(_unit(rng.normal(size=3)) * np.deg2rad(d.gesture_axis_wobble_deg) * rng.uniform())
    sloppy = rng.uniform() < d.sloppy_probability
    flatten = d.sloppy_flatten if sloppy else 1.0
    ex, ey, ez = np.eye(3)
    right = -ey
    if command in (0, 1, 2):  # linear waves: forward (x), backward (y), stop (z)
        main = (ex, ey, ez)[command]
        direction = _unit(main + user.cross_axis[command])
        if sloppy:  # the wave's axis tilts towards another axis
            tilt_axis = _unit(np.cross(direction, rng.normal(size=3)))
            tilt = np.deg2rad(rng.uniform(*d.sloppy_tilt_deg))
            direction = Rotation.from_rotvec(tilt_axis * tilt).apply(direction)
        pos = (amp * env * np.sin(phi))[:, None] * direction
        rot_axis = (ey, ez, ey)[command]
        rotvec = (rot * env * np.sin(phi + lag))[:, None] * rot_axis
        if command == 2:  # an up-down wave also rolls the forearm a little
            rotvec += (0.3 * rot * env * np.cos(phi + lag))[:, None] * ex
    else:  # swings in the frontal plane; turn left is counter-clockwise as the user sees it
        sense = 1.0 if command == 3 else -1.0
        u = _unit(right + 0.5 * user.cross_axis[command])
        v = _unit(ez + 0.5 * user.cross_axis[(command + 1) % len(COMMANDS)])
        pos = amp * env[:, None] * (np.cos(phi)[:, None] * u + sense * user.ellipse * flatten * np.sin(phi)[:, None] * v)
        rotvec = rot * env[:, None] * (sense * np.sin(phi + lag)[:, None] * ex + 0.5 * np.cos(phi + lag)[:, None] * ey)
    pos = wobble.apply(pos)
    rotvec = wobble.apply(rotvec)
    return pos, rotvec, freq


def _nongesture_motion(n_rest: int, rng: np.random.Generator, d: Difficulty):
    """A slow reach-and-return of the arm inside a rest of ``n_rest`` samples (or nothing)."""
    pos = np.zeros((n_rest, 3))
    rotvec = np.zeros((n_rest, 3))
    if rng.uniform() >= d.nongesture_probability:
        return pos, rotvec
    rate = d.sample_rate_hz
    n = int(round(rng.uniform(*d.nongesture_duration_s) * rate))
    n = min(n, n_rest - int(0.4 * rate))
    if n < int(0.2 * rate):
        return pos, rotvec
    start = int(rng.integers(int(0.2 * rate), n_rest - n - int(0.2 * rate) + 1))
    shape = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)  # out and back
    direction = _unit(rng.normal(size=3))
    pos[start:start + n] = (rng.uniform(*d.nongesture_amplitude_m) * shape)[:, None] * direction
    rotvec[start:start + n] = (0.3 * shape)[:, None] * _unit(rng.normal(size=3))
    return pos, rotvec


def _command_sequence(n: int, rng: np.random.Generator, d: Difficulty) -> list[int]:
    context = np.asarray(d.context, dtype=float)
    context = context / context.sum(axis=1, keepdims=True)
    seq = [int(rng.integers(len(COMMANDS)))]
    while len(seq) < n:
        seq.append(int(rng.choice(len(COMMANDS), p=context[seq[-1]])))
    return seq


def ideal_readings(pos: np.ndarray, rotvec: np.ndarray, mount: Rotation, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free accelerometer and gyroscope readings, in the sensor's frame, of a wrist moving
    along ``pos`` (m, world) with orientation ``rotvec`` (world), the sensor mounted by ``mount``."""
    dt = 1.0 / rate
    accel_world = np.gradient(np.gradient(pos, dt, axis=0), dt, axis=0)
    accel_world[:, 2] += GRAVITY
    world_from_sensor = Rotation.from_rotvec(rotvec) * mount
    accel = world_from_sensor.inv().apply(accel_world)
    # Body angular velocity from consecutive orientations: log(R_t^-1 R_{t+1}) / dt.
    rel = world_from_sensor[:-1].inv() * world_from_sensor[1:]
    gyro = np.vstack([rel.as_rotvec() / dt, np.zeros((1, 3))])
    gyro[-1] = gyro[-2]
    return accel, gyro


def simulate_session(
    user: int,
    session: int,
    population_seed: int = 0,
    difficulty: Difficulty = DIFFICULTY,
    commands: list[str | int] | None = None,
) -> ImuSession:
    """Record one continuous session of ``user`` (deterministic in its three integer keys).

    ``commands`` fixes the command sequence (names or indices); by default it is drawn from
    the users' habits (``difficulty.context``) with ``difficulty.gestures_per_session`` gestures.
    """
    d = difficulty
    profile = make_user(user, population_seed, d)
    rng = _rng(population_seed, 104729, user, session)
    if commands is None:
        sequence = _command_sequence(d.gestures_per_session, rng, d)
    else:
        sequence = [command_index(c) for c in commands]
    rate = d.sample_rate_hz

    pos_parts, rot_parts, labels = [], [], []
    segments: list[GestureSegment] = []
    freqs: list[float] = []
    cursor = 0

    def rest() -> None:
        nonlocal cursor
        n_rest = int(round(rng.uniform(*d.rest_s) * rate))
        p, r = _nongesture_motion(n_rest, rng, d)
        pos_parts.append(p)
        rot_parts.append(r)
        labels.append(np.full(n_rest, NON_GESTURE))
        cursor += n_rest

    rest()
    for cmd in sequence:
        p, r, f = _gesture_motion(cmd, profile, rng, d)
        pos_parts.append(p)
        rot_parts.append(r)
        labels.append(np.full(len(p), cmd))
        segments.append(GestureSegment(cursor, cursor + len(p), cmd))
        freqs.append(f)
        cursor += len(p)
        rest()

    pos = np.concatenate(pos_parts)
    rotvec = np.concatenate(rot_parts)
    n = len(pos)
    # Physiological drift: white noise through a 0.5 Hz low-pass, scaled to drift_m.
    sos = butter(2, 0.5, fs=rate, output="sos")
    drift = sosfiltfilt(sos, rng.normal(size=(n, 3)), axis=0)
    drift *= d.drift_m / max(1e-12, drift.std())
    pos = pos + drift

    accel, gyro = ideal_readings(pos, rotvec, profile.mount, rate)
    accel += rng.normal(0.0, d.accel_bias, size=3) + rng.normal(0.0, d.accel_noise, size=(n, 3))
    gyro += rng.normal(0.0, d.gyro_bias, size=3) + rng.normal(0.0, d.gyro_noise, size=(n, 3))
    return ImuSession(
        samples=np.hstack([accel, gyro]),
        timestamps=np.arange(n) / rate,
        labels=np.concatenate(labels).astype(int),
        segments=segments,
        user=int(user),
        session=int(session),
        sample_rate_hz=rate,
        frequencies_hz=freqs,
    )
