import numpy as np
import pytest

from scenes.robots.pioneer import PIONEER_3DX
from skills.errors import ConfigurationError
from skills.velocity import plan_velocity

LIMITS = PIONEER_3DX.limits


def test_a_profile_reaches_its_target_within_the_acceleration_and_jerk_limits():
    prof = plan_velocity([0.3, 0.0], [0.2, 0.0], [-0.25, 0.6], LIMITS)
    ts = np.linspace(0.0, prof.duration, 400)
    vel = np.array([prof.at(t)[1] for t in ts])
    acc = np.array([prof.at(t)[2] for t in ts])
    np.testing.assert_allclose(vel[-1], [-0.25, 0.6], atol=1e-9)
    assert np.all(np.abs(acc) <= LIMITS.max_acceleration + 1e-9)
    jerk = np.diff(acc, axis=0) / np.diff(ts)[:, None]
    assert np.all(np.abs(jerk) <= LIMITS.max_jerk * 1.01)
    # after its end the profile holds the target velocity
    later = prof.at(prof.duration + 2.0)
    np.testing.assert_allclose(later[1], [-0.25, 0.6])
    np.testing.assert_allclose(later[0], prof.travelled + 2.0 * np.array([-0.25, 0.6]))


def test_the_braking_distance_is_the_integral_of_the_stopping_profile():
    prof = plan_velocity([0.4, 0.0], [0.0, 0.0], [0.0, 0.0], LIMITS)
    ts = np.linspace(0.0, prof.duration, 2001)
    v = np.array([prof.at(t)[1][0] for t in ts])
    assert prof.travelled[0] == pytest.approx(np.trapezoid(v, ts), rel=1e-4)
    # slower than a constant-deceleration stop at the acceleration limit would be
    assert prof.travelled[0] > 0.4 ** 2 / (2 * LIMITS.max_linear_acceleration)


def test_targets_beyond_the_speed_limits_are_refused():
    with pytest.raises(ConfigurationError, match="speed limits"):
        plan_velocity([0, 0], [0, 0], [1.5, 0.0], LIMITS)
    with pytest.raises(ConfigurationError, match="two finite numbers"):
        plan_velocity([0, 0], [0, 0], [np.nan, 0.0], LIMITS)
