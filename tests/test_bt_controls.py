"""BT.CPP 4 control nodes: statuses per tick and halting, against BehaviorTree.CPP 4.10's src/controls/."""

import py_trees
import pytest
from py_trees.common import Status

from behaviours.bt.base import NodeConfigurationError
from behaviours.bt.controls import (Fallback, IfThenElse, ReactiveFallback, ReactiveSequence, Sequence,
                                    SequenceWithMemory, Switch2, Switch3, WhileDoElse, check_string_equality)
from behaviours.bt.blackboard import ROOT
from behaviours.bt.prepost import Conditions
from therblig.testing.leaves import Scripted, running, tick


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.storage.clear()
    yield
    py_trees.blackboard.Blackboard.storage.clear()


def test_sequence_resumes_the_running_child_and_restarts_after_a_failure():
    log = []
    a, b = Scripted("a", "SSS", log), Scripted("b", "RFS", log)
    seq = Sequence(children=[a, b])
    assert tick(seq, 3) == ["RUNNING", "FAILURE", "SUCCESS"]
    # tick 2 resumes b without ticking a; tick 3 starts again from a
    assert log == ["start a", "tick a", "start b", "tick b", "tick b", "start a", "tick a", "start b", "tick b"]


def test_sequence_with_memory_resumes_at_the_failed_child():
    log = []
    a, b = Scripted("a", "S", log), Scripted("b", "FS", log)
    seq = SequenceWithMemory(children=[a, b])
    assert tick(seq, 2) == ["FAILURE", "SUCCESS"]
    assert log == ["start a", "tick a", "start b", "tick b", "start b", "tick b"]


def test_fallback_stops_at_the_first_success():
    a, b, c = Scripted("a", "F"), Scripted("b", "RS"), Scripted("c", "S")
    fb = Fallback(children=[a, b, c])
    assert tick(fb, 2) == ["RUNNING", "SUCCESS"]
    assert a.ticks == 1 and b.ticks == 2 and c.ticks == 0


def test_reactive_sequence_rechecks_its_condition_and_halts_the_action_when_it_fails():
    log = []
    cond, act = Scripted("cond", "SSF", log), Scripted("act", "R", log)
    rs = ReactiveSequence(children=[cond, act])
    assert tick(rs, 3) == ["RUNNING", "RUNNING", "FAILURE"]
    assert log[-2:] == ["tick cond", "halt act"]
    assert act.status == Status.INVALID


def test_reactive_sequence_never_has_two_running_children():
    """Two asynchronous children: a re-started a halts the running b *before* a starts (BT.CPP#1031)."""
    log = []
    a = Scripted("a", "RSR", log)  # runs, succeeds, then (ticked again by the reactive node) runs again
    b = Scripted("b", "R", log)
    rs = ReactiveSequence(children=[a, b])
    per_tick = []
    for _ in range(3):
        rs.tick_once()
        per_tick.append(running(rs))
    assert per_tick == [["a"], ["b"], ["a"]]
    # third tick: b (still running) is halted before a starts again; BT.CPP halts it after
    assert log[-3:] == ["halt b", "start a", "tick a"]


def test_reactive_sequence_with_a_synchronous_condition_leaves_the_running_action_alone():
    log = []
    cond, act = Scripted("cond", "S", log), Scripted("act", "RRS", log)
    rs = ReactiveSequence(children=[cond, act])
    assert tick(rs, 3) == ["RUNNING", "RUNNING", "SUCCESS"]
    assert "halt act" not in log and log.count("start act") == 1


def test_reactive_fallback_retries_the_higher_priority_child_and_halts_the_lower():
    log = []
    high, low = Scripted("high", "FFS", log), Scripted("low", "R", log)
    rf = ReactiveFallback(children=[high, low])
    assert tick(rf, 3) == ["RUNNING", "RUNNING", "SUCCESS"]
    assert log[-1] == "halt low"


def test_if_then_else_decides_once_then_runs_the_branch_to_its_end():
    cond, then, other = Scripted("c", "SF"), Scripted("t", "RS"), Scripted("e", "S")
    node = IfThenElse(children=[cond, then, other])
    assert tick(node, 2) == ["RUNNING", "SUCCESS"]
    assert cond.ticks == 1 and other.ticks == 0
    assert tick(node) == ["SUCCESS"] and other.ticks == 1  # the condition failed: else branch


def test_if_then_else_without_else_fails_and_needs_two_or_three_children():
    assert tick(IfThenElse(children=[Scripted("c", "F"), Scripted("t", "S")])) == ["FAILURE"]
    with pytest.raises(NodeConfigurationError, match="2 to 3 children"):
        IfThenElse(children=[Scripted("c", "F")]).tick_once()


def test_while_do_else_rechecks_and_halts_the_branch_it_leaves():
    log = []
    cond, do, other = Scripted("c", "SF", log), Scripted("do", "R", log), Scripted("else", "R", log)
    node = WhileDoElse(children=[cond, do, other])
    assert tick(node, 2) == ["RUNNING", "RUNNING"]
    assert log.index("halt do") < log.index("start else")


def test_switch_compares_strings_then_numbers_and_halts_the_previous_case():
    log = []
    ROOT.set("mode", "2.0")
    one, two, default = Scripted("one", "R", log), Scripted("two", "R", log), Scripted("default", "S", log)
    sw = Switch2(children=[one, two, default], variable="{mode}", cases=["1", "2"])
    assert tick(sw) == ["RUNNING"] and running(sw) == ["two"]  # '2.0' equals '2' as reals
    ROOT.set("mode", "1")
    assert tick(sw) == ["RUNNING"] and running(sw) == ["one"] and "halt two" in log
    ROOT.set("mode", "other")
    assert tick(sw) == ["SUCCESS"] and "halt one" in log
    assert check_string_equality("42", "042") and not check_string_equality("4x", "4")


def test_switch3_needs_four_children():
    with pytest.raises(NodeConfigurationError, match="4 children"):
        Switch3(children=[Scripted("a", "S")] , variable="x", cases=["1"]).tick_once()


def test_skipped_children_count_as_in_bt_cpp():
    ROOT.set("flag", True)
    a = Conditions(Scripted("a", "F"), {"_skipIf": "flag"})
    b = Scripted("b", "S")
    assert tick(Sequence(children=[a, b])) == ["SUCCESS"]
    only_skipped = Sequence(children=[Conditions(Scripted("c", "F"), {"_skipIf": "flag"})])
    assert tick(only_skipped) == ["SKIPPED"]


def test_reactive_backchaining_keeps_the_running_action_while_its_guard_holds():
    """ReactiveSequence[Fallback(done?, act1), act2]: once act1 has run, act2 runs undisturbed."""
    log = []
    done = Scripted("done?", "FSSSS", log)
    act1, act2 = Scripted("act1", "RS", log), Scripted("act2", "RRRS", log)
    rs = ReactiveSequence(children=[Fallback(children=[done, act1]), act2])
    assert tick(rs, 5) == ["RUNNING", "RUNNING", "RUNNING", "RUNNING", "SUCCESS"]
    assert log.count("start act2") == 1 and "halt act2" not in log


def test_a_halted_reactive_sequence_halts_its_running_child_and_starts_afresh():
    log = []
    rs = ReactiveSequence(children=[Scripted("c", "S", log), Scripted("a", "R", log)])
    tick(rs)
    rs.stop(Status.INVALID)
    assert log[-1] == "halt a" and rs.running_index == -1 and running(rs) == []


def test_if_then_else_halted_mid_branch_decides_again():
    cond, then, other = Scripted("c", "SF"), Scripted("t", "R"), Scripted("e", "S")
    node = IfThenElse(children=[cond, then, other])
    tick(node)
    node.stop(Status.INVALID)
    assert tick(node) == ["SUCCESS"] and cond.ticks == 2 and other.ticks == 1
