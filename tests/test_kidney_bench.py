"""``therblig bench kidney-resection``: its code path on stubbed procedures (a real procedure takes
minutes: that is the benchmark's own run), its JSON keys, its arithmetic and its refusals."""

import json

import pytest

import benchmarks.kidney_resection as bench
from therblig.cli import main as cli


def fake_procedure(surgeon, seed, repetitions=30, stages=None):
    """What a procedure unit returns, made up per (surgeon, seed): seed 1 of surgeon 7 fails."""
    failed = (surgeon, seed) == (7, 1)
    clips = {v: [0.1, 0.2, 0.8] for v in bench.VESSELS}
    return {
        "surgeon": surgeon, "seed": seed, "success": not failed,
        "failure_reason": "the procedure stopped in stage 3 of 6" if failed else None,
        "stages_completed": 3 if failed else 6, "stages": 6, "bad_results": 2, "records_unanswered": 1,
        "corrections": 1, "wrong_actions": 0, "records": 8, "records_of_gestures": 5,
        "records_recognised_right": 4, "records_of_unintended": 2, "wrong_gestures_made": 1,
        "unintended_movements": 3, "clips": clips, "clips_fired": 9,
        "cuts": {v: [0.5] for v in bench.VESSELS}, "unsafe_cuts": 0, "rcm_error_max_mm": 0.01 * (1 + seed),
        "rcm_error_p99_mm": 0.008, "unintended_contacts": 0, "arm_overlap_ticks": 10 * seed,
        "in_view_share": 0.99, "in_view_frames": 900, "sim_time_s": 140.0, "wall_time_s": 160.0,
        "cpu_time_s": 60.0, "train_s": 9.0, "real_time_factor": 0.9, "real_time_factor_cpu": 2.3,
        "recognition_latency_s": [0.4, 0.5], "stage_latency_s": [2.1, 2.2],
        "stage_log": [{"stage": k, "gesture": "grabbing" if k in (1, 3, 4, 6) else None} for k in range(1, 7)],
    }


def test_the_benchmark_aggregates_its_procedures_into_one_json_object(monkeypatch, capsys):
    monkeypatch.setattr(bench, "procedure_unit", fake_procedure)
    assert cli(["bench", "kidney-resection", "--surgeons", "6,7", "--seeds", "0,1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)           # exactly one JSON object
    assert out["surgeons"] == [6, 7] and out["held_out"] and out["development_surgeons"] == [1, 2]
    s = out["summary"]
    assert s["procedures"] == 4 and s["completed"] == 3 and s["completion_rate"] == 0.75
    assert 0 < s["completion_wilson95"][0] < 0.75 < s["completion_wilson95"][1] <= 1
    assert s["bad_results"] == 8 and s["records_unanswered"] == 4 and s["corrections"] == 4
    assert s["clips_per_vessel"]["ureter"]["median"] == 3 and s["cuts"] == {v: 4 for v in bench.VESSELS}
    assert s["rcm_error_max_mm"] == 0.02 and s["arm_overlap_ticks"] == 20
    assert s["recognition"]["accuracy"] == 0.8 and s["recognition"]["stage_triggers_by_gesture"] == 16
    assert s["stages_completed"]["min"] == 3 and s["in_view_share"]["min"] == 0.99
    assert s["failures"] == ["surgeon 7 seed 1: the procedure stopped in stage 3 of 6"]
    goals = out["goals_met"]
    assert goals == {"completion>=0.95": False, "unsafe_cuts==0": True, "wrong_actions==0": True,
                     "rcm_error_max_mm<=1": True, "in_view_share>=0.999": False, "real_time_factor>=5": False,
                     "real_time_factor_cpu>=5": False}
    assert [(r["surgeon"], r["seed"]) for r in out["runs"]] == [(6, 0), (6, 1), (7, 0), (7, 1)]


def test_the_table_names_the_held_out_surgeons_and_every_goal(monkeypatch, capsys):
    monkeypatch.setattr(bench, "procedure_unit", fake_procedure)
    assert cli(["bench", "kidney-resection", "--surgeons", "8", "--seeds", "0"]) == 0
    table = capsys.readouterr().out
    assert "held-out surgeons 8 x seeds 0" in table and "surgeons 1,2 were used in development" in table
    assert "completion 100.0 % (1/1" in table
    assert "goals: completion>=0.95 met" in table and "real_time_factor>=5 NOT met" in table


@pytest.mark.parametrize("args, message", [
    (["--surgeons", "1,6"], "surgeon 1 was used while the procedure was developed"),
    (["--surgeons", "0"], "unknown surgeon 0"),
    (["--surgeons", "six"], "--surgeons must be comma-separated whole numbers"),
    (["--seeds", "2,2"], "--seeds names one twice"),
    (["--seeds", "-1"], "--seeds must be 0 or more"),
    (["--repetitions", "2"], "--repetitions must be at least 3"),
    (["--stages", "7"], "--stages must be 1 to 6"),
    (["--workers", "0"], "at least one worker"),
])
def test_the_benchmark_refuses_bad_input_in_one_line_before_any_procedure(args, message, monkeypatch, capsys):
    ran = []
    monkeypatch.setattr(bench, "procedure_unit", lambda *a, **k: ran.append(a))
    assert cli(["bench", "kidney-resection", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("therblig: error: ")
    assert ran == []


def test_with_out_every_finished_procedure_is_kept_and_the_report_written(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(bench, "procedure_unit", fake_procedure)
    out = tmp_path / "bench"
    assert cli(["bench", "kidney-resection", "--surgeons", "9", "--seeds", "0,1", "--out", str(out)]) == 0
    lines = [json.loads(line) for line in (out / "procedures.jsonl").read_text().splitlines()]
    assert [(r["surgeon"], r["seed"]) for r in lines] == [(9, 0), (9, 1)]
    result = json.loads((out / "result.json").read_text())
    assert result["summary"]["procedures"] == 2
    assert (out / "report.txt").read_text() == capsys.readouterr().out


def crashing_procedure(surgeon, seed, repetitions=30, stages=None):
    if seed == 1:
        raise MemoryError("the worker ran out of memory")
    return fake_procedure(surgeon, seed, repetitions, stages)


def test_a_procedure_that_did_not_run_to_its_end_is_named_and_left_out(monkeypatch, capsys):
    monkeypatch.setattr(bench, "procedure_unit", crashing_procedure)
    assert cli(["bench", "kidney-resection", "--surgeons", "6", "--seeds", "0,1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["planned"] == 2 and out["summary"]["procedures"] == 1 and out["summary"]["completion_rate"] == 1.0
    assert len(out["not_run"]) == 1 and out["not_run"][0].startswith("surgeon 6 seed 1:")
    assert "ran out of memory" in out["not_run"][0]
