import numpy as np
import pytest

from gestures.errors import GestureError
from gestures.imu.recogniser import recognise_session, train_recogniser
from tests.imu_helpers import session, small_model


def test_upper_layer_learns_from_validation_and_out_of_fold_evidence():
    model = small_model()  # 2 users x sessions 0-1 training, session 2 validation
    info = model.info_
    assert info["cv_folds"] == 2  # one fold per training session index
    # 2 validation + 4 out-of-fold training sessions of 20 gestures, less the few the spotter missed
    assert 110 <= info["held_out_gestures"] <= 120
    up = model.upper_
    assert up.evidence == "soft" and up.temperature_ > 0.0 and 0.0 <= up.mix_ <= 1.0
    np.testing.assert_allclose(up.emissionprob_.sum(axis=1), 1.0)
    # the context matrix knows that a command is rarely repeated
    assert np.all(np.diag(up.transmat_) < 0.25)


def test_segment_decisions_carry_the_lower_layers_scores():
    model = small_model()
    dec = recognise_session(model, session(1, 4).samples)
    for d in dec:
        assert d.score.shape == (5,) and np.all(np.isfinite(d.score))
        assert int(np.argmax(d.posterior)) == d.upper
    # the majority decision is almost always the best-scoring gesture as well
    assert np.mean([int(np.argmax(d.score)) == d.lower for d in dec]) > 0.9


def test_one_fold_is_refused():
    with pytest.raises(GestureError, match="cv_folds"):
        train_recogniser([session(0, 0)], [session(0, 2)], cv_folds=1)


def test_leave_one_user_out_evidence_decodes_every_session_of_each_user_with_the_others_hmms():
    from gestures.imu.lower_hmm import LowerHMMClassifier
    from gestures.imu.spotting import GestureSpotter

    train = [session(u, 0) for u in range(2)]
    val = [session(u, 2) for u in range(2)]
    model = train_recogniser(train, val, spotter=GestureSpotter(epochs=150, max_restarts=1),
                             lower=LowerHMMClassifier(n_iter=5, n_restarts=1), cv_by="user")
    assert model.info_["cv_by"] == "user" and model.info_["cv_folds"] == 2  # one fold per user
    # both users' training and validation sessions (4 x 20 gestures), less the few the spotter missed
    assert 70 <= model.info_["held_out_gestures"] <= 80
    assert model.upper_.temperature_ > 0.0 and np.isfinite(model.upper_.temperature_)


def test_leave_one_user_out_needs_two_users_and_a_known_grouping():
    with pytest.raises(GestureError, match="at least 2 users"):
        train_recogniser([session(0, 0), session(0, 1)], [session(0, 2)], cv_by="user")
    with pytest.raises(GestureError, match="cv_by"):
        train_recogniser([session(0, 0)], [session(0, 2)], cv_by="subject")
