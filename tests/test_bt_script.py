"""The BT.CPP script subset (good and bad programs) and blackboard references as BT.CPP reads them."""

import math

import py_trees
import pytest

from behaviours.bt.blackboard import ROOT, BlackboardError, Literal, Reference, Scope, resolve_reference
from behaviours.bt.script import ScriptRuntimeError, ScriptSyntaxError, parse, run_script
from common.errors import TherbligError


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.storage.clear()
    yield
    py_trees.blackboard.Blackboard.storage.clear()


def test_assignments_arithmetic_and_precedence():
    assert run_script("a := 2; b := a + 3 * 4; c := (a + 3) * 4") == 20.0
    assert ROOT.get("b") == 14.0
    run_script("a += 1; a *= 4; a -= 2; a /= 5")
    assert ROOT.get("a") == 2  # stays an integer entry: 2 -> 3 -> 12 -> 10 -> 2
    assert run_script("x := 7 / 2") == 3.5 and run_script("h := 0x1F") == 31
    assert run_script("y := -2.5e1") == -25.0
    assert math.isinf(run_script("z := 1 / 0"))


def test_comparisons_boolean_logic_and_ternary():
    run_script("v := 5; name := 'red'")
    assert run_script("0 < v < 10") is True and run_script("0 < v < 4") is False
    assert run_script("v == 5 && name == 'red'") is True
    assert run_script("!(v > 3) || false") is False
    assert run_script("v >= '5'") is True  # a string compared with a number is read as a number
    assert run_script("r := v > 3 ? 'big' : 'small'") == "big"
    assert run_script("name + '!'") == "red!"


def test_root_keys_and_subtree_scopes():
    sub = ROOT.child("/sub", remap={"target": "goal"})
    run_script("goal := 1")
    run_script("target := target + 1; own := 3; @top := 4", sub)
    assert ROOT.get("goal") == 2.0 and py_trees.blackboard.Blackboard.storage["/sub/own"] == 3
    assert ROOT.get("top") == 4
    auto = ROOT.child("/auto", autoremap=True)
    run_script("goal = 10; _private := 1", auto)
    assert ROOT.get("goal") == 10 and "/auto/_private" in py_trees.blackboard.Blackboard.storage


@pytest.mark.parametrize("program, token, column", [
    ("a := b & c", "&", 8), ("a := b | c", "|", 8), ("a := ~b", "~", 6), ("a := 'x' .. 'y'", "..", 10),
    ('a := "x"', '"', 6), ("a := 3foo", "3foo", 6), ("a := 65.", "65.", 6), ("a := [1]", "[", 6),
    ("3 := 4", ":=", 3), ("a := (1 + 2", "end of script", 12), ("a := ", "end of script", 6),
    ("a ? b", "end of script", 6), ("", "", 1), ("a.b := 1", ".", 2),
])
def test_programs_outside_the_subset_are_refused_at_parse_time(program, token, column):
    with pytest.raises(ScriptSyntaxError) as info:
        parse(program)
    assert info.value.token == token and info.value.column == column
    assert isinstance(info.value, TherbligError)
    assert f"column {column}" in str(info.value)


def test_run_time_errors_name_the_problem():
    with pytest.raises(ScriptRuntimeError, match="variable not found: nothing"):
        run_script("nothing + 1")
    with pytest.raises(ScriptRuntimeError, match=r"\[:=\]"):
        run_script("fresh = 1")
    run_script("s := 'text'")
    with pytest.raises(ScriptRuntimeError, match="not a number"):
        run_script("s > 3")
    with pytest.raises(ScriptRuntimeError, match="not permitted"):
        run_script("s - 1")
    run_script("flag := true; flag = 'false'")
    assert ROOT.get("flag") is False
    run_script("i := 1")
    with pytest.raises(ScriptRuntimeError, match="truncated"):
        run_script("i = 2.5")


def test_references_exactly_as_bt_cpp_reads_them():
    assert resolve_reference("{cubes/red}", "estimate") == Reference("cubes/red")
    assert resolve_reference("  {goal} ", "goal") == Reference("goal")
    assert resolve_reference("{@cubes/red}", "estimate") == Reference("@cubes/red")
    assert resolve_reference("{@cubes/red}", "estimate").root
    assert resolve_reference("{=}", "estimate") == Reference("estimate")
    assert resolve_reference("=", "estimate") == Reference("estimate")
    assert resolve_reference("{}", "x") == Literal("{}")
    assert resolve_reference("red", "colour") == Literal("red")
    assert resolve_reference("SH red v1.2 (survey)", "name") == Literal("SH red v1.2 (survey)")
    with pytest.raises(BlackboardError, match="more than once"):
        resolve_reference("{@a@b}", "x")


def test_scope_keys_map_to_py_trees_keys():
    assert ROOT.key("cubes/red") == "/cubes/red"
    sub = Scope("/level1", parent=ROOT, remap={"cube": "@cubes/red", "base": "target"})
    assert sub.key("cube") == "/cubes/red" and sub.key("base") == "/target"
    assert sub.key("mine") == "/level1/mine" and sub.key("@mine") == "/mine"
    with pytest.raises(BlackboardError, match="root scope"):
        Scope("/", remap={"a": "b"})
