"""Robot models built from published kinematic tables (see README.md in this folder).

:mod:`scenes.robots.dh` turns a standard Denavit–Hartenberg table into numpy kinematics and a
URDF; :mod:`scenes.robots.ur3` holds the UR3's figures and its parallel-jaw gripper.
"""

from scenes.robots.dh import ArmModel, DHChain, DHJoint
from scenes.robots.ur3 import ur3_model

__all__ = ["ArmModel", "DHChain", "DHJoint", "ur3_model"]
