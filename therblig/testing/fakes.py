"""Fake robots without physics, for testing skills, behaviours and programs in milliseconds.

Import path: ``therblig.testing.fakes`` (or the names re-exported by ``therblig.testing``).

``FakeWorld`` knows where each cube truly is and what the hand holds; its fake skills take a
fixed number of steps (RUNNING meanwhile) and then change the world as the real skill would.
A test scripts failures per skill and colour: ``world.fail("Grasp", "red", "not held: slipped")``
makes the next G of red fail with that reason (and leave the cube where it was), and disturbances:
``world.knock_when("TransportLoaded", "red", "green", (0.35, -0.2))`` moves green onto the table
there when a TL of red finishes.  Like the real wrist camera, SHP fails when the cube is more than
two cube sizes from where it is looked for.  Scripted outcomes in the domain's words:
``FakeWorld(steps=N)`` (every motion takes N ticks), ``world.slip_first_grasp("red")``,
``world.hide("red")`` (no camera sees it), ``world.place("red", (x, y))``.

Besides the arm: :class:`FakeCamera` (a top-down RGB-D camera that draws the world's cubes, or
nothing, so the real perception runs on it); from their own modules, :class:`FakeMobileBase`
(``mobile.py``: a differential drive that follows velocity profiles exactly, with scripted range
readings) and :func:`sample_stream` (``streams.py``: a sensor stream with a gap).
"""

from __future__ import annotations

from collections import defaultdict, deque
from dataclasses import dataclass, field

import numpy as np

from skills.base import Skill, SkillResult
from skills.errors import ConfigurationError, MotionError
from skills.perception import CUBE_SIZE, CubeEstimate
from skills.robot import CameraIntrinsics, JointLimits, MotionEvent, RGBDImage

from .mobile import FakeMobileBase
from .streams import sample_stream

__all__ = ["FakeWorld", "FakeArm", "FakeGripper", "FakeCamera", "FakeMobileBase", "FakeSkill", "FAKE_SKILLS",
           "sample_stream", "fake_limits", "run", "TABLE_Z", "TICK", "SLIP"]

TABLE_Z = CUBE_SIZE / 2.0  # centre height of a cube standing on the table
TICK = 0.1  # s of robot time per tree tick in run()
SLIP = "not held: slipped"  # the reason a scripted slipping grasp fails with


@dataclass
class FakeGripper:
    max_width: float = 0.085
    contact: bool = False

    def open(self) -> None:
        self.contact = False

    def close(self) -> None:
        pass

    def width(self) -> float:
        return CUBE_SIZE if self.contact else 0.0

    def is_moving(self) -> bool:
        return False

    def finger_contact(self) -> bool:
        return self.contact


def fake_limits(dof: int = 6) -> JointLimits:
    """Joint limits of a generic 6-axis arm (±2π rad, π rad/s, 2π rad/s², 20π rad/s³), so a skill
    under test can plan jerk-limited motions without a robot model."""
    ones = np.ones(dof)
    return JointLimits(-2 * np.pi * ones, 2 * np.pi * ones, np.pi * ones, 2 * np.pi * ones, 20 * np.pi * ones)


@dataclass
class FakeArm:
    """An arm that follows trajectories perfectly, one control step per tree tick (:meth:`step`).

    It implements the observer hook of :class:`skills.robot.Arm` like the simulated arm: a
    ``"start"`` per trajectory, a ``"step"`` per tick with the joint state, an ``"end"`` when the
    trajectory is over or replaced; :meth:`stop` brings it to rest at once (no stop trajectory).
    It has joint limits (:func:`fake_limits`) but no kinematics: a skill that needs inverse
    kinematics is tested in a simulated scene (``cube_world``).
    """

    world: "FakeWorld"
    name: str = "fake"
    joint_names: tuple = ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6")
    limits: JointLimits = field(default_factory=fake_limits)
    gripper: FakeGripper = field(default_factory=FakeGripper)
    cameras: dict = field(default_factory=dict)
    stopped: int = 0
    q: np.ndarray = field(default_factory=lambda: np.zeros(6))
    observers: list = field(default_factory=list)
    trajectory: object = None
    started_at: float = 0.0

    def time(self) -> float:
        return self.world.clock

    def joint_positions(self) -> np.ndarray:
        return self.q.copy()

    def joint_velocities(self) -> np.ndarray:
        if self.is_executing():
            return np.asarray(self.trajectory.at(self.time() - self.started_at)[1], dtype=float)
        return np.zeros_like(self.q)

    def add_observer(self, observer) -> None:
        self.observers.append(observer)

    def remove_observer(self, observer) -> None:
        if observer not in self.observers:
            raise ConfigurationError("remove_observer: that observer was never added (or was removed)")
        self.observers.remove(observer)

    def _tell(self, kind: str, **fields) -> None:
        for observer in list(self.observers):
            observer(MotionEvent(kind, self.time(), **fields))

    def _end(self, preempted: bool) -> None:
        if self.trajectory is not None:
            traj, self.trajectory = self.trajectory, None
            self._tell("end", trajectory=traj, cause="execute", preempted=preempted)

    def is_executing(self) -> bool:
        return self.trajectory is not None and self.time() - self.started_at < float(self.trajectory.duration)

    def execute(self, trajectory) -> None:
        q0 = np.asarray(trajectory.at(0.0)[0], dtype=float)
        if q0.shape != self.q.shape or np.max(np.abs(q0 - self.q)) > 1e-6:
            raise MotionError("trajectory does not start at the fake arm's joint state")
        self._end(preempted=self.is_executing())
        self.trajectory, self.started_at = trajectory, self.time()
        self._tell("start", trajectory=trajectory, cause="execute")

    def step(self) -> None:
        """One control step at the current clock: follow the trajectory, tell the observers."""
        if self.trajectory is not None:
            t = self.time() - self.started_at
            self.q = np.asarray(self.trajectory.at(t)[0], dtype=float)
            if t >= float(self.trajectory.duration):
                self._end(preempted=False)
        self._tell("step", trajectory=self.trajectory, positions=self.joint_positions(),
                   velocities=self.joint_velocities())

    def stop(self) -> None:
        self.stopped += 1
        if self.trajectory is not None:
            self.q = np.asarray(self.trajectory.at(self.time() - self.started_at)[0], dtype=float)
        self._end(preempted=self.is_executing())


class FakeWorld:
    """Cubes at true positions; skills that succeed after ``steps`` polls unless a failure is scripted."""

    def __init__(self, positions: dict[str, tuple[float, float, float]] | None = None, steps: int = 3):
        positions = positions or {"green": (0.30, -0.10, TABLE_Z), "red": (0.30, 0.10, TABLE_Z),
                                  "blue": (0.20, 0.20, TABLE_Z)}
        self.cubes = {c: np.array(p, dtype=float) for c, p in positions.items()}
        self.steps = steps
        self.held: str | None = None
        self.arm = FakeArm(self)
        self.arm.cameras = {"top": FakeCamera(self)}
        self.ticks = 0  # skill polls
        self.clock = 0.0  # robot clock, s: run() advances it by TICK each tree tick
        self.log: list[tuple[str, str]] = []  # (skill, colour) in the order skills were started
        self.cancelled: list[tuple[str, str]] = []
        self._failures: dict[tuple[str, str], deque] = defaultdict(deque)
        self.slides_off: dict[str, int] = defaultdict(int)  # releases after which the cube slides off
        self._knocks: list[tuple[str, str, str, np.ndarray]] = []
        self._falls: list[list] = []  # [when (None: not yet triggered), skill, colour, victim, xy, delay]
        self.knocked: list[tuple[str, str]] = []  # (cube, during which skill) as the knocks happened
        self.hidden: set[str] = set()  # cubes no camera sees (hide())

    def advance(self, dt: float = TICK) -> None:
        """Move the robot clock on by ``dt`` and let the arm take its control step (call between ticks)."""
        self.clock += dt
        for fall in [f for f in self._falls if f[0] is not None and self.clock >= f[0]]:
            self._falls.remove(fall)
            self.cubes[fall[3]] = fall[4].copy()
            self.knocked.append((fall[3], "falling"))
        self.arm.step()

    def fall_after(self, skill: str, colour: str, victim: str, xy: tuple[float, float], delay: float) -> None:
        """``delay`` seconds (robot clock) after ``skill`` of ``colour`` next finishes, ``victim`` falls onto
        the table at ``xy``: a tower left swaying that looks intact for a moment."""
        self._falls.append([None, skill, colour, victim, np.array([xy[0], xy[1], TABLE_Z]), float(delay)])

    def knock_when(self, skill: str, colour: str, victim: str, xy: tuple[float, float]) -> None:
        """When ``skill`` of ``colour`` next finishes, ``victim`` is knocked onto the table at ``xy``."""
        self._knocks.append((skill, colour, victim, np.array([xy[0], xy[1], TABLE_Z])))

    def after(self, skill: str, colour: str) -> None:
        for fall in self._falls:
            if fall[0] is None and (fall[1], fall[2]) == (skill, colour):
                fall[0] = self.clock + fall[5]
        for knock in list(self._knocks):
            if knock[:2] == (skill, colour):
                self._knocks.remove(knock)
                self.cubes[knock[2]] = knock[3].copy()
                self.knocked.append((knock[2], skill))

    def fail(self, skill: str, colour: str, reason: str, times: int = 1) -> None:
        """The next ``times`` runs of ``skill`` on ``colour`` fail with ``reason`` (after their N ticks)."""
        if skill not in FAKE_SKILLS:
            raise ConfigurationError(f"fail: no fake skill {skill!r}; fake skills are {', '.join(FAKE_SKILLS)}")
        for _ in range(times):
            self._failures[(skill, colour)].append(reason)

    def slip_first_grasp(self, colour: str, times: int = 1) -> None:
        """The first ``times`` grasps of ``colour`` slip: G fails with :data:`SLIP`, the cube stays put."""
        self.fail("Grasp", colour, SLIP, times)

    def hide(self, colour: str) -> None:
        """No camera sees ``colour`` from now on: SH/SHP of it fail, :class:`FakeCamera` does not draw it."""
        self._cube(colour)
        self.hidden.add(colour)

    def show(self, colour: str) -> None:
        self.hidden.discard(colour)

    def place(self, colour: str, xy: tuple[float, float]) -> None:
        """Put ``colour`` on the table at ``xy`` (metres), as a person tidying the table would."""
        self._cube(colour)
        self.cubes[colour] = np.array([float(xy[0]), float(xy[1]), TABLE_Z])

    def _cube(self, colour: str) -> np.ndarray:
        if colour not in self.cubes:
            raise ConfigurationError(f"no {colour!r} cube in the fake world; its cubes are {', '.join(self.cubes)}")
        return self.cubes[colour]

    def scripted_failure(self, skill: str, colour: str) -> str | None:
        queue = self._failures.get((skill, colour))
        return queue.popleft() if queue else None

    def estimate(self, colour: str, source: str) -> CubeEstimate:
        return CubeEstimate(colour, self.cubes[colour].copy(), 0.0, source, float(self.ticks))

    def seen(self, colour: str) -> bool:
        return colour in self.cubes and colour not in self.hidden

    def starts(self, skill: str, colour: str | None = None) -> int:
        """How many times ``skill`` was started (on ``colour``, or on any cube)."""
        return sum(1 for s, c in self.log if s == skill and (colour is None or c == colour))

    def stack_order(self) -> list[str]:
        """Bottom-to-top order of the tallest tower, from the true positions."""
        def on(a: str, b: str) -> bool:
            d = self.cubes[a] - self.cubes[b]
            return abs(d[2] - CUBE_SIZE) < 1e-6 and float(np.hypot(d[0], d[1])) < 0.01

        towers = []
        for base in (c for c in self.cubes if abs(self.cubes[c][2] - TABLE_Z) < 1e-6):
            tower = [base]
            while (up := [c for c in self.cubes if on(c, tower[-1])]):
                tower.append(up[0])
            towers.append(tower)
        return max(towers, key=len)

    def factory(self) -> dict:
        return {name: cls for name, cls in FAKE_SKILLS.items()}


class FakeSkill(Skill):
    """Runs ``world.steps`` polls, then ``finish()`` (or a scripted failure)."""

    skill = ""

    def __init__(self, arm: FakeArm, colour: str):
        self.arm, self.world, self.colour = arm, arm.world, colour
        self.polls = 0
        self.started = False
        self.cancelled = False
        self.result: SkillResult | None = None

    def start(self) -> None:
        self.started = True
        self.world.log.append((self.skill, self.colour))
        self.failure = self.world.scripted_failure(self.skill, self.colour)

    def step(self) -> SkillResult:
        if self.result is not None:
            return self.result
        self.polls += 1
        self.world.ticks += 1
        if self.polls < self.world.steps:
            return SkillResult.running("moving")
        self.result = self.on_failure(self.failure) if self.failure else self.finish()
        self.world.after(self.skill, self.colour)
        return self.result

    def cancel(self) -> None:
        self.cancelled = True
        self.world.cancelled.append((self.skill, self.colour))
        self.arm.stop()

    def finish(self) -> SkillResult:
        return SkillResult.success()

    def on_failure(self, reason: str) -> SkillResult:
        return SkillResult.failure(reason)


class FakeSearch(FakeSkill):
    skill = "Search"

    def __init__(self, arm, colour, prior=None):
        super().__init__(arm, colour)
        self.prior = prior

    def finish(self):
        if not self.world.seen(self.colour):
            return SkillResult.failure(f"{self.colour} cube not visible to the top camera (0 pixels)")
        return SkillResult.success(self.world.estimate(self.colour, "top"))


class FakeSearchPrecisely(FakeSkill):
    skill = "SearchPrecisely"

    def __init__(self, arm, colour, estimate, full_view=0.0):
        super().__init__(arm, colour)
        self.given = estimate
        self.full_view = full_view  # kept for tests to read: the fake camera has no pixels to count

    def finish(self):
        if not self.world.seen(self.colour):
            return SkillResult.failure(f"{self.colour} cube not visible to the wrist camera (0 pixels)")
        seen = self.world.estimate(self.colour, "wrist")
        if np.linalg.norm(seen.position[:2] - self.given.position[:2]) > 2 * CUBE_SIZE:
            return SkillResult.failure(f"{self.colour} cube not visible to the wrist camera (0 pixels)")
        return SkillResult.success(seen)


class FakeSearchClear(FakeSkill):
    skill = "SearchClear"

    def __init__(self, arm, colour, park=None):
        super().__init__(arm, colour)
        self.park = park

    def finish(self):
        return SkillResult.success(self.world.estimate(self.colour, "top"))


class FakeTransportEmpty(FakeSkill):
    skill = "TransportEmpty"

    def __init__(self, arm, estimate):
        super().__init__(arm, estimate.colour)

    def finish(self):
        self.arm.gripper.open()
        return SkillResult.success()


class FakeGrasp(FakeSkill):
    skill = "Grasp"

    def __init__(self, arm, estimate):
        super().__init__(arm, estimate.colour)

    def finish(self):
        self.world.held = self.colour
        self.arm.gripper.contact = True
        return SkillResult.success()

    def on_failure(self, reason):
        self.arm.gripper.contact = False
        return SkillResult.failure(reason)


class FakeTransportLoaded(FakeSkill):
    skill = "TransportLoaded"

    def __init__(self, arm, colour, onto):
        super().__init__(arm, colour)
        self.onto = onto

    def on_failure(self, reason):
        # The cube falls to the table a little way off; the hand is empty.
        self.world.cubes[self.colour] = np.array([0.25, 0.0, TABLE_Z])
        self.world.held = None
        self.arm.gripper.contact = False
        return SkillResult.failure(reason)


class FakeRelease(FakeSkill):
    skill = "Release"

    def __init__(self, arm, colour, onto):
        super().__init__(arm, colour)
        self.onto = onto

    def finish(self):
        self.world.cubes[self.colour] = self.onto.position + np.array([0.0, 0.0, CUBE_SIZE])
        if self.world.slides_off[self.colour] > 0:  # R itself succeeds; the cube then slides off
            self.world.slides_off[self.colour] -= 1
            self.world.cubes[self.colour] = np.array([0.35, 0.0, TABLE_Z])
        self.world.held = None
        self.arm.gripper.contact = False
        return SkillResult.success()


class FakePutDown(FakeSkill):
    skill = "PutDown"

    def __init__(self, arm, colour, at):
        super().__init__(arm, colour)
        self.at = at

    def finish(self):
        self.world.cubes[self.colour] = np.array([self.at.position[0], self.at.position[1], TABLE_Z])
        self.world.held = None
        self.arm.gripper.contact = False
        return SkillResult.success()


FAKE_SKILLS = {cls.skill: cls for cls in (FakeSearch, FakeSearchPrecisely, FakeTransportEmpty, FakeGrasp,
                                         FakeTransportLoaded, FakeRelease, FakeSearchClear, FakePutDown)}


#: Colours the fake camera paints cubes in (saturated, so skills.perception classifies them).
PAINT = {"red": (205, 30, 35), "green": (30, 190, 40), "blue": (35, 45, 210)}
TABLE_PAINT = (150, 140, 130)


class FakeCamera:
    """A top-down pinhole RGB-D camera over the fake table: it draws each cube's top face where the
    world says the cube is, and nothing for a hidden cube (``world.hide``).

    Being a :class:`skills.robot.Camera`, it lets the real perception (``skills.perception.locate_cube``)
    and the real search skills run without a renderer.
    """

    def __init__(self, world: FakeWorld, name: str = "top", *, centre: tuple[float, float] = (0.25, 0.0),
                 height: float = 1.0, size: tuple[int, int] = (160, 120), fov_deg: float = 45.0):
        if height <= CUBE_SIZE:
            raise ConfigurationError(f"FakeCamera height must be above the cubes (> {CUBE_SIZE} m), got {height}")
        self.world, self.name, self.height = world, name, float(height)
        w, h = size
        f = (h / 2) / np.tan(np.radians(fov_deg) / 2)
        self.intrinsics = CameraIntrinsics(w, h, f, f, (w - 1) / 2, (h - 1) / 2)
        # camera x along world x, looking straight down (z forward = world -z), y = z × x
        self.world_from_camera = np.eye(4)
        self.world_from_camera[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
        self.world_from_camera[:3, 3] = (centre[0], centre[1], self.height)
        self.captures = 0

    def _pixel(self, point: np.ndarray) -> tuple[float, float, float]:
        cam = self.world_from_camera[:3, :3].T @ (point - self.world_from_camera[:3, 3])
        k = self.intrinsics
        return k.fx * cam[0] / cam[2] + k.cx, k.fy * cam[1] / cam[2] + k.cy, float(cam[2])

    def capture(self) -> RGBDImage:
        k = self.intrinsics
        rgb = np.empty((k.height, k.width, 3), dtype=np.uint8)
        rgb[:] = TABLE_PAINT
        depth = np.full((k.height, k.width), self.height, dtype=np.float32)  # the table top is z = 0
        half = CUBE_SIZE / 2.0
        for colour, centre in sorted(self.world.cubes.items(), key=lambda item: item[1][2]):  # higher cubes on top
            if not self.world.seen(colour):
                continue
            top = centre + np.array([0.0, 0.0, half])
            (u0, v0, z), (u1, v1, _) = self._pixel(top - [half, -half, 0]), self._pixel(top + [half, -half, 0])
            us = slice(max(0, int(np.ceil(min(u0, u1)))), min(k.width, int(np.floor(max(u0, u1))) + 1))
            vs = slice(max(0, int(np.ceil(min(v0, v1)))), min(k.height, int(np.floor(max(v0, v1))) + 1))
            rgb[vs, us] = PAINT.get(colour, (200, 200, 200))  # an unknown colour: unsaturated grey
            depth[vs, us] = z
        self.captures += 1
        return RGBDImage(rgb, depth, k, self.world_from_camera.copy(), self.world.clock)


def run(root, world: FakeWorld, max_ticks: int = 2000):
    """Tick a tree bound to the fake arm until it stops running; return (BehaviourTree, status, ticks)."""
    import py_trees

    from planners.compile import bind

    bt = bind(root, world.arm, skill_factory=world.factory())
    for tick in range(1, max_ticks + 1):
        bt.tick()
        world.advance(TICK)
        if bt.root.status != py_trees.common.Status.RUNNING:
            return bt, bt.root.status, tick
    raise AssertionError(f"tree still running after {max_ticks} ticks")
