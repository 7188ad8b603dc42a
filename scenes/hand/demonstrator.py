"""A scripted teacher who stacks the cubes in a requested order in front of the top camera.

Beyond one tower, :meth:`Demonstrator.perform_moves` takes any sequence of placements
``(cube, target)``, the target a cube or a pad (``pad:A``): several towers, built one after the
other or alternately, and cubes put on the desk's marked pads.

For each cube after the first (``order`` lists the stack bottom first, as the cube-stacking
scenario does) the hand performs the four observable therbligs of §5.4:

* TE — reach from where it is to above the cube (open -> reach, sometimes pointing at the
  cube first), then descend, opening into the pre-grasp claw;
* G  — close from pre-grasp to pinch on the cube's sides;
* TL — lift, carry the cube over the cube below it in the stack and lower it (hold);
* R  — open (release) and let go, the cube resting on the one below; then lift away (open).

Shapes change by smooth blends over ``SHAPE_CHANGE_S`` while the hand moves along
minimum-jerk paths, so many frames show a hand between two shapes (transitive frames).
The subject (size, skin tone), the hand's yaw (within ±90°) and the lighting (the light may
be switched on or off mid-demonstration, §5.1) are drawn from the seed; every constant
comes from :mod:`scenes.hand.difficulty`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.demo_file import Demonstration
from scenes.hand import difficulty as D
from scenes.hand.dataset import Subject, hand_orientation, make_subjects, skin_session
from scenes.hand.desk import CUBE_SIZE, DEFAULT_COLOURS, DESK_PADS, Desk, TopCamera
from scenes.hand.hand_model import HandModel
from scenes.hand.shapes import as_joint_dict, blend, shape_angles


@dataclass
class Key:
    """The hand at the end of a segment: grasp point, yaw, shape, and what it holds."""

    grasp_point: np.ndarray
    yaw: float
    shape: str
    duration: float
    therblig: str
    obj: str | None = None
    target: str | None = None
    attach: str | None = None     # cube gripped from the end of this segment on
    detach: bool = False          # the held cube is put down at the end of this segment


def random_layout(seed: int, names=("green", "red", "blue"), spread: float = 0.11,
                  min_gap: float = 0.11) -> dict[str, tuple[float, float, float]]:
    """Cube positions on the desk, at least ``min_gap`` apart, within ``spread`` of the centre."""
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        xy = rng.uniform(-spread, spread, (len(names), 2))
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(names))
        if d.min() >= min_gap:
            return {n: (float(x), float(y), CUBE_SIZE / 2) for n, (x, y) in zip(names, xy)}
    raise RuntimeError("could not place the cubes")  # pragma: no cover


def wide_layout(seed: int, names, pads=DESK_PADS) -> dict[str, tuple[float, float, float]]:
    """Cube positions for more than three cubes or a desk with pads (the wide layout of
    :mod:`scenes.hand.difficulty`): one at a time, apart from the others and from the pads."""
    rng = np.random.default_rng(seed)
    (x0, x1), (y0, y1) = D.WIDE_LAYOUT_X, D.WIDE_LAYOUT_Y
    for _ in range(200):
        placed: list[np.ndarray] = []
        for _name in names:
            for _ in range(2000):
                xy = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
                if all(np.linalg.norm(xy - q) >= D.WIDE_LAYOUT_GAP for q in placed) and \
                        all(np.linalg.norm(xy - np.asarray(q)) >= D.WIDE_LAYOUT_PAD_GAP for q in pads.values()):
                    placed.append(xy)
                    break
            else:
                break
        if len(placed) == len(names):
            return {n: (float(x), float(y), CUBE_SIZE / 2) for n, (x, y) in zip(names, placed)}
    raise RuntimeError("could not place the cubes")  # pragma: no cover


class Demonstrator:
    """Renders cube-stacking demonstrations of one subject on one desk."""

    def __init__(self, desk: Desk, subject: Subject, seed: int = 0, frame_rate: float = D.FRAME_RATE):
        self.desk = desk
        self.subject = subject
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.frame_rate = frame_rate
        self.hand = HandModel(desk.client, subject.appearance())

    # -- geometry helpers -------------------------------------------------------------------
    def _palm_for(self, grasp_point: np.ndarray, yaw: float, angles: np.ndarray) -> np.ndarray:
        """Palm position that puts the shape's grasp point at ``grasp_point``."""
        self.hand.set_joints(as_joint_dict(angles))
        self.hand.set_pose((0.0, 0.0, 1.0), hand_orientation(yaw))
        offset = self.hand.grasp_point() - np.array([0.0, 0.0, 1.0])
        return np.asarray(grasp_point) - offset

    def _yaw_towards(self, point) -> float:
        """The yaw of a hand reaching from the teacher's side (image bottom) to ``point``."""
        cam = self.desk.camera
        shoulder = np.array([cam.centre[0] + 0.10, cam.centre[1] - 0.45])
        d = np.asarray(point[:2]) - shoulder
        noise = np.clip(self.rng.normal(0.0, D.REACH_YAW_NOISE_DEG), -2 * D.REACH_YAW_NOISE_DEG, 2 * D.REACH_YAW_NOISE_DEG)
        yaw = np.arctan2(-d[0], d[1]) + np.radians(noise)
        lim = np.radians(D.ROTATION_RANGE_DEG)
        return float(np.clip(yaw, -lim, lim))

    def _travel(self, a, b) -> float:
        return max(0.5, float(np.linalg.norm(np.asarray(b) - np.asarray(a))) / D.HAND_SPEED)

    # -- the script -----------------------------------------------------------------------
    def script(self, order: list[str]) -> tuple[Key, list[Key]]:
        """The keys of stacking ``order`` (bottom first): each cube onto the one before it."""
        return self.script_moves([(c, below) for below, c in zip(order[:-1], order[1:])])

    def script_moves(self, moves: list[tuple[str, str]]) -> tuple[Key, list[Key]]:
        """The keys of the placements ``moves``: each ``(cube, target)``, target a cube or ``pad:X``."""
        cube = {k: self.desk.cube_position(k) for k in self.desk.cubes}
        cam = self.desk.camera
        start = np.array([cam.centre[0] + self.rng.uniform(-0.06, 0.06), cam.centre[1] - 0.13, 0.16])
        first = Key(start, self._yaw_towards(start + [0, 0.2, 0]), "open", 0.0, "TE")
        keys: list[Key] = []
        here = start
        for c, below in moves:
            pc = cube[c]
            yaw = self._yaw_towards(pc)
            above = pc + [0.0, 0.0, 0.09]
            if self.rng.random() < D.POINT_FIRST_PROB:   # point at the cube first
                mid = 0.5 * (here + above) + [0.0, 0.0, 0.03]
                keys.append(Key(mid, yaw, "point", self._travel(here, mid), "TE", c))
                keys.append(Key(mid, yaw, "point", D.DWELL_S, "TE", c))
                here = mid
            keys.append(Key(above, yaw, "reach", self._travel(here, above), "TE", c))
            grip = pc + [0.0, 0.0, 0.004]
            keys.append(Key(grip, yaw, "pregrasp", D.SHAPE_CHANGE_S + 0.2, "TE", c))
            keys.append(Key(grip, yaw, "pinch", D.SHAPE_CHANGE_S, "G", c))
            keys.append(Key(grip, yaw, "pinch", D.DWELL_S, "G", c, attach=c))
            base = cube[below] if below in cube else self.desk.place_position(below)
            put = base + [0.0, 0.0, CUBE_SIZE + 0.004]
            lift = pc + [0.0, 0.0, 0.10]
            yaw2 = self._yaw_towards(base)
            keys.append(Key(lift, yaw, "hold", 0.6, "TL", c, below))
            over = put + [0.0, 0.0, 0.07]
            keys.append(Key(over, yaw2, "hold", self._travel(lift, over), "TL", c, below))
            keys.append(Key(put, yaw2, "hold", 0.5, "TL", c, below))
            keys.append(Key(put, yaw2, "release", D.SHAPE_CHANGE_S, "R", c, below))
            keys.append(Key(put, yaw2, "release", D.DWELL_S * 0.5, "R", c, below, detach=True))
            away = put + [0.0, -0.02, 0.09]
            keys.append(Key(away, yaw2, "open", 0.6, "TE"))
            here = away
            cube[c] = base + [0.0, 0.0, CUBE_SIZE]
        keys.append(Key(start, first.yaw, "open", self._travel(here, start), "TE"))
        return first, keys

    def perform(self, order: list[str], light_schedule: list[tuple[float, str]] | None = None) -> Demonstration:
        """Render the demonstration of ``order`` (bottom first); returns it with ground truth."""
        unknown = [c for c in order if c not in self.desk.cubes]
        if unknown or len(set(order)) != len(order) or len(order) < 2:
            raise ValueError(f"order must name at least two distinct cubes of {sorted(self.desk.cubes)}, "
                             f"got {order}")
        return self.perform_moves([(c, below) for below, c in zip(order[:-1], order[1:])], light_schedule,
                                  order=list(order))

    def perform_moves(self, moves: list[tuple[str, str]], light_schedule: list[tuple[float, str]] | None = None,
                      order: list | None = None) -> Demonstration:
        """Render the placements ``moves`` (``(cube, target)``, target a cube or ``pad:X``) in turn.

        ``order`` is what the ground truth calls the demonstrated task (default: the moves).
        """
        placed: set[str] = set()
        for c, below in moves:
            if c not in self.desk.cubes or not (below in self.desk.cubes or
                                                (below.startswith("pad:") and below[4:] in self.desk.pads)):
                raise ValueError(f"moves must name cubes of {sorted(self.desk.cubes)} and pads of "
                                 f"{sorted(self.desk.pads)}, got {c} on {below}")
            if below in placed or c == below:
                raise ValueError(f"{c} cannot go on {below}: it is covered or the same cube")
            placed.add(below)
        first, keys = self.script_moves(list(moves))
        total = sum(k.duration for k in keys)
        if light_schedule is None:
            light_schedule = self._light_schedule(total)
        frames, times, truth_shape, truth_therblig, lights = [], [], [], [], []
        prev = first
        prev_angles = shape_angles(first.shape)
        held: str | None = None
        held_offset = None
        t0 = 0.0
        dt = 1.0 / self.frame_rate
        t = 0.0
        for key in keys:
            target_angles = shape_angles(key.shape)
            while t < t0 + key.duration - 1e-9:
                s = (t - t0) / key.duration
                ms = 10 * s**3 - 15 * s**4 + 6 * s**5                       # minimum jerk
                gp = (1 - ms) * prev.grasp_point + ms * key.grasp_point
                yaw = (1 - ms) * prev.yaw + ms * key.yaw
                angles = blend(prev_angles, target_angles, min(1.0, (t - t0) / min(D.SHAPE_CHANGE_S, key.duration)))
                palm = self._palm_for(gp, yaw, angles)
                self.hand.set_joints(as_joint_dict(angles))
                self.hand.set_pose(palm, hand_orientation(yaw))
                if held is not None:
                    self.desk.set_cube(held, self.hand.grasp_point() + held_offset, hand_orientation(yaw))
                light = _light_at(light_schedule, t)
                rgb, _ = self.desk.render(light, self.rng)
                frames.append(rgb)
                times.append(t)
                lights.append(light)
                shape_now = key.shape if (t - t0) >= 0.5 * min(D.SHAPE_CHANGE_S, key.duration) or \
                    prev.shape == key.shape else prev.shape
                truth_shape.append(shape_now)
                truth_therblig.append([key.therblig, key.obj, key.target])
                t += dt
            t0 += key.duration
            if key.attach:
                held = key.attach
                self.hand.set_joints(as_joint_dict(target_angles))
                palm = self._palm_for(key.grasp_point, key.yaw, target_angles)
                self.hand.set_pose(palm, hand_orientation(key.yaw))
                held_offset = self.desk.cube_position(held) - self.hand.grasp_point()
            if key.detach and held is not None:
                below = self.desk.place_position(key.target)
                self.desk.set_cube(held, below + [0.0, 0.0, CUBE_SIZE], hand_orientation(key.yaw))
                held = None
            prev, prev_angles = key, target_angles
        meta = self._metadata(order if order is not None else [list(m) for m in moves], truth_shape,
                              truth_therblig, lights, light_schedule)
        meta["truth"]["moves"] = [list(m) for m in moves]
        if self.desk.pads:
            meta["pads"] = self.desk.pads_px()
        return Demonstration(np.stack(frames), np.array(times), meta)

    def _light_schedule(self, total: float) -> list[tuple[float, str]]:
        first = "on" if self.rng.random() < 0.5 else "off"
        schedule = [(0.0, first)]
        if self.rng.random() < D.DEMO_LIGHT_SWITCH_PROB:
            schedule.append((float(self.rng.uniform(0.25, 0.75) * total), "off" if first == "on" else "on"))
        return schedule

    def _metadata(self, order, shapes, therbligs, lights, schedule) -> dict:
        cam = self.desk.camera
        return dict(
            camera=dict(intrinsics=cam.intrinsics(), world_from_camera=cam.world_from_camera().tolist(),
                        metres_per_pixel=cam.metres_per_pixel()),
            colours={k: list(v) for k, v in self.desk.colours.items()},
            generator=dict(name="scenes.hand.demonstrator", generator_version=D.GENERATOR_VERSION,
                           seed=self.seed, frame_rate=self.frame_rate,
                           subject=dict(name=self.subject.name, scale=self.subject.scale,
                                        skin_rgb=list(self.subject.skin_rgb)),
                           light_schedule=[list(x) for x in schedule]),
            truth=dict(order=list(order), shapes=shapes, therbligs=therbligs, lights=lights),
        )

    def close(self) -> None:
        self.hand.remove()


def _light_at(schedule, t: float) -> str:
    light = schedule[0][1]
    for start, name in schedule:
        if t >= start:
            light = name
    return light


def render_demonstration(order: list[str] | None, seed: int, cube_positions=None, colours=None,
                         subject: Subject | None = None, with_skin_session: bool = True, *,
                         moves: list[tuple[str, str]] | None = None, pads: bool = False) -> Demonstration:
    """One complete demonstration of ``order`` drawn from ``seed`` (layout, subject, lights).

    With ``with_skin_session`` (the default) the teacher first does the §3.1.2 sampling session:
    an open hand over each of the 15 cells under each light, rendered on an empty desk and
    stored as the demonstration's ``calibration`` (a recogniser adapts its skin model to the
    teacher from it).  The demonstration's frames do not depend on it.

    ``moves`` (instead of ``order``) demonstrates any placements, e.g. two towers built
    alternately; ``pads`` marks the desk's pads A, B, C.  More than three cubes, or pads, use the
    wide layout (:func:`wide_layout`) and a camera centred on the desk.
    """
    rng = np.random.default_rng(seed)
    if subject is None:
        size = float(rng.uniform(*D.HAND_SIZE_RANGE))
        subject = make_subjects(1, seed=int(rng.integers(1 << 30)), sizes=(size,))[0]
    names = tuple(colours or DEFAULT_COLOURS)
    wide = len(names) > 3 or pads
    if cube_positions:
        layout = cube_positions
    elif wide:
        layout = wide_layout(int(rng.integers(1 << 30)), names, DESK_PADS if pads else {})
    else:
        layout = random_layout(int(rng.integers(1 << 30)), names=names)
    with Desk(layout, colours, camera=TopCamera(centre=(0.0, 0.0)) if wide else None,
              pads=DESK_PADS if pads else None) as desk:
        demo = Demonstrator(desk, subject, seed=int(rng.integers(1 << 30)))
        demonstration = demo.perform_moves(list(moves)) if moves is not None else demo.perform(list(order))
    if with_skin_session:
        # through the constructor again, so the session's frames are checked against the demonstration's
        demonstration = replace(demonstration,
                              calibration=skin_session(subject, seed=int(rng.integers(1 << 30))))
    return demonstration


__all__ = ["Demonstrator", "render_demonstration", "random_layout", "HAND_SHAPES"]
