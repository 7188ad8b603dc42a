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
