"""The robot registry: robots as data, looked up by name, with numpy kinematics that need no simulator."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from scenes.robots import DEFAULT_ARM, ROBOTS, get_robot
from scenes.robots.kinematics import InverseKinematics, pose_from_matrix
from scenes.robots.model import ArmModel
from scenes.worlds import CubeStackingWorld
from skills.errors import ConfigurationError, UnreachableError

ARMS = [name for name, robot in ROBOTS.items() if robot.kind == "arm"]


def test_an_unknown_robot_is_refused_naming_the_known_ones():
    with pytest.raises(ConfigurationError, match="unknown robot 'r2d2'; known: .*" + DEFAULT_ARM):
        get_robot("r2d2")
    base = next(name for name, robot in ROBOTS.items() if robot.kind == "mobile_base")
    with pytest.raises(ConfigurationError, match=f"unknown arm '{base}'; known: {', '.join(sorted(ARMS))}"):
        get_robot(base, kind="arm")
    with pytest.raises(ConfigurationError, match="unknown arm"):
        CubeStackingWorld(1, robot=base)  # refused before any physics starts


def test_the_robot_files_and_their_ik_work_without_pybullet():
    code = ("import sys; sys.modules['pybullet'] = None  # as on a machine without the simulator\n"
            "from scenes.robots import DEFAULT_ARM, get_robot\n"
            "from scenes.robots.kinematics import InverseKinematics, pose_from_matrix\n"
            "m = get_robot(DEFAULT_ARM)\n"
            "ik = InverseKinematics(m.chain(), m.limits, m.ik, branch=m.ik_branch(floor_z=0.0))\n"
            "q = ik.solve(pose_from_matrix(m.chain().tcp(m.home_q())), seed=m.home_q())\n"
            "assert abs(q - m.home_q()).max() < 1e-3\n")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("name", ARMS)
def test_every_arm_file_is_consistent(name):
    model = get_robot(name, kind="arm")
    assert isinstance(model, ArmModel) and model.name == name
    assert model.dof == len(model.joint_names) == model.limits.dof == len(model.max_torque)
    for field in ("max_velocity", "max_acceleration", "max_jerk"):
        assert np.all(np.asarray(getattr(model.limits, field)) > 0), field
    assert model.limits.contains(model.home_q())
    branch = model.ik_branch(floor_z=0.0)
    if branch is not None:
        assert branch(model.home_q(), model.chain().frames(model.home_q())), "home lies off the IK branch"
    assert len({m.name for m in model.cameras}) == len(model.cameras)


@pytest.mark.parametrize("name", ARMS)
def test_numpy_ik_round_trips_on_the_branch_without_a_simulator(name):
    model = get_robot(name, kind="arm")
    chain = model.chain()
    ik = InverseKinematics(chain, model.limits, model.ik, branch=model.ik_branch(floor_z=0.0), name=model.label)
    home = model.home_q()
    rng = np.random.default_rng(5)
    near_home = (home + rng.normal(0.0, 0.1, model.dof) for _ in range(200))
    on_branch = [q for q in near_home if ik.on_branch(q) and model.limits.contains(q)][:10]
    assert len(on_branch) == 10
    for q in on_branch:
        target = pose_from_matrix(chain.tcp(q))
        solution = ik.solve(target, seed=home)
        reached = chain.tcp(solution)
        assert np.linalg.norm(reached[:3, 3] - target.position) <= model.ik.position_tolerance
        angle = math.acos(max(-1.0, min(1.0, (np.trace(reached[:3, :3].T @ target.matrix()[:3, :3]) - 1) / 2)))
        assert angle <= model.ik.orientation_tolerance
        assert model.limits.contains(solution)
    far = pose_from_matrix(chain.tcp(home))
    far = type(far)(far.position + np.array([0.0, 0.0, 5.0]), far.orientation)
    with pytest.raises(UnreachableError, match="reach"):
        ik.solve(far, seed=home)
    with pytest.raises(ConfigurationError, match="finite joint values"):
        ik.solve(target, seed=np.zeros(model.dof + 1))
