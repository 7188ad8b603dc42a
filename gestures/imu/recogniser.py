"""The whole multilayer recogniser of seed 001: spotting network + counters, lower HMMs, upper HMM.

:class:`ImuRecogniser` is the estimator (``fit`` trains the layers in the order of seed 001 §3.3,
see its docstring); :func:`train_recogniser` is its training from continuous sessions in one
call.  :func:`recognise_session` runs a whole recording offline with the same arithmetic as
:class:`gestures.imu.streaming.StreamingRecogniser`.
"""

from __future__ import annotations

import copy
import sys
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, clone

from gestures.base import check_labels, check_sequences
from gestures.errors import GestureError, NotFittedError, TrainingDataError, UnknownCommandError
from gestures.imu.lower_hmm import LowerHMMClassifier, window_bounds
from gestures.imu.preprocessing import FeatureExtractor, stroke_duration
from gestures.imu.simulator import COMMANDS, GestureSegment, ImuSession
from gestures.base import Segment
from gestures.imu.spotting import GestureSegmenter, GestureSpotter, SpotFeatures
from gestures.imu.upper_hmm import CommandFilter, UpperHMM

__all__ = ["ImuRecogniser", "SegmentDecision", "train_recogniser", "recognise_session", "match_segments",
           "session_frames", "decide_segment"]


class ImuRecogniser(ClassifierMixin, BaseEstimator):
    """The multilayer recogniser of seed 001 as one scikit-learn estimator.

    ``X`` is a list of labelled gesture recordings: raw wrist-IMU samples ``(T, 6)``
    (ax, ay, az, wx, wy, wz) at ``rate_hz``, each holding one gesture and at least
    ``min_length`` samples; ``y`` their command names (from ``commands``).  ``predict`` gives the
    lower layer's majority decision over the recording's windows (§2.2.2), ``predict_proba`` the
    calibrated lower-layer evidence of the upper HMM, ``b_j(O)`` normalised, with no command
    context (a softmax of the per-frame log-likelihoods when there is no upper layer).

    Continuous recognition needs more than isolated gestures: the spotting network learns
    gesture versus non-gesture frames and the upper HMM learns from held-out evidence.  Both
    come from labelled continuous streams given to ``fit`` as ``sessions`` (training
    :class:`~gestures.imu.simulator.ImuSession` objects: spotting network, lower HMMs on their
    ground-truth gestures, out-of-fold evidence) and ``validation`` (more held-out evidence for
    the upper HMM); this is the training of seed 001 §3.3 (see :meth:`fit`).  Fitted on
    ``X, y`` alone the model has lower HMMs only (``spotter_`` and ``upper_`` are ``None``): it
    classifies recordings but cannot spot gestures in a stream.

    Parameters: ``spotter``, ``lower``, ``upper`` are the unfitted stage estimators (cloned by
    ``fit``; defaults :class:`GestureSpotter`, :class:`LowerHMMClassifier`, :class:`UpperHMM`);
    ``start_threshold``, ``end_threshold``, ``min_length``, ``join_gap`` the counters of §2.1 (in
    frames); ``cv_folds``, ``cv_by`` where the upper HMM's held-out evidence comes from (see
    :meth:`fit`); ``frame`` the frame of the 9-D vectors (:class:`FeatureExtractor`).

    Learned state: ``spotter_``, ``lower_``, ``upper_`` (the fitted stages, each usable alone),
    ``classes_`` (the commands, in the order of the upper HMM's indices), ``n_channels_`` (6),
    ``info_`` (what the model was trained on).
    """

    n_channels = 6

    def __init__(self, rate_hz: float = 150.0, spotter: GestureSpotter | None = None,
                 lower: LowerHMMClassifier | None = None, upper: UpperHMM | None = None,
                 start_threshold: int = 8, end_threshold: int = 6, min_length: int = 120, join_gap: int = 30,
                 cv_folds: int = 5, cv_by: str = "session", frame: str = "gravity",
                 commands: tuple = COMMANDS, verbose: bool = False):
        self.rate_hz = rate_hz
        self.spotter = spotter
        self.lower = lower
        self.upper = upper
        self.start_threshold = start_threshold
        self.end_threshold = end_threshold
        # frames; a gesture holds two strokes or more (0.8 s at ~2.5 Hz)
        self.min_length = min_length
        # frames between a too-short fragment and the segment that continues it (0.2 s; far below
        # the shortest rest, 1.5 s).  Chosen on development populations 5, 7, 99: the largest of
        # 0, 30, 45, 60 that added no false alarm (45 and 60 join a little more but made
        # spurious commands).
        self.join_gap = join_gap
        self.cv_folds = cv_folds
        self.cv_by = cv_by
        self.frame = frame
        self.commands = commands
        self.verbose = verbose

    # -- the stages ------------------------------------------------------------------------
    def segmenter(self) -> GestureSegmenter:
        """Fresh counters of §2.1 with this model's thresholds."""
        return GestureSegmenter(self.start_threshold, self.end_threshold, self.min_length, self.join_gap)

    def _check_fitted(self) -> None:
        if not hasattr(self, "lower_"):
            raise NotFittedError("the IMU recogniser is not fitted: call fit or load a model")

    def _check_streamable(self) -> None:
        self._check_fitted()
        if self.spotter_ is None:
            raise NotFittedError("this IMU recogniser has no spotting network (fitted on isolated "
                                 "recordings only): fit it with sessions= to recognise streams")

    # -- training --------------------------------------------------------------------------
    def fit(self, X, y, sessions=None, validation=None) -> "ImuRecogniser":
        """Learn the layers; returns ``self``.

        Without ``sessions``: lower HMMs on the recordings ``X`` (labels ``y``), no spotting
        network, no upper layer.

        With ``sessions`` (and ``validation``, a possibly empty list of sessions), the training of
        seed 001 §3.3: the spotting network and the lower HMMs on the training sessions
        (ground-truth segments; the recordings ``X``, if any, join the lower HMMs' training
        gestures); then the upper HMM: its transitions from the command sequences of the training
        and validation sessions, its observation model (the lower layer's confusion matrix and
        the soft-evidence calibration) from *held-out* evidence -- validation sessions run through
        spotting and the lower HMMs, plus, by cross-validation, every training session run
        through lower HMMs fitted without it.  ``X`` and ``y`` may then be empty.

        The folds group training sessions by their session index (all users' session k together),
        so no fold's lower HMMs saw the sessions they decode.  The spotting network is shared by
        the folds (retraining it per fold would multiply the training time), so out-of-fold
        segments are cut by a network that saw those sessions: slightly kinder cuts than on new
        data, which the validation sessions in the same pool balance.  ``cv_folds=0``: validation
        only.  ``cv_by="user"`` is for a model that will serve people it was not trained on: the
        held-out evidence is then leave-one-user-out -- each training user's training and
        validation sessions decoded by lower HMMs fitted on the other users only -- so the
        confusion matrix and the soft-evidence calibration describe how sure the lower layer is,
        and how often wrong, on a new person rather than on a new session of a known one
        (``cv_folds`` is not used).
        """
        commands = tuple(self.commands)
        recordings, indices = self._check_recordings(X, y, commands, allow_empty=sessions is not None)
        lower = clone(self.lower) if self.lower is not None else LowerHMMClassifier()
        feats_x = [FeatureExtractor(self.rate_hz, self.frame).transform(r) for r in recordings]
        if sessions is None:
            if validation is not None:
                raise TrainingDataError("validation sessions need training sessions (sessions=)")
            if len(set(indices)) < 2:
                raise TrainingDataError("fit needs recordings of at least two commands")
            lower.fit(feats_x, indices)
            self.spotter_, self.lower_, self.upper_ = None, lower, None
            self.info_ = {"recordings": len(recordings)}
        else:
            self._fit_sessions(list(sessions), list(validation or []), lower, feats_x, indices)
        self.classes_ = np.array(commands)
        self.n_channels_ = self.n_channels
        return self

    def _check_recordings(self, X, y, commands, allow_empty: bool):
        if allow_empty and (X is None or (len(X) == 0 and (y is None or len(y) == 0))):
            return [], []
        seqs = check_sequences(X, self.n_channels, int(self.min_length))
        labels = check_labels(y, len(seqs))
        unknown = sorted({str(v) for v in labels if v not in commands})
        if unknown:
            raise UnknownCommandError(f"unknown command(s) {unknown}; known: {', '.join(map(str, commands))}")
        return seqs, [commands.index(v) for v in labels]

    def _fit_sessions(self, train, validation, lower, feats_x, indices) -> None:
        rate_hz, cv_by, cv_folds, verbose = self.rate_hz, self.cv_by, self.cv_folds, self.verbose
        if cv_by not in ("session", "user"):
            raise GestureError(f"cv_by must be 'session' or 'user', got {cv_by!r}")
        if cv_by == "user" and len({s.user for s in train}) < 2:
            raise GestureError("cv_by='user' needs training sessions of at least 2 users")
        _check_sessions(train, rate_hz, "training")
        _check_sessions(validation, rate_hz, "validation")
        if cv_folds == 1 or cv_folds < 0:
            raise GestureError(f"cv_folds must be 0 (validation only) or at least 2, got {cv_folds}")
        spotter = clone(self.spotter) if self.spotter is not None else GestureSpotter()
        upper = clone(self.upper) if self.upper is not None else UpperHMM(n_commands=len(self.commands))
        feats = [session_frames(s.samples, rate_hz, self.frame) for s in train]
        X_spot = np.vstack([f[1] for f in feats])
        y_spot = np.concatenate([(s.labels >= 0).astype(int) for s in train])
        _log(f"  spotting network: {len(X_spot)} frames", verbose)
        spotter.fit(X_spot, y_spot)
        segs = [V[g.start:g.end] for (V, _), s in zip(feats, train) for g in s.segments] + list(feats_x)
        labels = [g.command for s in train for g in s.segments] + list(indices)
        # the session each training gesture came from (-1: an isolated recording, never held out)
        owner = np.array([i for i, s in enumerate(train) for _ in s.segments] + [-1] * len(feats_x), dtype=int)
        _log(f"  lower HMMs: {len(segs)} training gestures", verbose)
        lower.fit(segs, labels)
        self.spotter_, self.lower_, self.upper_ = spotter, lower, None
        if cv_by == "user":
            held_out, n_folds = _user_folds(self, train, validation, segs, labels, owner, verbose)
        else:
            # held-out evidence of the lower layer: validation sessions, then out-of-fold training sessions
            folds, n_folds = _session_folds(self, train, segs, labels, owner, cv_folds, verbose)
            held_out = [(self, s) for s in validation] + folds
        truths, decisions, scores = [], [], []
        for m, s in held_out:
            dec = recognise_session(m, s.samples)
            match = match_segments(s.segments, [d.segment for d in dec])
            kept = [(g.command, dec[j]) for g, j in zip(s.segments, match) if j is not None]
            truths.append([g for g, _ in kept])
            decisions.append([d.lower for _, d in kept])
            scores.append(np.array([d.score for _, d in kept]).reshape(len(kept), len(self.commands)))
        # context statistics: the true command sequences of every interaction session we may learn from
        upper.fit(decisions, truths, context=[s.commands for s in train + validation], scores=scores)
        self.upper_ = upper
        self.info_ = {
            "train_sessions": [[s.user, s.session] for s in train],
            "validation_sessions": [[s.user, s.session] for s in validation],
            "cv_folds": n_folds if n_folds >= 2 else 0,
            "cv_by": cv_by,
            "held_out_gestures": int(sum(len(t) for t in truths)),
            "spotting_train_accuracy": spotter.train_accuracy_,
        }

    # -- recordings --------------------------------------------------------------------------
    def decisions(self, X) -> list["SegmentDecision"]:
        """The lower layer's decision (and scores) for each recording, with no command context."""
        self._check_fitted()
        seqs = check_sequences(X, self.n_channels_, int(self.min_length))
        out = []
        for x in seqs:
            V = FeatureExtractor(self.rate_hz, self.frame).transform(x)
            out.append(decide_segment(self, self.lower_.symbols(V), V, Segment(0, len(V), detected=len(V))))
        return out

    def predict_proba(self, X) -> np.ndarray:
        """(n, n_commands) calibrated lower-layer evidence of each recording (rows sum to 1)."""
        rows = []
        for d in self.decisions(X):
            if self.upper_ is not None:
                b = self.upper_.observation_likelihood(d.lower, d.score)
            else:
                b = np.exp(d.score - d.score.max())
            rows.append(b / b.sum())
        return np.array(rows)

    def predict(self, X) -> np.ndarray:
        """The lower layer's majority decision of each recording (command names)."""
        return self.classes_[[d.lower for d in self.decisions(X)]]

    # -- what the streams need -----------------------------------------------------------------
    @property
    def info(self) -> dict:
        """What the model was trained on (``info_``)."""
        self._check_fitted()
        return self.info_


@dataclass(frozen=True)
class SegmentDecision:
    """What the layers said about one spotted segment."""

    segment: Segment
    lower: int                 # the lower layer's majority decision (command index)
    votes: np.ndarray          # (5,) share of windows voting each command
    score: np.ndarray          # (5,) mean per-frame log-likelihood of the windows under each HMM
    upper: int | None          # the upper layer's decision (None without an upper layer)
    posterior: np.ndarray | None
    stroke_s: float


def session_frames(samples: np.ndarray, rate_hz: float, frame: str = "gravity") -> tuple[np.ndarray, np.ndarray]:
    """The 9-D observation vectors and the spotting inputs of a whole recording."""
    return FeatureExtractor(rate_hz, frame).transform(samples), SpotFeatures(rate_hz).transform(samples)


def _log(msg: str, verbose: bool) -> None:
    if verbose:
        print(msg, file=sys.stderr, flush=True)


def _check_sessions(sessions: list[ImuSession], rate_hz: float, what: str) -> None:
    if not sessions:
        raise GestureError(f"need at least one {what} session")
    for s in sessions:
        if abs(s.sample_rate_hz - rate_hz) > 1e-9:
            raise GestureError(f"{what} session at {s.sample_rate_hz} Hz, expected {rate_hz} Hz")


def train_recogniser(train: list[ImuSession], validation: list[ImuSession], *, rate_hz: float = 150.0,
                     spotter: GestureSpotter | None = None, lower: LowerHMMClassifier | None = None,
                     upper: UpperHMM | None = None, start_threshold: int = 8, end_threshold: int = 6,
                     min_length: int = 120, join_gap: int = 30, cv_folds: int = 5, frame: str = "gravity",
                     cv_by: str = "session", verbose: bool = False) -> ImuRecogniser:
    """``ImuRecogniser(...).fit([], [], sessions=train, validation=validation)``: the whole
    training of seed 001 §3.3 from continuous sessions (see :meth:`ImuRecogniser.fit`)."""
    model = ImuRecogniser(rate_hz=rate_hz, spotter=spotter, lower=lower, upper=upper,
                          start_threshold=start_threshold, end_threshold=end_threshold, min_length=min_length,
                          join_gap=join_gap, cv_folds=cv_folds, cv_by=cv_by, frame=frame, verbose=verbose)
    return model.fit([], [], sessions=train, validation=validation)


def _without(model: ImuRecogniser, segs, labels, keep) -> ImuRecogniser:
    """``model`` with its lower HMMs refitted on the training gestures ``keep`` only (same spotter)."""
    fold = copy.copy(model)
    fold.lower_ = clone(model.lower_).fit([segs[j] for j in keep], [labels[j] for j in keep])
    fold.upper_, fold.info_ = None, {}
    return fold


def _session_folds(model, train, segs, labels, owner, cv_folds, verbose) -> tuple[list, int]:
    """(fold model, training session) pairs, folds by session index, and the fold count."""
    keys = sorted({s.session for s in train})
    n_folds = min(cv_folds, len(keys))
    if n_folds < 2:
        return [], 0
    pairs = []
    for k in range(n_folds):
        fold_keys = set(keys[k::n_folds])
        out = [i for i, s in enumerate(train) if s.session in fold_keys]
        keep = [j for j in range(len(segs)) if owner[j] not in out]
        if len({labels[j] for j in keep}) < 2:
            continue
        _log(f"  cross-validation fold {k + 1}/{n_folds}: lower HMMs without sessions {sorted(fold_keys)}", verbose)
        pairs += [(_without(model, segs, labels, keep), train[i]) for i in out]
    return pairs, n_folds


def _user_folds(model, train, validation, segs, labels, owner, verbose) -> tuple[list, int]:
    """(fold model, session) pairs leaving one user out: each user's training and validation
    sessions decoded by lower HMMs of the other users; and the fold count."""
    pairs, n_folds = [], 0
    for u in sorted({s.user for s in train}):
        keep = [j for j in range(len(segs)) if train[owner[j]].user != u]
        if len({labels[j] for j in keep}) < 2:
            continue
        _log(f"  leave-one-user-out: lower HMMs without user {u}", verbose)
        fold_model = _without(model, segs, labels, keep)
        pairs += [(fold_model, s) for s in train + validation if s.user == u]
        n_folds += 1
    if not pairs:
        raise GestureError("leave-one-user-out left no fold with two gestures to learn from")
    return pairs, n_folds


def recognise_session(model: ImuRecogniser, samples: np.ndarray) -> list[SegmentDecision]:
    """Offline recognition of one whole recording (what the streaming recogniser emits)."""
    model._check_streamable()
    V, Y = session_frames(samples, model.rate_hz, model.frame)
    frame_labels = model.spotter_.predict(Y)
    symbols = model.lower_.symbols(V)
    # the filter's state belongs to this run, not to the model
    upper = CommandFilter(model.upper_) if model.upper_ is not None else None
    out = []
    for seg in model.segmenter().segments(frame_labels):
        out.append(decide_segment(model, symbols[seg.start:seg.end], V[seg.start:seg.end], seg, upper=upper))
    return out


def decide_segment(model: ImuRecogniser, symbols: np.ndarray, V: np.ndarray, seg: Segment,
                   window_ll: np.ndarray | None = None, upper: CommandFilter | None = None) -> SegmentDecision:
    """Lower-layer majority decision and, given an ``upper`` filter, its updated decision."""
    if window_ll is None:
        window_ll = np.array([model.lower_.window_log_likelihoods(symbols[a:b])
                              for a, b in window_bounds(len(symbols), model.lower_.window, model.lower_.step)])
    winner, votes = model.lower_.decide(window_ll)
    lower_cmd = int(model.lower_.classes_[winner])
    full_votes = np.zeros(len(model.commands))
    full_votes[model.lower_.classes_] = votes
    lengths = [b - a for a, b in window_bounds(len(symbols), model.lower_.window, model.lower_.step)]
    frame_ll = (np.asarray(window_ll) / np.asarray(lengths, dtype=float)[:, None]).mean(axis=0)
    # a gesture the lower layer has no HMM for scores far below the others (finite, for the filter)
    score = np.full(len(model.commands), frame_ll.min() - 100.0)
    score[model.lower_.classes_] = frame_ll
    posterior, upper_cmd = None, None
    if upper is not None:
        posterior = upper.update(lower_cmd, score)
        upper_cmd = int(np.argmax(posterior))
    try:
        stroke = stroke_duration(V[:, 6:9], model.rate_hz)
    except GestureError:
        stroke = float("nan")
    return SegmentDecision(seg, lower_cmd, full_votes, score, upper_cmd, posterior, stroke)


def match_segments(truth: list[GestureSegment], spotted: list[Segment]) -> list[int | None]:
    """For every true gesture the index of its spotted segment (largest overlap), or None.

    Each spotted segment belongs to the true gesture it overlaps most; a true gesture keeps the
    spotted segment of its own that overlaps it most.  Spotted segments left over are false alarms.
    """
    owner: dict[int, list[tuple[int, int]]] = {}
    for j, s in enumerate(spotted):
        overlaps = [max(0, min(s.end, g.end) - max(s.start, g.start)) for g in truth]
        if overlaps and max(overlaps) > 0:
            owner.setdefault(int(np.argmax(overlaps)), []).append((max(overlaps), j))
    return [max(owner[i])[1] if i in owner else None for i in range(len(truth))]
