"""Scripted leaves: behaviours that return given statuses tick by tick and log their life.

What BehaviorTree.CPP's own unit tests use to pin down a control node or a decorator: put
``Scripted("a", "RRS", log)`` leaves under the node and read, from the shared log, which child
started, was ticked and was halted, in which order.
"""

from __future__ import annotations

import py_trees
from py_trees.common import Status

__all__ = ["Scripted", "tick", "running", "S", "F", "R"]

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING
LETTER = {"S": S, "F": F, "R": R}


class Scripted(py_trees.behaviour.Behaviour):
    """Returns the statuses of ``script`` ("RRS", a list, or one repeated letter) tick by tick.

    ``log`` (shared between leaves) records ``start name``, ``tick name`` and ``halt name``
    (a halt is ``terminate(INVALID)`` while RUNNING), so tests read the order of events.
    """

    def __init__(self, name: str, script: str, log: list[str] | None = None, *, asynchronous: bool | None = None):
        super().__init__(name)
        self.script = [LETTER[c] for c in script]
        self.ticks = 0
        self.log = log if log is not None else []
        if asynchronous is not None:
            self.asynchronous = asynchronous

    def initialise(self) -> None:
        self.log.append(f"start {self.name}")

    def update(self) -> Status:
        status = self.script[min(self.ticks, len(self.script) - 1)]
        self.ticks += 1
        self.log.append(f"tick {self.name}")
        return status

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self.log.append(f"halt {self.name}")


def tick(root: py_trees.behaviour.Behaviour, n: int = 1) -> list[str]:
    """Tick ``root`` ``n`` times; the root's status name after each tick."""
    out = []
    for _ in range(n):
        root.tick_once()
        out.append("SKIPPED" if root.status == Status.INVALID else root.status.name)
    return out


def running(root: py_trees.behaviour.Behaviour) -> list[str]:
    """Names of the leaves that are RUNNING now."""
    return [n.name for n in root.iterate() if not n.children and n.status == Status.RUNNING]
