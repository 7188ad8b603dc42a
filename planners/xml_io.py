"""Programs in BehaviorTree.CPP v4's XML language, both ways: the files Groot2 edits and BT.CPP runs.

Export (:func:`to_xml`, :func:`save_xml`) writes::

    <root BTCPP_format="4" main_tree_to_execute="MainTree">
      <BehaviorTree ID="MainTree">
        <Sequence name="stack red on blue">
          <SubTree ID="Level1" name="1 red on blue" _autoremap="true"/>
          ...
      </BehaviorTree>
      <BehaviorTree ID="Level1"> ... <Search name="SH red" colour="red" estimate="{cubes/red}"/> ...
      </BehaviorTree>
      <TreeNodesModel>  <!-- every node used that BT.CPP does not know, with its ports, for Groot2 -->
        <Action ID="Search"><input_port name="colour" type="std::string">…</input_port>…</Action>
      </TreeNodesModel>
    </root>

The vocabulary is the node registry's (:data:`behaviours.registry.REGISTRY`): BT.CPP 4's
standard nodes (:mod:`behaviours.bt`) and the project's skills and conditions.  A node's
attributes are written as they were given (ports as written, ``_description``, the pre/post
condition scripts).  **Subtrees**: a :class:`behaviours.bt.subtree.SubTree` node is written
as ``<SubTree ID=tree_id ...its remappings.../>`` and its body once as ``<BehaviorTree
ID=tree_id>``; several SubTree nodes with the same ``tree_id`` must have identical bodies
(they share the one BehaviorTree), otherwise the export is refused naming the ID.

Import (:func:`from_xml`, :func:`load_xml`) reads the document as BT.CPP 4.10 reads it:

* several ``<BehaviorTree ID=...>``; the one run is ``main_tree_to_execute``, or the only tree
  when there is one (BT.CPP's rule; several trees and no ``main_tree_to_execute`` is refused);
* ``<SubTree ID=... port="{key}" port="{=}" port="literal" _autoremap="true"/>`` with its own
  blackboard scope (:mod:`behaviours.bt.subtree`); a subtree that includes itself is refused;
* ``<include path="..."/>`` (also in included files): resolved relative to the including
  file's folder and refused if it points outside that folder, or from XML text; ``ros_pkg``,
  ``<import>``/``<Import>``/``<Include>`` and ``<include>`` without ``path`` are refused by name;
* every node keeps its name exactly as written (an unnamed node is named by its tag, a
  SubTree by its ID), its ``_description`` and its pre/post-condition scripts;
* ports: ``{key}``, ``{@key}`` (the root blackboard's), ``{=}`` (the key named like the port)
  exactly as BT.CPP (:func:`behaviours.bt.blackboard.resolve_reference`);
* what BT.CPP refuses or therblig cannot run (``Selector``, ``Retry num_failures``,
  ``Sequence memory=``, ``AsyncSequence``, ...) is refused by name with the fix
  (:data:`behaviours.bt.catalogue.REFUSED`).

Untrusted files: the XML goes through :mod:`defusedxml` (DTDs, entities and external
references refused), and :data:`MAX_FILE_BYTES`, :data:`MAX_DEPTH` and :data:`MAX_NODES`
bound the work, so a hostile file gets one line quickly.  Every error is a
:class:`~behaviours.errors.ProgramError` (a :class:`~common.errors.TherbligError`) with a
one-line message.
"""

from __future__ import annotations

import io
import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import py_trees
from defusedxml import DefusedXmlException
from defusedxml import ElementTree as SafeET

from behaviours.bt.blackboard import ROOT, Scope
from behaviours.bt.catalogue import CATALOGUE, REFUSED, node_attributes
from behaviours.bt.prepost import ATTRIBUTES as CONDITION_ATTRIBUTES
from behaviours.bt.prepost import Conditions, with_conditions
from behaviours.bt.subtree import SubTree, subtree_scope
from behaviours.ports import PortSpecMixin
from behaviours.registry import REGISTRY, NodeKind, NodeType
from common.errors import TherbligError
from common.files import atomic_write

from .therbligs import ProgramError

__all__ = ["to_xml", "from_xml", "save_xml", "load_xml", "tree_signature", "nodes_model", "MAIN_TREE_ID", "FORMAT",
           "MAX_FILE_BYTES", "MAX_DEPTH", "MAX_NODES", "MAX_INCLUDES"]

FORMAT = "4"
MAIN_TREE_ID = "MainTree"
#: the attribute of a loaded tree's root that keeps its main ``<BehaviorTree ID>`` for export
MAIN_ID_ATTRIBUTE = "bt_main_tree_id"

MAX_FILE_BYTES = 4_000_000
"""The largest program file read (each file, includes too): a compiled six-cube program is 24 kB."""
MAX_DEPTH = 200
"""The deepest nesting of nodes in the tree as built (subtrees expanded); a compiled six-cube program reaches 13."""
MAX_NODES = 10_000
"""The most nodes a program may build (every subtree instance counted, checked before building), and the
most elements a file may hold; a compiled six-cube program has 220."""
MAX_INCLUDES = 64
"""The most files one program may include (directly or not)."""

_BT_TYPES = {str: "std::string", int: "int", float: "double", bool: "bool"}
_MODEL_ELEMENTS = {NodeKind.CONTROL: "Control", NodeKind.DECORATOR: "Decorator", NodeKind.ACTION: "Action",
                   NodeKind.CONDITION: "Condition", NodeKind.SUBTREE: "SubTree"}
_PORT_ELEMENTS = {"in": "input_port", "out": "output_port", "inout": "inout_port"}
_METADATA = ("_uid", "_fullpath")
"""Attributes BT.CPP writes itself (``writeTreeToXML`` with metadata) and ignores when reading; so do we.
Other attributes starting with ``_`` are refused as unknown (BT.CPP ignores them: a misspelt ``_skipif``
would be lost without a word)."""
_FORBIDDEN_IN_IDS = set(' \t\n\r<>&"\'/\\:*?|.')
"""Characters BT.CPP 4.10 refuses in a tree ID (``findForbiddenChar``)."""
_REFUSED_ROOT_ELEMENTS = {
    "import": "is not BehaviorTree.CPP 4's: write <include path=\"file.xml\"/>",
    "Import": "is not BehaviorTree.CPP 4's: write <include path=\"file.xml\"/>",
    "Include": "is not BehaviorTree.CPP 4's (tags are case-sensitive): write <include path=\"file.xml\"/>",
}


def _root_of(tree: Any) -> py_trees.behaviour.Behaviour:
    if isinstance(tree, py_trees.trees.BehaviourTree):
        return tree.root
    if isinstance(tree, py_trees.behaviour.Behaviour):
        return tree
    raise ProgramError(f"expected a behaviour tree or its root, got {type(tree).__name__}")


# -- what a node is in XML ---------------------------------------------------------------------
def _attribute(value: Any) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def _bt_standard_attributes(node: py_trees.behaviour.Behaviour) -> tuple[str, dict[str, str]]:
    """A BT.CPP standard node's tag and attributes (built from XML, by the registry or by hand)."""
    inner = node.wrapped if isinstance(node, Conditions) else node
    if not hasattr(inner, "bt_attributes"):  # built by hand: its ports are its attributes
        kind = CATALOGUE[inner.tag]
        inner.bt_attributes = {p.name: _attribute(getattr(inner, p.name)) for p in kind.ports
                               if getattr(inner, p.name, None) is not None}
    return node_attributes(node)


def _described(attrs: dict[str, str], node: py_trees.behaviour.Behaviour) -> dict[str, str]:
    if getattr(node, "bt_description", None) is not None:
        attrs["_description"] = node.bt_description
    return attrs


def _py_trees_node(node: py_trees.behaviour.Behaviour) -> tuple[str, dict[str, str]] | None:
    """py_trees' own composites as the BT.CPP nodes that run them alike (loaded back as those)."""
    if type(node) is py_trees.composites.Sequence:
        return ("Sequence" if node.memory else "ReactiveSequence"), {"name": node.name}
    if type(node) is py_trees.composites.Selector:
        return ("Fallback" if node.memory else "ReactiveFallback"), {"name": node.name}
    if type(node) is py_trees.decorators.Retry:
        return "RetryUntilSuccessful", {"name": node.name, "num_attempts": str(node.num_failures)}
    if type(node) is py_trees.decorators.Inverter:
        return "Inverter", {"name": node.name}
    return None


def _node_xml(node: py_trees.behaviour.Behaviour) -> tuple[str, dict[str, str], list[py_trees.behaviour.Behaviour]]:
    """``(tag, attributes, children as XML children)`` of one node; raises for what XML cannot say."""
    scripts: dict[str, str] = {}
    inner = node
    if isinstance(node, Conditions):
        scripts, inner = dict(node.scripts), node.wrapped
    if isinstance(inner, SubTree):
        attrs = _described({"ID": inner.subtree_id, "name": inner.name,
                            **{k: v for k, v in inner.bt_attributes.items() if k != "ID"}}, inner)
        return "SubTree", {**attrs, **scripts}, []
    if getattr(inner, "tag", "") in CATALOGUE and type(inner) is CATALOGUE[inner.tag].cls:
        tag, attrs = _bt_standard_attributes(node)
        return tag, attrs, list(inner.children)
    if isinstance(inner, PortSpecMixin):
        tag = inner.behaviour_class_name
        entry = REGISTRY.get(tag) if tag in REGISTRY else None
        if entry is None or (entry.cls is not None and not isinstance(inner, entry.cls)):
            raise ProgramError(f"cannot export node {inner.name!r}: its tag {tag!r} is not a registered node type "
                               f"of class {type(inner).__name__}")
        attrs = {"name": inner.name}
        for port in entry.static_ports:
            if hasattr(inner, port.name):
                attrs[port.name] = _attribute(getattr(inner, port.name))
        attrs.update(inner.port_spec)
        return tag, {**_described(attrs, inner), **scripts}, list(inner.children)
    pytrees = _py_trees_node(inner)
    if pytrees is not None:
        return pytrees[0], {**pytrees[1], **scripts}, list(inner.children)
    raise ProgramError(f"cannot export node {inner.name!r} of type {type(inner).__name__} to BehaviorTree.CPP XML "
                       "(build trees from the node registry: planners.compile.make_node)")


# -- export -----------------------------------------------------------------------------------
class _Exporter:
    def __init__(self, main_id: str = MAIN_TREE_ID) -> None:
        self.main_id = main_id
        self.used: dict[str, NodeType] = {}
        self.trees: dict[str, ET.Element] = {}  # subtree ID -> its <BehaviorTree>, in order of appearance
        self.bodies: dict[str, str] = {}  # subtree ID -> its body's XML text (identical bodies shared)

    def element(self, node: py_trees.behaviour.Behaviour) -> ET.Element:
        tag, attrs, children = self._checked(node)
        elem = ET.Element(tag, attrs)
        for child in children:
            elem.append(self.element(child))
        return elem

    def _checked(self, node: py_trees.behaviour.Behaviour) -> tuple[str, dict[str, str], list]:
        tag, attrs, children = _node_xml(node)
        inner = node.wrapped if isinstance(node, Conditions) else node
        if isinstance(inner, SubTree):
            self._subtree(inner)
        elif tag in REGISTRY and not REGISTRY.get(tag).builtin:
            self.used[tag] = REGISTRY.get(tag)
        return tag, attrs, children

    def _subtree(self, node: SubTree) -> None:
        tree_id = node.subtree_id
        if not tree_id or tree_id == self.main_id:
            raise ProgramError(f"cannot export SubTree {node.name!r}: its tree_id must name a tree other than "
                               f"the main tree {self.main_id!r}, got {tree_id!r}")
        if tree_id in self.bodies:
            body = self.bodies[tree_id]
            if ET.tostring(self.element(node.decorated), encoding="unicode") != body:
                raise ProgramError(f"cannot export: two SubTree nodes with tree_id {tree_id!r} have different "
                                   "bodies (one <BehaviorTree> per ID; give each body its own tree_id)")
            return
        self.bodies[tree_id] = ""  # reserved: a subtree that contains itself is caught below
        bt = self.trees[tree_id] = ET.Element("BehaviorTree", {"ID": tree_id})  # in order of first appearance
        body = self.element(node.decorated)
        bt.append(body)
        self.bodies[tree_id] = ET.tostring(body, encoding="unicode")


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


def to_xml(tree: Any, *, tree_id: str | None = None) -> str:
    """The BehaviorTree.CPP v4 XML of ``tree`` (a root behaviour or a BehaviourTree).

    SubTree nodes become ``<SubTree>`` references to ``<BehaviorTree>``s of their own, written
    after the main tree in the order they first appear.  The main tree's ID is ``tree_id``;
    by default the ID it was loaded with (:func:`from_xml` keeps it), else ``MainTree``.
    """
    if tree_id is None:
        tree_id = getattr(_root_of(tree), MAIN_ID_ATTRIBUTE, None) or MAIN_TREE_ID
    exporter = _Exporter(tree_id)
    doc = ET.Element("root", {"BTCPP_format": FORMAT, "main_tree_to_execute": tree_id})
    bt = ET.SubElement(doc, "BehaviorTree", {"ID": tree_id})
    bt.append(exporter.element(_root_of(tree)))
    if tree_id in exporter.trees:
        raise ProgramError(f"cannot export: a SubTree uses the main tree's ID {tree_id!r}")
    for sub in exporter.trees.values():
        doc.append(sub)
    doc.append(nodes_model(exporter.used.values()))
    ET.indent(doc, space="  ")
    return ET.tostring(doc, encoding="unicode") + "\n"


def save_xml(tree: Any, path: str | os.PathLike) -> Path:
    """Write ``to_xml(tree)`` atomically (temporary file in the same folder, fsync, rename)."""
    return atomic_write(path, '<?xml version="1.0" encoding="UTF-8"?>\n' + to_xml(tree))


# -- reading documents --------------------------------------------------------------------------
def _read_file(path: Path, label: str) -> str:
    """A regular file's text, refused before reading if it is not a regular file or too large."""
    try:
        info = os.stat(path)
    except OSError:
        raise ProgramError(f"{label}: no such program file") from None
    if not stat.S_ISREG(info.st_mode):  # a folder, a FIFO, a device: never opened
        raise ProgramError(f"{label}: not a regular file")
    if info.st_size > MAX_FILE_BYTES:
        raise ProgramError(f"{label}: {info.st_size} bytes is more than a program may have ({MAX_FILE_BYTES})")
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise ProgramError(f"{label}: more than {MAX_FILE_BYTES} bytes, more than a program may have")
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ProgramError(f"{label}: not UTF-8 text") from None
    except OSError as exc:
        raise ProgramError(f"{label}: cannot read it ({exc.strerror or type(exc).__name__})") from None


def _parse(text: str, label: str) -> ET.Element:
    """The document's root element; DTDs, entities, oversized, too deep or too large documents refused
    while parsing (the parse stops at the first element beyond a limit)."""
    data = text.encode("utf-8", "surrogatepass")
    if len(data) > MAX_FILE_BYTES:
        raise ProgramError(f"{label}: more than {MAX_FILE_BYTES} bytes, more than a program may have")
    count = depth = 0
    root = None
    try:
        for event, elem in SafeET.iterparse(io.BytesIO(data), events=("start", "end"), forbid_dtd=True,
                                            forbid_entities=True, forbid_external=True):
            if event == "end":
                depth -= 1
                continue
            root = elem if root is None else root
            count, depth = count + 1, depth + 1
            if count > MAX_NODES:
                raise ProgramError(f"{label}: more than {MAX_NODES} elements, more than a program may have")
            if depth > MAX_DEPTH + 2:  # <root>, <BehaviorTree>, then the nodes
                raise ProgramError(f"{label}: nodes nested more than {MAX_DEPTH} deep, more than a program may have")
    except DefusedXmlException as exc:
        raise ProgramError(f"{label}: DTDs, entities and external references are not allowed in a program "
                           f"({type(exc).__name__})") from None
    except ET.ParseError as exc:
        raise ProgramError(f"{label}: malformed XML ({exc})") from None
    if root is None:
        raise ProgramError(f"{label}: malformed XML (no element)")
    return root


class _Document:
    """All the ``<BehaviorTree>``s of a program file and of the files it includes."""

    def __init__(self) -> None:
        self.trees: dict[str, ET.Element] = {}
        self.origin: dict[str, str] = {}
        self.files: list[Path] = []

    def load(self, root: ET.Element, label: str, path: Path | None) -> None:
        if root.tag != "root":
            raise ProgramError(f"{label}: the document element is <{root.tag}>, expected <root BTCPP_format=\"4\">")
        fmt = root.get("BTCPP_format")
        if fmt is not None and fmt != FORMAT:
            raise ProgramError(f"{label}: BTCPP_format={fmt!r}; only BehaviorTree.CPP format {FORMAT} is supported")
        elements = list(root)
        for elem in elements:
            if elem.tag in _REFUSED_ROOT_ELEMENTS:
                raise ProgramError(f"{label}: <{elem.tag}> {_REFUSED_ROOT_ELEMENTS[elem.tag]}")
            if elem.tag == "include":
                self._include(elem, label, path)
            elif elem.tag == "BehaviorTree":
                tree_id = elem.get("ID")
                if not tree_id:
                    if len(elements) != 1:  # BT.CPP: an ID may be left out only by a file's one element
                        raise ProgramError(f"{label}: a <BehaviorTree> needs an ID when the file holds more than it")
                    tree_id = "MainTree" if "MainTree" not in self.trees else f"BehaviorTree_{len(self.trees)}"
                bad = sorted(set(tree_id) & _FORBIDDEN_IN_IDS)
                if bad:
                    raise ProgramError(f"{label}: <BehaviorTree ID={tree_id!r}>: BT.CPP refuses the character "
                                       f"{bad[0]!r} in a tree ID")
                if tree_id in self.trees:
                    raise ProgramError(f"{label}: two <BehaviorTree ID={tree_id!r}> (also in {self.origin[tree_id]}); "
                                       "give each tree its own ID")
                if tree_id in REGISTRY or tree_id in REFUSED or tree_id == "SubTree":
                    raise ProgramError(f"{label}: <BehaviorTree ID={tree_id!r}>: the ID is the name of a node type")
                if len(elem) != 1:
                    raise ProgramError(f"{label}: <BehaviorTree ID={tree_id!r}> must have exactly one root node, "
                                       f"found {len(elem)}")
                unknown = sorted(set(elem.attrib) - {"ID", "_description", *_METADATA})
                if unknown:
                    raise ProgramError(f"{label}: <BehaviorTree ID={tree_id!r}>: unknown attribute {unknown[0]!r}")
                self.trees[tree_id] = elem
                self.origin[tree_id] = label
            elif elem.tag == "TreeNodesModel":
                continue  # Groot2's description of the nodes; the registry knows them
            else:
                raise ProgramError(f"{label}: unexpected <{elem.tag}> under <root> (expected <BehaviorTree>, "
                                   "<include> or <TreeNodesModel>)")

    def _include(self, elem: ET.Element, label: str, path: Path | None) -> None:
        if "ros_pkg" in elem.attrib:
            raise ProgramError(f"{label}: <include ros_pkg=...> needs ROS packages, which therblig does not have; "
                               "give a path relative to this file")
        unknown = sorted(set(elem.attrib) - {"path"})
        if unknown or not elem.get("path"):
            raise ProgramError(f"{label}: <include> takes one attribute, path=\"file.xml\" (relative to this file)"
                               + (f"; got {unknown[0]!r}" if unknown else ""))
        target = elem.get("path")
        if path is None:
            raise ProgramError(f"{label}: <include path={target!r}> needs a program file to be relative to; "
                               "load the program from its file")
        folder = path.parent.resolve()
        resolved = (folder / target).resolve()
        if Path(target).is_absolute() or not resolved.is_relative_to(folder):
            raise ProgramError(f"{label}: <include path={target!r}> points outside the folder of the including "
                               "file; included files must lie in it or below")
        if resolved in self.files:
            raise ProgramError(f"{label}: <include path={target!r}> includes a file already included "
                               "(an include cycle, or twice)")
        if len(self.files) >= MAX_INCLUDES:
            raise ProgramError(f"{label}: more than {MAX_INCLUDES} included files")
        self.files.append(resolved)
        inner_label = f"{label} -> {target}"
        self.load(_parse(_read_file(resolved, inner_label), inner_label), inner_label, resolved)


# -- building the tree --------------------------------------------------------------------------
class _Builder:
    def __init__(self, document: _Document, label: str) -> None:
        self.document = document
        self.label = label
        self.count = 0
        self.instances = 0

    def tree(self, tree_id: str, scope: Scope, stack: tuple[str, ...], depth: int) -> py_trees.behaviour.Behaviour:
        return self.node(self.document.trees[tree_id][0], scope, stack + (tree_id,), depth)

    def node(self, elem: ET.Element, scope: Scope, stack: tuple[str, ...], depth: int) -> py_trees.behaviour.Behaviour:
        tag = elem.tag
        attrs = {k: v for k, v in elem.attrib.items() if k not in _METADATA}
        where = f"{self.label}: <{tag} name={attrs['name']!r}>" if attrs.get("name") else f"{self.label}: <{tag}>"
        if stack[-1] != stack[0]:
            where += f" (in <BehaviorTree ID={stack[-1]!r}>)"
        self.count += 1
        if self.count > MAX_NODES:
            raise ProgramError(f"{self.label}: the tree would have more than {MAX_NODES} nodes (subtrees expanded)")
        if depth > MAX_DEPTH:
            raise ProgramError(f"{self.label}: nodes nested more than {MAX_DEPTH} deep (subtrees expanded)")
        if not isinstance(tag, str):
            raise ProgramError(f"{self.label}: comments and processing instructions cannot be nodes")
        try:
            if tag == "SubTree":
                return self._subtree(elem, attrs, scope, stack, depth, where)
            if tag not in REGISTRY:
                if tag in REFUSED:
                    raise ProgramError(f"{where}: <{tag}> is not supported: {REFUSED[tag]}")
                raise ProgramError(f"{where}: unknown node tag {tag!r} (known: {', '.join(sorted(REGISTRY.ids()))}, "
                                   "SubTree)")
            children = [self.node(child, scope, stack, depth + 1) for child in elem]
            name = attrs.pop("name", None)
            return REGISTRY.create(tag, name, children=children, scope=scope, **attrs)
        except ProgramError as exc:
            if str(exc).startswith(self.label):
                raise
            raise ProgramError(f"{where}: {exc}" if not str(exc).startswith("<") else f"{self.label}: {exc}") from None
        except (TherbligError, ValueError, KeyError, TypeError) as exc:
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ProgramError(f"{where}: {message}") from None

    def _subtree(self, elem: ET.Element, attrs: dict[str, str], scope: Scope, stack: tuple[str, ...], depth: int,
                 where: str) -> py_trees.behaviour.Behaviour:
        tree_id = attrs.get("ID")
        if len(elem):
            raise ProgramError(f"{where}: a <SubTree> has no children; its body is <BehaviorTree ID={tree_id!r}>")
        if not tree_id:
            raise ProgramError(f"{where}: <SubTree> needs an ID naming the <BehaviorTree> it runs")
        if tree_id not in self.document.trees:
            raise ProgramError(f"{where}: no <BehaviorTree ID={tree_id!r}> (the trees are "
                               f"{', '.join(sorted(self.document.trees))})")
        if tree_id in stack:
            raise ProgramError(f"{where}: the subtree {tree_id!r} includes itself "
                               f"({' -> '.join(stack[stack.index(tree_id):] + (tree_id,))})")
        scripts = {k: attrs[k] for k in CONDITION_ATTRIBUTES if k in attrs}
        self.instances += 1
        inner = subtree_scope(scope, attrs, instance=self.instances)
        body = self.tree(tree_id, inner, stack, depth + 1)
        node = SubTree(body, {k: v for k, v in attrs.items() if k not in scripts}, scope=inner)
        return with_conditions(node, scripts, scope=scope)


def _main_id(root: ET.Element, document: _Document, label: str) -> str:
    main_id = root.get("main_tree_to_execute")
    if main_id is None:
        if len(document.trees) != 1:
            if not document.trees:
                raise ProgramError(f"{label}: no <BehaviorTree> in the document")
            raise ProgramError(f"{label}: {len(document.trees)} <BehaviorTree>s and no main_tree_to_execute; "
                               f"say which one runs (one of {', '.join(sorted(document.trees))})")
        return next(iter(document.trees))
    if main_id not in document.trees:
        raise ProgramError(f"{label}: main_tree_to_execute={main_id!r} but the BehaviorTree IDs are "
                           f"{sorted(document.trees)}")
    return main_id


def _check_size(document: _Document, main_id: str, label: str) -> None:
    """Refuse a program whose subtrees expand beyond :data:`MAX_NODES` before building anything."""
    sizes: dict[str, int] = {}

    def size(tree_id: str, stack: tuple[str, ...]) -> int:
        if tree_id in sizes:
            return sizes[tree_id]
        if tree_id in stack or len(stack) > MAX_DEPTH:
            return 0  # a cycle or a chain too deep: the builder refuses it, naming it
        total = 0
        for elem in document.trees[tree_id][0].iter():
            total += 1
            if elem.tag == "SubTree" and elem.get("ID") in document.trees:
                total += size(elem.get("ID"), stack + (tree_id,))
            if total > MAX_NODES:
                raise ProgramError(f"{label}: the tree would have more than {MAX_NODES} nodes (subtrees expanded)")
        sizes[tree_id] = total
        return total

    size(main_id, ())


def from_xml(text_or_path: str | os.PathLike) -> py_trees.behaviour.Behaviour:
    """Load a program saved by :func:`to_xml` or edited in Groot2: XML text or a file path.

    Returns the root of the main tree.  Raises :class:`ProgramError` with a one-line message
    for anything BT.CPP would refuse or therblig cannot run (see the module docstring).
    """
    if isinstance(text_or_path, os.PathLike) or not str(text_or_path).lstrip().startswith("<"):
        path: Path | None = Path(text_or_path)
        label = str(path)
        text = _read_file(path, label)
    else:
        path, text, label = None, str(text_or_path), "XML text"
    root = _parse(text, label)
    document = _Document()
    if path is not None:
        document.files.append(path.resolve())
    document.load(root, label, path)
    main_id = _main_id(root, document, label)
    _check_size(document, main_id, label)
    tree = _Builder(document, label).tree(main_id, ROOT, (), 1)
    setattr(tree, MAIN_ID_ATTRIBUTE, main_id)   # exported again under the ID it was written with
    return tree


def load_xml(path: str | os.PathLike) -> py_trees.behaviour.Behaviour:
    """Same as :func:`from_xml` for a file path."""
    return from_xml(Path(path))


def tree_signature(tree: Any) -> tuple:
    """A comparable description of a tree: (class, tag, attributes, children) at every node.

    The attributes are those the node is written with (ports as written, parameters, names,
    ``_description``, condition scripts, a SubTree's ID and remappings); two trees with equal
    signatures have the same structure, node types, names, wiring and parameters (the
    round-trip tests compare these).
    """
    node = _root_of(tree)
    try:
        tag, attrs, children = _node_xml(node)
    except ProgramError:
        tag, attrs, children = "", {"name": node.name}, list(node.children)
    if isinstance(node, Conditions):
        node = node.wrapped
    if isinstance(node, SubTree):
        children = [node.decorated]
    return (type(node).__qualname__, tag, tuple(sorted(attrs.items())),
            tuple(tree_signature(child) for child in children))
