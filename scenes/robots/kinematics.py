"""Inverse kinematics of a DH arm, in numpy: no simulator needed (a real-robot driver can use it).

Forward kinematics and the Jacobian come from :class:`scenes.robots.dh.DHChain`; this module
solves the inverse problem on that chain by damped least squares with seeded random restarts,
keeps whole turns per joint nearest the seed, and (optionally) accepts only configurations on
one kinematic branch.  Every setting sits in :class:`IKSettings`; a robot file gives its own
(``ArmModel.ik``) next to its DH table, and its branch test (``ArmModel.branch``).

    ik = InverseKinematics(model.chain(world_from_base), model.limits, model.ik,
                           branch=model.branch(floor_z=0.0), name=model.title)
    q = ik.solve(pose, seed=q_now)
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from scenes.robots.dh import DHChain, ScalarChain
from skills.errors import ConfigurationError, UnreachableError
from skills.robot import JointLimits, Pose

__all__ = ["IKSettings", "InverseKinematics", "BranchTest", "pose_from_matrix", "pose_error", "rotation_error"]

#: ``branch(q, frames) -> bool`` with ``frames`` the world poses of DH frames ``0 … n``.
BranchTest = Callable[[np.ndarray, list], bool]


@dataclass(frozen=True)
class IKSettings:
    """Settings of the damped-least-squares solver (metres, radians).

    position_tolerance, orientation_tolerance:
        A solution puts the TCP this close to the target (m, rad).
    max_iterations:
        Gauss–Newton steps per attempt.
    restarts:
        Seeded random restarts after the attempt from the seed.
    branch_draws:
        Random draws per restart to find a start on the branch (solutions tend to stay on the
        branch they start from).
    damping:
        Levenberg damping ``λ²`` at an error of 1 (it shrinks with the error).
    max_step:
        Largest joint step per iteration (rad).
    near_seed:
        Without a branch test, a solution within this joint distance of the seed ends the
        search (rad).
    give_up_after, give_up_error:
        An attempt still ``give_up_error`` metres away after ``give_up_after`` iterations is
        abandoned for the next restart.
    restart_range:
        Random starts are drawn uniformly from ``[-restart_range, restart_range]`` per joint,
        cut to the joint's limits (rad).
    seed:
        Seed of the restarts' random generator (so IK answers are deterministic).
    """

    position_tolerance: float = 1e-5
    orientation_tolerance: float = 1e-4
    max_iterations: int = 60
    restarts: int = 12
    branch_draws: int = 30
    damping: float = 1e-3
    max_step: float = 0.4
    near_seed: float = 1.0
    give_up_after: int = 25
    give_up_error: float = 0.01
    restart_range: float = math.pi
    seed: int = 0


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


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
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


def pose_error(p_t, r_t, rot, pos) -> tuple[list[float], float, float]:
    """The 6-vector error (position, rotation vector) of a TCP against a target, and its two norms.

    ``p_t``, ``r_t``, ``rot``, ``pos``: target position and rotation rows, TCP rotation rows and
    position, all as floats.  Within a quarter turn the rotation vector is computed here in
    floats (``θ / (2 sin θ) · v`` with ``|v| = 2 sin θ``, the same formula); beyond, by
    :func:`rotation_error`.
    """
    e0, e1, e2 = p_t[0] - pos[0], p_t[1] - pos[1], p_t[2] - pos[2]
    # E = R_t Rᵀ: E_ij = a_i · b_j (rows a of the target, b of the TCP), written out
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = r_t
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = rot
    v0 = (a20 * b10 + a21 * b11 + a22 * b12) - (a10 * b20 + a11 * b21 + a12 * b22)
    v1 = (a00 * b20 + a01 * b21 + a02 * b22) - (a20 * b00 + a21 * b01 + a22 * b02)
    v2 = (a10 * b00 + a11 * b01 + a12 * b02) - (a00 * b10 + a01 * b11 + a02 * b12)
    trace = ((a00 * b00 + a01 * b01 + a02 * b02) + (a10 * b10 + a11 * b11 + a12 * b12)
             + (a20 * b20 + a21 * b21 + a22 * b22))
    if trace > 1.0:  # cos θ > 0
        sv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        scale = 0.5 if sv < 1e-12 else math.atan2(sv / 2.0, (trace - 1.0) / 2.0) / sv
        r0, r1, r2 = scale * v0, scale * v1, scale * v2
    else:
        r0, r1, r2 = (float(x) for x in rotation_error(np.array(r_t), np.array(rot)))
    return ([e0, e1, e2, r0, r1, r2], math.sqrt(e0 * e0 + e1 * e1 + e2 * e2),
            math.sqrt(r0 * r0 + r1 * r1 + r2 * r2))


class InverseKinematics:
    """Damped-least-squares IK on a :class:`DHChain` within joint limits, on an optional branch.

    Parameters
    ----------
    chain:
        The arm's kinematics in the world frame (``ArmModel.chain(world_from_base)``).
    limits:
        Joint limits; answers lie within ``limits.lower … limits.upper``.
    settings:
        Solver settings (the robot file's ``ArmModel.ik``).
    branch:
        ``branch(q, frames) -> bool``: only configurations it accepts are answers.  Keeping one
        kinematic branch makes consecutive answers continuous, so no move flips the arm.
    name:
        How errors name the arm.
    """

    def __init__(self, chain: DHChain, limits: JointLimits, settings: IKSettings = IKSettings(),
                 branch: BranchTest | None = None, name: str = "the arm"):
        if limits.dof != chain.dof:
            raise ConfigurationError(f"{name}: {limits.dof} joint limits for a chain of {chain.dof} joints")
        self.chain = chain
        self.limits = limits
        self.settings = settings
        self.branch = branch
        self.name = name
        self._scalar = ScalarChain(chain)
        shoulder = chain.frames(np.zeros(chain.dof))[1][:3, 3]
        #: DH frame 1 and the length of the stretched arm beyond it (a quick refusal test).
        self.shoulder = shoulder
        self.reach = sum(math.hypot(j.a, j.d) for j in chain.joints[1:]) + float(
            np.linalg.norm(chain.flange_from_tcp[:3, 3]))

    def _check_q(self, q, what: str) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape[0] != self.limits.dof or not np.all(np.isfinite(q)):
            raise ConfigurationError(f"{what} must be {self.limits.dof} finite joint values, got {q.tolist()}")
        return q

    def solve_from(self, start: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Damped least squares from ``start`` towards the 4 × 4 ``target``: (q, position error, orientation error)."""
        s = self.settings
        q = start.copy()
        lower, upper = self.limits.lower, self.limits.upper
        rows = target.tolist()  # the target in floats, once
        p_t, r_t = (rows[0][3], rows[1][3], rows[2][3]), (rows[0][:3], rows[1][:3], rows[2][:3])
        ep = er = math.inf
        eye6 = np.eye(6)
        fast = self._scalar
        for iteration in range(s.max_iterations):
            # the TCP, its error and the Jacobian in plain floats (ScalarChain, pose_error): on six
            # joints numpy's per-call overhead, not the arithmetic, was the cost of every iteration
            axes, rot, pos = fast.frames(q.tolist())
            e, ep, er = pose_error(p_t, r_t, rot, pos)
            if ep < 0.05 * s.position_tolerance and er < 0.05 * s.orientation_tolerance:
                break
            if iteration >= s.give_up_after and ep > s.give_up_error:  # stuck far away: restart
                break
            # damping grows with the error: robust far away, Gauss–Newton-fast close in
            lam2 = s.damping * min(1.0, ep + er) + 1e-9
            jac = fast.jacobian(axes, pos)
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * eye6, np.array(e))
            step = float(np.max(np.abs(dq)))
            if step > s.max_step:
                dq *= s.max_step / step
            q = np.clip(q + dq, lower, upper)
        return q, ep, er

    def nearest_alias(self, q: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Add whole turns to each joint to bring it closest to the seed within the limits."""
        two_pi = 2.0 * math.pi
        k = np.round((seed - q) / two_pi)
        out = q + k * two_pi
        for _ in range(2):
            out = np.where(out > self.limits.upper, out - two_pi, out)
            out = np.where(out < self.limits.lower, out + two_pi, out)
        return out

    def on_branch(self, q: np.ndarray) -> bool:
        return self.branch is None or bool(self.branch(q, self.chain.frames(q)))

    def random_start(self, rng: np.random.Generator) -> np.ndarray:
        """A random configuration, on the branch if a few draws find one."""
        r = self.settings.restart_range
        low, high = np.maximum(self.limits.lower, -r), np.minimum(self.limits.upper, r)
        for _ in range(self.settings.branch_draws):
            q = rng.uniform(low, high, self.limits.dof)
            if self.on_branch(q):
                return q
        return q

    def solve(self, pose: Pose, seed) -> np.ndarray:
        """Joint positions that put the TCP at ``pose``, nearest ``seed``.

        Damped least squares from the seed, then from seeded random restarts; whole turns are
        added or removed per joint to come closest to the seed.  With a branch test the first
        solution on the branch is the answer.  Raises :class:`~skills.errors.UnreachableError`
        when none is found within the tolerances.
        """
        s = self.settings
        target = pose.matrix()
        if not np.all(np.isfinite(target)):
            raise ConfigurationError(f"target pose must be finite, got {pose}")
        seed = np.clip(self._check_q(seed, "seed"), self.limits.lower, self.limits.upper)
        # a target farther from the shoulder than the stretched arm is refused at once
        distance = float(np.linalg.norm(target[:3, 3] - self.shoulder))
        if distance > self.reach:
            raise UnreachableError(
                f"{self.name} cannot reach position {np.round(pose.position, 3).tolist()} m: it is "
                f"{distance:.3f} m from the shoulder, beyond the arm's reach of {self.reach:.3f} m")
        best: tuple[float, np.ndarray] | None = None
        closest_error = (math.inf, math.inf)
        rejected = 0

        def restarts():
            # the restarts' generator, seeded afresh for every target, is made only when the attempt
            # from the seed fails (most targets of a straight line): the same draws as before
            rng = np.random.default_rng(s.seed)
            for _ in range(s.restarts):
                yield self.random_start(rng)

        starts = itertools.chain([seed], restarts())  # lazy
        for start in starts:
            q, ep, er = self.solve_from(start, target)
            if ep <= s.position_tolerance and er <= s.orientation_tolerance:
                q = self.nearest_alias(q, seed)
                if not (self.limits.contains(q) and self.on_branch(q)):
                    rejected += 1
                    continue
                cost = float(np.linalg.norm(q - seed))
                if best is None or cost < best[0]:
                    best = (cost, q)
                # a branch leaves one solution up to whole turns (taken nearest the seed above)
                if cost < s.near_seed or self.branch is not None:
                    break
            elif ep + er < sum(closest_error):
                closest_error = (ep, er)
        if best is None and rejected:
            raise UnreachableError(
                f"{self.name} reaches position {np.round(pose.position, 3).tolist()} m only outside its "
                f"allowed kinematic branch ({getattr(self.branch, '__doc__', '') or 'ik_branch'})")
        if best is None:
            raise UnreachableError(
                f"no configuration of {self.name} within its joint limits reaches position "
                f"{np.round(pose.position, 3).tolist()} m with orientation (x, y, z, w) "
                f"{np.round(pose.orientation, 3).tolist()}; closest attempt missed by "
                f"{closest_error[0] * 1000:.1f} mm and {closest_error[1]:.3f} rad")
        return best[1]
