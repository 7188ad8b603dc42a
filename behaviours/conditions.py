"""Conditions: questions the tree asks about the world, answered in one tick (never RUNNING).

* :class:`Holding` — is ``cube`` in the hand?  Both the blackboard (``/held``, kept by G, TL
  and R) and the gripper's own sensing (finger contact) must say so: the blackboard alone
  would not notice a cube that slipped out since the last skill ended.
* :class:`On` — does the latest estimate of ``a`` sit on that of ``b``?  ``a`` must be one cube
  size above ``b`` (± ``tolerance``) and within ``tolerance`` of it horizontally.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status
from py_trees.ports import NoDataAvailable, PortInformation

from skills.errors import ConfigurationError
from skills.perception import CUBE_SIZE, CubeEstimate

from .skill_behaviour import HELD_KEY, PortSpecMixin

__all__ = ["Holding", "On", "CONDITIONS", "ON_TOLERANCE"]

ON_TOLERANCE = 0.01  # m: the stack check of issue 2 (centres aligned within 1 cm)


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


CONDITIONS = (Holding, On)
