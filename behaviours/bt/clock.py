"""The tree's clock: the one time source that Timeout, Delay and Sleep read.

BehaviorTree.CPP runs its timers on the wall clock in a thread of their own.  Here a tree is
ticked in simulation, often much faster or slower than real time, so the timed nodes read a
clock object given to the tree instead; a timer "fires" at the first tick at which the clock
has passed its deadline.  Runs are therefore deterministic and replayable.

How a tree gets its clock (py_trees' set-up, the same way the arm is given)::

    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(clock=world_clock)            # any object with now() -> seconds
    tree.setup(arm=arm)                      # no clock given: the arm's arm.time() is used

A scenario passes ``clock=CallableClock(world.time)`` (simulation time) or just the arm, whose
``time()`` is simulation time already.  Tests use :class:`ManualClock` and move it by hand.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

from common.errors import TherbligError

__all__ = ["TreeClock", "ManualClock", "CallableClock", "WallClock", "ClockError", "clock_from_setup"]


class ClockError(TherbligError):
    """A timed node was ticked without a clock, or a clock was set up that cannot tell time."""


@runtime_checkable
class TreeClock(Protocol):
    """Anything that tells the tree's time in seconds; it must never go backwards."""

    def now(self) -> float:  # pragma: no cover - protocol
        ...


class ManualClock:
    """A clock moved by hand (tests, step-by-step replays): ``advance(dt)`` or ``set(t)``."""

    def __init__(self, t: float = 0.0) -> None:
        self._t = float(t)

    def now(self) -> float:
        return self._t

    def advance(self, dt: float) -> float:
        if dt < 0:
            raise ClockError(f"a clock cannot go backwards (advance by {dt})")
        self._t += float(dt)
        return self._t

    def set(self, t: float) -> float:
        if t < self._t:
            raise ClockError(f"a clock cannot go backwards (from {self._t} to {t})")
        self._t = float(t)
        return self._t


class CallableClock:
    """Wrap a function returning seconds, e.g. the simulation's ``world.time`` or ``arm.time``."""

    def __init__(self, read: Callable[[], float]) -> None:
        if not callable(read):
            raise ClockError(f"CallableClock needs a function returning seconds, got {type(read).__name__}")
        self._read = read

    def now(self) -> float:
        return float(self._read())


class WallClock:
    """Monotonic wall time (for trees that drive real hardware); seconds since construction."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0


def clock_from_setup(kwargs: Mapping[str, Any]) -> TreeClock | None:
    """The clock given to ``setup``: ``clock=`` first, else the arm's ``time()``, else ``None``."""
    clock = kwargs.get("clock")
    if clock is not None:
        if not callable(getattr(clock, "now", None)):
            raise ClockError(f"clock= must have a now() method returning seconds, got {type(clock).__name__}")
        return clock
    arm = kwargs.get("arm")
    if arm is not None and callable(getattr(arm, "time", None)):
        return CallableClock(arm.time)
    return None
