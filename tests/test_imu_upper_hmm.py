import numpy as np
import pytest

from gestures.errors import GestureError, NotFittedError, UnknownCommandError
from gestures.imu.upper_hmm import CommandFilter, UpperHMM, confusion_counts, transition_counts


def test_forward_filter_matches_a_hand_computed_example():  # the paper's hard decisions
    """Two commands, eq. (13)-(14).

    A = [[0.2, 0.8], [0.6, 0.4]], B = [[0.9, 0.1], [0.3, 0.7]], pi = [0.5, 0.5], O = (0, 0).
    t=1: prediction pi A = [0.5*0.2 + 0.5*0.6, 0.5*0.8 + 0.5*0.4] = [0.4, 0.6];
         times b(O=0) = [0.9, 0.3] -> [0.36, 0.18]; normalised [2/3, 1/3].
    t=2: prediction [2/3*0.2 + 1/3*0.6, 2/3*0.8 + 1/3*0.4] = [1/3, 2/3];
         times [0.9, 0.3] -> [0.3, 0.2]; normalised [0.6, 0.4].
    """
    up = UpperHMM(n_commands=2, evidence="decision").set_matrices([[0.2, 0.8], [0.6, 0.4]], [[0.9, 0.1], [0.3, 0.7]])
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
    up = UpperHMM(n_commands=3, evidence="decision").set_matrices(
        [[0.05, 0.05, 0.9], [0.05, 0.05, 0.9], [0.5, 0.45, 0.05]],
        [[0.9, 0.05, 0.05], [0.05, 0.8, 0.15], [0.05, 0.25, 0.7]],
    )
    post = up.filter([0, 1])
    np.testing.assert_allclose(post[0], [0.81818, 0.041667, 0.140152], atol=1e-5)
    np.testing.assert_allclose(post[1], [0.019787, 0.296964, 0.683249], atol=1e-5)
    assert up.predict([[0, 1]])[0].tolist() == [0, 2]  # the "backward" is read as a stop


def test_soft_evidence_filter_matches_a_hand_computed_example():
    """Same A, B and pi; soft evidence with tau = 1, eps = 0.5.

    O_1: decision 1, per-frame log-likelihoods s = (ln 3, 0).
    softmax(tau s) = [3/4, 1/4]; column 1 of B normalised: [0.1, 0.7] / 0.8 = [1/8, 7/8];
    b = 0.5 [3/4, 1/4] + 0.5 [1/8, 7/8] = [7/16, 9/16].
    prediction pi A = [0.4, 0.6]; times b = [0.175, 0.3375]; normalised [14/41, 27/41].
    """
    up = UpperHMM(n_commands=2, evidence="soft").set_matrices([[0.2, 0.8], [0.6, 0.4]], [[0.9, 0.1], [0.3, 0.7]])
    up.set_calibration(temperature=1.0, mix=0.5)
    np.testing.assert_allclose(up.observation_likelihood(1, [np.log(3.0), 0.0]), [7 / 16, 9 / 16], atol=1e-12)
    np.testing.assert_allclose(up.filter([1], [[np.log(3.0), 0.0]]), [[14 / 41, 27 / 41]], atol=1e-12)
    # with eps = 1 the soft filter is the paper's: [0.1, 0.7] / 0.8 against [0.4, 0.6] -> [4/46, 42/46]
    up.set_calibration(temperature=1.0, mix=1.0)
    np.testing.assert_allclose(up.filter([1], [[5.0, -5.0]]), [[4 / 46, 42 / 46]], atol=1e-12)


def test_soft_evidence_keeps_a_sure_repeat_and_lets_context_settle_a_near_tie():
    """F, B, S as above: stop, forward, forward.  After a sure forward, another forward is
    unlikely (A[F, F] = .05).

    Hard decisions turn the second forward into a stop; soft evidence keeps a forward the lower
    HMMs are sure of (log-likelihood margin 5 nats) and follows the context only when they
    hesitate (margin 0.2 nats).
    """
    A = [[0.05, 0.05, 0.9], [0.05, 0.05, 0.9], [0.5, 0.45, 0.05]]
    B = [[0.9, 0.05, 0.05], [0.05, 0.8, 0.15], [0.15, 0.05, 0.8]]  # a stop is read as forward 15 %
    hard = UpperHMM(n_commands=3, evidence="decision").set_matrices(A, B)
    assert hard.predict([[2, 0, 0]])[0].tolist() == [2, 0, 2]
    soft = UpperHMM(n_commands=3, evidence="soft").set_matrices(A, B).set_calibration(1.0, 0.05)
    stop, sure, unsure = [-5.0, -8.0, 0.0], [0.0, -8.0, -5.0], [0.0, -8.0, -0.2]
    assert soft.predict([[2, 0, 0]], scores=[[stop, sure, sure]])[0].tolist() == [2, 0, 0]
    assert soft.predict([[2, 0, 0]], scores=[[stop, sure, unsure]])[0].tolist() == [2, 0, 2]


def test_soft_evidence_calibration_is_fitted_by_maximum_likelihood():
    """Held-out segments where the lower layer's margin predicts how often it is right."""
    rng = np.random.default_rng(0)
    truth = rng.integers(0, 3, size=300)
    scores = rng.normal(0.0, 1.0, size=(300, 3))
    scores[np.arange(300), truth] += 1.5            # informative but noisy scores
    decisions = np.argmax(scores, axis=1)
    up = UpperHMM(n_commands=3, evidence="soft").fit([decisions], [truth], context=[truth], scores=[scores])
    assert up.temperature_ > 0 and 0.0 <= up.mix_ <= 1.0

    def log_lik(tau, eps):
        b = np.array([UpperHMM._mix(s[None], up._decision_posterior([o]), tau, eps)[0] for s, o in zip(scores, decisions)])
        return np.log(b[np.arange(300), truth]).sum()

    best = log_lik(up.temperature_, up.mix_)
    for tau, eps in ((1.0, 1.0), (1.0, 0.0), (up.temperature_ * 2, up.mix_), (up.temperature_ / 2, up.mix_)):
        assert best >= log_lik(tau, eps) - 1e-6
    # the true generator: softmax(1.5 * 1 ... ) is neither the paper's eps = 1 nor over-confident
    assert best > log_lik(1.0, 1.0) + 10


def test_held_out_evidence_without_an_error_keeps_the_calibration_finite():
    """Every held-out decision right: the likelihood alone rises without end as tau -> inf and
    eps -> 0 (a fit once ran off to tau ~ 3e18); the priors stop it at a finite, modest value."""
    rng = np.random.default_rng(3)
    truth = rng.integers(0, 3, size=200)
    scores = rng.normal(0.0, 0.3, size=(200, 3))
    scores[np.arange(200), truth] += 1.0            # the true command always scores best
    decisions = np.argmax(scores, axis=1)
    assert np.all(decisions == truth)
    up = UpperHMM(n_commands=3).fit([decisions], [truth], context=[truth], scores=[scores])
    assert 1.0 < up.temperature_ < 200.0
    assert 0.005 < up.mix_ < 0.2
    with pytest.raises(GestureError, match="prior"):
        UpperHMM(n_commands=3, mix_prior=(0.5, 8.0)).fit([decisions], [truth], scores=[scores])


def test_a_refused_refit_leaves_the_fitted_model_as_it_was():
    rng = np.random.default_rng(4)
    truth = rng.integers(0, 3, size=60)
    scores = rng.normal(0.0, 1.0, size=(60, 3))
    decisions = np.argmax(scores, axis=1)
    up = UpperHMM(n_commands=3).fit([decisions], [truth], scores=[scores])
    before = (up.transmat_.copy(), up.emissionprob_.copy(), up.temperature_, up.mix_)
    up.mix_prior = (0.5, 8.0)
    with pytest.raises(GestureError, match="prior"):
        up.fit([truth], [truth], scores=[scores])
    up.mix_prior = (2.0, 8.0)
    with pytest.raises(GestureError, match="score sequence"):
        up.fit([truth], [truth], scores=[scores[:10]])
    np.testing.assert_array_equal(up.transmat_, before[0])
    np.testing.assert_array_equal(up.emissionprob_, before[1])
    assert (up.temperature_, up.mix_) == before[2:]


def test_streaming_updates_equal_the_batch_filter_and_the_belief_lives_in_the_stream():
    up = UpperHMM(n_commands=2, evidence="decision").set_matrices([[0.2, 0.8], [0.6, 0.4]], [[0.9, 0.1], [0.3, 0.7]])
    stream = CommandFilter(up)
    steps = [stream.update(o) for o in (1, 0, 1)]
    np.testing.assert_allclose(steps, up.filter([1, 0, 1]))
    assert not hasattr(up, "alpha_")                # the model holds no filter state
    other = CommandFilter(up)                       # a second stream starts from pi
    np.testing.assert_allclose(other.belief, up.startprob_)
    stream.reset()
    np.testing.assert_allclose(stream.belief, up.startprob_)
    soft = UpperHMM(n_commands=2).set_matrices([[0.2, 0.8], [0.6, 0.4]], [[0.9, 0.1], [0.3, 0.7]]).set_calibration(0.7, 0.2)
    sc = [[0.0, -1.0], [-2.0, 0.0], [0.5, 0.0]]
    stream = CommandFilter(soft)
    steps = [stream.update(o, s) for o, s in zip((0, 1, 0), sc)]
    np.testing.assert_allclose(steps, soft.filter([0, 1, 0], sc))


def test_fit_takes_transitions_from_context_and_emissions_from_validation():
    context = [[0, 2, 1, 2, 0, 2]]            # interaction sessions: F S B S F S
    truth = [[0, 1, 2, 2]]
    observed = [[0, 2, 2, 1]]                 # validation decisions of the lower layer
    np.testing.assert_array_equal(transition_counts(context, 3), [[0, 0, 2], [0, 0, 1], [1, 1, 0]])
    np.testing.assert_array_equal(confusion_counts(truth, observed, 3), [[1, 0, 0], [0, 0, 1], [0, 1, 1]])
    up = UpperHMM(n_commands=3, smoothing=1.0, evidence="decision").fit(observed, truth, context=context)
    np.testing.assert_allclose(up.transmat_[0], [1 / 5, 1 / 5, 3 / 5])
    np.testing.assert_allclose(up.emissionprob_[2], [1 / 5, 2 / 5, 2 / 5])
    np.testing.assert_allclose(up.startprob_, [1 / 3] * 3)
    assert 0.0 <= up.score(observed, truth) <= 1.0


def test_unknown_commands_and_bad_use_are_refused():
    up = UpperHMM(n_commands=3, evidence="decision").set_matrices(np.ones((3, 3)), np.ones((3, 3)))
    with pytest.raises(UnknownCommandError, match="unknown command"):
        CommandFilter(up).update(3)
    with pytest.raises(UnknownCommandError):
        up.filter([0, -1])
    with pytest.raises(UnknownCommandError):
        up.filter(np.array([0.0, 1.5]))
    with pytest.raises(NotFittedError):
        CommandFilter(UpperHMM())
    with pytest.raises(GestureError, match="non-negative"):
        UpperHMM(n_commands=2).set_matrices(-np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(GestureError, match="length"):
        confusion_counts([[0, 1]], [[0]], 2)
    soft = CommandFilter(UpperHMM(n_commands=3).set_matrices(np.ones((3, 3)), np.ones((3, 3))))
    with pytest.raises(GestureError, match="scores"):
        soft.update(0)                                  # soft evidence without the scores
    with pytest.raises(GestureError, match="NaN"):
        soft.update(0, [0.0, np.nan, 0.0])
    with pytest.raises(GestureError, match="array"):
        soft.update(0, [0.0, 1.0])
    with pytest.raises(GestureError, match="temperature"):
        soft.hmm.set_calibration(0.0, 0.5)
    with pytest.raises(GestureError, match="evidence"):
        UpperHMM(evidence="votes").fit([[0]], [[0]])
    with pytest.raises(GestureError, match="scores"):
        UpperHMM(n_commands=2).fit([[0, 1]], [[0, 1]])  # soft fit needs the held-out scores


def test_layers_follow_the_scikit_learn_estimator_contract():
    from sklearn.base import clone

    from gestures.imu.lower_hmm import LowerHMMClassifier
    from gestures.imu.spotting import GestureSpotter

    for est in (UpperHMM(n_commands=3, smoothing=0.5), LowerHMMClassifier(n_states=7), GestureSpotter(n_hidden=4)):
        copy = clone(est)
        assert copy.get_params() == est.get_params()
        assert not any(k.endswith("_") for k in vars(copy))  # nothing learned before fit
    up = UpperHMM(n_commands=2)
    assert up.fit([[0, 1]], [[0, 1]], scores=[[[0.0, -1.0], [-1.0, 0.0]]]) is up
