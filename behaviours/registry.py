"""The one registry and factory of node types: every node a program may contain, with its ports.

The compiler (:func:`planners.compile.make_node`), the XML import and export
(:mod:`planners.xml_io`, whose ``TreeNodesModel`` for Groot2 is generated from here) and any
other builder of trees look node types up in :data:`REGISTRY`.  An entry
(:class:`NodeType`) says

* ``id``: the XML tag (BehaviorTree.CPP's node ID), e.g. ``Search``;
* ``kind``: control, decorator, action, condition or subtree (:class:`NodeKind`);
* ``factory``: the class, or a callable, that builds the node;
* ``ports``: each :class:`Port` with its name, direction (in, out, inout), type, default and
  description.  A *static* port (``num_attempts`` of ``RetryUntilSuccessful``) is a
  constructor argument: it takes a literal value, never a ``{key}``, and the exporter reads it
  back from the node's attribute of the same name;
* ``builtin``: BehaviorTree.CPP (and so Groot2) knows the node already; the exported
  ``TreeNodesModel`` leaves it out.

Adding a node type is one registration call, in the module that defines it::

    from behaviours.registry import NodeKind, register

    class Wave(PortSpecMixin, py_trees.behaviour.Behaviour):
        INPUT_PORTS = {"times": PortInformation(data_type=int, description="how often")}
        OUTPUT_PORTS = {}
        def __init__(self, name=None, behaviour_class_name=None): ...

    register(Wave, kind=NodeKind.ACTION)

For a :class:`py_trees.ports.PortsMixin` class the ports are read from its ``INPUT_PORTS`` and
``OUTPUT_PORTS``; ``ports=`` adds static ports (constructor arguments) or, for a factory that
is not a class, declares them all.  The factory is called as
``factory(name=..., behaviour_class_name=<id>, **static ports, child=... | children=[...])``
and, if the node has ports, wired with ``node.setup_ports(...)``.  ``replace=True`` swaps an
existing entry (e.g. a node re-implemented with BehaviorTree.CPP's exact semantics).

The standard vocabulary registers itself when first looked up (:func:`_standard_library`):
BehaviorTree.CPP 4's standard nodes from :data:`behaviours.bt.catalogue.CATALOGUE` (``Sequence``,
``Fallback``, ``Parallel``, ``Timeout``, ``Sleep``, ``Script``, ... with BT.CPP's semantics; their
entries build through the catalogue's ``build_node``), then the modules of the skill behaviours,
the conditions and the teleoperation behaviours; a module with new standard nodes is added there.
Nothing here knows about XML parsing: :meth:`NodeRegistry.create` takes attribute values as
strings or Python values, so any importer (py_trees' parser, a BT.CPP one) can use it.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator, Sequence

import py_trees
from py_trees.ports import PortInformation, PortsMixin

from common.errors import TherbligError

from .errors import NodeTypeError, ProgramError
from .ports import PortSpecMixin, is_reference, remapping

__all__ = ["NodeKind", "Port", "NodeType", "NodeRegistry", "UnknownNodeError", "REGISTRY", "register",
           "NO_DEFAULT"]


class _NoDefault:
    def __repr__(self) -> str:
        return "NO_DEFAULT"


NO_DEFAULT: Any = _NoDefault()
"""The ``default`` of a port that has none."""


class UnknownNodeError(NodeTypeError):
    """A tag (node ID) that no registered node type has."""


class NodeKind(str, enum.Enum):
    """What a node is in a tree: BehaviorTree.CPP's categories (the ``TreeNodesModel`` element names)."""

    CONTROL = "control"
    DECORATOR = "decorator"
    ACTION = "action"
    CONDITION = "condition"
    SUBTREE = "subtree"

    def __str__(self) -> str:
        return self.value


_DIRECTIONS = ("in", "out", "inout")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Port:
    """One port of a node type.

    ``static`` ports are constructor arguments (a literal value, fixed when the node is built);
    ``minimum`` bounds a static number.  ``required`` ports without a default must be wired.
    """

    name: str
    direction: str = "in"
    type: Any = str
    default: Any = NO_DEFAULT
    description: str = ""
    required: bool = True
    static: bool = False
    minimum: float | None = None

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise NodeTypeError(f"port name {self.name!r} is not a valid attribute name")
        if self.direction not in _DIRECTIONS:
            raise NodeTypeError(f"port {self.name!r}: direction must be one of {', '.join(_DIRECTIONS)}, "
                                f"got {self.direction!r}")
        if self.static and self.direction != "in":
            raise NodeTypeError(f"port {self.name!r}: a static port is an input (a constructor argument)")

    @property
    def has_default(self) -> bool:
        return self.default is not NO_DEFAULT

    @property
    def must_be_given(self) -> bool:
        return self.required and not self.has_default

    @classmethod
    def from_information(cls, name: str, direction: str, info: PortInformation) -> "Port":
        """The registry's view of a py_trees :class:`~py_trees.ports.PortInformation`."""
        return cls(name, direction, info.data_type, info.default_value if info.has_default else NO_DEFAULT,
                   info.description or "", bool(info.required))

    def convert(self, value: Any, where: str = "") -> Any:
        """A static port's value as its type (``"3"`` -> 3), checked against ``minimum``."""
        label = f"{where}: " if where else ""
        if self.type is bool:
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower()
            if text == "true":
                return True
            if text == "false":
                return False
            raise ProgramError(f"{label}{self.name} must be true or false, got {value!r}")
        if self.type in (int, float):
            what = "a whole number" if self.type is int else "a number"
            least = "" if self.minimum is None else f" of at least {self.minimum:g}"
            try:
                if isinstance(value, bool):
                    raise ValueError
                number = self.type(str(value).strip()) if isinstance(value, str) else self.type(value)
                if self.type is int and not isinstance(value, str) and number != value:
                    raise ValueError
            except (TypeError, ValueError):
                raise ProgramError(f"{label}{self.name} must be {what}{least}, got {value!r}") from None
            if self.minimum is not None and not number >= self.minimum:
                raise ProgramError(f"{label}{self.name} must be {what}{least}, got {value!r}")
            return number
        return value


@dataclass(frozen=True)
class NodeType:
    """One registered node type (see the module docstring for the fields)."""

    id: str
    kind: NodeKind
    factory: Callable[..., py_trees.behaviour.Behaviour]
    ports: tuple[Port, ...] = ()
    cls: type | None = None
    description: str = ""
    builtin: bool = False
    builder: Callable[..., py_trees.behaviour.Behaviour] | None = None
    _by_name: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._by_name.update({p.name: p for p in self.ports})

    def port(self, name: str) -> Port | None:
        return self._by_name.get(name)

    @property
    def static_ports(self) -> tuple[Port, ...]:
        return tuple(p for p in self.ports if p.static)

    @property
    def wired_ports(self) -> tuple[Port, ...]:
        """The ports wired through the blackboard (a ``{key}`` or a direct value)."""
        return tuple(p for p in self.ports if not p.static)

    @property
    def takes_children(self) -> bool:
        return self.kind in (NodeKind.CONTROL, NodeKind.DECORATOR)

    def check_children(self, count: int, where: str) -> None:
        """Refuse a child count this kind of node cannot have."""
        if self.kind is NodeKind.DECORATOR and count != 1:
            raise ProgramError(f"{where}: a decorator needs exactly one child, found {count}")
        if not self.takes_children and count:
            raise ProgramError(f"{where}: a leaf node cannot have children")

    def check_attributes(self, attributes: dict[str, Any], where: str) -> dict[str, Any]:
        """Refuse unknown attributes, missing required ports and bad static values; return the
        static values converted to their types."""
        for attr in attributes:
            if attr not in self._by_name:
                known = ", ".join(self._by_name) or "none"
                raise ProgramError(f"{where}: unknown attribute {attr!r} (ports/parameters: {known})")
        missing = [p.name for p in self.ports if p.must_be_given and p.name not in attributes]
        if missing:
            raise ProgramError(f"{where}: missing required port {', '.join(missing)}")
        static = {}
        for name, value in attributes.items():
            port = self._by_name[name]
            if port.static:
                if isinstance(value, str) and ("{" in value or "}" in value):
                    raise ProgramError(f"{where}: {name} is fixed when the node is built; it takes a value, "
                                       f"not a blackboard reference ({value!r})")
                static[name] = port.convert(value, where)
            elif isinstance(value, str) and ("{" in value or "}" in value) and not is_reference(value):
                raise ProgramError(f"{where}: attribute {name}={value!r} is not a '{{key}}' reference")
        return static


def _ports_of(cls: type) -> list[Port]:
    if not (isinstance(cls, type) and issubclass(cls, PortsMixin)):
        return []
    return ([Port.from_information(n, "in", i) for n, i in cls.input_ports().items()]
            + [Port.from_information(n, "out", i) for n, i in cls.output_ports().items()])


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().split("\n\n")[0].replace("\n", " ").strip()


class NodeRegistry:
    """Node types by ID; :meth:`create` builds a node from its ID, name, children and attributes."""

    def __init__(self, loader: Callable[[], None] | None = None) -> None:
        self._types: dict[str, NodeType] = {}
        self._loader = loader

    # -- registration ---------------------------------------------------------------------
    def register(self, factory: Callable[..., py_trees.behaviour.Behaviour], *, kind: NodeKind | str,
                 id: str | None = None, ports: Sequence[Port] = (), cls: type | None = None,
                 description: str | None = None, builtin: bool = False, replace: bool = False,
                 builder: Callable[..., py_trees.behaviour.Behaviour] | None = None) -> NodeType:
        """Register one node type; returns its entry.  See the module docstring.

        ``builder(tag, attributes, children, scope=...)`` (BT.CPP's standard nodes: the catalogue's
        :func:`behaviours.bt.catalogue.build_node`) builds the node from its XML attributes as
        text and checks them itself; ``factory`` is then only the class.
        """
        try:
            kind = NodeKind(kind)
        except ValueError:
            raise NodeTypeError(f"unknown node kind {kind!r}; kinds: {', '.join(k.value for k in NodeKind)}") from None
        if not callable(factory):
            raise NodeTypeError(f"the factory of a node type must be callable, got {factory!r}")
        cls = cls if cls is not None else (factory if isinstance(factory, type) else None)
        tag = id if id is not None else getattr(cls, "__name__", None)
        if not tag or not _NAME.match(tag):
            raise NodeTypeError(f"node ID {tag!r} is not a valid XML tag")
        if tag in self._types and not replace:
            raise NodeTypeError(f"node ID {tag!r} is already registered ({self._types[tag].factory!r}); "
                                "pass replace=True to swap it")
        if cls is not None and issubclass(cls, py_trees.behaviour.Behaviour):
            expected = {NodeKind.CONTROL: py_trees.composites.Composite,
                        NodeKind.DECORATOR: py_trees.decorators.Decorator}
            parent = expected.get(kind)
            if parent is not None and not issubclass(cls, parent):
                raise NodeTypeError(f"{tag}: a {kind} node must be a {parent.__name__}, {cls.__name__} is not")
            if parent is None and issubclass(cls, (py_trees.composites.Composite, py_trees.decorators.Decorator)):
                raise NodeTypeError(f"{tag}: {cls.__name__} has children, so it cannot be a {kind} node")
        all_ports = _ports_of(cls) if cls is not None else []
        names = [p.name for p in all_ports]
        for port in ports:
            if port.name in names:
                raise NodeTypeError(f"{tag}: port {port.name!r} is declared twice")
            names.append(port.name)
            all_ports.append(port)
        if "name" in names:
            raise NodeTypeError(f"{tag}: 'name' is the node's name, not a port")
        if builder is None and any(not p.static for p in all_ports) \
                and not (cls is not None and issubclass(cls, PortsMixin)):
            raise NodeTypeError(f"{tag}: a node with wired ports must be a py_trees PortsMixin")
        entry = NodeType(tag, kind, factory, tuple(all_ports), cls,
                         _first_line(cls.__doc__ if description is None and cls is not None else description),
                         builtin, builder)
        self._types[tag] = entry
        return entry

    # -- look-up --------------------------------------------------------------------------
    def _ensure(self) -> None:
        if self._loader is not None:
            loader, self._loader = self._loader, None
            loader()

    def get(self, id: str) -> NodeType:
        """The entry of ``id``; :class:`UnknownNodeError` names it and the known IDs."""
        self._ensure()
        try:
            return self._types[id]
        except (KeyError, TypeError):
            raise UnknownNodeError(f"unknown node tag {id!r}; known: {', '.join(sorted(self._types))}") from None

    def __contains__(self, id: object) -> bool:
        self._ensure()
        return id in self._types

    def __iter__(self) -> Iterator[NodeType]:
        self._ensure()
        return iter(list(self._types.values()))

    def __len__(self) -> int:
        self._ensure()
        return len(self._types)

    def ids(self) -> list[str]:
        self._ensure()
        return list(self._types)

    def of_kind(self, *kinds: NodeKind | str) -> list[NodeType]:
        wanted = {NodeKind(k) for k in kinds}
        return [t for t in self if t.kind in wanted]

    def copy(self) -> "NodeRegistry":
        """An independent registry with the same entries (to extend or sandbox)."""
        self._ensure()
        other = NodeRegistry()
        other._types = dict(self._types)
        return other

    # -- the factory ----------------------------------------------------------------------
    def create(self, id: str, name: str | None = None, *, children: Iterable[py_trees.behaviour.Behaviour] = (),
               scope: Any = None, **attributes: Any) -> py_trees.behaviour.Behaviour:
        """Build a node of type ``id``, read as BehaviorTree.CPP reads ``<id name=... attributes...>``.

        Wired ports take a blackboard reference (``estimate="{cubes/red}"``, ``{@key}`` the root
        tree's entry, ``{=}`` the entry named like the port) or a direct value (``colour="red"``,
        ``tolerance="0.02"``); static ports a value (``num_attempts=3``).  ``_description`` is
        kept (``node.bt_description``) and the pre/post-condition scripts (``_skipIf``, ...)
        wrap the node (:mod:`behaviours.bt.prepost`).  ``scope`` is the blackboard
        (:class:`behaviours.bt.blackboard.Scope`) of the (sub)tree the node is built in; keys are
        resolved in it.  Unknown IDs, unknown attributes, missing required ports and a wrong
        number of children raise :class:`ProgramError` naming the node.
        """
        from .bt.base import NodeConfigurationError
        from .bt.blackboard import ROOT, Reference, resolve_reference
        from .bt.prepost import ATTRIBUTES as CONDITIONS
        from .bt.prepost import with_conditions

        entry = self.get(id)
        scope = ROOT if scope is None else scope
        children = list(children)
        if entry.builder is not None:
            text = {"name": name} if name else {}
            text.update({k: _as_text(v) for k, v in attributes.items()})
            try:
                return entry.builder(id, text, children, scope=scope)
            except NodeConfigurationError as exc:
                raise ProgramError(str(exc)) from None
        name = name or id
        where = f"<{id} name={name!r}>"
        description = attributes.pop("_description", None)
        scripts = {k: attributes.pop(k) for k in list(attributes) if k in CONDITIONS}
        entry.check_children(len(children), where)
        static = entry.check_attributes(attributes, where)
        wired = {k: _as_text(v) for k, v in attributes.items() if k not in static}
        kwargs: dict[str, Any] = dict(static)
        if entry.kind is NodeKind.DECORATOR:
            kwargs["child"] = children[0]
        elif entry.kind is NodeKind.CONTROL:
            kwargs["children"] = children
        node = entry.factory(name=name, behaviour_class_name=id, **kwargs)
        if isinstance(node, PortsMixin):
            keys = {}
            for port, value in wired.items():
                try:
                    ref = resolve_reference(value, port)
                except TherbligError as exc:
                    raise ProgramError(f"{where}: {exc}") from None
                keys[port] = scope.key(ref.key) if isinstance(ref, Reference) else remapping(value)
            node.setup_ports(port_remappings=keys)
            if isinstance(node, PortSpecMixin):
                node.port_spec = dict(wired)  # as written: the exporter writes it back unchanged
        node.bt_description = description
        try:
            return with_conditions(node, scripts, scope=scope)
        except TherbligError as exc:
            raise ProgramError(f"{where}: {exc}") from None


def _as_text(value: Any) -> Any:
    """A Python value given to :meth:`NodeRegistry.create` as BT.CPP's XML would write it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return str(value)
    return value


_KINDS = {"Control": NodeKind.CONTROL, "Decorator": NodeKind.DECORATOR, "Action": NodeKind.ACTION,
          "Condition": NodeKind.CONDITION}


def register_bt_standard(registry: "NodeRegistry") -> None:
    """Register BehaviorTree.CPP 4's standard nodes (:data:`behaviours.bt.catalogue.CATALOGUE`)."""
    from .bt.catalogue import CATALOGUE, build_node

    for t in CATALOGUE.values():
        ports = [Port(p.name, p.direction, p.type, NO_DEFAULT if p.default is None else p.default,
                      p.description or p.name, required=p.required, static=not p.reference) for p in t.ports]
        registry.register(t.cls, id=t.tag, kind=_KINDS[t.kind], ports=ports, description=t.summary,
                          builtin=True, builder=build_node, replace=True)


def _standard_library() -> None:
    """Register the standard vocabulary: BT.CPP's standard nodes, then the project's modules
    (each registers its nodes at import)."""
    register_bt_standard(REGISTRY)
    from . import conditions, control, endoscope, laparoscopy, pick_place, places, skill_behaviour, teleop  # noqa: F401


REGISTRY = NodeRegistry(loader=_standard_library)
"""The registry every tree builder uses (filled with the standard vocabulary on first look-up)."""


def register(factory: Callable[..., py_trees.behaviour.Behaviour], **options: Any) -> NodeType:
    """Register a node type in :data:`REGISTRY` (``NodeRegistry.register``'s options)."""
    return REGISTRY.register(factory, **options)
