"""<SubTree> scopes: remapping, {=}, {@key}, literal ports and _autoremap as BehaviorTree.CPP 4.10 reads them."""

import py_trees
import pytest

from behaviours.bt.actions import Script
from behaviours.bt.base import NodeConfigurationError
from behaviours.bt.blackboard import ROOT
from behaviours.bt.subtree import SubTree, constant_value, subtree_scope
from therblig.testing.leaves import tick

STORE = py_trees.blackboard.Blackboard.storage


@pytest.fixture(autouse=True)
def clean_blackboard():
    STORE.clear()
    yield
    STORE.clear()


def test_ports_remap_to_the_parent_and_literals_are_the_subtrees_own():
    ROOT.set("target", "red")
    attrs = {"ID": "Pick", "name": "pick one", "cube": "{target}", "count": "3", "level": "{=}", "home": "{@base}",
             "_description": "Groot2 note"}
    scope = subtree_scope(ROOT, attrs, instance=1)
    body = Script(code="cube := cube + '!'; level := count * 2; home := 'table'; local := 1", scope=scope)
    node = SubTree(body, attrs, scope=scope)
    assert tick(node) == ["SUCCESS"] and node.name == "pick one"
    assert STORE["/target"] == "red!" and STORE["/level"] == 6.0 and STORE["/base"] == "table"
    assert STORE["/Pick_1/count"] == 3 and STORE["/Pick_1/local"] == 1 and "/local" not in STORE
    assert node.bt_attributes["cube"] == "{target}" and node.bt_description == "Groot2 note"


def test_autoremap_shares_every_key_except_private_ones():
    ROOT.set("goal", 1)
    scope = subtree_scope(ROOT, {"ID": "Go", "_autoremap": "true"}, instance=2)
    tick(SubTree(Script(code="goal += 1; _mine := 5", scope=scope), {"ID": "Go"}, scope=scope))
    assert STORE["/goal"] == 2 and STORE["/Go_2/_mine"] == 5


def test_literal_ports_keep_numbers_as_bt_cpp_stores_them():
    assert constant_value("42") == 42 and constant_value("0.5") == 0.5 and constant_value("1e3") == 1000.0
    assert constant_value("1;2;3") == "1;2;3" and constant_value("red") == "red"


def test_a_subtree_needs_an_id_and_a_readable_autoremap():
    with pytest.raises(NodeConfigurationError, match="needs an ID"):
        subtree_scope(ROOT, {"name": "x"}, instance=1)
    with pytest.raises(NodeConfigurationError, match="_autoremap"):
        subtree_scope(ROOT, {"ID": "X", "_autoremap": "maybe"}, instance=1)
