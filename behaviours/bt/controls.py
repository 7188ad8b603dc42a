"""BehaviorTree.CPP 4's sequences, fallbacks and branches, tick for tick as its ``src/controls/``.

* :class:`Sequence` — children in order; a RUNNING child is resumed; a FAILURE restarts from the
  first child next time.  :class:`SequenceWithMemory` resumes even after a FAILURE (at the child
  that failed).  :class:`ReactiveSequence` re-ticks every child from the first on each tick.
* :class:`Fallback`, :class:`ReactiveFallback` — the same with SUCCESS and FAILURE exchanged.
* :class:`IfThenElse` — child 0 decides once, then the chosen branch runs to its end.
* :class:`WhileDoElse` — child 0 is re-checked every tick; switching branch halts the other.
* :class:`Switch` (``Switch2`` ... ``Switch6``) — ``variable`` against ``case_1`` ... (strings,
  then integers, then reals compared, as BT.CPP does); the last child is the default.

Reactive nodes never let two asynchronous children run at once.  BT.CPP 4.10 halts the child that
was RUNNING only *after* an earlier child has started again (issue BehaviorTree.CPP#1031: for a
moment two actions run, e.g. two motions on one arm).  Here the running child is halted *before*
an asynchronous leaf of the child being ticked starts (the fix proposed in BehaviorTree.CPP PR
#93); synchronous children (conditions) are re-checked without disturbing it.  A leaf is
asynchronous if its class says ``asynchronous = True`` or once it has returned RUNNING; the
statuses each tick returns are BT.CPP's.  (Leaves under py_trees' own composites are not seen
starting; there the running sibling is halted right after, as BT.CPP does.)
Skipped children (``_skipIf``) count as in BT.CPP: a node whose children were all skipped is skipped.
"""

from __future__ import annotations

import math
from typing import Any, Generator

import py_trees
from py_trees.common import Status

from .base import SKIPPED, BTControl, NodeConfigurationError, TickResult, halt, halt_before_start, tick_child
from .blackboard import ROOT, Literal, Scope, resolve_reference

__all__ = ["Sequence", "SequenceWithMemory", "ReactiveSequence", "Fallback", "ReactiveFallback", "IfThenElse",
           "WhileDoElse", "Switch", "switch_class", "SWITCHES", "check_string_equality"]

Gen = Generator[py_trees.behaviour.Behaviour, None, TickResult]


class _Ordered(BTControl):
    """Sequence and Fallback share one loop; ``stop_on`` is the status that ends it early."""

    stop_on: Status = Status.FAILURE
    memory_after_stop = False

    def __init__(self, name: str | None = None, children: list | None = None) -> None:
        super().__init__(name, children)
        self.current_index = 0
        self.skipped_count = 0

    def halt_state(self) -> None:
        if not self.memory_after_stop:
            self.current_index = 0
        self.skipped_count = 0

    def bt_tick(self) -> Gen:
        n = len(self.children)
        if self.status != Status.RUNNING:
            self.skipped_count = 0
        while self.current_index < n:
            child = self.children[self.current_index]
            self.current_child = child  # remembered for failure_reason (children are reset to IDLE)
            result = yield from tick_child(child)
            if result == Status.RUNNING:
                return Status.RUNNING
            if result == self.stop_on:
                if self.memory_after_stop:
                    for other in self.children[self.current_index:]:
                        halt(other)
                else:
                    self.reset_children()
                    self.current_index = 0
                return result
            if result is SKIPPED:
                self.skipped_count += 1
            self.current_index += 1
        all_skipped = self.skipped_count == n
        self.reset_children()
        self.current_index, self.skipped_count = 0, 0
        if all_skipped:
            return SKIPPED
        return Status.SUCCESS if self.stop_on == Status.FAILURE else Status.FAILURE


class Sequence(_Ordered):
    """BT.CPP ``Sequence``: SUCCESS when every child succeeded; resumes a RUNNING child; a FAILURE restarts it."""

    tag = "Sequence"


class SequenceWithMemory(_Ordered):
    """BT.CPP ``SequenceWithMemory``: like Sequence, but after a FAILURE it resumes at the failed child."""

    tag = "SequenceWithMemory"
    memory_after_stop = True


class Fallback(_Ordered):
    """BT.CPP ``Fallback``: FAILURE when every child failed; the first SUCCESS ends it."""

    tag = "Fallback"
    stop_on = Status.SUCCESS


class _Reactive(BTControl):
    stop_on: Status = Status.FAILURE

    def __init__(self, name: str | None = None, children: list | None = None) -> None:
        super().__init__(name, children)
        self.running_index = -1

    def halt_state(self) -> None:
        self.running_index = -1

    def bt_tick(self) -> Gen:
        if self.status == Status.INVALID:
            self.running_index = -1
        all_skipped = True
        for index, child in enumerate(self.children):
            # The sibling still RUNNING from an earlier tick is halted *before* an asynchronous
            # leaf in this child starts (BT.CPP halts it only after: two actions run at once).
            others = [c for i, c in enumerate(self.children) if i != index]
            self.current_child = child
            with halt_before_start(others):
                result = yield from tick_child(child)
            all_skipped &= result is SKIPPED
            if result == Status.RUNNING:
                for other in others:
                    halt(other)
                self.running_index = index
                return Status.RUNNING
            if result == self.stop_on:
                self.reset_children()
                self.running_index = -1
                return result
            if result is SKIPPED:
                halt(child)
        self.reset_children()
        self.running_index = -1
        if all_skipped:
            return SKIPPED
        return Status.SUCCESS if self.stop_on == Status.FAILURE else Status.FAILURE


class ReactiveSequence(_Reactive):
    """BT.CPP ``ReactiveSequence``: every tick re-checks the children from the first; a FAILURE halts all."""

    tag = "ReactiveSequence"


class ReactiveFallback(_Reactive):
    """BT.CPP ``ReactiveFallback``: every tick retries higher-priority children; a SUCCESS ends it."""

    tag = "ReactiveFallback"
    stop_on = Status.SUCCESS


class IfThenElse(BTControl):
    """BT.CPP ``IfThenElse``: 2 or 3 children; the condition (child 0) is ticked until it is not RUNNING,
    then child 1 (SUCCESS) or child 2 (FAILURE; without it the node fails) runs to its end."""

    tag = "IfThenElse"
    min_children, max_children = 2, 3

    def __init__(self, name: str | None = None, children: list | None = None) -> None:
        super().__init__(name, children)
        self.child_index = 0

    def halt_state(self) -> None:
        self.child_index = 0

    def bt_tick(self) -> Gen:
        n = len(self.children)
        if self.child_index == 0:
            condition = yield from tick_child(self.children[0])
            if condition == Status.RUNNING:
                return Status.RUNNING
            if condition == Status.SUCCESS:
                self.child_index = 1
            elif condition == Status.FAILURE:
                if n == 3:
                    self.child_index = 2
                else:
                    return Status.FAILURE
            else:
                # BT.CPP 4.10 throws "Something unexpected happened" for a skipped condition
                raise NodeConfigurationError(f"IfThenElse {self.name!r}: its condition was skipped "
                                             "(BT.CPP refuses this too)")
        result = yield from tick_child(self.children[self.child_index])
        if result == Status.RUNNING:
            return Status.RUNNING
        self.reset_children()
        self.child_index = 0
        return result


class WhileDoElse(BTControl):
    """BT.CPP ``WhileDoElse``: the condition (child 0) is ticked every tick; SUCCESS runs child 1 (halting
    child 2), FAILURE runs child 2 (halting child 1; without it the node fails)."""

    tag = "WhileDoElse"
    min_children, max_children = 2, 3

    def bt_tick(self) -> Gen:
        n = len(self.children)
        condition = yield from tick_child(self.children[0])
        if condition == Status.RUNNING:
            return Status.RUNNING
        result: Any = None
        if condition == Status.SUCCESS:
            if n == 3:
                halt(self.children[2])
            result = yield from tick_child(self.children[1])
        elif condition == Status.FAILURE:
            if n == 3:
                halt(self.children[1])
                result = yield from tick_child(self.children[2])
            else:
                result = Status.FAILURE
        if result == Status.RUNNING:
            return Status.RUNNING
        self.reset_children()
        if result is None:
            raise NodeConfigurationError(f"WhileDoElse {self.name!r}: its condition was skipped "
                                         "(BT.CPP returns IDLE here, which is an error)")
        return result


def _to_int(text: str) -> int | None:
    t = text
    if t.startswith(("+", "-")):
        sign, t = t[0], t[1:]
    else:
        sign = ""
    if not t.isdigit() or not t.isascii() or sign == "+":
        return None
    return int(sign + t)


def _to_real(text: str) -> float | None:
    import re

    if not re.fullmatch(r"-?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|-?(inf|infinity|nan)", text, flags=re.IGNORECASE):
        return None
    return float(text)


def check_string_equality(a: str, b: str) -> bool:
    """BT.CPP's ``CheckStringEquality``: equal strings, or equal integers, or reals within float epsilon."""
    if a == b:
        return True
    ia, ib = _to_int(a), _to_int(b)
    if ia is not None and ib is not None and ia == ib:
        return True
    ra, rb = _to_real(a), _to_real(b)
    eps = 1.1920928955078125e-07  # std::numeric_limits<float>::epsilon()
    return ra is not None and rb is not None and abs(ra - rb) <= eps


class Switch(BTControl):
    """BT.CPP ``SwitchN``: run the child of the first ``case_i`` equal to ``variable``, else the last.

    ``variable`` and each case are port values as written in the XML: a literal, or a blackboard
    reference ``{key}`` (read in ``scope`` when ticked); a missing variable goes to the default child.
    Switching case halts the child that was running.
    """

    num_cases = 0

    def __init__(self, name: str | None = None, children: list | None = None, *, variable: str = "",
                 cases: list[str] | None = None, scope: Scope = ROOT) -> None:
        super().__init__(name, children)
        self.variable = variable
        self.cases = list(cases or [])
        if len(self.cases) > self.num_cases:
            raise NodeConfigurationError(f"{self.tag} {self.name!r} has {self.num_cases} cases, got {len(self.cases)}")
        self.scope = scope
        self.running_index = -1

    @property
    def min_children(self) -> int:  # type: ignore[override]
        return self.num_cases + 1

    @property
    def max_children(self) -> int:  # type: ignore[override]
        return self.num_cases + 1

    def halt_state(self) -> None:
        self.running_index = -1

    def _read(self, text: str, port: str) -> str | None:
        ref = resolve_reference(text, port)
        if isinstance(ref, Literal):
            return text
        if not self.scope.exists(ref.key):
            return None
        value = self.scope.get(ref.key)
        if value is None:
            return None
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, float) and value.is_integer() and math.isfinite(value):
            return repr(value)
        return str(value)

    def bt_tick(self) -> Gen:
        match = self.num_cases
        variable = self._read(self.variable, "variable") if self.variable else None
        if variable is not None:
            for i, case in enumerate(self.cases):
                value = self._read(case, f"case_{i + 1}")
                if value is not None and check_string_equality(variable, value):
                    match = i
                    break
        if self.running_index != -1 and self.running_index != match:
            halt(self.children[self.running_index])
        result = yield from tick_child(self.children[match])
        if result is SKIPPED:
            self.running_index = -1
            return SKIPPED
        if result == Status.RUNNING:
            self.running_index = match
        else:
            self.reset_children()
            self.running_index = -1
        return result


def switch_class(num_cases: int) -> type[Switch]:
    """``Switch2`` ... ``Switch6``."""
    if num_cases not in SWITCHES:
        raise NodeConfigurationError(f"BT.CPP has Switch2 to Switch6, not Switch{num_cases}")
    return SWITCHES[num_cases]


SWITCHES: dict[int, type[Switch]] = {
    n: type(f"Switch{n}", (Switch,), {"num_cases": n, "tag": f"Switch{n}",
                                       "__doc__": f"BT.CPP ``Switch{n}``: {n} cases and a default child.",
                                       "__module__": __name__})
    for n in range(2, 7)
}
Switch2, Switch3, Switch4, Switch5, Switch6 = (SWITCHES[n] for n in range(2, 7))
__all__ += ["Switch2", "Switch3", "Switch4", "Switch5", "Switch6"]
