"""Kinematics of the Barrett WAM without the simulator: forward kinematics from its DH table and
an inverse kinematics that spends the seventh joint (the arm's one-dimensional null space) on
staying away from the joint limits.  Numpy, and plain floats in the tracking IK
(:meth:`WamKinematics.track` and :meth:`WamKinematics.track_step`, which the magnet rig calls
at every physics step).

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
import operator
from dataclasses import dataclass

import numpy as np

from scipy.linalg.lapack import dposv as _posv

from scenes.robots.dh import DHChain, ScalarChain
from scenes.robots.kinematics import pose_error, rotation_error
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


_REGULARISER = 1e-12 * np.eye(6)


def _pinv_transpose(jac: np.ndarray) -> np.ndarray:
    """``(J Jᵀ + ε I)⁻¹ J`` (so ``J⁺ = `` its transpose) by one Cholesky solve (LAPACK ``posv``)."""
    c, x, info = _posv(jac @ jac.T + _REGULARISER, jac)
    if info != 0:  # not positive definite: only at an exact singularity; least squares then
        return np.linalg.lstsq(jac @ jac.T + _REGULARISER, jac, rcond=None)[0]
    return x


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
        self._scalar = ScalarChain(self.chain)
        self._inv_span2 = (1.0 / self._span2).tolist()
        self._tracked: np.ndarray | None = None  # track()'s last answer and its first step's residual
        self._residual = [0.0] * 6

    @property
    def dof(self) -> int:
        return self.chain.dof

    def forward(self, q) -> np.ndarray:
        """World pose (4 × 4) of the TCP (the magnet's face)."""
        return self.chain.tcp(q)

    def flange(self, q) -> np.ndarray:
        return self.chain.flange(q)

    def _null_step(self, q: np.ndarray, jac: np.ndarray, jac_pinv_t: np.ndarray | None = None) -> np.ndarray:
        """Newton's step on H along the Jacobian's null direction (the self-motion of the elbow).

        The direction is a column of the null-space projector ``I − J⁺J`` (rank one for a 6 × 7
        Jacobian of full rank), which costs one linear solve instead of an SVD;
        ``jac_pinv_t`` is ``(J Jᵀ)⁻¹ J`` when the caller has it already.
        """
        if jac_pinv_t is None:
            jac_pinv_t = _pinv_transpose(jac)
        diag = 1.0 - np.einsum("ij,ij->j", jac, jac_pinv_t)  # the projector's diagonal
        if float(diag.sum()) > 1.25:  # near a singularity the null space is not one-dimensional: skip
            return np.zeros(self.dof)
        k = int(np.argmax(diag))
        n = -(jac.T @ jac_pinv_t[:, k])  # the projector's column k ...
        n[k] += 1.0
        n /= math.sqrt(float(diag[k]))  # ... normalised
        grad = (q - self._mid) / self._span2
        curvature = float(n @ (n / self._span2))
        t = -float(grad @ n) / curvature * NULL_SPACE_GAIN
        return min(IK_MAX_STEP, max(-IK_MAX_STEP, t)) * n

    def _iterate(self, start: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float, float, int]:
        q = np.clip(start, self.lower, self.upper)
        p_t, r_t = tuple(map(float, target[:3, 3])), tuple(tuple(map(float, row)) for row in target[:3, :3])
        ep = er = math.inf
        fast = self._scalar
        for iteration in range(1, IK_MAX_ITERATIONS + 1):
            axes, rot, pos = fast.frames(q)
            jac = fast.jacobian(axes, pos)
            e, ep, er = pose_error(p_t, r_t, rot, pos)
            e = np.array(e)
            lam2 = (IK_DAMPING * min(1.0, ep + er)) ** 2 + 1e-12
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), e)  # damped: not _pinv_transpose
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
        _, rot, pos = fast.frames(q)
        _, ep, er = pose_error(p_t, r_t, rot, pos)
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
        p_t, r_t = tuple(map(float, target[:3, 3])), tuple(tuple(map(float, row)) for row in target[:3, :3])
        fast = self._scalar
        axes, rot, pos = fast.frames(q)
        # one Jacobian serves the null-space drift and the first two task steps (the drift moves q
        # by far less than the Jacobian changes over); a third iteration, rarely needed, makes its own
        jac = fast.jacobian(axes, pos)
        pinv_t = _pinv_transpose(jac)  # J⁺ = its transpose
        # the null-space drift once per call, so that its rate does not depend on how many
        # iterations the task needs (a varying drift would put jerk spikes on the joints)
        drift = NULL_SPACE_TRACK_GAIN * self._null_step(q, jac, pinv_t) if self.null_space else 0.0
        # a smoothly moving target leaves nearly the same residual after the first (linear) step
        # as at the last call: adding that residual to the first step's error usually makes the
        # first step land within the tolerance (the check below stays the same)
        continuing = self._tracked is not None and np.array_equal(self._tracked, q_previous)
        bias = self._residual if continuing else [0.0] * 6
        ep = er = math.inf
        for k in range(iterations):
            e, ep, er = pose_error(p_t, r_t, rot, pos)
            if k == 1:
                self._residual = [b + x for b, x in zip(bias, e)]
            if k > 0 and ep < TRACK_POSITION_TOLERANCE and er < TRACK_ORIENTATION_TOLERANCE:
                break
            if k > 1:  # the second step reuses J⁺ (a chord step: J barely changed); a third re-linearises
                pinv_t = _pinv_transpose(fast.jacobian(axes, pos))
            if k == 0:
                e = [x + b for x, b in zip(e, bias)]
            # minimum-norm step: no motion of its own in the null space
            step = pinv_t.T @ np.array(e)
            q = np.clip(q + step + drift, self.lower, self.upper)
            drift = 0.0
            axes, rot, pos = fast.frames(q)  # forward kinematics, to check the step
        else:
            _, ep, er = pose_error(p_t, r_t, rot, pos)
        if ep > 1e-5 or er > 1e-4:
            self._tracked = None
            return self.inverse(target, seed=q_previous)
        self._tracked = q
        return IKSolution(q, ep, er, limit_margin(q, self.lower, self.upper), iterations)

    def track_step(self, target, q_previous) -> np.ndarray:
        """One Newton step from the previous answer: the IK of a control stream whose target
        moves a little each cycle (the camera arm's, 120 Hz).

        :meth:`track` checks each step with forward kinematics and iterates; here the error is
        measured only once, at the previous answer, so whatever its step left is simply part of
        the next cycle's error (Newton's residual, quadratic in the target's motion per cycle:
        micrometres at the magnet's 0.65 mm per cycle).  The kinematics are :meth:`track`'s plain
        floats, and one Jacobian and one Cholesky solve (LAPACK ``posv``) per call serve the task
        step and the null-space drift: with ``A = J Jᵀ`` the projector onto the null direction
        ``n`` is ``N = I − Jᵀ A⁻¹ J = n nᵀ``, so the drift of :meth:`track`,
        ``−g (∇H·n) n / (nᵀ W n)``, is ``−g N ∇H / Σ W_i N_ii`` (no SVD).  The solve's
        right-hand sides are the error and the Jacobian's columns in one array (``A⁻¹ [e, J]``),
        and the per-call numpy work is kept to a dozen small operations (their overhead, not the
        arithmetic, is the cost).  A target farther than ``TRACK_STEP_MAX_*`` from the previous
        answer (a jump) goes to :meth:`track`.
        """
        target = np.asarray(target, dtype=float)
        q = np.asarray(q_previous, dtype=float)
        fast = self._scalar
        axes, rot, pos = fast.frames(q)
        t = target.tolist()  # one conversion to floats (numpy scalars cost a call each)
        e, ep, er = pose_error((t[0][3], t[1][3], t[2][3]), (t[0][:3], t[1][:3], t[2][:3]), rot, pos)
        if ep > TRACK_STEP_MAX_POSITION_ERROR or er > TRACK_STEP_MAX_ORIENTATION_ERROR:
            return self.track(target, q).q
        # one array holds the error and the Jacobian's columns: the right-hand sides of one solve
        rhs = np.array([e, *fast.jacobian_columns(axes, pos)]).T
        jac = rhs[:, 1:]
        a = jac @ jac.T
        a += _REGULARISER
        if not self.null_space:
            return np.clip(q + jac.T @ np.linalg.solve(a, np.array(e)), self.lower, self.upper)
        grad = (q - self._mid) / self._span2
        _, sol, info = _posv(a, rhs)
        if info != 0:  # not positive definite: only at an exact singularity; least squares then
            sol = np.linalg.lstsq(a, rhs, rcond=None)[0]
        pinv_t = sol[:, 1:]                                    # A⁻¹ J
        step = jac.T @ sol[:, 0]                               # J⁺ e
        n_grad = grad - jac.T @ (pinv_t @ grad)                # N ∇H
        n_diag = 1.0 - (jac * pinv_t).sum(axis=0)              # N_ii = n_i²
        # the rest on seven floats
        nd, g, ng = n_diag.tolist(), grad.tolist(), n_grad.tolist()
        trace = sum(nd)  # 1 while the null space is one-dimensional
        if trace < 1.5:  # (near a singularity it is not: no drift, as in _null_step)
            curvature = sum(map(operator.mul, nd, self._inv_span2))
            along = math.sqrt(max(0.0, sum(map(operator.mul, g, ng))))  # |∇H · n|
            scale = NULL_SPACE_GAIN / curvature
            if along * scale > IK_MAX_STEP:
                scale = IK_MAX_STEP / along
            step = step - (NULL_SPACE_TRACK_GAIN * scale) * n_grad
        return np.minimum(np.maximum(q + step, self.lower), self.upper)
