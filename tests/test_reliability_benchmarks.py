"""bench imu-false-alarms and bench fuzz refuse settings they cannot run with, in one line,
before they stream or fuzz anything."""

import pytest

from therblig.cli import main as cli


@pytest.mark.parametrize("argv, message", [
    (["bench", "imu-false-alarms", "--kinds", "idle,dance"], "unknown kind(s) dance"),
    (["bench", "imu-false-alarms", "--kinds", "idle,idle"], "named twice"),
    (["bench", "imu-false-alarms", "--minutes", "nan"], "NaN and infinity are refused"),
    (["bench", "imu-false-alarms", "--minutes", "601"], "more than the 600"),
    (["bench", "imu-false-alarms", "--model", "/nonexistent/imu.npz"], "--model"),
    (["bench", "fuzz", "--minutes", "0"], "--minutes"),
    (["bench", "fuzz", "--flips", "-3"], "--flips"),
])
def test_unusable_settings_are_refused_in_one_line(argv, message, capsys):
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("therblig: error:")
