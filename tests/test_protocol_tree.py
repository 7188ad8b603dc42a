"""The production rules PR1-PR6 as a tree, pinned down against hand-written event sequences:
the stage machine, the bad-result and correction path, the emergency stop, the export."""

from pathlib import Path

import numpy as np
import pytest
from py_trees.common import Status

from behaviours.bt.clock import ManualClock
from behaviours.bt.parallel import Parallel
from behaviours.bt.subtree import SubTree
from gestures.hals import FixedWeight
from planners.protocol import (AwaitTrigger, ChooseWeight, EnterStage, Perceive, UpdateLibrary, WorkingMemory,
                               compile_protocol, run_procedure)
from planners.protocol_file import ProtocolError, load_protocol, load_semantic_memory
from therblig.testing.surgery import StandInArms, standin_registry
from tests.protocol_helpers import KIDNEY_NAMES, HandWrittenFeed, HandWrittenStream, synthetic_library

REGISTRY = standin_registry()
TICK = 1.0 / 30.0


@pytest.fixture(scope="module")
def kidney_library():
    return synthetic_library(KIDNEY_NAMES)


def procedure(items, library, records, protocol_name="kidney_resection", policy=None, file=None):
    if file is None:
        semantic, protocol = load_protocol(protocol_name, registry=REGISTRY)
    else:
        semantic = load_semantic_memory(file, registry=REGISTRY)
        protocol = semantic.protocols[0]
    clock = ManualClock()
    memory = WorkingMemory(semantic, protocol, HandWrittenStream(library), clock,
                           feed=HandWrittenFeed(items, library, records), policy=policy or FixedWeight(0.5))
    arms = StandInArms()
    memory.halt_callbacks += [arms.halt_tool, arms.halt_camera]
    root = compile_protocol(protocol, memory, REGISTRY)
    return root, memory, arms, clock


def started(arms):
    return [text[len("start "):] for text in arms.entries("start ")]


def test_the_tree_has_one_subtree_per_stage_and_a_parallel_camera(kidney_library):
    root, *_ = procedure([], *kidney_library)
    subtrees = [n for n in root.iterate() if isinstance(n, SubTree)]
    assert [s.subtree_id for s in subtrees] == [f"Stage{k}" for k in range(1, 7)]
    stage4 = subtrees[3]
    rules = [type(n) for n in stage4.decorated.children[:3]]
    assert rules == [EnterStage, ChooseWeight, UpdateLibrary]                 # PR2, PR3, PR4
    actions = stage4.decorated.children[3]
    assert isinstance(actions, Parallel) and actions.success_count == 1     # PR5: tool || camera
    tool, camera = actions.children
    assert [c.name for c in tool.children][:3] == ["Clip(ureter, patient)"] * 2 + ["Clip(ureter, specimen)"]
    assert isinstance(tool.children[-1], AwaitTrigger) and tool.children[-1].stage == 5   # PR6
    assert [c.name for c in camera.children] == ["EndoscopeFollow(tool)"]
    assert isinstance(root.children[0].children[0], Perceive)                # PR1 at every tick


def test_the_stage_machine_follows_a_hand_written_procedure(kidney_library):
    library, records = kidney_library
    before = {g: library.model(g).emissionprob.copy() for g in ("grabbing", "scissors", "forceps")}
    items = [("gesture", 1.0, "grabbing", 0.9),          # stage 1 (confirmed at 2.5 s)
             ("gesture", 8.0, "scissors", 0.9),          # stage 2 waits for the forceps gesture: bad
             ("gesture", 10.0, "forceps", 0.01),         # valid, but CI below 0.05: bad
             ("gesture", 12.0, "forceps", 0.8),          # stage 3
             ("gesture", 22.0, "scissors", 0.9),         # ... but the surgeon says it was grabbing
             ("event", 22.6, "correction", "grabbing"),
             ("gesture", 25.0, "scissors", 0.95),        # stage 4, then the scissors go in: stage 5
             ("gesture", 55.0, "grabbing", 0.95)]        # stage 6
    root, memory, arms, clock = procedure(items, library, records)
    assert run_procedure(root, memory, clock, arms=arms, timeout_s=200) == Status.SUCCESS
    log = memory.stage_log
    assert [(e["stage"], e["trigger"], e["gesture"]) for e in log] == [
        (1, "grabbing gesture", "grabbing"), (2, "instrument_inserted (forceps)", None),
        (3, "forceps gesture", "forceps"), (4, "scissors gesture", "scissors"),
        (5, "instrument_inserted (scissors)", None), (6, "grabbing gesture", "grabbing")]
    assert log[0]["start"] == pytest.approx(2.5, abs=2 * TICK)                 # 1.5 s to object, then it acts
    assert log[3]["start"] == pytest.approx(26.5, abs=2 * TICK)                # not at 23.5: corrected
    assert all(a["end"] == pytest.approx(b["start"]) for a, b in zip(log, log[1:]))
    tool = [c for c in started(arms) if not c.startswith("Endoscope")]
    assert tool == ["InsertInstrument(forceps)", "GraspTissue(kidney)", "RetractTissue()", "RetractInstrument()",
                    "InsertInstrument(clip_applier)"] + [
        f"Clip({v}, {p})" for v in ("ureter", "renal_artery", "renal_vein")
        for p in ("patient", "patient", "specimen")] + [
        "RetractInstrument()", "InsertInstrument(scissors)", "Cut(ureter)", "Cut(renal_artery)", "Cut(renal_vein)",
        "RetractInstrument()"]
    # the camera follows during a stage and is halted when the next one starts
    assert arms.log.index((pytest.approx(log[1]["start"]), "halt EndoscopeFollow(hand)")) >= 0
    summary = memory.summary()
    assert summary["stages_completed"] == 6 and summary["failure_reason"] is None
    statuses = [(r["gesture"], r["status"]) for r in summary["gestures_recognised"]]
    assert statuses == [("grabbing", "accepted"), ("scissors", "bad"), ("forceps", "bad"), ("forceps", "accepted"),
                        ("scissors", "corrected"), ("scissors", "accepted"), ("grabbing", "accepted")]
    assert summary["bad_results"] == 2 and summary["corrections"] == 1
    # PR3/PR4: accepted records update their gesture's model with p; the corrected one (p = 0) does not
    accepted = [r for r in memory.records if r.status == "accepted"]
    assert [r.p for r in accepted] == [0.5] * 4
    assert all(not np.allclose(before[g], library.model(g).emissionprob) for g in ("grabbing", "forceps", "scissors"))
    corrected = next(r for r in memory.records if r.status == "corrected")
    assert corrected.p == 0.0 and corrected.relabel == "grabbing"
    assert memory.relabelled_[0][1] == "grabbing"


def test_a_bad_result_moves_nothing_and_tells_the_surgeon(kidney_library):
    library, records = kidney_library
    items = [("gesture", 1.0, "forceps", 0.9),           # stage 1 waits for grabbing
             ("gesture", 4.0, "grabbing", 0.02),         # below the CI threshold
             ("gesture", 7.0, "grabbing", 0.7),          # misrecognised: the surgeon objects in time
             ("event", 7.8, "correction", None)]
    root, memory, arms, clock = procedure(items, library, records)
    before = library.model("grabbing").emissionprob.copy()
    run_procedure(root, memory, clock, arms=arms, timeout_s=12)
    assert memory.stage == 0 and arms.entries("start ") == []             # the robot never moved
    texts = [m for _, m in memory.messages]
    assert texts[0].startswith("bad result: forceps is not valid now: stage 0 waits for the grabbing gesture")
    assert texts[1].startswith("bad result: grabbing recognised with CI 0.02, below the threshold 0.05")
    assert texts[2].startswith("corrected: that was no gesture, not grabbing; doing nothing")
    assert all(("message: " + m) in [t for _, t in memory.log] for m in texts)   # in the run's log too
    assert np.array_equal(before, library.model("grabbing").emissionprob)   # p = 0: library unchanged
    assert memory.summary()["failure_reason"].startswith("timeout")


def test_an_emergency_stop_halts_both_arms_within_one_control_cycle(kidney_library):
    library, records = kidney_library
    items = [("gesture", 1.0, "grabbing", 0.9), ("gesture", 12.0, "forceps", 0.8),
             ("gesture", 21.0, "scissors", 0.9), ("event", 30.0, "emergency_stop", None)]
    root, memory, arms, clock = procedure(items, library, records)
    assert run_procedure(root, memory, clock, arms=arms, timeout_s=200) == Status.FAILURE
    assert memory.estop_at == 30.0
    assert 0.0 <= memory.halted_at - 30.0 <= TICK + 1e-9
    assert arms.halted["tool"] == arms.halted["camera"] == memory.halted_at
    halted = [text for t, text in arms.log if text.startswith("halt ") and t == memory.halted_at]
    assert any(text.startswith("halt Clip(") for text in halted)          # the clip in progress is cancelled
    assert "halt EndoscopeFollow(tool)" in halted
    assert not [t for t, text in arms.log if text.startswith("start ") and t >= 30.0]   # nothing starts after
    assert arms.moving == {"tool": None, "camera": None}
    assert memory.summary()["failure_reason"] == "emergency stop at 30.00 s"
    assert root.status == Status.FAILURE and "emergency stop" in root.children[1].feedback_message


def test_the_second_protocol_runs_without_code():
    library, records = synthetic_library()
    items = [("gesture", 1.0, "wave", 0.7), ("gesture", 6.0, "pinch", 0.9), ("gesture", 9.0, "lift", 0.1),
             ("gesture", 12.0, "lift", 0.8)]
    root, memory, arms, clock = procedure(items, library, records,
                                          file=Path(__file__).parent / "data" / "protocols" / "camera_check.json")
    assert run_procedure(root, memory, clock, arms=arms, timeout_s=60) == Status.SUCCESS
    assert [e["gesture"] for e in memory.stage_log] == ["wave", "lift"]
    assert started(arms) == ["EndoscopeView(overview)", "EndoscopeFollow(hand)", "EndoscopeView(hilum)"]
    assert memory.summary()["bad_results"] == 2                             # pinch invalid, lift 0.1 < 0.2


def test_a_library_that_lacks_a_protocol_gesture_is_refused():
    library, records = synthetic_library()                                 # lift, wave, pinch
    semantic, protocol = load_protocol("kidney_resection", registry=REGISTRY)
    with pytest.raises(ProtocolError, match="does not know grabbing, scissors, forceps"):
        WorkingMemory(semantic, protocol, HandWrittenStream(library), ManualClock())


def test_the_protocol_tree_exports_to_bt_cpp_xml_and_loads_back():
    from planners.xml_io import from_xml, to_xml, tree_signature

    _, protocol = load_protocol("kidney_resection")           # the project's registry: the real skills
    root = compile_protocol(protocol)
    text = to_xml(root)
    assert text.count("<BehaviorTree ID=") == 7 and '<SubTree ID="Stage4"' in text
    assert '<Parallel name="stage 4 actions" success_count="1" failure_count="1">' in text
    assert tree_signature(from_xml(text)) == tree_signature(root)


def test_an_insertion_reported_on_the_blackboard_is_a_perceived_event(kidney_library):
    import py_trees

    from planners.protocol import INSERTED_EVENT_KEY

    library, records = kidney_library
    storage = py_trees.blackboard.Blackboard.storage
    storage[INSERTED_EVENT_KEY] = {"instrument": "scissors", "time": 0.0, "count": 1}   # before: not news
    try:
        root, memory, arms, clock = procedure([("gesture", 1.0, "grabbing", 0.9)], library, records)
        clock.set(5.0)
        storage[INSERTED_EVENT_KEY] = {"instrument": "forceps", "time": 5.0, "count": 2}
        memory.perceive()
        assert [(e.kind, e.value, e.t) for e in memory.events] == [("instrument_inserted", "forceps", 5.0)]
        assert memory.take_trigger(2).value == "forceps"
        memory.perceive()                                         # the same value again: no new event
        assert len(memory.events) == 1
    finally:
        storage.pop(INSERTED_EVENT_KEY, None)


def test_a_record_while_the_protocol_waits_for_an_insertion_is_logged_not_answered(kidney_library):
    library, records = kidney_library
    # stage 1 is entered at 2.5 s and its forceps go in for 3 s: stage 2 waits for that insertion
    items = [("gesture", 1.0, "grabbing", 0.9), ("gesture", 3.0, "scissors", 0.9),
             ("gesture", 12.0, "scissors", 0.9)]                        # stage 2 waits for forceps: bad
    root, memory, arms, clock = procedure(items, library, records)
    run_procedure(root, memory, clock, arms=arms, timeout_s=16)
    statuses = [(r.label, r.status) for r in memory.records]
    assert statuses == [("grabbing", "accepted"), ("scissors", "unanswered"), ("scissors", "bad")]
    assert memory.stage == 2 and memory.stage_log[1]["trigger"] == "instrument_inserted (forceps)"
    texts = [m for _, m in memory.messages]
    assert len(texts) == 1 and texts[0].startswith("bad result: scissors is not valid now: stage 2")
    assert any("not answered" in text and "instrument_inserted (forceps)" in text for _, text in memory.log)
    summary = memory.summary()
    assert summary["bad_results"] == 1 and summary["records_unanswered"] == 1
