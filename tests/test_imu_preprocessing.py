import numpy as np
import pytest

from gestures.errors import GestureError
from gestures.imu.preprocessing import FeatureExtractor, LowPass, MovingMean, fundamental_frequency, stroke_duration

RATE = 150.0


def _sine(freq, seconds=4.0, channels=6):
    t = np.arange(int(seconds * RATE)) / RATE
    return np.tile(np.sin(2 * np.pi * freq * t)[:, None], (1, channels))


def test_low_pass_keeps_slow_waves_and_removes_fast_noise():
    slow = LowPass(RATE).transform(_sine(1.0))
    fast = LowPass(RATE).transform(_sine(20.0))
    assert np.abs(slow[300:]).max() > 0.95
    assert np.abs(fast[300:]).max() < 0.02


def test_low_pass_sample_by_sample_equals_the_block_filter():
    x = np.random.default_rng(0).normal(size=(400, 6))
    block = LowPass(RATE).transform(x)
    lp = LowPass(RATE)
    steps = np.array([lp.step(s) for s in x])
    np.testing.assert_allclose(steps, block, atol=1e-12)
    # and a block split in two continues where the first part left off
    lp2 = LowPass(RATE)
    np.testing.assert_allclose(np.vstack([lp2.transform(x[:123]), lp2.transform(x[123:])]), block, atol=1e-12)


def test_a_signal_at_rest_gives_no_start_up_transient():
    x = np.tile([0.1, 0.2, 9.81, 0.0, 0.0, 0.01], (200, 1))
    np.testing.assert_allclose(LowPass(RATE).transform(x), x, atol=1e-9)


def test_moving_mean_is_the_mean_of_the_last_100_ms():
    mm = MovingMean(15, channels=3)
    x = np.arange(60, dtype=float)[:, None] * np.ones((1, 3))
    out = mm.transform(x)
    np.testing.assert_allclose(out[30], x[16:31].mean(axis=0))
    mm2 = MovingMean(15, channels=3)
    np.testing.assert_allclose(np.array([mm2.step(r) for r in x]), out)


def test_the_deviation_vector_removes_the_dc_part_of_acceleration():
    x = np.tile([0.3, -0.2, 9.81, 0.0, 0.0, 0.0], (300, 1))
    V = FeatureExtractor(RATE).transform(x)
    assert V.shape == (300, 9)
    np.testing.assert_allclose(V[:, 6:9], 0.0, atol=1e-9)
    np.testing.assert_allclose(V[:, 2], 9.81, atol=1e-9)


def test_features_sample_by_sample_equal_the_block_features():
    x = np.random.default_rng(1).normal(size=(300, 6))
    fe = FeatureExtractor(RATE)
    np.testing.assert_allclose(np.array([fe.step(s) for s in x]), FeatureExtractor(RATE).transform(x), atol=1e-12)


def test_fundamental_frequency_of_a_wave():
    t = np.arange(450) / RATE
    d = np.stack([0.1 * np.sin(2 * np.pi * 1.6 * t), np.sin(2 * np.pi * 1.6 * t + 0.3), 0.05 * np.cos(2 * np.pi * 3.0 * t)], axis=1)
    assert fundamental_frequency(d, RATE) == pytest.approx(1.6, abs=1.0 / 3.0)
    assert stroke_duration(d, RATE) == pytest.approx(1 / 1.6, rel=0.15)


def test_bad_input_is_refused():
    with pytest.raises(GestureError, match="shape"):
        LowPass(RATE).transform(np.zeros((10, 5)))
    with pytest.raises(GestureError, match="NaN"):
        FeatureExtractor(RATE).transform(np.full((10, 6), np.nan))
    with pytest.raises(GestureError, match="Nyquist"):
        LowPass(8.0)
    with pytest.raises(GestureError):
        fundamental_frequency(np.zeros((3, 3)), RATE)
