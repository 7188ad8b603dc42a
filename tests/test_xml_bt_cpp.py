"""The full BehaviorTree.CPP v4 language through planners/xml_io.py: Groot2-style files load, run as
BT.CPP runs them, export and load again to the same tree; what BT.CPP reads otherwise is refused by name;
hostile files get one line quickly."""

import os
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import py_trees
import pytest
from py_trees.common import Status

from behaviours.bt.clock import ManualClock
from behaviours.bt.controls import Fallback, Sequence
from behaviours.bt.subtree import SubTree
from behaviours.bt.timing import Sleep
from behaviours.errors import ProgramError
from behaviours.pick_place import Search
from common.errors import TherbligError
from planners import xml_io
from planners.compile import compile, make_node
from planners.teleop import teleop_tree
from planners.therbligs import order_to_therbligs
from planners.xml_io import from_xml, load_xml, to_xml, tree_signature
from therblig.testing.fakes import FakeWorld, run

DATA = Path(__file__).parent / "data" / "bt"
STORE = py_trees.blackboard.Blackboard.storage
GROOT_FILES = ["subtrees.xml", "controls.xml", "include_main.xml", "skills_in_subtrees.xml"]


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def _with(body, trees=""):
    return f'<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">{body}</BehaviorTree>{trees}</root>'


def _tick_to_end(root, clock, dt=0.05, max_ticks=500):
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(clock=clock)
    for _ in range(max_ticks):
        tree.tick()
        if tree.root.status in (Status.SUCCESS, Status.FAILURE):
            return tree.root.status
        clock.advance(dt)
    raise AssertionError("the tree did not finish")


# -- round trips -------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [["blue", "red"], ["green", "red", "blue"], ["red", "blue", "green"]])
def test_every_compiled_program_round_trips(order):
    program = compile(order_to_therbligs(order))
    text = to_xml(program)
    loaded = from_xml(text)
    assert tree_signature(loaded) == tree_signature(program)
    assert tree_signature(from_xml(to_xml(loaded))) == tree_signature(program) and to_xml(loaded) == text


def test_the_teleop_program_round_trips():
    tree = teleop_tree()
    assert tree_signature(from_xml(to_xml(tree))) == tree_signature(tree)


@pytest.mark.parametrize("name", GROOT_FILES)
def test_groot2_style_files_load_export_and_load_to_the_same_tree(name, tmp_path):
    first = load_xml(DATA / name)
    text = to_xml(first)
    again = from_xml(text)  # the export is self-contained: includes are written as trees of their own
    assert tree_signature(again) == tree_signature(first)
    assert to_xml(again) == text


def test_the_signature_sees_a_changed_remapping_a_script_and_a_description():
    base = (DATA / "subtrees.xml").read_text()
    signature = tree_signature(from_xml(base))
    for old, new in [('cube="{target}"', 'cube="{other}"'), ("picks += 1", "picks += 2"),
                     ('_description="set up the blackboard"', '_description="changed"')]:
        assert old in base
        assert tree_signature(from_xml(base.replace(old, new))) != signature


# -- subtrees, remapping, main tree ----------------------------------------------------------
def test_subtrees_remap_ports_as_bt_cpp_does():
    root = load_xml(DATA / "subtrees.xml")
    assert _tick_to_end(root, ManualClock()) == Status.SUCCESS  # its last ScriptCondition checks the counts
    assert STORE["/target"] == "red!" and STORE["/level"] == 2 and STORE["/base"] == "table?"
    assert STORE["/picks"] == 2  # once through {@picks} inside Pick, once through _autoremap
    pick = root.children[1]
    assert isinstance(pick, SubTree) and pick.name == "pick.one" and pick.subtree_id == "Pick"
    own = [k for k in STORE if k.endswith("/picks_here")]
    assert len(own) == 1 and own[0] != "/picks_here" and STORE[own[0]] == 1.0  # the subtree's own entry
    assert root.name == "main v1.2 (all)"  # dots kept: no py_trees name scoping


def test_the_export_writes_each_subtree_once_and_the_unused_tree_is_not_part_of_the_program():
    doc = ET.fromstring(to_xml(load_xml(DATA / "subtrees.xml")))
    assert [t.get("ID") for t in doc.findall("BehaviorTree")] == ["Main", "Pick", "Count"]  # the main tree keeps its ID
    refs = doc.findall(".//SubTree")
    assert [(r.get("ID"), r.get("name")) for r in refs] == [("Pick", "pick.one"), ("Count", "Count"),
                                                            ("Count", "count inside")]
    assert refs[0].attrib == {"ID": "Pick", "name": "pick.one", "cube": "{target}", "speed": "0.5",
                              "level": "{=}", "home": "{@base}"}


def test_subtree_nodes_built_in_code_export_as_their_own_trees_identical_bodies_shared():
    from behaviours.bt.blackboard import ROOT
    from behaviours.bt.subtree import subtree_scope

    def level(k):
        attrs = {"ID": "Survey", "name": f"survey {k}", "_autoremap": "true"}
        scope = subtree_scope(ROOT, attrs, instance=k)
        body = make_node("Search", "SH red", colour="red", estimate="{cubes/red}", scope=scope)
        return SubTree(body, attrs, scope=scope)

    root = make_node("Sequence", "twice", children=[level(1), level(2)])
    doc = ET.fromstring(to_xml(root))
    assert [t.get("ID") for t in doc.findall("BehaviorTree")] == ["MainTree", "Survey"]
    assert doc.find("TreeNodesModel/Action[@ID='Search']") is not None
    assert tree_signature(from_xml(to_xml(root))) == tree_signature(root)
    scope = subtree_scope(ROOT, {"ID": "Survey"}, instance=3)
    other = SubTree(make_node("Search", "SH blue", colour="blue", estimate="{cubes/blue}", scope=scope),
                    {"ID": "Survey"}, scope=scope)
    with pytest.raises(ProgramError, match="two SubTree nodes with tree_id 'Survey' have different bodies"):
        to_xml(make_node("Sequence", "clash", children=[level(1), other]))


def test_includes_are_resolved_relative_to_the_including_file():
    root = load_xml(DATA / "include_main.xml")
    assert _tick_to_end(root, ManualClock()) == Status.SUCCESS and STORE["/picked"] == 1
    ids = [t.get("ID") for t in ET.fromstring(to_xml(root)).findall("BehaviorTree")]
    assert ids == ["Main", "Pick", "CountPick"]  # the main tree keeps its ID


def test_bt_cpps_rule_for_the_main_tree():
    one = '<root BTCPP_format="4"><BehaviorTree ID="Only"><AlwaysSuccess name="yes"/></BehaviorTree></root>'
    assert from_xml(one).name == "yes"
    two = ('<root BTCPP_format="4"><BehaviorTree ID="A"><AlwaysSuccess/></BehaviorTree>'
           '<BehaviorTree ID="B"><AlwaysFailure/></BehaviorTree></root>')
    with pytest.raises(ProgramError, match="2 <BehaviorTree>s and no main_tree_to_execute; say which one runs"):
        from_xml(two)
    chosen = two.replace('<root BTCPP_format="4">', '<root BTCPP_format="4" main_tree_to_execute="B">')
    assert from_xml(chosen).name == "AlwaysFailure"  # unnamed: named by its tag, as BT.CPP does


def test_a_recursive_subtree_is_refused():
    text = _with('<SubTree ID="A"/>', '<BehaviorTree ID="A"><Sequence><SubTree ID="B"/></Sequence></BehaviorTree>'
                                     '<BehaviorTree ID="B"><SubTree ID="A"/></BehaviorTree>')
    with pytest.raises(ProgramError, match=r"the subtree 'A' includes itself \(A -> B -> A\)"):
        from_xml(text)


# -- the standard nodes, the conditions, the script language -----------------------------------
def test_every_standard_node_and_condition_attribute_runs_as_bt_cpp_runs_it():
    root = load_xml(DATA / "controls.xml")
    clock = ManualClock()
    assert _tick_to_end(root, clock) == Status.SUCCESS
    # n: IfThenElse 1, WhileDoElse's else 1, Switch2's case_2 1, SequenceWithMemory 1, Repeat 3 (7); the
    # retry counts up to 10 in one tick, KeepRunningUntilFailure to 12 (its FAILURE inverted), RunOnce 13
    assert STORE["/n"] == 13
    assert STORE["/posts"] == 11  # _successIf gave SUCCESS without ticking: _onSuccess, then _post
    assert STORE["/skipped"] == 1 and STORE["/halted"] is True  # _onFailure; _onHalted when Timeout halted it
    assert "/mode" not in STORE  # UnsetBlackboard
    assert 0.3 <= clock.now() < 0.6  # the Parallel's Sleep, then the Timeout, on the tree's clock


def test_retry_minus_one_retries_for_ever():
    root = from_xml(_with('<Sequence><Script code="k := 0"/><RetryUntilSuccessful num_attempts="-1">'
                          '<ScriptCondition code="k += 1; k == 250"/></RetryUntilSuccessful></Sequence>'))
    assert _tick_to_end(root, ManualClock()) == Status.SUCCESS and STORE["/k"] == 250


# -- the mismatches of issue 10, now read as BT.CPP reads them ---------------------------------
def test_an_at_reference_is_the_root_blackboards_entry_even_in_a_subtree():
    root = load_xml(DATA / "skills_in_subtrees.xml")
    grasp = next(n for n in root.iterate() if n.name == "G red")
    shp = next(n for n in root.iterate() if n.name == "SHP blue")
    assert grasp.port_spec["estimate"] == "{@cubes/red}"  # kept as written for the export
    world = FakeWorld()
    _, status, _ = run(root, world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red"]
    assert "/cubes/red" in STORE and not any("@" in k for k in STORE)
    assert shp.port_spec["estimate"] == "{=}" and STORE["/cubes/blue"] is not None  # {=} is the remapped estimate


def test_an_at_reference_and_the_port_named_key_in_the_main_tree():
    root = from_xml(_with('<Sequence><Search name="SH red" colour="red" estimate="{@cubes/red}"/>'
                          '<Search name="SH blue" colour="blue" estimate="{=}"/></Sequence>'))
    _, status, _ = run(root, FakeWorld())
    assert status == Status.SUCCESS
    assert "/cubes/red" in STORE and "/estimate" in STORE  # {=}: the key named like the port
    assert not any(k.startswith(("/@", "/=")) for k in STORE)


def test_names_are_kept_exactly_as_written():
    root = from_xml(_with('<Sequence name="look v1.2"><Search name="SH red v1.2 (survey)" colour="red" '
                          'estimate="{cubes/red}"/><Search name="SH red v1.2 (survey)" colour="red" '
                          'estimate="{cubes/red}"/></Sequence>'))
    assert [n.name for n in root.iterate()] == ["SH red v1.2 (survey)", "SH red v1.2 (survey)", "look v1.2"]
    assert "SH red v1.2 (survey)" in to_xml(root)


def test_unnamed_nodes_are_named_by_their_tag():
    root = from_xml(_with('<Sequence><Holding cube="red"/><Sleep msec="1"/><SubTree ID="S"/></Sequence>',
                          '<BehaviorTree ID="S"><AlwaysSuccess/></BehaviorTree>'))
    assert [c.name for c in root.children] == ["Holding", "Sleep", "S"] and root.name == "Sequence"


@pytest.mark.parametrize("body, words", [
    ('<Selector><AlwaysSuccess/></Selector>', "<Selector> is not supported: py_trees' name, not BT.CPP's: write Fallback"),
    ('<RetryUntilSuccessful num_failures="2"><AlwaysSuccess/></RetryUntilSuccessful>',
     "attribute 'num_failures' is not supported: py_trees' name: write num_attempts"),
    ('<Retry num_failures="2"><AlwaysSuccess/></Retry>', "write RetryUntilSuccessful num_attempts"),
    ('<Sequence memory="false"><AlwaysSuccess/></Sequence>', "attribute 'memory' is not supported"),
    ('<Fallback memory="true"><AlwaysSuccess/></Fallback>', "use Fallback or ReactiveFallback"),
    ('<AsyncSequence><AlwaysSuccess/></AsyncSequence>', "needs BT.CPP's wake-up signal"),
    ('<Search name="s" colour="red" estimate="{@@x}"/>', "'@' is used more than once"),
])
def test_what_bt_cpp_rejects_is_refused_by_name(body, words):
    with pytest.raises(ProgramError) as info:
        from_xml(_with(body))
    assert words in str(info.value) and "\n" not in str(info.value)


def test_description_is_kept_on_skill_nodes_and_bt_nodes():
    text = _with('<Sequence _description="outer"><Holding name="h" cube="red" _description="is it held?" '
                 '_skipIf="false"/></Sequence>')
    doc = ET.fromstring(to_xml(from_xml(text)))
    assert doc.find(".//Sequence").get("_description") == "outer"
    held = doc.find(".//Holding")
    assert held.get("_description") == "is it held?" and held.get("_skipIf") == "false"


# -- includes refused ----------------------------------------------------------------------------
@pytest.mark.parametrize("element, words", [
    ('<include src="x.xml"/>', "<include> takes one attribute, path="),
    ('<include path="x.xml" ros_pkg="pkg"/>', "needs ROS packages"),
    ('<import path="x.xml"/>', "<import> is not BehaviorTree.CPP 4's: write <include path="),
    ('<Include path="x.xml"/>', "<Include> is not BehaviorTree.CPP 4's"),
    ('<Import path="x.xml"/>', "<Import> is not BehaviorTree.CPP 4's"),
    ('<include path="/etc/passwd"/>', "points outside the folder of the including file"),
    ('<include path="../outside.xml"/>', "points outside the folder of the including file"),
    ('<include path="sub/../../outside.xml"/>', "points outside the folder"),
])
def test_includes_other_than_a_relative_path_below_the_file_are_refused(tmp_path, element, words):
    (tmp_path / "outside.xml").write_text("<root BTCPP_format='4'><BehaviorTree ID='X'><AlwaysSuccess/>"
                                          "</BehaviorTree></root>")
    folder = tmp_path / "programs"
    folder.mkdir()
    program = folder / "main.xml"
    program.write_text(f'<root BTCPP_format="4" main_tree_to_execute="T">{element}'
                       '<BehaviorTree ID="T"><AlwaysSuccess/></BehaviorTree></root>')
    with pytest.raises(ProgramError) as info:
        load_xml(program)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_an_include_from_text_a_fifo_or_a_folder_is_refused_without_reading_it(tmp_path):
    with pytest.raises(ProgramError, match="needs a program file to be relative to"):
        from_xml(_with('<AlwaysSuccess/>').replace("<BehaviorTree", '<include path="x.xml"/><BehaviorTree', 1))
    os.mkfifo(tmp_path / "pipe.xml")
    (tmp_path / "dir.xml").mkdir()
    for target, words in [("pipe.xml", "not a regular file"), ("dir.xml", "not a regular file"),
                          ("missing.xml", "no such program file")]:
        program = tmp_path / "main.xml"
        program.write_text(f'<root BTCPP_format="4" main_tree_to_execute="T"><include path="{target}"/>'
                           '<BehaviorTree ID="T"><AlwaysSuccess/></BehaviorTree></root>')
        with pytest.raises(ProgramError, match=words):
            load_xml(program)
    with pytest.raises(ProgramError, match="not a regular file"):
        load_xml(tmp_path / "pipe.xml")


def test_an_include_cycle_is_refused(tmp_path):
    (tmp_path / "a.xml").write_text('<root BTCPP_format="4"><include path="b.xml"/>'
                                    '<BehaviorTree ID="A"><AlwaysSuccess/></BehaviorTree></root>')
    (tmp_path / "b.xml").write_text('<root BTCPP_format="4"><include path="a.xml"/>'
                                    '<BehaviorTree ID="B"><AlwaysSuccess/></BehaviorTree></root>')
    with pytest.raises(ProgramError, match="already included"):
        load_xml(tmp_path / "a.xml")


# -- hostile files: one line, quickly -------------------------------------------------------------
def _quickly(fn, *args):
    start = time.process_time()
    with pytest.raises(ProgramError) as info:
        fn(*args)
    assert time.process_time() - start < 5.0  # a bound on the work, not a benchmark: minutes before
    message = str(info.value)
    assert "\n" not in message and isinstance(info.value, TherbligError)
    return message


def test_deep_nesting_is_refused_without_recursion():
    deep = "<Inverter>" * 1100 + "<AlwaysSuccess/>" + "</Inverter>" * 1100
    assert f"nested more than {xml_io.MAX_DEPTH} deep" in _quickly(from_xml, _with(deep))


def test_two_hundred_thousand_leaves_are_refused_quickly():
    wide = "<Sequence>" + "<AlwaysSuccess/>" * 200_000 + "</Sequence>"
    assert f"more than {xml_io.MAX_NODES} elements" in _quickly(from_xml, _with(wide))


def test_a_subtree_bomb_is_refused_by_the_node_limit():
    trees = "".join(f'<BehaviorTree ID="L{k}"><Sequence>' + f'<SubTree ID="L{k + 1}"/>' * 10 + "</Sequence>"
                    "</BehaviorTree>" for k in range(8)) + '<BehaviorTree ID="L8"><AlwaysSuccess/></BehaviorTree>'
    assert f"more than {xml_io.MAX_NODES} nodes" in _quickly(from_xml, _with('<SubTree ID="L0"/>', trees))


def test_a_file_larger_than_the_limit_is_refused_before_it_is_read(tmp_path):
    big = tmp_path / "big.xml"
    with open(big, "wb") as fh:
        fh.truncate(xml_io.MAX_FILE_BYTES + 1)  # sparse: nothing is written
    assert "more than a program may have" in _quickly(load_xml, big)


@pytest.mark.parametrize("doctype", [
    '<!DOCTYPE root [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>',
    '<!DOCTYPE root [<!ENTITY x SYSTEM "file:///etc/passwd">]>',
    '<!DOCTYPE root SYSTEM "http://example.com/bt.dtd">',
])
def test_dtds_and_entities_are_refused(doctype):
    message = _quickly(from_xml, doctype + _with('<AlwaysSuccess name="&b;"/>' if "ENTITY a" in doctype
                                                 else '<AlwaysSuccess/>'))
    assert "DTDs, entities and external references are not allowed" in message


def test_the_command_line_prints_one_line_for_a_hostile_program(capsys, tmp_path):
    from therblig.cli import main

    deep = tmp_path / "deep.xml"
    deep.write_text(_with("<Inverter>" * 1100 + "<AlwaysSuccess/>" + "</Inverter>" * 1100))
    lowercase = tmp_path / "lower.xml"
    lowercase.write_text(_with("<AlwaysSuccess/>").replace("<BehaviorTree", '<include path="/etc/passwd"/>'
                                                                           "<BehaviorTree", 1))
    cases = [(deep, "nested more than"), (lowercase, "points outside the folder")]
    if Path("/etc/passwd").is_file():
        cases.append((Path("/etc/passwd"), "malformed XML"))  # was: internal error (ParseError)
    for path, words in cases:
        code = main(["run", "cube-stacking", "--program", str(path)])
        err = capsys.readouterr().err
        assert code == 2 and words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


# -- the one vocabulary ----------------------------------------------------------------------------
def test_the_compiler_and_the_loader_build_the_same_classes():
    program = compile(order_to_therbligs(["blue", "red"]))
    kinds = {type(n) for n in program.iterate()}
    assert {Sequence, Fallback, Sleep, Search} <= kinds
    loaded = from_xml(to_xml(program))
    assert [type(n) for n in loaded.iterate()] == [type(n) for n in program.iterate()]


def test_make_subtree_is_the_exporters_contract_for_tree_builders():
    from behaviours.bt.subtree import make_subtree

    def look(colour):
        return make_subtree(f"Look_{colour}", lambda scope: make_node(
            "Search", f"SH {colour}", colour=colour, estimate="{seen}", scope=scope),
            name=f"look at {colour}", ports={"seen": "{cubes/" + colour + "}"})

    root = make_node("Sequence", "look twice", children=[look("red"), look("blue")])
    assert [c.tree_id for c in root.children] == ["Look_red", "Look_blue"]
    _, status, _ = run(root, FakeWorld())
    assert status == Status.SUCCESS and {"/cubes/red", "/cubes/blue"} <= set(STORE)  # remapped to the parent
    doc = ET.fromstring(to_xml(root))
    assert [t.get("ID") for t in doc.findall("BehaviorTree")] == ["MainTree", "Look_red", "Look_blue"]
    assert doc.find(".//SubTree[@ID='Look_red']").get("seen") == "{cubes/red}"
    assert tree_signature(from_xml(to_xml(root))) == tree_signature(root)


def test_bt_cpps_own_metadata_is_ignored_and_a_misspelt_condition_is_refused():
    text = _with('<Sequence _uid="1"><AlwaysSuccess _uid="2" _fullpath="T/AlwaysSuccess"/>'
                 '<SubTree ID="S" _uid="3" _fullpath="T/S"/></Sequence>',
                 '<BehaviorTree ID="S" _fullpath="T/S"><AlwaysSuccess/></BehaviorTree>')
    root = from_xml(text)
    assert "_uid" not in to_xml(root) and "_fullpath" not in to_xml(root)
    with pytest.raises(ProgramError, match="unknown attribute '_skipif'"):
        from_xml(_with('<Holding cube="red" _skipif="true"/>'))
    with pytest.raises(ProgramError, match="BT.CPP refuses the character '.' in a tree ID"):
        from_xml('<root BTCPP_format="4"><BehaviorTree ID="a.b"><AlwaysSuccess/></BehaviorTree></root>')


def test_the_main_tree_keeps_the_id_it_was_written_with():
    text = ('<root BTCPP_format="4" main_tree_to_execute="Main">'
            '<BehaviorTree ID="Main"><SubTree ID="Sub"/></BehaviorTree>'
            '<BehaviorTree ID="Sub"><AlwaysSuccess/></BehaviorTree></root>')
    again = ET.fromstring(to_xml(from_xml(text)))
    assert again.get("main_tree_to_execute") == "Main"
    assert [bt.get("ID") for bt in again.iter("BehaviorTree")] == ["Main", "Sub"]
    assert ET.fromstring(to_xml(from_xml(text), tree_id="Other")).get("main_tree_to_execute") == "Other"
