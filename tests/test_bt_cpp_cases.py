"""BehaviorTree.CPP 4.10's own test cases (tests/gtest_preconditions.cpp, gtest_postconditions.cpp,
gtest_skipping.cpp), ported: the same XML, built with behaviours.bt.catalogue, must give the same results.

The XML here is read by a few lines of test code (one <BehaviorTree>, BT.CPP's test nodes); the
real importer is planners/xml_io.py.
"""

import xml.etree.ElementTree as ET

import py_trees
import pytest
from py_trees.common import Status

from behaviours.bt.blackboard import ROOT
from behaviours.bt.catalogue import CATALOGUE, build_node
from behaviours.bt.clock import ManualClock
from behaviours.bt.prepost import ATTRIBUTES, with_conditions

STORE = py_trees.blackboard.Blackboard.storage


@pytest.fixture(autouse=True)
def clean_blackboard():
    STORE.clear()
    yield
    STORE.clear()


class Counter(py_trees.behaviour.Behaviour):
    """BT.CPP's TestA, TestB, ...: SUCCESS, counting its ticks."""

    def __init__(self, name, counters, index):
        super().__init__(name)
        self.counters, self.index = counters, index

    def update(self):
        self.counters[self.index] += 1
        return Status.SUCCESS


class KeepRunning(py_trees.behaviour.Behaviour):
    asynchronous = True

    def update(self):
        return Status.RUNNING


class AsyncActionTest(py_trees.behaviour.Behaviour):
    """RUNNING for two ticks after each start, then SUCCESS (BT.CPP's sleeps 100 ms in a thread)."""

    asynchronous = True

    def initialise(self):
        self.left = 2

    def update(self):
        self.left -= 1
        return Status.RUNNING if self.left >= 0 else Status.SUCCESS


class DelayedNode(py_trees.behaviour.Behaviour):
    """BT.CPP's TestNode: RUNNING for ``delay`` s of the tree clock after each start, then ``result``."""

    asynchronous = True

    def __init__(self, name, delay, result):
        super().__init__(name)
        self.delay, self.result, self.clock = delay, result, None
        self.results = []

    def setup(self, **kwargs):
        self.clock = kwargs["clock"]

    def initialise(self):
        self.until = self.clock.now() + self.delay

    def update(self):
        if self.clock.now() < self.until - 1e-9:
            return Status.RUNNING
        self.results.append(self.result.name)
        return self.result


TEST_NODES = {"GoodTest": (0.2, Status.SUCCESS), "BadTest": (0.1, Status.FAILURE), "SlowTest": (0.3, Status.SUCCESS)}


def load(xml, counters=None):
    def build(elem):
        children = [build(child) for child in elem]
        if elem.tag in CATALOGUE:
            return build_node(elem.tag, dict(elem.attrib), children)
        scripts = {k: v for k, v in elem.attrib.items() if k in ATTRIBUTES}
        if elem.tag in TEST_NODES:
            leaf = DelayedNode(elem.get("name"), *TEST_NODES[elem.tag])
        elif elem.tag == "TestCondition":
            leaf = Counter(elem.get("name"), counters, int(elem.get("name")[-1]) - 1)
        elif elem.tag.startswith("Test"):
            leaf = Counter(elem.tag, counters, ord(elem.tag[4]) - ord("A"))
        else:
            leaf = {"KeepRunning": KeepRunning, "AsyncActionTest": AsyncActionTest}[elem.tag](elem.tag)
        return with_conditions(leaf, scripts)

    root = ET.fromstring(xml).find("BehaviorTree")
    tree = py_trees.trees.BehaviourTree(build(root[0]))
    clock = ManualClock()
    tree.setup(clock=clock)
    tree.clock = clock
    return tree


def tick_once(tree):
    tree.tick()
    tree.clock.advance(0.01)
    status = tree.root.status
    return "SKIPPED" if status == Status.INVALID else status.name


def tick_while_running(tree, limit=10_000):
    status = tick_once(tree)
    while status == "RUNNING" and limit:
        status, limit = tick_once(tree), limit - 1
    return status


XML = '<root BTCPP_format="4"><BehaviorTree ID="MainTree">{}</BehaviorTree></root>'


@pytest.mark.parametrize("script", ["A:=1; B:=1; C:=3", " A:=1.1; B:=(1.0+0.1); C:= 2.0 "])
def test_preconditions_decorator_numbers(script):
    counters = [0, 0, 0]
    tree = load(XML.format(f'''<Sequence><Script code = "{script}" />
        <Precondition if="A==B" else="FAILURE"><TestA/></Precondition>
        <Precondition if="A==C" else="SUCCESS"><TestB/></Precondition>
        <Precondition if="A!=C" else="FAILURE"><TestC/></Precondition></Sequence>'''), counters)
    assert tick_while_running(tree) == "SUCCESS" and counters == [1, 0, 1]


def test_preconditions_decorator_string_equals():
    counters = [0, 0]
    tree = load(XML.format('''<Sequence><Script code = "A:='hello'" /><Script code = "B:='world'" />
        <Script code = "C:='world'" />
        <Precondition if=" A==B " else="SUCCESS"><TestA/></Precondition>
        <Precondition if=" B==C " else="FAILURE"><TestB/></Precondition></Sequence>'''), counters)
    assert tick_while_running(tree) == "SUCCESS" and counters == [0, 1]


def test_preconditions_decorator_checks_condition_once():
    tree = load(XML.format('''<Sequence><Script code = "A:=0" /><Script code = "B:=0" />
        <Precondition if=" A==0 " else="FAILURE"><KeepRunning _while="B==0" /></Precondition></Sequence>'''))
    assert tick_once(tree) == "RUNNING"
    ROOT.set("A", 1)
    assert tick_once(tree) == "RUNNING"
    ROOT.set("B", 1)
    assert tick_once(tree) == "SUCCESS"


def test_preconditions_decorator_can_run_children_multiple_times():
    counters = [0]
    tree = load(XML.format('''<Sequence><Script code = "A:=0" /><Script code = "B:=0" /><Script code = "C:=1" />
        <Repeat num_cycles="3"><Sequence>
            <Precondition if=" A==0 " else="SUCCESS"><TestA/></Precondition>
            <KeepRunning _while="C==0" /><KeepRunning _while="B==0" />
        </Sequence></Repeat></Sequence>'''), counters)
    assert tick_once(tree) == "RUNNING" and counters == [1]
    ROOT.set("A", 1), ROOT.set("B", 1), ROOT.set("C", 0)
    assert tick_once(tree) == "RUNNING" and counters == [1]
    ROOT.set("A", 0), ROOT.set("C", 1)
    assert tick_once(tree) == "SUCCESS" and counters == [2]


def test_preconditions_basic():
    counters = [0, 0, 0, 0]
    tree = load(XML.format('''<Sequence><Script code = "A:=1" />
        <TestA _successIf= "A==1"/><TestB _successIf= "A==2"/>
        <Fallback><TestC _failureIf= "A==1"/><TestD _failureIf= "A!=1"/></Fallback></Sequence>'''), counters)
    assert tick_while_running(tree) == "SUCCESS" and counters == [0, 1, 0, 1]


def test_preconditions_issue_533():
    counters = [0, 0, 0]
    tree = load(XML.format('''<Sequence><TestA _skipIf="A!=1" /><TestB _skipIf="A!=2" _onSuccess="A=1"/>
        <TestC _skipIf="A!=3" _onSuccess="A=2"/></Sequence>'''), counters)
    ROOT.set("A", 3)
    expected = [[0, 0, 1], [0, 1, 1], [1, 1, 1]]
    for want in expected:
        tick_once(tree)
        assert counters == want


def test_preconditions_issue_615_no_skip_when_running():
    tree = load(XML.format('<KeepRunningUntilFailure _skipIf="check == true"><AlwaysSuccess/></KeepRunningUntilFailure>'))
    ROOT.set("check", False)
    assert tick_once(tree) == "RUNNING"
    ROOT.set("check", True)
    assert tick_once(tree) == "RUNNING"
    tree = load(XML.format('<KeepRunning _skipIf="check==false"/>'))
    ROOT.set("check", False)
    assert tick_once(tree) == "SKIPPED"
    ROOT.set("check", True)
    assert tick_once(tree) == "RUNNING"
    ROOT.set("check", False)
    assert tick_once(tree) == "RUNNING"


def test_postconditions_basic_and_issue_539():
    tree = load(XML.format('''<Sequence><Script code = "A:=1; B:=1; C:=1; D:=1" />
        <AlwaysSuccess _onSuccess="B=42"/>
        <ForceSuccess><AlwaysSuccess _failureIf="A!=0" _onFailure="C=42"/></ForceSuccess>
        <ForceSuccess><AlwaysFailure _onFailure="D=42"/></ForceSuccess></Sequence>'''))
    assert tick_while_running(tree) == "SUCCESS"
    assert (ROOT.get("B"), ROOT.get("C"), ROOT.get("D")) == (42, 42, 42)
    tree = load(XML.format('''<Sequence><Script code = "x:=0; y:=0" /><RetryUntilSuccessful num_attempts="5">
        <AlwaysFailure _onFailure="x  += 1"  _post="y  += 1" /></RetryUntilSuccessful></Sequence>'''))
    assert tick_while_running(tree) == "FAILURE" and (ROOT.get("x"), ROOT.get("y")) == (5, 5)


def test_postconditions_issue_601_halted_not_post():
    tree = load(XML.format('''<Sequence><Script code="test := 'start'"/>
        <Parallel failure_count="1" success_count="-1">
            <Sleep msec="1000" _onHalted="test = 'halted'" _post="test = 'post'"/><AlwaysFailure/>
        </Parallel></Sequence>'''))
    tick_while_running(tree)
    assert ROOT.get("test") == "halted"


def test_skipping_sequence_and_skip_all():
    counters = [0, 0]
    tree = load(XML.format('''<Sequence><Script code = "A:=1"/>
        <TestA _successIf="A==2" _failureIf="A!=1" _skipIf="A==1"/><TestB/></Sequence>'''), counters)
    assert tick_while_running(tree) == "SUCCESS" and counters == [0, 1]
    counters = [0, 0, 0]
    tree = load(XML.format('''<Sequence><TestA _skipIf="A==1"/><TestB _skipIf="A&lt;2"/>
        <TestC _skipIf="A&gt;0"/></Sequence>'''), counters)
    ROOT.set("A", 1)
    assert tick_while_running(tree) == "SKIPPED" and counters == [0, 0, 0]


def test_skipping_reactive_sequence():
    counters = [0, 0]
    ticks_a = 0
    for code, tag in (("value:=50", "TestA"), ("value:=10", "TestB")):
        tree = load(XML.format(f'''<ReactiveSequence><Script code=" {code} "/>
            <{tag} _skipIf="value &lt; 25"/><AsyncActionTest/></ReactiveSequence>'''), counters)
        for _ in range(3):
            status = "RUNNING"
            while status == "RUNNING":
                status = tick_once(tree)
                ticks_a += tag == "TestA"
            assert status == "SUCCESS"
    assert counters == [ticks_a, 0]


def test_skipping_while_skip():
    counters = [0, 0]
    for doit, tag in (("true", "TestA"), ("false", "TestB")):
        tree = load(XML.format(f'''<Sequence><Script code=" doit:={doit} "/>
            <Sequence><{tag} _while="doit"/></Sequence></Sequence>'''), counters)
        assert tick_while_running(tree) == "SUCCESS"
    assert counters == [1, 0]


def _results(tree):
    return {n.name: n.results for n in tree.root.iterate() if isinstance(n, DelayedNode)}


def test_parallel_failing_parallel():
    tree = load(XML.format('''<Parallel name="parallel" success_count="1" failure_count="3">
        <GoodTest name="first"/><BadTest name="second"/><SlowTest name="third"/></Parallel>'''))
    assert tick_while_running(tree) == "SUCCESS"
    assert _results(tree) == {"first": ["SUCCESS"], "second": ["FAILURE"], "third": []}


@pytest.mark.parametrize("max_failures, expected", [("1", "FAILURE"), ("2", "SUCCESS")])
def test_parallel_all(max_failures, expected):
    tree = load(XML.format(f'''<ParallelAll max_failures="{max_failures}"><BadTest name="first"/>
        <GoodTest name="second"/><GoodTest name="third"/></ParallelAll>'''))
    assert tick_while_running(tree) == expected
    assert _results(tree) == {"first": ["FAILURE"], "second": ["SUCCESS"], "third": ["SUCCESS"]}


def test_parallel_issue_593_skipped_child_counts_towards_success():
    counters = [0]
    tree = load(XML.format('''<Sequence><Script code="test := true"/>
        <Parallel failure_count="1" success_count="-1"><TestA _skipIf="test == true"/><Sleep msec="100"/></Parallel>
        </Sequence>'''), counters)
    assert tick_while_running(tree) == "SUCCESS" and counters == [0]


@pytest.mark.parametrize("control, second_tick", [("Sequence", [1, 1]), ("ReactiveSequence", [2, 2])])
def test_parallel_issue_819_sequence_vs_reactive_sequence(control, second_tick):
    counters = [0, 0]
    tree = load(XML.format(f'''<Parallel success_count="2" failure_count="1">
        <{control}><TestCondition name="cond1"/><Sleep msec="200"/></{control}>
        <{control}><TestCondition name="cond2"/><Sleep msec="200"/></{control}></Parallel>'''), counters)
    assert tick_once(tree) == "RUNNING" and counters == [1, 1]
    assert tick_once(tree) == "RUNNING" and counters == second_tick


def test_reactive_issue_587_skipped_retry_runs_once():
    counters = [0, 0]
    tree = load(XML.format('''<Sequence><Script code="test := false"/><ReactiveSequence>
        <RetryUntilSuccessful name="Retry 1" num_attempts="-1" _skipIf="test ">
            <TestA name="Success 1" _onSuccess="test = true"/></RetryUntilSuccessful>
        <RetryUntilSuccessful name="Retry 2" num_attempts="5"><AlwaysFailure name="Failure 2"/></RetryUntilSuccessful>
        </ReactiveSequence></Sequence>'''), counters)
    assert tick_while_running(tree) == "FAILURE" and counters[0] == 1
