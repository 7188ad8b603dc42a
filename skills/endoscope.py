"""The endoscope camera's skills: keep a target centred (reactive), or show a view (proactive).

Seed 000 §2.2: the endoscope combines a reactive behaviour — tracking an instrument — with a
proactive one that follows the surgery's workflow.  Here the camera is a magnetically anchored
mini-camera inside the abdomen, moved by a magnet outside (on the WAM); skills talk to it through
the :class:`CameraRig` protocol and never see the simulator's ground truth:

* :func:`detect_marker` finds the target (the instrument's magenta tip band or the teal patch on the glove)
  in the rendered RGB-D frame by colour, with the depth there;
* :class:`EndoscopeFollow` keeps it near the image centre: a dead zone with hysteresis (no motion
  while the target stays near the centre — a calm picture), jerk-limited magnet motion along the
  wall re-planned with ruckig from the current state at every new frame, speed and separation
  kept inside what the magnetic coupling allows (:class:`MagnetLimits`), and when the target
  leaves the view or is hidden, the lens widens and the camera searches around where it was
  last seen instead of jumping;
* :class:`EndoscopeView` moves to a named view (:class:`ViewPreset`: the hilum, the hand port,
  an overview) that the protocol asks for at a stage.

Both fail with a named reason: the camera lost (the Hall sensor reads the magnets too far
apart), an unreachable magnet pose, or a target never found.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Mapping, Protocol, runtime_checkable

import numpy as np

from skills.base import Skill, SkillResult
from skills.look_past import least_bias_scale, look_past, occluded, target_point
from skills.errors import ConfigurationError, MotionError, PerceptionError, UnreachableError
from skills.motion.joint import plan_joint_motion
from skills.robot import JointLimits, RGBDImage

__all__ = ["MagnetLimits", "ViewPreset", "CameraRig", "Detection", "detect_marker", "plan_magnet_path",
           "check_preset", "TARGETS", "SEARCH_WINDOW", "FollowSettings", "EndoscopeFollow", "EndoscopeView", "CameraLostError",
           "centring_error", "last_sightings"]

#: What the follower can be asked to follow.
TARGETS = ("tool", "hand")


class CameraLostError(PerceptionError):
    """The magnet no longer holds the camera."""


@dataclass(frozen=True)
class MagnetLimits:
    """How the magnet may move without losing the camera (derived from the coupling; SI units).

    ``max_speed``, ``max_acceleration``, ``max_jerk``: the magnet's Cartesian limits along the wall;
    ``nominal_separation``: magnet to camera magnet when the camera sits under it;
    ``safe_separation``: the follower stops and waits for the camera above this;
    ``lost_separation``: above this the camera is lost; ``detach_lag``, ``loss_speed``: the
    lateral lag and magnet speed at which the camera would fall (for reports).
    """

    max_speed: float
    max_acceleration: float
    max_jerk: float
    nominal_separation: float
    safe_separation: float
    lost_separation: float
    detach_lag: float = math.nan
    loss_speed: float = math.nan


@dataclass(frozen=True)
class ViewPreset:
    """A view the protocol may ask for: the magnet's ``(x, y)`` on the wall [m], the lens' field of view [deg]."""

    xy: tuple[float, float]
    fov_deg: float


@runtime_checkable
class CameraRig(Protocol):
    """The magnet arm and its camera, as the endoscope skills see them (no ground truth)."""

    def time(self) -> float: ...

    def frame(self) -> RGBDImage | None:
        """The latest RGB-D frame (rendered at the camera's fixed rate)."""

    def limits(self) -> MagnetLimits: ...

    def magnet_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The commanded magnet ``(x, y)`` position, velocity and acceleration now."""

    def follow(self, path) -> None:
        """Make the magnet follow ``path`` (``.duration``, ``.at(t) -> (p, v, a)``, t from now)."""

    def separation(self) -> float:
        """Magnet-to-camera distance [m] read by the magnet's Hall sensor."""

    def fault(self) -> str:
        """Why the magnet could not follow its path ("" when it could)."""

    def wall_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Where on the wall the magnet may go: ((x_min, x_max), (y_min, y_max))."""

    def image_axes(self) -> np.ndarray:
        """2 × 2: world (x, y) of the image's x and y axes (columns), from the camera's mount."""

    def field_of_view(self) -> float: ...

    def set_field_of_view(self, fov_deg: float) -> float: ...

    def view_presets(self) -> Mapping[str, ViewPreset]: ...


# ------------------------------------------------------------------------------ detection
@dataclass(frozen=True)
class Detection:
    """The target in one frame: pixel centroid ``(u, v)``, its depth [m] and size [px]."""

    u: float
    v: float
    depth: float
    pixels: int
    timestamp: float


#: A pixel matches a marker when its chromaticity is this close to the marker's and it is
#: this saturated (max − min of its RGB, 0–255); a detection needs this many pixels.
CHROMA_TOLERANCE = 0.09
MIN_SATURATION = 60
MIN_PIXELS = 4


#: Half size [px] of the window around the last sighting that :func:`detect_marker` searches
#: first (the target moves at most ~17 px between two frames at 10 Hz: a quick move of the tool
#: at 10 cm); the whole frame is searched when the window holds no complete blob.
SEARCH_WINDOW = 24


def detect_marker(frame: RGBDImage, rgb, min_pixels: int = MIN_PIXELS,
                  tolerance: float = CHROMA_TOLERANCE, near=None, window: int = SEARCH_WINDOW) -> Detection | None:
    """The largest blob of the marker colour ``rgb`` (in [0, 1]) in ``frame``, or ``None``.

    Chromaticity (r, g, b) / (r + g + b) is compared, so shading changes brightness, not the
    match; depth is the blob's median depth.  With ``near`` (the last sighting's ``(u, v)``) the
    ``2 window + 1`` square around it is searched first; a blob found there counts only if it
    touches none of the window's edges inside the image (so it is whole), otherwise the whole
    frame is searched: the answer is the frame's, at a tenth of the pixels.
    """
    height, width = frame.rgb.shape[:2]
    if near is not None and math.isfinite(near[0]) and math.isfinite(near[1]):
        cu, cv = int(round(near[0])), int(round(near[1]))
        u0, u1 = max(0, cu - window), min(width, cu + window + 1)
        v0, v1 = max(0, cv - window), min(height, cv + window + 1)
        if u1 - u0 > 0 and v1 - v0 > 0:
            found = _largest_blob(frame.rgb[v0:v1, u0:u1], rgb, min_pixels, tolerance)
            if found is not None:
                vs, us = found
                whole = not ((u0 > 0 and us.min() == 0) or (u1 < width and us.max() == u1 - u0 - 1)
                             or (v0 > 0 and vs.min() == 0) or (v1 < height and vs.max() == v1 - v0 - 1))
                if whole:
                    return _detection(frame, vs + v0, us + u0)
    found = _largest_blob(frame.rgb, rgb, min_pixels, tolerance)
    return None if found is None else _detection(frame, *found)


def _largest_blob(img: np.ndarray, rgb, min_pixels: int, tolerance: float):
    """Rows and columns of the largest blob of the marker colour in ``img``, or ``None``.

    A pixel matches when it is saturated (max − min of its RGB above :data:`MIN_SATURATION`) and
    its chromaticity is within ``tolerance`` of the marker's.  The saturation test is the cheap
    one (on ``uint8``) and most of the tissue fails it, so the chromaticity is computed only on
    the saturated pixels: the same float32 operations on each of them as on the whole image (a
    test holds it to the former whole-image code), at a fraction of the cost.
    """
    height, width = img.shape[:2]
    # the channels as contiguous planes: numpy's loops on a channel view (a stride of 3 bytes)
    # are not vectorised and cost several times the copy
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] < 3:
        raise ValueError(f"the marker detector takes a uint8 (H, W, 3) RGB image, got {img.dtype} {img.shape}")
    r, g, b = (plane.ravel() for plane in np.moveaxis(img[..., :3], -1, 0).copy())
    # max >= min, so the uint8 difference cannot wrap (the former code took it in int16)
    saturated = np.flatnonzero(np.maximum(np.maximum(r, g), b) - np.minimum(np.minimum(r, g), b) > MIN_SATURATION)
    if len(saturated) < min_pixels:  # the matches are among the saturated pixels
        return None
    ok = _chromaticity_match(r[saturated], g[saturated], b[saturated], rgb, tolerance)
    flat = saturated[ok]
    if len(flat) < min_pixels:
        return None
    match = np.zeros(height * width, dtype=bool)
    match[flat] = True
    match = match.reshape(height, width)
    return _largest_component(match, flat // width, flat % width, min_pixels)


def _chromaticity_match(r, g, b, rgb, tolerance: float):
    """Whether each pixel's chromaticity (r, g, b) / (r + g + b) lies within ``tolerance`` of
    the marker's, written without division: |rgb − c_want · S| < tol · S with S = r + g + b
    (float32, as the detector always computed it)."""
    want = np.asarray(rgb, dtype=np.float32)
    want = want / want.sum()
    total = r.astype(np.float32) + g + b + np.float32(1e-3)
    dr, dg, db = r - want[0] * total, g - want[1] * total, b - want[2] * total
    return dr * dr + dg * dg + db * db < (tolerance * tolerance) * (total * total)


#: 4-connectivity, scipy.ndimage.label's default structure (``generate_binary_structure(2, 1)``),
#: made once: label builds it afresh at every call otherwise (~40 % of that call on a marker's box)
FOUR_CONNECTED = np.array([[False, True, False], [True, True, True], [False, True, False]])
FOUR_CONNECTED.flags.writeable = False


def _largest_component(match: np.ndarray, vs: np.ndarray, us: np.ndarray, min_pixels: int):
    """Rows and columns of the largest 4-connected component of ``match`` (whose pixels, in
    row-major order, are ``vs``, ``us``), or ``None`` if it has fewer than ``min_pixels``."""
    from scipy import ndimage

    # label only the box around the matching pixels
    v0, u0 = int(vs.min()), int(us.min())
    box = match[v0:int(vs.max()) + 1, u0:int(us.max()) + 1]
    labels, n = ndimage.label(box, structure=FOUR_CONNECTED)
    sizes = np.bincount(labels.ravel())[1:]
    best = int(np.argmax(sizes)) + 1
    if sizes[best - 1] < min_pixels:
        return None
    vs, us = np.nonzero(labels == best)
    return vs + v0, us + u0


def _detection(frame: RGBDImage, vs: np.ndarray, us: np.ndarray) -> Detection:
    depth = float(np.median(frame.depth[vs, us]))
    return Detection(float(us.mean()), float(vs.mean()), depth, int(len(vs)), float(frame.timestamp))


def centring_error(u: float, v: float, intrinsics) -> float:
    """Distance of pixel ``(u, v)`` from the image centre, over the half-diagonal."""
    half_diag = 0.5 * math.hypot(intrinsics.width, intrinsics.height)
    return math.hypot(u - intrinsics.cx, v - intrinsics.cy) / half_diag


# ------------------------------------------------------------------------------ motion
def plan_magnet_path(state, goal, limits: MagnetLimits, region):
    """A jerk-limited (ruckig) path of the magnet's ``(x, y)`` from ``state`` = (p, v, a) to rest at ``goal``.

    Per-axis limits are the Cartesian ones over √2, so the speed, acceleration and jerk
    vectors never exceed :class:`MagnetLimits` in magnitude.
    """
    (x0, y0), v0, a0 = (np.asarray(s, dtype=float) for s in state)
    (xlo, xhi), (ylo, yhi) = region
    lo, hi = np.array([xlo, ylo]), np.array([xhi, yhi])
    goal = np.clip(np.asarray(goal, dtype=float), lo, hi)
    r2 = math.sqrt(2.0)
    axes = JointLimits(lower=lo - 0.05, upper=hi + 0.05, max_velocity=np.full(2, limits.max_speed / r2),
                       max_acceleration=np.full(2, limits.max_acceleration / r2),
                       max_jerk=np.full(2, limits.max_jerk / r2))
    v0 = np.clip(v0, -axes.max_velocity, axes.max_velocity)
    a0 = np.clip(a0, -axes.max_acceleration, axes.max_acceleration)
    return plan_joint_motion(np.array([x0, y0]), goal, axes, v_start=v0, a_start=a0)


def check_preset(name: str, presets: Mapping[str, ViewPreset]) -> ViewPreset:
    """The preset called ``name``; a clear error names the ones there are."""
    if not isinstance(name, str) or name not in presets:
        raise ConfigurationError(f"unknown endoscope view {name!r}: choose one of {', '.join(sorted(presets))}")
    preset = presets[name]
    if not (len(preset.xy) == 2 and all(math.isfinite(c) for c in preset.xy) and math.isfinite(preset.fov_deg)):
        raise ConfigurationError(f"endoscope view {name!r} is malformed: {preset}")
    return preset


class _RigSkill(Skill):
    """What both endoscope skills share: loss and fault checks, and planning magnet moves."""

    def __init__(self, rig: CameraRig):
        self.rig = rig
        self.moving_to: np.ndarray | None = None

    def _check_camera(self) -> str:
        limits = self.rig.limits()
        fault = self.rig.fault()
        if fault:
            return f"unreachable magnet pose: {fault}"
        sep = self.rig.separation()
        if sep > limits.lost_separation:
            return (f"camera lost: the Hall sensor reads the magnets {sep * 1000:.0f} mm apart (lost above "
                    f"{limits.lost_separation * 1000:.0f} mm)")
        return ""

    def _move_to(self, goal) -> None:
        goal = np.asarray(goal, dtype=float)
        try:
            path = plan_magnet_path(self.rig.magnet_state(), goal, self.rig.limits(), self.rig.wall_region())
        except MotionError as exc:
            raise UnreachableError(f"no jerk-limited magnet path to {np.round(goal, 3).tolist()} m: {exc}") from None
        self.rig.follow(path)
        self.moving_to = goal

    def _halt(self) -> None:
        p, v, a = self.rig.magnet_state()
        if np.linalg.norm(v) > 1e-6 or np.linalg.norm(a) > 1e-6:
            self._move_to(p)  # to rest from the current state: ruckig brakes smoothly (and may overshoot)

    def cancel(self) -> None:
        """Stop the magnet smoothly where it is (a preempted behaviour calls this)."""
        try:
            self._halt()
        except UnreachableError:
            pass


# ------------------------------------------------------------------------------ follow
@dataclass(frozen=True)
class FollowSettings:
    """How :class:`EndoscopeFollow` keeps the target centred (errors over the half-diagonal).

    dead_zone: start re-centring when the target is farther than this from the centre;
    settle: stop re-centring once it is this close (hysteresis: a calm picture);
    lead: seconds of the target's estimated velocity added to the goal (anticipation; 0 by
    default: on the development seeds 10–13 a lead of 0.25 s or 0.5 s made the median centring
    error larger and the camera move more — the velocity from 10 Hz frames of a camera that
    sticks and slips on the wall is too noisy to extrapolate);
    lost_frames: frames without a detection before the lens widens and the search starts;
    search_fov_deg: the widened field of view; search_radius, search_period: the search spiral
    around the last sighting [m, s]; give_up_s: a search this long without a sighting fails;
    fov_deg: the working field of view; zoom_out_error, zoom_in_error: a target this far from the
    centre, or heading there by the next frame at its image velocity (about to leave the picture,
    e.g. in a quick move the magnet may not match), widens the lens to search_fov_deg until it is
    back within zoom_in_error (as a camera assistant zooms
    out rather than swing the camera); duration_s: follow this long, then SUCCESS (None: until
    preempted).
    memory_s: a follower that starts without its target in view searches first where the camera
    last saw that target's marker (:func:`last_sightings`, also while it followed the other
    target) if that was at most this long ago [s]; it starts with the lens it finds if that is
    wider than fov_deg, and widens at once if its first frame does not show the target.
    look_past: when the target vanishes behind something (the depth at its last pixel nearer
    than the target's surface by occluder_margin [m]: 1 cm, what the in-view scorers count as
    hiding it; 2 cm missed the surgeon's forearm 1-2 cm over a raised tip), move the camera along
    the wall to the nearest position from which the frame's depth shows a clear line to the
    target (:mod:`skills.look_past`) instead of searching, and keep only as much of that
    displacement as the frames show is still needed; sight_radius: how far [m] a clear line
    passes every occluding surface point; max_look_past: how far [m] from the target's vertical
    the camera may go to look past; look_past_s: looking past that has not found the target after
    this long [s] gives way to the search (the give-up time counts from the look's start).
    Chosen on development surgeons 1 and 2 of ``kidney-resection``, where the surgeon's hand and
    forearm hid the instrument from a camera straight above it for seconds at a time while other
    lens positions saw it.
    """

    dead_zone: float = 0.10
    settle: float = 0.03
    lead: float = 0.0
    lost_frames: int = 2
    search_fov_deg: float = 100.0
    search_radius: float = 0.05
    search_period: float = 3.0
    give_up_s: float = 10.0
    fov_deg: float = 70.0
    zoom_out_error: float = 0.6
    zoom_in_error: float = 0.2
    duration_s: float | None = None
    memory_s: float = 30.0
    look_past: bool = True
    occluder_margin: float = 0.01
    sight_radius: float = 0.005
    max_look_past: float = 0.15
    look_past_s: float = 2.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.settle <= self.dead_zone < 1.0):
            raise ConfigurationError(f"need 0 <= settle <= dead_zone < 1, got settle={self.settle}, "
                                     f"dead_zone={self.dead_zone}")
        if self.lost_frames < 1 or not self.give_up_s > 0:
            raise ConfigurationError("lost_frames must be >= 1 and give_up_s > 0")
        if not (self.occluder_margin > 0 and self.sight_radius >= 0 and self.max_look_past > 0):
            raise ConfigurationError("occluder_margin and max_look_past must be > 0, sight_radius >= 0")


#: What each rig's camera last saw of each marker colour: colour -> (time, wall (x, y)).  The
#: camera's own memory, kept across the followers a protocol starts one after another (stage 1
#: follows the hand, stage 2 the tool): without it a follower whose target is out of the picture
#: when it starts spirals around wherever the camera happens to be.
_SIGHTINGS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def last_sightings(rig: CameraRig) -> dict:
    """The sightings of ``rig``'s camera (see :data:`_SIGHTINGS`); an empty dict for a rig that
    cannot be remembered (not weakly referenceable)."""
    try:
        return _SIGHTINGS.setdefault(rig, {})
    except TypeError:
        return {}


class EndoscopeFollow(_RigSkill):
    """Keep the instrument tip (``target="tool"``) or the surgeon's hand (``"hand"``) centred.

    Each new frame: detect the target; inside the dead zone nothing moves; outside it the goal
    is the magnet position that would put the target in the centre (its offset back-projected
    with its depth, plus an optional lead) and ruckig re-plans from the current state.  While the
    Hall sensor reads more than the safe separation the magnet waits for the camera.  A target
    hidden by something nearer is looked past (:mod:`skills.look_past`; ``FollowSettings.look_past``);
    where the camera saw each marker is remembered for the next follower (:func:`last_sightings`).  Without a
    detection for ``lost_frames`` the lens widens and the magnet spirals around the last
    sighting; a sighting narrows the lens again.  RUNNING while following; SUCCESS after
    ``duration_s`` if given; FAILURE with the reason when the camera is lost, the magnet cannot
    reach its goal, or the target stays unseen for ``give_up_s``.
    """

    name = "EndoscopeFollow"

    def __init__(self, rig: CameraRig, target: str, marker_rgb, settings: FollowSettings = FollowSettings(),
                 others=()):
        if target not in TARGETS:
            raise ConfigurationError(f"unknown endoscope target {target!r}: choose one of {', '.join(TARGETS)}")
        super().__init__(rig)
        self.target, self.marker_rgb, self.settings = target, tuple(marker_rgb), settings
        #: the other markers' colours: where the camera sees them is remembered (:func:`last_sightings`)
        self.others = tuple(tuple(c) for c in others)
        self.detection: Detection | None = None
        self.detections: list[tuple[float, Detection | None]] = []
        self.mode = "calm"
        self._last_frame_t = -math.inf
        self._missed = 0
        self._last_seen_xy: np.ndarray | None = None
        self._search_started: float | None = None
        self._started_at = 0.0
        self._previous: tuple[float, np.ndarray] | None = None
        self._last_pixel: tuple[float, float, float] | None = None  # last detection (u, v) and lens fx
        # the last detection (u, v, depth, lens fx) and where the magnet was commanded when its frame was taken
        self._sighting: tuple[float, float, float, float, np.ndarray] | None = None
        #: where the camera is kept relative to the target [m, wall axes]: nonzero after looking past an occluder
        self.bias = np.zeros(2)
        self._looked_in_vain = False

    def start(self) -> None:
        s = self.settings
        self._started_at = self.rig.time()
        self.rig.set_field_of_view(max(s.fov_deg, self.rig.field_of_view()))  # a wider lens stays until found
        seen = last_sightings(self.rig).get(self.marker_rgb)
        if seen is not None and self._started_at - seen[0] <= s.memory_s:
            self._last_seen_xy = np.asarray(seen[1], float).copy()

    # -- the target's world offset from the camera's axis
    def _offset(self, det: Detection, frame: RGBDImage) -> np.ndarray:
        k = frame.intrinsics
        x = (det.u - k.cx) / k.fx * det.depth
        y = (det.v - k.cy) / k.fy * det.depth
        return self.rig.image_axes() @ np.array([x, y])

    def step(self) -> SkillResult:
        problem = self._check_camera()
        if problem:
            return SkillResult.failure(problem)
        s = self.settings
        now = self.rig.time()
        if s.duration_s is not None and now - self._started_at >= s.duration_s:
            self._halt()
            return SkillResult.success(self.detection, f"followed the {self.target} for {s.duration_s:g} s")
        frame = self.rig.frame()
        if frame is None or frame.timestamp <= self._last_frame_t:
            return SkillResult.running(self._why())
        self._last_frame_t = frame.timestamp
        last = self.detection
        det = detect_marker(frame, self.marker_rgb, near=None if last is None else (last.u, last.v))
        self.detection = det
        self.detections.append((frame.timestamp, det))
        self._remember(frame, det, now)
        try:
            if det is None:
                self._on_missed(now, frame)
            else:
                self._on_seen(det, frame, now)
        except UnreachableError as exc:
            return SkillResult.failure(f"unreachable magnet pose: {exc}")
        if self._search_started is not None and now - self._search_started > s.give_up_s:
            self._halt()
            return SkillResult.failure(f"target never found: no {self.target} in view for {s.give_up_s:g} s of search")
        return SkillResult.running(self._why())

    def _why(self) -> str:
        return {"calm": f"{self.target} in the dead zone", "centring": f"centring the {self.target}",
                "waiting": "waiting for the camera to catch up with the magnet",
                "search": f"{self.target} out of view: searching with a wide lens",
                "look-past": f"{self.target} hidden: moving the camera to look past what hides it"}[self.mode]

    def _on_seen(self, det: Detection, frame: RGBDImage, now: float) -> None:
        s = self.settings
        self._missed = 0
        # the offset was seen when the frame was taken: add it to where the magnet was commanded
        # then (from its commanded state now), not to where it is now — the frame is one or more
        # ticks old, and a moving magnet has gone on by its speed times that age
        magnet = self._magnet_when_taken(frame, now)
        offset = self._offset(det, frame)
        err = centring_error(det.u, det.v, frame.intrinsics)
        self._looked_in_vain = False
        if self.mode in ("search", "look-past"):
            self._search_started = None
            self.mode = "centring"
        self._sighting = (det.u, det.v, det.depth, frame.intrinsics.fx, magnet.copy())
        aim_err = err
        if self.bias.any():  # displaced to see past an occluder: keep only what is still needed
            bias_img = np.linalg.solve(self.rig.image_axes(), self.bias)
            target = target_point(frame, (det.u, det.v), det.depth)
            self.bias = self.bias * least_bias_scale(frame, target, bias_img, s.occluder_margin, s.sight_radius)
            # the error from where the displaced camera shows the target, not from the centre
            shift = frame.intrinsics.fx * np.linalg.solve(self.rig.image_axes(), self.bias) / det.depth
            aim_err = centring_error(det.u + shift[0], det.v + shift[1], frame.intrinsics)
        wide = self.rig.field_of_view() > s.fov_deg + 1e-6
        # where the target will be in the next frame if it keeps its image velocity (same lens):
        # a quick move can carry it from well inside to out of the picture between two frames
        ahead = err
        last = self._last_pixel
        if last is not None and last[2] == frame.intrinsics.fx:
            ahead = centring_error(2.0 * det.u - last[0], 2.0 * det.v - last[1], frame.intrinsics)
        self._last_pixel = (det.u, det.v, frame.intrinsics.fx)
        if not wide and max(err, ahead) > s.zoom_out_error:
            self.rig.set_field_of_view(s.search_fov_deg)  # about to leave the picture: zoom out
        elif wide and err < s.zoom_in_error:
            self.rig.set_field_of_view(s.fov_deg)  # back near the centre: the working lens
        here_xy = magnet + offset  # where the target is, relative to the magnet's commanded position
        velocity = np.zeros(2)
        if self._previous is not None and now > self._previous[0]:
            velocity = (here_xy - self._previous[1]) / (now - self._previous[0])
        self._previous = (now, here_xy)
        self._last_seen_xy = here_xy
        if self.rig.separation() > self.rig.limits().safe_separation:
            self.mode = "waiting"
            self._halt()
            return
        if self.mode in ("calm", "waiting"):
            if aim_err <= s.dead_zone:
                self.mode = "calm"
                return
            self.mode = "centring"
        if aim_err <= s.settle:
            self.mode = "calm"
            return
        speed = float(np.linalg.norm(velocity))
        lead = velocity * s.lead if speed < 0.5 else np.zeros(2)
        self._move_to(here_xy + self.bias + lead)

    def _remember(self, frame: RGBDImage, det: Detection | None, now: float) -> None:
        """Note where this frame shows the target and the other markers (on the wall, at the frame's time)."""
        memory = last_sightings(self.rig)
        magnet = None
        for colour, found in [(self.marker_rgb, det)] + [(c, None) for c in self.others]:
            if colour != self.marker_rgb:
                found = detect_marker(frame, colour)
            if found is None:
                continue
            if magnet is None:
                magnet = self._magnet_when_taken(frame, now)
            memory[colour] = (frame.timestamp, magnet + self._offset(found, frame))

    def _magnet_when_taken(self, frame: RGBDImage, now: float) -> np.ndarray:
        """Where the magnet was commanded when ``frame`` was taken (from its commanded state now)."""
        magnet, v, a = self.rig.magnet_state()
        age = max(0.0, now - frame.timestamp)
        return magnet - v * age + 0.5 * a * age * age

    def _look_past(self, frame: RGBDImage, now: float) -> bool:
        """If the target was hidden where it was last seen (not lost off the picture), move the
        camera to the nearest lens position with a clear line to it (:func:`skills.look_past.look_past`);
        False when there is no such evidence, no such position within ``max_look_past``, or looking
        has gone on for ``look_past_s`` (counted from the search's start if one came first)."""
        s = self.settings
        if self._looked_in_vain:
            return False
        if self.mode == "look-past" and now - self._search_started > s.look_past_s:
            self._looked_in_vain = True  # not found that way: search around the last sighting until seen again
            return False
        if self.mode == "look-past" and self.moving_to is not None:
            p, v, _ = self.rig.magnet_state()
            if np.linalg.norm(p - self.moving_to) > 1e-3 or np.linalg.norm(v) > 1e-4:
                return True  # still on its way past the occluder: the goal stands
        u, v, depth, fx, magnet_then = self._sighting
        k = frame.intrinsics
        magnet = self._magnet_when_taken(frame, now)
        # where the target shows now if it stayed put: the lens may have changed, the camera moved
        moved = k.fx * np.linalg.solve(self.rig.image_axes(), magnet - magnet_then) / depth
        pixel = (k.cx + (u - k.cx) * k.fx / fx - moved[0], k.cy + (v - k.cy) * k.fx / fx - moved[1])
        if not occluded(frame, pixel, depth, s.occluder_margin):
            return False
        axes = self.rig.image_axes()
        (xlo, xhi), (ylo, yhi) = self.rig.wall_region()

        def on_the_wall(shifts):
            xy = magnet[None, :] + shifts @ axes.T
            return (xy[:, 0] >= xlo) & (xy[:, 0] <= xhi) & (xy[:, 1] >= ylo) & (xy[:, 1] <= yhi)

        shift = look_past(frame, target_point(frame, pixel, depth), s.occluder_margin, s.sight_radius,
                          s.search_fov_deg, s.max_look_past, allowed=on_the_wall)
        if shift is None:
            return False
        if self.mode != "look-past":
            if self.mode != "search" or self._search_started is None:
                self._search_started = now
            self.mode = "look-past"
            self.rig.set_field_of_view(s.search_fov_deg)  # the target comes back off-centre
        if self.rig.separation() > self.rig.limits().safe_separation:
            self._halt()  # the camera has not caught up: wait for it
            return True
        goal = magnet + axes @ shift
        if self._last_seen_xy is not None:
            self.bias = goal - self._last_seen_xy
        self._move_to(goal)
        return True

    def _on_missed(self, now: float, frame: RGBDImage) -> None:
        s = self.settings
        self._missed += 1
        self._previous = None
        self._last_pixel = None
        if s.look_past and self._sighting is not None and self._look_past(frame, now):
            return
        if self._missed < s.lost_frames and self._sighting is not None:
            return  # a detection may flicker; a target never yet seen is searched for at once
        if self.mode != "search":
            if self.mode != "look-past" or self._search_started is None:
                self._search_started = now
            self.mode = "search"
            self.rig.set_field_of_view(s.search_fov_deg)
            self._halt()
            return
        # a slow spiral around the last sighting (or the magnet's position), growing to search_radius
        centre = self._last_seen_xy if self._last_seen_xy is not None else self.rig.magnet_state()[0]
        t = now - self._search_started
        r = s.search_radius * min(1.0, t / (2.0 * s.search_period))
        angle = 2.0 * math.pi * t / s.search_period
        self._move_to(centre + r * np.array([math.cos(angle), math.sin(angle)]))


# ------------------------------------------------------------------------------ views
class EndoscopeView(_RigSkill):
    """Move the camera to a named view (``"hilum"``, ``"hand-port"``, ``"overview"``) and set its lens.

    SUCCESS once the magnet has arrived and the camera has caught up (the Hall sensor reads
    less than the safe separation); FAILURE if the camera is lost or the pose is unreachable.
    """

    name = "EndoscopeView"

    def __init__(self, rig: CameraRig, preset: str, timeout_s: float = 20.0):
        super().__init__(rig)
        self.preset_name = preset
        self.preset = check_preset(preset, rig.view_presets())
        self.timeout_s = float(timeout_s)
        self._started = 0.0

    def start(self) -> None:
        self._started = self.rig.time()
        (xlo, xhi), (ylo, yhi) = self.rig.wall_region()
        x, y = self.preset.xy
        if not (xlo <= x <= xhi and ylo <= y <= yhi):
            raise UnreachableError(f"unreachable magnet pose: the {self.preset_name} view at ({x:.3f}, {y:.3f}) m "
                                   f"lies outside the magnet's region on the wall {self.rig.wall_region()}")
        self.rig.set_field_of_view(self.preset.fov_deg)
        self._move_to(self.preset.xy)

    def step(self) -> SkillResult:
        problem = self._check_camera()
        if problem:
            return SkillResult.failure(problem)
        p, v, _ = self.rig.magnet_state()
        arrived = np.linalg.norm(p - np.asarray(self.preset.xy)) < 1e-3 and np.linalg.norm(v) < 1e-4
        if arrived and self.rig.separation() <= self.rig.limits().safe_separation:
            return SkillResult.success(self.preset_name, f"showing the {self.preset_name} view")
        if self.rig.time() - self._started > self.timeout_s:
            return SkillResult.failure(f"the {self.preset_name} view was not reached in {self.timeout_s:g} s")
        return SkillResult.running(f"moving to the {self.preset_name} view")
