"""A simulated arm and gripper in PyBullet implementing :mod:`skills.robot`'s protocols.

The arm follows joint trajectories physically: before every physics step a world callback
samples the trajectory and sets PyBullet's position drives (position target plus velocity
feed-forward, strong torque limits).  Kinematics (forward and inverse) are computed in numpy
from the same DH table the URDF was generated from, so they never touch the physics state.
"""

from __future__ import annotations

import itertools
import math
from typing import Callable

import numpy as np
import pybullet as p

from scenes.robots.dh import ArmModel
from scenes.robots.ur3 import ur3_model
from scenes.sim.world import World
from skills.motion import plan_stop
from skills.errors import ConfigurationError, MotionError, UnreachableError
from skills.robot import Camera, JointLimits, Pose

__all__ = ["PyBulletArm", "PyBulletGripper", "JointRecorder", "pose_from_matrix", "IK_POSITION_TOLERANCE",
           "IK_ORIENTATION_TOLERANCE"]

# --- control and IK constants (one place) ---------------------------------------------------
#: Fraction of the position error the arm's drives remove per step (PyBullet ``positionGain``);
#: the velocity feed-forward does the tracking, this only cancels drift.
POSITION_GAIN = 0.3
#: A trajectory may start this far [rad] from the measured joint state (tracking lag).
START_TOLERANCE = 0.05
#: IK succeeds when the TCP is this close to the target: metres and radians.
IK_POSITION_TOLERANCE = 1e-5
IK_ORIENTATION_TOLERANCE = 1e-4
#: Damped-least-squares settings: iterations per attempt, random restarts, damping, step cap.
IK_MAX_ITERATIONS = 60
IK_RESTARTS = 12
IK_BRANCH_DRAWS = 30  # random draws per restart to find a start on the IK branch
IK_DAMPING = 1e-3
IK_MAX_STEP = 0.4  # rad, largest joint step per iteration
#: A solution within this joint distance [rad] of the seed is taken without further restarts.
IK_NEAR_SEED = 1.0
#: An attempt still this far [m] from the target after this many iterations is abandoned.
IK_GIVE_UP_AFTER = 25
IK_GIVE_UP_ERROR = 0.01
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


def pose_from_matrix(t: np.ndarray) -> Pose:
    """The :class:`Pose` of a 4 × 4 homogeneous transform."""
    r = t[:3, :3]
    # Shepperd's method: robust quaternion from a rotation matrix, (x, y, z, w)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = (0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s)
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = ((r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s)
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = ((r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s)
    return Pose(t[:3, 3].copy(), np.array(q))


def _rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotation vector (world frame) that turns ``r`` into ``r_target``."""
    e = r_target @ r.T
    cos = max(-1.0, min(1.0, (e[0, 0] + e[1, 1] + e[2, 2] - 1.0) / 2.0))
    angle = math.acos(cos)
    v = np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    if angle < 1e-9:
        return 0.5 * v
    if angle > math.pi - 1e-4:  # near a half turn the skew part vanishes: use the symmetric part
        b = (e + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(b)))
        axis = b[:, k] / math.sqrt(max(b[k, k], 1e-12))
        if axis @ v < 0:
            axis = -axis
        return angle * axis / np.linalg.norm(axis)
    return angle / (2.0 * math.sin(angle)) * v


class JointRecorder:
    """Measured joint positions and velocities at every physics step while it is recording.

    The world runs callbacks before each step, so each sample is the state the previous step
    produced; :meth:`stop` adds the latest state so that no step is missed.
    """

    def __init__(self, arm: "PyBulletArm"):
        self._arm = arm
        self._t: list[float] = []
        self._q: list[np.ndarray] = []
        self._qd: list[np.ndarray] = []
        self.recording = True
        arm.world.add_step_callback(self._sample)

    def _sample(self, world: World) -> None:
        self._t.append(world.time)
        q, qd = self._arm._joint_state()
        self._q.append(q)
        self._qd.append(qd)

    def stop(self) -> "JointRecorder":
        if self.recording:
            self._arm.world.remove_step_callback(self._sample)
            self._sample(self._arm.world)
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
    model:
        The arm's description (default: the UR3 with its gripper).
    base_pose:
        Pose of DH frame 0 in the world.
    initial_positions:
        Joint configuration to start from (default: all zeros).
    seed:
        Seed of the IK restarts' random generator (IK answers are deterministic).
    ik_branch:
        ``ik_branch(q, frames) -> bool`` (``frames``: world poses of DH frames ``0 … n``): IK only
        returns configurations it accepts.  A scene uses it to keep the arm on one kinematic
        branch clear of its table (see :func:`scenes.robots.ur3.ur3_branch`), so consecutive IK
        answers never flip the elbow or wrist through the workspace.
    """

    def __init__(self, world: World, model: ArmModel | None = None, base_pose: Pose | None = None,
                 initial_positions=None, seed: int = 0,
                 ik_branch: Callable[[np.ndarray, list], bool] | None = None):
        self.world = world
        self.model = model if model is not None else ur3_model()
        self.name = self.model.name
        self.joint_names = tuple(self.model.joint_names)
        self.limits: JointLimits = self.model.limits
        base_pose = base_pose if base_pose is not None else Pose(np.zeros(3))
        self.base_pose = base_pose
        self.chain = self.model.chain(base_pose.matrix())
        self._ik_seed = int(seed)
        self.ik_branch = ik_branch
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
        self._kp = [POSITION_GAIN] * dof
        self._kd = [1.0] * dof
        q0 = np.zeros(dof) if initial_positions is None else self._as_q(initial_positions, "initial_positions")
        if not self.limits.contains(q0):
            raise ConfigurationError(f"initial joint positions {np.round(q0, 4).tolist()} lie outside the joint limits")
        for idx, value in zip(self.joint_indices, q0):
            p.resetJointState(self.body, idx, float(value), 0.0, physicsClientId=world.client)
        self._trajectory = None
        self._t_start = 0.0
        self._next_q: np.ndarray | None = None
        self._hold(q0)
        spec = self.model.gripper
        if spec is not None:
            self.gripper = PyBulletGripper(world, self.body, self.links["finger_left"],
                                           self.links["finger_right"], spec)
            self.gripper.reset(spec.max_width)
        else:
            self.gripper = None
        self.cameras: dict[str, Camera] = {}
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
        return pose_from_matrix(self.chain.tcp(self._as_q(q)))

    def link_pose(self, link: str) -> Pose:
        """Pose of a URDF link's frame as PyBullet currently has it (for checks and cameras)."""
        s = p.getLinkState(self.body, self.links[link], computeForwardKinematics=True,
                           physicsClientId=self.world.client)
        return Pose(np.array(s[4]), np.array(s[5]))

    def _solve_from(self, start: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Damped least squares from ``start``; returns (q, position error, orientation error)."""
        q = start.copy()
        lower, upper = self.limits.lower, self.limits.upper
        p_t, r_t = target[:3, 3], target[:3, :3]
        ep = er = math.inf
        eye6 = np.eye(6)
        for iteration in range(IK_MAX_ITERATIONS):
            tcp, jac = self.chain.tcp_and_jacobian(q)
            e = np.concatenate([p_t - tcp[:3, 3], _rotation_error(r_t, tcp[:3, :3])])
            ep, er = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if ep < 0.05 * IK_POSITION_TOLERANCE and er < 0.05 * IK_ORIENTATION_TOLERANCE:
                break
            if iteration >= IK_GIVE_UP_AFTER and ep > IK_GIVE_UP_ERROR:  # stuck far away: restart
                break
            # damping grows with the error: robust far away, Gauss–Newton-fast close in
            lam2 = IK_DAMPING * min(1.0, ep + er) + 1e-9
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * eye6, e)
            step = float(np.max(np.abs(dq)))
            if step > IK_MAX_STEP:
                dq *= IK_MAX_STEP / step
            q = np.clip(q + dq, lower, upper)
        return q, ep, er

    def _nearest_alias(self, q: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Add whole turns to each joint to bring it closest to the seed within the limits."""
        two_pi = 2.0 * math.pi
        k = np.round((seed - q) / two_pi)
        out = q + k * two_pi
        for _ in range(2):
            out = np.where(out > self.limits.upper, out - two_pi, out)
            out = np.where(out < self.limits.lower, out + two_pi, out)
        return out

    def _on_branch(self, q: np.ndarray) -> bool:
        return self.ik_branch is None or bool(self.ik_branch(q, self.chain.frames(q)))

    def _random_start(self, rng: np.random.Generator) -> np.ndarray:
        """A random configuration, on the IK branch if a few draws find one (solutions tend to
        stay on the branch they start from, so this raises the hit rate of restarts)."""
        for _ in range(IK_BRANCH_DRAWS):
            q = rng.uniform(-math.pi, math.pi, self.limits.dof)
            if self._on_branch(q):
                return q
        return q

    def inverse_kinematics(self, pose: Pose, seed=None) -> np.ndarray:
        """Joint positions that put the TCP at ``pose``, nearest ``seed`` (default: the current ones).

        Damped least squares on the numpy DH model from the seed, then from seeded random
        restarts; whole turns are added or removed per joint to come closest to the seed.
        With an ``ik_branch`` the first solution on it is the answer.  Raises
        :class:`~skills.errors.UnreachableError` when none is found within the tolerances.
        """
        target = pose.matrix()
        if not np.all(np.isfinite(target)):
            raise ConfigurationError(f"target pose must be finite, got {pose}")
        seed = self.joint_positions() if seed is None else self._as_q(seed, "seed")
        seed = np.clip(seed, self.limits.lower, self.limits.upper)
        # a target farther from the shoulder than the stretched arm is refused at once
        shoulder = self.chain.frames(np.zeros(self.limits.dof))[1][:3, 3]
        reach = sum(math.hypot(j.a, j.d) for j in self.chain.joints[1:]) + float(
            np.linalg.norm(self.chain.flange_from_tcp[:3, 3]))
        distance = float(np.linalg.norm(target[:3, 3] - shoulder))
        if distance > reach:
            raise UnreachableError(
                f"{self.name} cannot reach position {np.round(pose.position, 3).tolist()} m: it is "
                f"{distance:.3f} m from the shoulder, beyond the arm's reach of {reach:.3f} m")
        rng = np.random.default_rng(self._ik_seed)
        best: tuple[float, np.ndarray] | None = None
        closest_error = (math.inf, math.inf)
        rejected = 0
        starts = itertools.chain([seed], (self._random_start(rng) for _ in range(IK_RESTARTS)))  # lazy
        for attempt, start in enumerate(starts):
            q, ep, er = self._solve_from(start, target)
            if ep <= IK_POSITION_TOLERANCE and er <= IK_ORIENTATION_TOLERANCE:
                q = self._nearest_alias(q, seed)
                if not (self.limits.contains(q) and self._on_branch(q)):
                    rejected += 1
                    continue
                cost = float(np.linalg.norm(q - seed))
                if best is None or cost < best[0]:
                    best = (cost, q)
                # a branch leaves one solution up to whole turns (taken nearest the seed above)
                if cost < IK_NEAR_SEED or self.ik_branch is not None:
                    break
            elif ep + er < sum(closest_error):
                closest_error = (ep, er)
        if best is None and rejected:
            raise UnreachableError(
                f"{self.name} reaches position {np.round(pose.position, 3).tolist()} m only outside its "
                f"allowed kinematic branch ({getattr(self.ik_branch, '__doc__', '') or 'ik_branch'})")
        if best is None:
            raise UnreachableError(
                f"no configuration of {self.name} within its joint limits reaches position "
                f"{np.round(pose.position, 3).tolist()} m with orientation (x, y, z, w) "
                f"{np.round(pose.orientation, 3).tolist()}; closest attempt missed by "
                f"{closest_error[0] * 1000:.1f} mm and {closest_error[1]:.3f} rad")
        return best[1]

    # -- motion ----------------------------------------------------------------------------
    def _hold(self, q: np.ndarray) -> None:
        p.setJointMotorControlArray(self.body, self.joint_indices, p.POSITION_CONTROL,
                                    targetPositions=q.tolist(), targetVelocities=[0.0] * len(q),
                                    positionGains=self._kp, velocityGains=self._kd, forces=self._forces,
                                    physicsClientId=self.world.client)

    def _start(self, trajectory) -> None:
        self._trajectory = trajectory
        self._t_start = self.world.time
        self._next_q = None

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
        self._start(trajectory)

    def is_executing(self) -> bool:
        return self._trajectory is not None and self.world.time - self._t_start < float(self._trajectory.duration)

    def stop(self) -> None:
        if self._trajectory is not None:
            t = self.world.time - self._t_start
            q, qd, qdd = (np.asarray(x, dtype=float) for x in self._trajectory.at(t))
        else:
            q, qd = self._joint_state()
            qdd = np.zeros_like(q)
        self._start(plan_stop(q, qd, qdd, self.limits))

    def _on_step(self, world: World) -> None:
        traj = self._trajectory
        if traj is None:
            return
        dt = world.timestep
        t = world.time - self._t_start
        duration = float(traj.duration)
        if t >= duration:
            self._trajectory = None
            self._hold(np.clip(np.asarray(traj.at(duration)[0], dtype=float), self.limits.lower, self.limits.upper))
            return
        q = self._next_q if self._next_q is not None else np.asarray(traj.at(t)[0], dtype=float)
        q_next = np.asarray(traj.at(min(t + dt, duration))[0], dtype=float)
        self._next_q = q_next
        # position target: where the arm should be now; feed-forward: the secant velocity that
        # lands on the next sample after this step (semi-implicit Euler integrates velocity).
        q = np.clip(q, self.limits.lower, self.limits.upper)
        qd_ff = (np.clip(q_next, self.limits.lower, self.limits.upper) - q) / dt
        p.setJointMotorControlArray(self.body, self.joint_indices, p.POSITION_CONTROL,
                                    targetPositions=q.tolist(), targetVelocities=qd_ff.tolist(),
                                    positionGains=self._kp, velocityGains=self._kd, forces=self._forces,
                                    physicsClientId=world.client)
