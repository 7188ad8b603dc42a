"""The arm's observer hook: one start and one end per trajectory, one event per control step."""

from __future__ import annotations

import numpy as np
import pytest

from scenes.robots import DEFAULT_ARM, get_robot
from scenes.sim.arm import PyBulletArm
from scenes.sim.world import World
from skills.errors import ConfigurationError
from skills.motion.joint import plan_joint_motion
from skills.robot import Arm
from therblig.testing.fakes import TICK, FakeWorld

Q_START = np.array([-0.97, -1.76, -1.12, 1.31, -1.57, 0.60])
Q_GOAL = np.array([-0.60, -1.50, -1.40, 1.10, -1.40, 1.00])


class Simulated:
    """A PyBullet arm; ``step()`` is one physics step."""

    def __init__(self):
        self.world = World()
        self.arm = PyBulletArm(self.world, initial_positions=Q_START)
        self.limits = self.arm.limits
        self.dt = self.world.timestep

    def step(self):
        self.world.step()

    def close(self):
        self.world.close()


class Fake:
    """The fake arm of the behaviour tests; ``step()`` is one tree tick."""

    def __init__(self):
        self.fake = FakeWorld()
        self.arm = self.fake.arm
        self.arm.q = Q_START.copy()
        self.limits = get_robot(DEFAULT_ARM).limits
        self.dt = TICK

    def step(self):
        self.fake.clock += TICK
        self.arm.step()

    def close(self):
        pass


@pytest.fixture(params=[Simulated, Fake], ids=["pybullet", "fake"])
def rig(request):
    rig = request.param()
    yield rig
    rig.close()


def test_an_observer_hears_the_start_every_step_and_the_end_of_a_trajectory(rig):
    events = []
    rig.arm.add_observer(events.append)
    traj = plan_joint_motion(Q_START, Q_GOAL, rig.limits)
    started = rig.arm.time()
    rig.arm.execute(traj)
    while rig.arm.is_executing():
        rig.step()
    for _ in range(3):
        rig.step()
    kinds = [e.kind for e in events]
    assert kinds[0] == "start" and kinds.count("start") == 1 and kinds.count("end") == 1
    start, end = events[0], next(e for e in events if e.kind == "end")
    assert start.trajectory is traj and start.cause == "execute" and start.time == started
    assert end.trajectory is traj and not end.preempted
    assert 0.0 <= end.time - started - traj.duration < rig.dt + 1e-9  # the first step at or after its duration
    steps = [e for e in events if e.kind == "step"]
    assert len(steps) == kinds.count("step") and np.all(np.diff([e.time for e in steps]) > 0)
    assert all(e.positions.shape == (6,) and e.velocities.shape == (6,) for e in steps)
    np.testing.assert_allclose(steps[-1].positions, Q_GOAL, atol=1e-3)
    assert steps[-1].trajectory is None  # holding still after the end


def test_a_replaced_trajectory_ends_preempted_and_a_removed_observer_hears_nothing(rig):
    events = []
    rig.arm.add_observer(events.append)
    first = plan_joint_motion(Q_START, Q_GOAL, rig.limits)
    rig.arm.execute(first)
    for _ in range(2):
        rig.step()
    rig.arm.stop()
    ends = [e for e in events if e.kind == "end"]
    assert len(ends) == 1 and ends[0].trajectory is first and ends[0].preempted
    rig.arm.remove_observer(events.append)
    heard = len(events)
    for _ in range(3):
        rig.step()
    assert len(events) == heard
    with pytest.raises(ConfigurationError, match="never added"):
        rig.arm.remove_observer(events.append)


def test_the_simulated_arm_reports_its_own_stop_trajectory():
    rig = Simulated()
    try:
        assert isinstance(rig.arm, Arm)
        events = []
        rig.arm.add_observer(events.append)
        rig.arm.execute(plan_joint_motion(Q_START, Q_GOAL, rig.arm.limits))
        rig.world.step(60)
        rig.arm.stop()
        stop = events[-1]
        assert stop.kind == "start" and stop.cause == "stop" and stop.trajectory.duration > 0
        while rig.arm.is_executing():
            rig.step()
        rig.step()
        assert [e for e in events if e.kind == "end"][-1].trajectory is stop.trajectory
    finally:
        rig.close()
