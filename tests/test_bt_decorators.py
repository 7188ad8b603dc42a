"""BT.CPP 4 decorators, Parallel, timed nodes, actions and pre/post conditions, tick by tick."""

import py_trees
import pytest
from py_trees.common import Status

from behaviours.bt.actions import AlwaysFailure, AlwaysSuccess, Script, ScriptCondition, SetBlackboard
from behaviours.bt.base import NodeConfigurationError
from behaviours.bt.blackboard import ROOT
from behaviours.bt.clock import ClockError, ManualClock
from behaviours.bt.controls import Sequence
from behaviours.bt.decorators import (ForceFailure, ForceSuccess, Inverter, KeepRunningUntilFailure, Precondition,
                                      Repeat, RetryUntilSuccessful, RunOnce)
from behaviours.bt.parallel import Parallel, ParallelAll
from behaviours.bt.prepost import Conditions
from behaviours.bt.timing import Delay, Sleep, Timeout
from therblig.testing.leaves import Scripted, running, tick


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.storage.clear()
    yield
    py_trees.blackboard.Blackboard.storage.clear()


def test_inverter_and_forcers():
    assert tick(Inverter(Scripted("a", "S"))) == ["FAILURE"]
    assert tick(Inverter(Scripted("a", "RF")), 2) == ["RUNNING", "SUCCESS"]
    assert tick(ForceSuccess(Scripted("a", "F"))) == ["SUCCESS"]
    assert tick(ForceFailure(Scripted("a", "S"))) == ["FAILURE"]


def test_repeat_runs_a_succeeding_child_within_one_tick_and_stops_at_a_failure():
    child = Scripted("a", "S")
    assert tick(Repeat(child, num_cycles=3)) == ["SUCCESS"] and child.ticks == 3
    child = Scripted("a", "SRSF")
    node = Repeat(child, num_cycles=-1)
    assert tick(node, 2) == ["RUNNING", "FAILURE"] and child.ticks == 4
    child = Scripted("b", "SSRF")
    node = Repeat(child, num_cycles=-1)
    assert tick(node, 2) == ["RUNNING", "FAILURE"] and child.ticks == 4


def test_retry_until_successful_counts_attempts_and_minus_one_is_for_ever():
    child = Scripted("a", "FFS")
    assert tick(RetryUntilSuccessful(child, num_attempts=2)) == ["FAILURE"] and child.ticks == 2
    child = Scripted("a", "FFFFFFS")
    assert tick(RetryUntilSuccessful(child, num_attempts=-1)) == ["SUCCESS"] and child.ticks == 7
    with pytest.raises(NodeConfigurationError, match="-1"):
        RetryUntilSuccessful(Scripted("a", "S"), num_attempts=-2)


def test_keep_running_until_failure_and_run_once():
    assert tick(KeepRunningUntilFailure(Scripted("a", "SSF")), 3) == ["RUNNING", "RUNNING", "FAILURE"]
    once = RunOnce(Scripted("a", "F"))
    assert tick(once, 2) == ["FAILURE", "SKIPPED"]
    keep = RunOnce(Scripted("a", "FS"), then_skip="false")
    assert tick(keep, 2) == ["FAILURE", "FAILURE"] and keep.decorated.ticks == 1


def test_precondition_checks_before_the_start_only():
    ROOT.set("ok", False)
    child = Scripted("a", "RRS")
    node = Precondition(child, condition="ok", else_status="RUNNING")
    assert tick(node) == ["RUNNING"] and child.ticks == 0
    ROOT.set("ok", True)
    assert tick(node) == ["RUNNING"] and child.ticks == 1
    ROOT.set("ok", False)  # once started, the child runs to its end
    assert tick(node, 2) == ["RUNNING", "SUCCESS"]


def test_parallel_thresholds_and_negative_counts():
    a, b, c = Scripted("a", "RS"), Scripted("b", "RRS"), Scripted("c", "R")
    par = Parallel(children=[a, b, c], success_count=2)
    assert tick(par, 3) == ["RUNNING", "RUNNING", "SUCCESS"]
    assert c.status == Status.INVALID and b.ticks == 3  # the still-running child was halted
    # -1: all children; one failure (failure_count=1) ends it at once
    par = Parallel(children=[Scripted("a", "S"), Scripted("b", "RF"), Scripted("c", "R")])
    assert tick(par, 2) == ["RUNNING", "FAILURE"]
    # -2 with three children: two successes suffice; success impossible -> FAILURE
    par = Parallel(children=[Scripted("a", "F"), Scripted("b", "F"), Scripted("c", "S")], success_count=-2,
                   failure_count=3)
    assert tick(par) == ["FAILURE"]
    with pytest.raises(NodeConfigurationError, match="never succeed"):
        Parallel(children=[Scripted("a", "S")], success_count=2).tick_once()


def test_parallel_all_waits_for_every_child():
    par = ParallelAll(children=[Scripted("a", "F"), Scripted("b", "RRS")], max_failures=2)
    assert tick(par, 3) == ["RUNNING", "RUNNING", "SUCCESS"]
    par = ParallelAll(children=[Scripted("a", "F"), Scripted("b", "RS")], max_failures=1)
    assert tick(par, 2) == ["RUNNING", "FAILURE"]


def test_timeout_halts_a_child_still_running_when_the_tree_clock_passes_msec():
    clock = ManualClock()
    log = []
    node = Timeout(Scripted("a", "R", log), msec=500)
    node.setup(clock=clock)
    assert tick(node) == ["RUNNING"]
    clock.advance(0.4)
    assert tick(node) == ["RUNNING"]
    clock.advance(0.1)
    assert tick(node) == ["FAILURE"] and log[-1] == "halt a"
    fast = Timeout(Scripted("b", "RS"), msec=500)
    fast.setup(clock=clock)
    assert tick(fast, 2) == ["RUNNING", "SUCCESS"]


def test_delay_and_sleep_read_the_tree_clock():
    clock = ManualClock(10.0)
    child = Scripted("a", "S")
    node = Delay(child, delay_msec=200)
    node.setup(clock=clock)
    assert tick(node) == ["RUNNING"]
    clock.advance(0.2)
    assert tick(node) == ["SUCCESS"] and child.ticks == 1
    sleep = Sleep(msec=100)
    sleep.setup(clock=clock)
    assert tick(sleep, 2) == ["RUNNING", "RUNNING"]
    clock.advance(0.1)
    assert tick(sleep) == ["SUCCESS"]
    with pytest.raises(ClockError, match="no clock"):
        Sleep(msec=5).tick_once()


def test_script_actions_and_set_blackboard():
    assert tick(Script(code="count := 1; count += 2")) == ["SUCCESS"] and ROOT.get("count") == 3
    assert tick(ScriptCondition(code="count >= 3")) == ["SUCCESS"]
    assert tick(ScriptCondition(code="count > 3")) == ["FAILURE"]
    assert tick(AlwaysSuccess()) == ["SUCCESS"] and tick(AlwaysFailure()) == ["FAILURE"]
    assert tick(SetBlackboard(value="5", output_key="count")) == ["SUCCESS"] and ROOT.get("count") == 5
    assert tick(SetBlackboard(value="{count}", output_key="{copy}")) == ["SUCCESS"] and ROOT.get("copy") == 5


def test_pre_conditions_in_bt_cpp_order_and_post_conditions():
    ROOT.set("n", 0)
    scripts = {"_failureIf": "n > 5", "_successIf": "n == 1", "_onSuccess": "s := 'ok'",
               "_onFailure": "f := 'no'", "_post": "n += 1"}
    child = Scripted("a", "S")
    node = Conditions(child, scripts)
    assert tick(node) == ["SUCCESS"] and child.ticks == 1 and ROOT.get("n") == 1 and ROOT.get("s") == "ok"
    node.stop(Status.INVALID)
    assert tick(node) == ["SUCCESS"] and child.ticks == 1  # _successIf: not ticked
    ROOT.set("n", 9)
    node.stop(Status.INVALID)
    assert tick(node) == ["FAILURE"] and ROOT.get("f") == "no"


def test_while_halts_a_running_node_and_skips_it():
    ROOT.set("go", True)
    log = []
    node = Conditions(Scripted("a", "R", log), {"_while": "go", "_onHalted": "halted := true"})
    seq = Sequence(children=[node, Scripted("b", "S", log)])
    assert tick(seq) == ["RUNNING"]
    ROOT.set("go", False)
    assert tick(seq) == ["SUCCESS"] and "halt a" in log and ROOT.get("halted") is True
