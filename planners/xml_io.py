"""Programs as BehaviorTree.CPP v4 XML: the format Groot2 edits, loaded back by py_trees' own parser.

Export (:func:`to_xml`) writes::

    <root BTCPP_format="4" main_tree_to_execute="MainTree">
      <BehaviorTree ID="MainTree">
        <Sequence name="stack red on blue">
          <RetryUntilSuccessful name="1 red on blue (2 attempts)" num_attempts="2">
            ...
              <Search name="SH red" colour="red" estimate="{cubes/red}"/>
      </BehaviorTree>
      <TreeNodesModel>  <!-- every node used that BT.CPP does not know, with its ports, for Groot2 -->
        <Action ID="Search"><input_port name="colour" type="std::string">…</input_port>…</Action>
      </TreeNodesModel>
    </root>

The vocabulary is the node registry's (:data:`behaviours.registry.REGISTRY`): a node's tag is
its registered ID, its attributes are its ports (and static parameters such as
``num_attempts``), and the ``TreeNodesModel`` is generated from the entries of the nodes the
tree uses.  py_trees' own composites map to BT.CPP's: a ``Sequence``/``Selector`` with memory
is BT.CPP's ``Sequence``/``Fallback`` (both resume at a RUNNING child), without memory its
``ReactiveSequence``/``ReactiveFallback``; ``Retry`` is ``RetryUntilSuccessful num_attempts``.

Import (:func:`from_xml`) checks the document against the registry (tags, required ports,
attributes, children) so a bad file gets one clear line, then builds the tree with
:func:`py_trees.parsers.behaviour_tree_xml.parse_behaviour_tree_xml` restricted to the
registry's node types.  The parser scopes node names with their parents' names
(``a.b.c``); the loader strips that scoping again so a loaded tree carries the names it was saved with.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import py_trees
from py_trees.parsers import behaviour_tree_xml as bt_xml
from py_trees.ports import PortsMixin

from behaviours.ports import PortSpecMixin
from behaviours.registry import REGISTRY, NodeKind, NodeType
from common.errors import TherbligError
from common.files import atomic_write

from .therbligs import ProgramError

__all__ = ["to_xml", "from_xml", "save_xml", "load_xml", "tree_signature", "nodes_model", "MAIN_TREE_ID", "FORMAT"]

FORMAT = "4"
MAIN_TREE_ID = "MainTree"

_BT_TYPES = {str: "std::string", int: "int", float: "double", bool: "bool"}
_MODEL_ELEMENTS = {NodeKind.CONTROL: "Control", NodeKind.DECORATOR: "Decorator", NodeKind.ACTION: "Action",
                   NodeKind.CONDITION: "Condition", NodeKind.SUBTREE: "SubTree"}
_PORT_ELEMENTS = {"in": "input_port", "out": "output_port", "inout": "inout_port"}


def _root_of(tree: Any) -> py_trees.behaviour.Behaviour:
    if isinstance(tree, py_trees.trees.BehaviourTree):
        return tree.root
    if isinstance(tree, py_trees.behaviour.Behaviour):
        return tree
    raise ProgramError(f"expected a behaviour tree or its root, got {type(tree).__name__}")


# -- export -----------------------------------------------------------------------------------
def _attribute(value: Any) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def _element(node: py_trees.behaviour.Behaviour, used: dict[str, NodeType]) -> ET.Element:
    if isinstance(node, PortSpecMixin):
        tag = node.behaviour_class_name
        entry = REGISTRY.get(tag) if tag in REGISTRY else None
        if entry is None or (entry.cls is not None and not isinstance(node, entry.cls)):
            raise ProgramError(f"cannot export node {node.name!r}: its tag {tag!r} is not a registered node type "
                               f"of class {type(node).__name__}")
        elem = ET.Element(tag, {"name": node.name})
        for port in entry.static_ports:
            if hasattr(node, port.name):
                elem.set(port.name, _attribute(getattr(node, port.name)))
        for port, value in node.port_spec.items():
            elem.set(port, value)
        if not entry.builtin:
            used[tag] = entry
    elif isinstance(node, py_trees.composites.Sequence):
        elem = ET.Element("Sequence" if node.memory else "ReactiveSequence", {"name": node.name})
    elif isinstance(node, py_trees.composites.Selector):
        elem = ET.Element("Fallback" if node.memory else "ReactiveFallback", {"name": node.name})
    elif isinstance(node, py_trees.decorators.Retry):
        elem = ET.Element("RetryUntilSuccessful", {"name": node.name, "num_attempts": str(node.num_failures)})
    elif isinstance(node, py_trees.decorators.Inverter):
        elem = ET.Element("Inverter", {"name": node.name})
    else:
        raise ProgramError(f"cannot export node {node.name!r} of type {type(node).__name__} to BehaviorTree.CPP XML")
    if "." in node.name:
        raise ProgramError(f"cannot export node name {node.name!r}: dots are reserved by the loader's name scoping")
    for child in node.children:
        elem.append(_element(child, used))
    return elem


def nodes_model(entries: Any) -> ET.Element:
    """Groot2's ``<TreeNodesModel>`` for the given registry entries (or IDs): each node with its ports."""
    model = ET.Element("TreeNodesModel")
    chosen = [REGISTRY.get(e) if isinstance(e, str) else e for e in entries]
    for entry in sorted(chosen, key=lambda e: e.id):
        elem = ET.SubElement(model, _MODEL_ELEMENTS[entry.kind], {"ID": entry.id})
        ports = sorted(entry.ports, key=lambda p: ("in", "out", "inout").index(p.direction))  # stable
        for port in ports:
            kind = port.type if isinstance(port.type, str) else _BT_TYPES.get(port.type, port.type.__name__)
            attrs = {"name": port.name, "type": kind}
            if port.has_default:
                attrs["default"] = _attribute(port.default)
            ET.SubElement(elem, _PORT_ELEMENTS[port.direction], attrs).text = port.description or None
    return model


def to_xml(tree: Any, *, tree_id: str = MAIN_TREE_ID) -> str:
    """The BehaviorTree.CPP v4 XML of ``tree`` (a root behaviour or a BehaviourTree)."""
    used: dict[str, type] = {}
    doc = ET.Element("root", {"BTCPP_format": FORMAT, "main_tree_to_execute": tree_id})
    bt = ET.SubElement(doc, "BehaviorTree", {"ID": tree_id})
    bt.append(_element(_root_of(tree), used))
    doc.append(nodes_model(used.values()))
    ET.indent(doc, space="  ")
    return ET.tostring(doc, encoding="unicode") + "\n"


def save_xml(tree: Any, path: str | os.PathLike) -> Path:
    """Write ``to_xml(tree)`` atomically (temporary file in the same folder, fsync, rename)."""
    return atomic_write(path, '<?xml version="1.0" encoding="UTF-8"?>\n' + to_xml(tree))


# -- import -----------------------------------------------------------------------------------
def _check(elem: ET.Element, where: str) -> None:
    """Refuse unknown tags, unknown attributes, missing required ports and wrong children, naming the node."""
    tag = elem.tag
    label = f"{where}<{tag} name={elem.get('name')!r}>" if elem.get("name") else f"{where}<{tag}>"
    children = list(elem)
    if tag not in REGISTRY:
        raise ProgramError(f"{label}: unknown node tag {tag!r} (known: {', '.join(sorted(REGISTRY.ids()))})")
    entry = REGISTRY.get(tag)
    attributes = {k: v for k, v in elem.attrib.items() if k != "name"}
    entry.check_attributes(attributes, label)
    entry.check_children(len(children), label)
    for child in children:
        _check(child, where)


def _parser_registry() -> dict[str, type]:
    """The registry's node types as py_trees' parser takes them: tag -> PortsMixin class.

    Node types that are py_trees' own composites (Sequence, Fallback, Selector, Inverter,
    Retry) are left to the parser, which builds them the same way the registry does.
    """
    return {t.id: t.factory for t in REGISTRY
            if isinstance(t.factory, type) and issubclass(t.factory, PortsMixin)}


def _read_document(text_or_path: str | os.PathLike) -> tuple[ET.Element, str, str]:
    """Parse the document; return (root element, its text, a label for messages)."""
    if isinstance(text_or_path, os.PathLike) or not str(text_or_path).lstrip().startswith("<"):
        path = Path(text_or_path)
        if not path.is_file():
            raise ProgramError(f"{path}: no such program file")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ProgramError(f"{path}: cannot read it ({exc})") from None
        label = str(path)
    else:
        text, label = str(text_or_path), "XML text"
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ProgramError(f"{label}: malformed XML ({exc})") from None
    return root, text, label


def _main_tree(root: ET.Element, label: str) -> ET.Element:
    if root.tag != "root":
        raise ProgramError(f"{label}: the document element is <{root.tag}>, expected <root BTCPP_format=\"4\">")
    fmt = root.get("BTCPP_format")
    if fmt is not None and fmt != FORMAT:
        raise ProgramError(f"{label}: BTCPP_format={fmt!r}; only BehaviorTree.CPP format {FORMAT} is supported")
    if root.find("Import") is not None or root.find("Include") is not None:
        raise ProgramError(f"{label}: <Import>/<Include> of other files is not supported; save one self-contained file")
    trees = {bt.get("ID"): bt for bt in root.findall("BehaviorTree")}
    if not trees:
        raise ProgramError(f"{label}: no <BehaviorTree> in the document")
    if len(trees) > 1 or root.find(".//SubTree") is not None:
        raise ProgramError(f"{label}: subtrees are not supported; the program must be one <BehaviorTree>")
    main_id = root.get("main_tree_to_execute") or next(iter(trees))
    if main_id not in trees:
        raise ProgramError(f"{label}: main_tree_to_execute={main_id!r} but the BehaviorTree IDs are {sorted(trees)}")
    main = trees[main_id]
    if len(main) != 1:
        raise ProgramError(f"{label}: <BehaviorTree ID={main_id!r}> must have exactly one root node, found {len(main)}")
    return main


def _strip_scoping(root: py_trees.behaviour.Behaviour) -> None:
    for node in root.iterate():
        node.name = node.name.rsplit(".", 1)[-1]


def from_xml(text_or_path: str | os.PathLike) -> py_trees.behaviour.Behaviour:
    """Load a program saved by :func:`to_xml` (or edited in Groot2): XML text or a file path.

    Raises :class:`ProgramError` with a one-line message for malformed XML, unknown node tags,
    unknown attributes and missing required ports.
    """
    root, text, label = _read_document(text_or_path)
    main = _main_tree(root, label)
    _check(main[0], f"{label}: ")
    fd, tmp = tempfile.mkstemp(suffix=".xml", prefix="therblig-program-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        tree = bt_xml.parse_behaviour_tree_xml(tmp, main_tree_id=main.get("ID"), node_registry=_parser_registry())
    except (ValueError, KeyError, TypeError, NotImplementedError, RuntimeError, AssertionError,
            bt_xml.XMLParserError, TherbligError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ProgramError(f"{label}: cannot build the tree ({message})") from None
    finally:
        os.unlink(tmp)
    _strip_scoping(tree)
    return tree


def load_xml(path: str | os.PathLike) -> py_trees.behaviour.Behaviour:
    """Same as :func:`from_xml` for a file path."""
    return from_xml(Path(path))


def tree_signature(tree: Any) -> tuple:
    """A comparable description of a tree: (class, name, ports, parameters, children) at every node.

    Two trees with equal signatures have the same structure, node types, names, port wiring and
    decorator parameters (the round-trip test compares these).
    """
    node = _root_of(tree)
    params: dict[str, Any] = {}
    if isinstance(node, py_trees.composites.Sequence | py_trees.composites.Selector):
        params["memory"] = node.memory
    if isinstance(node, py_trees.decorators.Retry):
        params["num_failures"] = node.num_failures
    ports = dict(getattr(node, "port_spec", {}))
    return (type(node).__qualname__, node.name, tuple(sorted(ports.items())), tuple(sorted(params.items())),
            tuple(tree_signature(child) for child in node.children))
