"""How BehaviorTree.CPP's node life maps onto py_trees' (the base classes of behaviours/bt/).

=====================  ==========================================================================
BT.CPP                  here
=====================  ==========================================================================
IDLE                    ``Status.INVALID``
RUNNING/SUCCESS/FAILURE the same ``Status``
SKIPPED (returned)      a node that ends its tick ``INVALID`` was skipped (BT.CPP also leaves a
                        skipped node IDLE and only tells its parent); :data:`SKIPPED` is the
                        value :func:`tick_child` returns for it
``executeTick()``       ``yield from tick_child(child)`` inside a parent's tick generator
``haltChild(i)``        :func:`halt` (``child.stop(INVALID)`` if it is not IDLE already)
``halt()`` of a node    ``stop(Status.INVALID)``: :meth:`BTNode.halt_state` resets the node's
                        counters, then every child is halted
=====================  ==========================================================================

A BT.CPP control or decorator is a py_trees Composite/Decorator whose ``tick()`` generator runs
:meth:`BTNode.bt_tick` (written like BT.CPP's ``tick()``: it ticks children with
``yield from tick_child(...)`` and returns the node's new status) and then settles the
node's status.  Children are ticked through py_trees' own generators, so visitors (the run
recorder) see every node that ran.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Generator, Iterator

import py_trees
from py_trees.common import Status

from common.errors import TherbligError

from .clock import ClockError, TreeClock, clock_from_setup

__all__ = ["SKIPPED", "Skipped", "BTNode", "BTControl", "BTDecorator", "ClockedMixin", "tick_child", "halt",
           "status_name", "NodeConfigurationError", "TickResult", "is_asynchronous", "halt_before_start"]


class NodeConfigurationError(TherbligError, ValueError):
    """A node built with parameters BehaviorTree.CPP would refuse (wrong child count, bad threshold...)."""


class Skipped:
    """The SKIPPED status BT.CPP returns to a parent (py_trees has no such status)."""

    _instance: "Skipped | None" = None

    def __new__(cls) -> "Skipped":
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "SKIPPED"

    name = "SKIPPED"


SKIPPED = Skipped()
TickResult = Status | Skipped


def status_name(status: Any) -> str:
    """BT.CPP's name of a status: IDLE, RUNNING, SUCCESS, FAILURE or SKIPPED."""
    if status is SKIPPED:
        return "SKIPPED"
    if status == Status.INVALID:
        return "IDLE"
    return status.name if isinstance(status, Status) else str(status)


# Halts a reactive node owes before an asynchronous leaf under the child it is ticking starts.
_PENDING_HALTS: list[list[py_trees.behaviour.Behaviour]] = []


def is_asynchronous(leaf: py_trees.behaviour.Behaviour) -> bool:
    """Does ``leaf`` start work that outlives a tick?  Declared (``asynchronous = True``) or seen RUNNING."""
    declared = getattr(leaf, "asynchronous", None)
    if declared is not None:
        return bool(declared)
    return bool(getattr(leaf, "_bt_seen_running", False))


@contextmanager
def halt_before_start(nodes: list[py_trees.behaviour.Behaviour]) -> Iterator[None]:
    """While ticking a branch, halt ``nodes`` just before any asynchronous leaf in it starts."""
    group = [n for n in nodes if n.status == Status.RUNNING]
    _PENDING_HALTS.append(group)
    try:
        yield
    finally:
        _PENDING_HALTS.remove(group)


def tick_child(child: py_trees.behaviour.Behaviour) -> Generator[py_trees.behaviour.Behaviour, None, TickResult]:
    """Tick ``child`` (yielding every node it ticks) and return its status, :data:`SKIPPED` included."""
    if not child.children and child.status != Status.RUNNING and _PENDING_HALTS and is_asynchronous(child):
        for group in _PENDING_HALTS:
            for node in group:
                halt(node)
            group.clear()
    yield from child.tick()
    if not child.children and child.status == Status.RUNNING:
        child._bt_seen_running = True
    return SKIPPED if child.status == Status.INVALID else child.status


def halt(child: py_trees.behaviour.Behaviour) -> None:
    """BT.CPP's ``haltChild``: a RUNNING child is halted, a finished one reset to IDLE."""
    if child.status != Status.INVALID:
        child.stop(Status.INVALID)


class BTNode:
    """Mixin: a node whose tick is :meth:`bt_tick`, with BT.CPP's halting."""

    #: BT.CPP's XML tag of the node (set by every concrete class).
    tag: str = ""

    def bt_tick(self) -> Generator[py_trees.behaviour.Behaviour, None, TickResult]:  # pragma: no cover
        raise NotImplementedError
        yield

    def update(self) -> Status:
        """Unused: a BT.CPP node's work is in :meth:`bt_tick` (py_trees asks for the method)."""
        return Status.INVALID

    def halt_state(self) -> None:
        """Reset the node's own counters when it is halted (BT.CPP's ``halt()`` overrides)."""

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        # BTControl.tick and BTDecorator.tick below repeat this body (written out: one generator
        # fewer a node per tick, issue 12's cost): keep the three in step
        if self.status != Status.RUNNING:
            self.initialise()
        result = yield from self.bt_tick()
        self._settle(result)
        yield self

    def _settle(self, result: TickResult) -> None:
        if result is SKIPPED:
            self.status = Status.INVALID  # skipped: IDLE, the parent has been told
        elif result == Status.RUNNING:
            self.status = Status.RUNNING
        elif result in (Status.SUCCESS, Status.FAILURE):
            self.terminate(result)
            self.status = result
        else:
            raise TherbligError(f"node {self.name!r} returned {result!r}, which is not a status")

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if new_status == Status.INVALID:
            self.halt_state()
            for child in self.children:
                halt(child)
        self.terminate(new_status)
        self.status = new_status
        self.iterator = self.tick()

    def reset_children(self) -> None:
        """BT.CPP's ``resetChildren()``: halt the RUNNING ones, set every child IDLE."""
        for child in self.children:
            halt(child)


class BTControl(BTNode, py_trees.composites.Composite):
    """Base of BT.CPP's control nodes (several children)."""

    min_children = 1
    max_children: int | None = None

    def __init__(self, name: str | None = None, children: list | None = None) -> None:
        py_trees.composites.Composite.__init__(self, name or self.tag or type(self).__name__, children)

    def check_children(self) -> None:
        n = len(self.children)
        if n < self.min_children or (self.max_children is not None and n > self.max_children):
            want = (f"{self.min_children}" if self.max_children == self.min_children else
                    f"{self.min_children} to {self.max_children}" if self.max_children else
                    f"at least {self.min_children}")
            raise NodeConfigurationError(f"{self.tag} {self.name!r} needs {want} children, has {n}")

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        # BTNode.tick's body written out, not delegated to with ``yield from``: every node a
        # control's branch yields passes through one generator fewer (controls are ticked at
        # every tree tick, most of the tree's own cost)
        self.check_children()
        if self.status != Status.RUNNING:
            self.initialise()
        result = yield from self.bt_tick()
        self._settle(result)
        yield self


class BTDecorator(BTNode, py_trees.decorators.Decorator):
    """Base of BT.CPP's decorators (one child).

    Like BT.CPP's ``DecoratorNode::executeTick``, a child that finished (SUCCESS or FAILURE) is
    reset to IDLE after the decorator's tick, so its pre-conditions are checked afresh next time.
    """

    reset_finished_child = True

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str | None = None) -> None:
        py_trees.decorators.Decorator.__init__(self, name=name or self.tag or type(self).__name__, child=child)

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        result = yield from self.bt_tick()
        if self.reset_finished_child and self.decorated.status in (Status.SUCCESS, Status.FAILURE):
            halt(self.decorated)
        self._settle(result)
        yield self


class ClockedMixin:
    """Nodes that read the tree's clock (given to ``setup(clock=...)`` or the arm's ``time()``)."""

    clock: TreeClock | None = None

    def setup(self, **kwargs: Any) -> None:
        clock = clock_from_setup(kwargs)
        if clock is not None:
            self.clock = clock

    def now(self) -> float:
        if self.clock is None:
            raise ClockError(f"{self.tag} {self.name!r} has no clock: set the tree up with "
                             "BehaviourTree(root).setup(clock=...) (or arm=... whose time() is used)")
        return float(self.clock.now())
