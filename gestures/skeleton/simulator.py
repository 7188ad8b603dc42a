"""A simulated 19-joint skeleton tracker at 30 Hz, and the teleoperation commands of seed 003 §IV.

Each simulated user has a height, limb proportions and a personal way of doing each gesture
(angle offsets, speed); each recording is seen from its own viewpoint (the user's facing
relative to the sensor, the sensor's distance, height and pitch).  Forward kinematics of a
stick body turns a pose (arm segment directions, crouch, torso lean) into joint positions in
the sensor's frame; joint positions get Gaussian tracker noise.

How hard the data are is fixed in :data:`DIFFICULTY` (a :class:`SkeletonDifficulty`); the
benchmarks use it as it is and never tune it.

The commands (seed 003 §IV lists eight names though its text says seven):

=============  ===========================================================================
move_forward   right arm raised forward, forearm beckons up and forward twice
move_backward  both arms forward, elbows bend and push out twice
turn_left      left arm raised sideways to the horizontal and held
turn_right     right arm raised sideways to the horizontal and held
stand_up       both arms swing forward and up to above the shoulders ("rise"), then down
sit_down       a squat: hips go down and back, torso leans forward, held, back up
salute         right hand raised to the forehead and held
stop           both arms raised and crossed above the head, held
=============  ===========================================================================

Every gesture starts and ends in the rest pose (arms hanging), so a stream of commands has
still stretches between gestures, which is what the online spotter of §IV waits for.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gestures.errors import UnknownGestureError
from gestures.skeleton.joints import J, N_JOINTS

__all__ = ["COMMANDS", "SkeletonDifficulty", "DIFFICULTY", "SimulatedUser", "make_user",
           "simulate_gesture", "simulate_stream", "Recording", "Stream", "SAMPLE_RATE_HZ"]

SAMPLE_RATE_HZ = 30.0
COMMANDS: tuple[str, ...] = ("move_forward", "move_backward", "turn_left", "turn_right",
                             "stand_up", "sit_down", "salute", "stop")


@dataclass(frozen=True)
class SkeletonDifficulty:
    """How hard the simulated data are; fixed for every benchmark (never tuned to a result).

    Ranges are drawn uniformly per user (``height_m``, ``speed``) or per recording (the view).
    """

    height_m: tuple[float, float] = (1.50, 1.95)      # user height
    proportion_sd: float = 0.04                        # per-user relative spread of each limb length
    view_yaw_deg: tuple[float, float] = (-60.0, 60.0)  # user's facing relative to the sensor
    distance_m: tuple[float, float] = (2.0, 3.5)       # sensor-user distance
    sensor_height_m: tuple[float, float] = (0.6, 1.3)  # sensor height above the floor
    sensor_pitch_deg: tuple[float, float] = (-12.0, 12.0)
    lateral_m: tuple[float, float] = (-0.6, 0.6)       # user off the sensor's axis
    speed: tuple[float, float] = (0.7, 1.4)            # per-user tempo factor (1 = 2 s gesture)
    repetition_speed_sd: float = 0.10                  # per-repetition relative tempo spread
    style_deg: float = 10.0                            # per-user offset of every key angle
    repetition_deg: float = 6.0                        # per-repetition offset of every key angle
    crouch_depth: tuple[float, float] = (0.6, 1.0)     # how deep a user squats
    time_warp: float = 0.25                            # non-uniform tempo within a gesture (< 1/pi)
    joint_noise_m: float = 0.006                       # tracker noise per joint coordinate
    rest_frames: tuple[int, int] = (4, 10)             # still frames before/after an isolated gesture
    stream_rest_frames: tuple[int, int] = (35, 55)     # still frames between gestures of a stream


DIFFICULTY = SkeletonDifficulty()

# -- body model --------------------------------------------------------------------------------
# segment lengths as fractions of the height (after anthropometric tables)
_SEGMENTS = {"thigh": 0.245, "shin": 0.25, "foot_h": 0.035, "hip_half": 0.09, "pelvis_spine": 0.12,
             "spine_shoulder": 0.17, "shoulder_neck": 0.05, "neck_head": 0.07, "shoulder_half": 0.13,
             "upper_arm": 0.186, "forearm": 0.146, "hand": 0.06}

# A pose: per arm upper-arm and forearm (elevation, azimuth) in degrees, crouch in [0, 1], lean (deg).
# Elevation 0 = hanging, 90 = horizontal, 180 = straight up; azimuth 0 = sideways out, 90 = forward,
# 180 = across the body.
_ANGLES = ("l_ua_e", "l_ua_a", "l_fa_e", "l_fa_a", "r_ua_e", "r_ua_a", "r_fa_e", "r_fa_a")
_REST = {"l_ua_e": 8.0, "l_ua_a": 20.0, "l_fa_e": 10.0, "l_fa_a": 40.0,
         "r_ua_e": 8.0, "r_ua_a": 20.0, "r_fa_e": 10.0, "r_fa_a": 40.0, "crouch": 0.0, "lean": 0.0}


def _pose(**kw) -> dict:
    p = dict(_REST)
    p.update(kw)
    return p


def _both(ua, fa, **kw) -> dict:
    return _pose(l_ua_e=ua[0], l_ua_a=ua[1], l_fa_e=fa[0], l_fa_a=fa[1],
                 r_ua_e=ua[0], r_ua_a=ua[1], r_fa_e=fa[0], r_fa_a=fa[1], **kw)


def _right(ua, fa, **kw) -> dict:
    return _pose(r_ua_e=ua[0], r_ua_a=ua[1], r_fa_e=fa[0], r_fa_a=fa[1], **kw)


def _left(ua, fa, **kw) -> dict:
    return _pose(l_ua_e=ua[0], l_ua_a=ua[1], l_fa_e=fa[0], l_fa_a=fa[1], **kw)


# key poses at normalised times; every gesture starts and ends at rest
_KEYS: dict[str, list[tuple[float, dict]]] = {
    "move_forward": [(0.0, _REST), (0.25, _right((90, 90), (165, 90))), (0.42, _right((90, 90), (95, 90))),
                     (0.58, _right((90, 90), (165, 90))), (0.75, _right((90, 90), (95, 90))), (1.0, _REST)],
    "move_backward": [(0.0, _REST), (0.25, _both((65, 80), (100, 75))), (0.42, _both((88, 85), (90, 85))),
                      (0.58, _both((65, 80), (100, 75))), (0.75, _both((88, 85), (90, 85))), (1.0, _REST)],
    "turn_left": [(0.0, _REST), (0.3, _left((90, 0), (90, 0))), (0.7, _left((88, 5), (90, 5))), (1.0, _REST)],
    "turn_right": [(0.0, _REST), (0.3, _right((90, 0), (90, 0))), (0.7, _right((88, 5), (90, 5))), (1.0, _REST)],
    "stand_up": [(0.0, _REST), (0.35, _both((60, 80), (75, 80))), (0.6, _both((130, 80), (140, 80))),
                 (1.0, _REST)],
    "sit_down": [(0.0, _REST), (0.35, _both((35, 80), (40, 80), crouch=1.0, lean=30.0)),
                 (0.65, _both((38, 80), (42, 80), crouch=1.0, lean=30.0)), (1.0, _REST)],
    "salute": [(0.0, _REST), (0.3, _right((95, 25), (150, 170))), (0.7, _right((95, 25), (150, 170))), (1.0, _REST)],
    "stop": [(0.0, _REST), (0.35, _both((150, 30), (165, 150))), (0.65, _both((150, 30), (165, 150))),
             (1.0, _REST)],
}


@dataclass(frozen=True)
class SimulatedUser:
    """One simulated person: body size, limb proportions, tempo and personal style."""

    index: int
    height_m: float
    proportions: dict
    speed: float
    crouch_depth: float
    style: dict = field(repr=False)  # gesture -> (n_keys, n_angles) angle offsets in degrees


def make_user(index: int, seed: int = 0, difficulty: SkeletonDifficulty = DIFFICULTY) -> SimulatedUser:
    """User ``index`` of population ``seed`` (deterministic)."""
    rng = np.random.default_rng([seed, index, 3003])
    d = difficulty
    props = {k: v * float(np.clip(1.0 + rng.normal(0.0, d.proportion_sd), 0.85, 1.15)) for k, v in _SEGMENTS.items()}
    style = {g: rng.normal(0.0, d.style_deg, size=(len(keys), len(_ANGLES))) for g, keys in _KEYS.items()}
    return SimulatedUser(index, float(rng.uniform(*d.height_m)), props, float(rng.uniform(*d.speed)),
                         float(rng.uniform(*d.crouch_depth)), style)


def _direction(elev_deg, azim_deg, side: float) -> np.ndarray:
    e, a = np.radians(elev_deg), np.radians(azim_deg)
    return np.stack([side * np.sin(e) * np.cos(a), -np.cos(e), np.sin(e) * np.sin(a)], axis=-1)


def _body_joints(p: dict, user: SimulatedUser) -> np.ndarray:
    """Joint positions ``(T, N_JOINTS, 3)`` in the body frame (x to the user's left, y up,
    z forward), metres, for poses given as arrays over frames."""
    L = {k: v * user.height_m for k, v in user.proportions.items()}
    c = np.clip(np.asarray(p["crouch"], dtype=float), 0.0, 1.0) * user.crouch_depth
    T = len(c)
    out = np.zeros((T, N_JOINTS, 3))
    leg = L["thigh"] + L["shin"]
    hip_y = L["foot_h"] + leg * (1.0 - 0.45 * c)
    hip_z = -0.35 * L["thigh"] * c
    zeros = np.zeros(T)
    out[:, J["hip_center"]] = np.stack([zeros, hip_y, hip_z], axis=1)
    for side, s in (("l", 1.0), ("r", -1.0)):
        hip = np.stack([np.full(T, s * L["hip_half"]), hip_y, hip_z], axis=1)
        foot = np.tile([s * L["hip_half"] * 1.1, L["foot_h"], 0.05 * L["thigh"]], (T, 1))
        # two-link leg in the sagittal plane, knee forward
        v = foot - hip
        nv = np.linalg.norm(v, axis=1)
        dist = np.minimum(nv, leg * 0.999)
        cos_a = (L["thigh"] ** 2 + dist ** 2 - L["shin"] ** 2) / (2 * L["thigh"] * dist)
        a = np.arccos(np.clip(cos_a, -1.0, 1.0))[:, None]
        u = v / nv[:, None]
        fwd = np.array([0.0, 0.0, 1.0]) - u * u[:, 2:3]
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        out[:, J[f"hip_{side}"]] = hip
        out[:, J[f"knee_{side}"]] = hip + L["thigh"] * (np.cos(a) * u + np.sin(a) * fwd)
        out[:, J[f"foot_{side}"]] = foot
    # upper body, leaned forward about the hip centre: R maps the upright body to the leaned one
    lean = np.radians(np.asarray(p["lean"], dtype=float))
    cl, sl = np.cos(lean), np.sin(lean)
    R = np.zeros((T, 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1], R[:, 1, 2], R[:, 2, 1], R[:, 2, 2] = cl, -sl, sl, cl

    def turn(v):
        return np.einsum("tij,tj->ti", R, np.broadcast_to(v, (T, 3)))

    up = turn(np.array([0.0, 1.0, 0.0]))
    hc = out[:, J["hip_center"]]
    spine = hc + L["pelvis_spine"] * up
    sc = spine + L["spine_shoulder"] * up
    out[:, J["spine"]], out[:, J["shoulder_center"]] = spine, sc
    out[:, J["neck"]] = sc + L["shoulder_neck"] * up
    out[:, J["head"]] = out[:, J["neck"]] + L["neck_head"] * up
    for side, s in (("l", 1.0), ("r", -1.0)):
        sh = sc + turn(np.array([s * L["shoulder_half"], 0.0, 0.0]))
        ua = turn(_direction(p[f"{side}_ua_e"], p[f"{side}_ua_a"], s))
        fa = turn(_direction(p[f"{side}_fa_e"], p[f"{side}_fa_a"], s))
        el = sh + L["upper_arm"] * ua
        wr = el + L["forearm"] * fa
        out[:, J[f"shoulder_{side}"]], out[:, J[f"elbow_{side}"]] = sh, el
        out[:, J[f"wrist_{side}"]], out[:, J[f"hand_{side}"]] = wr, wr + L["hand"] * fa
    return out


def _view(rng, d: SkeletonDifficulty) -> tuple[np.ndarray, np.ndarray]:
    """A rotation body->sensor and a translation: the user faces the sensor, turned by a yaw."""
    yaw = np.radians(rng.uniform(*d.view_yaw_deg))
    pitch = np.radians(rng.uniform(*d.sensor_pitch_deg))
    base = np.diag([-1.0, 1.0, -1.0])  # facing the sensor: forward is -Z, the user's left is -X
    Ry = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(pitch), -np.sin(pitch)], [0, np.sin(pitch), np.cos(pitch)]])
    t = np.array([rng.uniform(*d.lateral_m), -rng.uniform(*d.sensor_height_m), rng.uniform(*d.distance_m)])
    return Rx @ Ry @ base, Rx @ t


def _smoothstep(x):
    return x * x * (3.0 - 2.0 * x)


def _poses(gesture: str, user: SimulatedUser, rng, d: SkeletonDifficulty) -> list[dict]:
    keys = _KEYS[gesture]
    offsets = user.style[gesture] + rng.normal(0.0, d.repetition_deg, size=user.style[gesture].shape)
    speed = user.speed * float(np.clip(1.0 + rng.normal(0.0, d.repetition_speed_sd), 0.6, 1.6))
    n = max(12, int(round(2.0 / speed * SAMPLE_RATE_HZ)))
    warp = rng.uniform(-d.time_warp, d.time_warp)
    key_t = np.array([k[0] for k in keys])
    key_p = []
    for i, (_, pose) in enumerate(keys):
        q = dict(pose)
        if 0 < i < len(keys) - 1:  # rest poses are the user's neutral, unperturbed
            for j, name in enumerate(_ANGLES):
                q[name] = pose[name] + offsets[i, j]
        key_p.append(q)
    out = []
    for s in np.linspace(0.0, 1.0, n):
        t = s + warp * np.sin(np.pi * s) / np.pi
        k = int(np.clip(np.searchsorted(key_t, t, side="right") - 1, 0, len(keys) - 2))
        w = _smoothstep(np.clip((t - key_t[k]) / (key_t[k + 1] - key_t[k]), 0.0, 1.0))
        out.append({a: (1 - w) * key_p[k][a] + w * key_p[k + 1][a] for a in key_p[k]})
    return out


def _frames(poses: list[dict], user: SimulatedUser, R, t, rng, d: SkeletonDifficulty) -> np.ndarray:
    body = _body_joints({k: np.array([p[k] for p in poses]) for k in poses[0]}, user)  # (T, J, 3)
    cam = body @ R.T + t
    cam += rng.normal(0.0, d.joint_noise_m, size=cam.shape)
    return cam.reshape(len(poses), -1)


@dataclass(frozen=True)
class Recording:
    """One isolated gesture: frames ``(T, 57)`` at :data:`SAMPLE_RATE_HZ` and its command."""

    frames: np.ndarray
    command: str
    user: int


def simulate_gesture(command: str, user: int, repetition: int, seed: int = 0,
                     difficulty: SkeletonDifficulty = DIFFICULTY) -> Recording:
    """Repetition ``repetition`` of ``command`` by user ``user`` of population ``seed``, framed by
    a few still frames, from its own viewpoint."""
    if command not in _KEYS:
        raise UnknownGestureError(f"unknown command {command!r}; known: {', '.join(COMMANDS)}")
    u = make_user(user, seed, difficulty)
    rng = np.random.default_rng([seed, user, COMMANDS.index(command), repetition, 17])
    R, t = _view(rng, difficulty)
    poses = _poses(command, u, rng, difficulty)
    lo, hi = difficulty.rest_frames
    rest = dict(_REST)
    poses = [rest] * int(rng.integers(lo, hi + 1)) + poses + [rest] * int(rng.integers(lo, hi + 1))
    return Recording(_frames(poses, u, R, t, rng, difficulty), command, user)


@dataclass(frozen=True)
class Stream:
    """A continuous recording of several commands: frames, their times and the truth
    (command, first frame, end frame) of each gesture."""

    frames: np.ndarray
    times: np.ndarray
    truth: list[tuple[str, int, int]]


def simulate_stream(commands, user: int, session: int, seed: int = 0,
                    difficulty: SkeletonDifficulty = DIFFICULTY) -> Stream:
    """The commands one after another with still stretches between them, one viewpoint."""
    u = make_user(user, seed, difficulty)
    rng = np.random.default_rng([seed, user, session, 29])
    R, t = _view(rng, difficulty)
    lo, hi = difficulty.stream_rest_frames
    rest = dict(_REST)
    poses, truth = [rest] * int(rng.integers(lo, hi + 1)), []
    for c in commands:
        if c not in _KEYS:
            raise UnknownGestureError(f"unknown command {c!r}; known: {', '.join(COMMANDS)}")
        g = _poses(c, u, rng, difficulty)
        truth.append((c, len(poses), len(poses) + len(g)))
        poses += g + [rest] * int(rng.integers(lo, hi + 1))
    frames = _frames(poses, u, R, t, rng, difficulty)
    return Stream(frames, np.arange(len(frames)) / SAMPLE_RATE_HZ, truth)
