"""BehaviorTree.CPP's blackboards on py_trees' one global blackboard.

BT.CPP gives every tree (and every ``<SubTree>``) a blackboard of its own; a subtree sees its
parent's entries only through port remapping (``<SubTree ID="Pick" cube="{target}"/>``) or
``_autoremap="true"``, and ``@key`` always names the root blackboard's ``key``.  py_trees has
one store with ``/``-separated namespaces, so a :class:`Scope` maps a BT.CPP key to one
absolute py_trees key:

==========================  =================================================================
BT.CPP key in a scope        py_trees key
==========================  =================================================================
``key`` in the root tree     ``/key`` (``cubes/red`` -> ``/cubes/red``)
``key`` in a subtree         ``<subtree namespace>/key`` (its own entry) ...
  ... remapped to ``{k}``    the parent scope's key for ``k``
  ... with ``_autoremap``    the parent scope's key for ``key`` (keys starting ``_`` stay local)
``@key`` anywhere            ``/key`` (the root tree's entry)
==========================  =================================================================

:func:`resolve_reference` reads a port's XML attribute exactly as BT.CPP does: ``{key}``
(spaces around the braces ignored, the text between them kept as written), ``{@key}``,
``{=}`` and ``=`` (the key named like the port); anything else is a literal value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import py_trees

from common.errors import TherbligError

__all__ = ["BlackboardError", "Scope", "ROOT", "Reference", "Literal", "resolve_reference", "is_reference"]


class BlackboardError(TherbligError):
    """A blackboard key or reference that BehaviorTree.CPP would refuse (e.g. ``@`` twice)."""


def _check_key(key: str) -> str:
    if not isinstance(key, str) or not key:
        raise BlackboardError(f"a blackboard key must be a non-empty string, got {key!r}")
    if key.startswith("@") and "@" in key[1:]:
        raise BlackboardError(f"blackboard key {key!r}: the character '@' is used more than once")
    if key.startswith("@") and len(key) == 1:
        raise BlackboardError("blackboard key '@' names no entry of the root blackboard")
    return key


@dataclass
class Scope:
    """The blackboard of one tree or subtree instance: how its keys map to py_trees keys.

    Args:
        namespace: where this scope's own entries live (``/`` for the root tree).
        parent: the scope of the tree that includes this subtree (``None`` for the root).
        remap: subtree port -> key in the parent scope (``{"cube": "target"}`` for
            ``cube="{target}"``; the parent key may start with ``@``).
        autoremap: BT.CPP's ``_autoremap``: unmapped keys (except ``_private`` ones) are the parent's.
    """

    namespace: str = "/"
    parent: "Scope | None" = None
    remap: dict[str, str] = field(default_factory=dict)
    autoremap: bool = False

    def __post_init__(self) -> None:
        if not self.namespace.startswith("/"):
            raise BlackboardError(f"a scope's namespace must be absolute (start with '/'), got {self.namespace!r}")
        if self.parent is None and (self.remap or self.autoremap):
            raise BlackboardError("the root scope cannot remap keys: it has no parent")
        for local, outer in self.remap.items():
            _check_key(local)
            _check_key(outer)

    @property
    def root(self) -> "Scope":
        scope = self
        while scope.parent is not None:
            scope = scope.parent
        return scope

    def child(self, namespace: str, remap: dict[str, str] | None = None, autoremap: bool = False) -> "Scope":
        """The scope of a subtree included from this one."""
        return Scope(namespace=namespace, parent=self, remap=dict(remap or {}), autoremap=autoremap)

    def key(self, name: str) -> str:
        """The absolute py_trees key of the BT.CPP key ``name`` in this scope."""
        _check_key(name)
        if name.startswith("@"):
            return self.root._own(name[1:])
        if self.parent is not None:
            if name in self.remap:
                return self.parent.key(self.remap[name])
            if self.autoremap and not name.startswith("_"):
                return self.parent.key(name)
        return self._own(name)

    def _own(self, name: str) -> str:
        return py_trees.blackboard.Blackboard.absolute_name(self.namespace, name)

    # -- access (straight to py_trees' store: scripts name keys at run time) ----------------
    def exists(self, name: str) -> bool:
        return self.key(name) in py_trees.blackboard.Blackboard.storage

    def get(self, name: str) -> Any:
        key = self.key(name)
        try:
            return py_trees.blackboard.Blackboard.storage[key]
        except KeyError:
            raise BlackboardError(f"blackboard entry {name!r} ({key}) does not exist yet") from None

    def set(self, name: str, value: Any) -> None:
        py_trees.blackboard.Blackboard.storage[self.key(name)] = value


ROOT = Scope()
"""The root tree's scope: BT.CPP key ``k`` is py_trees key ``/k``."""


@dataclass(frozen=True)
class Reference:
    """A port wired to a blackboard entry: ``key`` as BT.CPP reads it (``@`` kept: the root's)."""

    key: str

    @property
    def root(self) -> bool:
        return self.key.startswith("@")


@dataclass(frozen=True)
class Literal:
    """A port given a value in the XML (the text as written; the port's type converts it)."""

    text: str


def is_reference(text: str) -> bool:
    """BT.CPP's ``isBlackboardPointer``: ``{...}`` with at least one character inside, spaces around ignored."""
    stripped = text.strip(" ")
    return len(stripped) >= 3 and stripped.startswith("{") and stripped.endswith("}")


def resolve_reference(text: str, port: str) -> Reference | Literal:
    """What BT.CPP makes of the attribute ``port="text"``: a blackboard :class:`Reference` or a :class:`Literal`.

    ``{key}`` -> ``Reference("key")``; ``{@key}`` -> ``Reference("@key")`` (root blackboard);
    ``{=}`` or ``=`` -> ``Reference(port)``; everything else, ``{}`` included, is a Literal.
    A key with ``@`` twice is refused (:class:`BlackboardError`), as BT.CPP refuses it.
    """
    if not isinstance(text, str):
        raise BlackboardError(f"port {port!r}: the attribute value must be text, got {type(text).__name__}")
    if text in ("{=}", "="):
        return Reference(_check_key(port))
    if is_reference(text):
        inner = text.strip(" ")[1:-1]
        try:
            return Reference(_check_key(inner))
        except BlackboardError as exc:
            raise BlackboardError(f"port {port!r}={text!r}: {exc}") from None
    return Literal(text)
