"""The one registry of node types: what it holds, how it builds nodes, and what it refuses."""

import xml.etree.ElementTree as ET

import py_trees
import pytest
from py_trees.ports import PortsMixin

from behaviours.errors import ProgramError
from behaviours.ports import PortSpecMixin
from behaviours.registry import REGISTRY, NodeKind, NodeRegistry, Port, UnknownNodeError
from common.errors import TherbligError
from planners.compile import compile, placements
from planners.teleop import teleop_tree
from planners.therbligs import order_to_therbligs
from planners.xml_io import from_xml, load_xml, to_xml, tree_signature

STANDARD = {
    NodeKind.CONTROL: {"Sequence", "Fallback", "ReactiveSequence", "ReactiveFallback", "Parallel", "IfThenElse",
                       "Switch2"},
    NodeKind.DECORATOR: {"Inverter", "RetryUntilSuccessful", "ForceFailure", "Timeout", "Delay", "Repeat"},
    NodeKind.ACTION: {"Sleep", "Script", "SetBlackboard", "Search", "SearchPrecisely", "TransportEmpty", "Grasp", "TransportLoaded", "Release",
                      "SearchClear", "PutDown", "DriveCommand", "StopCommand", "GuardStop", "HoldStill"},
    NodeKind.CONDITION: {"Holding", "On", "AtLevel", "CommandIs", "PathBlocked"},
}


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def test_the_standard_vocabulary_is_registered_by_kind():
    for kind, ids in STANDARD.items():
        assert {t.id for t in REGISTRY.of_kind(kind)} >= ids, kind


def test_one_vocabulary_the_bt_cpp_standard_nodes_are_the_registrys():
    from behaviours.bt.catalogue import CATALOGUE, REFUSED
    from behaviours.bt.timing import Sleep

    for tag, kind in CATALOGUE.items():
        assert REGISTRY.get(tag).cls is kind.cls and REGISTRY.get(tag).builtin
    assert REGISTRY.get("Sleep").cls is Sleep
    assert not {"Selector", "Retry"} & set(REGISTRY.ids()) and {"Selector", "Retry"} <= set(REFUSED)
    node = REGISTRY.create("Sleep", "wait", msec=20)
    assert isinstance(node, Sleep) and node.msec == 20


def _sample_attributes(entry):
    """A value for every port that must be given: a literal for static ports, a key otherwise."""
    return {p.name: (p.minimum or 1) if p.static else "{test/" + p.name + "}"
            for p in entry.ports if p.must_be_given}


@pytest.mark.parametrize("entry", [e for e in REGISTRY if e.builder is None], ids=lambda e: e.id)
def test_every_node_type_declares_its_ports_and_builds_from_them(entry):
    """The project's own node types (BT.CPP's standard ones: tests/test_bt_catalogue.py)."""
    for port in entry.ports:
        assert port.description, f"{entry.id}.{port.name} has no description"
        assert port.direction in ("in", "out", "inout") and port.type is not None
    assert entry.description
    if isinstance(entry.factory, type) and issubclass(entry.factory, PortsMixin):
        declared = {**entry.factory.input_ports(), **entry.factory.output_ports()}
        assert {p.name for p in entry.wired_ports} == set(declared)
    children = [py_trees.behaviours.Success(name="child")] if entry.takes_children else []
    node = REGISTRY.create(entry.id, f"a {entry.id}", children=children, **_sample_attributes(entry))
    assert isinstance(node, entry.cls) and node.name == f"a {entry.id}"
    if isinstance(node, PortsMixin):
        assert node.behaviour_class_name == entry.id
    for port in entry.static_ports:
        if port.must_be_given:
            assert getattr(node, port.name) == (port.minimum or 1)  # the exporter reads it back from here


def _used_tags(xml_text):
    bts = ET.fromstring(xml_text).findall("BehaviorTree")
    return {e.tag for bt in bts for e in bt.iter()} - {"BehaviorTree", "SubTree"}


@pytest.mark.parametrize("tree", [compile(order_to_therbligs(["green", "red", "blue"])), teleop_tree()],
                         ids=["cube stacking", "teleop"])
def test_the_exported_nodes_model_lists_every_node_used_that_bt_cpp_does_not_know(tree):
    text = to_xml(tree)
    model = ET.fromstring(text).find("TreeNodesModel")
    listed = {e.get("ID"): e for e in model}
    assert set(listed) == {t for t in _used_tags(text) if not REGISTRY.get(t).builtin}
    for tag, elem in listed.items():
        entry = REGISTRY.get(tag)
        assert elem.tag == {"action": "Action", "condition": "Condition"}[entry.kind.value]
        ports = {(p.get("name"), p.tag) for p in elem}
        assert ports == {(p.name, {"in": "input_port", "out": "output_port"}[p.direction]) for p in entry.ports}


def test_the_factory_refuses_an_unknown_id_naming_it():
    with pytest.raises(UnknownNodeError, match="unknown node tag 'Wave'; known: .*Search") as info:
        REGISTRY.create("Wave", "wave hello")
    assert isinstance(info.value, ProgramError) and isinstance(info.value, TherbligError)
    with pytest.raises(UnknownNodeError, match="'Wave'"):
        REGISTRY.get("Wave")


def test_the_factory_refuses_wrong_ports_and_children_naming_the_node():
    with pytest.raises(ProgramError, match=r"<Search name='SH red'>: unknown attribute 'colur'"):
        REGISTRY.create("Search", "SH red", colur="red", estimate="{cubes/red}")
    with pytest.raises(ProgramError, match=r"<Search name='SH red'>: missing required port colour"):
        REGISTRY.create("Search", "SH red", estimate="{cubes/red}")
    with pytest.raises(ProgramError, match=r"num_attempts must be -1 \(for ever\) or at least 0, got -2"):
        REGISTRY.create("RetryUntilSuccessful", "r", children=[py_trees.behaviours.Success()], num_attempts=-2)
    with pytest.raises(ProgramError, match="give a value, not a {key} reference"):
        REGISTRY.create("RetryUntilSuccessful", "r", children=[py_trees.behaviours.Success()],
                        num_attempts="{n}")
    with pytest.raises(ProgramError, match="a decorator node needs exactly 1 child, found 0"):
        REGISTRY.create("ForceFailure", "f")
    with pytest.raises(ProgramError, match="a leaf node cannot have children"):
        REGISTRY.create("Holding", "h", children=[py_trees.behaviours.Success()], cube="red")


def test_adding_a_node_type_is_one_registration_call():
    registry = REGISTRY.copy()

    class Wave(PortSpecMixin, py_trees.behaviour.Behaviour, register=False):
        """Wave the hand ``times`` times."""

        INPUT_PORTS = {"times": py_trees.ports.PortInformation(data_type=int, description="how often")}
        OUTPUT_PORTS: dict = {}

        def __init__(self, name="Wave", behaviour_class_name=None):
            super().__init__(name=name, behaviour_class_name=behaviour_class_name)

        def update(self):
            return py_trees.common.Status.SUCCESS

    entry = registry.register(Wave, kind="action")
    assert entry.ports == (Port("times", "in", int, description="how often"),)
    node = registry.create("Wave", "wave twice", times="2")
    assert node.get_input("times") == 2
    assert "Wave" not in REGISTRY  # a copy is independent of the shared registry
    with pytest.raises(ProgramError, match="'Wave' is already registered"):
        registry.register(Wave, kind="action")
    with pytest.raises(ProgramError, match="a condition node cannot|cannot be a condition"):
        registry.register(py_trees.composites.Sequence, id="Seq2", kind="condition")
    with pytest.raises(ProgramError, match="unknown node kind 'gesture'"):
        NodeRegistry().register(Wave, kind="gesture")


def test_a_program_written_by_the_exporter_before_the_registry_still_loads(tmp_path):
    path = "tests/data/program_before_registry.xml"
    loaded = load_xml(path)
    # written by the compiler of that time (before subtrees, and before the per-tower height look
    # of issue 15): it loads as the program it was, with its placements and its checks (its node
    # model, which lists every registered node's ports, carries SHP's full_view port since)
    assert placements(loaded) == [("red", "blue"), ("green", "red")]
    names = [n.name for n in loaded.iterate()]
    assert "1 red on blue already?" in names and "tower intact?" in names
    with open(path, encoding="utf-8") as fh:
        assert fh.read() == '<?xml version="1.0" encoding="UTF-8"?>\n' + to_xml(loaded)


def test_a_py_trees_memory_attribute_is_refused_naming_bt_cpps_nodes():
    text = ('<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">'
            '<Sequence name="s" memory="true"><Holding name="h" cube="red"/></Sequence></BehaviorTree></root>')
    with pytest.raises(ProgramError, match="attribute 'memory' is not supported: py_trees' option.*SequenceWithMemory"):
        from_xml(text)
