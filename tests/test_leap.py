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


def _plain_nearest(model, X):
    """The 1-NN answer from every distance: argmin over the per-class nearest distances."""
    d = model.class_distances(model._checked(X))
    k = np.argmin(d, axis=1)
    return model.classes_[k], d[np.arange(len(k)), k]


@pytest.mark.parametrize("search", [True, False])
@pytest.mark.parametrize("window", [None, 0.1, 0.3])
def test_nd_dtw_predicts_exactly_what_the_full_distance_matrix_gives(window, search, monkeypatch):
    import gestures.leap.ndtw as ndtw

    monkeypatch.setattr(ndtw, "SEARCH_CELLS", 0 if search else 10 ** 12)   # bounds search, or the matrix
    rng = np.random.default_rng(3)
    X = [np.cumsum(rng.normal(0.3 * (i % 3), 1.0, size=(int(rng.integers(20, 45)), 2)), axis=0) for i in range(30)]
    y = [str(i % 3) for i in range(30)]
    X += [X[0].copy(), X[1].copy()]   # the same series under another class: a tie the first class wins
    y += ["2", "0"]
    m = NDDTWRecogniser(window=window).fit(X, y)
    queries = [x + rng.normal(0.0, 0.5, x.shape) for x in X[:12]] + X[:3]
    labels, _ = _plain_nearest(m, queries)
    assert list(m.predict(queries)) == list(labels)
    k, d = m._nearest(m._prepare(m._checked(queries)))
    np.testing.assert_array_equal(d, _plain_nearest(m, queries)[1])


def test_nd_dtw_null_rejection_uses_the_exact_nearest_distance_of_the_search(monkeypatch):
    import gestures.leap.ndtw as ndtw

    monkeypatch.setattr(ndtw, "SEARCH_CELLS", 0)
    rng = np.random.default_rng(4)
    X = [np.sin(np.linspace(0, f, 40))[:, None] + rng.normal(0, 0.05, (40, 1)) for f in (3, 3, 3, 6, 6, 6)]
    m = NDDTWRecogniser(null_rejection=True, null_label="none").fit(X, list("aaabbb"))
    far = [np.full((40, 1), 5.0)]
    assert list(m.predict(X[:1] + far)) == ["a", "none"]
    labels, d = _plain_nearest(m, far)
    assert d[0] > m.thresholds_[list(m.classes_).index(labels[0])]
