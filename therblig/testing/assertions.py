"""Assertions that read like the behaviour: a node's status, which nodes ran and how often, the
blackboard's values, why something failed, and the order of events in a run log.

Nodes are found by the name they carry in the program (``"G red"``), as a reader of the tree
or of Groot2 sees them.  Each assertion fails with what it found, so a failing test says what
the tree did instead.
"""

from __future__ import annotations

import os
from collections import Counter
from typing import Any, Sequence

import py_trees
from py_trees.common import Status

from behaviours.bt.recorder import RunLog, read_log

from .ticking import Tree, describe, root_of

__all__ = ["find_node", "assert_status", "TickCounter", "count_ticks", "assert_ran", "assert_not_ran",
           "blackboard_value", "assert_blackboard", "failure_reason", "assert_failure_reason",
           "run_events", "assert_events_in_order", "ANY"]

ANY = object()  #: ``assert_blackboard(key)`` / ``assert_blackboard(key, ANY)``: the key is set, whatever its value
_MISSING = object()


def find_node(tree: Tree, name: str) -> py_trees.behaviour.Behaviour:
    """The one node called ``name``; an AssertionError listing the names there are otherwise."""
    root = root_of(tree)
    nodes = list(_preorder(root))
    found = [n for n in nodes if n.name == name]
    if len(found) == 1:
        return found[0]
    names = ", ".join(repr(n.name) for n in nodes)
    if not found:
        raise AssertionError(f"no node called {name!r} in {root.name!r}; its nodes are {names}")
    raise AssertionError(f"{len(found)} nodes are called {name!r} in {root.name!r}; give them distinct names")


def _preorder(node: py_trees.behaviour.Behaviour):
    """The root first, then each child's subtree in order: the order a reader of the program sees."""
    yield node
    for child in node.children:
        yield from _preorder(child)


def assert_status(tree: Tree, name: str, status: Status) -> None:
    """The node called ``name`` has ``status`` now (py_trees' INVALID is BT.CPP's IDLE)."""
    node = find_node(tree, name)
    if node.status != status:
        why = f" ({node.feedback_message})" if node.feedback_message else ""
        raise AssertionError(f"{name!r} is {node.status.name}{why}, expected {status.name}:\n{describe(tree)}")


class TickCounter(py_trees.visitors.VisitorBase):
    """A visitor that counts, per node name, how many ticks reached it and how many times it started.

    ``ticks[name]``: ticks in which the node was ticked; ``starts[name]``: ticks in which it was
    ticked while not already RUNNING (its ``initialise`` ran); ``ran``: names in the order they
    were first ticked (within one tick, a parent before its children, as they were entered).
    """

    def __init__(self) -> None:
        super().__init__(full=False)
        self.ticks: Counter[str] = Counter()
        self.starts: Counter[str] = Counter()
        self.ran: list[str] = []
        self._was: dict[Any, Status] = {}
        self._visited: set[Any] = set()

    def attach(self, tree: py_trees.trees.BehaviourTree) -> "TickCounter":
        tree.add_visitor(self)
        tree.add_pre_tick_handler(self._before)
        tree.add_post_tick_handler(self._after)
        return self

    def _before(self, tree: py_trees.trees.BehaviourTree) -> None:
        self._was = {n.id: n.status for n in tree.root.iterate()}
        self._visited = set()

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        if behaviour.id in self._visited:
            return  # ticked twice within one tick (under a Repeat): one tick, one start
        self._visited.add(behaviour.id)
        self.ticks[behaviour.name] += 1
        if self._was.get(behaviour.id) != Status.RUNNING:
            self.starts[behaviour.name] += 1

    def _after(self, tree: py_trees.trees.BehaviourTree) -> None:
        known = set(self.ran)
        for node in _preorder(tree.root):
            if node.id in self._visited and node.name not in known:
                self.ran.append(node.name)
                known.add(node.name)


def count_ticks(tree: py_trees.trees.BehaviourTree) -> TickCounter:
    """Attach a :class:`TickCounter` to ``tree`` (a ``BehaviourTree``: visitors need one) and return it."""
    if not isinstance(tree, py_trees.trees.BehaviourTree):
        raise TypeError("count_ticks needs a py_trees BehaviourTree (wrap the root: BehaviourTree(root))")
    return TickCounter().attach(tree)


def assert_ran(counter: TickCounter, name: str, *, starts: int | None = None, ticks: int | None = None) -> None:
    """``name`` was ticked at all, and if given, started ``starts`` times / ticked in ``ticks`` ticks."""
    if counter.ticks[name] == 0:
        raise AssertionError(f"{name!r} never ran; the nodes that ran are {counter.ran}")
    if starts is not None and counter.starts[name] != starts:
        raise AssertionError(f"{name!r} started {counter.starts[name]} times, expected {starts}")
    if ticks is not None and counter.ticks[name] != ticks:
        raise AssertionError(f"{name!r} was ticked in {counter.ticks[name]} ticks, expected {ticks}")


def assert_not_ran(counter: TickCounter, name: str) -> None:
    if counter.ticks[name]:
        raise AssertionError(f"{name!r} ran ({counter.ticks[name]} ticks, {counter.starts[name]} starts); expected it not to")


def _key(key: str) -> str:
    return key if key.startswith("/") else "/" + key


def blackboard_value(key: str, default: Any = _MISSING) -> Any:
    """The blackboard's value at ``key`` (``"cubes/red"`` or ``"/cubes/red"``)."""
    storage = py_trees.blackboard.Blackboard.storage
    if _key(key) in storage:
        return storage[_key(key)]
    if default is not _MISSING:
        return default
    raise AssertionError(f"the blackboard has no {_key(key)!r}; its keys are {sorted(storage)}")


def assert_blackboard(key: str, expected: Any = ANY) -> None:
    """``key`` is on the blackboard, and equals ``expected`` unless that is :data:`ANY`."""
    value = blackboard_value(key)
    if expected is not ANY and not _equal(value, expected):
        raise AssertionError(f"blackboard {_key(key)!r} is {value!r}, expected {expected!r}")


def _equal(a: Any, b: Any) -> bool:
    try:
        result = a == b
        return bool(result if not hasattr(result, "all") else result.all())
    except (ValueError, TypeError):
        return False


def failure_reason(tree: Tree, name: str | None = None) -> str:
    """Why the node ``name`` (default: the root) failed: for the root, the failing leaf and its
    feedback message as ``planners.compile.failure_reason`` traces it; for a node, its feedback."""
    from planners.compile import failure_reason as trace

    if name is None:
        return trace(root_of(tree))
    return str(find_node(tree, name).feedback_message)


def assert_failure_reason(tree: Tree, contains: str, name: str | None = None) -> None:
    """The root (or ``name``) failed, and the reason mentions ``contains``."""
    node = find_node(tree, name) if name is not None else root_of(tree)
    if node.status != Status.FAILURE:
        raise AssertionError(f"{node.name!r} is {node.status.name}, not FAILURE:\n{describe(tree)}")
    reason = failure_reason(tree, name)
    if contains not in reason:
        raise AssertionError(f"{node.name!r} failed because {reason!r}, which does not mention {contains!r}")


def run_events(log: RunLog | str | os.PathLike) -> list[tuple[int, str, str, str]]:
    """Every status change in a run log as ``(tick, node name, old, new)``, in order."""
    log = log if isinstance(log, RunLog) else read_log(log)
    names = [n["name"] for n in log.nodes]
    return [(line["tick"], names[c[0]], c[1], c[2]) for line in log.ticks for c in line["changes"]]


def assert_events_in_order(log: RunLog | str | os.PathLike, expected: Sequence[tuple[str, str]]) -> None:
    """The log shows each ``(node name, NEW status)`` of ``expected`` in this order (others may come between)."""
    events = run_events(log)
    at = 0
    for want in expected:
        while at < len(events) and (events[at][1], events[at][3]) != tuple(want):
            at += 1
        if at == len(events):
            seen = [f"{e[1]}→{e[3]}" for e in events]
            raise AssertionError(f"no {want[0]}→{want[1]} after the events before it in {list(expected)}; "
                                 f"the log's events are {seen}")
        at += 1

