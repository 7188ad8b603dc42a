"""Pure-numpy kinematics of the Barrett WAM: forward kinematics from its DH table and an
inverse kinematics that spends the seventh joint (the arm's one-dimensional null space) on
staying away from the joint limits.

The WAM is redundant for a 6-D pose: every reachable pose has a one-parameter family of
configurations (the elbow swings about the shoulder-wrist line).  :class:`WamKinematics` solves
the pose with damped least squares and, in the Jacobian's null space, descends the
joint-limit cost

    H(q) = 1/2 · Σ_i ((q_i − m_i) / (u_i − l_i))²      (m_i: the middle of joint i's range)

so among all configurations that reach the pose it drifts to the one most centred in its
ranges (Liégeois' gradient projection).  No PyBullet, no simulator state: the same functions
serve a real arm's driver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenes.robots.dh import DHChain
from scenes.robots.kinematics import rotation_error
from scenes.robots.wam import WAM_HOME, wam_chain
from skills.errors import ConfigurationError, UnreachableError

__all__ = ["IKSolution", "WamKinematics", "limit_cost", "limit_margin", "rotation_error",
           "IK_POSITION_TOLERANCE", "IK_ORIENTATION_TOLERANCE"]

# --- the solver's settings (one place) ------------------------------------------------------
#: A pose counts as reached within these errors: metres and radians.
IK_POSITION_TOLERANCE = 1e-6
IK_ORIENTATION_TOLERANCE = 1e-5
#: Iterations per start, seeded random restarts after the seed and the home pose fail.
IK_MAX_ITERATIONS = 200
IK_RESTARTS = 8
#: Damping of the least-squares step (scaled by the error, so it vanishes near the answer).
IK_DAMPING = 1e-2
#: Largest joint step per iteration [rad].
IK_MAX_STEP = 0.3
#: While tracking, an answer this close to the target is taken as it is [m, rad].
TRACK_POSITION_TOLERANCE = 1e-7
TRACK_ORIENTATION_TOLERANCE = 1e-6
#: Fraction of Newton's step on H along the null direction taken per iteration.
NULL_SPACE_GAIN = 0.8
#: The same fraction while tracking a moving target (slow drift, no visible elbow swing).
NULL_SPACE_TRACK_GAIN = 0.05
#: The null-space motion has settled when its step is below this [rad].
NULL_SPACE_SETTLED = 1e-7
#: :meth:`WamKinematics.track_step` takes its one Newton step only for errors below these
#: (a target that moved this little since the last answer) [m, rad]; beyond, :meth:`track`.
TRACK_STEP_MAX_POSITION_ERROR = 0.005
TRACK_STEP_MAX_ORIENTATION_ERROR = 0.05


def limit_cost(q, lower, upper) -> float:
    """The joint-limit cost H(q) above (0 at the middle of every range)."""
    q, lower, upper = (np.asarray(x, dtype=float) for x in (q, lower, upper))
    return float(0.5 * np.sum(((q - (lower + upper) / 2.0) / (upper - lower)) ** 2))


def limit_margin(q, lower, upper) -> float:
    """The smallest distance [rad] of any joint from either of its limits."""
    q = np.asarray(q, dtype=float)
    return float(np.min(np.minimum(q - np.asarray(lower), np.asarray(upper) - q)))


@dataclass(frozen=True)
class IKSolution:
    """An IK answer: the joints, the errors left, and how far the nearest joint is from a limit."""

    q: np.ndarray
    position_error: float
    orientation_error: float
    limit_margin: float
    iterations: int


class WamKinematics:
    """Forward and inverse kinematics of a WAM placed at ``world_from_base`` (4 × 4).

    Parameters
    ----------
    world_from_base:
        Pose of the WAM's DH frame 0 in the world (default: the identity).
    seed:
        Seed of the random restarts (answers are deterministic).
    null_space:
        Descend the joint-limit cost in the null space (``False``: plain damped least squares,
        for comparison).
    """

    def __init__(self, world_from_base: np.ndarray | None = None, seed: int = 0, null_space: bool = True):
        self.chain: DHChain = wam_chain(world_from_base)
        self.lower, self.upper = self.chain.lower, self.chain.upper
        self._mid = (self.lower + self.upper) / 2.0
        self._span2 = (self.upper - self.lower) ** 2
        self.seed = int(seed)
        self.null_space = bool(null_space)

    @property
    def dof(self) -> int:
        return self.chain.dof

    def forward(self, q) -> np.ndarray:
        """World pose (4 × 4) of the TCP (the magnet's face)."""
        return self.chain.tcp(q)

    def flange(self, q) -> np.ndarray:
        return self.chain.flange(q)

    def _null_step(self, q: np.ndarray, jac: np.ndarray) -> np.ndarray:
        """Newton's step on H along the Jacobian's null direction (the self-motion of the elbow)."""
        _, sv, vt = np.linalg.svd(jac)
        if sv[-1] < 1e-6:  # near a singularity the null space is not one-dimensional: skip
            return np.zeros(self.dof)
        n = vt[-1]
        grad = (q - self._mid) / self._span2
        curvature = float(n @ (n / self._span2))
        t = -float(grad @ n) / curvature * NULL_SPACE_GAIN
        return np.clip(t, -IK_MAX_STEP, IK_MAX_STEP) * n

    def _iterate(self, start: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float, float, int]:
        q = np.clip(start, self.lower, self.upper)
        p_t, r_t = target[:3, 3], target[:3, :3]
        ep = er = math.inf
        n = self.dof
        for iteration in range(1, IK_MAX_ITERATIONS + 1):
            tcp, jac = self.chain.tcp_and_jacobian(q)
            e = np.concatenate([p_t - tcp[:3, 3], rotation_error(r_t, tcp[:3, :3])])
            ep, er = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            lam2 = (IK_DAMPING * min(1.0, ep + er)) ** 2 + 1e-12
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), e)
            null_step = 0.0
            if self.null_space:
                dn = self._null_step(q, jac)
                null_step = float(np.max(np.abs(dn)))
                dq = dq + dn
            if ep < IK_POSITION_TOLERANCE * 0.1 and er < IK_ORIENTATION_TOLERANCE * 0.1 and (
                    null_step < NULL_SPACE_SETTLED):
                break
            step = float(np.max(np.abs(dq)))
            if step > IK_MAX_STEP:
                dq *= IK_MAX_STEP / step
            q = np.clip(q + dq, self.lower, self.upper)
        tcp = self.chain.tcp(q)
        ep = float(np.linalg.norm(p_t - tcp[:3, 3]))
        er = float(np.linalg.norm(rotation_error(r_t, tcp[:3, :3])))
        return q, ep, er, iteration

    def inverse(self, target, seed=None, max_restarts: int = IK_RESTARTS) -> IKSolution:
        """Joints that put the TCP at ``target`` (4 × 4), starting from ``seed`` (default: home).

        Tries the seed, then the home pose, then ``max_restarts`` seeded random starts; raises
        :class:`~skills.errors.UnreachableError` with the closest miss when none converges.
        """
        target = np.asarray(target, dtype=float)
        if target.shape != (4, 4) or not np.all(np.isfinite(target)):
            raise ConfigurationError("an IK target must be a finite 4 x 4 homogeneous transform")
        home = np.array(WAM_HOME)
        seed = home if seed is None else np.asarray(seed, dtype=float).reshape(-1)
        if seed.shape[0] != self.dof or not np.all(np.isfinite(seed)):
            raise ConfigurationError(f"an IK seed must be {self.dof} finite joint values")
        rng = np.random.default_rng(self.seed)
        starts = [seed, home] + [rng.uniform(self.lower, self.upper) for _ in range(max_restarts)]
        closest = (math.inf, math.inf)
        for start in starts:
            q, ep, er, it = self._iterate(start, target)
            if ep <= IK_POSITION_TOLERANCE and er <= IK_ORIENTATION_TOLERANCE:
                return IKSolution(q, ep, er, limit_margin(q, self.lower, self.upper), it)
            if ep + er < sum(closest):
                closest = (ep, er)
        raise UnreachableError(
            f"no WAM configuration within its joint limits reaches position "
            f"{np.round(target[:3, 3], 3).tolist()} m with the asked orientation; closest attempt missed by "
            f"{closest[0] * 1000:.1f} mm and {closest[1]:.3f} rad")

    def track(self, target, q_previous, iterations: int = 3) -> IKSolution:
        """A few iterations from the previous answer: the cheap IK of a continuously moving target.

        Falls back to :meth:`inverse` when these do not converge.
        """
        target = np.asarray(target, dtype=float)
        q = np.asarray(q_previous, dtype=float).copy()
        p_t, r_t = target[:3, 3], target[:3, :3]
        # one Jacobian serves the null-space drift and the first task step (the drift moves q by
        # far less than the Jacobian changes over); later iterations, rarely needed, make their own
        tcp, jac = self.chain.tcp_and_jacobian(q)
        # the null-space drift once per call, so that its rate does not depend on how many
        # iterations the task needs (a varying drift would put jerk spikes on the joints)
        drift = NULL_SPACE_TRACK_GAIN * self._null_step(q, jac) if self.null_space else 0.0
        ep = er = math.inf
        for k in range(iterations):
            e = np.concatenate([p_t - tcp[:3, 3], rotation_error(r_t, tcp[:3, :3])])
            ep, er = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if k > 0 and ep < TRACK_POSITION_TOLERANCE and er < TRACK_ORIENTATION_TOLERANCE:
                break
            if k > 0:
                jac = self.chain.tcp_and_jacobian(q)[1]
            # minimum-norm step: no motion of its own in the null space
            step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-12 * np.eye(6), e)
            q = np.clip(q + step + drift, self.lower, self.upper)
            drift = 0.0
            tcp = self.chain.tcp(q)  # forward kinematics only, to check the step
        else:
            ep = float(np.linalg.norm(p_t - tcp[:3, 3]))
            er = float(np.linalg.norm(rotation_error(r_t, tcp[:3, :3])))
        if ep > 1e-5 or er > 1e-4:
            return self.inverse(target, seed=q_previous)
        return IKSolution(q, ep, er, limit_margin(q, self.lower, self.upper), iterations)

    def track_step(self, target, q_previous) -> np.ndarray:
        """One Newton step from the previous answer: the IK of a control stream whose target
        moves a little each cycle (the camera arm's, 120 Hz).

        :meth:`track` checks each step with forward kinematics and iterates; here the error is
        measured only once, at the previous answer, so whatever its step left is simply part of
        the next cycle's error (Newton's residual, quadratic in the target's motion per cycle:
        micrometres at the magnet's 0.65 mm per cycle).  One Jacobian and one linear solve per
        call serve the task step and the null-space drift: with ``A = J Jᵀ`` the projector onto
        the null direction ``n`` is ``N = I − Jᵀ A⁻¹ J = n nᵀ``, so the drift of :meth:`track`,
        ``−g (∇H·n) n / (nᵀ W n)``, is ``−g N ∇H / Σ W_i N_ii`` (no SVD).  A target farther than
        ``TRACK_STEP_MAX_*`` from the previous answer (a jump) goes to :meth:`track`.
        """
        target = np.asarray(target, dtype=float)
        q = np.asarray(q_previous, dtype=float)
        tcp, jac = self.chain.tcp_and_jacobian(q)
        e = np.empty(6)
        e[:3] = target[:3, 3] - tcp[:3, 3]
        e[3:] = rotation_error(target[:3, :3], tcp[:3, :3])
        ep, er = math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2), math.sqrt(e[3] ** 2 + e[4] ** 2 + e[5] ** 2)
        if ep > TRACK_STEP_MAX_POSITION_ERROR or er > TRACK_STEP_MAX_ORIENTATION_ERROR:
            return self.track(target, q).q
        a = jac @ jac.T
        a[np.diag_indices(6)] += 1e-12
        if not self.null_space:
            return np.clip(q + jac.T @ np.linalg.solve(a, e), self.lower, self.upper)
        grad = (q - self._mid) / self._span2
        rhs = np.empty((6, 2 + self.dof))
        rhs[:, 0], rhs[:, 1], rhs[:, 2:] = e, jac @ grad, jac
        sol = np.linalg.solve(a, rhs)
        step = jac.T @ sol[:, 0]
        n_grad = grad - jac.T @ sol[:, 1]                     # N ∇H
        n_diag = 1.0 - np.einsum("ij,ij->j", jac, sol[:, 2:])  # N_ii = n_i²
        trace = float(n_diag.sum())  # 1 while the null space is one-dimensional
        if trace < 1.5:  # (near a singularity it is not: no drift, as in _null_step)
            curvature = float(n_diag @ (1.0 / self._span2))
            along = math.sqrt(max(0.0, float(grad @ n_grad)))  # |∇H · n|
            scale = NULL_SPACE_GAIN / curvature
            if along * scale > IK_MAX_STEP:
                scale = IK_MAX_STEP / along
            step -= NULL_SPACE_TRACK_GAIN * scale * n_grad
        return np.clip(q + step, self.lower, self.upper)
