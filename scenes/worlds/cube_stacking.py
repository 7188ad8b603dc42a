"""The cube-stacking desk of seed 004 §5.4: an arm (a UR3) on a table, coloured cubes, two cameras.

The world holds two to six cubes (three by default: green, red, blue) of the colours of
:data:`skills.workcell.CUBE_COLOURS`, and optionally the marked pads A, B, C of
:data:`skills.workcell.PADS` (dark tape squares on the table a program can name: ``pad:A``).

The table top is the plane ``z = 0`` and the arm's base (DH frame 0) sits at the world origin.
Cubes are scattered from a seed over an annulus in front of the arm (``+x`` half-plane), far
enough apart to grasp each one and well inside the reach, so that any of them can carry a
three-cube stack.  A fixed camera looks straight down on the workspace (search, SH); the
arm's eye-in-hand camera ``wrist`` rides on its flange (search precisely, SHP).  The arm is any
robot of :data:`scenes.robots.ROBOTS` with a gripper and a ``wrist`` camera; its home pose, IK
branch and camera mount come from its robot file.  Grasping is physical: friction
between pads and cube, never a constraint.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np
import pybullet as p

from scenes.robots import DEFAULT_ARM, get_robot
from scenes.sim.arm import PyBulletArm
from scenes.sim.camera import PyBulletCamera, look_at
from scenes.sim.world import World
from skills.errors import ConfigurationError, UnreachableError
from common.files import atomic_output
from skills.perception import CUBE_SIZE as PERCEPTION_CUBE_SIZE
from skills.robot import Pose
from skills.workcell import CUBE_COLOURS, MAX_CUBES, PAD_RGB, PAD_SIZE, PADS

__all__ = ["CubeStackingWorld", "CUBE_SIZE", "COLOURS", "ALL_COLOURS", "MAX_CUBES", "DEFAULT_CUBES",
           "PADS", "max_tower_height"]

# --- scene figures (one place) ---------------------------------------------------------------
CUBE_SIZE = PERCEPTION_CUBE_SIZE  # m, edge of each cube: the size the skills expect
CUBE_MASS = 0.1  # kg
CUBE_FRICTION = 1.0  # lateral friction; PyBullet multiplies the two bodies' coefficients
TABLE_FRICTION = 0.6
#: Every cube colour the bench knows (skills/workcell.py: rendering and detection in one place).
ALL_COLOURS: dict[str, tuple[float, float, float]] = dict(CUBE_COLOURS)
DEFAULT_CUBES = 3
#: The cubes of the default world (the first three colours: green, red, blue).
COLOURS: dict[str, tuple[float, float, float]] = dict(list(CUBE_COLOURS.items())[:DEFAULT_CUBES])
TABLE_RGB = (0.82, 0.80, 0.76)
#: The table: centre of its top face (x, y) and half extents (x, y, thickness/2) [m].
TABLE_CENTRE_XY = (0.20, 0.0)
TABLE_HALF_EXTENTS = (0.55, 0.70, 0.025)
#: Where a cube may be put by hand (``place_cube``): the table top less a 3 cm margin, (min, max).
TABLE_XY_RANGE = ((TABLE_CENTRE_XY[0] - TABLE_HALF_EXTENTS[0] + 0.03, TABLE_CENTRE_XY[1] - TABLE_HALF_EXTENTS[1] + 0.03),
                  (TABLE_CENTRE_XY[0] + TABLE_HALF_EXTENTS[0] - 0.03, TABLE_CENTRE_XY[1] + TABLE_HALF_EXTENTS[1] - 0.03))
#: Where cubes are placed: radius [m] from the base axis, bearing [rad] from +x, spacing [m].
PLACEMENT_RADIUS = (0.20, 0.36)
PLACEMENT_BEARING = (-math.radians(60.0), math.radians(60.0))
MIN_CUBE_DISTANCE = 0.12
#: With more than three cubes, or with the pads, the cubes spread over a wider sector (the narrow
#: one cannot hold them apart) and stay closer to the base (the UR3 builds a six-cube tower from
#: above only within about 0.28 m of its base axis; nearer than 0.20 m, or behind it, its links
#: sweep the cubes away); three cubes without pads keep the original layout of every seed.
WIDE_PLACEMENT_RADIUS = (0.20, 0.28)
WIDE_PLACEMENT_BEARING = (-math.radians(90.0), math.radians(90.0))
WIDE_MIN_CUBE_DISTANCE = 0.10
#: A cube is sampled at least this far from a pad's centre (a pad's half diagonal plus a cube).
PAD_CLEARANCE = 0.09
#: The fixed top camera: position, the point it looks at, image size and vertical field of view.
TOP_CAMERA_EYE = (0.22, 0.0, 0.95)
TOP_CAMERA_TARGET = (0.22, 0.0, 0.0)
TOP_CAMERA_SIZE = (200, 200)
TOP_CAMERA_FOV_DEG = 50.0
#: Viewpoint of :meth:`CubeStackingWorld.snapshot_png`.
SNAPSHOT_EYE = (0.95, -0.75, 0.70)
SNAPSHOT_TARGET = (0.15, 0.0, 0.08)
SNAPSHOT_SIZE = (480, 360)
#: Contact solver: more iterations keep the friction grasp from creeping.  Tried for speed at
#: issue 15's stop 16 and not kept (README "Tasks", stop 16): 40, 50 and 60 iterations each fail
#: a development run that 80 builds (6 one seed 11: a cube set 1.5 cm off, or lost from view
#: before its grasp); a 1/120 s step (``World``'s) failed 7 of 7 development runs; PyBullet's
#: solver residual threshold at 1e-5 (its default 1e-7) keeps a standing tower jittering above
#: :data:`CUBE_SLEEP_THRESHOLD`, so it never sleeps (``tests/test_resting_cubes.py`` fails); of
#: the MLCP solvers PGS misses a grasp and Dantzig was not cheaper.  A sleep timeout of 0.25 s and
#: a contact breaking threshold of 0.01 m built every run tried but gained nothing beyond the
#: run-to-run spread of the timing.
SOLVER_ITERATIONS = 80
#: A cube at rest goes to sleep (Bullet's deactivation): once it has moved slower than this for
#: :data:`CUBE_SLEEP_TIMEOUT` (Bullet's own timeout is 2 s), it and every cube it touches (one island) leave the solver until
#: something active comes near (an AABB overlap merges the islands and wakes it: the hand, a held
#: or falling cube).  A standing tower's contacts never converge, so the solver spends its
#: SOLVER_ITERATIONS on them every step (issue 15, stop 13: six cubes standing as one tower 484 us
#: a step, the same six on the table 117 us); asleep, a resting tower costs about what cubes on the
#: table do (README "Tasks", stop 14's table: six cubes on the table 84 -> 35 us a step, one tower
#: 284 -> 33 us, awake -> asleep).  The figure is Bullet's "motion", the sum of the
#: squared linear [m/s] and angular [rad/s] velocities: 1e-5 is about 3 mm/s, where a resting
#: tower's jitter is below 1 mm/s, and a cube that slides, tips or is pushed moves faster.
#: ``None`` keeps every cube awake (the simulation before issue 15's stop 14).
CUBE_SLEEP_THRESHOLD: float | None = 1e-5
#: A cube whose motion has stayed below :data:`CUBE_SLEEP_THRESHOLD` for this long [s] is put to
#: sleep by the world (``ACTIVATION_STATE_SLEEP``) instead of waiting out Bullet's own 2 s timeout,
#: which PyBullet does not expose.  The rule is Bullet's (same motion measure, same threshold, the
#: same island logic: a cube touching anything awake, as the arm or a held cube, is still solved
#: and sleeps only once its island does); only the wait is shorter.  Why: every cube placed
#: disturbs the tower it lands on, and the whole tower was then solved for 2 s more at full solver
#: iterations (issue 15, stop 15: on 6 one seed 11, a development seed, the steps with every cube
#: awake and none held were 2687 of 12448, 461 us each, 29 % of the run's physics; with 0.5 s, 1427
#: steps).  0.5 s is a quarter of Bullet's default, not fitted to any run (a six-cube tower set
#: down at once, the test's, rests after about 0.28 s and sleeps at 0.78 s).  ``None`` keeps
#: Bullet's 2 s.
CUBE_SLEEP_TIMEOUT: float | None = 0.5
#: How often [physics steps] the world reads the cubes' motion for :data:`CUBE_SLEEP_TIMEOUT`: every
#: fourth step of 1/240 s, the behaviour trees' 60 Hz tick (reading six cubes every step cost
#: about 20 us a step, a tenth of what the sleeping saves).
CUBE_SLEEP_CHECK_STEPS = 4


class CubeStackingWorld:
    """A seeded cube-stacking scene (``with CubeStackingWorld(3) as scene: …``).

    Attributes: ``world``, ``arm`` (a :class:`~scenes.sim.arm.PyBulletArm` whose ``cameras``
    are ``top`` and ``wrist``), ``cubes`` (colour → body id), ``cube_size``, ``colours``
    (colour → RGB), ``table`` (body id; its top is the plane ``table_top_z = 0``),
    ``top_camera``, ``wrist_camera``, ``home_q`` (start configuration, a good IK seed: the
    robot's home), ``robot`` (its :class:`~scenes.robots.model.ArmModel`).  ``robot`` names the
    arm (default ``"ur3"``); it starts at its home pose and keeps to its IK branch above the table.
    """

    def __init__(self, seed: int, gui: bool = False,
                 cube_at: Mapping[str, Sequence[float]] | None = None, robot: str = DEFAULT_ARM,
                 cubes: int | Sequence[str] = DEFAULT_CUBES, pads: bool = False):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ConfigurationError(f"seed must be an integer, got {seed!r}")
        seed = int(seed)
        if seed < 0:
            raise ConfigurationError(f"seed must be non-negative, got {seed}")
        self.seed = seed
        self.robot = get_robot(robot, kind="arm")
        if self.robot.gripper is None or "wrist" not in {m.name for m in self.robot.cameras}:
            raise ConfigurationError(f"cube stacking needs an arm with a gripper and a 'wrist' camera; "
                                     f"{self.robot.label} has {'a' if self.robot.gripper else 'no'} gripper and "
                                     f"cameras {[m.name for m in self.robot.cameras]}")
        self.cube_size = CUBE_SIZE
        self.table_top_z = 0.0
        self.colours = _choose_colours(cubes)
        self.pads = dict(PADS) if pads else {}
        self.home_q = self.robot.home_q()
        self._cube_at = {}
        for colour, xy in (cube_at or {}).items():
            if colour not in self.colours:
                raise ConfigurationError(f"unknown colour {colour!r}; valid colours are {', '.join(self.colours)}")
            xy = np.asarray(xy, dtype=float).reshape(-1)
            if xy.shape != (2,) or not np.all(np.isfinite(xy)):
                raise ConfigurationError(f"{colour} cube position must be two finite numbers (x, y) in metres")
            self._cube_at[colour] = xy
        self.world = World(gui=gui)
        try:
            self._build()
        except BaseException:
            self.world.close()
            raise

    @property
    def wide(self) -> bool:
        """Whether the cubes spread over the wide sector (more than three cubes, or pads)."""
        return len(self.colours) > DEFAULT_CUBES or bool(self.pads)

    def _build(self) -> None:
        client = self.world.client
        p.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS, physicsClientId=client)
        half = TABLE_HALF_EXTENTS
        self.table = p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client),
            baseVisualShapeIndex=p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(*TABLE_RGB, 1.0),
                                                     physicsClientId=client),
            basePosition=(*TABLE_CENTRE_XY, -half[2]), physicsClientId=client)
        p.changeDynamics(self.table, -1, lateralFriction=TABLE_FRICTION, physicsClientId=client)
        self.arm = PyBulletArm(self.world, self.robot, initial_positions=self.home_q,
                               ik_branch=self.robot.ik_branch(floor_z=self.table_top_z))
        # the base column stands on the table: its capsule may touch the top, never push on it
        for link in (-1, self.arm.links["link_1"]):
            p.setCollisionFilterPair(self.table, self.arm.body, -1, link, 0, physicsClientId=client)
        self.top_camera = PyBulletCamera(
            self.world, "top", *TOP_CAMERA_SIZE, fov_deg=TOP_CAMERA_FOV_DEG, near=0.3, far=2.0,
            world_from_camera=look_at(TOP_CAMERA_EYE, TOP_CAMERA_TARGET, up=(1.0, 0.0, 0.0)))
        # eye-in-hand: the arm built it from its robot file's mount
        self.wrist_camera = self.arm.cameras["wrist"]
        self.arm.cameras = {"top": self.top_camera, **self.arm.cameras}
        self.pad_bodies: dict[str, int] = {}
        for letter, (x, y) in self.pads.items():
            # a visual-only square 1 mm high: the cubes stand on the table through it
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=[PAD_SIZE / 2, PAD_SIZE / 2, 0.0005],
                                         rgbaColor=(*PAD_RGB, 1.0), physicsClientId=client)
            self.pad_bodies[letter] = p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=visual,
                                                        basePosition=(x, y, 0.0005), physicsClientId=client)
        self.cubes: dict[str, int] = {}
        rng = np.random.default_rng(self.seed)
        # Cubes put by hand first (checked: on the table, in view, reachable, apart), then the
        # others at random spots that keep clear of them.
        positions: list[np.ndarray] = []
        for colour, xy in self._cube_at.items():
            self._check_spot(colour, xy, positions)
            positions.append(xy)
        chosen = dict(self._cube_at)
        given = list(positions)
        for attempt in range(20):  # a random layout can jam (no room left for the last cube): draw it again
            try:
                for colour in self.colours:
                    if colour not in chosen:
                        chosen[colour] = self._sample_position(rng, positions, self.wide,
                                                               [np.array(xy) for xy in self.pads.values()])
                        positions.append(chosen[colour])
                break
            except ConfigurationError:
                if attempt == 19:
                    raise
                chosen, positions = dict(self._cube_at), list(given)
        half_cube = CUBE_SIZE / 2.0
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[half_cube] * 3, physicsClientId=client)
        # the sleep settings this world is built with (a module value changed later does not reach it)
        self._sleep_threshold, self._sleep_timeout = CUBE_SLEEP_THRESHOLD, CUBE_SLEEP_TIMEOUT
        for colour, rgb in self.colours.items():
            xy = chosen[colour]
            yaw = 0.0 if colour in self._cube_at else rng.uniform(-math.pi / 4, math.pi / 4)
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=[half_cube] * 3, rgbaColor=(*rgb, 1.0),
                                         physicsClientId=client)
            body = p.createMultiBody(baseMass=CUBE_MASS, baseCollisionShapeIndex=shape,
                                     baseVisualShapeIndex=visual, basePosition=(xy[0], xy[1], half_cube),
                                     baseOrientation=p.getQuaternionFromEuler((0.0, 0.0, yaw)),
                                     physicsClientId=client)
            p.changeDynamics(body, -1, lateralFriction=CUBE_FRICTION, spinningFriction=0.001,
                             rollingFriction=0.0, restitution=0.0, frictionAnchor=False, physicsClientId=client)
            if self._sleep_threshold is not None:
                p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                                 sleepThreshold=self._sleep_threshold, physicsClientId=client)
            self.cubes[colour] = body
        if self._sleep_threshold is not None and self._sleep_timeout is not None:
            self._resting_s = {body: 0.0 for body in self.cubes.values()}
            self.world.add_step_callback(self._put_resting_cubes_to_sleep)

    def _put_resting_cubes_to_sleep(self, world: World) -> None:
        """Every ``CUBE_SLEEP_CHECK_STEPS`` steps: a cube read slower than the threshold for ``CUBE_SLEEP_TIMEOUT`` goes to sleep.

        The state read is the one the last step left (the step callbacks run before each step); a
        cube read faster at any check starts its wait again.  A
        sleeping cube reads exactly zero velocity and keeps no timer.  Putting a cube to sleep in an
        island with something awake (the hand, a cube still moving) is what Bullet's own timer
        does: the cube stays in the solver until its whole island rests, and wakes when its motion
        rises above the threshold again.
        """
        if world.steps % CUBE_SLEEP_CHECK_STEPS:
            return
        client, dt = world.client, world.timestep * CUBE_SLEEP_CHECK_STEPS
        threshold, timeout = self._sleep_threshold, self._sleep_timeout
        resting = self._resting_s
        for body, rested in resting.items():
            (vx, vy, vz), (wx, wy, wz) = p.getBaseVelocity(body, physicsClientId=client)
            motion = vx * vx + vy * vy + vz * vz + wx * wx + wy * wy + wz * wz
            if motion == 0.0 or motion >= threshold:
                resting[body] = 0.0
                continue
            rested += dt
            if rested >= timeout:
                p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_SLEEP, physicsClientId=client)
                rested = 0.0
            resting[body] = rested

    @staticmethod
    def _sample_position(rng: np.random.Generator, taken: list[np.ndarray], wide: bool = False,
                         pads: Sequence[np.ndarray] = ()) -> np.ndarray:
        (r0, r1), sector, gap = ((WIDE_PLACEMENT_RADIUS, WIDE_PLACEMENT_BEARING, WIDE_MIN_CUBE_DISTANCE) if wide
                                 else (PLACEMENT_RADIUS, PLACEMENT_BEARING, MIN_CUBE_DISTANCE))
        for _ in range(10_000):
            r = math.sqrt(rng.uniform(r0 * r0, r1 * r1))  # uniform over the annulus' area
            bearing = rng.uniform(*sector)
            xy = np.array([r * math.cos(bearing), r * math.sin(bearing)])
            if all(np.linalg.norm(xy - other) >= gap for other in taken) and \
                    all(np.linalg.norm(xy - pad) >= PAD_CLEARANCE for pad in pads):
                return xy
        raise ConfigurationError("could not place the cubes apart; widen PLACEMENT_RADIUS")  # pragma: no cover


    # -- arranging the scene -----------------------------------------------------------------
    def _check_spot(self, colour: str, xy: np.ndarray, taken: Sequence[np.ndarray]) -> None:
        """Refuse a hand-placed cube spot the task could not use; nothing has moved yet.

        :class:`ConfigurationError` when the spot is off the table, outside the top camera's view
        or too close to another hand-placed cube; :class:`~skills.errors.UnreachableError` when
        the arm cannot grasp a cube there from above, or stack two more on it.
        """
        where = f"({xy[0]:.2f}, {xy[1]:.2f}) m"
        lo, hi = TABLE_XY_RANGE
        if not (lo[0] <= xy[0] <= hi[0] and lo[1] <= xy[1] <= hi[1]):
            raise ConfigurationError(f"{colour} cube at {where} is off the table")
        half = CUBE_SIZE / 2.0
        corners = np.array([[xy[0] + dx, xy[1] + dy, CUBE_SIZE] for dx in (-half, half) for dy in (-half, half)])
        uv = self.top_camera.project(corners)
        k = self.top_camera.intrinsics
        if not (np.all(uv >= 0) and np.all(uv[:, 0] <= k.width - 1) and np.all(uv[:, 1] <= k.height - 1)):
            raise ConfigurationError(f"{colour} cube at {where} is outside the top camera's view")
        for letter, pad in self.pads.items():
            if np.linalg.norm(np.asarray(pad) - xy) < PAD_CLEARANCE:
                raise ConfigurationError(
                    f"{colour} cube at {where} is closer than {PAD_CLEARANCE * 100:.0f} cm to pad {letter}")
        for other in taken:
            if np.linalg.norm(other - xy) < MIN_CUBE_DISTANCE:
                raise ConfigurationError(
                    f"{colour} cube at {where} is closer than {MIN_CUBE_DISTANCE * 100:.0f} cm to another cube")
        down = np.array([1.0, 0.0, 0.0, 0.0])  # tool pointing down, yaw 0
        seed = self.home_q
        for height in (half, 2 * CUBE_SIZE + half + 0.10):  # grasp on the table; above a 3-cube stack
            try:
                seed = self.arm.inverse_kinematics(Pose(np.array([xy[0], xy[1], height]), down), seed=seed)
            except UnreachableError:
                raise UnreachableError(
                    f"{colour} cube at {where} is outside the {self.robot.label}'s reach for a grasp from above "
                    f"({np.hypot(*xy):.2f} m from the base axis; cubes go {PLACEMENT_RADIUS[0]:.2f}–"
                    f"{PLACEMENT_RADIUS[1]:.2f} m)") from None

    def max_tower_height(self, bottom: str | None = None, pad: str | None = None) -> int:
        """The most cubes a tower may have anywhere the cubes can stand (see :func:`max_tower_height`),
        or, for a ``bottom`` cube put by hand (``cube_at``), on that spot, or on pad ``pad`` (a letter)."""
        if pad is not None:
            return max_tower_height(self.arm, self.home_q, spots=[np.asarray(PADS[pad])])
        if bottom is not None and bottom in self._cube_at:
            return max_tower_height(self.arm, self.home_q, spots=[self._cube_at[bottom]])
        return max_tower_height(self.arm, self.home_q, wide=self.wide)

    def wake_cubes(self) -> None:
        """Wake every cube (see :data:`CUBE_SLEEP_THRESHOLD`).  Call it before moving a cube by hand.

        Bullet wakes a sleeping cube when something active comes near, but not when it is moved by
        hand (``resetBasePositionAndOrientation``, ``resetBaseVelocity``): a cube pushed that way
        would keep still, and the cubes standing on one moved away would hang in the air.  Woken
        cubes go back to sleep once at rest again for :data:`CUBE_SLEEP_TIMEOUT`.
        """
        if self._sleep_threshold is None:
            return
        for body in self.cubes.values():
            p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=self.world.client)

    def move_cube(self, colour: str, position: Sequence[float], orientation: Sequence[float] | None = None) -> None:
        """Put cube ``colour`` at ``position`` by hand (a test's or a fault's move), at rest, waking every cube first.

        ``orientation`` is an (x, y, z, w) quaternion (None: the cube's own).  Moving a cube with
        ``resetBasePositionAndOrientation`` alone after it has rested :data:`CUBE_SLEEP_TIMEOUT` would leave it
        asleep where it is put, and the cubes that stood on it hanging in the air (:meth:`wake_cubes`).
        """
        body = self._cube(colour)
        if orientation is None:
            orientation = self.cube_pose(colour).orientation
        self.wake_cubes()
        p.resetBasePositionAndOrientation(body, [float(v) for v in position], [float(v) for v in orientation],
                                          physicsClientId=self.world.client)
        p.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self.world.client)

    # -- ground truth and pictures ----------------------------------------------------------
    def _cube(self, colour: str) -> int:
        try:
            return self.cubes[colour]
        except KeyError:
            raise ConfigurationError(
                f"unknown colour {colour!r}; valid colours are {', '.join(self.cubes)}") from None

    def cube_pose(self, colour: str) -> Pose:
        """The cube's pose from the physics engine (ground truth, for checks only)."""
        pos, orn = p.getBasePositionAndOrientation(self._cube(colour), physicsClientId=self.world.client)
        return Pose(np.array(pos), np.array(orn))

    def snapshot_png(self, path: str) -> str:
        """Write a PNG of the scene from an oblique viewpoint (atomically); returns the path."""
        from PIL import Image

        camera = PyBulletCamera(self.world, "snapshot", *SNAPSHOT_SIZE, fov_deg=45.0, near=0.05, far=4.0,
                                world_from_camera=look_at(SNAPSHOT_EYE, SNAPSHOT_TARGET))
        image = camera.capture()
        with atomic_output(path, suffix=".png") as tmp:
            Image.fromarray(image.rgb).save(tmp, format="PNG")
        return path

    # -- lifetime ----------------------------------------------------------------------------
    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> "CubeStackingWorld":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _choose_colours(cubes: int | Sequence[str]) -> dict[str, tuple[float, float, float]]:
    """The world's cubes: the first ``cubes`` colours, or the colours named (in the bench's order)."""
    if isinstance(cubes, (int, np.integer)) and not isinstance(cubes, bool):
        if not 1 <= int(cubes) <= MAX_CUBES:
            raise ConfigurationError(f"the world holds 1 to {MAX_CUBES} cubes, got {int(cubes)}")
        return dict(list(ALL_COLOURS.items())[: int(cubes)])
    names = [str(c).lower() for c in cubes]
    unknown = [c for c in names if c not in ALL_COLOURS]
    if unknown:
        raise ConfigurationError(f"unknown colour {unknown[0]!r}; valid colours are {', '.join(ALL_COLOURS)}")
    return {c: rgb for c, rgb in ALL_COLOURS.items() if c in names}


def max_tower_height(arm, home_q, wide: bool = False, spots: Sequence[np.ndarray] | None = None) -> int:
    """The tallest tower (in cubes) the arm can build wherever a cube may be placed (world layout rule).

    A tower of n cubes needs the hand, holding its top cube, ``APPROACH_HEIGHT`` above the top of
    the level below, so the arm must reach ``(n - 1) * CUBE_SIZE + CUBE_SIZE / 2 + 0.10 + CUBE_SIZE``
    above the table top from above, at the far edge and at the sides of the placement sector (and
    over the pads).  Computed with the arm's own inverse kinematics.
    """
    if spots is None:
        r1 = (WIDE_PLACEMENT_RADIUS if wide else PLACEMENT_RADIUS)[1]
        bearings = WIDE_PLACEMENT_BEARING if wide else PLACEMENT_BEARING
        spots = [np.array([r1 * math.cos(b), r1 * math.sin(b)]) for b in (bearings[0], 0.0, bearings[1])]
    down = np.array([1.0, 0.0, 0.0, 0.0])
    best = 1
    for n in range(2, MAX_CUBES + 1):
        height = (n - 1) * CUBE_SIZE + CUBE_SIZE / 2.0 + 0.10 + CUBE_SIZE
        try:
            for xy in spots:
                arm.inverse_kinematics(Pose(np.array([xy[0], xy[1], height]), down), seed=home_q)
        except UnreachableError:
            break
        best = n
    return best
