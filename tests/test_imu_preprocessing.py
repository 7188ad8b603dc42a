import numpy as np
import pytest

from gestures.errors import GestureError
from scipy.spatial.transform import Rotation

from gestures.imu.preprocessing import (FeatureExtractor, LowPass, MovingMean, align_to_vertical, fundamental_frequency,
                                        stroke_duration)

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
    V = FeatureExtractor(RATE, frame="sensor").transform(x)
    assert V.shape == (300, 9)
    np.testing.assert_allclose(V[:, 6:9], 0.0, atol=1e-9)
    np.testing.assert_allclose(V[:, 2], 9.81, atol=1e-9)
    G = FeatureExtractor(RATE).transform(x)  # the gravity frame: the resting force is vertical
    np.testing.assert_allclose(G[:, 6:9], 0.0, atol=1e-9)
    np.testing.assert_allclose(G[:, :3], np.tile([0.0, 0.0, np.linalg.norm([0.3, -0.2, 9.81])], (300, 1)), atol=1e-9)


def test_align_to_vertical_turns_gravity_onto_z_by_a_proper_rotation():
    g = np.array([[0.3, -0.2, 9.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    R = align_to_vertical(g)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, g), np.linalg.norm(g, axis=1)[:, None] * [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R[3], np.eye(3), atol=1e-12)  # already vertical: nothing turns


def _wave_seen_by(mount: Rotation, seconds: float = 6.0) -> np.ndarray:
    """A front-back wave (1.5 Hz, 0.1 m) after 2 s of rest, as a sensor strapped on with ``mount`` reports it."""
    t = np.arange(int(seconds * RATE)) / RATE
    moving = t > 2.0
    acc = np.zeros((len(t), 3))
    acc[:, 0] = -0.1 * (2 * np.pi * 1.5) ** 2 * np.sin(2 * np.pi * 1.5 * t) * moving
    acc[:, 2] = 9.81
    gyro = np.zeros((len(t), 3))
    gyro[:, 1] = 0.8 * np.cos(2 * np.pi * 1.5 * t) * moving
    return np.hstack([mount.inv().apply(acc), mount.inv().apply(gyro)])


def test_the_gravity_frame_undoes_how_the_strap_is_tilted():
    """A strap tilted 30° about a horizontal axis: in the sensor frame the front-back wave has a
    large vertical part; in the gravity frame it is nearly the straight strap's wave."""
    tilt = Rotation.from_rotvec(np.deg2rad(30.0) * np.array([0.6, 0.8, 0.0]))
    straight = FeatureExtractor(RATE).transform(_wave_seen_by(Rotation.identity()))
    tilted = FeatureExtractor(RATE).transform(_wave_seen_by(tilt))
    raw = FeatureExtractor(RATE, frame="sensor").transform(_wave_seen_by(tilt))
    wave = slice(int(3 * RATE), None)
    dev_z = lambda V: np.abs(V[wave, 8]).max() / np.abs(V[wave, 6:9]).max()  # noqa: E731
    assert dev_z(raw) > 0.25                       # the tilted sensor sees the wave half vertical
    assert dev_z(tilted) < 0.12 and dev_z(straight) < 0.12  # the posture filter ripples a little
    np.testing.assert_allclose(tilted[wave], straight[wave], atol=0.15 * np.abs(straight[wave]).max())


def test_features_sample_by_sample_equal_the_block_features():
    x = np.random.default_rng(1).normal(size=(300, 6))
    x[:, 2] += 9.81
    for frame in ("gravity", "sensor"):
        fe = FeatureExtractor(RATE, frame)
        np.testing.assert_allclose(np.array([fe.step(s) for s in x]), FeatureExtractor(RATE, frame).transform(x), atol=1e-12)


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
    with pytest.raises(GestureError, match="frame"):
        FeatureExtractor(RATE, frame="world")
    with pytest.raises(GestureError, match="Nyquist"):
        LowPass(8.0)
    with pytest.raises(GestureError):
        fundamental_frequency(np.zeros((3, 3)), RATE)
