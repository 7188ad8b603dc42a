"""BehaviorTree.CPP 4's timed nodes on the tree's clock (:mod:`behaviours.bt.clock`), not the wall clock.

* :class:`Timeout` (``msec``) — the clock starts when the node starts; at the first tick at which
  ``msec`` have passed and the child is still RUNNING, the child is halted and the node fails
  (BT.CPP's timer halts it from its own thread and the next tick returns FAILURE).  ``msec=0``
  never times out, as in BT.CPP.
* :class:`Delay` (``delay_msec``) — RUNNING until ``delay_msec`` have passed since the node
  started, then the child is ticked (from that same tick on) until it finishes.
* :class:`Sleep` (``msec``) — an action: RUNNING on its first tick, SUCCESS at the first tick
  at which ``msec`` have passed; ``msec=0`` succeeds at once.

The clock is given at set-up: ``BehaviourTree(root).setup(clock=clock)`` (or ``arm=``, whose
``time()`` is read).  A timed node ticked without one raises :class:`~behaviours.bt.clock.ClockError`.
"""

from __future__ import annotations

from typing import Any, Generator

import py_trees
from py_trees.common import Status

from .base import BTDecorator, ClockedMixin, NodeConfigurationError, TickResult, halt, tick_child

__all__ = ["Timeout", "Delay", "Sleep", "parse_msec", "EPSILON_S"]

EPSILON_S = 1e-9
"""Deadlines are met within a nanosecond (clock readings are sums of floating-point steps)."""

Gen = Generator[py_trees.behaviour.Behaviour, None, TickResult]


def parse_msec(value: object, what: str) -> int:
    """Milliseconds as BT.CPP's ``unsigned`` ports read them: a whole number >= 0."""
    if isinstance(value, bool):
        raise NodeConfigurationError(f"{what} must be a whole number of milliseconds, got {value!r}")
    try:
        number = int(str(value).strip())
    except ValueError:
        raise NodeConfigurationError(f"{what} must be a whole number of milliseconds, got {value!r}") from None
    if number < 0:
        raise NodeConfigurationError(f"{what} must be at least 0 ms, got {number}")
    return number


class _TimedDecorator(ClockedMixin, BTDecorator):
    """A decorator that measures the tree's clock from its first tick after a halt."""

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None) -> None:
        super().__init__(child, name)
        self.started_at: float | None = None

    def setup(self, **kwargs: Any) -> None:
        ClockedMixin.setup(self, **kwargs)

    def halt_state(self) -> None:
        self.started_at = None

    def _start_if_idle(self) -> bool:
        """Start the clock if it is not running; True when it started now."""
        if self.started_at is None:
            self.started_at = self.now()
            return True
        return False

    def _reached(self, msec: int) -> bool:
        return self.now() - self.started_at >= msec / 1000.0 - EPSILON_S


class Timeout(_TimedDecorator):
    """BT.CPP ``Timeout``: halt the child and fail if it is still RUNNING after ``msec`` ms of the tree's clock."""

    tag = "Timeout"

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None, *, msec: int) -> None:
        super().__init__(child, name)
        self.msec = parse_msec(msec, "Timeout msec")

    def bt_tick(self) -> Gen:
        started_now = self._start_if_idle()
        if not started_now and self.msec > 0 and self.decorated.status == Status.RUNNING \
                and self._reached(self.msec):
            halt(self.decorated)
            self.started_at = None
            self.feedback_message = f"timed out after {self.msec} ms"
            return Status.FAILURE
        result = yield from tick_child(self.decorated)
        if result in (Status.SUCCESS, Status.FAILURE):
            self.started_at = None
            halt(self.decorated)
        return result


class Delay(_TimedDecorator):
    """BT.CPP ``Delay``: wait ``delay_msec`` ms of the tree's clock, then tick the child."""

    tag = "Delay"

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None, *, delay_msec: int) -> None:
        super().__init__(child, name)
        self.delay_msec = parse_msec(delay_msec, "Delay delay_msec")

    def bt_tick(self) -> Gen:
        self._start_if_idle()
        if not self._reached(self.delay_msec):
            self.feedback_message = "waiting"
            return Status.RUNNING
        result = yield from tick_child(self.decorated)
        if result in (Status.SUCCESS, Status.FAILURE):
            self.started_at = None
            halt(self.decorated)
        return result


class Sleep(ClockedMixin, py_trees.behaviour.Behaviour):
    """BT.CPP ``Sleep``: RUNNING for ``msec`` ms of the tree's clock, then SUCCESS.

    Life: ``setup(clock=...)``; ``initialise`` notes the deadline; ``update`` compares; a halt
    (``terminate(INVALID)``) forgets it.
    """

    tag = "Sleep"
    asynchronous = True

    def __init__(self, name: str | None = None, *, msec: int) -> None:
        super().__init__(name or "Sleep")
        self.msec = parse_msec(msec, "Sleep msec")
        self.until: float | None = None

    def initialise(self) -> None:
        self.until = None if self.msec == 0 else self.now() + self.msec / 1000.0
        self._first = True

    def update(self) -> Status:
        if self.until is None:
            return Status.SUCCESS
        if self._first:
            self._first = False
            self.feedback_message = f"sleeping {self.msec} ms"
            return Status.RUNNING
        left = self.until - self.now()
        if left > EPSILON_S:
            self.feedback_message = f"{left:.3f} s left"
            return Status.RUNNING
        self.feedback_message = "slept"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.until = None
