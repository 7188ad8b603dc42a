"""The behaviour of a robot hand that shows signs: move to the latest sign's joint targets.

Whoever recognises the signs writes the latest one to the blackboard:

* ``/robot_hand/sign``   ``{"id", "label", "kind", "joints", "wrist"}`` — ``joints`` the finger
  joint targets (radians, an array; ``None`` keeps the fingers as they are), ``wrist`` the
  wrist's (roll, pitch, yaw) target (radians),

and :class:`ShowSign` records what the hand did:

* ``/robot_hand/shown``  list of ``{"id", "label", "kind", "time"}``, one per sign the hand
  reached (``time`` on the tree's clock);
* ``/robot_hand/missed`` list of ``{"id", "label", "kind", "time"}``, one per sign replaced by a
  newer one before the hand got there.

The hand is given at set-up time (``tree.setup(hand=hand, clock=clock)``); it needs one method,
``move_towards(joints, wrist, dt) -> bool`` (True once there; ``joints=None`` keeps the fingers).
"""

from __future__ import annotations

import py_trees
from py_trees.common import Access, Status

from skills.errors import ConfigurationError

__all__ = ["SIGN_KEY", "SHOWN_KEY", "MISSED_KEY", "ShowSign"]

SIGN_KEY = "/robot_hand/sign"
SHOWN_KEY = "/robot_hand/shown"
MISSED_KEY = "/robot_hand/missed"


class ShowSign(py_trees.behaviour.Behaviour):
    """RUNNING while the hand moves to the latest sign, SUCCESS while it shows it (or before any).

    ``period`` is the time between two ticks (s): how far the joints may move in one update.
    """

    def __init__(self, name: str = "Show sign", period: float = 1.0 / 30.0):
        super().__init__(name)
        if not period > 0:
            raise ConfigurationError(f"ShowSign: period must be positive, got {period}")
        self.period = float(period)
        self.bb = self.attach_blackboard_client(name=name)
        self.bb.register_key(key=SIGN_KEY, access=Access.READ)
        for key in (SHOWN_KEY, MISSED_KEY):
            self.bb.register_key(key=key, access=Access.WRITE)
        self.hand = None
        self.clock = None

    def setup(self, **kwargs) -> None:
        self.hand = kwargs.get("hand")
        self.clock = kwargs.get("clock")
        if self.hand is None or not hasattr(self.hand, "move_towards"):
            raise ConfigurationError(f"{self.name}: setup needs hand=<an object with move_towards(joints, wrist, dt)>")
        if self.clock is None:
            raise ConfigurationError(f"{self.name}: setup needs clock=<a callable returning the time>")
        self._reached_id = None
        self._current = None

    def initialise(self) -> None:
        pass

    def update(self) -> Status:
        sign = self.bb.get(SIGN_KEY) if self.bb.exists(SIGN_KEY) else None
        if sign is None:
            self.feedback_message = "no sign yet: holding the open hand"
            return Status.SUCCESS
        if self._current is not None and self._current["id"] != sign["id"] and self._reached_id != self._current["id"]:
            self._log(MISSED_KEY, self._current)
        self._current = sign
        there = self.hand.move_towards(sign["joints"], sign["wrist"], self.period)
        if there:
            if self._reached_id != sign["id"]:
                self._reached_id = sign["id"]
                self._log(SHOWN_KEY, sign)
            self.feedback_message = f"showing {sign['kind']} {sign['label']!r}"
            return Status.SUCCESS
        self.feedback_message = f"moving to {sign['kind']} {sign['label']!r}"
        return Status.RUNNING

    def _log(self, key: str, sign: dict) -> None:
        entries = list(self.bb.get(key)) if self.bb.exists(key) else []
        entries.append({"id": sign["id"], "label": sign["label"], "kind": sign["kind"], "time": float(self.clock())})
        self.bb.set(key, entries)

    def terminate(self, new_status: Status) -> None:
        pass
