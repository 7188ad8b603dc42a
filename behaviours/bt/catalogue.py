"""The catalogue of BehaviorTree.CPP 4's standard nodes: tag -> class -> ports, and what is refused.

For the node registry and the XML import/export (issue 9, issue 10).  Each
:class:`NodeType` gives the BT.CPP tag, the class here, its kind (``Control``, ``Decorator``,
``Action``, ``Condition``), how many children it takes and its ports as BT.CPP declares them
(name, Python type, BT.CPP type, default, direction, whether a ``{key}`` reference is accepted).
:func:`build_node` turns one XML element's tag, attributes (text, as written) and already built
children into the node, so the importer has nothing to translate; :func:`node_attributes` gives
the attributes back for the exporter.

Every node also takes ``name`` (kept as written; BT.CPP names an unnamed node by its tag),
``_description`` (Groot2's note: kept, no effect) and the pre/post-condition scripts
(:data:`behaviours.bt.prepost.ATTRIBUTES`), which wrap it in :class:`~behaviours.bt.prepost.Conditions`.
``<SubTree>`` and ``<include>`` are the importer's (see :data:`STRUCTURAL`).

:data:`REFUSED` lists, by tag, what BT.CPP has (or what other libraries write) and therblig does
not run, with the reason; :data:`REFUSED_ATTRIBUTES` the same for attributes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import py_trees

from . import actions, controls, decorators, parallel, timing
from .base import NodeConfigurationError
from .blackboard import ROOT, Scope, is_reference
from .prepost import ATTRIBUTES as CONDITION_ATTRIBUTES
from .prepost import Conditions, with_conditions
from .script import ScriptError

__all__ = ["Port", "NodeType", "CATALOGUE", "REFUSED", "REFUSED_ATTRIBUTES", "STRUCTURAL", "COMMON_ATTRIBUTES",
           "build_node", "node_attributes", "lookup"]


@dataclass(frozen=True)
class Port:
    """One port of a BT.CPP node, as its ``providedPorts()`` declares it."""

    name: str
    type: type
    bt_type: str
    default: str | None = None  # as BT.CPP writes it; None: no default (required unless optional)
    direction: str = "in"  # "in", "out" or "inout"
    description: str = ""
    reference: bool = False  # may the attribute be a {key} blackboard reference here?
    optional: bool = False  # may be left out although there is no default (BT.CPP then does without)

    @property
    def required(self) -> bool:
        return self.default is None and not self.optional


@dataclass(frozen=True)
class NodeType:
    tag: str
    cls: type
    kind: str  # "Control", "Decorator", "Action", "Condition"
    ports: tuple[Port, ...]
    min_children: int
    max_children: int | None
    build: Callable[..., py_trees.behaviour.Behaviour]
    summary: str

    def port(self, name: str) -> Port | None:
        return next((p for p in self.ports if p.name == name), None)


COMMON_ATTRIBUTES = {
    "name": "the instance name, kept as written (default: the tag, as BT.CPP)",
    "_description": "Groot2's description of the node: kept for export, no effect on running",
    **{a: "a pre/post-condition script (behaviours.bt.prepost)" for a in CONDITION_ATTRIBUTES},
}

STRUCTURAL = {
    "SubTree": "a reference to another <BehaviorTree ID=...>: the XML importer builds its body with "
               "behaviours.bt.subtree.subtree_scope (ports remapped as written, literals, {=}, _autoremap) "
               "and holds it in behaviours.bt.subtree.SubTree",
    "include": "<include path=...> of another file: resolved by the XML importer relative to the including file",
}

REFUSED = {
    "AsyncSequence": "needs BT.CPP's wake-up signal (returns RUNNING after each asynchronous child); "
                     "use Sequence",
    "AsyncFallback": "needs BT.CPP's wake-up signal; use Fallback",
    "SequenceStar": "BT.CPP 3's name, kept by BT.CPP 4 only for backward compatibility: write SequenceWithMemory",
    "TryCatch": "not supported yet (BT.CPP 4.9's try/catch control)",
    "ManualSelector": "asks a person at a terminal which child to run; not available in simulation",
    "LoopInt": "loops over a shared std::deque on the blackboard, which has no counterpart here",
    "LoopBool": "loops over a shared std::deque on the blackboard, which has no counterpart here",
    "LoopDouble": "loops over a shared std::deque on the blackboard, which has no counterpart here",
    "LoopString": "loops over a shared std::deque on the blackboard, which has no counterpart here",
    "WasEntryUpdated": "needs BT.CPP's per-entry sequence numbers, which py_trees' blackboard does not keep",
    "SkipUnlessUpdated": "needs BT.CPP's per-entry sequence numbers, which py_trees' blackboard does not keep",
    "WaitValueUpdate": "needs BT.CPP's per-entry sequence numbers, which py_trees' blackboard does not keep",
    "PopFromQueue": "BT.CPP 3's queue nodes (deprecated): no shared queues on the blackboard",
    "QueueSize": "BT.CPP 3's queue nodes (deprecated): no shared queues on the blackboard",
    "ConsumeQueue": "BT.CPP 3's queue nodes (deprecated): no shared queues on the blackboard",
    "SubTreePlus": "BT.CPP 3's name: write <SubTree> (with _autoremap if wanted)",
    "Selector": "py_trees' name, not BT.CPP's: write Fallback (or ReactiveFallback)",
    "Retry": "py_trees' name, not BT.CPP's: write RetryUntilSuccessful num_attempts=...",
    "RetryUntilSuccesful": "a misspelling that BT.CPP 4 no longer accepts: write RetryUntilSuccessful",
    "BlackboardCheckInt": "BT.CPP 3's node (removed in 4): use ScriptCondition or Precondition",
    "BlackboardCheckDouble": "BT.CPP 3's node (removed in 4): use ScriptCondition or Precondition",
    "BlackboardCheckString": "BT.CPP 3's node (removed in 4): use ScriptCondition or Precondition",
    **{f"Switch{n}": "BT.CPP has Switch2 to Switch6 only" for n in (1, 7, 8, 9)},
}

REFUSED_ATTRIBUTES = {
    ("Sequence", "memory"): "py_trees' option, not BT.CPP's: Sequence resumes a RUNNING child already; "
                            "ReactiveSequence re-ticks from the first child; SequenceWithMemory resumes after a FAILURE",
    ("Fallback", "memory"): "py_trees' option, not BT.CPP's: use Fallback or ReactiveFallback",
    ("RetryUntilSuccessful", "num_failures"): "py_trees' name: write num_attempts",
}

_NOT_REF = "is read once when the tree is built; give a value, not a {key} reference"


def _p(name: str, typ: type, bt_type: str, default: str | None = None, description: str = "", **kw: Any) -> Port:
    return Port(name, typ, bt_type, default, description=description, **kw)


def _control(cls: type) -> Callable[..., py_trees.behaviour.Behaviour]:
    return lambda name, values, children, scope: cls(name, list(children))


def _switch(n: int) -> Callable[..., py_trees.behaviour.Behaviour]:
    cls = controls.switch_class(n)

    def build(name, values, children, scope):
        return cls(name, list(children), variable=values.get("variable", ""),
                   cases=[values.get(f"case_{i}", "") for i in range(1, n + 1)], scope=scope)
    return build


def _one(children: Sequence[Any]) -> Any:
    return children[0]


_TYPES: list[NodeType] = [
    NodeType("Sequence", controls.Sequence, "Control", (), 1, None, _control(controls.Sequence),
             "children in order; resumes a RUNNING child; a FAILURE restarts it"),
    NodeType("SequenceWithMemory", controls.SequenceWithMemory, "Control", (), 1, None,
             _control(controls.SequenceWithMemory), "as Sequence, but resumes at a failed child"),
    NodeType("ReactiveSequence", controls.ReactiveSequence, "Control", (), 1, None,
             _control(controls.ReactiveSequence), "re-ticks every child from the first on each tick"),
    NodeType("Fallback", controls.Fallback, "Control", (), 1, None, _control(controls.Fallback),
             "the first child to succeed wins"),
    NodeType("ReactiveFallback", controls.ReactiveFallback, "Control", (), 1, None,
             _control(controls.ReactiveFallback), "re-ticks higher-priority children on each tick"),
    NodeType("Parallel", parallel.Parallel, "Control",
             (_p("success_count", int, "int", "-1", "children that must succeed (negative: n + count + 1)"),
              _p("failure_count", int, "int", "1", "children that must fail (negative: n + count + 1)")),
             1, None,
             lambda name, v, children, scope: parallel.Parallel(name, list(children),
                                                                success_count=v.get("success_count", -1),
                                                                failure_count=v.get("failure_count", 1)),
             "all children each tick; success and failure thresholds"),
    NodeType("ParallelAll", parallel.ParallelAll, "Control",
             (_p("max_failures", int, "int", "1", "FAILURE if at least this many children failed"),), 1, None,
             lambda name, v, children, scope: parallel.ParallelAll(name, list(children),
                                                                   max_failures=v.get("max_failures", 1)),
             "every child to its end"),
    NodeType("IfThenElse", controls.IfThenElse, "Control", (), 2, 3, _control(controls.IfThenElse),
             "condition decided once, then the branch"),
    NodeType("WhileDoElse", controls.WhileDoElse, "Control", (), 2, 3, _control(controls.WhileDoElse),
             "condition re-checked every tick"),
    *[NodeType(f"Switch{n}", controls.switch_class(n), "Control",
               (_p("variable", str, "std::string", None, "the value to compare", reference=True, optional=True),
                *[_p(f"case_{i}", str, "std::string", None, f"case {i}", reference=True, optional=True)
                  for i in range(1, n + 1)]),
               n + 1, n + 1, _switch(n), f"{n} cases and a default child") for n in range(2, 7)],
    NodeType("Inverter", decorators.Inverter, "Decorator", (), 1, 1,
             lambda name, v, c, scope: decorators.Inverter(_one(c), name), "SUCCESS <-> FAILURE"),
    NodeType("ForceSuccess", decorators.ForceSuccess, "Decorator", (), 1, 1,
             lambda name, v, c, scope: decorators.ForceSuccess(_one(c), name), "a finished child gives SUCCESS"),
    NodeType("ForceFailure", decorators.ForceFailure, "Decorator", (), 1, 1,
             lambda name, v, c, scope: decorators.ForceFailure(_one(c), name), "a finished child gives FAILURE"),
    NodeType("Repeat", decorators.Repeat, "Decorator",
             (_p("num_cycles", int, "int", None, "repeat a successful child N times; -1: for ever"),), 1, 1,
             lambda name, v, c, scope: decorators.Repeat(_one(c), name, num_cycles=v["num_cycles"]),
             "repeat while the child succeeds"),
    NodeType("RetryUntilSuccessful", decorators.RetryUntilSuccessful, "Decorator",
             (_p("num_attempts", int, "int", None, "attempts in all; -1: for ever"),), 1, 1,
             lambda name, v, c, scope: decorators.RetryUntilSuccessful(_one(c), name, num_attempts=v["num_attempts"]),
             "retry while the child fails"),
    NodeType("KeepRunningUntilFailure", decorators.KeepRunningUntilFailure, "Decorator", (), 1, 1,
             lambda name, v, c, scope: decorators.KeepRunningUntilFailure(_one(c), name),
             "RUNNING until the child fails"),
    NodeType("RunOnce", decorators.RunOnce, "Decorator",
             (_p("then_skip", bool, "bool", "true", "after the first run: skip (true) or repeat its status"),), 1, 1,
             lambda name, v, c, scope: decorators.RunOnce(_one(c), name, then_skip=v.get("then_skip", "true")),
             "the child runs once"),
    NodeType("Timeout", timing.Timeout, "Decorator",
             (_p("msec", int, "unsigned int", None, "halt the child and fail after this many ms of the tree clock"),),
             1, 1, lambda name, v, c, scope: timing.Timeout(_one(c), name, msec=v["msec"]),
             "fail after msec (tree clock)"),
    NodeType("Delay", timing.Delay, "Decorator",
             (_p("delay_msec", int, "unsigned int", None, "tick the child after this many ms of the tree clock"),),
             1, 1, lambda name, v, c, scope: timing.Delay(_one(c), name, delay_msec=v["delay_msec"]),
             "start the child after delay_msec (tree clock)"),
    NodeType("Precondition", decorators.Precondition, "Decorator",
             (_p("if", str, "std::string", None, "script: start the child only if true"),
              _p("else", str, "BT::NodeStatus", "FAILURE", "returned while the condition is false")), 1, 1,
             lambda name, v, c, scope: decorators.Precondition(_one(c), name, condition=v["if"],
                                                               else_status=v.get("else", "FAILURE"), scope=scope),
             "guard the child's start with a script"),
    NodeType("Script", actions.Script, "Action", (_p("code", str, "std::string", None, "script to run"),), 0, 0,
             lambda name, v, c, scope: actions.Script(name, code=v["code"], scope=scope), "run a script"),
    NodeType("ScriptCondition", actions.ScriptCondition, "Condition",
             (_p("code", str, "std::string", None, "script whose value decides SUCCESS or FAILURE"),), 0, 0,
             lambda name, v, c, scope: actions.ScriptCondition(name, code=v["code"], scope=scope),
             "SUCCESS if the script is true"),
    NodeType("AlwaysSuccess", actions.AlwaysSuccess, "Action", (), 0, 0,
             lambda name, v, c, scope: actions.AlwaysSuccess(name), "SUCCESS"),
    NodeType("AlwaysFailure", actions.AlwaysFailure, "Action", (), 0, 0,
             lambda name, v, c, scope: actions.AlwaysFailure(name), "FAILURE"),
    NodeType("SetBlackboard", actions.SetBlackboard, "Action",
             (_p("value", str, "AnyTypeAllowed", None, "value (or {key}) to write", reference=True),
              _p("output_key", str, "AnyTypeAllowed", None, "entry to write", direction="inout", reference=True)),
             0, 0, lambda name, v, c, scope: actions.SetBlackboard(name, value=v["value"], output_key=v["output_key"],
                                                                   scope=scope), "write a blackboard entry"),
    NodeType("UnsetBlackboard", actions.UnsetBlackboard, "Action",
             (_p("key", str, "std::string", None, "entry to remove", reference=True),), 0, 0,
             lambda name, v, c, scope: actions.UnsetBlackboard(name, key=v["key"], scope=scope),
             "remove a blackboard entry"),
    NodeType("Sleep", timing.Sleep, "Action",
             (_p("msec", int, "unsigned int", None, "how long, in ms of the tree clock"),), 0, 0,
             lambda name, v, c, scope: timing.Sleep(name, msec=v["msec"]), "RUNNING for msec (tree clock)"),
]

CATALOGUE: dict[str, NodeType] = {t.tag: t for t in _TYPES}


def lookup(tag: str) -> NodeType:
    """The node type of ``tag``; a refused tag raises with its reason, an unknown one lists the known."""
    if tag in CATALOGUE:
        return CATALOGUE[tag]
    if tag in REFUSED:
        raise NodeConfigurationError(f"<{tag}> is not supported: {REFUSED[tag]}")
    raise NodeConfigurationError(f"<{tag}> is not a BehaviorTree.CPP standard node (known: "
                                 f"{', '.join(sorted(CATALOGUE))})")


def build_node(tag: str, attributes: dict[str, str], children: Sequence[py_trees.behaviour.Behaviour] = (), *,
               scope: Scope = ROOT) -> py_trees.behaviour.Behaviour:
    """The node for ``<tag attributes...>children</tag>``; anything BT.CPP reads otherwise is refused.

    ``attributes`` are the XML attributes as written (text).  The node keeps them:
    ``node.bt_attributes`` (the ports, as written), ``node.bt_description`` (``_description``);
    pre/post conditions wrap it in :class:`~behaviours.bt.prepost.Conditions` (returned instead).
    """
    kind = lookup(tag)
    name = attributes.get("name") or tag
    where = f'<{tag} name="{name}">' if attributes.get("name") else f"<{tag}>"
    values: dict[str, str] = {}
    scripts: dict[str, str] = {}
    for attr, text in attributes.items():
        if attr in ("name", "_description"):
            continue
        if attr in CONDITION_ATTRIBUTES:
            scripts[attr] = text
            continue
        if (tag, attr) in REFUSED_ATTRIBUTES:
            raise NodeConfigurationError(f"{where}: attribute {attr!r} is not supported: {REFUSED_ATTRIBUTES[(tag, attr)]}")
        port = kind.port(attr)
        if port is None:
            known = ", ".join([p.name for p in kind.ports] + list(COMMON_ATTRIBUTES)) or "none"
            raise NodeConfigurationError(f"{where}: unknown attribute {attr!r} (known: {known})")
        if is_reference(text) and not port.reference:
            raise NodeConfigurationError(f"{where}: {attr}={text!r}: {attr} {_NOT_REF}")
        values[attr] = text
    missing = [p.name for p in kind.ports if p.required and p.name not in values]
    if missing:
        raise NodeConfigurationError(f"{where}: missing required port {', '.join(missing)}")
    n = len(children)
    if n < kind.min_children or (kind.max_children is not None and n > kind.max_children):
        if kind.max_children == 0:
            want = "no children"
        elif kind.max_children == kind.min_children:
            want = f"exactly {kind.min_children} child{'ren' if kind.min_children > 1 else ''}"
        elif kind.max_children is None:
            want = f"at least {kind.min_children} child{'ren' if kind.min_children > 1 else ''}"
        else:
            want = f"{kind.min_children} to {kind.max_children} children"
        raise NodeConfigurationError(f"{where}: a {kind.kind.lower()} node needs {want}, found {n}")
    try:
        node = kind.build(name, values, list(children), scope)
        if hasattr(node, "check_children"):
            node.check_children()  # e.g. Parallel thresholds beyond the number of children
        wrapped = with_conditions(node, scripts, scope=scope)
    except (NodeConfigurationError, ScriptError) as exc:
        raise NodeConfigurationError(f"{where}: {exc}") from None
    node.name = name
    node.bt_attributes = dict(values)
    node.bt_description = attributes.get("_description")
    if wrapped is not node:
        wrapped.name = name
    return wrapped


def node_attributes(node: py_trees.behaviour.Behaviour) -> tuple[str, dict[str, str]]:
    """``(tag, attributes)`` to write a node built by :func:`build_node` back as XML (conditions included)."""
    scripts: dict[str, str] = {}
    if isinstance(node, Conditions):
        scripts = dict(node.scripts)
        node = node.wrapped
    tag = getattr(node, "tag", "")
    if tag not in CATALOGUE:
        raise NodeConfigurationError(f"node {node.name!r} ({type(node).__name__}) is not a BT.CPP standard node")
    attrs: dict[str, str] = {"name": node.name}
    attrs.update(getattr(node, "bt_attributes", {}))
    if getattr(node, "bt_description", None) is not None:
        attrs["_description"] = node.bt_description
    attrs.update(scripts)
    return tag, attrs
