"""BehaviorTree.CPP 4's built-in actions: scripts, constants and blackboard writes (one tick each).

* :class:`Script` (``code``) — runs the script, SUCCESS (a run-time error raises, as BT.CPP throws).
* :class:`ScriptCondition` (``code``) — SUCCESS if the script's value is true, else FAILURE.
* :class:`AlwaysSuccess`, :class:`AlwaysFailure`; :class:`UnsetBlackboard` (``key``) removes an entry.
* :class:`SetBlackboard` (``value``, ``output_key``) — writes ``value`` (a literal, or the entry a
  ``{key}`` reference names) into the entry ``output_key``; a literal string written into an
  existing number entry is converted, as BT.CPP's typed entries convert it.

Scripts are parsed when the node is built, so a bad program is refused when it is loaded.
"""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from .blackboard import ROOT, Literal, Reference, Scope, resolve_reference
from .script import ScriptRuntimeError, parse, truthy, _store_into

__all__ = ["Script", "ScriptCondition", "AlwaysSuccess", "AlwaysFailure", "SetBlackboard", "UnsetBlackboard"]


class Script(py_trees.behaviour.Behaviour):
    """BT.CPP ``Script``: run ``code`` over the blackboard; SUCCESS."""

    tag = "Script"
    asynchronous = False

    def __init__(self, name: str | None = None, *, code: str, scope: Scope = ROOT) -> None:
        super().__init__(name or self.tag)
        self.code = code
        self.program = parse(code)
        self.scope = scope

    def update(self) -> Status:
        self.program.run(self.scope)
        return Status.SUCCESS


class ScriptCondition(Script):
    """BT.CPP ``ScriptCondition``: SUCCESS if ``code`` evaluates true, else FAILURE."""

    tag = "ScriptCondition"

    def update(self) -> Status:
        value = self.program.run(self.scope)
        if truthy(value):
            self.feedback_message = f"{self.code!r} is true"
            return Status.SUCCESS
        self.feedback_message = f"{self.code!r} is false"
        return Status.FAILURE


class AlwaysSuccess(py_trees.behaviour.Behaviour):
    """BT.CPP ``AlwaysSuccess``."""

    tag = "AlwaysSuccess"
    asynchronous = False

    def __init__(self, name: str | None = None) -> None:
        super().__init__(name or self.tag)

    def update(self) -> Status:
        return Status.SUCCESS


class AlwaysFailure(py_trees.behaviour.Behaviour):
    """BT.CPP ``AlwaysFailure``."""

    tag = "AlwaysFailure"
    asynchronous = False

    def __init__(self, name: str | None = None) -> None:
        super().__init__(name or self.tag)

    def update(self) -> Status:
        return Status.FAILURE


class SetBlackboard(py_trees.behaviour.Behaviour):
    """BT.CPP ``SetBlackboard``: ``output_key`` := ``value`` (literal text or a ``{key}`` reference).

    ``output_key`` is the entry's name (``"goal"``) or a reference (``"{goal}"``), as BT.CPP's
    bidirectional port accepts both.  A reference to an entry that does not exist raises.
    """

    tag = "SetBlackboard"
    asynchronous = False

    def __init__(self, name: str | None = None, *, value: str, output_key: str, scope: Scope = ROOT) -> None:
        super().__init__(name or self.tag)
        self.value = value
        target = resolve_reference(output_key, "output_key")
        self.output_key = target.key if isinstance(target, Reference) else output_key
        self.source = resolve_reference(value, "value")
        self.scope = scope

    def update(self) -> Status:
        if isinstance(self.source, Literal):
            new = self.source.text
        else:
            if not self.scope.exists(self.source.key):
                raise ScriptRuntimeError(f"SetBlackboard {self.name!r}: can't find the entry {self.source.key!r} "
                                         "referred to by value")
            new = self.scope.get(self.source.key)
        if new is None:
            self.feedback_message = "value is empty"
            return Status.FAILURE
        existing = self.scope.get(self.output_key) if self.scope.exists(self.output_key) else None
        if isinstance(new, str) and existing is not None and not isinstance(existing, str):
            new = _store_into(existing, new, self.output_key)
        self.scope.set(self.output_key, new)
        self.feedback_message = f"{self.output_key} = {new!r}"
        return Status.SUCCESS


class UnsetBlackboard(py_trees.behaviour.Behaviour):
    """BT.CPP ``UnsetBlackboard``: remove the entry ``key`` (nothing to do if it does not exist); SUCCESS."""

    tag = "UnsetBlackboard"
    asynchronous = False

    def __init__(self, name: str | None = None, *, key: str, scope: Scope = ROOT) -> None:
        super().__init__(name or self.tag)
        target = resolve_reference(key, "key")
        self.key = target.key if isinstance(target, Reference) else key
        self.scope = scope

    def update(self) -> Status:
        py_trees.blackboard.Blackboard.storage.pop(self.scope.key(self.key), None)
        return Status.SUCCESS
