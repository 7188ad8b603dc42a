"""The arm's drive targets at every physics step: the trajectory's sample now, clipped into the
joint limits, and the secant velocity that lands on the next sample (pinned to the numpy form the
per-step floats replaced)."""

from __future__ import annotations

import numpy as np

from tests.arm_helpers import Q_START, arm, record_drive_targets  # noqa: F401  (arm: a fixture)


class Sweep:
    """A trajectory whose first and last joints run past their limits (so clipping is exercised)."""

    duration = 0.2

    def at(self, t):
        q = Q_START + np.array([30.0, 0.3, -0.2, 0.1, 0.4, -40.0]) * t
        return q, np.zeros(6), np.zeros(6)


def former_targets(traj, times, dt, lower, upper):
    """The drive targets at the steps ``times`` as the numpy code computed them (each step's
    sample is the one the step before asked for next)."""
    out, q_next = [], None
    for t in times:
        q = q_next if q_next is not None else np.asarray(traj.at(t)[0], dtype=float)
        q_next = np.asarray(traj.at(min(t + dt, traj.duration))[0], dtype=float)
        q = np.minimum(np.maximum(q, lower), upper)
        out.append((q.tolist(), ((np.minimum(np.maximum(q_next, lower), upper) - q) / dt).tolist()))
    return out


def test_drive_targets_are_the_clipped_sample_and_the_secant_velocity(arm, monkeypatch):
    world = arm.world
    lower, upper = arm.limits.lower, arm.limits.upper
    sent = record_drive_targets(monkeypatch, arm)
    traj = Sweep()
    arm.execute(traj)
    t0 = world.time
    world.run_for(0.25)
    moving = [s for s in sent if s[0] - t0 < traj.duration]
    assert len(moving) >= 40
    clipped = 0
    former = former_targets(traj, [now - t0 for now, _, _ in moving], world.timestep, lower, upper)
    for (now, q, qd), (want_q, want_qd) in zip(moving, former):
        assert q == want_q and qd == want_qd  # the very floats, not merely close
        clipped += q[0] == upper[0] or q[-1] == lower[-1]
    assert clipped > 0  # the sweep did reach the limits
