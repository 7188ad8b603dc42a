"""A protocol's S6 sets the CI groups SARSA learns p for (eq. (18) is the default)."""

from gestures.hals import SarsaWeight, ci_group


def test_ci_groups_other_than_eq_18_are_used_as_given():
    groups = ((0.0, 0.6), (0.6, 1.0))
    assert [ci_group(v, groups) for v in (0.0, 0.59, 0.6, 1.0)] == [0, 0, 1, 1]
    policy = SarsaWeight(weights=(0.25, 0.5), ci_groups=groups, random_state=0)
    assert policy.q_.shape == (2, 2)
    policy.choose(0.7, "wave")
    assert policy.history_[-1][1] == 1            # the record's group under the protocol's S6
