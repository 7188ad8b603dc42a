"""Programs as BehaviorTree.CPP v4 XML: the format Groot2 edits, loaded back by py_trees' own parser.

Export (:func:`to_xml`) writes::

    <root BTCPP_format="4" main_tree_to_execute="MainTree">
      <BehaviorTree ID="MainTree">
        <Sequence name="stack red on blue">
          <RetryUntilSuccessful name="1 red on blue (2 attempts)" num_attempts="2">
            ...
              <Search name="SH red" colour="red" estimate="{cubes/red}"/>
      </BehaviorTree>
      <TreeNodesModel>  <!-- our actions and conditions with their ports, for Groot2 -->
        <Action ID="Search"><input_port name="colour" type="std::string">…</input_port>…</Action>
      </TreeNodesModel>
    </root>

Control nodes map to BT.CPP's: a py_trees ``Sequence``/``Selector`` with memory is BT.CPP's
``Sequence``/``Fallback`` (both resume at a RUNNING child), without memory its
``ReactiveSequence``/``ReactiveFallback``; ``Retry`` is ``RetryUntilSuccessful num_attempts``.

Import (:func:`from_xml`) checks the document (tags, required ports, attributes) so a bad file
gets one clear line, then builds the tree with :func:`py_trees.parsers.behaviour_tree_xml.parse_behaviour_tree_xml`
restricted to our vocabulary.  The parser scopes node names with their parents' names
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

from behaviours.conditions import CONDITIONS
from behaviours.skill_behaviour import PortSpecMixin

from .compile import BUILTIN_TAGS, NODE_CLASSES, RetryUntilSuccessful
from common.files import atomic_write

from .therbligs import ProgramError

__all__ = ["to_xml", "from_xml", "save_xml", "load_xml", "tree_signature", "MAIN_TREE_ID", "FORMAT"]

FORMAT = "4"
MAIN_TREE_ID = "MainTree"

# Tags the py_trees parser builds itself (case-insensitive there); we accept the BT.CPP spellings.
_BUILTIN_COMPOSITES = {"Sequence", "Fallback", "Selector"}
_BUILTIN_DECORATORS = {"Inverter", "Retry"}
_BT_TYPES = {str: "std::string", int: "int", float: "double", bool: "bool"}


def _root_of(tree: Any) -> py_trees.behaviour.Behaviour:
    if isinstance(tree, py_trees.trees.BehaviourTree):
        return tree.root
    if isinstance(tree, py_trees.behaviour.Behaviour):
        return tree
    raise ProgramError(f"expected a behaviour tree or its root, got {type(tree).__name__}")


# -- export -----------------------------------------------------------------------------------
def _element(node: py_trees.behaviour.Behaviour, used: dict[str, type]) -> ET.Element:
    if isinstance(node, PortSpecMixin):
        tag = node.behaviour_class_name
        elem = ET.Element(tag, {"name": node.name})
        if isinstance(node, RetryUntilSuccessful):
            elem.set("num_attempts", str(node.num_attempts))
        for port, value in node.port_spec.items():
            elem.set(port, value)
        if tag not in BUILTIN_TAGS:
            used[tag] = type(node)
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


def _nodes_model(used: dict[str, type]) -> ET.Element:
    model = ET.Element("TreeNodesModel")
    for tag in sorted(used):
        cls = used[tag]
        kind = "Condition" if cls in CONDITIONS else "Action"
        entry = ET.SubElement(model, kind, {"ID": tag})
        for direction, ports in (("input_port", cls.input_ports()), ("output_port", cls.output_ports())):
            for port, info in ports.items():
                attrs = {"name": port, "type": _BT_TYPES.get(info.data_type, info.data_type.__name__)}
                if info.has_default:
                    attrs["default"] = str(info.default_value)
                ET.SubElement(entry, direction, attrs).text = info.description or None
    return model


def to_xml(tree: Any, *, tree_id: str = MAIN_TREE_ID) -> str:
    """The BehaviorTree.CPP v4 XML of ``tree`` (a root behaviour or a BehaviourTree)."""
    used: dict[str, type] = {}
    doc = ET.Element("root", {"BTCPP_format": FORMAT, "main_tree_to_execute": tree_id})
    bt = ET.SubElement(doc, "BehaviorTree", {"ID": tree_id})
    bt.append(_element(_root_of(tree), used))
    doc.append(_nodes_model(used))
    ET.indent(doc, space="  ")
    return ET.tostring(doc, encoding="unicode") + "\n"


def save_xml(tree: Any, path: str | os.PathLike) -> Path:
    """Write ``to_xml(tree)`` atomically (temporary file in the same folder, fsync, rename)."""
    return atomic_write(path, '<?xml version="1.0" encoding="UTF-8"?>\n' + to_xml(tree))


# -- import -----------------------------------------------------------------------------------
def _check(elem: ET.Element, where: str) -> None:
    """Refuse unknown tags, unknown attributes and missing required ports, naming the node."""
    tag = elem.tag
    label = f"{where}<{tag} name={elem.get('name')!r}>" if elem.get("name") else f"{where}<{tag}>"
    children = list(elem)
    if tag in NODE_CLASSES:
        cls = NODE_CLASSES[tag]
        ports = {**cls.input_ports(), **cls.output_ports()}
        params = {"num_attempts"} if cls is RetryUntilSuccessful else set()
        for attr in elem.attrib:
            if attr != "name" and attr not in ports and attr not in params:
                known = ", ".join([*ports, *sorted(params)]) or "none"
                raise ProgramError(f"{label}: unknown attribute {attr!r} (ports/parameters: {known})")
        missing = [p for p, info in ports.items() if info.required and not info.has_default and p not in elem.attrib]
        if cls is RetryUntilSuccessful and "num_attempts" not in elem.attrib:
            missing.append("num_attempts")
        if missing:
            raise ProgramError(f"{label}: missing required port {', '.join(missing)}")
        for attr, value in elem.attrib.items():
            if ("{" in value or "}" in value) and not (value.startswith("{") and value.endswith("}")
                                                       and value.count("{") == 1 and value.count("}") == 1):
                raise ProgramError(f"{label}: attribute {attr}={value!r} is not a '{{key}}' reference")
        if cls is RetryUntilSuccessful:
            try:
                if int(elem.attrib["num_attempts"]) < 1:
                    raise ValueError
            except ValueError:
                raise ProgramError(f"{label}: num_attempts must be a whole number of at least 1, "
                                   f"got {elem.attrib['num_attempts']!r}") from None
        is_parent = issubclass(cls, (py_trees.composites.Composite, py_trees.decorators.Decorator))
        if not is_parent and children:
            raise ProgramError(f"{label}: a leaf node cannot have children")
        if issubclass(cls, py_trees.decorators.Decorator) and len(children) != 1:
            raise ProgramError(f"{label}: a decorator needs exactly one child, found {len(children)}")
    elif tag in _BUILTIN_COMPOSITES:
        unknown = set(elem.attrib) - {"name", "memory"}
        if unknown:
            raise ProgramError(f"{label}: unknown attribute {sorted(unknown)[0]!r}")
    elif tag in _BUILTIN_DECORATORS:
        if len(children) != 1:
            raise ProgramError(f"{label}: a decorator needs exactly one child, found {len(children)}")
        if tag == "Retry":
            try:
                if int(elem.attrib["num_failures"]) < 1:
                    raise ValueError
            except KeyError:
                raise ProgramError(f"{label}: missing required attribute num_failures") from None
            except ValueError:
                raise ProgramError(f"{label}: num_failures must be a whole number of at least 1, "
                                   f"got {elem.attrib['num_failures']!r}") from None
    else:
        known = ", ".join(sorted({*_BUILTIN_COMPOSITES, *_BUILTIN_DECORATORS, *NODE_CLASSES}))
        raise ProgramError(f"{label}: unknown node tag {tag!r} (known: {known})")
    for child in children:
        _check(child, where)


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
        tree = bt_xml.parse_behaviour_tree_xml(tmp, main_tree_id=main.get("ID"), node_registry=dict(NODE_CLASSES))
    except (ValueError, KeyError, TypeError, NotImplementedError, RuntimeError, AssertionError,
            bt_xml.XMLParserError) as exc:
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
