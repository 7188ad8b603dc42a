"""A simulated Leap-Motion-like hand tracker: palm pose and 21 joint positions per frame.

Frame layout (``N_CHANNELS = 72`` floats, millimetres and unit vectors in the sensor's frame:
y up from the device, z towards the user):

====================  =====================================================================
columns 0-2           palm centre position
columns 3-5           palm normal (unit, out of the palm)
columns 6-8           palm direction (unit, from the palm towards the fingers)
columns 9-71          21 joints x (x, y, z): wrist; thumb CMC, MCP, IP, tip; then index,
                      middle, ring and pinky MCP, PIP, DIP, tip
====================  =====================================================================

Seeded per-user hand size, finger proportions, habitual hand orientation and tremor; per
frame tracker noise, dropped frames (the tracker loses the hand: the frame is missing and the
timestamps jump) and "meaningless finger data" (two neighbouring fingers swapped for a few
frames, as seed 002 §3.3.2 describes for overlapping fingers).  How hard the data are is fixed
in :data:`DIFFICULTY`; benchmarks never tune it.

Postures (seed 002 §4.1: digits, ASL letters that need no wrist rotation, simple postures):
``0``-``9``, ``A``, ``B``, ``C``, ``L``, ``Y``, ``fist``.  Dynamic gestures (§5: with and without
hand rotation): ``swipe_left``, ``swipe_right``, ``swipe_up``, ``swipe_down``, ``push``,
``circle`` (no rotation); ``roll_cw``, ``roll_ccw``, ``wave`` (the hand turns).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gestures.errors import UnknownGestureError

__all__ = ["POSTURES", "GESTURES", "ROTATION_GESTURES", "LeapDifficulty", "DIFFICULTY", "N_CHANNELS",
           "simulate_posture", "simulate_gesture", "LeapRecording", "POSTURE_RATE_HZ", "GESTURE_RATE_HZ"]

N_CHANNELS = 72
POSTURE_RATE_HZ = 100.0
GESTURE_RATE_HZ = 60.0

# finger curls (thumb, index, middle, ring, pinky): 0 straight, 1 fully closed; spread 0..1;
# thumb_out: thumb abduction 0 (across the palm) .. 1 (out to the side)
_P = lambda curls, spread=0.5, thumb_out=0.5: (np.array(curls, dtype=float), spread, thumb_out)  # noqa: E731
_POSTURES = {
    "0": _P([0.55, 0.5, 0.5, 0.5, 0.5], 0.2, 0.4),     # an O: all fingers curved, thumb meets them
    "1": _P([0.9, 0.0, 1.0, 1.0, 1.0], 0.3, 0.1),
    "2": _P([0.9, 0.0, 0.0, 1.0, 1.0], 0.9, 0.1),
    "3": _P([0.0, 0.0, 0.0, 1.0, 1.0], 0.8, 1.0),      # ASL 3: thumb, index, middle
    "4": _P([0.9, 0.0, 0.0, 0.0, 0.0], 0.8, 0.0),
    "5": _P([0.0, 0.0, 0.0, 0.0, 0.0], 1.0, 1.0),
    "6": _P([0.75, 0.0, 0.0, 0.0, 0.65], 0.6, 0.2),    # thumb meets pinky
    "7": _P([0.75, 0.0, 0.0, 0.65, 0.0], 0.6, 0.2),    # thumb meets ring
    "8": _P([0.75, 0.0, 0.65, 0.0, 0.0], 0.6, 0.2),    # thumb meets middle
    "9": _P([0.75, 0.65, 0.0, 0.0, 0.0], 0.6, 0.2),    # thumb meets index
    "A": _P([0.1, 1.0, 1.0, 1.0, 1.0], 0.1, 0.35),     # fist, thumb along the side
    "B": _P([0.9, 0.0, 0.0, 0.0, 0.0], 0.0, 0.0),      # flat hand, fingers together, thumb folded
    "C": _P([0.35, 0.35, 0.35, 0.35, 0.35], 0.15, 0.8),
    "L": _P([0.0, 0.0, 1.0, 1.0, 1.0], 0.4, 1.0),
    "Y": _P([0.0, 1.0, 1.0, 1.0, 0.0], 0.8, 1.0),
    "fist": _P([0.8, 1.0, 1.0, 1.0, 1.0], 0.1, 0.0),   # thumb over the fingers
}
POSTURES: tuple[str, ...] = tuple(_POSTURES)
GESTURES: tuple[str, ...] = ("swipe_left", "swipe_right", "swipe_up", "swipe_down", "push", "circle",
                             "roll_cw", "roll_ccw", "wave")
ROTATION_GESTURES = ("roll_cw", "roll_ccw", "wave")


@dataclass(frozen=True)
class LeapDifficulty:
    """How hard the simulated tracker data are; fixed for every benchmark."""

    hand_scale: tuple[float, float] = (0.82, 1.18)   # per-user hand size (1 = 95 mm palm)
    finger_sd: float = 0.05                           # per-user relative spread of each finger length
    user_curl_sd: float = 0.15                        # per-user offset of each finger's curl in a posture
    repetition_curl_sd: float = 0.08                  # per-repetition offset of each curl
    spread_sd: float = 0.15                           # per-user/repetition spread offset
    orientation_deg: float = 20.0                     # per-user habitual hand orientation (sd per axis)
    repetition_orientation_deg: float = 8.0
    position_mm: float = 40.0                         # where the hand is held (sd per axis)
    tremor_mm: float = 1.5                            # slow hand drift per frame (random walk sd)
    joint_noise_mm: float = 3.0                       # tracker noise per joint coordinate, seen joints
    occluded_noise_mm: float = 9.0                    # ... of a finger curled under the palm (hidden)
    vector_noise: float = 0.02                        # noise of the palm normal/direction
    dropout: float = 0.03                             # probability a frame is lost
    swap_rate: float = 0.03                           # probability per frame that a finger swap starts
    swap_frames: tuple[int, int] = (3, 12)            # length of a finger swap
    speed: tuple[float, float] = (0.7, 1.4)           # per-user tempo of dynamic gestures
    amplitude_mm: tuple[float, float] = (120.0, 240.0)  # per-user size of a dynamic gesture
    direction_deg: float = 12.0                       # per-repetition deviation of a movement's direction
    posture_frames: int = 20                          # frames of one posture window


DIFFICULTY = LeapDifficulty()

_FINGER_LEN = np.array([[0.0, 0.42, 0.34, 0.30],      # thumb: (unused), metacarpal, proximal, distal
                        [0.0, 0.42, 0.25, 0.19],
                        [0.0, 0.47, 0.28, 0.20],
                        [0.0, 0.44, 0.27, 0.20],
                        [0.0, 0.35, 0.20, 0.18]])     # x palm length (95 mm at scale 1)
_BASE_SIDE = np.array([0.38, 0.24, 0.08, -0.08, -0.23])   # MCP across the palm (x palm length)
_BASE_ALONG = np.array([0.15, 0.95, 1.0, 0.95, 0.88])
_SPREAD_DEG = np.array([45.0, 8.0, 0.0, -7.0, -15.0])


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _hand_local(curls: np.ndarray, spread: float, thumb_out: float, lengths: np.ndarray) -> np.ndarray:
    """21 joints in hand coordinates (a along the direction, b to the thumb side, c along the
    normal, origin at the palm centre), in palm lengths."""
    joints = np.zeros((21, 3))
    joints[0] = [-0.5, 0.0, 0.0]  # wrist
    for f in range(5):
        if f == 0:
            sig = np.radians(20.0 + 45.0 * thumb_out)
            base = np.array([-0.35, 0.25, 0.0])
            phi0, steps = 0.0, np.radians([25.0, 35.0, 35.0]) * curls[0]
            # the thumb closes across the palm and towards it
            across = np.array([0.0, -0.8, 0.6])
        else:
            sig = np.radians(_SPREAD_DEG[f] * (0.3 + 1.2 * spread))
            base = np.array([_BASE_ALONG[f] - 0.5, _BASE_SIDE[f], 0.0])
            phi0, steps = 0.0, np.radians([80.0, 100.0, 70.0]) * curls[f]
            across = np.array([0.0, 0.0, 1.0])
        u = np.array([np.cos(sig), np.sin(sig), 0.0])
        p = base.copy()
        joints[1 + 4 * f] = p
        phi = phi0
        for k in range(3):
            phi += steps[k]
            d = np.cos(phi) * u + np.sin(phi) * across
            d /= np.linalg.norm(d)
            p = p + lengths[f, k + 1] * d
            joints[2 + 4 * f + k] = p
    return joints


@dataclass(frozen=True)
class LeapRecording:
    """Frames ``(T, 72)``, their timestamps (s; gaps where frames were lost) and the label."""

    frames: np.ndarray
    times: np.ndarray
    label: str
    user: int


class _User:
    def __init__(self, index: int, seed: int, d: LeapDifficulty):
        rng = np.random.default_rng([seed, index, 2002])
        self.scale = float(rng.uniform(*d.hand_scale))
        self.lengths = _FINGER_LEN * np.clip(1.0 + rng.normal(0.0, d.finger_sd, size=_FINGER_LEN.shape), 0.8, 1.2)
        self.curl = {p: rng.normal(0.0, d.user_curl_sd, 5) for p in POSTURES}
        self.spread = {p: rng.normal(0.0, d.spread_sd) for p in POSTURES}
        self.orientation = rng.normal(0.0, np.radians(d.orientation_deg), 3)
        self.position = np.array([0.0, 200.0, 0.0]) + rng.normal(0.0, d.position_mm, 3)
        self.speed = float(rng.uniform(*d.speed))
        self.amplitude = float(rng.uniform(*d.amplitude_mm))


def _orientation(angles: np.ndarray) -> np.ndarray:
    """Hand axes (direction, thumb side, normal) in the sensor frame: palm down over the
    device, fingers pointing away from the user, turned by three small angles."""
    base = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]).T  # columns: a, b, c
    R = _rot(np.array([1.0, 0, 0]), angles[0]) @ _rot(np.array([0, 1.0, 0]), angles[1]) @ \
        _rot(np.array([0, 0, 1.0]), angles[2])
    return R @ base


def _joint_noise(curls: np.ndarray, d: LeapDifficulty) -> np.ndarray:
    """Per-joint noise sd: a finger's joints beyond its MCP are harder to see the more it curls
    under the palm (the tracker infers rather than sees them)."""
    sd = np.full(21, d.joint_noise_mm)
    for f in range(5):
        sd[2 + 4 * f:5 + 4 * f] = d.joint_noise_mm + (d.occluded_noise_mm - d.joint_noise_mm) * curls[f]
    return sd[:, None]


def _render(local: np.ndarray, axes: np.ndarray, centre: np.ndarray, palm_mm: float, rng,
            d: LeapDifficulty, swap: bool, noise_sd: np.ndarray) -> np.ndarray:
    joints = centre + (local * palm_mm) @ axes.T
    joints = joints + rng.normal(0.0, 1.0, joints.shape) * noise_sd
    if swap:  # the tracker mistakes two neighbouring fingers for each other
        f = int(rng.integers(1, 4))
        a, b = slice(1 + 4 * f, 5 + 4 * f), slice(5 + 4 * f, 9 + 4 * f)
        joints[a], joints[b] = joints[b].copy(), joints[a].copy()
    normal = axes[:, 2] + rng.normal(0.0, d.vector_noise, 3)
    direction = axes[:, 0] + rng.normal(0.0, d.vector_noise, 3)
    return np.concatenate([centre + rng.normal(0.0, d.joint_noise_mm, 3), normal / np.linalg.norm(normal),
                           direction / np.linalg.norm(direction), joints.ravel()])


def _swaps(n: int, rng, d: LeapDifficulty) -> np.ndarray:
    out = np.zeros(n, dtype=bool)
    i = 0
    while i < n:
        if rng.random() < d.swap_rate:
            k = int(rng.integers(d.swap_frames[0], d.swap_frames[1] + 1))
            out[i:i + k] = True
            i += k
        i += 1
    return out


def _drop(frames: list, rate_hz: float, rng, d: LeapDifficulty) -> tuple[np.ndarray, np.ndarray]:
    times = np.arange(len(frames)) / rate_hz
    keep = rng.random(len(frames)) >= d.dropout
    keep[0] = keep[-1] = True
    return np.array(frames)[keep], times[keep]


def simulate_posture(posture: str, user: int, repetition: int, seed: int = 0,
                     difficulty: LeapDifficulty = DIFFICULTY) -> LeapRecording:
    """A window of ``difficulty.posture_frames`` frames of ``user`` holding ``posture``."""
    if posture not in _POSTURES:
        raise UnknownGestureError(f"unknown posture {posture!r}; known: {', '.join(POSTURES)}")
    d = difficulty
    u = _User(user, seed, d)
    rng = np.random.default_rng([seed, user, POSTURES.index(posture), repetition, 11])
    curls0, spread0, thumb_out = _POSTURES[posture]
    curls = np.clip(curls0 + u.curl[posture] + rng.normal(0.0, d.repetition_curl_sd, 5), 0.0, 1.0)
    spread = float(np.clip(spread0 + u.spread[posture] + rng.normal(0.0, d.spread_sd / 2), 0.0, 1.0))
    local = _hand_local(curls, spread, thumb_out, u.lengths)
    axes = _orientation(u.orientation + rng.normal(0.0, np.radians(d.repetition_orientation_deg), 3))
    centre = u.position + rng.normal(0.0, 20.0, 3)
    swaps = _swaps(d.posture_frames, rng, d)
    noise_sd = _joint_noise(curls, d)
    frames = []
    for i in range(d.posture_frames):
        centre = centre + rng.normal(0.0, d.tremor_mm, 3)
        frames.append(_render(local, axes, centre, 95.0 * u.scale, rng, d, swaps[i], noise_sd))
    f, t = _drop(frames, POSTURE_RATE_HZ, rng, d)
    return LeapRecording(f, t, posture, user)


def _path(gesture: str, s: np.ndarray, amp: float, rng, d: LeapDifficulty):
    """Palm offset (mm, sensor frame) and hand rotation angles along normalised time ``s``."""
    e = np.sin(np.pi * s) ** 2                     # out and back
    ramp = 0.5 - 0.5 * np.cos(np.pi * s)           # 0 -> 1
    zero = np.zeros_like(s)
    dev = np.radians(rng.normal(0.0, d.direction_deg))
    if gesture in ("swipe_left", "swipe_right", "swipe_up", "swipe_down", "push"):
        axis = {"swipe_left": [-1, 0, 0], "swipe_right": [1, 0, 0], "swipe_up": [0, 1, 0],
                "swipe_down": [0, -1, 0], "push": [0, 0, -1]}[gesture]
        v = _rot(np.array([0.3, 0.5, 0.8]), dev) @ np.array(axis, dtype=float)
        off = (ramp - 0.3 * e)[:, None] * amp * v
        return off, np.stack([zero, zero, zero], axis=1)
    if gesture == "circle":
        a = 2 * np.pi * ramp + dev
        off = 0.45 * amp * np.stack([np.cos(a) - np.cos(dev), np.sin(a) - np.sin(dev), zero], axis=1)
        return off, np.stack([zero, zero, zero], axis=1)
    if gesture in ("roll_cw", "roll_ccw"):
        sign = 1.0 if gesture == "roll_cw" else -1.0
        roll = sign * np.radians(90.0 + rng.normal(0.0, 10.0)) * e
        return 0.1 * amp * e[:, None] * np.array([0.0, 1.0, 0.0]), np.stack([zero, zero, roll], axis=1)
    if gesture == "wave":
        yaw = np.radians(35.0 + rng.normal(0.0, 5.0)) * np.sin(4 * np.pi * s) * np.sin(np.pi * s)
        return 0.05 * amp * e[:, None] * np.array([1.0, 0.0, 0.0]), np.stack([zero, yaw, zero], axis=1)
    raise UnknownGestureError(f"unknown gesture {gesture!r}; known: {', '.join(GESTURES)}")


def simulate_gesture(gesture: str, user: int, repetition: int, seed: int = 0,
                     difficulty: LeapDifficulty = DIFFICULTY) -> LeapRecording:
    """One dynamic gesture by ``user`` with an open hand, at :data:`GESTURE_RATE_HZ`."""
    if gesture not in GESTURES:
        raise UnknownGestureError(f"unknown gesture {gesture!r}; known: {', '.join(GESTURES)}")
    d = difficulty
    u = _User(user, seed, d)
    rng = np.random.default_rng([seed, user, GESTURES.index(gesture), repetition, 13])
    speed = u.speed * float(np.clip(1.0 + rng.normal(0.0, 0.1), 0.6, 1.6))
    n = max(20, int(round(1.2 / speed * GESTURE_RATE_HZ)))
    s = np.linspace(0.0, 1.0, n)
    warp = rng.uniform(-0.25, 0.25)
    s = s + warp * np.sin(np.pi * s) / np.pi
    amp = u.amplitude * float(np.clip(1.0 + rng.normal(0.0, 0.1), 0.7, 1.3))
    off, angles = _path(gesture, s, amp, rng, d)
    curls = np.clip(_POSTURES["5"][0] + u.curl["5"] + rng.normal(0.0, d.repetition_curl_sd, 5), 0.0, 1.0)
    local = _hand_local(curls, 0.6, 1.0, u.lengths)
    base_angles = u.orientation + rng.normal(0.0, np.radians(d.repetition_orientation_deg), 3)
    start = u.position + rng.normal(0.0, 20.0, 3)
    swaps = _swaps(n, rng, d)
    noise_sd = _joint_noise(curls, d)
    drift = np.cumsum(rng.normal(0.0, d.tremor_mm, (n, 3)), axis=0)
    frames = [_render(local, _orientation(base_angles + angles[i]), start + off[i] + drift[i], 95.0 * u.scale,
                      rng, d, swaps[i], noise_sd) for i in range(n)]
    f, t = _drop(frames, GESTURE_RATE_HZ, rng, d)
    return LeapRecording(f, t, gesture, user)
