"""`therblig run kidney-resection`: the surgeon's glove moves the shipped protocol on both arms in
the physics; bad input is refused before anything moves; a failed procedure exits 1 with its reason.

The end-to-end run is the shortened procedure (``--stages 2``: the grabbing gesture brings the
forceps in, their insertion starts stage 2, the forceps grasp the kidney) with a small library
(``--repetitions 6``): the whole six stages take minutes and belong to the benchmark."""

from __future__ import annotations

import json

import pytest

from planners import surgeon as surgeon_module
from scenes.sim import world as world_module
from therblig.cli import main as cli


@pytest.fixture()
def nothing_may_be_built(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a world was built or a surgeon trained for bad input")

    monkeypatch.setattr(world_module.World, "__init__", refuse)
    monkeypatch.setattr(surgeon_module, "trained_surgeon", refuse)


@pytest.mark.parametrize("argv, message", [
    (["--surgeon", "0"], "--surgeon"),
    (["--surgeon", "10001"], "unknown surgeon 10001"),
    (["--surgeon", "one"], "--surgeon"),
    (["--seed", "-1"], "--seed"),
    (["--protocol", "appendectomy"], "unknown protocol 'appendectomy'"),
    (["--stages", "7"], "stages must be 1 to 6"),
    (["--repetitions", "2"], "repetitions must be an integer of at least 3"),
])
def test_bad_input_gets_one_line_and_exit_2_before_anything_moves(argv, message, capsys, nothing_may_be_built):
    assert cli(["run", "kidney-resection", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err


def test_the_grabbing_gesture_brings_the_forceps_in_and_their_insertion_starts_stage_two(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli(["run", "kidney-resection", "--surgeon", "1", "--seed", "0", "--stages", "2",
                "--repetitions", "6", "--json", "--out", str(out)])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["success"], result["failure_reason"]
    assert result["stages_completed"] == 2 and result["wrong_actions"] == 0
    first, second = result["stage_log"]
    assert (first["trigger"], first["gesture"]) == ("grabbing gesture", "grabbing")
    assert second["trigger"] == "instrument_inserted (forceps)" and second["start"] >= first["start"]
    # the stage was entered on a gesture the hand really made, before the stage began
    assert any(g["made"] == "grabbing" and g["t"] <= first["gesture_end"] for g in result["gestures_true"])
    assert result["rcm_error_max_mm"] <= 1.0 and result["unsafe_cuts"] == 0
    assert result["clips_fired"] == 0 and result["sim_time_s"] > second["start"]
    for key in ("bad_results", "corrections", "cuts", "clips", "unintended_contacts", "in_view_share",
                "wall_time_s", "real_time_factor"):
        assert key in result
    assert sorted(p.name for p in out.iterdir()) == ["endoscope.gif", "outside.png", "program.xml", "result.json",
                                                      "run-log.jsonl", "timeline.png", "tree.png"]
    from PIL import Image

    with Image.open(out / "endoscope.gif") as gif:          # the camera's own frames, one every 0.5 s
        assert gif.size == (160, 120) and gif.n_frames >= int(result["sim_time_s"] / 0.5) - 2
    for name in ("outside.png", "timeline.png", "tree.png"):
        with Image.open(out / name) as picture:
            assert picture.format == "PNG" and min(picture.size) > 100
    # the hand's fingers were posed from the glove samples being played, and the shown views keep the arms apart
    assert result["fingers_from_glove_frames"] > 0 and result["view_clearance_mm"] == {}
    assert result["records_unanswered"] >= 0
    assert sum(result["arm_overlap_ticks_by_stage"].values()) == result["arm_overlap_ticks"]
    assert sum(result["arm_overlap_links"].values()) >= result["arm_overlap_ticks"]
    # where the in-view share goes: every scored frame is in one stage's row, and the out-of-view
    # frames split into those hidden from every lens position and those the follower lost
    rows = result["out_of_view_by_stage"]
    assert sum(r["frames"] for r in rows.values()) == result["in_view_frames"] > 0
    out_of_view = sum(r["out_of_view"] for r in rows.values())
    assert out_of_view == round((1 - result["in_view_share"]) * result["in_view_frames"])
    assert all(r["hidden_everywhere"] <= r["out_of_view"] for r in rows.values())
    assert 0.0 <= result["visible_somewhere_share"] <= 1.0 and result["target_outside_cavity_frames"] == 0
    assert result["in_view_share_where_visible"] >= result["in_view_share"] - 1e-4 or \
        result["hidden_everywhere_frames"] > 0
    assert json.loads((out / "result.json").read_text())["stage_log"] == result["stage_log"]
    xml = (out / "program.xml").read_text()
    assert 'BTCPP_format="4"' in xml and "Stage2" in xml and "GraspTissue" in xml


def test_an_emergency_stop_ends_the_procedure_with_exit_1_and_its_reason(capsys):
    code = cli(["run", "kidney-resection", "--surgeon", "1", "--seed", "0", "--stages", "2",
                "--repetitions", "6", "--emergency-stop-at", "2", "--json"])
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert code == 1 and not result["success"]
    assert result["failure_reason"].startswith("emergency stop at 2.")
    assert result["stages_completed"] == 0 and result["sim_time_s"] < 3.0
    assert "therblig: kidney-resection failed: emergency stop" in captured.err
