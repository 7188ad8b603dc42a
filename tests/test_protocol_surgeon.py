"""The scripted surgeon: a glove stream from the glove simulator that reacts to the protocol."""

import pytest
from py_trees.common import Status

from behaviours.bt.clock import ManualClock
from planners.protocol import Record, run_procedure
from planners.protocol_file import ProtocolError, load_protocol
from planners.surgeon import SCRIPT, check_surgeon, prepare_procedure, score_procedure, trained_surgeon
from therblig.testing.surgery import StandInArms, standin_registry

REGISTRY = standin_registry()


@pytest.fixture(scope="module")
def surgeon_one():
    return trained_surgeon(1, repetitions=6)          # a small library: this is a test, not the benchmark


def test_a_procedure_driven_by_the_glove_completes_without_wrong_actions(surgeon_one):
    semantic, protocol = load_protocol("kidney_resection", registry=REGISTRY)
    clock = ManualClock()
    proc = prepare_procedure(semantic, protocol, *surgeon_one, seed=0, clock=clock, registry=REGISTRY)
    arms = StandInArms()
    proc.memory.halt_callbacks += [arms.halt_tool, arms.halt_camera]
    assert run_procedure(proc.root, proc.memory, clock, arms=arms, timeout_s=400) == Status.SUCCESS
    score = score_procedure(proc)
    assert score["stages_completed"] == 6 and score["wrong_actions"] == 0
    # the hand made each gesture stage's gesture when the protocol waited for it (or, rarely, another one)
    intended = [g["intended"] for g in score["gestures_true"]]
    assert [g for i, g in enumerate(intended) if i == 0 or intended[i - 1] != g] == [
        "grabbing", "forceps", "scissors", "grabbing"]
    # the glove's ground truth holds what the surgeon made, in order
    played = [label for label, *_ in proc.surgeon.glove.truth if label != "unintended"]
    assert played == [g["made"] for g in score["gestures_true"]]
    # each stage entered on a gesture was entered on a record of that gesture
    for entry in score["stage_log"]:
        if entry["gesture"] is not None:
            assert proc.surgeon.truth_of(entry["gesture_start"], entry["gesture_end"]) == entry["gesture"]


def test_the_surgeon_corrects_a_gesture_the_hand_did_not_make(surgeon_one):
    semantic, protocol = load_protocol("kidney_resection", registry=REGISTRY)
    clock = ManualClock(10.0)
    proc = prepare_procedure(semantic, protocol, *surgeon_one, seed=1, clock=clock, registry=REGISTRY)
    proc.surgeon.glove.truth.append(("forceps", 6.0, 8.0))
    proc.memory._announce("recognised", Record("grabbing", 0.9, 6.1, 8.0, 10.0))   # not what the hand made
    proc.memory._announce("recognised", Record("forceps", 0.9, 6.1, 8.0, 10.0))    # what it made: no objection
    [correction] = proc.surgeon.scheduled
    assert correction.kind == "correction" and correction.value == "forceps"
    assert SCRIPT.reaction_s[0] <= correction.t - 10.0 <= SCRIPT.reaction_s[1]
    assert SCRIPT.reaction_s[1] < semantic.confirmation_s          # in time, before the robot acts


@pytest.mark.parametrize("number", [0, -3, 10_001, 2.5, True, "1"])
def test_unknown_surgeons_are_refused(number):
    with pytest.raises(ProtocolError, match="unknown surgeon"):
        check_surgeon(number)
