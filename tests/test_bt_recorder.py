"""Run logs: a recorded run replays to the statuses it had; the replay command prints and draws it."""

import json

import py_trees
import pytest
from py_trees.common import Status

from behaviours.bt.actions import Script
from behaviours.bt.clock import ManualClock
from behaviours.bt.controls import ReactiveSequence, Sequence
from behaviours.bt.decorators import RetryUntilSuccessful
from behaviours.bt.recorder import RunLogError, RunRecorder, read_log
from behaviours.bt.timing import Sleep
from therblig.testing.leaves import Scripted
from therblig.cli import main as cli


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.storage.clear()
    yield
    py_trees.blackboard.Blackboard.storage.clear()


def _record(tmp_path, root, clock, ticks, dt=0.1):
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(clock=clock)
    seen = []
    with RunRecorder(tmp_path / "run.jsonl", clock=clock).attach(tree):
        for _ in range(ticks):
            tree.tick()
            seen.append({n.name: n.status for n in root.iterate()})
            clock.advance(dt)
    return seen


def _bt(status):
    return "IDLE" if status == Status.INVALID else status.name


def test_a_recorded_run_replays_to_the_same_statuses(tmp_path):
    clock = ManualClock()
    root = Sequence("main", children=[Script("count", code="n := 1"),
                                      RetryUntilSuccessful(Scripted("grasp", "FRS"), num_attempts=3),
                                      Sleep("wait", msec=150)])
    seen = _record(tmp_path, root, clock, 5)
    log = read_log(tmp_path / "run.jsonl")
    assert len(log.ticks) == 5 and not log.truncated
    names = [n["name"] for n in log.nodes]
    for k, statuses in enumerate(seen, start=1):
        replayed = log.statuses_at(tick=k)
        assert {name: replayed[i] for i, name in enumerate(names)} == {n: _bt(s) for n, s in statuses.items()}
    assert log.blackboard_at(tick=1) == {"/n": 1}
    assert [line["t"] for line in log.ticks] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    # at t = 0.15 the tree stood as after tick 2
    assert log.statuses_at(0.15) == log.statuses_at(tick=2)
    # the first tick's changes, in the order they happened: the failed attempt, then the retry
    first = [(names[c[0]], c[1], c[2]) for c in log.ticks[0]["changes"]]
    assert first[:3] == [("count", "IDLE", "SUCCESS"), ("grasp", "IDLE", "FAILURE"), ("grasp", "FAILURE", "RUNNING")]


def test_an_interrupted_log_keeps_what_was_written(tmp_path):
    clock = ManualClock()
    _record(tmp_path, Sequence(children=[Scripted("a", "RRS")]), clock, 3)
    path = tmp_path / "run.jsonl"
    text = path.read_text()
    path.write_text(text[: len(text) - 10])  # the last line cut short
    log = read_log(path)
    assert log.truncated and len(log.ticks) == 2


@pytest.mark.parametrize("content, message", [
    ("", "empty"), ("not json\n", "JSON header"), ('{"format": "other"}\n', "format"),
    ('{"format": "therblig-run-log", "version": 9}\n', "version 9"),
])
def test_a_foreign_or_malformed_log_gets_one_clear_line(tmp_path, capsys, content, message):
    path = tmp_path / "bad.jsonl"
    path.write_text(content)
    with pytest.raises(RunLogError, match=message):
        read_log(path)
    assert cli(["replay", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("therblig: error:") and message in err[0]


def _many(groups, per_group):
    leaves = [Scripted(f"leaf {i}", "RS" if i % 3 else "S") for i in range(groups * per_group)]
    return Sequence("all", children=[ReactiveSequence(f"group {g}", children=leaves[g * per_group:(g + 1) * per_group])
                                     for g in range(groups)])


def test_replay_prints_the_tree_of_hundreds_of_nodes_at_any_time(tmp_path, capsys):
    _record(tmp_path, _many(30, 10), ManualClock(), 40)
    log_path = tmp_path / "run.jsonl"
    assert cli(["replay", str(log_path), "--at", "0.05"]) == 0
    printed = capsys.readouterr().out
    assert "331 nodes" in printed and 'RUNNING ReactiveSequence "group 0"' in printed
    assert 'IDLE    ReactiveSequence "group 1"' in printed
    assert cli(["replay", str(log_path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert len(result["nodes"]) == 331 and result["tick"] == 40
    by_name = {n["name"]: n["status"] for n in result["nodes"]}
    assert by_name["all"] == "RUNNING" and by_name["group 0"] == "SUCCESS" and by_name["group 29"] == "IDLE"


def test_replay_draws_the_timeline(tmp_path, capsys):
    _record(tmp_path, _many(4, 6), ManualClock(), 12)
    out_png = tmp_path / "timeline.png"
    assert cli(["replay", str(tmp_path / "run.jsonl"), "--tick", "3", "--timeline", str(out_png)]) == 0
    assert f"wrote {out_png}" in capsys.readouterr().out
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
