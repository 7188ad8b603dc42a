"""The basic pick-and-place skills of seed 004 §4.1: SH, SHP, TE, G, TL and R.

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

from typing import Generator

import numpy as np

from .base import Skill, SkillResult
from .errors import MotionError, PerceptionError, UnreachableError
from .motion import plan_cartesian_line, plan_joint_motion
from .perception import CUBE_SIZE, CubeEstimate, locate_cube
from .robot import Arm, Pose

APPROACH_HEIGHT = 0.10  # m above a top face, for pre-grasp and pre-place poses
GRASP_DEPTH = 0.025  # m below the top face: the pads close around the middle of a 5 cm cube
PLACE_GAP = 0.003  # m left between the held cube and the target when the fingers open
APPROACH_SPEED = 0.15  # m/s, peak TCP speed of the straight-line approach and retreat
GRIPPER_TIMEOUT = 2.0  # s the fingers may take to open or close
HELD_WIDTH_TOLERANCE = 0.012  # m; a held cube keeps the pads about one cube apart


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
    """SHP: look at the cube with the eye-in-hand camera and refine the estimate."""

    name = "SHP"

    def __init__(self, arm: Arm, colour: str, estimate: CubeEstimate, camera: str = "wrist"):
        super().__init__(arm)
        self.colour, self.estimate, self.camera = colour, estimate, camera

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
        return SkillResult.success(refined)


class TransportEmpty(GeneratorSkill):
    """TE: open the hand and move it to the pre-grasp pose above the cube."""

    name = "TE"

    def __init__(self, arm: Arm, estimate: CubeEstimate, height: float = APPROACH_HEIGHT):
        super().__init__(arm)
        self.estimate, self.height = estimate, height

    def run(self):
        self.arm.gripper.open()
        yield from self.move_joint(self.oriented_above(self.estimate, self.height))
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

    def __init__(self, arm: Arm, colour: str, onto: CubeEstimate, height: float = APPROACH_HEIGHT):
        super().__init__(arm)
        self.colour, self.onto, self.height = colour, onto, height

    def run(self):
        if not self.arm.gripper.finger_contact():
            return SkillResult.failure(f"dropped: {self.colour} is not in the hand")
        # The held cube's bottom must clear the target's top face by ``height``.
        q0 = self.arm.joint_positions()
        goal = self.arm.inverse_kinematics(self.oriented_above(self.onto, self.height + CUBE_SIZE), seed=q0)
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
