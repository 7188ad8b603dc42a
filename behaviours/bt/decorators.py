"""BehaviorTree.CPP 4's decorators, tick for tick as its ``src/decorators/`` and ``decorators/*.h``.

* :class:`Inverter` — SUCCESS and FAILURE exchanged; RUNNING and SKIPPED passed on.
* :class:`ForceSuccess`, :class:`ForceFailure` — a finished child gives SUCCESS (FAILURE).
* :class:`Repeat` (``num_cycles``, -1 forever) — re-runs a succeeding child within the same tick
  until it has succeeded ``num_cycles`` times; a FAILURE ends it with FAILURE.
* :class:`RetryUntilSuccessful` (``num_attempts``, -1 forever) — re-runs a failing child, up to
  ``num_attempts`` attempts in all; a SUCCESS ends it.
* :class:`KeepRunningUntilFailure` — RUNNING while the child succeeds; FAILURE when it fails.
* :class:`RunOnce` (``then_skip``, default true) — the child runs to its end once; afterwards the
  node is skipped (or, with ``then_skip=false``, returns the child's status of that one run).
* :class:`Precondition` (``if``, ``else`` = FAILURE) — the script ``if`` decides whether the child
  starts; once started it runs to its end without re-checking; otherwise ``else`` is returned
  (SUCCESS, FAILURE, RUNNING or SKIPPED).  As in BT.CPP 4.10, halting the node while its child
  runs does not re-arm the check: the next tick continues with the child.

Timed decorators (``Timeout``, ``Delay``) are in :mod:`behaviours.bt.timing`.
"""

from __future__ import annotations

from typing import Generator

import py_trees
from py_trees.common import Status

from .base import SKIPPED, BTDecorator, NodeConfigurationError, Skipped, TickResult, halt, tick_child
from .blackboard import ROOT, Scope
from .script import parse, truthy

__all__ = ["Inverter", "ForceSuccess", "ForceFailure", "Repeat", "RetryUntilSuccessful", "KeepRunningUntilFailure",
           "RunOnce", "Precondition", "parse_status", "parse_count", "parse_bool"]

Gen = Generator[py_trees.behaviour.Behaviour, None, TickResult]


def parse_count(value: object, what: str) -> int:
    """A count as BT.CPP reads ``num_cycles``/``num_attempts``: a whole number, -1 meaning forever."""
    if isinstance(value, bool):
        raise NodeConfigurationError(f"{what} must be a whole number (-1 for ever), got {value!r}")
    try:
        number = int(str(value).strip())
    except ValueError:
        raise NodeConfigurationError(f"{what} must be a whole number (-1 for ever), got {value!r}") from None
    if number < -1:
        raise NodeConfigurationError(f"{what} must be -1 (for ever) or at least 0, got {number}")
    return number


def parse_bool(value: object, what: str) -> bool:
    """BT.CPP's ``convertFromString<bool>``: true/false (any case), 1/0."""
    if isinstance(value, bool):
        return value
    text = str(value).strip()
    if text in ("true", "True", "TRUE", "1"):
        return True
    if text in ("false", "False", "FALSE", "0"):
        return False
    raise NodeConfigurationError(f"{what} must be true or false, got {value!r}")


def parse_status(value: object, what: str) -> Status | Skipped:
    """A NodeStatus written in XML: SUCCESS, FAILURE, RUNNING or SKIPPED (IDLE is refused)."""
    if isinstance(value, (Status, Skipped)) and value != Status.INVALID:
        return value
    text = str(value).strip()
    table = {"SUCCESS": Status.SUCCESS, "FAILURE": Status.FAILURE, "RUNNING": Status.RUNNING, "SKIPPED": SKIPPED}
    if text not in table:
        raise NodeConfigurationError(f"{what} must be SUCCESS, FAILURE, RUNNING or SKIPPED, got {value!r}")
    return table[text]


class Inverter(BTDecorator):
    """BT.CPP ``Inverter``."""

    tag = "Inverter"

    def bt_tick(self) -> Gen:
        result = yield from tick_child(self.decorated)
        if result == Status.SUCCESS:
            return Status.FAILURE
        if result == Status.FAILURE:
            return Status.SUCCESS
        return result


class ForceSuccess(BTDecorator):
    """BT.CPP ``ForceSuccess``."""

    tag = "ForceSuccess"
    forced = Status.SUCCESS

    def bt_tick(self) -> Gen:
        result = yield from tick_child(self.decorated)
        if result in (Status.SUCCESS, Status.FAILURE):
            return self.forced
        return result


class ForceFailure(ForceSuccess):
    """BT.CPP ``ForceFailure``; as a Fallback's last resort it notes why the sibling before it failed."""

    tag = "ForceFailure"
    forced = Status.FAILURE

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None) -> None:
        super().__init__(child, name)
        self.cause = ""

    def initialise(self) -> None:
        # It runs because the sibling before it just failed (a "let it settle", a "put it back"):
        # note why now, the Fallback resets that sibling later.
        from .reasons import failure_reason, is_fallback

        self.cause = ""
        siblings = self.parent.children if self.parent is not None and is_fallback(self.parent) else []
        k = next((i for i, c in enumerate(siblings) if c is self), 0)
        if k > 0 and siblings[k - 1].status == Status.FAILURE:
            self.cause = failure_reason(siblings[k - 1])

    def bt_tick(self) -> Gen:
        result = yield from super().bt_tick()
        inner = self.decorated
        if result == Status.RUNNING:
            self.feedback_message = inner.feedback_message
        elif result == Status.FAILURE:
            self.feedback_message = f"forced failure ({inner.name}: {inner.feedback_message})"
        return result


class Repeat(BTDecorator):
    """BT.CPP ``Repeat``: run a succeeding child ``num_cycles`` times (-1: for ever)."""

    tag = "Repeat"

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None, *, num_cycles: int) -> None:
        super().__init__(child, name)
        self.num_cycles = parse_count(num_cycles, "Repeat num_cycles")
        self.count = 0

    def halt_state(self) -> None:
        self.count = 0

    def _loop(self) -> bool:
        return self.count < self.num_cycles or self.num_cycles == -1

    def bt_tick(self) -> Gen:
        while self._loop():
            result = yield from tick_child(self.decorated)
            if result == Status.SUCCESS:
                self.count += 1
                halt(self.decorated)
            elif result == Status.FAILURE:
                self.count = 0
                halt(self.decorated)
                return Status.FAILURE
            elif result == Status.RUNNING:
                return Status.RUNNING
            else:
                halt(self.decorated)
                return SKIPPED
        self.count = 0
        return Status.SUCCESS


class RetryUntilSuccessful(BTDecorator):
    """BT.CPP ``RetryUntilSuccessful``: up to ``num_attempts`` attempts (-1: for ever)."""

    tag = "RetryUntilSuccessful"

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None, *, num_attempts: int) -> None:
        super().__init__(child, name)
        self.num_attempts = parse_count(num_attempts, "RetryUntilSuccessful num_attempts")
        self.tries = 0
        self.failures = 0  # failed attempts since the node started (kept after it ends, for reports)
        self.last_failure = ""  # why the last attempt failed: its failing leaf and feedback

    def initialise(self) -> None:
        self.failures, self.last_failure = 0, ""

    def halt_state(self) -> None:
        self.tries = 0

    def _failed(self) -> None:
        from .reasons import failure_reason

        self.failures += 1
        self.last_failure = failure_reason(self.decorated)
        if self._loop():
            total = "unlimited" if self.num_attempts == -1 else self.num_attempts
            self.feedback_message = (f"attempt {self.tries} of {total} failed ({self.last_failure}); trying again")
        else:
            self.feedback_message = f"gave up after {self.num_attempts} attempts; last: {self.last_failure}"

    def _loop(self) -> bool:
        return self.tries < self.num_attempts or self.num_attempts == -1

    def bt_tick(self) -> Gen:
        while self._loop():
            result = yield from tick_child(self.decorated)
            if result == Status.SUCCESS:
                self.tries = 0
                halt(self.decorated)
                return Status.SUCCESS
            if result == Status.FAILURE:
                self.tries += 1
                self._failed()
                halt(self.decorated)
                continue
            if result == Status.RUNNING:
                return Status.RUNNING
            halt(self.decorated)
            return SKIPPED
        self.tries = 0
        return Status.FAILURE


class KeepRunningUntilFailure(BTDecorator):
    """BT.CPP ``KeepRunningUntilFailure``."""

    tag = "KeepRunningUntilFailure"

    def bt_tick(self) -> Gen:
        result = yield from tick_child(self.decorated)
        if result == Status.FAILURE:
            halt(self.decorated)
            return Status.FAILURE
        if result == Status.SUCCESS:
            halt(self.decorated)
            return Status.RUNNING
        if result == Status.RUNNING:
            return Status.RUNNING
        return Status.RUNNING  # BT.CPP returns its own status, RUNNING since the start of the tick


class RunOnce(BTDecorator):
    """BT.CPP ``RunOnce``: the child runs (to its end) once per life of the node."""

    tag = "RunOnce"

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None, *,
                 then_skip: bool | str = True) -> None:
        super().__init__(child, name)
        self.then_skip = parse_bool(then_skip, "RunOnce then_skip")
        self.already_ticked = False
        self.returned: TickResult = Status.INVALID

    def bt_tick(self) -> Gen:
        if self.already_ticked:
            return SKIPPED if self.then_skip else self.returned
        result = yield from tick_child(self.decorated)
        if result in (Status.SUCCESS, Status.FAILURE):
            self.already_ticked = True
            self.returned = result
            halt(self.decorated)
        return result


class Precondition(BTDecorator):
    """BT.CPP ``Precondition``: start the child only if the script ``if`` is true, else return ``else``."""

    tag = "Precondition"

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None, *, condition: str,
                 else_status: Status | Skipped | str = Status.FAILURE, scope: Scope = ROOT) -> None:
        super().__init__(child, name)
        self.condition = condition
        self.program = parse(condition)
        self.else_status = parse_status(else_status, "Precondition else")
        self.scope = scope
        self.children_running = False

    def bt_tick(self) -> Gen:
        if not self.children_running:
            self.children_running = truthy(self.program.run(self.scope))
        if not self.children_running:
            self.feedback_message = f"condition {self.condition!r} is false"
            return self.else_status
        result = yield from tick_child(self.decorated)
        if result in (Status.SUCCESS, Status.FAILURE):
            halt(self.decorated)
            self.children_running = False
        return result
