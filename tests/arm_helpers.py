"""A UR3 in an empty world at the tests' usual start, and a spy on the drive targets it sends.

Shared by the arm, motion-benchmark and fast-path tests (each had its own copy)."""

from __future__ import annotations

import numpy as np
import pytest

import scenes.sim.arm as arm_module
from scenes.sim.arm import PyBulletArm
from scenes.sim.world import World

Q_START = np.array([-0.97, -1.76, -1.12, 1.31, -1.57, 0.60])


@pytest.fixture
def arm():
    """A UR3 at :data:`Q_START` in its own world, closed after the test."""
    world = World()
    try:
        yield PyBulletArm(world, initial_positions=Q_START)
    finally:
        world.close()


def record_drive_targets(monkeypatch, arm) -> list:
    """Every position-and-velocity target ``arm`` sends to its motors from now on, as
    ``(world time, target positions, target velocities)``; the commands still reach PyBullet."""
    sent = []
    real = arm_module.p.setJointMotorControlArray

    def record(body, joints, mode, **kw):
        if body == arm.body:
            sent.append((arm.world.time, list(kw["targetPositions"]), list(kw["targetVelocities"])))
        return real(body, joints, mode, **kw)

    monkeypatch.setattr(arm_module.p, "setJointMotorControlArray", record)
    return sent
