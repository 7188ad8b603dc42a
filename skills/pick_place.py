"""The basic pick-and-place skills of seed 004 §4.1: SH, SHP, TE, G, TL and R, and two helpers.

The helpers serve the tower checks and repairs of the compiled trees: :class:`SearchClear` is an
SH that never answers from memory (if the arm hides the cube it moves the arm out of the camera's
view and looks again), and :class:`PutDown` sets the held cube back on the table, where it was
picked, when the cube it was to go on has been knocked away.

Each skill is a :class:`skills.base.Skill` whose body is a generator: it starts a motion or a
gripper action, yields while the robot works, and returns a :class:`SkillResult`.  That keeps
the skill's story readable top to bottom while staying non-blocking for the behaviour tree.

Geometry (all heights are of the tool centre point, TCP, midway between the finger pads):

* pre-grasp: ``APPROACH_HEIGHT`` above the cube's top face, fingers aligned with the cube's yaw;
* grasp: the TCP at ``GRASP_DEPTH`` below the top face;
* carry: the held cube is lifted straight up back to the pre-grasp height, then moved in joint
  space to ``APPROACH_HEIGHT`` above the target's top face;
* place: straight down until the held cube rests ``PLACE_GAP`` above the target, open, retreat.
"""

from __future__ import annotations

from typing import Generator, NamedTuple

import numpy as np

from .base import Skill, SkillResult
from .errors import MotionError, PerceptionError, UnreachableError
from .motion.cartesian import plan_cartesian_line
from .motion.joint import plan_joint_motion
from .perception import CUBE_SIZE, CubeEstimate, locate_cube
from .robot import Arm, Pose, RGBDImage

APPROACH_HEIGHT = 0.10  # m above a top face, for pre-grasp and pre-place poses
GRASP_DEPTH = 0.025  # m below the top face: the pads close around the middle of a 5 cm cube
PLACE_GAP = 0.003  # m left between the held cube and the target when the fingers open
APPROACH_SPEED = 0.15  # m/s, peak TCP speed of the straight-line approach and retreat
GRIPPER_TIMEOUT = 2.0  # s the fingers may take to open or close
HELD_WIDTH_TOLERANCE = 0.012  # m; a held cube keeps the pads about one cube apart
PARK_TOLERANCE = 1e-3  # rad: an arm this close to its park configuration is already parked
#: m the fingertips, or the bottom of a held cube (both about half a cube below the TCP), keep above
#: the tallest cube standing while TE and TL carry the hand across the table (``clear_top``).
TRAVEL_CLEARANCE = 0.05
# A cube whose blob has fewer pixels than this share of its top face is too hidden to check: with at
# least half the face in view, the centre of what shows is within a quarter cube of the true one,
# well inside the half cube by which a tower check (AtLevel) allows a cube to stand off its base.
FULL_VIEW_FRACTION = 0.5
#: Share of a place target's top face the wrist camera must see before a cube is released on it (the
#: ``full_view`` the compiled trees give SHP, :mod:`planners.compile`).  An undisturbed look sees about
#: 1.07 of it (the face and a side face's rim); past a cube held low or tilted, 0.68-0.79 showed and
#: the estimates were 0.7-1.1 cm off (issue 15).  Stricter than :data:`FULL_VIEW_FRACTION`: a check
#: only needs the cube's level, a placement needs its centre within a few millimetres.
TARGET_FULL_VIEW = 0.9
#: Share of a cube's top face a check's look (:class:`SearchClear`) wants before it trusts the
#: sighting's centre.  A look with only part of the face in view (at least ``FULL_VIEW_FRACTION``)
#: still says the cube is there, but its centre is off toward the part that shows: from the retreat
#: pose over a tower the wrist camera saw half of its top 2.2 cm off, and the tower, intact, was
#: "repaired" (issue 15, 6 two seed 15).  So a partial sighting sends the search on (the other
#: camera, then the arm parked out of the top camera's way) and is used only when no look shows
#: the whole face.
CHECK_FULL_VIEW = TARGET_FULL_VIEW
#: Share of its top face a cube to be picked must show to the wrist camera (SHP of a pick, see
#: :mod:`planners.compile`).  A cube with another standing on it shows none of its top face, only
#: slivers of its sides; grasping it pulls it from under the other and both fall (issue 15, a repair
#: of 6 two seed 15).  A free cube, even one lying tilted where it fell, shows most of a face.
PICK_FULL_VIEW = FULL_VIEW_FRACTION


def top_down_orientation(yaw: float) -> np.ndarray:
    """Quaternion (x, y, z, w) of a TCP pointing down (tool z = world −z) turned by ``yaw``."""
    # Rz(yaw) · Rx(π): tool x = (cos, sin, 0), tool y = (sin, −cos, 0), tool z = (0, 0, −1).
    return np.array([np.cos(yaw / 2.0), np.sin(yaw / 2.0), 0.0, 0.0])


def nearest_square_yaw(yaw: float, reference: float) -> float:
    """The yaw equivalent to ``yaw`` modulo π/2 (a square's symmetry) closest to ``reference``."""
    quarter = np.pi / 2.0
    return float(yaw + quarter * np.round((reference - yaw) / quarter))


def tool_yaw(arm: Arm, q: np.ndarray | None = None) -> float:
    """Yaw of the tool's x axis about world z at ``q`` (the current configuration by default)."""
    pose = arm.forward_kinematics(arm.joint_positions() if q is None else q)
    x_axis = pose.matrix()[:3, 0]
    return float(np.arctan2(x_axis[1], x_axis[0]))


class GeneratorSkill(Skill):
    """A skill whose body is the generator :meth:`run`: ``yield`` while waiting, ``return`` a result."""

    def __init__(self, arm: Arm):
        self.arm = arm
        self._body: Generator[None, None, SkillResult] | None = None
        self.result: SkillResult | None = None

    def run(self) -> Generator[None, None, SkillResult]:  # pragma: no cover - abstract
        raise NotImplementedError
        yield

    def start(self) -> None:
        self.result = None
        self._body = self.run()

    def step(self) -> SkillResult:
        if self.result is not None:
            return self.result
        if self._body is None:
            self.start()
        try:
            next(self._body)
            return SkillResult.running()
        except StopIteration as done:
            self.result = done.value if done.value is not None else SkillResult.success()
        except (UnreachableError, MotionError, PerceptionError) as exc:
            self.arm.stop()
            self.result = SkillResult.failure(str(exc))
        return self.result

    def cancel(self) -> None:
        if self._body is not None and self.result is None:
            self._body.close()
            self.arm.stop()
        self._body = None

    # -- shared pieces -------------------------------------------------------------------
    def wait_motion(self) -> Generator[None, None, None]:
        while self.arm.is_executing():
            yield

    def move_joint(self, pose: Pose) -> Generator[None, None, None]:
        """Time-optimal jerk-limited joint motion to the configuration that reaches ``pose``."""
        q0 = self.arm.joint_positions()
        goal = self.arm.inverse_kinematics(pose, seed=q0)
        self.arm.execute(plan_joint_motion(q0, goal, self.arm.limits))
        yield from self.wait_motion()

    def move_line(self, pose: Pose, speed: float = APPROACH_SPEED) -> Generator[None, None, None]:
        """Straight-line TCP motion to ``pose``."""
        traj = plan_cartesian_line(self.arm.forward_kinematics, self.arm.inverse_kinematics,
                                   self.arm.joint_positions(), pose, self.arm.limits, max_speed=speed)
        self.arm.execute(traj)
        yield from self.wait_motion()

    def wait_gripper(self) -> Generator[None, None, bool]:
        """Wait until the fingers stop; False if they are still moving after the timeout."""
        deadline = self.arm.time() + GRIPPER_TIMEOUT
        yield  # let the command take effect before the first look
        while self.arm.gripper.is_moving():
            if self.arm.time() > deadline:
                return False
            yield
        return True

    def oriented_above(self, estimate: CubeEstimate, height: float) -> Pose:
        yaw = nearest_square_yaw(estimate.yaw, tool_yaw(self.arm))
        top = estimate.position + np.array([0.0, 0.0, CUBE_SIZE / 2.0 + height])
        return Pose(top, top_down_orientation(yaw))

    def rise_over(self, goal: Pose, clear_top: float | None) -> Generator[None, None, tuple[Pose, bool]]:
        """Rise straight up to the travel height over ``clear_top``: ``goal`` raised to it, and whether it rose.

        ``clear_top`` is the height [m] of the tallest cube top standing (``None``: nothing to
        clear, nothing moves, ``goal`` as given).  The travel height keeps the fingertips, or a
        held cube's bottom, :data:`TRAVEL_CLEARANCE` above that top; the hand rises to it first
        (unless already there) and ``goal`` is lifted to it when lower, so that the joint motion
        that follows crosses the table above every tower.  TE (:meth:`travel`) and TL share it.
        """
        if clear_top is None:
            return goal, False
        travel_z = float(clear_top) + CUBE_SIZE / 2.0 + TRAVEL_CLEARANCE
        here = self.arm.forward_kinematics(self.arm.joint_positions())
        rose = here.position[2] < travel_z - 1e-3
        if rose:
            yield from self.move_line(Pose(np.array([*here.position[:2], travel_z]), here.orientation))
        if goal.position[2] < travel_z:
            goal = Pose(np.array([*goal.position[:2], travel_z]), goal.orientation)
        return goal, rose

    def travel(self, goal: Pose, clear_top: float | None) -> Generator[None, None, Pose]:
        """Cross the table to ``goal`` above everything standing: the pose the hand arrives at.

        ``clear_top`` is the height [m] of the tallest cube top standing (``None``: nothing to
        clear).  TE and TL aim at a height over their own target, and a joint motion between two
        such poses sweeps the hand (and a held cube) through a taller tower on the way: in issue 15
        that knocked towers down, and a cube knocked to within 0.14 m of the UR3's base could not
        be reached again.  So the hand first rises straight up until it clears that top by
        :data:`TRAVEL_CLEARANCE`, and arrives over the target no lower (:meth:`rise_over`); a lower
        target is then reached by the straight line of G or R.  Nothing changes when the goal is
        already higher.
        """
        goal, _ = yield from self.rise_over(goal, clear_top)
        yield from self.move_joint(goal)
        return goal


class Search(GeneratorSkill):
    """SH: find a cube by colour in the image of the camera above the workspace.

    When the cube is hidden (the arm can stand between camera and cube) and an earlier estimate
    is given, that estimate is returned with ``source='memory'``.
    """

    name = "SH"

    def __init__(self, arm: Arm, colour: str, prior: CubeEstimate | None = None, camera: str = "top"):
        super().__init__(arm)
        self.colour, self.prior, self.camera = colour, prior, camera

    def run(self):
        if self.camera not in self.arm.cameras:
            return SkillResult.failure(f"no camera named {self.camera!r}")
        image = self.arm.cameras[self.camera].capture()
        yield
        try:
            return SkillResult.success(locate_cube(image, self.colour, source=self.camera))
        except PerceptionError as exc:
            if self.prior is not None:
                prior = self.prior
                return SkillResult.success(
                    CubeEstimate(prior.colour, prior.position, prior.yaw, "memory", prior.time, 0),
                    reason=f"{exc}; using the last estimate")
            return SkillResult.failure(str(exc))


class SearchPrecisely(GeneratorSkill):
    """SHP: look at the cube with the eye-in-hand camera and refine the estimate.

    ``full_view`` (a share of the top face's pixels, 0 = any sighting): the look fails when less of
    the cube's top face shows.  SHP of a place target looks past the held cube, and a cube held
    lower or tilted (grasped where it fell) hides the near part of the target's face; the centre
    of what shows is then off toward the far edge (issue 15: 952 of about 1392 pixels, the
    estimate 1.1 cm off, the cube released 1.8 cm beside its base), while an undisturbed look
    sees the whole face (about 1.07 of it, with the rim of a side face).
    """

    name = "SHP"

    def __init__(self, arm: Arm, colour: str, estimate: CubeEstimate, camera: str = "wrist", full_view: float = 0.0):
        super().__init__(arm)
        self.colour, self.estimate, self.camera = colour, estimate, camera
        self.full_view = float(full_view)

    def _hidden_by(self) -> str:
        """The likely cause of a part-hidden face: a pick looks with the hand empty, a place target past the held cube."""
        if self.arm.gripper.finger_contact():
            return "the held cube hides part of it, or it is out of view"
        return "another cube on it, or out of view"

    def run(self):
        if self.camera not in self.arm.cameras:
            return SkillResult.failure(f"no camera named {self.camera!r}")
        image = self.arm.cameras[self.camera].capture()
        yield
        refined = locate_cube(image, self.colour, source=self.camera)
        shift = float(np.linalg.norm(refined.position[:2] - self.estimate.position[:2]))
        if shift > 2.0 * CUBE_SIZE:
            return SkillResult.failure(
                f"wrist camera sees {self.colour} {shift * 100:.1f} cm from the estimate: another cube?")
        if self.full_view > 0.0:
            face = _face_share(image, refined)
            if face.below(self.full_view):
                return SkillResult.failure(
                    f"{self.colour} shows only {face.share:.0%} of its top face to the {self.camera} camera "
                    f"({face.pixels} of about {face.expected:.0f} pixels, {self.full_view:.0%} wanted): "
                    f"{self._hidden_by()}")
        return SkillResult.success(refined)


class TransportEmpty(GeneratorSkill):
    """TE: open the hand and move it to the pre-grasp pose above the cube."""

    name = "TE"

    def __init__(self, arm: Arm, estimate: CubeEstimate, height: float = APPROACH_HEIGHT,
                 clear_top: float | None = None):
        super().__init__(arm)
        self.estimate, self.height, self.clear_top = estimate, height, clear_top

    def run(self):
        self.arm.gripper.open()
        yield from self.travel(self.oriented_above(self.estimate, self.height), self.clear_top)
        if not (yield from self.wait_gripper()):
            return SkillResult.failure("gripper did not open")
        return SkillResult.success()


class Grasp(GeneratorSkill):
    """G: descend straight onto the cube, close, check that the pads hold it, lift straight up.

    Failure reasons: ``missed`` (the fingers closed on nothing) and ``not held`` (the cube
    slipped out while lifting).
    """

    name = "G"

    def __init__(self, arm: Arm, estimate: CubeEstimate):
        super().__init__(arm)
        self.estimate = estimate

    def run(self):
        self.arm.gripper.open()
        yield from self.move_line(self.oriented_above(self.estimate, -GRASP_DEPTH))
        self.arm.gripper.close()
        yield from self.wait_gripper()
        width = self.arm.gripper.width()
        if not self.arm.gripper.finger_contact() or width < CUBE_SIZE - HELD_WIDTH_TOLERANCE:
            self.arm.gripper.open()
            yield from self.move_line(self.oriented_above(self.estimate, APPROACH_HEIGHT))
            return SkillResult.failure(f"missed: the fingers closed to {width * 100:.1f} cm on nothing")
        yield from self.move_line(self.oriented_above(self.estimate, APPROACH_HEIGHT))
        if not self.arm.gripper.finger_contact():
            return SkillResult.failure("not held: the cube slipped out while lifting")
        return SkillResult.success()


class TransportLoaded(GeneratorSkill):
    """TL: carry the held cube to above the target cube; fails with ``dropped`` if it is lost."""

    name = "TL"

    def __init__(self, arm: Arm, colour: str, onto: CubeEstimate, height: float = APPROACH_HEIGHT,
                 clear_top: float | None = None):
        super().__init__(arm)
        self.colour, self.onto, self.height, self.clear_top = colour, onto, height, clear_top

    def run(self):
        if not self.arm.gripper.finger_contact():
            return SkillResult.failure(f"dropped: {self.colour} is not in the hand")
        # The held cube's bottom must clear the target's top face by ``height`` (and, with
        # ``clear_top``, every tower on the way: see GeneratorSkill.travel).
        pose, rose = yield from self.rise_over(self.oriented_above(self.onto, self.height + CUBE_SIZE), self.clear_top)
        if rose and not self.arm.gripper.finger_contact():  # asked only after a rise: a tactile sensor's samples
            return SkillResult.failure(f"dropped: {self.colour} fell out of the hand while rising")
        q0 = self.arm.joint_positions()
        goal = self.arm.inverse_kinematics(pose, seed=q0)
        self.arm.execute(plan_joint_motion(q0, goal, self.arm.limits))
        while self.arm.is_executing():
            if not self.arm.gripper.finger_contact():
                self.arm.stop()
                return SkillResult.failure(f"dropped: {self.colour} fell out of the hand during transport")
            yield
        return SkillResult.success()


class Release(GeneratorSkill):
    """R: lower the held cube straight onto the target, open the hand and retreat straight up."""

    name = "R"

    def __init__(self, arm: Arm, colour: str, onto: CubeEstimate):
        super().__init__(arm)
        self.colour, self.onto = colour, onto

    def run(self):
        if not self.arm.gripper.finger_contact():
            return SkillResult.failure(f"dropped: {self.colour} is not in the hand")
        # Held cube centre one cube above the target's centre, plus a small gap.
        place = self.oriented_above(self.onto, CUBE_SIZE + PLACE_GAP - GRASP_DEPTH)
        yield from self.move_line(place, speed=APPROACH_SPEED / 2.0)
        self.arm.gripper.open()
        if not (yield from self.wait_gripper()):
            return SkillResult.failure("gripper did not open")
        yield from self.move_line(self.oriented_above(self.onto, CUBE_SIZE + APPROACH_HEIGHT))
        return SkillResult.success()


def _top_face_pixels(image: RGBDImage, estimate: CubeEstimate) -> float:
    """How many pixels the cube's top face would cover in ``image`` if nothing hid it."""
    top = np.append(estimate.position + np.array([0.0, 0.0, CUBE_SIZE / 2.0]), 1.0)
    z = float((np.linalg.inv(image.world_from_camera) @ top)[2])
    if z <= 0.0:
        return float("inf")
    k = image.intrinsics
    return (CUBE_SIZE * k.fx / z) * (CUBE_SIZE * k.fy / z)


class FaceShare(NamedTuple):
    """How much of a cube's top face a camera sees: its blob's ``pixels`` of an ``expected`` whole face."""

    pixels: int
    expected: float  # pixels the top face would cover if nothing hid it (inf: the face is behind the camera)

    @property
    def share(self) -> float:
        """The seen share of the face (about 1.07 for an undisturbed look: the face and a side's rim)."""
        return self.pixels / self.expected

    def below(self, fraction: float) -> bool:
        """Whether less than ``fraction`` of the face shows (``pixels < fraction * expected``)."""
        return self.pixels < fraction * self.expected


def _face_share(image: RGBDImage, estimate: CubeEstimate) -> FaceShare:
    """How much of the top face of the cube at ``estimate`` shows in ``image`` (SHP's and SearchClear's test)."""
    return FaceShare(estimate.pixels, _top_face_pixels(image, estimate))


class SearchClear(GeneratorSkill):
    """SH for a check: a fresh sighting of the cube, or a failure; never an earlier estimate.

    It looks first with the fixed camera, then with the wrist camera (which sees the top of a
    tower when the hand stands over it, exactly where it hides the tower from the fixed camera);
    a cube that is not visible, or so little of it that something may hide part of it (fewer
    pixels than ``FULL_VIEW_FRACTION`` of its top face), does not count.  A sighting of less than
    ``full_view`` of the face (:data:`CHECK_FULL_VIEW`) counts only when no look shows more: its
    centre is off toward the part in view, so the search goes on to the next camera and the park
    look, and falls back on the fullest partial sighting if none of them sees the whole face
    (once the arm has parked, only the park look's own: the move may have knocked the tower).  If
    no camera sees it, or only part of it, the arm moves to ``park`` (a joint configuration clear
    of the fixed camera's view, e.g. the one it started in) and the fixed camera looks once more.
    Unlike :class:`Search` it never falls back on an earlier estimate: a check must not pass on
    what the robot believed before.
    """

    name = "SH"

    def __init__(self, arm: Arm, colour: str, park: np.ndarray | None = None,
                 cameras: tuple[str, ...] = ("top", "wrist"), full_view: float = CHECK_FULL_VIEW):
        super().__init__(arm)
        self.colour, self.cameras = colour, tuple(cameras)
        self.park = None if park is None else np.asarray(park, dtype=float)
        self.full_view = float(full_view)
        self.parked = False  # whether this search had to move the arm out of the way
        self._partial: tuple[float, CubeEstimate, str] | None = None  # the fullest partial sighting so far

    def _look(self, camera: str) -> tuple[CubeEstimate | None, str]:
        """A sighting by ``camera`` with the whole face in view, or None and why not (a partial one is kept)."""
        image = self.arm.cameras[camera].capture()
        try:
            estimate = locate_cube(image, self.colour, source=camera)
        except PerceptionError as exc:
            return None, str(exc)
        face = _face_share(image, estimate)
        if face.below(FULL_VIEW_FRACTION):
            return None, (f"{self.colour} cube partly hidden from the {camera} camera "
                          f"({face.pixels} of about {face.expected:.0f} pixels)")
        if face.below(self.full_view):
            said = f"only part of {self.colour} in the {camera} camera's view ({face.pixels} of about {face.expected:.0f} pixels)"
            if self._partial is None or face.share > self._partial[0]:
                self._partial = (face.share, estimate, said)
            return None, said
        return estimate, ""

    def _partial_or(self, failure: str, why: list[str]) -> SkillResult:
        if self._partial is not None:
            return SkillResult.success(self._partial[1], reason="; ".join(why) + f"; used the fullest sighting: {self._partial[2]}")
        return SkillResult.failure(failure)

    def run(self):
        missing = [c for c in self.cameras if c not in self.arm.cameras]
        if missing or not self.cameras:
            return SkillResult.failure(f"no camera named {missing[0]!r}" if missing else "no camera to look with")
        self._partial = None
        why = []
        for camera in self.cameras:
            estimate, reason = self._look(camera)
            yield
            if estimate is not None:
                return SkillResult.success(estimate, reason="; ".join(why))
            why.append(reason)
        q = self.arm.joint_positions()
        if self.park is None or np.max(np.abs(q - self.park)) <= PARK_TOLERANCE:
            return self._partial_or("; ".join(why), why)
        self.parked = True
        self.arm.execute(plan_joint_motion(q, self.park, self.arm.limits))
        yield from self.wait_motion()
        # The park move may itself have knocked the tower (a joint-space move): from here on only
        # the park look's own sightings count, so a cube it does not see fails the check.
        self._partial = None
        estimate, reason = self._look(self.cameras[0])
        yield
        if estimate is None:
            return self._partial_or(f"{reason} (after moving the arm out of the way)", why + [reason])
        return SkillResult.success(estimate, reason="; ".join(why) + "; looked again with the arm out of the way")


class PutDown(Release):
    """Set the held cube down on the table at ``at`` (where a cube stood, e.g. where it was picked).

    Used when the cube the held one should go on has been knocked away: rather than release it
    onto a displaced target, the hand moves over ``at`` at carrying height, lowers the cube until
    it rests ``PLACE_GAP`` above the table, opens and retreats straight up.
    """

    name = "PutDown"

    def __init__(self, arm: Arm, colour: str, at: CubeEstimate, height: float = APPROACH_HEIGHT):
        super().__init__(arm, colour, at)
        self.height = height

    def run(self):
        if not self.arm.gripper.finger_contact():
            return SkillResult.failure(f"dropped: {self.colour} is not in the hand")
        # Over the spot, no lower than the hand is now (it may stand over a tower), then straight down
        # until the held cube's bottom is PLACE_GAP above the table (``at`` is a cube standing on it).
        over = self.oriented_above(self.onto, self.height)
        z_now = self.arm.forward_kinematics(self.arm.joint_positions()).position[2]
        yield from self.move_joint(Pose(np.array([*over.position[:2], max(over.position[2], z_now)]),
                                        over.orientation))
        yield from self.move_line(self.oriented_above(self.onto, PLACE_GAP - GRASP_DEPTH), speed=APPROACH_SPEED / 2.0)
        self.arm.gripper.open()
        if not (yield from self.wait_gripper()):
            return SkillResult.failure("gripper did not open")
        yield from self.move_line(self.oriented_above(self.onto, APPROACH_HEIGHT))
        return SkillResult.success()
