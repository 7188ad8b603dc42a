"""The simulated data glove: hand kinematics (frames O_ij), eq. (4) features, surgeons."""

import numpy as np
import pytest

from gestures.errors import FeatureCountError, InvalidSampleError
from gestures.glove import FEATURE_NAMES, N_FEATURES, HandMorphology, PostureFrames, glove_features, joint_frames
from gestures.glove.simulator import DIFFICULTY, GESTURES, Surgeon

DEG = np.pi / 180


def rest_angles():
    a = np.zeros((5, 4))
    a[1:, 1:] = np.array([20, 30, 15]) * DEG
    a[0] = np.array([20, 15, 15, 10]) * DEG
    return a


def test_frames_are_rigid_transforms_with_z_along_the_bones():
    hand = HandMorphology()
    T = joint_frames(rest_angles(), hand)
    assert T.shape == (5, 4, 4, 4)
    R = T[..., :3, :3]
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    # O_i(j+1) lies one bone length along z_i(j+1) from O_ij (the bone ends at its frame).
    for f in range(1, 5):
        for j in range(3):
            step = T[f, j + 1, :3, 3] - T[f, j, :3, 3]
            assert np.linalg.norm(step) == pytest.approx(hand.finger_phalanges[f - 1, j])
            assert np.allclose(step / np.linalg.norm(step), T[f, j + 1, :3, 2])


def test_one_posture_at_a_time_gives_the_batch_codes_frames():
    """The scene's single-posture path (PostureFrames) answers what joint_frames answers on the
    same angles, for drawn surgeons' hands and postures over the joints' whole range."""
    rng = np.random.default_rng(7)
    recording = rng.uniform(-100, 100, size=(40, 5, 4)) * DEG
    for k in range(3):
        hand = HandMorphology.scaled(np.random.default_rng(k), 0.15)
        one_at_a_time = PostureFrames(hand)
        batch = joint_frames(recording, hand)
        for t in range(len(recording)):
            assert np.max(np.abs(one_at_a_time(recording[t]) - batch[t])) < 1e-12
    frames = PostureFrames()
    first = frames(rest_angles())
    first[...] = 0.0  # an answer is the caller's own array: changing it changes no later answer
    assert np.max(np.abs(frames(rest_angles()) - joint_frames(rest_angles()))) < 1e-12
    with pytest.raises(ValueError, match="5 x 4"):
        PostureFrames()(np.zeros((4, 4)))


def test_flexion_features_read_back_the_joint_angles():
    a = np.zeros((5, 4))
    a[2, 1:] = np.array([10, 40, 25]) * DEG   # middle finger, no abduction
    a[0, 2:] = np.array([30, 20]) * DEG       # thumb MCP and IP
    f = dict(zip(FEATURE_NAMES, glove_features(joint_frames(a))))
    assert len(f) == N_FEATURES == 22
    assert f["q32"] == pytest.approx(40 * DEG)
    assert f["q33"] == pytest.approx(25 * DEG)
    assert f["q12"] == pytest.approx(30 * DEG)
    assert f["q13"] == pytest.approx(20 * DEG)
    # q31 is the angle between metacarpal and proximal phalanx: 10 deg of MCP flexion.
    assert f["q31"] == pytest.approx(10 * DEG)


def test_fingertip_distance_and_orientation_features():
    T = joint_frames(rest_angles())
    f = glove_features(T)
    tips, z = T[:, 3, :3, 3], T[:, 3, :3, 2]
    for i in range(4):
        assert f[i] == pytest.approx(np.linalg.norm(tips[i + 1] - tips[i]))
        assert f[4 + i] == pytest.approx(np.arccos(np.clip(z[i] @ z[i + 1], -1, 1)))


def test_features_are_vectorised_over_time_and_reject_bad_frames():
    angles = np.repeat(rest_angles()[None], 7, axis=0)
    assert glove_features(joint_frames(angles)).shape == (7, 22)
    frames = joint_frames(angles)
    frames[3, 1, 2, 0, 3] = np.nan
    with pytest.raises(InvalidSampleError):
        glove_features(frames)
    with pytest.raises(FeatureCountError):
        glove_features(np.zeros((5, 3, 4, 4)))


def test_morphology_varies_within_fifteen_percent():
    base = HandMorphology()
    rng = np.random.default_rng(0)
    ratios = np.concatenate([(HandMorphology.scaled(rng, 0.15).finger_phalanges
                              / base.finger_phalanges).ravel() for _ in range(50)])
    assert ratios.min() >= 0.85 and ratios.max() <= 1.15
    assert ratios.max() - ratios.min() > 0.2  # it really varies


def test_surgeon_recording_rate_events_and_determinism():
    rec = Surgeon(4).perform(["grabbing", "scissors", "forceps"], unintended=False)
    assert rec.rate_hz == DIFFICULTY.rate_hz == 75.0
    assert rec.features.shape[1] == 22
    assert [e[0] for e in rec.events] == list(GESTURES)
    durations = [(b - a) / rec.rate_hz for _, a, b in rec.events]
    assert all(0.8 < d < 4.0 for d in durations)
    again = Surgeon(4).perform(["grabbing", "scissors", "forceps"], unintended=False)
    assert np.array_equal(rec.features, again.features)


def test_gestures_move_the_features_the_paper_names():
    """Scissors separate index and middle tips (l2); forceps close thumb and index (l1)."""
    s = Surgeon(11)
    rec = s.perform(["scissors"] * 5 + ["forceps"] * 5)
    span = {g: np.median([np.ptp(rec.features[a:b], axis=0) for n, a, b in rec.events if n == g],
                         axis=0) for g in ("scissors", "forceps")}
    l1, l2 = FEATURE_NAMES.index("l1"), FEATURE_NAMES.index("l2")
    assert span["forceps"][l1] > 0.03 and span["scissors"][l2] > 0.015
    assert span["forceps"][l1] > 2 * span["scissors"][l1]


def test_style_drifts_during_a_session_and_shifts_between_sessions():
    s = Surgeon(2)
    before = {g: v.copy() for g, v in s.style.items()}
    s.perform(["grabbing"] * 20)
    drift = np.mean(np.abs(np.log(s.style["grabbing"] / before["grabbing"])))
    assert 0.0 < drift < 0.2
    mid = s.style["scissors"].copy()
    s.new_session()
    assert not np.allclose(mid, s.style["scissors"])


def test_unintended_movements_and_rest_are_not_gestures():
    s = Surgeon(9)
    rec = s.perform(["grabbing"] * 30, unintended=True)
    names = {e[0] for e in rec.events}
    assert names == {"grabbing", "unintended"}
    rest = s.rest_recording(5.0)
    assert rest.events == [] and len(rest.features) == 375
    # a still hand only shows sensor noise (a few mm, a few degrees)
    sd = rest.features.std(axis=0)
    assert sd[:4].max() < 0.004 and sd[4:].max() < 4 * DEG


def test_prompted_records_label_each_segment_with_the_gesture_asked_for():
    from gestures.glove.training import prompted_records, rest_segmenter

    surgeon = Surgeon(3, DIFFICULTY)
    X, y = prompted_records(surgeon, rest_segmenter(surgeon, 3.0), 2, glitches=False, gestures=("scissors", "forceps"))
    assert y == sorted(y, key=("scissors", "forceps").index) and set(y) == {"scissors", "forceps"}
    assert 3 <= len(X) <= 6 and all(x.shape[1] == N_FEATURES and len(x) > 20 for x in X)
    twin = Surgeon(3, DIFFICULTY)   # the same surgeon records the same segments: one loop, deterministic
    X2, y2 = prompted_records(twin, rest_segmenter(twin, 3.0), 2, glitches=False, gestures=("scissors", "forceps"))
    assert y2 == y and all(np.array_equal(a, b) for a, b in zip(X, X2))
