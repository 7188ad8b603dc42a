"""The robot registry: every robot is one file in this folder, exported as ``ROBOT``.

``ROBOTS`` maps each robot's name to its data (an :class:`~scenes.robots.model.ArmModel` or a
mobile base's spec); :func:`get_robot` looks one up by name.  Worlds and the simulated arm take a
robot by name (``CubeStackingWorld(robot="ur3")``); nothing outside this folder needs to know a
robot's figures.  How to add a robot: README.md in this folder.

Importing this package needs numpy only (no PyBullet): a real-robot driver can read the same
models, limits and inverse kinematics (:mod:`scenes.robots.kinematics`).
"""

from __future__ import annotations

from scenes.robots import pioneer, ur3, wam
from scenes.robots.dh import DHChain, DHJoint
from scenes.robots.kinematics import IKSettings, InverseKinematics
from scenes.robots.model import ArmModel, CameraMount
from skills.errors import ConfigurationError

__all__ = ["ROBOTS", "DEFAULT_ARM", "DEFAULT_MOBILE_BASE", "get_robot", "ArmModel", "CameraMount", "DHChain",
           "DHJoint", "IKSettings", "InverseKinematics"]

#: Every robot of the project by name.  Adding a robot: one file with its ``ROBOT``, one line here.
ROBOTS: dict[str, object] = {robot.name: robot for robot in (ur3.ROBOT, wam.ROBOT, pioneer.ROBOT)}

#: The arm a world or the simulated arm gets when none is named.
DEFAULT_ARM = ur3.ROBOT.name
#: The mobile base a scene gets when none is named.
DEFAULT_MOBILE_BASE = pioneer.ROBOT.name


def get_robot(name: str, kind: str | None = None):
    """The robot called ``name`` (of ``kind`` ``"arm"`` or ``"mobile_base"`` if given).

    Raises :class:`~skills.errors.ConfigurationError` naming the known robots (of that kind).
    """
    known = [n for n, r in ROBOTS.items() if kind is None or r.kind == kind]
    robot = ROBOTS.get(name) if isinstance(name, str) else None
    if robot is None or (kind is not None and robot.kind != kind):
        what = "robot" if kind is None else kind.replace("_", " ")
        raise ConfigurationError(f"unknown {what} {name!r}; known: {', '.join(sorted(known)) or 'none'}")
    return robot
