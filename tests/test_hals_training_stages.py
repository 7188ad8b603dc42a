"""Offline training stages: DTW fitting, feature selection, X-means with hysteresis, eq. (7)."""

import numpy as np
import pytest
from dtaidistance import dtw_ndim

from gestures.errors import TrainingDataError
from gestures.hals import GestureLibrary
from gestures.hals.discretisation import XMeansDiscretiser
from gestures.hals.dtw_fit import dtw_distance, fit_repetitions
from gestures.hals.encoding import decode_tags, encode_tags, tag_alphabet_size
from gestures.hals.feature_selection import movement_peaks, select_features


def repetition(rng, n, d=2):
    t = np.linspace(0, 1, n)
    warp = t + rng.uniform(-0.15, 0.15) * np.sin(np.pi * t) / np.pi
    base = np.stack([np.sin(np.pi * warp) ** 2, np.sin(2 * np.pi * warp)], axis=1)[:, :d]
    return base + rng.normal(0, 0.03, size=(n, d))


def test_dtw_uses_the_c_path_and_normalises_by_length():
    rng = np.random.default_rng(0)
    a, b = repetition(rng, 80), repetition(rng, 100)
    raw = dtw_ndim.distance_fast(a.astype(np.double), b.astype(np.double))
    assert dtw_distance(a, b) == pytest.approx(raw / np.sqrt(180))


def test_dtw_fitting_removes_the_dissimilar_repetition_and_aligns_the_rest():
    rng = np.random.default_rng(1)
    seqs = [repetition(rng, int(rng.integers(60, 100))) for _ in range(12)]
    broken = seqs[5].copy()
    broken[10:40, 1] += 3.0          # a sensor error over a third of the repetition
    seqs[5] = broken
    fit = fit_repetitions(seqs, scale=np.ones(2))
    assert list(fit.removed) == [5]
    assert len(fit.kept) == 11       # M < N
    K = len(seqs[fit.medoid])
    assert fit.aligned.shape == (11, K, 2)       # equal length K after fitting
    # aligning removes the timing differences: the template is close to every kept repetition
    assert np.abs(fit.template - fit.aligned).mean() < 0.1
    with pytest.raises(TrainingDataError):
        fit_repetitions(seqs[:1], np.ones(2))


def test_dtw_fitting_removes_glove_repetitions_spoiled_by_sensor_errors():
    from gestures.glove import RELEVANCE
    from gestures.glove.simulator import Surgeon
    from gestures.hals.segmentation import EnergySegmenter

    removed_glitches = kept_clean = glitches = clean = 0
    for seed in (31, 32):
        surgeon = Surgeon(seed)
        seg = EnergySegmenter().fit(surgeon.rest_recording(6.0).features)
        rec = surgeon.perform(["grabbing"] * 25, glitches=True)
        segs = seg.segment(rec.features)
        spoiled = [any(min(s.end, b) - max(s.start, a) > 0 for a, b in rec.glitched)
                   for s in segs]
        fit = fit_repetitions([rec.features[s.start:s.end] for s in segs], RELEVANCE)
        out = set(fit.removed.tolist())
        glitches += sum(spoiled)
        clean += len(segs) - sum(spoiled)
        removed_glitches += sum(1 for i, g in enumerate(spoiled) if g and i in out)
        kept_clean += sum(1 for i, g in enumerate(spoiled) if not g and i not in out)
    assert glitches >= 2
    assert removed_glitches >= 0.5 * glitches      # most sensor errors are caught
    assert kept_clean >= 0.85 * clean              # and few good repetitions are lost


def test_feature_selection_keeps_relevant_and_dissimilar_features():
    t = np.linspace(0, 1, 90)
    bump = np.sin(np.pi * t) ** 2
    wave = np.sin(2 * np.pi * t)
    rng = np.random.default_rng(2)
    seqs = []
    for _ in range(6):
        x = np.stack([2.0 * bump,            # 0: relevant (peak 2 >> threshold 0.5)
                      1.5 * bump + 0.3,      # 1: same shape as 0 -> similar, dropped
                      1.0 - 1.2 * bump,      # 2: mirrored shape of 0 -> similar, dropped
                      1.0 * wave,            # 3: relevant, another shape -> kept
                      0.1 * wave],           # 4: below its threshold -> not relevant
                     axis=1)
        seqs.append(x + rng.normal(0, 0.01, size=x.shape))
    template = np.mean(seqs, axis=0)
    sel = select_features(seqs, template, relevance=np.full(5, 0.5), max_per_gesture=3)
    assert sel.selected == [0, 3]
    assert 4 not in sel.relevant
    assert sel.redundant == {1: 0, 2: 0}


def test_twins_in_one_gesture_are_kept_apart_when_another_gesture_separates_them():
    # Grabbing closes the thumb-index distance (0) and flexes the middle finger (1) together;
    # forceps closes the thumb-index distance only.  In grabbing alone 1 duplicates 0, but the
    # library's shared alphabet needs 1 to tell the two gestures apart.
    t = np.linspace(0, 1, 90)
    bump = np.sin(np.pi * t) ** 2
    rng = np.random.default_rng(4)

    def reps(columns):
        return [np.stack(columns, axis=1) + rng.normal(0, 0.01, (90, 3)) for _ in range(6)]

    grabbing = reps([2.0 * bump, 1.5 * bump, 1.0 - 1.2 * bump])
    forceps = reps([2.0 * bump, 0.0 * bump, 1.0 - 1.2 * bump])   # 1 still, 2 moves with 0
    relevance = np.full(3, 0.5)
    forceps_evidence = (np.mean(forceps, axis=0), movement_peaks(forceps))
    alone = select_features(grabbing, np.mean(grabbing, axis=0), relevance, max_per_gesture=3)
    library = select_features(grabbing, np.mean(grabbing, axis=0), relevance,
                              max_per_gesture=3, others=[forceps_evidence])
    assert alone.selected == [0] and alone.redundant == {1: 0, 2: 0}
    assert library.selected == [0, 1] and library.redundant == {2: 0}


def test_the_library_selects_a_feature_that_separates_look_alike_gestures():
    t = np.linspace(0, 1, 60)
    bump = np.sin(np.pi * t) ** 2
    rng = np.random.default_rng(5)
    X, y = [], []
    for _ in range(8):
        for label, middle in (("grabbing", 1.5), ("forceps", 0.0)):
            X.append(np.stack([2.0 * bump, middle * bump], axis=1)
                     + rng.normal(0, 0.02, (60, 2)))
            y.append(label)
    per_gesture = GestureLibrary(relevance=[0.5, 0.5], similarity="gesture").fit(X, y)
    library = GestureLibrary(relevance=[0.5, 0.5]).fit(X, y)
    assert list(per_gesture.selected_features_) == [0]
    assert sorted(library.selected_features_) == [0, 1]
    assert library.score(X, y) == 1.0


def test_xmeans_picks_the_number_of_clusters_by_calinski_harabasz():
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.normal(c, 0.05, 300) for c in (0.0, 1.0, 2.5)])
    disc = XMeansDiscretiser(k_min=2, k_max=5).fit(values)
    assert disc.n_clusters_ == 3
    assert np.allclose(disc.centres_, [0.0, 1.0, 2.5], atol=0.05)
    with pytest.raises(TrainingDataError):
        XMeansDiscretiser().fit(np.ones(50))


def test_hysteresis_holds_the_symbol_inside_the_band():
    disc = XMeansDiscretiser(hysteresis=0.2).fit(np.r_[np.zeros(50), np.ones(50)])
    # centres 0 and 1: boundary 0.5, band (0.4, 0.6) of non-actuation
    x = [0.0, 0.45, 0.55, 0.65, 0.55, 0.45, 0.35, 0.58]
    assert disc.transform(x).tolist() == [0, 0, 0, 1, 1, 1, 0, 0]
    no_hyst = XMeansDiscretiser(hysteresis=0.0).fit(np.r_[np.zeros(50), np.ones(50)])
    assert no_hyst.transform(x).tolist() == [0, 0, 1, 1, 1, 0, 0, 1]


def test_each_band_holds_only_its_own_open_interval():
    spread = np.linspace(-0.01, 0.01, 51)
    disc = XMeansDiscretiser(k_min=3, k_max=3, hysteresis=0.5).fit(np.r_[spread, 1 + spread, 3 + spread])
    np.testing.assert_allclose(disc.centres_, [0, 1, 3], atol=1e-12)
    disc.band_low_, disc.band_high_ = np.array([0.375, 1.5]), np.array([0.625, 2.5])
    # centres 0, 1, 3: bands (0.375, 0.625) and (1.5, 2.5); their edges are outside them
    x = [0.375, 0.5, 0.625, 0.5, 1.0, 1.5, 2.4, 2.5, 2.0, 1.4, 0.4, -1.0, 2.6]
    assert disc.transform(x).tolist() == [0, 0, 1, 1, 1, 1, 1, 2, 2, 1, 1, 0, 2]


def test_eq7_tags_by_hand():
    counts = [3, 4, 2]
    # e = 1 + d1 + c1*d2 + c1*c2*d3
    #   (2,1,1): 1 + 2 + 3*1 + 12*1 = 18
    #   (0,0,0): 1
    #   (2,3,1): 1 + 2 + 9 + 12 = 24 = c1*c2*c3, the largest tag
    #   (1,2,0): 1 + 1 + 6 + 0 = 8
    d = np.array([[2, 1, 1], [0, 0, 0], [2, 3, 1], [1, 2, 0]])
    assert encode_tags(d, counts).tolist() == [18, 1, 24, 8]
    assert tag_alphabet_size(counts) == 24
    all_d = np.array(np.meshgrid(range(3), range(4), range(2), indexing="ij")).reshape(3, -1).T
    tags = encode_tags(all_d, counts)
    assert sorted(tags.tolist()) == list(range(1, 25))       # unique, 1..prod(c)
    assert np.array_equal(decode_tags(tags, counts), all_d)
    with pytest.raises(ValueError):
        encode_tags([[3, 0, 0]], counts)
