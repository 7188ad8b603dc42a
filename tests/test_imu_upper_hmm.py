import numpy as np
import pytest

from gestures.errors import GestureError, NotFittedError, UnknownCommandError
from gestures.imu.upper_hmm import UpperHMM, confusion_counts, transition_counts


def test_forward_filter_matches_a_hand_computed_example():
    """Two commands, eq. (13)-(14).

    A = [[0.2, 0.8], [0.6, 0.4]], B = [[0.9, 0.1], [0.3, 0.7]], pi = [0.5, 0.5], O = (0, 0).
    t=1: prediction pi A = [0.5*0.2 + 0.5*0.6, 0.5*0.8 + 0.5*0.4] = [0.4, 0.6];
         times b(O=0) = [0.9, 0.3] -> [0.36, 0.18]; normalised [2/3, 1/3].
    t=2: prediction [2/3*0.2 + 1/3*0.6, 2/3*0.8 + 1/3*0.4] = [1/3, 2/3];
         times [0.9, 0.3] -> [0.3, 0.2]; normalised [0.6, 0.4].
    """
    up = UpperHMM(n_commands=2).set_matrices([[0.2, 0.8], [0.6, 0.4]], [[0.9, 0.1], [0.3, 0.7]])
    post = up.filter([0, 0])
    np.testing.assert_allclose(post, [[2 / 3, 1 / 3], [0.6, 0.4]], atol=1e-12)
    assert up.predict([[0, 0]])[0].tolist() == [0, 0]


def test_context_turns_an_impossible_forward_backward_into_a_stop():
    """Commands forward (F), backward (B), stop (S); after F a B needs an S in between.

    A rows F, B, S: [.05 .05 .9], [.05 .05 .9], [.5 .45 .05]; B rows: F [.9 .05 .05],
    B [.05 .8 .15], S [.05 .25 .7]; uniform pi.
    t=1, O=F: pi A = [(.05+.05+.5)/3, (.05+.05+.45)/3, (.9+.9+.05)/3] = [.2, .18333, .61667];
         x [.9, .05, .05] = [.18, .0091667, .0308333] -> / .22 = [.81818, .041667, .140152].
    t=2, O=B: alpha A = [.040909+.002083+.070076, .040909+.002083+.063068, .736364+.0375+.007008]
                      = [.113068, .106061, .780871];
         x [.05, .8, .25] = [.005653, .084848, .195218] -> / .285720 = [.019787, .296964, .683249].
    """
    up = UpperHMM(n_commands=3).set_matrices(
        [[0.05, 0.05, 0.9], [0.05, 0.05, 0.9], [0.5, 0.45, 0.05]],
        [[0.9, 0.05, 0.05], [0.05, 0.8, 0.15], [0.05, 0.25, 0.7]],
    )
    post = up.filter([0, 1])
    np.testing.assert_allclose(post[0], [0.81818, 0.041667, 0.140152], atol=1e-5)
    np.testing.assert_allclose(post[1], [0.019787, 0.296964, 0.683249], atol=1e-5)
    assert up.predict([[0, 1]])[0].tolist() == [0, 2]  # the "backward" is read as a stop


def test_streaming_updates_equal_the_batch_filter():
    up = UpperHMM(n_commands=2).set_matrices([[0.2, 0.8], [0.6, 0.4]], [[0.9, 0.1], [0.3, 0.7]])
    up.reset()
    steps = [up.update(o) for o in (1, 0, 1)]
    np.testing.assert_allclose(steps, up.filter([1, 0, 1]))


def test_fit_takes_transitions_from_context_and_emissions_from_validation():
    context = [[0, 2, 1, 2, 0, 2]]            # interaction sessions: F S B S F S
    truth = [[0, 1, 2, 2]]
    observed = [[0, 2, 2, 1]]                 # validation decisions of the lower layer
    np.testing.assert_array_equal(transition_counts(context, 3), [[0, 0, 2], [0, 0, 1], [1, 1, 0]])
    np.testing.assert_array_equal(confusion_counts(truth, observed, 3), [[1, 0, 0], [0, 0, 1], [0, 1, 1]])
    up = UpperHMM(n_commands=3, smoothing=1.0).fit(observed, truth, context=context)
    np.testing.assert_allclose(up.transmat_[0], [1 / 5, 1 / 5, 3 / 5])
    np.testing.assert_allclose(up.emissionprob_[2], [1 / 5, 2 / 5, 2 / 5])
    np.testing.assert_allclose(up.startprob_, [1 / 3] * 3)
    assert 0.0 <= up.score(observed, truth) <= 1.0


def test_unknown_commands_and_bad_use_are_refused():
    up = UpperHMM(n_commands=3).set_matrices(np.ones((3, 3)), np.ones((3, 3)))
    with pytest.raises(UnknownCommandError, match="unknown command"):
        up.update(3)
    with pytest.raises(UnknownCommandError):
        up.filter([0, -1])
    with pytest.raises(UnknownCommandError):
        up.filter(np.array([0.0, 1.5]))
    with pytest.raises(NotFittedError):
        UpperHMM().update(0)
    with pytest.raises(GestureError, match="non-negative"):
        UpperHMM(n_commands=2).set_matrices(-np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(GestureError, match="length"):
        confusion_counts([[0, 1]], [[0]], 2)


def test_layers_follow_the_scikit_learn_estimator_contract():
    from sklearn.base import clone

    from gestures.imu.lower_hmm import LowerHMMClassifier
    from gestures.imu.spotting import GestureSpotter

    for est in (UpperHMM(n_commands=3, smoothing=0.5), LowerHMMClassifier(n_states=7), GestureSpotter(n_hidden=4)):
        copy = clone(est)
        assert copy.get_params() == est.get_params()
        assert not any(k.endswith("_") for k in vars(copy))  # nothing learned before fit
    up = UpperHMM(n_commands=2)
    assert up.fit([[0, 1]], [[0, 1]]) is up
