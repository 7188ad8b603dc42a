"""Fault injection: physical and sensor faults for the cube-stacking scene, at a time or an event.

A :class:`Fault` is a trigger (when: :class:`AtTime`, :class:`OnEvent`) and an effect (what:
:class:`KnockCube`, :class:`MoveCube`, :class:`RemoveCube`, :class:`SwapCubes`, :class:`TipCube`,
:class:`ZeroGripFriction`, :class:`DropTactileSamples`, :class:`DelayFrames`, :class:`BlankFrames`,
:class:`HoldJoint`).  :class:`WithFaults` wraps any scenario on a
:class:`~scenes.worlds.cube_stacking.CubeStackingWorld` for :mod:`scenes.runner`: it watches the
scene before every tick (the runner's ``before_tick`` hook), fires the faults whose trigger has
come and leaves the rest of the run to the wrapped scenario.  Effects act only through public
hooks: PyBullet's body API on the cubes, the arm's ``links``, its ``cameras`` mapping and its
``gripper`` attribute (wrapped, not patched), and a world step callback for a held joint.

Events (:data:`EVENTS`), watched once per tick from the physics and the arm's public state:

* ``"grasp_closed"``: both gripper pads press on a cube (the tactile contact a skill would read);
* ``"transporting"``: a cube is held and the arm is moving;
* ``"released"``: a cube that was held no longer is.

:class:`LimitMonitor` (an arm observer) counts the physics steps at which the commanded motion or
the measured joint state breaks the robot's position, velocity, acceleration or jerk limits.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pybullet as p

from common.errors import TherbligError
from scenes.runner import Scenario
from skills.errors import ConfigurationError
from skills.robot import MotionEvent, RGBDImage

__all__ = ["Fault", "AtTime", "OnEvent", "EVENTS", "KnockCube", "MoveCube", "RemoveCube", "SwapCubes",
           "TipCube", "ZeroGripFriction", "DropTactileSamples", "DelayFrames", "BlankFrames", "HoldJoint",
           "WithFaults", "LimitMonitor", "Hang", "SceneWatch"]

EVENTS = ("grasp_closed", "transporting", "released")
#: where a removed cube goes: off the table, out of every camera's view, resting on nothing
REMOVED_AT = (3.0, 3.0, -2.0)


class Hang(TherbligError):
    """A run exceeded its wall-clock budget (raised from the tick loop; the runner halts the robot)."""


# -- what the scene is doing ---------------------------------------------------------------------
class SceneWatch:
    """How many times each event of :data:`EVENTS` has begun, read from the scene once per tick."""

    def __init__(self, scene) -> None:
        self.scene = scene
        self.counts = {e: 0 for e in EVENTS}
        self._held = None
        self._transporting = False
        self.start_time = scene.world.time

    def held_cube(self) -> str | None:
        body = getattr(self.scene.arm.gripper, "held_body", lambda: None)()
        return next((c for c, b in self.scene.cubes.items() if b == body), None)

    def update(self) -> None:
        held = self.held_cube()
        if held is not None and self._held is None:
            self.counts["grasp_closed"] += 1
        if held is None and self._held is not None:
            self.counts["released"] += 1
        moving = held is not None and self.scene.arm.is_executing()
        if moving and not self._transporting:
            self.counts["transporting"] += 1
        self._held, self._transporting = held, moving


# -- when --------------------------------------------------------------------------------------
class Trigger(ABC):
    @abstractmethod
    def due(self, watch: SceneWatch) -> bool:
        """True once the fault should fire (asked once per tick until it has fired)."""


@dataclass(frozen=True)
class AtTime(Trigger):
    """At ``seconds`` of simulation after the episode started."""

    seconds: float

    def __post_init__(self):
        if not (math.isfinite(self.seconds) and self.seconds >= 0):
            raise ConfigurationError(f"AtTime needs a finite time >= 0 s, got {self.seconds}")

    def due(self, watch: SceneWatch) -> bool:
        return watch.scene.world.time - watch.start_time >= self.seconds

    def __str__(self) -> str:
        return f"at {self.seconds:g} s"


@dataclass
class OnEvent(Trigger):
    """``delay`` s after the ``nth`` time ``event`` (one of :data:`EVENTS`) begins."""

    event: str
    nth: int = 1
    delay: float = 0.0
    _seen_at: float | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.event not in EVENTS:
            raise ConfigurationError(f"unknown event {self.event!r}; events are {', '.join(EVENTS)}")
        if self.nth < 1 or not (math.isfinite(self.delay) and self.delay >= 0):
            raise ConfigurationError(f"OnEvent needs nth >= 1 and a finite delay >= 0, got {self.nth}, {self.delay}")

    def due(self, watch: SceneWatch) -> bool:
        if self._seen_at is None and watch.counts[self.event] >= self.nth:
            self._seen_at = watch.scene.world.time
        return self._seen_at is not None and watch.scene.world.time - self._seen_at >= self.delay

    def __str__(self) -> str:
        nth = "" if self.nth == 1 else f" #{self.nth}"
        return f"{self.event}{nth}" + (f" +{self.delay:g} s" if self.delay else "")


# -- what --------------------------------------------------------------------------------------
class Effect(ABC):
    """What a fault does to the scene when it fires."""

    @abstractmethod
    def apply(self, scene, watch: SceneWatch) -> None:
        ...


def _body(scene, colour: str) -> int:
    if colour not in scene.cubes:
        raise ConfigurationError(f"unknown cube {colour!r}; the cubes are {', '.join(scene.cubes)}")
    return scene.cubes[colour]


def _colour(scene, colour: str) -> int:
    """The body of cube ``colour``, every cube woken first: a cube pushed by hand must be awake to
    move, and the cubes standing on it to fall (:meth:`CubeStackingWorld.wake_cubes`)."""
    body = _body(scene, colour)
    scene.wake_cubes()
    return body


def _place(scene, colour: str, position, orientation=(0.0, 0.0, 0.0, 1.0)) -> None:
    _body(scene, colour)   # a fault's own message for an unknown cube, before anything moves
    scene.move_cube(colour, position, orientation)   # at rest, every cube woken first


@dataclass(frozen=True)
class KnockCube(Effect):
    """Give a cube a sideways push of ``speed`` m/s along ``bearing`` rad (a hand brushing it)."""

    colour: str
    speed: float = 0.6
    bearing: float = math.pi / 2

    def apply(self, scene, watch):
        v = [self.speed * math.cos(self.bearing), self.speed * math.sin(self.bearing), 0.0]
        body, client = _colour(scene, self.colour), scene.world.client
        p.resetBaseVelocity(body, v, [0.0, 0.0, 0.0], physicsClientId=client)
        # A cube that was asleep is woken, but Bullet still counts it asleep through the next step and
        # clears its velocity there: push it again before the step after, if the push was lost.
        steps = [0]

        def push_again(world):
            steps[0] += 1
            if steps[0] == 2:
                world.remove_step_callback(push_again)
                if not any(p.getBaseVelocity(body, physicsClientId=client)[0][:2]):
                    p.resetBaseVelocity(body, v, [0.0, 0.0, 0.0], physicsClientId=client)

        scene.world.add_step_callback(push_again)


@dataclass(frozen=True)
class MoveCube(Effect):
    """Put a cube down elsewhere on the table (someone moved it): at ``xy``, or ``offset`` from
    where it is now (metres)."""

    colour: str
    xy: tuple[float, float] | None = None
    offset: tuple[float, float] = (0.0, 0.0)

    def apply(self, scene, watch):
        here = scene.cube_pose(self.colour).position[:2]
        xy = np.asarray(self.xy if self.xy is not None else here + np.asarray(self.offset), dtype=float)
        _place(scene, self.colour, (*xy, scene.table_top_z + scene.cube_size / 2))


@dataclass(frozen=True)
class RemoveCube(Effect):
    """Take a cube out of the scene (far off the table, below it, out of every view)."""

    colour: str

    def apply(self, scene, watch):
        _place(scene, self.colour, REMOVED_AT)
        p.changeDynamics(_colour(scene, self.colour), -1, mass=0.0, physicsClientId=scene.world.client)


@dataclass(frozen=True)
class SwapCubes(Effect):
    """Swap two cubes' poses."""

    first: str
    second: str

    def apply(self, scene, watch):
        a, b = scene.cube_pose(self.first), scene.cube_pose(self.second)
        _place(scene, self.first, b.position, b.orientation)
        _place(scene, self.second, a.position, a.orientation)


@dataclass(frozen=True)
class TipCube(Effect):
    """Tip a cube ``angle`` rad onto an edge; it falls onto a side face, a little displaced."""

    colour: str
    angle: float = math.radians(35.0)

    def apply(self, scene, watch):
        pose = scene.cube_pose(self.colour)
        half = scene.cube_size / 2
        lift = half * (math.cos(self.angle) + math.sin(self.angle))  # lowest edge on the table
        orn = p.getQuaternionFromEuler((self.angle, 0.0, 0.0))
        _place(scene, self.colour, (pose.position[0], pose.position[1], scene.table_top_z + lift + 1e-3), orn)


@dataclass(frozen=True)
class ZeroGripFriction(Effect):
    """The finger pads lose their grip (lateral friction 0): a held cube slides out."""

    def apply(self, scene, watch):
        arm = scene.arm
        for link in ("finger_left", "finger_right"):
            p.changeDynamics(arm.body, arm.links[link], lateralFriction=0.0, physicsClientId=scene.world.client)


class FlakyTactile:
    """A gripper whose contact sensor loses a share of its samples (a lost sample reads "no contact")."""

    def __init__(self, gripper, rate: float, seed: int) -> None:
        self._gripper = gripper
        self.rate = float(rate)
        self._rng = np.random.default_rng(seed)
        self.dropped = 0

    def finger_contact(self) -> bool:
        if self._rng.random() < self.rate:
            self.dropped += 1
            return False
        return self._gripper.finger_contact()

    def __getattr__(self, name):
        return getattr(self._gripper, name)


@dataclass(frozen=True)
class DropTactileSamples(Effect):
    """From now on the gripper's contact sensor drops ``rate`` of its samples."""

    rate: float = 0.3
    seed: int = 0

    def __post_init__(self):
        if not 0.0 <= self.rate <= 1.0:
            raise ConfigurationError(f"drop rate must lie in [0, 1], got {self.rate}")

    def apply(self, scene, watch):
        scene.arm.gripper = FlakyTactile(scene.arm.gripper, self.rate, self.seed)


class DropSamples:
    """A sensor stream (``push(t, sample)`` front end) that loses ``rate`` of its samples at random."""

    def __init__(self, front_end, rate: float, seed: int = 0) -> None:
        if not 0.0 <= rate <= 1.0:
            raise ConfigurationError(f"drop rate must lie in [0, 1], got {rate}")
        self._inner, self.rate, self._rng, self.dropped = front_end, float(rate), np.random.default_rng(seed), 0

    def push(self, t, sample):
        if self._rng.random() < self.rate:
            self.dropped += 1
            return []
        return self._inner.push(t, sample)

    def __getattr__(self, name):
        return getattr(self._inner, name)


class _StaleCamera:
    """A camera that hands out the frame it rendered ``frames`` captures ago."""

    def __init__(self, camera, frames: int) -> None:
        self._camera, self.frames, self._queue = camera, int(frames), []
        self.name = camera.name

    def capture(self) -> RGBDImage:
        self._queue.append(self._camera.capture())
        if len(self._queue) > self.frames + 1:
            self._queue.pop(0)
        return self._queue[0]

    def __getattr__(self, name):
        return getattr(self._camera, name)


class _BlankCamera:
    """A camera whose frames are black with no depth return until ``until`` (world time)."""

    def __init__(self, camera, world, until: float) -> None:
        self._camera, self._world, self.until = camera, world, until
        self.name = camera.name

    def capture(self) -> RGBDImage:
        image = self._camera.capture()
        if self._world.time < self.until:
            far = getattr(self._camera, "far", 3.0)
            image = RGBDImage(rgb=np.zeros_like(image.rgb), depth=np.full_like(image.depth, far),
                              intrinsics=image.intrinsics, world_from_camera=image.world_from_camera,
                              timestamp=image.timestamp)
        return image

    def __getattr__(self, name):
        return getattr(self._camera, name)


def _swap_camera(scene, name: str, wrapper) -> None:
    if name not in scene.arm.cameras:
        raise ConfigurationError(f"no camera {name!r}; the cameras are {', '.join(scene.arm.cameras)}")
    scene.arm.cameras[name] = wrapper(scene.arm.cameras[name])


@dataclass(frozen=True)
class DelayFrames(Effect):
    """From now on camera ``camera`` delivers frames ``frames`` captures old."""

    camera: str
    frames: int = 2

    def apply(self, scene, watch):
        _swap_camera(scene, self.camera, lambda c: _StaleCamera(c, self.frames))


@dataclass(frozen=True)
class BlankFrames(Effect):
    """Camera ``camera`` delivers black frames for ``seconds`` of simulation."""

    camera: str
    seconds: float = 3.0

    def apply(self, scene, watch):
        until = scene.world.time + self.seconds
        _swap_camera(scene, self.camera, lambda c: _BlankCamera(c, scene.world, until))


@dataclass(frozen=True)
class HoldJoint(Effect):
    """Joint ``joint`` (0-based) jams where it is for the rest of the run (a brake that engaged).

    The jam is a world step callback registered after the arm's, overriding that joint's drive.
    """

    joint: int = 0
    torque: float = 1e4

    def apply(self, scene, watch):
        arm = scene.arm
        if not 0 <= self.joint < arm.limits.dof:
            raise ConfigurationError(f"{arm.name} has joints 0..{arm.limits.dof - 1}, not {self.joint}")
        index = arm.joint_indices[self.joint]
        held = float(arm.joint_positions()[self.joint])

        def jam(world):
            p.setJointMotorControl2(arm.body, index, p.POSITION_CONTROL, targetPosition=held, targetVelocity=0.0,
                                    force=self.torque, physicsClientId=world.client)

        scene.world.add_step_callback(jam)


@dataclass
class Fault:
    """A named fault: ``effect`` fires once, when ``trigger`` comes (checked before every tick)."""

    name: str
    trigger: Trigger
    effect: Effect
    fired_at: float | None = None

    def __str__(self) -> str:
        return f"{self.name} ({type(self.effect).__name__}, {self.trigger})"


# -- joint limits at every physics step ---------------------------------------------------------
class LimitMonitor:
    """Counts physics steps at which a joint leaves the robot's limits (an arm observer).

    Commanded: position, velocity, acceleration and jerk of the trajectory being followed, at the
    step's time, against the limits (relative slack ``slack``).  Measured: position (``q_slack``
    rad) and velocity (``measured_slack`` relative) of the physics joint state, which tracking and
    contacts may push a little past what was commanded.
    """

    def __init__(self, arm, slack: float = 1e-6, q_slack: float = 0.01, measured_slack: float = 0.10) -> None:
        self.limits = arm.limits
        self.slack, self.q_slack, self.measured_slack = slack, q_slack, measured_slack
        self.violations = {"position": 0, "velocity": 0, "acceleration": 0, "jerk": 0}
        self.steps = 0
        self._start = None
        arm.add_observer(self)

    def __call__(self, event: MotionEvent) -> None:
        if event.kind == "start":
            self._start = event.time
        if event.kind != "step":
            return
        self.steps += 1
        lim, k = self.limits, 1.0 + self.slack
        bad = set()
        q, qd = np.asarray(event.positions), np.asarray(event.velocities)
        if np.any(q < lim.lower - self.q_slack) or np.any(q > lim.upper + self.q_slack):
            bad.add("position")
        if np.any(np.abs(qd) > lim.max_velocity * (1.0 + self.measured_slack)):
            bad.add("velocity")
        traj = event.trajectory
        if traj is not None and self._start is not None:
            t = event.time - self._start
            cq, cqd, cqdd = (np.asarray(x, dtype=float) for x in traj.at(t))
            if np.any(cq < lim.lower - 1e-9) or np.any(cq > lim.upper + 1e-9):
                bad.add("position")
            if np.any(np.abs(cqd) > lim.max_velocity * k):
                bad.add("velocity")
            if np.any(np.abs(cqdd) > lim.max_acceleration * k):
                bad.add("acceleration")
            if hasattr(traj, "jerk_at") and np.any(np.abs(traj.jerk_at(t)) > lim.max_jerk * k):
                bad.add("jerk")
        for kind in bad:
            self.violations[kind] += 1

    @property
    def total(self) -> int:
        return sum(self.violations.values())


# -- the wrapper scenario -----------------------------------------------------------------------
class WithFaults(Scenario):
    """``inner`` with ``faults`` fired when due, joint limits watched and a wall-clock budget.

    Everything else (world, tree, deadline, judge, artefacts) is the wrapped scenario's.  After
    the run, :attr:`watch`, :attr:`monitor` and each fault's ``fired_at`` say what happened, and
    :attr:`truth` holds :func:`ground_truth_stack`'s verdict taken while the scene still stood.
    """

    def __init__(self, inner: Scenario, faults: Sequence[Fault], *, wall_budget_s: float = math.inf) -> None:
        self.inner = inner
        self.faults = list(faults)
        self.wall_budget_s = float(wall_budget_s)
        self.tick_period = inner.tick_period
        self.finish_on_completion = inner.finish_on_completion
        self.watch: SceneWatch | None = None
        self.monitor: LimitMonitor | None = None
        self.truth: dict | None = None
        self._wall0 = None

    def build(self):
        return self.inner.build()

    def world(self, scene):
        return self.inner.world(scene)

    def bind(self, scene):
        self.watch = SceneWatch(scene)
        self.monitor = LimitMonitor(scene.arm)
        self._wall0 = time.perf_counter()
        return self.inner.bind(scene)

    def deadline(self, scene):
        return self.inner.deadline(scene)

    def before_tick(self, scene):
        if time.perf_counter() - self._wall0 > self.wall_budget_s:
            raise Hang(f"wall-clock budget of {self.wall_budget_s:g} s exceeded")
        self.watch.update()
        for fault in self.faults:
            if fault.fired_at is None and fault.trigger.due(self.watch):
                fault.effect.apply(scene, self.watch)
                fault.fired_at = scene.world.time
        self.inner.before_tick(scene)

    def halt(self, scene):
        self.inner.halt(scene)

    def settle(self, scene):
        self.inner.settle(scene)

    def judge(self, scene, episode):
        result = self.inner.judge(scene, episode)
        self.truth = ground_truth_stack(scene, getattr(self.inner, "order", []))
        return result

    def write_artefacts(self, scene, result, out):
        return self.inner.write_artefacts(scene, result, out)


# -- the physics' own verdict ---------------------------------------------------------------------
#: ground truth tolerances: each cube one cube above the one below (±4 mm), centres within 1 cm,
#: a face flat (an axis within 10° of vertical) and the whole stack at rest (< 2 cm/s) and still
#: standing after a further second of physics
TRUTH_HEIGHT_M, TRUTH_ALIGN_M, TRUTH_TILT_DEG, TRUTH_SPEED = 0.004, 0.01, 10.0, 0.02
TRUTH_HOLD_S = 1.0


def ground_truth_stack(scene, order: Sequence[str]) -> dict:
    """Is ``order`` standing, bottom to top, by the physics alone?  ``{"stacked": bool, "why": str}``.

    Independent of the scenario's judge: reads every cube's pose and velocity from PyBullet,
    then runs a further :data:`TRUTH_HOLD_S` of physics (the robot is halted) and reads again.
    """
    def check() -> str:
        client = scene.world.client
        below = None
        for level, colour in enumerate(order):
            pos, orn = p.getBasePositionAndOrientation(scene.cubes[colour], physicsClientId=client)
            vel, _ = p.getBaseVelocity(scene.cubes[colour], physicsClientId=client)
            pos = np.asarray(pos)
            want_z = scene.table_top_z + scene.cube_size * (level + 0.5)
            if abs(pos[2] - want_z) > TRUTH_HEIGHT_M:
                return f"{colour} centre at z {pos[2]:.3f} m, level {level} is at {want_z:.3f} m"
            if below is not None and np.linalg.norm(pos[:2] - below[:2]) > TRUTH_ALIGN_M:
                return f"{colour} is {np.linalg.norm(pos[:2] - below[:2]) * 1000:.0f} mm off the cube below"
            axes = np.abs(np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)[2])
            if math.degrees(math.acos(min(1.0, axes.max()))) > TRUTH_TILT_DEG:
                return f"{colour} is tilted"
            if np.linalg.norm(vel) > TRUTH_SPEED:
                return f"{colour} is still moving"
            below = pos
        return ""

    if len(order) < 1:
        return {"stacked": False, "why": "no order to check"}
    why = check()
    if not why:
        scene.world.run_for(TRUTH_HOLD_S)
        why = check()
        if why:
            why = f"after {TRUTH_HOLD_S:g} s more: {why}"
    return {"stacked": not why, "why": why}
