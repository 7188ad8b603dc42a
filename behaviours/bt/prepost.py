"""BehaviorTree.CPP's pre- and post-condition attributes, as a wrapper any node can get.

In BT.CPP every node may carry scripts that run around its tick (``TreeNode::executeTick``)::

    <MoveTo goal="{g}" _skipIf="at_goal" _while="battery > 20" _onSuccess="moves += 1"/>

Here :class:`Conditions` wraps the node (any py_trees behaviour: a skill, a condition, a BT.CPP
control) and is the node as its parent sees it; the exporter writes its scripts back as the
wrapped node's attributes.  :func:`with_conditions` returns the node itself when no script is
given.

=============  =====================================================================================
attribute       semantics (BT.CPP 4.10)
=============  =====================================================================================
``_failureIf``  checked when the node is IDLE: if true, FAILURE without ticking it
``_successIf``  checked when IDLE: if true, SUCCESS without ticking it
``_skipIf``     checked when IDLE: if true, SKIPPED without ticking it
``_while``      checked when IDLE (false: SKIPPED) and on every tick while RUNNING (false: the node
                is halted, ``_onHalted`` runs, SKIPPED)
``_onSuccess``  runs after the node (or ``_successIf``) gives SUCCESS
``_onFailure``  runs after the node (or ``_failureIf``) gives FAILURE
``_post``       runs after every SUCCESS or FAILURE (not after a halt: BT.CPP's code, whose docs
                say otherwise)
``_onHalted``   runs when the node is halted while RUNNING
=============  =====================================================================================

Pre-conditions are checked in the order ``_failureIf``, ``_successIf``, ``_skipIf``, ``_while``;
the first that triggers decides.  A node that finished (SUCCESS/FAILURE) and is ticked again
before its parent resets it is ticked without checking them, as in BT.CPP.
"""

from __future__ import annotations

from typing import Generator

import py_trees
from py_trees.common import Status

from .base import SKIPPED, BTDecorator, TickResult, halt, tick_child
from .blackboard import ROOT, Scope
from .script import Program, parse, truthy

__all__ = ["Conditions", "with_conditions", "PRE_CONDITIONS", "POST_CONDITIONS", "ATTRIBUTES"]

PRE_CONDITIONS = ("_failureIf", "_successIf", "_skipIf", "_while")
POST_CONDITIONS = ("_onHalted", "_onFailure", "_onSuccess", "_post")
ATTRIBUTES = PRE_CONDITIONS + POST_CONDITIONS

Gen = Generator[py_trees.behaviour.Behaviour, None, TickResult]


class Conditions(BTDecorator):
    """The pre/post-condition scripts of one node; ``scripts`` maps attribute names to code."""

    tag = ""  # not a tag of its own: its scripts are attributes of the wrapped node
    reset_finished_child = False  # the wrapper *is* the node: its parent resets it

    def __init__(self, child: py_trees.behaviour.Behaviour, scripts: dict[str, str], *, scope: Scope = ROOT) -> None:
        unknown = sorted(set(scripts) - set(ATTRIBUTES))
        if unknown:
            from .script import ScriptError

            raise ScriptError(f"node {child.name!r}: unknown condition attribute {unknown[0]!r} "
                              f"(known: {', '.join(ATTRIBUTES)})")
        super().__init__(child, name=child.name)
        self.scripts = {k: v for k, v in scripts.items() if v is not None}
        self.programs: dict[str, Program] = {k: parse(v) for k, v in self.scripts.items()}
        self.scope = scope

    @property
    def wrapped(self) -> py_trees.behaviour.Behaviour:
        return self.decorated

    def _run(self, attribute: str) -> object:
        program = self.programs.get(attribute)
        return None if program is None else program.run(self.scope)

    def _pre(self) -> TickResult | None:
        if self.status == Status.INVALID:
            for attribute in PRE_CONDITIONS:
                program = self.programs.get(attribute)
                if program is None:
                    continue
                value = truthy(program.run(self.scope))
                if attribute == "_failureIf" and value:
                    return Status.FAILURE
                if attribute == "_successIf" and value:
                    return Status.SUCCESS
                if attribute == "_skipIf" and value:
                    return SKIPPED
                if attribute == "_while" and not value:
                    return SKIPPED
        elif self.status == Status.RUNNING and "_while" in self.programs:
            if not truthy(self._run("_while")):
                halt(self.decorated)
                self._run("_onHalted")
                return SKIPPED
        return None

    def bt_tick(self) -> Gen:
        result = self._pre()
        if result is not None:
            self.feedback_message = f"pre-condition: {result!r}"
        else:
            result = yield from tick_child(self.decorated)
            self.feedback_message = self.decorated.feedback_message
        if result == Status.SUCCESS:
            self._run("_onSuccess")
        elif result == Status.FAILURE:
            self._run("_onFailure")
        if result in (Status.SUCCESS, Status.FAILURE):
            self._run("_post")
        return result

    def stop(self, new_status: Status = Status.INVALID) -> None:
        was_running = self.status == Status.RUNNING
        super().stop(new_status)
        if new_status == Status.INVALID and was_running:
            self._run("_onHalted")


def with_conditions(node: py_trees.behaviour.Behaviour, scripts: dict[str, str | None] | None = None, *,
                    scope: Scope = ROOT) -> py_trees.behaviour.Behaviour:
    """``node`` wrapped in :class:`Conditions` if any script is given, else ``node`` itself."""
    given = {k: v for k, v in (scripts or {}).items() if v}
    if not given:
        return node
    return Conditions(node, given, scope=scope)
