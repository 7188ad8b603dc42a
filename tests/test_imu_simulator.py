import numpy as np
import pytest

from gestures.errors import GestureError, UnknownCommandError
from gestures.imu.preprocessing import FeatureExtractor, fundamental_frequency
from gestures.imu.simulator import COMMANDS, DIFFICULTY, NON_GESTURE, command_index, make_user, simulate_session


def test_a_session_holds_twenty_gestures_with_matching_ground_truth():
    s = simulate_session(0, 0)
    assert len(s.segments) == DIFFICULTY.gestures_per_session == 20
    assert s.samples.shape == (len(s.timestamps), 6)
    np.testing.assert_allclose(np.diff(s.timestamps), 1.0 / 150.0)
    for seg in s.segments:
        assert np.all(s.labels[seg.start:seg.end] == seg.command)
    gesture_frames = sum(seg.end - seg.start for seg in s.segments)
    assert np.sum(s.labels != NON_GESTURE) == gesture_frames


def test_rests_last_about_two_seconds():
    s = simulate_session(1, 3)
    gaps = [(b.start - a.end) / 150.0 for a, b in zip(s.segments, s.segments[1:])]
    assert min(gaps) >= DIFFICULTY.rest_s[0] - 1e-9 and max(gaps) <= DIFFICULTY.rest_s[1] + 1e-9
    assert 1.7 < np.mean(gaps) < 2.3


def test_sessions_are_deterministic_and_users_differ():
    a, b = simulate_session(2, 5), simulate_session(2, 5)
    np.testing.assert_array_equal(a.samples, b.samples)
    u0, u1 = make_user(0), make_user(1)
    assert u0.frequency_hz != u1.frequency_hz and u0.amplitude_m != u1.amplitude_m
    assert not np.allclose(u0.mount.as_rotvec(), u1.mount.as_rotvec())


def test_the_resting_sensor_measures_gravity():
    s = simulate_session(0, 1)
    rest = s.samples[: s.segments[0].start]
    assert abs(np.linalg.norm(rest[:, :3].mean(axis=0)) - 9.81) < 0.5


def test_waves_move_along_their_own_axis():
    s = simulate_session(0, 0, commands=["forward", "backward", "stop"])
    V = FeatureExtractor().transform(s.samples)
    energy = [np.var(V[g.start:g.end, 6:9], axis=0) for g in s.segments]
    # user 0's strap is misaligned by less than 35 degrees: the dominant axis is still x, y, z
    assert [int(np.argmax(e)) for e in energy] == [0, 1, 2]


def test_turn_left_and_turn_right_swing_in_opposite_senses():
    s = simulate_session(1, 0, commands=["turn_left", "turn_right"])
    V = FeatureExtractor().transform(s.samples)
    senses = []
    for g in s.segments:
        d = V[g.start:g.end, 6:9]
        d = d - d.mean(axis=0)
        # the swing lies in the sensor's y-z plane (roughly): the signed area of the path
        senses.append(np.sign(np.sum(d[:-1, 1] * d[1:, 2] - d[1:, 1] * d[:-1, 2])))
    assert senses[0] == -senses[1]


def test_the_fft_finds_each_gestures_waving_frequency():
    s = simulate_session(0, 2)
    V = FeatureExtractor().transform(s.samples)
    errors = [abs(fundamental_frequency(V[g.start:g.end, 6:9], 150.0) - f) / f
              for g, f in zip(s.segments, s.frequencies_hz)]
    assert np.median(errors) < 0.1


def test_unknown_commands_are_refused():
    with pytest.raises(UnknownCommandError, match="unknown command 'jump'"):
        simulate_session(0, 0, commands=["forward", "jump"])
    with pytest.raises(UnknownCommandError):
        command_index(5)
    assert command_index("turn_right") == COMMANDS.index("turn_right")
    with pytest.raises(GestureError):
        make_user(-1)
