"""Seed 002 pieces: the Leap-like tracker, hand-frame features, ANBC and N-D DTW rejection."""

from __future__ import annotations

import numpy as np
import pytest

from gestures.errors import UnknownGestureError
from gestures.leap import ANBCRecogniser, NDDTWRecogniser
from gestures.leap.features import gesture_features, posture_features
from gestures.leap.simulator import N_CHANNELS, POSTURES, simulate_gesture, simulate_posture


def _turned(frames, angle=0.8, scale=1.2, shift=(30.0, -20.0, 50.0)):
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    out = frames.copy()
    out[:, 0:3] = scale * frames[:, 0:3] @ R.T + shift
    out[:, 3:6] = frames[:, 3:6] @ R.T
    out[:, 6:9] = frames[:, 6:9] @ R.T
    out[:, 9:] = (scale * frames[:, 9:].reshape(-1, 21, 3) @ R.T + shift).reshape(len(frames), -1)
    return out


def test_tracker_frames_hold_palm_pose_and_21_joints_and_lose_some_frames():
    rec = simulate_posture("5", 0, 0)
    assert rec.frames.shape[1] == N_CHANNELS == 9 + 21 * 3
    assert np.allclose(np.linalg.norm(rec.frames[:, 3:6], axis=1), 1.0)
    g = simulate_gesture("swipe_left", 1, 0)
    gaps = np.diff(g.times)
    assert gaps.min() > 0 and np.all(np.isclose(gaps / gaps.min(), np.round(gaps / gaps.min())))
    assert np.array_equal(simulate_posture("L", 2, 1, seed=3).frames, simulate_posture("L", 2, 1, seed=3).frames)
    with pytest.raises(UnknownGestureError):
        simulate_posture("Z", 0, 0)


def test_posture_features_do_not_depend_on_hand_size_position_or_orientation():
    frames = simulate_posture("7", 3, 0).frames
    assert np.allclose(posture_features(frames), posture_features(_turned(frames)), atol=1e-9)
    assert np.allclose(gesture_features(frames)[:, 3:], gesture_features(_turned(frames))[:, 3:], atol=1e-9)


def test_postures_differ_in_their_features():
    a = np.median(posture_features(simulate_posture("fist", 0, 0).frames), axis=0)
    b = np.median(posture_features(simulate_posture("5", 0, 0).frames), axis=0)
    tip_to_palm = slice(15, 20)
    assert np.all(a[tip_to_palm] < b[tip_to_palm])  # closed fingertips lie near the palm
    assert len(POSTURES) >= 15


def _blobs():
    rng = np.random.default_rng(0)
    X = [rng.normal(m, 0.3, size=(10, 2)) for m in (0.0, 3.0) for _ in range(15)]
    return X, ["a"] * 15 + ["b"] * 15


def test_anbc_rejects_what_no_class_explains_with_per_class_thresholds():
    X, y = _blobs()
    m = ANBCRecogniser(null_rejection=True, null_rejection_coeff=3.0, null_label="none").fit(X, y)
    assert m.thresholds_.shape == (2,)
    assert list(m.predict([np.full((10, 2), 0.05), np.full((10, 2), 2.95)])) == ["a", "b"]
    assert list(m.predict([np.full((10, 2), 20.0)])) == ["none"]
    m.set_params(null_rejection=False)
    assert m.predict([np.full((10, 2), 20.0)])[0] in ("a", "b")


def test_nd_dtw_matches_a_warped_repetition_and_rejects_a_stranger():
    t = np.linspace(0, 1, 40)
    up = np.stack([t, t ** 2], axis=1)
    down = up[::-1].copy()
    rng = np.random.default_rng(2)
    X = [g + rng.normal(0, 0.02, g.shape) for g in (up, down) for _ in range(6)]
    y = ["up"] * 6 + ["down"] * 6
    for templates in ("all", "medoid"):
        m = NDDTWRecogniser(templates=templates, null_rejection=True, null_label=None).fit(X, y)
        slow_up = np.stack([np.linspace(0, 1, 70), np.linspace(0, 1, 70) ** 2], axis=1)  # same path, slower
        assert list(m.predict([slow_up])) == ["up"]
        assert list(m.predict([np.full((40, 2), 5.0)])) == [None]
