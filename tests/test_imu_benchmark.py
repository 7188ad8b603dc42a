"""The IMU benchmark refuses settings it cannot run with, in one line, before it simulates anything."""

import pytest

from therblig.cli import main as cli


@pytest.mark.parametrize("args, message", [
    (["--users", "0"], "--users must be at least 1"),
    (["--sessions", "2"], "--sessions must be at least 3"),
    (["--holdout", "users", "--users", "1"], "--holdout users needs at least 2 users"),
    (["--holdout", "users", "--users", "2", "--evidence-from", "users"], "needs at least 2 training users"),
    (["--users", "1", "--evidence-from", "users"], "needs at least 2 training users"),
    (["--holdout", "users", "--forgetting", "1.5"], "--forgetting must lie in (0, 1]"),
])
def test_unusable_settings_are_refused_in_one_line(args, message, capsys):
    assert cli(["bench", "imu", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_the_benchmark_times_every_sample_and_the_adaptation_shows_in_the_sample_after_the_event():
    """The per-sample wall times (the cost a real-time stream pays) include the adaptation, which
    runs at the sample after its event (lower bounds only: the test sleeps in the adaptation)."""
    import numpy as np

    from benchmarks.imu import _stream, _timing
    from gestures.imu.adaptation import UserAdaptation
    from gestures.imu.simulator import simulate_session
    from tests.imu_helpers import POPULATION, small_model

    test = simulate_session(2, 7, POPULATION)
    adaptation = UserAdaptation(small_model(), min_posterior=0.0)
    original = adaptation.observe

    def slow_observe(*args, **kwargs):
        import time
        time.sleep(0.03)
        original(*args, **kwargs)

    adaptation.observe = slow_observe
    events, times = _stream(adaptation.stream(), test)
    assert len(times) == len(test.samples) + 1 and len(events) > 0
    closing = np.searchsorted(test.timestamps, [e.details["detected_time"] for e in events])
    assert np.all(times[closing + 1] >= 0.03)      # the sample after each event (or the flush)
    t = _timing([e.latency for e in events], [e.details["compute_s"] for e in events], times)
    assert t["sample_compute_ms_max"] >= 30.0 and t["sample_compute_ms_p90"] < t["sample_compute_ms_max"]
