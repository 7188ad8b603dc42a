"""Control nodes in BehaviorTree.CPP's vocabulary, registered with the node registry.

py_trees' own composites cover BT.CPP's ``Sequence`` and ``Fallback`` (with memory: both
resume at a RUNNING child) and the ``Inverter``; this module adds what py_trees spells
differently or lacks:

* :class:`ReactiveSequence`, :class:`ReactiveFallback` — composites without memory: every
  tick starts again from the first child (a higher priority is re-checked every tick);
* :class:`RetryUntilSuccessful` — rerun the child after a failure, ``num_attempts`` times in
  all, saying in its feedback which attempt failed and why;
* :class:`ForceFailure` — report FAILURE whatever the child ends with (RUNNING stays RUNNING),
  remembering why the sibling before it failed when it is a Fallback's last resort;
* :func:`failure_reason` — why a failed tree failed: its failing leaf and that leaf's feedback.

The py_trees spellings ``Selector`` (a Fallback) and ``Retry num_failures`` are registered too,
because hand-written files use them and the XML loader has always accepted them.
"""

from __future__ import annotations

from typing import Sequence

import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation

from .errors import ProgramError
from .ports import PortSpecMixin
from .registry import NodeKind, Port, register

__all__ = ["RetryUntilSuccessful", "ReactiveSequence", "ReactiveFallback", "ForceFailure", "failure_reason"]


def failure_reason(node: py_trees.behaviour.Behaviour) -> str:
    """Why ``node`` failed: the failing leaf's name and feedback (``""`` if it did not fail).

    Follows decorators to their child, sequences to the child they stopped at, and fallbacks
    (all of whose children failed) to their last child that is not a last-resort ``ForceFailure``
    (a "let it settle" wait, a "put it back"); such a last resort noted why it had to run.
    The fallback with memory invalidates a failed child when it moves on, so that child may
    show INVALID here; its feedback still says why it failed.
    """
    if node.status != Status.FAILURE:
        return ""
    while node.children:
        if isinstance(node, py_trees.decorators.Decorator):
            inner = node.decorated
        elif isinstance(node, py_trees.composites.Selector):
            last = node.children[-1]
            if isinstance(last, ForceFailure) and last.cause:
                return last.cause  # what failed before the fallback's last resort ran
            real = [c for c in node.children if not isinstance(c, ForceFailure)]
            inner = real[-1] if real else node.current_child
        else:
            inner = node.current_child
        if inner is None:
            break
        node = inner
    return f"{node.name}: {node.feedback_message}" if node.feedback_message else node.name


class RetryUntilSuccessful(PortSpecMixin, py_trees.decorators.Retry):
    """BT.CPP's ``RetryUntilSuccessful``: rerun the child after a failure, ``num_attempts`` times in all.

    The feedback says which attempt failed and why (the failing leaf and its reason).
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, num_attempts: int = 1,
                 behaviour_class_name: str | None = None) -> None:
        num_attempts = int(num_attempts)
        if num_attempts < 1:
            raise ProgramError(f"{name}: num_attempts must be at least 1, got {num_attempts}")
        super().__init__(name=name, child=child, num_failures=num_attempts, behaviour_class_name=behaviour_class_name)
        self.last_failure = ""

    @property
    def num_attempts(self) -> int:
        return self.num_failures

    def update(self) -> Status:
        status = super().update()
        if self.decorated.status == Status.FAILURE:
            self.last_failure = failure_reason(self.decorated)
            if status == Status.RUNNING:
                self.feedback_message = (f"attempt {self.failures} of {self.num_failures} failed "
                                         f"({self.last_failure}); trying again")
            else:
                self.feedback_message = f"gave up after {self.num_failures} attempts; last: {self.last_failure}"
        return status


class _Reactive(PortSpecMixin):
    """A composite without memory (BT.CPP's reactive nodes): every tick starts from the first child."""

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, children: Sequence[py_trees.behaviour.Behaviour] | None = None,
                 behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name, memory=False, children=list(children or []),
                         behaviour_class_name=behaviour_class_name)


class ReactiveSequence(_Reactive, py_trees.composites.Sequence):
    """BT.CPP's ``ReactiveSequence``: every tick starts again from the first child."""


class ReactiveFallback(_Reactive, py_trees.composites.Selector):
    """BT.CPP's ``ReactiveFallback``: a selector that re-checks higher priorities every tick."""


class ForceFailure(PortSpecMixin, py_trees.decorators.Decorator):
    """BT.CPP's ``ForceFailure``: whatever the child ends with, report FAILURE (RUNNING stays RUNNING)."""

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name, child=child, behaviour_class_name=behaviour_class_name)
        self.cause = ""

    def initialise(self) -> None:
        # As the last resort of a Fallback this runs because the sibling before it just failed;
        # note why now (a Fallback with memory invalidates that sibling on its next tick).
        self.cause = ""
        siblings = self.parent.children if isinstance(self.parent, py_trees.composites.Selector) else []
        k = siblings.index(self) if self in siblings else 0
        if k > 0 and siblings[k - 1].status == Status.FAILURE:
            self.cause = failure_reason(siblings[k - 1])

    def update(self) -> Status:
        if self.decorated.status == Status.RUNNING:
            self.feedback_message = self.decorated.feedback_message
            return Status.RUNNING
        self.feedback_message = f"forced failure ({self.decorated.name}: {self.decorated.feedback_message})"
        return Status.FAILURE


# -- py_trees' own nodes, built the way the py_trees XML parser builds them ------------------
def _sequence(name: str, children: Sequence[py_trees.behaviour.Behaviour] = (), memory: bool = True,
              behaviour_class_name: str | None = None) -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence(name=name, memory=memory, children=list(children))


def _selector(name: str, children: Sequence[py_trees.behaviour.Behaviour] = (), memory: bool = True,
              behaviour_class_name: str | None = None) -> py_trees.composites.Selector:
    return py_trees.composites.Selector(name=name, memory=memory, children=list(children))


def _inverter(name: str, child: py_trees.behaviour.Behaviour,
              behaviour_class_name: str | None = None) -> py_trees.decorators.Inverter:
    return py_trees.decorators.Inverter(name=name, child=child)


def _retry(name: str, child: py_trees.behaviour.Behaviour, num_failures: int,
           behaviour_class_name: str | None = None) -> py_trees.decorators.Retry:
    return py_trees.decorators.Retry(name=name, child=child, num_failures=num_failures)


_MEMORY = Port("memory", type=bool, default=True, required=False, static=True,
               description="resume at the child that was RUNNING (py_trees' memory; false: start over every tick)")

register(_sequence, id="Sequence", kind=NodeKind.CONTROL, cls=py_trees.composites.Sequence, ports=[_MEMORY],
         builtin=True, description="BT.CPP's Sequence: tick the children in order until one fails "
         "(with memory: resume at a RUNNING child)")
register(_selector, id="Fallback", kind=NodeKind.CONTROL, cls=py_trees.composites.Selector, ports=[_MEMORY],
         builtin=True, description="BT.CPP's Fallback: tick the children in order until one succeeds "
         "(with memory: resume at a RUNNING child)")
register(_selector, id="Selector", kind=NodeKind.CONTROL, cls=py_trees.composites.Selector, ports=[_MEMORY],
         description="py_trees' spelling of a Fallback (exported as Fallback or ReactiveFallback)")
register(ReactiveSequence, kind=NodeKind.CONTROL, builtin=True)
register(ReactiveFallback, kind=NodeKind.CONTROL, builtin=True)
register(_inverter, id="Inverter", kind=NodeKind.DECORATOR, cls=py_trees.decorators.Inverter, builtin=True,
         description="BT.CPP's Inverter: SUCCESS becomes FAILURE and FAILURE SUCCESS")
register(RetryUntilSuccessful, kind=NodeKind.DECORATOR, builtin=True, ports=[
    Port("num_attempts", type=int, static=True, minimum=1,
         description="how often the child may be run in all before the node fails")])
register(_retry, id="Retry", kind=NodeKind.DECORATOR, cls=py_trees.decorators.Retry, ports=[
    Port("num_failures", type=int, static=True, minimum=1,
         description="how many failures of the child are retried (exported as RetryUntilSuccessful)")],
    description="py_trees' Retry (exported as RetryUntilSuccessful num_attempts)")
register(ForceFailure, kind=NodeKind.DECORATOR, builtin=True)
