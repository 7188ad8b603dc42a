"""The semantic memory as a file: the shipped kidney-resection protocol, a second protocol that
needs no code, and one clear line for every inconsistency."""

import copy
import json
from pathlib import Path

import pytest

from planners.protocol_file import (MAX_FILE_BYTES, PROTOCOLS_DIR, ProtocolError, load_protocol,
                                    load_semantic_memory, parse_semantic_memory, save_semantic_memory,
                                    shipped_protocols)
from therblig.testing.surgery import standin_registry
from common.errors import TherbligError

DATA = Path(__file__).parent / "data" / "protocols"
REGISTRY = standin_registry()


def kidney_document():
    return json.loads((PROTOCOLS_DIR / "kidney_resection.json").read_text())


def test_the_kidney_resection_protocol_ships_as_table_1():
    assert "kidney_resection" in shipped_protocols()
    memory, protocol = load_protocol("kidney_resection", registry=REGISTRY)
    assert (protocol.id, protocol.name) == (1, "KidneyResection")                       # S1
    assert [s.trigger.describe() for s in protocol.stages] == [                          # S2, eq. (13)
        "grabbing gesture", "instrument_inserted (forceps)", "forceps gesture", "scissors gesture",
        "instrument_inserted (scissors)", "grabbing gesture"]
    assert all(s.camera_actions for s in protocol.stages)                                # S3: the endoscope moves
    assert [a.node for a in protocol.stage(5).tool_actions][:3] == ["Cut", "Cut", "Cut"]
    clips = [(a.ports["vessel"], a.ports["position"]) for a in protocol.stage(4).tool_actions if a.node == "Clip"]
    assert sorted({v for v, _ in clips}) == ["renal_artery", "renal_vein", "ureter"]
    assert protocol.gestures == ("grabbing", "scissors", "forceps")                      # S4, eq. (16)
    assert memory.weights == (0.2, 0.3, 0.4, 0.5, 0.6)                                   # S5, eq. (17)
    assert memory.ci_groups == ((0.0, 0.5), (0.5, 0.8), (0.8, 1.0))                      # S6, eq. (18)


def test_a_new_protocol_is_a_new_file(tmp_path):
    memory = load_semantic_memory(DATA / "camera_check.json", registry=REGISTRY)
    protocol = memory.protocol("CameraCheck")
    assert protocol is memory.protocol(7)
    assert [s.trigger.gesture for s in protocol.stages] == ["wave", "lift"]
    assert memory.ci_groups == ((0.0, 0.6), (0.6, 1.0)) and memory.confirmation_s == 1.0
    again = load_semantic_memory(save_semantic_memory(tmp_path / "copy.json", memory), registry=REGISTRY)
    assert again.to_dict() == memory.to_dict()


def refusal(document, tmp_path, registry=REGISTRY):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document) if not isinstance(document, str) else document)
    with pytest.raises(ProtocolError) as info:
        load_semantic_memory(path, registry=registry)
    message = str(info.value)
    assert "\n" not in message and message.startswith("bad.json: ")
    return message


def test_a_stage_without_trigger_is_refused(tmp_path):
    doc = kidney_document()
    del doc["protocols"][0]["stages"][2]["trigger"]
    assert "protocols[0].stages[2]: the stage has no trigger" in refusal(doc, tmp_path)


def test_an_action_naming_no_registered_node_is_refused(tmp_path):
    doc = kidney_document()
    doc["protocols"][0]["stages"][3]["actions"]["tool"][0]["node"] = "Staple"
    message = refusal(doc, tmp_path)
    assert "stages[3].actions.tool[0]: action 'Staple' names no registered skill or node" in message
    assert "Clip" in message                          # the known actions are listed


def test_a_gesture_not_in_the_library_is_refused(tmp_path):
    doc = kidney_document()
    doc["protocols"][0]["stages"][0]["trigger"] = {"gesture": "thumbs_up"}
    assert ("stages[0].trigger: gesture 'thumbs_up' is not in the protocol's gesture library "
            "(grabbing, scissors, forceps)") in refusal(doc, tmp_path)


@pytest.mark.parametrize("change, expected", [
    (lambda d: d.update(version=2), "version: is 2; this therblig reads version 1"),
    (lambda d: d.update(format="bt"), "format: is 'bt'"),
    (lambda d: d["protocols"][0]["stages"][1].update(colour="red"), "stages[1]: unknown field 'colour'"),
    (lambda d: d["protocols"][0]["stages"][1].update(stage=5), "stages[1].stage: stages are numbered"),
    (lambda d: d["protocols"][0]["stages"][0]["actions"]["tool"][0].update(ports={}),
     "missing required port instrument"),
    (lambda d: d["protocols"][0]["stages"][0]["actions"]["tool"][0]["ports"].update(speed="2"),
     "unknown attribute 'speed'"),
    (lambda d: d["protocols"][0]["stages"][0]["actions"]["tool"][0].update(node="Sequence"),
     "'Sequence' is a control node"),
    (lambda d: d["protocols"][0]["stages"][0]["actions"]["tool"][0]["ports"].update(instrument="scalpel"),
     "stages[1].trigger: waits for the 'forceps' instrument to be inserted, but no earlier stage inserts it"),
    (lambda d: d["protocols"][0]["stages"][5].update(actions={}), "stages[5].actions: a stage needs at least one"),
    (lambda d: d["protocols"][0]["stages"][1].update(trigger={"event": "smoke"}), "unknown event 'smoke'"),
    (lambda d: d["protocols"][0]["stages"][1].update(trigger={"event": ["instrument_inserted"]}),
     "unknown event ['instrument_inserted']"),
    (lambda d: d["online_update"].update(ci_groups=[[0.0, 0.5], [0.6, 1.0]]), "must be ascending [low, high] pairs"),
    (lambda d: d["online_update"].update(weights=[0.2, 1.0]), "online_update.weights[1]: must be a number in (0, 1)"),
    (lambda d: d["recognition"].update(ci_threshold=1.5), "recognition.ci_threshold: must be a number in [0, 1]"),
    (lambda d: d["protocols"].append(copy.deepcopy(d["protocols"][0])), "protocol id 1 appears twice"),
    (lambda d: d["protocols"][0].update(name="kidney resection!"), "is not a name"),
])
def test_every_inconsistency_is_one_line_naming_the_field(tmp_path, change, expected):
    doc = kidney_document()
    change(doc)
    assert expected in refusal(doc, tmp_path)


def test_unreadable_files_are_refused(tmp_path):
    assert "not valid JSON" in refusal('{"format": "therblig-protocol", ', tmp_path)
    assert "not valid JSON" in refusal('{"version": NaN}', tmp_path)
    big = tmp_path / "big.json"
    big.write_bytes(b" " * (MAX_FILE_BYTES + 1))
    with pytest.raises(ProtocolError, match="more than a protocol file may hold"):
        load_semantic_memory(big, registry=REGISTRY)
    with pytest.raises(ProtocolError, match="no such protocol file"):
        load_semantic_memory(tmp_path / "missing.json")


def test_unknown_protocols_are_refused_by_name():
    with pytest.raises(ProtocolError, match="unknown protocol 'appendectomy'.*kidney_resection"):
        load_protocol("appendectomy", registry=REGISTRY)
    memory, _ = load_protocol("kidney_resection", registry=REGISTRY)
    with pytest.raises(ProtocolError, match="no protocol 'Heart'.*1 KidneyResection"):
        memory.protocol("Heart")


def test_protocol_errors_are_therblig_errors():
    with pytest.raises(TherbligError):
        parse_semantic_memory([], "list.json", registry=REGISTRY)


@pytest.mark.parametrize("args, message", [
    (["--protocol", "appendectomy"], "unknown protocol 'appendectomy'"),
    (["--protocol", str(DATA / "missing.json")], "no such protocol file"),
    (["--repetitions", "2"], "--repetitions must be at least 3"),
    (["--surgeons", "0"], "--surgeons"),
])
def test_the_protocol_benchmark_refuses_bad_input_in_one_line(args, message, capsys):
    from therblig.cli import main as cli

    assert cli(["bench", "kidney-protocol", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("therblig: error: ")


def test_the_shipped_file_fits_the_real_camera_behaviours():
    from behaviours.endoscope import ENDOSCOPE_BEHAVIOURS
    from behaviours.registry import NodeKind
    from behaviours.standins import STANDINS

    registry = standin_registry()
    for tag, cls in ENDOSCOPE_BEHAVIOURS.items():          # the real EndoscopeFollow / EndoscopeView
        registry.register(cls, id=tag, kind=NodeKind.ACTION, replace=True)
    _, protocol = load_protocol("kidney_resection", registry=registry)
    follow = protocol.stage(2).camera_actions[0]
    assert follow.node == "EndoscopeFollow" and follow.ports["target"] == "tool"
    assert set(STANDINS["EndoscopeFollow"].INPUT_PORTS) == set(ENDOSCOPE_BEHAVIOURS["EndoscopeFollow"].INPUT_PORTS)
