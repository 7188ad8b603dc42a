"""The dynamic gesture library: an estimator over lists of variable-length N-D sequences.

``GestureLibrary().fit(X, y)`` runs the offline training of seed 000 §2.3 on any sensor
stream (glove features, IMU channels, skeleton joints ...): DTW fitting and removal of
dissimilar repetitions, feature selection per gesture, X-means discretisation of the union of
selected features, eq. (7) tags, and one banded 5-state discrete HMM per gesture.  Recognition
(§2.4) scores a record under every gesture by the forward algorithm and reports the winner and
the confidence index of eq. (9).

The library is a :class:`gestures.base.SequenceRecogniser`: X is a list of ``(T, D)`` feature
sequences, y their gesture labels (any hashable; given back as given); parameters are
constructor arguments, ``fit`` returns ``self``, learned state ends in ``_``.  Every method
validates its input before touching any state, so a call that raises leaves the library exactly
as it was.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Hashable

import numpy as np

from gestures.base import SequenceRecogniser, batch_items, check_labels
from gestures.errors import (AlphabetTooLargeError, EmptyLibraryError, FeatureCountError,
                             InvalidSampleError, SegmentTooShortError, TrainingDataError,
                             UnknownGestureError)
from gestures.hals.confidence import confidence_index
from gestures.hals.discretisation import XMeansDiscretiser
from gestures.hals.dtw_fit import fit_repetitions
from gestures.hals.encoding import encode_tags, tag_alphabet_size
from gestures.hals.feature_selection import (movement_peaks, select_features,
                                             union_of_selections)
from gestures.hals.hmm import GestureHMM, train_hmm
from gestures.hals.validation import as_sequence
from gestures.hmm_forward import forward_log_likelihood_pairwise


@dataclass
class Recognition:
    """The answer for one record: winning gesture, CI and the evidence."""

    label: Hashable
    confidence: float
    log_likelihoods: dict      # gesture -> log P(E | lambda_g)
    symbols: np.ndarray        # the record's 0-based tags (kept for the online update)


class GestureLibrary(SequenceRecogniser):
    """Per-surgeon library of discrete-HMM gesture models trained automatically.

    Parameters
    ----------
    n_states : HMM states per gesture (5 in the paper).
    relevance : per-feature relevance thresholds (same units as the features).  ``None``:
        10 x the feature's standard deviation in the ``rest`` recording given to ``fit``, or,
        without one, 10 % of its 1st-99th percentile range over the training data.
    feature_names : names of the input columns (stored, checked on load; default f0, f1 ...).
    outlier_factor : DTW dissimilarity cut (median + factor x MAD), see ``dtw_fit``.
    similarity_threshold, max_per_gesture : feature selection, see ``feature_selection``.
    similarity : ``"library"`` (default): two features of a gesture are twins only if they are
        also alike in every other gesture of the library in which one of them moves, so the
        shared alphabet keeps the features that tell look-alike gestures apart;
        ``"gesture"``: judge similarity within each gesture alone.
    k_min, k_max, hysteresis : discretisation, see ``discretisation``.
    n_iter, emission_floor : Baum-Welch iterations and the emission floor.
    neighbour_weight : share of each tag's trained emission probability taken from the tags
        one cluster away in one feature (0 disables it), see ``hmm``.
    min_length : shortest record (samples) that is trained on or scored (8: a glove segment
        shorter than that is a twitch).  Recordings cut by hand can be shorter (JapaneseVowels:
        7 samples): the error names the value to set; any value >= 1 works.
    max_tags : cap on the tag alphabet, the product of every selected feature's cluster count
        (eq. (7)).  With many channels it grows as k_max ** features (12 channels, k_max = 8:
        68 billion tags) and every HMM holds a row of that width per state, so ``fit`` refuses
        an alphabet above the cap with an :class:`~gestures.errors.AlphabetTooLargeError` that
        names the size, before training any HMM.  65 536 (4 clusters in each of 8 features)
        keeps five-state HMMs at about 2.6 MB each.
    random_state : seed of K-means and hmmlearn.

    Learned, besides the models: ``feature_medians_`` (n_gestures, n_features), the median of
    every feature over each gesture's training records (``classes_`` order), the reference
    a new surgeon's hand is aligned to by :func:`gestures.hals.calibration.calibrate_library`.
    A calibration with the surgeon's rest recording adds ``rest_reference_`` (n_features,), that
    day's rest posture, and ``day_shift_`` (one per selected feature), the shift of the thresholds
    that :class:`gestures.hals.day_shift.DayShift` applies to follow a later day's hand; both are
    ``None`` otherwise.

    Labels may be any hashable values (strings, integers, tuples ...); ``predict`` gives them
    back as ``fit`` saw them.  One-channel data may be given as 1-D arrays.
    """

    def __init__(self, n_states: int = 5, relevance=None, feature_names=None,
                 outlier_factor: float = 3.0, similarity_threshold: float = 0.12,
                 max_per_gesture: int = 2, k_min: int = 2, k_max: int = 4,
                 hysteresis: float = 0.2, n_iter: int = 25, emission_floor: float = 1e-4,
                 min_length: int = 8, similarity: str = "library",
                 neighbour_weight: float = 0.2, max_tags: int = 65536,
                 random_state: int | None = 0):
        self.n_states = n_states
        self.relevance = relevance
        self.feature_names = feature_names
        self.outlier_factor = outlier_factor
        self.similarity_threshold = similarity_threshold
        self.max_per_gesture = max_per_gesture
        self.k_min = k_min
        self.k_max = k_max
        self.hysteresis = hysteresis
        self.n_iter = n_iter
        self.emission_floor = emission_floor
        self.min_length = min_length
        self.similarity = similarity
        self.neighbour_weight = neighbour_weight
        self.max_tags = max_tags
        self.random_state = random_state

    # -- training --------------------------------------------------------------------------------
    def fit(self, X, y, rest=None) -> "GestureLibrary":
        """Train one HMM per distinct label of ``y`` from the sequences ``X``; ``rest`` (optional)
        is a recording of the still hand that sets the relevance thresholds (see the class)."""
        if self.similarity not in ("library", "gesture"):
            raise TrainingDataError(
                f"similarity must be 'library' or 'gesture'; got {self.similarity!r}")
        if not 0.0 <= self.neighbour_weight < 1.0:
            raise TrainingDataError(
                f"neighbour_weight must lie in [0, 1); got {self.neighbour_weight!r}")
        min_length = _whole(self.min_length, "min_length", 1)
        max_tags = _whole(self.max_tags, "max_tags", 2)
        if isinstance(X, np.ndarray) and X.ndim == 2:
            raise InvalidSampleError("X must be a list of (T, D) sequences; got one 2-D array")
        if X is None or len(X) == 0:
            raise TrainingDataError("no training sequences given")
        if y is None or len(X) != len(y):
            raise TrainingDataError(f"{len(X)} sequences but {0 if y is None else len(y)} labels")
        first = as_sequence(X[0], what="training sequence 0")
        n_features = first.shape[1]
        seqs = [as_sequence(x, n_features, 1, what=f"training sequence {i}") for i, x in enumerate(X)]
        shortest = min(range(len(seqs)), key=lambda i: len(seqs[i]))
        if len(seqs[shortest]) < min_length:
            raise SegmentTooShortError(
                f"training sequence {shortest} has {len(seqs[shortest])} samples, fewer than "
                f"min_length={min_length}: set GestureLibrary(min_length={len(seqs[shortest])}) "
                f"(or lower) to train on sequences this short")
        labels = check_labels(y, len(seqs))
        classes = sorted(set(labels), key=_label_order)
        names = self._names(n_features)
        relevance = self._relevance(seqs, n_features, rest)

        fits, selections, per_class = {}, {}, {}
        for g in classes:
            group = [s for s, lab in zip(seqs, labels) if lab == g]
            if len(group) < 2:
                raise TrainingDataError(f"gesture {g!r} has {len(group)} repetition; need >= 2")
            fit = fit_repetitions(group, relevance, self.outlier_factor)
            fits[g] = fit
            per_class[g] = [group[i] for i in fit.kept]
        evidence = {g: (fits[g].template, movement_peaks(per_class[g])) for g in classes}
        for g in classes:
            others = ([evidence[h] for h in classes if h != g]
                      if self.similarity == "library" else [])
            selections[g] = select_features(per_class[g], fits[g].template, relevance,
                                            self.similarity_threshold, self.max_per_gesture,
                                            others)
        selected = union_of_selections(selections)
        if not selected:
            raise TrainingDataError(
                "no feature moves more than its relevance threshold in any gesture; "
                "check the relevance thresholds or the recordings")
        self._check_alphabet(self.k_min ** len(selected), len(selected), max_tags, "at least")

        pooled = np.concatenate([s for g in classes for s in per_class[g]])
        discretisers = [XMeansDiscretiser(self.k_min, self.k_max, self.hysteresis,
                                          random_state=self.random_state).fit(pooled[:, x])
                        for x in selected]
        counts = np.array([d.n_clusters_ for d in discretisers])
        n_symbols = tag_alphabet_size(counts)
        self._check_alphabet(n_symbols, len(selected), max_tags, "")
        models = {}
        for g in classes:
            tags = [self._encode(s, selected, discretisers, counts) for s in per_class[g]]
            models[g] = train_hmm(tags, n_symbols, self.n_states, self.n_iter,
                                  self.emission_floor, self.random_state, counts,
                                  self.neighbour_weight)

        # Commit the learned state only now that everything succeeded.
        self.n_features_in_ = n_features
        self.n_channels_ = n_features
        self.feature_names_in_ = names
        self.relevance_ = relevance
        self.classes_ = _class_array(classes)
        self.selected_features_ = np.array(selected)
        self.selections_ = {g: [int(v) for v in selections[g].selected] for g in classes}
        self.discretisers_ = discretisers
        self.cluster_counts_ = counts
        self.n_symbols_ = n_symbols
        self.models_ = models
        # Over every training record, as given: a new surgeon's calibration repetitions are not
        # filtered either, and the DTW filter thins one kind of a gesture (forceps with one pinch
        # or two), which moves a median.
        self.rest_reference_ = None      # set by a calibration with the surgeon's rest recording
        self.day_shift_ = None           # the day's shift followed (gestures.hals.day_shift)
        self.feature_medians_ = np.stack([np.median(np.concatenate([s for s, lab in zip(seqs, labels) if lab == g]),
                                                    axis=0) for g in classes])
        self.training_report_ = {
            g: {"repetitions": int(len(fits[g].distances)), "kept": int(len(fits[g].kept)),
                "removed": [int(i) for i in fits[g].removed],
                "selected": [names[i] for i in selections[g].selected],
                "relevant": [names[i] for i in selections[g].relevant]}
            for g in classes}
        return self

    def _check_alphabet(self, size: int, n_selected: int, max_tags: int, bound: str) -> None:
        if size > max_tags:
            raise AlphabetTooLargeError(
                f"the tag alphabet would hold {bound + ' ' if bound else ''}{size} tags ({n_selected} selected "
                f"features, k_min={self.k_min}..k_max={self.k_max} clusters each), above max_tags={max_tags}: "
                f"lower max_per_gesture (now {self.max_per_gesture}) or k_max, or raise max_tags "
                f"(each gesture's HMM holds {self.n_states} x {size} emission probabilities)")

    def _names(self, n_features: int) -> list[str]:
        if self.feature_names is None:
            return [f"f{i}" for i in range(n_features)]
        names = [str(n) for n in self.feature_names]
        if len(names) != n_features:
            raise FeatureCountError(
                f"{len(names)} feature names for sequences with {n_features} features")
        return names

    def _relevance(self, seqs, n_features: int, rest) -> np.ndarray:
        if self.relevance is not None:
            rel = np.asarray(self.relevance, dtype=float).reshape(-1)
            if len(rel) != n_features:
                raise FeatureCountError(
                    f"{len(rel)} relevance thresholds for {n_features} features")
        elif rest is not None:
            rest = as_sequence(rest, n_features, 2, what="rest recording")
            rel = 10.0 * rest.std(axis=0)
        else:
            pooled = np.concatenate(seqs)
            rel = 0.1 * (np.percentile(pooled, 99, axis=0) - np.percentile(pooled, 1, axis=0))
        if not np.all(np.isfinite(rel)) or np.any(rel <= 0):
            raise TrainingDataError("relevance thresholds must be finite and > 0 "
                                    "(a feature constant at rest and in training?)")
        return rel

    # -- encoding --------------------------------------------------------------------------------
    @staticmethod
    def _encode(seq, selected, discretisers, counts) -> np.ndarray:
        d = np.stack([disc.transform(seq[:, x]) for x, disc in zip(selected, discretisers)],
                     axis=1)
        return encode_tags(d, counts) - 1

    def _check_fitted(self) -> None:
        if not getattr(self, "models_", None):
            raise EmptyLibraryError("the gesture library is empty: fit it or load a saved one")

    def encode(self, x) -> np.ndarray:
        """0-based tags (eq. (7) minus one) of one record."""
        self._check_fitted()
        seq = self._record(x, "record")
        return self._encode(seq, self.selected_features_, self.discretisers_,
                            self.cluster_counts_)

    # -- recognition -----------------------------------------------------------------------------
    def log_likelihoods(self, x) -> np.ndarray:
        """log P(E | lambda_g) of one record for every gesture, in ``classes_`` order."""
        return self._log_likelihoods(self.encode(x))

    def _log_likelihoods(self, symbols: np.ndarray) -> np.ndarray:
        """Every gesture's forward log-likelihood of one record's tags, in one pass."""
        models = [self.models_[g] for g in self.classes_]
        # Only the record's own tags' emission columns: a large alphabet (12 channels: 65 536
        # tags) is then not copied for every record; the values, and so the result, are the same.
        # Five states and one segment: the pairwise product form of the forward pass is the
        # cheaper one (gestures.hmm_forward; the same log-likelihoods to rounding).
        symbols = np.asarray(symbols, dtype=np.int64).reshape(-1)
        return forward_log_likelihood_pairwise(np.arange(len(symbols)), np.stack([m.startprob for m in models]),
                                      np.stack([m.transmat for m in models]),
                                      np.stack([m.emissionprob[:, symbols] for m in models]))

    def recognise(self, x) -> Recognition:
        """The winning gesture of one record and its confidence index (eq. (9))."""
        symbols = self.encode(x)
        ll = self._log_likelihoods(symbols)
        best = int(np.argmax(ll))
        return Recognition(_plain(self.classes_[best]), confidence_index(ll),
                           dict(zip(map(_plain, self.classes_), map(float, ll))), symbols)

    def score_samples(self, X) -> np.ndarray:
        """(n_records, n_gestures) log-likelihoods."""
        checked = self._records(X)
        return np.array([self._log_likelihoods(self._encode(x, self.selected_features_, self.discretisers_,
                                                             self.cluster_counts_)) for x in checked])

    def _records(self, X) -> list[np.ndarray]:
        """The records of ``X`` checked: a non-empty list, each scoreable by this library."""
        self._check_fitted()
        return [self._record(x, f"record {i}") for i, x in enumerate(batch_items(X, "record"))]

    def _record(self, x, what: str) -> np.ndarray:
        seq = as_sequence(x, self.n_features_in_, 1, what=what)
        if len(seq) < self.min_length:
            raise SegmentTooShortError(
                f"{what} has {len(seq)} samples; this library scores records of at least "
                f"min_length={self.min_length} (fit one with GestureLibrary(min_length={len(seq)}) "
                f"to score records this short)")
        return seq

    decision_function = score_samples

    def predict(self, X) -> np.ndarray:
        """Winning gesture of each record."""
        scores = self.score_samples(X)
        return self.classes_[np.argmax(scores, axis=1)]

    def predict_proba(self, X) -> np.ndarray:
        """Softmax of the per-sample log-likelihoods (log P / T): a relative score per gesture.

        Dividing by the record length T keeps the scale comparable between records; the values
        rank gestures (ROC curves) but are not calibrated probabilities.
        """
        checked = self._records(X)
        lengths = np.array([len(x) for x in checked], dtype=float)[:, None]
        z = self.score_samples(checked) / lengths
        z = np.exp(z - z.max(axis=1, keepdims=True))
        return z / z.sum(axis=1, keepdims=True)

    def score(self, X, y) -> float:
        """Accuracy of ``predict`` on labelled records."""
        pred = self.predict(X)
        labels = check_labels(y, len(pred))
        return float(np.mean([p == t for p, t in zip(map(_plain, pred), labels)]))

    # -- online update support ---------------------------------------------------------------
    def model(self, label) -> GestureHMM:
        self._check_fitted()
        if label not in self.models_:
            raise UnknownGestureError(
                f"unknown gesture {label!r}; the library knows {', '.join(map(str, self.classes_))}")
        return self.models_[label]

    def replace_model(self, label, hmm: GestureHMM) -> None:
        """Swap in updated parameters of one gesture (shapes are checked first)."""
        old = self.model(label)
        if (hmm.transmat.shape != old.transmat.shape
                or hmm.emissionprob.shape != old.emissionprob.shape):
            raise FeatureCountError("updated HMM parameters have the wrong shape")
        self.models_[label] = hmm


def _label_order(label):
    """Sort key of labels: by value within a type, types apart (so mixed labels still sort)."""
    return (type(label).__name__, label)


def _class_array(classes: list) -> np.ndarray:
    """The labels as a 1-D array: of their own dtype when they share a scalar type, else of
    objects (mixed types, tuples), so every label stays one element as given."""
    if len({type(c) for c in classes}) == 1 and not isinstance(classes[0], (tuple, list)):
        arr = np.array(classes)
        if arr.ndim == 1 and arr.dtype != object:
            return arr
    arr = np.empty(len(classes), dtype=object)
    arr[:] = classes
    return arr


def _whole(value, name: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise TrainingDataError(f"{name} must be a whole number >= {low}, got {value!r}")
    return int(value)


def _plain(value):
    """A label as given to ``fit`` (numpy scalars back to Python ones)."""
    return value.item() if isinstance(value, np.generic) else value
