"""A simulated arm and gripper in PyBullet implementing :mod:`skills.robot`'s protocols.

The arm follows joint trajectories physically: before every physics step a world callback
samples the trajectory and sets PyBullet's position drives (position target plus velocity
feed-forward, strong torque limits).  Kinematics (forward and inverse) are computed in numpy
(:mod:`scenes.robots.kinematics`) from the same DH table the URDF was generated from, so they
never touch the physics state.  Observers (:meth:`PyBulletArm.add_observer`) hear of every
trajectory's start and end and of every physics step.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
import pybullet as p

from scenes.robots import DEFAULT_ARM, get_robot
from scenes.robots.dh import ScalarChain
from scenes.robots.kinematics import InverseKinematics, pose_from_matrix
from scenes.robots.model import ArmModel
from scenes.sim.world import World
from skills.motion.joint import plan_stop
from skills.errors import ConfigurationError, MotionError
from skills.robot import Camera, JointLimits, MotionEvent, MotionObserver, Pose

__all__ = ["PyBulletArm", "PyBulletGripper", "JointRecorder"]

# --- control constants (one place; the IK settings are the robot file's) ---------------------
#: Fraction of the position error the arm's drives remove per step (PyBullet ``positionGain``);
#: the velocity feed-forward does the tracking, this only cancels drift.
POSITION_GAIN = 0.3
#: A trajectory may start this far [rad] from the measured joint state (tracking lag).
START_TOLERANCE = 0.05
#: Gripper: a finger moving slower than this [m/s] has stopped; a command counts as motion
#: for this long [s] even before the fingers pick up speed.
FINGER_STOPPED_SPEED = 5e-3
FINGER_COMMAND_GRACE = 0.05
#: A contact counts as on the pad when its normal is within acos(this) of the closing axis.
PAD_NORMAL_COSINE = 0.7
#: Strength [N] of the linkage that keeps the two fingers symmetric.
FINGER_LINKAGE_FORCE = 500.0
#: Minimum normal force [N] of a pad contact to count as touching.
CONTACT_MIN_FORCE = 0.05


def _clipped(q, lower: list[float], upper: list[float]) -> list[float]:
    """``q`` clipped into ``[lower, upper]`` as floats: ``np.minimum(np.maximum(q, lower), upper)``
    element by element (each keeps ``q``'s value unless a bound is strictly beyond it, as numpy's)."""
    values = q.tolist() if isinstance(q, np.ndarray) else [float(v) for v in q]
    return [min(max(v, lo), hi) for v, lo, hi in zip(values, lower, upper)]


class JointRecorder:
    """Measured joint positions and velocities at every control step while it is recording.

    An observer of the arm (:meth:`PyBulletArm.add_observer`): each ``"step"`` event carries the
    state the previous step produced; :meth:`stop` adds the latest state so that no step is
    missed.
    """

    def __init__(self, arm):
        self._arm = arm
        self._t: list[float] = []
        self._q: list[np.ndarray] = []
        self._qd: list[np.ndarray] = []
        self.recording = True
        arm.add_observer(self._on_event)

    def _on_event(self, event: MotionEvent) -> None:
        if event.kind == "step":
            self._t.append(event.time)
            self._q.append(event.positions)
            self._qd.append(event.velocities)

    def stop(self) -> "JointRecorder":
        if self.recording:
            self._arm.remove_observer(self._on_event)
            self._t.append(self._arm.time())
            self._q.append(self._arm.joint_positions())
            self._qd.append(self._arm.joint_velocities())
            self.recording = False
        return self

    @property
    def times(self) -> np.ndarray:
        return np.array(self._t)

    @property
    def positions(self) -> np.ndarray:
        return np.array(self._q).reshape(-1, self._arm.limits.dof)

    @property
    def velocities(self) -> np.ndarray:
        return np.array(self._qd).reshape(-1, self._arm.limits.dof)


class PyBulletGripper:
    """The parallel-jaw gripper of a :class:`PyBulletArm`: two position-driven, force-limited fingers."""

    def __init__(self, world: World, body: int, left: int, right: int, spec):
        self.world = world
        self.body = body
        self.spec = spec
        self.max_width = float(spec.max_width)
        self._fingers = (left, right)
        self._commanded_at = -math.inf
        for link in self._fingers:
            p.changeDynamics(body, link, lateralFriction=spec.pad_friction, spinningFriction=0.002,
                             frictionAnchor=False, physicsClientId=world.client)
        # The jaw linkage: a gear keeps both fingers at the same opening, so the jaws stay centred
        # on the TCP.  Without it two saturated, force-limited drives let a held cube (and both
        # fingers) slide sideways together under the transport's inertial forces.
        self._linkage = p.createConstraint(body, left, body, right, p.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0],
                                           physicsClientId=world.client)
        p.changeConstraint(self._linkage, gearRatio=-1.0, maxForce=FINGER_LINKAGE_FORCE, erp=0.2,
                           physicsClientId=world.client)

    def _command(self, finger_position: float) -> None:
        for link in self._fingers:
            p.setJointMotorControl2(self.body, link, p.POSITION_CONTROL, targetPosition=finger_position,
                                    targetVelocity=0.0, positionGain=0.3, velocityGain=1.0,
                                    force=self.spec.force, maxVelocity=self.spec.finger_speed,
                                    physicsClientId=self.world.client)
        self._commanded_at = self.world.time

    def reset(self, width: float) -> None:
        """Put the fingers at ``width`` without simulating (scene set-up only) and hold there."""
        s = float(np.clip(width, 0.0, self.max_width)) / 2.0
        for link in self._fingers:
            p.resetJointState(self.body, link, s, 0.0, physicsClientId=self.world.client)
        self._command(s)
        self._commanded_at = -math.inf

    def open(self) -> None:
        self._command(self.max_width / 2.0)

    def close(self) -> None:
        self._command(0.0)

    def width(self) -> float:
        states = p.getJointStates(self.body, self._fingers, physicsClientId=self.world.client)
        return float(states[0][0] + states[1][0])

    def is_moving(self) -> bool:
        if self.world.time - self._commanded_at < FINGER_COMMAND_GRACE:
            return True
        states = p.getJointStates(self.body, self._fingers, physicsClientId=self.world.client)
        return any(abs(s[1]) > FINGER_STOPPED_SPEED for s in states)

    def _touched(self, link: int) -> set[int]:
        """Bodies pressing on the pad (inner face) of a finger.

        Like a tactile pad, only contacts whose normal runs along the closing axis count: a
        fingertip resting on the table is not a grasp.
        """
        orientation = p.getLinkState(self.body, link, physicsClientId=self.world.client)[5]
        axis = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)[:, 1]
        contacts = p.getContactPoints(bodyA=self.body, linkIndexA=link, physicsClientId=self.world.client)
        return {c[2] for c in contacts
                if c[2] != self.body and c[9] > CONTACT_MIN_FORCE
                and abs(float(np.dot(c[7], axis))) > PAD_NORMAL_COSINE}

    def held_body(self) -> int | None:
        """The body both pads press on (the one a tactile sensor would report), else ``None``."""
        both = self._touched(self._fingers[0]) & self._touched(self._fingers[1])
        return min(both) if both else None

    def finger_contact(self) -> bool:
        return self.held_body() is not None


class PyBulletArm:
    """A DH-modelled arm in a :class:`World`, following trajectories with its position drives.

    Parameters
    ----------
    world:
        The world that owns the physics client and the clock.
    robot:
        The arm: a name from :data:`scenes.robots.ROBOTS` (default ``"ur3"``) or an
        :class:`~scenes.robots.model.ArmModel`.
    base_pose:
        Pose of DH frame 0 in the world.
    initial_positions:
        Joint configuration to start from (default: the robot's home configuration).
    seed:
        Seed of the IK restarts' random generator (default: the robot file's ``ik.seed``; IK
        answers are deterministic).
    ik_branch:
        ``ik_branch(q, frames) -> bool`` (``frames``: world poses of DH frames ``0 … n``): IK only
        returns configurations it accepts.  A scene passes ``model.ik_branch(floor_z)`` to keep
        the arm on one kinematic branch clear of its table, so consecutive IK answers never flip
        the elbow or wrist through the workspace.  Default: any configuration.

    The cameras the robot file mounts on the arm (``model.cameras``) are built and listed in
    :attr:`cameras`; a scene adds its fixed ones.
    """

    def __init__(self, world: World, robot: str | ArmModel = DEFAULT_ARM, base_pose: Pose | None = None,
                 initial_positions=None, seed: int | None = None,
                 ik_branch: Callable[[np.ndarray, list], bool] | None = None):
        from scenes.sim.camera import PyBulletCamera, look_at

        self.world = world
        self.model: ArmModel = get_robot(robot, kind="arm") if isinstance(robot, str) else robot
        if not isinstance(self.model, ArmModel):
            raise ConfigurationError(f"robot must be a robot name or an ArmModel, got {type(robot).__name__}")
        self.name = self.model.name
        self.joint_names = tuple(self.model.joint_names)
        self.limits: JointLimits = self.model.limits
        base_pose = base_pose if base_pose is not None else Pose(np.zeros(3))
        self.base_pose = base_pose
        self.chain = self.model.chain(base_pose.matrix())
        self._scalar = ScalarChain(self.chain)
        settings = self.model.ik if seed is None else dataclasses.replace(self.model.ik, seed=int(seed))
        self.ik_branch = ik_branch
        #: The numpy IK solver (the same a real-robot driver would use).
        self.ik = InverseKinematics(self.chain, self.limits, settings, branch=ik_branch, name=self.name)
        self.body = p.loadURDF(self.model.urdf_path(), basePosition=base_pose.position.tolist(),
                               baseOrientation=base_pose.orientation.tolist(), useFixedBase=True,
                               flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=world.client)
        self.links: dict[str, int] = {}
        for i in range(p.getNumJoints(self.body, physicsClientId=world.client)):
            info = p.getJointInfo(self.body, i, physicsClientId=world.client)
            self.links[info[12].decode()] = i
        dof = self.limits.dof
        self.joint_indices = tuple(self.links[f"link_{i}"] for i in range(1, dof + 1))
        self.tcp_link = self.links["tcp"]
        self.flange_link = self.links["flange"]
        self._forces = list(self.model.max_torque)
        self._lower, self._upper = self.limits.lower.tolist(), self.limits.upper.tolist()  # for _control
        self._kp = [POSITION_GAIN] * dof
        self._kd = [1.0] * dof
        q0 = self.model.home_q() if initial_positions is None else self._as_q(initial_positions, "initial_positions")
        if not self.limits.contains(q0):
            raise ConfigurationError(f"initial joint positions {np.round(q0, 4).tolist()} lie outside the joint limits")
        for idx, value in zip(self.joint_indices, q0):
            p.resetJointState(self.body, idx, float(value), 0.0, physicsClientId=world.client)
        self._trajectory = None
        self._t_start = 0.0
        self._next_q: list[float] | None = None  # the next sample, clipped (floats)
        self._cause = ""
        self._unended = None  # the trajectory whose "end" the observers have not heard yet
        self._observers: list[MotionObserver] = []
        self._hold(q0)
        spec = self.model.gripper
        if spec is not None:
            self.gripper = PyBulletGripper(world, self.body, self.links["finger_left"],
                                           self.links["finger_right"], spec)
            self.gripper.reset(spec.max_width)
        else:
            self.gripper = None
        self.cameras: dict[str, Camera] = {}
        for mount in self.model.cameras:
            if mount.link not in self.links:
                raise ConfigurationError(f"{self.name}: camera {mount.name!r} is mounted on unknown link {mount.link!r}")
            self.cameras[mount.name] = PyBulletCamera(
                world, mount.name, *mount.size, fov_deg=mount.fov_deg, near=mount.near, far=mount.far,
                body=self.body, link=self.links[mount.link],
                link_from_camera=look_at(mount.position, mount.look_at, up=mount.up))
        world.add_step_callback(self._on_step)

    # -- state -----------------------------------------------------------------------------
    def time(self) -> float:
        return self.world.time

    def _joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = p.getJointStates(self.body, self.joint_indices, physicsClientId=self.world.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def joint_positions(self) -> np.ndarray:
        return self._joint_state()[0]

    def joint_velocities(self) -> np.ndarray:
        return self._joint_state()[1]

    def record(self) -> JointRecorder:
        """Start recording the measured joint state at every physics step; ``.stop()`` ends it."""
        return JointRecorder(self)

    def _as_q(self, q, what: str = "q") -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape[0] != self.limits.dof or not np.all(np.isfinite(q)):
            raise ConfigurationError(f"{what} must be {self.limits.dof} finite joint values, got {q.tolist()}")
        return q

    # -- kinematics --------------------------------------------------------------------------
    def forward_kinematics(self, q) -> Pose:
        # in plain floats (ScalarChain): the planners ask it at every knot of a straight line
        _, rot, pos = self._scalar.frames(self._as_q(q).tolist())
        return pose_from_matrix(np.array([[*rot[0], pos[0]], [*rot[1], pos[1]], [*rot[2], pos[2]], [0.0, 0.0, 0.0, 1.0]]))

    def link_pose(self, link: str) -> Pose:
        """Pose of a URDF link's frame as PyBullet currently has it (for checks and cameras)."""
        s = p.getLinkState(self.body, self.links[link], computeForwardKinematics=True,
                           physicsClientId=self.world.client)
        return Pose(np.array(s[4]), np.array(s[5]))

    def inverse_kinematics(self, pose: Pose, seed=None) -> np.ndarray:
        """Joint positions that put the TCP at ``pose``, nearest ``seed`` (default: the current ones).

        Solved in numpy by :class:`~scenes.robots.kinematics.InverseKinematics` with the robot
        file's settings and the arm's ``ik_branch``; raises
        :class:`~skills.errors.UnreachableError` when no solution is found within the tolerances.
        """
        return self.ik.solve(pose, self.joint_positions() if seed is None else seed)

    # -- observers -------------------------------------------------------------------------
    def add_observer(self, observer: MotionObserver) -> None:
        """Call ``observer(event)`` per trajectory start and end and per physics step (see
        :class:`skills.robot.MotionEvent`).  Observers must not command the arm."""
        if not callable(observer):
            raise ConfigurationError(f"an observer must be callable, got {type(observer).__name__}")
        self._observers.append(observer)

    def remove_observer(self, observer: MotionObserver) -> None:
        try:
            self._observers.remove(observer)
        except ValueError:
            raise ConfigurationError("remove_observer: that observer was never added (or was removed)") from None

    def _tell(self, event: MotionEvent) -> None:
        for observer in list(self._observers):
            observer(event)

    def _end(self, preempted: bool) -> None:
        """Tell the observers that the trajectory they last heard start is over."""
        traj, self._unended = self._unended, None
        if traj is not None and self._observers:
            self._tell(MotionEvent("end", self.world.time, traj, cause=self._cause, preempted=preempted))

    # -- motion ----------------------------------------------------------------------------
    def _hold(self, q: np.ndarray) -> None:
        p.setJointMotorControlArray(self.body, self.joint_indices, p.POSITION_CONTROL,
                                    targetPositions=q.tolist(), targetVelocities=[0.0] * len(q),
                                    positionGains=self._kp, velocityGains=self._kd, forces=self._forces,
                                    physicsClientId=self.world.client)

    def _start(self, trajectory, cause: str) -> None:
        self._end(preempted=self.is_executing())
        self._trajectory = trajectory
        self._t_start = self.world.time
        self._next_q = None
        self._cause, self._unended = cause, trajectory
        if self._observers:
            self._tell(MotionEvent("start", self.world.time, trajectory, cause=cause))

    def execute(self, trajectory) -> None:
        duration = getattr(trajectory, "duration", None)
        if duration is None or not hasattr(trajectory, "at"):
            raise MotionError("execute() needs a trajectory with .duration and .at(t)")
        if not (math.isfinite(float(duration)) and float(duration) >= 0.0):
            raise MotionError(f"trajectory duration must be finite and non-negative, got {duration}")
        q0 = np.asarray(trajectory.at(0.0)[0], dtype=float).reshape(-1)
        if q0.shape[0] != self.limits.dof:
            raise MotionError(f"trajectory has {q0.shape[0]} joints, {self.name} has {self.limits.dof}")
        here = self.joint_positions()
        gap = float(np.max(np.abs(q0 - here)))
        if gap > START_TOLERANCE:
            raise MotionError(
                f"trajectory starts {gap:.3f} rad away from the arm's joint state (allowed "
                f"{START_TOLERANCE} rad): plan it from the current configuration")
        self._start(trajectory, "execute")

    def is_executing(self) -> bool:
        return self._trajectory is not None and self.world.time - self._t_start < float(self._trajectory.duration)

    def stop(self) -> None:
        if self._trajectory is not None:
            t = self.world.time - self._t_start
            q, qd, qdd = (np.asarray(x, dtype=float) for x in self._trajectory.at(t))
        else:
            q, qd = self._joint_state()
            qdd = np.zeros_like(q)
        self._start(plan_stop(q, qd, qdd, self.limits), "stop")

    def _on_step(self, world: World) -> None:
        self._control(world)
        if self._observers:
            q, qd = self._joint_state()
            self._tell(MotionEvent("step", world.time, self._trajectory, cause=self._cause if self._trajectory
                                   is not None else "", positions=q, velocities=qd))

    def _control(self, world: World) -> None:
        traj = self._trajectory
        if traj is None:
            return
        dt = world.timestep
        t = world.time - self._t_start
        duration = float(traj.duration)
        if t >= duration:
            self._trajectory = None
            self._hold(np.clip(np.asarray(traj.at(duration)[0], dtype=float), self.limits.lower, self.limits.upper))
            self._end(preempted=False)
            return
        # a trajectory of skills.motion gives its positions alone (position_at); any other, at()
        sample = traj.position_at if hasattr(traj, "position_at") else (lambda time: traj.at(time)[0])
        q = self._next_q if self._next_q is not None else _clipped(sample(t), self._lower, self._upper)
        q_next = _clipped(sample(min(t + dt, duration)), self._lower, self._upper)
        self._next_q = q_next
        # position target: where the arm should be now; feed-forward: the secant velocity that
        # lands on the next sample after this step (semi-implicit Euler integrates velocity).
        # In plain floats: this runs for every arm at every physics step, and on 6-7 joints
        # numpy's per-call overhead was the cost (the same IEEE operations, the same targets).
        p.setJointMotorControlArray(self.body, self.joint_indices, p.POSITION_CONTROL,
                                    targetPositions=q, targetVelocities=[(b - a) / dt for a, b in zip(q, q_next)],
                                    positionGains=self._kp, velocityGains=self._kd, forces=self._forces,
                                    physicsClientId=world.client)
