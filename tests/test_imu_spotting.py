import numpy as np
import pytest
import torch

from gestures.errors import GestureError, NotFittedError
from gestures.imu.spotting import GestureSegmenter, GestureSpotter, SpotFeatures, SpottingNetwork
from tests.imu_helpers import session, small_model


def test_features_sample_by_sample_equal_the_block_features():
    s = session(0, 0)
    block = SpotFeatures().transform(s.samples[:900])
    sf = SpotFeatures()
    np.testing.assert_allclose(np.array([sf.step(x) for x in s.samples[:900]]), block, atol=1e-10)


def test_the_low_passed_view_lifts_a_weak_slow_wave_above_the_sensor_noise():
    """A weak 1.3 Hz wave (1 m/s², 0.3 rad/s) in the simulator's white noise (0.5 m/s², 0.15 rad/s):
    the raw 0.8 s RMS rises by a third over rest, the 5 Hz low-passed one about threefold."""
    rate, rng = 150.0, np.random.default_rng(0)
    t = np.arange(int(8 * rate)) / rate
    wave = (t > 3.0) & (t < 6.0)
    x = np.zeros((len(t), 6))
    x[:, 2] = 9.81
    x[:, 0] += 1.0 * np.sin(2 * np.pi * 1.3 * t) * wave
    x[:, 4] += 0.3 * np.cos(2 * np.pi * 1.3 * t) * wave
    x[:, :3] += rng.normal(0.0, 0.5, (len(t), 3))
    x[:, 3:] += rng.normal(0.0, 0.15, (len(t), 3))
    F = np.expm1(SpotFeatures(rate).transform(x))
    assert F.shape[1] == SpotFeatures(rate).n_features == 26
    moving, resting = (t > 4.6) & (t < 6.0), (t > 1.0) & (t < 2.9)
    lift = F[moving].mean(axis=0) / F[resting].mean(axis=0)
    raw_rms_08, smooth_rms_08 = slice(20, 22), slice(22, 24)  # (acceleration, angular velocity)
    assert np.all(lift[raw_rms_08] < 1.5)
    assert np.all(lift[smooth_rms_08] > 2.5)


def test_the_network_is_two_log_sigmoid_layers_and_a_hard_limit():
    spotter = small_model().spotter_
    net = spotter.network_
    assert isinstance(net, SpottingNetwork)
    X = SpotFeatures().transform(session(1, 4).samples)[::50]
    with torch.no_grad():
        z = torch.as_tensor((X - spotter.mean_) / spotter.scale_, dtype=torch.float32)
        by_hand = torch.sigmoid(net.output(torch.sigmoid(net.hidden(z)))).squeeze(-1).numpy()
    np.testing.assert_allclose(spotter.predict_proba(X), by_hand, atol=1e-5)
    hard = spotter.predict(X)
    assert set(np.unique(hard)) <= {0, 1}
    np.testing.assert_array_equal(hard, (by_hand >= 0.5).astype(int))
    assert [spotter.predict_frame(x) for x in X] == hard.tolist()


def test_the_spotter_labels_held_out_frames_well():
    s = session(1, 4)  # not in the training sessions
    acc = small_model().spotter_.score(SpotFeatures().transform(s.samples), (s.labels >= 0).astype(int))
    assert acc > 0.9


def test_counters_ignore_isolated_frame_errors():
    seg = GestureSegmenter(start_threshold=3, end_threshold=3, min_length=5)
    labels = [0, 1, 0, 0] + [1] * 10 + [0, 0] + [1] * 8 + [0] * 5 + [1, 1, 0, 0, 0]
    segments = seg.segments(labels)
    # a lone gesture frame does not open a segment; two non-gesture frames do not split one
    assert [(s.start, s.end) for s in segments] == [(4, 24)]
    assert segments[0].detected == 26  # the third non-gesture frame in a row closes it


def test_counters_drop_segments_shorter_than_min_length():
    seg = GestureSegmenter(start_threshold=2, end_threshold=2, min_length=6)
    assert seg.segments([1] * 4 + [0] * 4 + [1] * 7 + [0] * 3) == [seg.segments([0] * 8 + [1] * 7 + [0] * 3)[0]]


def test_a_fragment_is_joined_to_a_segment_that_continues_it_closely():
    """A weak wave: the network drops out at a stroke reversal and cuts the gesture in two."""
    seg = GestureSegmenter(start_threshold=2, end_threshold=2, min_length=6, join_gap=4)
    near = seg.segments([1] * 4 + [0] * 4 + [1] * 7 + [0] * 3)  # fragment 0-4, next opens at 8
    assert [(s.start, s.end) for s in near] == [(0, 15)]
    alone = seg.segments([0] * 8 + [1] * 7 + [0] * 3)
    assert near[0].detected == alone[0].detected  # joining does not delay the event
    far = seg.segments([1] * 4 + [0] * 6 + [1] * 7 + [0] * 3)  # next opens at 10: 6 frames away
    assert [(s.start, s.end) for s in far] == [(10, 17)]
    assert seg.segments([1] * 4 + [0] * 20) == []  # a fragment nothing continues is dropped
    # a segment long enough on its own is never joined to the one after it
    two = seg.segments([1] * 7 + [0] * 3 + [1] * 7 + [0] * 3)
    assert [(s.start, s.end) for s in two] == [(0, 7), (10, 17)]


def test_bad_use_is_refused():
    with pytest.raises(NotFittedError):
        GestureSpotter().predict(np.zeros((2, 22)))
    with pytest.raises(GestureError, match="labels"):
        GestureSpotter(epochs=1).fit(np.zeros((4, 3)), np.array([0, 1, 2, 1]))
    with pytest.raises(GestureError):
        GestureSegmenter(start_threshold=0)
    with pytest.raises(GestureError, match="join_gap"):
        GestureSegmenter(join_gap=-1)
