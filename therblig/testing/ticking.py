"""Deterministic ticking: tick a tree a fixed number of times, or until it reaches a status.

A behaviour test should fail with the tree in front of the reader, not with "assert RUNNING ==
SUCCESS".  :func:`tick_until` therefore raises an :class:`AssertionError` that shows every node's
status and why the failed ones failed.  Time moves only when the test says so: pass
``between=world.advance`` (a fake world), ``between=lambda: clock.advance(0.1)`` (a
:class:`~behaviours.bt.clock.ManualClock`) or nothing (a tree that does not read time).
"""

from __future__ import annotations

from typing import Callable

import py_trees
from py_trees.common import Status

__all__ = ["tick_once", "tick_n", "tick_until", "describe", "root_of"]

Tree = py_trees.trees.BehaviourTree | py_trees.behaviour.Behaviour


def root_of(tree: Tree) -> py_trees.behaviour.Behaviour:
    """The root behaviour of a ``BehaviourTree``, or the behaviour itself."""
    if isinstance(tree, py_trees.trees.BehaviourTree):
        return tree.root
    if isinstance(tree, py_trees.behaviour.Behaviour):
        return tree
    raise TypeError(f"expected a py_trees BehaviourTree or Behaviour, got {type(tree).__name__}")


def describe(tree: Tree) -> str:
    """The tree drawn with every node's status, then the feedback of each node that failed."""
    root = root_of(tree)
    lines = [py_trees.display.unicode_tree(root, show_status=True).rstrip()]
    failed = [n for n in root.iterate() if n.status == Status.FAILURE and n.feedback_message]
    if failed:
        lines.append("failures:")
        lines += [f"  {n.name}: {n.feedback_message}" for n in failed]
    return "\n".join(lines)


def tick_once(tree: Tree) -> Status:
    """One tick (``BehaviourTree.tick()`` so visitors and handlers run, or ``tick_once()``); the root's status."""
    if isinstance(tree, py_trees.trees.BehaviourTree):
        tree.tick()
    else:
        root_of(tree).tick_once()
    return root_of(tree).status


def tick_n(tree: Tree, n: int, *, between: Callable[[], object] | None = None) -> list[Status]:
    """Tick ``n`` times, calling ``between()`` after each tick; the root's status after each."""
    if n < 0:
        raise ValueError(f"tick_n: n must be >= 0, got {n}")
    statuses = []
    for _ in range(n):
        statuses.append(tick_once(tree))
        if between is not None:
            between()
    return statuses


def tick_until(tree: Tree, status: Status = Status.SUCCESS, max_ticks: int = 100, *,
               between: Callable[[], object] | None = None) -> int:
    """Tick until the root's status is ``status``; return how many ticks it took.

    Raises :class:`AssertionError` (with :func:`describe` of the tree) when the root ends with
    another status, since ticking it again would start it over, or is still not there after
    ``max_ticks`` ticks.
    """
    if max_ticks < 1:
        raise ValueError(f"tick_until: max_ticks must be >= 1, got {max_ticks}")
    root = root_of(tree)
    for n in range(1, max_ticks + 1):
        got = tick_once(tree)
        if got == status:
            return n
        if between is not None:
            between()
        if got in (Status.SUCCESS, Status.FAILURE) or (got == Status.INVALID and status != Status.INVALID):
            raise AssertionError(f"{root.name!r} ended {got.name} after {n} ticks, expected {status.name}:\n"
                                 f"{describe(tree)}")
    raise AssertionError(f"{root.name!r} is still {root.status.name} after {max_ticks} ticks, expected "
                         f"{status.name}:\n{describe(tree)}")
