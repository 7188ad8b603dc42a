"""Conditions: questions the tree asks about the world, answered in one tick (never RUNNING).

* :class:`Holding` — is ``cube`` in the hand?  Both the blackboard (``/held``, kept by G, TL
  and R) and the gripper's own sensing (finger contact) must say so: the blackboard alone
  would not notice a cube that slipped out since the last skill ended.
* :class:`On` — does the latest estimate of ``a`` sit on that of ``b``?  ``a`` must be one cube
  size above ``b`` (± ``tolerance``) and within ``tolerance`` of it horizontally.
* :class:`AtLevel` — is ``cube`` seen (not remembered) at ``level`` of the tower standing on
  ``base``?  From above only a tower's top face shows, so this is how a tree checks a tower: the
  top cube at the right height says every level under it is there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status
from py_trees.ports import NoDataAvailable, PortInformation

from skills.errors import ConfigurationError
from skills.perception import CUBE_SIZE, CubeEstimate

from .ports import PortSpecMixin
from .registry import NodeKind, register
from .skill_behaviour import HELD_KEY

__all__ = ["Holding", "On", "AtLevel", "CONDITIONS", "ON_TOLERANCE", "OVER_TOLERANCE"]

ON_TOLERANCE = 0.01  # m: the stack check of issue 2 (centres aligned within 1 cm)
OVER_TOLERANCE = CUBE_SIZE / 2.0  # m: a cube whose centre is over the base's top face stands on the tower


class Holding(PortSpecMixin, py_trees.behaviour.Behaviour):
    """SUCCESS when the hand holds ``cube``: ``/held`` names it and the fingers touch something.

    Life: ``setup(arm=...)`` keeps the arm (for its gripper); ``initialise`` does nothing;
    ``update`` answers at once; ``terminate`` has nothing to stop.
    """

    INPUT_PORTS = {"cube": PortInformation(data_type=str, description="colour of the cube that should be in the hand")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or "Holding", behaviour_class_name=behaviour_class_name)
        self.arm: Any = None
        self.hand = self.attach_blackboard_client(name=f"{self.name} (hand)")
        self.hand.register_key(key=HELD_KEY, access=Access.READ)

    def setup(self, **kwargs: Any) -> None:
        if kwargs.get("arm") is not None:
            self.arm = kwargs["arm"]

    def update(self) -> Status:
        if self.arm is None:
            raise ConfigurationError(f"condition {self.name!r} has no arm: set the tree up with "
                                     "BehaviourTree(root).setup(arm=arm)")
        cube = self.get_input("cube")
        held = self.hand.get(HELD_KEY) if self.hand.exists(HELD_KEY) else None
        contact = bool(self.arm.gripper.finger_contact())
        if held == cube and contact:
            self.feedback_message = f"holding {cube}"
            return Status.SUCCESS
        if held != cube:
            self.feedback_message = f"not holding {cube} (the hand {'holds ' + held if held else 'is empty'})"
        else:
            self.feedback_message = f"not holding {cube}: the fingers feel nothing"
        return Status.FAILURE


class On(PortSpecMixin, py_trees.behaviour.Behaviour):
    """SUCCESS when the estimate ``a`` rests on the estimate ``b`` (one cube higher, centres aligned).

    Life: no set-up; ``update`` compares the latest estimates on the blackboard; FAILURE says
    by how much the check missed, or which estimate is missing.
    """

    INPUT_PORTS = {
        "a": PortInformation(data_type=CubeEstimate, description="the estimate of the upper cube"),
        "b": PortInformation(data_type=CubeEstimate, description="the estimate of the lower cube"),
        "size": PortInformation(data_type=float, required=False, default_value=CUBE_SIZE,
                                description="cube edge, m: the height of a above b"),
        "tolerance": PortInformation(data_type=float, required=False, default_value=ON_TOLERANCE,
                                     description="allowed error in height and horizontally, m"),
    }
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or "On", behaviour_class_name=behaviour_class_name)

    def update(self) -> Status:
        try:
            a, b = self.get_input("a"), self.get_input("b")
        except NoDataAvailable as exc:
            self.feedback_message = f"no estimate yet: {exc}"
            return Status.FAILURE
        size, tol = float(self.get_input("size")), float(self.get_input("tolerance"))
        d = np.asarray(a.position, dtype=float) - np.asarray(b.position, dtype=float)
        dz, dxy = float(d[2]), float(np.hypot(d[0], d[1]))
        if abs(dz - size) <= tol and dxy <= tol:
            self.feedback_message = f"{a.colour} on {b.colour} (offset {dxy * 100:.1f} cm)"
            return Status.SUCCESS
        if abs(dz - size) > tol:
            self.feedback_message = (f"{a.colour} is not on {b.colour}: {dz * 100:.1f} cm above it, "
                                     f"expected {size * 100:.1f} ± {tol * 100:.1f} cm")
        else:
            self.feedback_message = (f"{a.colour} is not on {b.colour}: centres {dxy * 100:.1f} cm apart, "
                                     f"allowed {tol * 100:.1f} cm")
        return Status.FAILURE


class AtLevel(PortSpecMixin, py_trees.behaviour.Behaviour):
    """SUCCESS when ``cube`` was seen (not remembered) ``level`` cube sizes above ``base``, over it.

    Level 0 is the base itself, level 1 the cube on it, and so on.  The height must match within
    ``tolerance``; horizontally the centre must lie over the base's top face (``over``, half a
    cube by default: the precise 1 cm alignment is :class:`On`'s job right after a release; here
    the question is whether the cube still stands on the tower at all).  An estimate whose source
    is ``memory`` (a search that did not see the cube) fails: a check must rest on a sighting.

    Life: no set-up; ``update`` compares the estimates on the blackboard; FAILURE says why.
    """

    INPUT_PORTS = {
        "cube": PortInformation(data_type=CubeEstimate, description="a fresh estimate of the cube to check"),
        "base": PortInformation(data_type=CubeEstimate, description="the estimate of the tower's bottom cube"),
        "level": PortInformation(data_type=int, description="how many cubes below it: 1 = on the base"),
        "size": PortInformation(data_type=float, required=False, default_value=CUBE_SIZE,
                                description="cube edge, m: the height of one level"),
        "tolerance": PortInformation(data_type=float, required=False, default_value=ON_TOLERANCE,
                                     description="allowed height error, m"),
        "over": PortInformation(data_type=float, required=False, default_value=OVER_TOLERANCE,
                                description="allowed horizontal distance from the base's centre, m"),
    }
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or "AtLevel", behaviour_class_name=behaviour_class_name)

    def update(self) -> Status:
        try:
            cube, base = self.get_input("cube"), self.get_input("base")
        except NoDataAvailable as exc:
            self.feedback_message = f"no estimate yet: {exc}"
            return Status.FAILURE
        level = int(self.get_input("level"))
        size, tol, over = (float(self.get_input(k)) for k in ("size", "tolerance", "over"))
        if cube.source == "memory":
            self.feedback_message = f"{cube.colour} not seen now (its estimate is from memory)"
            return Status.FAILURE
        d = np.asarray(cube.position, dtype=float) - np.asarray(base.position, dtype=float)
        dz, dxy = float(d[2]), float(np.hypot(d[0], d[1]))
        where = f"level {level} on {base.colour}"
        if abs(dz - level * size) > tol:
            self.feedback_message = (f"{cube.colour} is not at {where}: {dz * 100:.1f} cm above {base.colour}, "
                                     f"expected {level * size * 100:.1f} ± {tol * 100:.1f} cm")
            return Status.FAILURE
        if dxy > over:
            self.feedback_message = (f"{cube.colour} is not at {where}: {dxy * 100:.1f} cm beside it, "
                                     f"allowed {over * 100:.1f} cm")
            return Status.FAILURE
        self.feedback_message = f"{cube.colour} at {where} (offset {dxy * 100:.1f} cm)"
        return Status.SUCCESS


CONDITIONS = (Holding, On, AtLevel)

for _condition in CONDITIONS:
    register(_condition, kind=NodeKind.CONDITION)
