"""BehaviorTree.CPP v4 XML: export, load back through py_trees' parser, and refuse bad files."""

import xml.etree.ElementTree as ET

import py_trees
import pytest
from py_trees.common import Status

from behaviours.pick_place import SKILL_BEHAVIOURS
from behaviours.control import Inverter
from planners.compile import ReactiveSequence, RetryUntilSuccessful, compile
from planners.therbligs import ProgramError, order_to_therbligs
from planners.xml_io import from_xml, load_xml, save_xml, to_xml, tree_signature
from therblig.testing.fakes import FakeWorld, run


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


@pytest.fixture
def program():
    return compile(order_to_therbligs(["blue", "red", "green"]), max_grasp_attempts=4, max_replace_attempts=2)


def test_export_is_behaviortree_cpp_v4(program):
    doc = ET.fromstring(to_xml(program))
    assert doc.tag == "root" and doc.get("BTCPP_format") == "4"
    bt = doc  # the main tree and its subtrees (one <BehaviorTree> each)
    main = doc.find(f"BehaviorTree[@ID='{doc.get('main_tree_to_execute')}']")
    root = main[0]
    assert root.tag == "Sequence" and root.get("name") == program.name
    retries = bt.findall(".//RetryUntilSuccessful")
    assert sorted(r.get("num_attempts") for r in retries) == ["2", "2", "3", "4", "4"]
    assert bt.find(".//Fallback/Holding").get("cube") == "red"
    sh = bt.find(".//Search[@name='SH red']")
    assert sh.attrib == {"name": "SH red", "colour": "red", "estimate": "{cubes/red}"}


def test_nodes_model_declares_our_actions_and_conditions_with_their_ports(program):
    model = ET.fromstring(to_xml(program)).find("TreeNodesModel")
    actions = {a.get("ID"): a for a in model.findall("Action")}
    conditions = {c.get("ID"): c for c in model.findall("Condition")}
    assert set(actions) == {cls.__name__ for cls in SKILL_BEHAVIOURS}
    assert set(conditions) == {"Holding", "On", "AtLevel"}
    shp = actions["SearchPrecisely"]
    assert {p.get("name") for p in shp.findall("input_port")} == {"colour", "estimate", "full_view"}
    assert [p.get("name") for p in shp.findall("output_port")] == ["refined"]
    assert shp.find("input_port[@name='colour']").get("type") == "std::string"
    assert conditions["On"].find("input_port[@name='tolerance']").get("default") == "0.01"
    # built-in control nodes are Groot2's own and are not redeclared
    assert model.find("*[@ID='Sequence']") is None and model.find("*[@ID='RetryUntilSuccessful']") is None


def test_round_trip_gives_an_equivalent_tree(program):
    loaded = from_xml(to_xml(program))
    assert tree_signature(loaded) == tree_signature(program)
    # and the signature really sees differences
    assert tree_signature(loaded) != tree_signature(compile(order_to_therbligs(["blue", "red", "green"])))
    for a, b in zip(program.iterate(), loaded.iterate()):
        assert type(a) is type(b) and a.name == b.name
        assert getattr(a, "port_spec", None) == getattr(b, "port_spec", None)
        if isinstance(a, RetryUntilSuccessful):
            assert a.num_attempts == b.num_attempts
        assert getattr(a, "bt_attributes", None) == getattr(b, "bt_attributes", None)
    assert to_xml(loaded) == to_xml(program)


def test_the_loaded_tree_runs_like_the_compiled_one(program):
    world_a, world_b = FakeWorld(), FakeWorld()
    world_a.fail("Grasp", "green", "not held: slipped")
    world_b.fail("Grasp", "green", "not held: slipped")
    _, status_a, ticks_a = run(program, world_a)
    py_trees.blackboard.Blackboard.clear()
    _, status_b, ticks_b = run(from_xml(to_xml(program)), world_b)
    assert status_a == status_b == Status.SUCCESS
    assert world_a.log == world_b.log and ticks_a == ticks_b
    assert world_b.stack_order() == ["blue", "red", "green"]


def test_save_is_atomic_and_loads_back(tmp_path, program):
    path = save_xml(program, tmp_path / "programs" / "stack.xml")
    assert [p.name for p in path.parent.iterdir()] == ["stack.xml"]
    assert path.read_text().startswith('<?xml version="1.0" encoding="UTF-8"?>\n<root BTCPP_format="4"')
    assert tree_signature(load_xml(path)) == tree_signature(program)
    assert tree_signature(from_xml(str(path))) == tree_signature(program)


def test_a_hand_written_groot_style_file_loads():
    text = """<?xml version="1.0"?>
    <root BTCPP_format="4" main_tree_to_execute="Pick">
      <BehaviorTree ID="Pick">
        <ReactiveSequence name="careful pick">
          <Inverter name="not yet holding">
            <Holding name="holding red" cube="red"/>
          </Inverter>
          <RetryUntilSuccessful name="try" num_attempts="2">
            <Sequence name="pick red">
              <Search name="SH red" colour="red" estimate="{cubes/red}"/>
              <Grasp name="G red" colour="red" estimate="{cubes/red}"/>
            </Sequence>
          </RetryUntilSuccessful>
        </ReactiveSequence>
      </BehaviorTree>
    </root>"""
    root = from_xml(text)
    assert isinstance(root, ReactiveSequence)
    assert isinstance(root.children[0], Inverter)
    assert root.children[1].num_attempts == 2
    assert [n.name for n in root.iterate()] == ["holding red", "not yet holding", "SH red", "G red", "pick red",
                                                "try", "careful pick"]  # py_trees iterates children first
    assert from_xml(to_xml(root)) is not None and tree_signature(from_xml(to_xml(root))) == tree_signature(root)


def _with(body):
    return f'<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">{body}</BehaviorTree></root>'


@pytest.mark.parametrize("text, words", [
    ("<root BTCPP_format='4'><BehaviorTree ID='T'><Sequence>", "malformed XML"),
    ("not xml at all <", "no such program file"),
    ("<tree/>", "expected <root"),
    ("<root BTCPP_format='3'><BehaviorTree ID='T'><Sequence/></BehaviorTree></root>", "only BehaviorTree.CPP format 4"),
    ("<root BTCPP_format='4'/>", "no <BehaviorTree>"),
    ("<root BTCPP_format='4' main_tree_to_execute='X'><BehaviorTree ID='T'><Sequence/></BehaviorTree></root>",
     "main_tree_to_execute='X'"),
    (_with('<Sequence name="s"><Jump name="j"/></Sequence>'), "unknown node tag 'Jump'"),
    (_with('<Search name="SH red" estimate="{cubes/red}"/>'), "<Search name='SH red'>: missing required port colour"),
    (_with('<Search name="SH red" colour="red"/>'), "missing required port estimate"),
    (_with('<Search name="SH red" colour="red" estimate="{cubes/red}" colur="x"/>'), "unknown attribute 'colur'"),
    (_with('<Search name="s" colour="red" estimate="{cubes/red"/>'), "is not a '{key}' reference"),
    (_with('<RetryUntilSuccessful name="r"><Holding cube="red"/></RetryUntilSuccessful>'),
     "missing required port num_attempts"),
    (_with('<RetryUntilSuccessful name="r" num_attempts="zero"><Holding cube="red"/></RetryUntilSuccessful>'),
     "num_attempts must be a whole number (-1 for ever)"),
    (_with('<RetryUntilSuccessful name="r" num_attempts="2"/>'), "needs exactly 1 child, found 0"),
    (_with('<Retry name="r" num_failures="x"><Holding cube="red"/></Retry>'), "write RetryUntilSuccessful num_attempts"),
    (_with('<On name="o" a="{cubes/red}" b="{cubes/blue}" size="big"/>'), "Cannot convert Value 'big'"),
    (_with('<Holding cube="red"><Holding cube="blue"/></Holding>'), "leaf node cannot have children"),
    (_with('<Sequence/><Sequence/>'), "exactly one root node"),
    (_with('<SubTree ID="X"/>'), "no <BehaviorTree ID='X'>"),
])
def test_bad_files_get_one_line_errors(text, words):
    with pytest.raises(ProgramError) as info:
        from_xml(text)
    message = str(info.value)
    assert words in message, message
    assert "\n" not in message


def test_a_missing_file_is_a_program_error(tmp_path):
    with pytest.raises(ProgramError, match="no such program file"):
        load_xml(tmp_path / "missing.xml")


def test_export_refuses_nodes_it_cannot_write():
    root = py_trees.composites.Parallel("p", policy=py_trees.common.ParallelPolicy.SuccessOnAll(),
                                        children=[py_trees.behaviours.Success("ok")])
    with pytest.raises(ProgramError, match="cannot export node 'p' of type Parallel to BehaviorTree.CPP XML"):
        to_xml(root)
