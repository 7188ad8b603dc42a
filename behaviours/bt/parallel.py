"""BehaviorTree.CPP 4's ``Parallel`` and ``ParallelAll``: every unfinished child ticked each tick, in one thread.

* :class:`Parallel` (``success_count``, default -1; ``failure_count``, default 1): SUCCESS as soon as
  ``success_count`` children succeeded, FAILURE as soon as ``failure_count`` failed or success has
  become impossible; the children still running are then halted.  Negative counts read like
  Python indices: -1 is "all children", -2 "all but one" (``max(n + count + 1, 0)``).  With a
  negative ``success_count`` skipped children count towards it, as in BT.CPP.
* :class:`ParallelAll` (``max_failures``, default 1): waits for every child; FAILURE if at least
  ``max_failures`` of them failed (negative as above), else SUCCESS.

A finished child is not ticked again until the node finishes (BT.CPP's ``completed_list_``).
"""

from __future__ import annotations

from typing import Generator

import py_trees
from py_trees.common import Status

from .base import SKIPPED, BTControl, NodeConfigurationError, TickResult, tick_child

__all__ = ["Parallel", "ParallelAll", "threshold"]

Gen = Generator[py_trees.behaviour.Behaviour, None, TickResult]


def threshold(count: int, n_children: int) -> int:
    """BT.CPP's reading of a count: as given if >= 0, else ``max(n + count + 1, 0)``."""
    return count if count >= 0 else max(n_children + count + 1, 0)


def _int(value: object, what: str) -> int:
    if isinstance(value, bool):
        raise NodeConfigurationError(f"{what} must be a whole number, got {value!r}")
    try:
        number = int(str(value).strip())
    except ValueError:
        raise NodeConfigurationError(f"{what} must be a whole number, got {value!r}") from None
    return number


class Parallel(BTControl):
    """BT.CPP ``Parallel``: thresholds of successes and failures (see the module docstring)."""

    tag = "Parallel"

    def __init__(self, name: str | None = None, children: list | None = None, *, success_count: int = -1,
                 failure_count: int = 1) -> None:
        super().__init__(name, children)
        self.success_count = _int(success_count, "Parallel success_count")
        self.failure_count = _int(failure_count, "Parallel failure_count")
        self._completed: set[int] = set()
        self._successes = 0
        self._failures = 0

    def halt_state(self) -> None:
        self._completed.clear()
        self._successes = self._failures = 0

    def check_children(self) -> None:
        n = len(self.children)
        if n < threshold(self.success_count, n):
            raise NodeConfigurationError(f"Parallel {self.name!r}: {n} children are fewer than success_count="
                                         f"{self.success_count}; it can never succeed (BT.CPP refuses it too)")
        if n < threshold(self.failure_count, n):
            raise NodeConfigurationError(f"Parallel {self.name!r}: {n} children are fewer than failure_count="
                                         f"{self.failure_count}; it can never fail (BT.CPP refuses it too)")

    def bt_tick(self) -> Gen:
        n = len(self.children)
        need_success = threshold(self.success_count, n)
        need_failure = threshold(self.failure_count, n)
        skipped = 0
        for i, child in enumerate(self.children):
            if i not in self._completed:
                result = yield from tick_child(child)
                if result is SKIPPED:
                    skipped += 1
                elif result == Status.SUCCESS:
                    self._completed.add(i)
                    self._successes += 1
                elif result == Status.FAILURE:
                    self._completed.add(i)
                    self._failures += 1
            if self._successes >= need_success or (self.success_count < 0
                                                    and self._successes + skipped >= need_success):
                self.halt_state()
                self.reset_children()
                return Status.SUCCESS
            if n - self._failures < need_success or self._failures == need_failure:
                self.halt_state()
                self.reset_children()
                return Status.FAILURE
        return SKIPPED if skipped == n else Status.RUNNING


class ParallelAll(BTControl):
    """BT.CPP ``ParallelAll``: every child runs to its end; FAILURE if ``max_failures`` of them failed."""

    tag = "ParallelAll"

    def __init__(self, name: str | None = None, children: list | None = None, *, max_failures: int = 1) -> None:
        super().__init__(name, children)
        self.max_failures = _int(max_failures, "ParallelAll max_failures")
        self._completed: set[int] = set()
        self._failures = 0

    def halt_state(self) -> None:
        self._completed.clear()
        self._failures = 0

    def check_children(self) -> None:
        n = len(self.children)
        if n < threshold(self.max_failures, n):
            raise NodeConfigurationError(f"ParallelAll {self.name!r}: {n} children are fewer than max_failures="
                                         f"{self.max_failures}; it can never fail (BT.CPP refuses it too)")

    def bt_tick(self) -> Gen:
        n = len(self.children)
        skipped = 0
        for i, child in enumerate(self.children):
            if i in self._completed:
                continue
            result = yield from tick_child(child)
            if result is SKIPPED:
                skipped += 1
            elif result == Status.SUCCESS:
                self._completed.add(i)
            elif result == Status.FAILURE:
                self._completed.add(i)
                self._failures += 1
        if skipped == n:
            return SKIPPED
        if skipped + len(self._completed) >= n:
            failed = self._failures >= threshold(self.max_failures, n)
            self.reset_children()
            self.halt_state()
            return Status.FAILURE if failed else Status.SUCCESS
        return Status.RUNNING
