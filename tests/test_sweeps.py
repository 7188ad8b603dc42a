"""The execution layer in this process: unit order, failures by unit, one retry, the sweep command."""

from __future__ import annotations

import io
import json
import sys

import pytest

from sweeps import probe
from sweeps.executor import Outcome, RayUnavailable, SweepError, Unit, run_units
from sweeps.progress import ProgressBar, format_duration
from sweeps.scenarios import SWEEPS, parse_seed_range
from sweeps.stats import distribution, wilson_interval
from therblig.cli import main as cli


def test_outcomes_come_back_in_unit_order_with_each_units_value():
    units = [Unit(seed, probe.work, (seed, 1000)) for seed in (5, 3, 9)]
    outcomes = run_units(units)
    assert [o.key for o in outcomes] == [5, 3, 9]
    assert [o.value for o in outcomes] == [probe.work(s, 1000) for s in (5, 3, 9)]
    assert all(o.ok and o.attempts == 1 and o.wall_s >= 0 for o in outcomes)


def test_a_unit_that_raises_is_retried_once_then_reported_and_the_rest_finishes():
    units = [Unit(seed, probe.fail_for, (seed, (1,))) for seed in range(3)]
    outcomes = run_units(units)
    assert [o.ok for o in outcomes] == [True, False, True]
    bad = outcomes[1]
    assert bad.attempts == 2 and len(bad.errors) == 2 and bad.value is None
    assert bad.error.startswith("ValueError: unit 1 fails on purpose") and "probe.py:" in bad.error


def test_a_unit_that_fails_once_succeeds_on_its_retry(tmp_path):
    outcome, = run_units([Unit(4, probe.fail_once, (4, str(tmp_path)))])
    assert outcome.ok and outcome.attempts == 2 and outcome.value == {"seed": 4}
    assert "first attempt fails on purpose" in outcome.errors[0]
    assert not run_units([Unit(4, probe.fail_once, (4, str(tmp_path)))], retries=0)[0].errors


def test_units_must_be_functions_a_worker_can_import_by_name():
    with pytest.raises(SweepError, match="module-level function"):
        Unit(0, lambda: 0)
    with pytest.raises(SweepError, match="--workers must be"):
        run_units([Unit(0, probe.noop, (0,))], workers=0)


def test_wilson_interval_matches_the_formula_and_stays_inside_0_1():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(20, 20)[1] == 1.0 and wilson_interval(20, 20)[0] == pytest.approx(0.8389, abs=1e-4)
    d = distribution([3.0, None, 1.0, 2.0, float("nan")])
    assert (d["n"], d["min"], d["median"], d["max"]) == (3, 1.0, 2.0, 3.0)


def test_seed_ranges_read_like_python_slices_and_bad_ones_are_refused():
    assert parse_seed_range("0:4,10") == [0, 1, 2, 3, 10]
    assert parse_seed_range("7, 2") == [7, 2]
    for bad, why in [("4:2", "B > A"), ("a:b", "A:B"), ("1,1", "twice"), ("", "no seed"), ("-3", "0 or more")]:
        with pytest.raises(SweepError, match=why):
            parse_seed_range(bad)


def test_task_options_are_checked_by_name_and_value():
    sweep = SWEEPS["cube-stacking"]
    assert sweep.parse_task(["order=blue,red", "timeout=60"]) == {"order": ("blue", "red"), "timeout": 60.0}
    with pytest.raises(SweepError, match="KEY one of the cube-stacking options"):
        sweep.parse_task(["speed=3"])
    with pytest.raises(SweepError, match="--task timeout"):
        sweep.parse_task(["timeout=-1"])
    with pytest.raises(SweepError, match="--task safety-distance: the safety distance must lie in"):
        SWEEPS["teleop"].parse_task(["safety-distance=5"])
    with pytest.raises(SweepError, match="gives timeout twice"):
        sweep.parse_task(["timeout=1", "timeout=2"])


def test_every_registered_scenario_can_be_swept():
    from therblig.registry import SCENARIOS

    assert set(SWEEPS) == set(SCENARIOS)


def test_the_progress_line_counts_done_failed_running_and_estimates_the_time_left():
    stream, now = io.StringIO(), [0.0]
    bar = ProgressBar(stream, label="t", every_s=0.0, clock=lambda: now[0])
    bar.started(4, 2)
    now[0] = 10.0
    bar.update(1, 0, 2)
    bar.unit_done(1, Outcome(1, error="boom", attempts=2))
    now[0] = 20.0
    bar.update(2, 1, 2)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("t [######..................] 1/4 done, 0 failed, 2 running, ETA 0:30")
    assert lines[1] == "t: unit 1 failed after 2 attempts: boom"
    assert "2/4 done, 1 failed, 2 running, ETA 0:20 (0:20 elapsed, 2 workers)" in lines[2]
    assert format_duration(3725) == "1:02:05" and format_duration(None) == "?"
    quiet = io.StringIO()
    bar = ProgressBar(quiet, quiet=True)
    run_units([Unit(0, probe.noop, (0,))], listener=bar)
    assert quiet.getvalue() == "" and bar.workers == 1


def test_workers_without_ray_installed_say_how_to_get_it(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)   # import ray now raises ImportError
    with pytest.raises(RayUnavailable, match=r"pip install 'therblig\[cluster\]'"):
        run_units([Unit(0, probe.noop, (0,))], workers=2)
    code = cli(["sweep", "cube-stacking", "--seeds", "0:2", "--workers", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith("therblig: error: --workers and --address run units on Ray, which is not installed")


def test_sweep_refuses_bad_input_before_any_seed_runs(capsys):
    assert cli(["sweep", "cube-stacking", "--seeds", "5:1"]) == 2
    assert cli(["sweep", "cube-stacking", "--task", "order=red,red"]) == 2
    assert cli(["sweep", "endoscope-follow", "--task", "duration=9999"]) == 2
    assert cli(["sweep", "nowhere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("therblig: error: ") for line in err)
    assert "B > A" in err[0] and "twice" in err[1] and "--duration must lie in" in err[2]


def test_sweep_json_gives_units_success_rate_workers_and_results_in_seed_order(capsys, tmp_path):
    code = cli(["sweep", "cube-stacking", "--seeds", "2,0", "--task", "timeout=1", "--json", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    summary = json.loads(out)
    assert code == 0 and err == "" and out.count("\n") == 1
    assert (summary["units"], summary["workers"], summary["backend"]) == (2, 1, "in-process")
    assert [r["seed"] for r in summary["results"]] == [2, 0]
    # a second of simulation stacks nothing: every seed is judged a timed-out failure
    assert summary["success_rate"] == 0.0 and summary["success_ci95"][0] == 0.0
    assert summary["failure_reasons"] == {"timed out after 1 s of simulation": 2}
    assert all(r["observed_order"] == [] or len(r["observed_order"]) <= 1 for r in summary["results"])
    assert {"order", "observed_order", "cube_positions", "sim_time_s"} <= set(summary["results"][0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md", "result.json", "success.png", "times.png"]
    assert "| 2 | no | timed out after 1 s of simulation |" in (tmp_path / "report.md").read_text()


def test_the_scaling_model_is_worker_bound_until_the_driver_saturates():
    from benchmarks.scaling import predict

    few = predict(latency_s=0.005, driver_s=0.002, unit_s=1.0, workers=8)
    assert not few["driver_bound"] and few["efficiency"] == pytest.approx(1 / 1.005, abs=1e-4)
    many = predict(latency_s=0.005, driver_s=0.002, unit_s=1.0, workers=512)
    assert many["driver_bound"] and many["units_per_s"] == 500.0
    assert many["efficiency"] == pytest.approx(500 / 512, abs=1e-4)


@pytest.mark.parametrize("bench", ["motion", "kidney-protocol", "hals", "leap", "real-data", "skeleton", "tool-arm"])
def test_benchmarks_on_the_layer_say_how_to_get_ray_before_anything_runs(bench, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)
    assert cli(["bench", bench, "--workers", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'therblig[cluster]'" in err[0]



def test_a_benchmark_needing_every_unit_names_each_failed_one():
    from sweeps.executor import UnitsFailed, check_outcomes

    outcomes = run_units([Unit(seed, probe.fail_for, (seed, (1, 2))) for seed in range(4)])
    with pytest.raises(UnitsFailed, match=r"bench toy: 1: .*unit 1 fails on purpose.*; 2: .*unit 2 fails on purpose"):
        check_outcomes(outcomes, "bench toy")
    ok = run_units([Unit(0, probe.noop, (0,))])
    assert check_outcomes(ok, "bench toy") is ok
