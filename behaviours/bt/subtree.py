"""BehaviorTree.CPP's ``<SubTree>``: a tree used inside another, with its own blackboard scope.

``<SubTree ID="Pick" name="pick red" cube="{target}" speed="0.5" level="{=}" _autoremap="false"/>``
runs the ``<BehaviorTree ID="Pick">`` with a blackboard of its own, read as BT.CPP 4.10 reads it:

* ``port="{key}"`` — the subtree's entry ``port`` *is* the parent's ``key`` (``{@key}``: the root's);
* ``port="{=}"`` — the same with ``key`` = ``port``;
* ``port="literal"`` — the subtree's own entry ``port`` is set when the tree is built, to an
  integer, a real or (otherwise) the text, as BT.CPP stores it;
* ``_autoremap="true"`` — every other key (except ``_private`` ones) is the parent's.

Attributes that are not port names (``ID``, ``name``, ``_description``, ``_autoremap``, the
pre/post-condition scripts, names not starting with a letter) are not remappings.

:func:`subtree_scope` makes the :class:`~behaviours.bt.blackboard.Scope` the subtree's nodes are
built with; :class:`SubTree` is the node that holds the subtree's root (as BT.CPP's
``SubTreeNode``: it ticks its child and passes its status on).  The importer builds a subtree as::

    scope = subtree_scope(parent_scope, attrs, instance=k)      # k: the importer's counter
    node = SubTree(build(body_of[attrs["ID"]], scope), attrs, scope=scope)

A tree builder (the compiler) does the same with :func:`make_subtree`, building the body's nodes in
the scope it is given (``make_node(..., scope=scope)``)::

    level = make_subtree("Level1", lambda scope: make_node("Sequence", "1 red on blue", scope=scope,
                                                           children=[...]), name="1 red on blue",
                         autoremap=True)

The exporter (:func:`planners.xml_io.to_xml`) writes such a node as ``<SubTree ID=tree_id ...>`` with
the attributes it was made with, and its body once as ``<BehaviorTree ID=tree_id>``; SubTree nodes
with one ``tree_id`` must have identical bodies.
"""

from __future__ import annotations

import itertools
import re
from typing import Callable, Generator

import py_trees

from .base import BTDecorator, NodeConfigurationError, TickResult, tick_child
from .blackboard import Scope, is_reference, resolve_reference, Reference
from .decorators import parse_bool
from .prepost import ATTRIBUTES as CONDITION_ATTRIBUTES

__all__ = ["SubTree", "subtree_scope", "make_subtree", "remappings", "constant_value", "NOT_PORTS"]

NOT_PORTS = {"ID", "name", "_description", "_autoremap", *CONDITION_ATTRIBUTES}
_PORT_NAME = re.compile(r"[A-Za-z][^\s{}\[\]()<>&\"'*,.:;=|^~!?@#$%/\\]*")


def _is_port(attr: str) -> bool:
    return attr not in NOT_PORTS and bool(_PORT_NAME.fullmatch(attr))


def constant_value(text: str) -> int | float | str:
    """A literal subtree port as BT.CPP stores it: an integer, else a real, else the text."""
    if text and not any(c in text for c in ".eE"):
        try:
            return int(text, 10)
        except ValueError:
            pass
    try:
        if text.strip() == text and text:
            return float(text)
    except ValueError:
        pass
    return text


def remappings(attributes: dict[str, str]) -> tuple[dict[str, str], dict[str, str], bool]:
    """``(remap, constants, autoremap)`` of a ``<SubTree>`` element's attributes."""
    if not attributes.get("ID"):
        raise NodeConfigurationError("<SubTree> needs an ID naming the <BehaviorTree> it runs")
    remap: dict[str, str] = {}
    constants: dict[str, str] = {}
    for attr, text in attributes.items():
        if not _is_port(attr):
            continue
        ref = resolve_reference(text, attr)
        if isinstance(ref, Reference) and (is_reference(text) or text in ("=", "{=}")):
            remap[attr] = ref.key
        else:
            constants[attr] = text
    autoremap = parse_bool(attributes.get("_autoremap", "false"), f'<SubTree ID="{attributes["ID"]}"> _autoremap')
    return remap, constants, autoremap


def subtree_scope(parent: Scope, attributes: dict[str, str], *, instance: int) -> Scope:
    """The scope of one ``<SubTree>`` instance: its own namespace under the parent's, remapped as written."""
    remap, constants, autoremap = remappings(attributes)
    base = parent.namespace.rstrip("/")
    scope = parent.child(f"{base}/{attributes['ID']}_{instance}", remap=remap, autoremap=autoremap)
    for port, text in constants.items():
        py_trees.blackboard.Blackboard.storage[scope._own(port)] = constant_value(text)
    return scope


class SubTree(BTDecorator):
    """BT.CPP's ``SubTree`` node: ticks the subtree's root, passes its status on; keeps its attributes."""

    tag = "SubTree"

    def __init__(self, root: py_trees.behaviour.Behaviour, attributes: dict[str, str], *, scope: Scope) -> None:
        super().__init__(root, name=attributes.get("name") or attributes.get("ID") or "SubTree")
        self.subtree_id = attributes.get("ID", "")
        self.bt_attributes = {k: v for k, v in attributes.items() if k not in ("name", "_description")}
        self.bt_description = attributes.get("_description")
        self.scope = scope

    @property
    def tree_id(self) -> str:
        """The ID of the ``<BehaviorTree>`` this node runs (its body)."""
        return self.subtree_id

    def bt_tick(self) -> Generator[py_trees.behaviour.Behaviour, None, TickResult]:
        result = yield from tick_child(self.decorated)
        return result


_INSTANCES = itertools.count(1)


def make_subtree(tree_id: str, build_body: Callable[[Scope], py_trees.behaviour.Behaviour], *,
                 name: str | None = None, ports: dict[str, str] | None = None, autoremap: bool = False,
                 parent: Scope | None = None) -> SubTree:
    """A :class:`SubTree` node running ``build_body(scope)`` in a scope of its own.

    ``ports`` are the remappings as XML writes them (``{"cube": "{target}", "level": "2"}``);
    ``autoremap`` shares every other key with the parent (BT.CPP's ``_autoremap``).
    """
    from .blackboard import ROOT

    attrs = {"ID": tree_id, **({"name": name} if name else {}), **(ports or {})}
    if autoremap:
        attrs["_autoremap"] = "true"
    scope = subtree_scope(parent or ROOT, attrs, instance=next(_INSTANCES))
    return SubTree(build_body(scope), attrs, scope=scope)
