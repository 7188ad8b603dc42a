"""The whole multilayer recogniser: spotting network + counters, lower HMMs, upper HMM.

``train_recognizer`` fits the layers in the order of seed 001 §3.3: the spotting network and
the lower HMMs on training sessions (ground-truth segments); then the upper HMM: its
transitions from the command sequences of the training and validation sessions, and its observation model
(the lower layer's confusion matrix and the soft-evidence calibration) from *held-out*
evidence -- validation sessions run through spotting and the lower HMMs, plus, by
cross-validation, every training session run through lower HMMs fitted without it.  ``recognise_session`` runs a
whole recording offline with the same arithmetic as :class:`gestures.imu.streaming.StreamingRecognizer`.
"""

from __future__ import annotations

import copy
import sys
from dataclasses import dataclass, field, replace

import numpy as np
from sklearn.base import clone

from gestures.errors import GestureError
from gestures.imu.lower_hmm import LowerHMMClassifier, window_bounds
from gestures.imu.preprocessing import FeatureExtractor, stroke_duration
from gestures.imu.simulator import COMMANDS, GestureSegment, ImuSession
from gestures.imu.spotting import GestureSegmenter, GestureSpotter, Segment, SpotFeatures
from gestures.imu.upper_hmm import UpperHMM

__all__ = ["ImuRecognizer", "SegmentDecision", "train_recognizer", "recognise_session", "match_segments",
           "session_frames", "decide_segment"]


@dataclass
class ImuRecognizer:
    """A trained multilayer recogniser and the settings it was trained with."""

    spotter: GestureSpotter
    lower: LowerHMMClassifier
    upper: UpperHMM | None
    rate_hz: float = 150.0
    start_threshold: int = 8
    end_threshold: int = 6
    min_length: int = 120  # frames; a gesture holds two strokes or more (0.8 s at ~2.5 Hz)
    # frames between a too-short fragment and the segment that continues it (0.2 s; far below the
    # shortest rest, 1.5 s).  Chosen on development populations 5, 7, 99: the largest of 0, 30,
    # 45, 60 that added no false alarm (45 and 60 join a little more but made spurious commands).
    join_gap: int = 30
    commands: tuple[str, ...] = COMMANDS
    info: dict = field(default_factory=dict)
    frame: str = "gravity"  # the frame of the 9-D vectors (preprocessing.FeatureExtractor)

    def segmenter(self) -> GestureSegmenter:
        return GestureSegmenter(self.start_threshold, self.end_threshold, self.min_length, self.join_gap)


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


def train_recognizer(train: list[ImuSession], validation: list[ImuSession], *, rate_hz: float = 150.0,
                     spotter: GestureSpotter | None = None, lower: LowerHMMClassifier | None = None,
                     upper: UpperHMM | None = None, start_threshold: int = 8, end_threshold: int = 6,
                     min_length: int = 120, join_gap: int = 30, cv_folds: int = 5, frame: str = "gravity",
                     cv_by: str = "session", verbose: bool = False) -> ImuRecognizer:
    """Fit spotting and lower HMMs on ``train``, the upper HMM's observation model on held-out
    evidence: ``validation`` and, with ``cv_folds >= 2``, out-of-fold training sessions.

    The folds group training sessions by their session index (all users' session k together),
    so no fold's lower HMMs saw the sessions they decode.  The spotting network is shared by
    the folds (retraining it per fold would multiply the training time), so out-of-fold
    segments are cut by a network that saw those sessions: slightly kinder cuts than on new data,
    which the validation sessions in the same pool balance.  ``cv_folds=0``: validation only.

    ``cv_by="user"`` is for a model that will serve people it was not trained on: the held-out
    evidence is then leave-one-user-out -- each training user's training and validation sessions
    decoded by lower HMMs fitted on the other users only -- so the confusion matrix and the
    soft-evidence calibration describe how sure the lower layer is, and how often wrong, on a
    new person rather than on a new session of a known one (``cv_folds`` is not used).
    """
    if cv_by not in ("session", "user"):
        raise GestureError(f"cv_by must be 'session' or 'user', got {cv_by!r}")
    if cv_by == "user" and len({s.user for s in train}) < 2:
        raise GestureError("cv_by='user' needs training sessions of at least 2 users")
    _check_sessions(train, rate_hz, "training")
    _check_sessions(validation, rate_hz, "validation")
    if cv_folds == 1 or cv_folds < 0:
        raise GestureError(f"cv_folds must be 0 (validation only) or at least 2, got {cv_folds}")
    spotter = spotter or GestureSpotter()
    lower = lower or LowerHMMClassifier()
    upper = upper or UpperHMM(n_commands=len(COMMANDS))
    feats = [session_frames(s.samples, rate_hz, frame) for s in train]
    X_spot = np.vstack([f[1] for f in feats])
    y_spot = np.concatenate([(s.labels >= 0).astype(int) for s in train])
    _log(f"  spotting network: {len(X_spot)} frames", verbose)
    spotter.fit(X_spot, y_spot)
    segs = [V[g.start:g.end] for (V, _), s in zip(feats, train) for g in s.segments]
    labels = [g.command for s in train for g in s.segments]
    owner = np.array([i for i, s in enumerate(train) for _ in s.segments])
    _log(f"  lower HMMs: {len(segs)} training gestures", verbose)
    lower.fit(segs, labels)
    model = ImuRecognizer(spotter, lower, None, rate_hz, start_threshold, end_threshold, min_length, join_gap,
                          frame=frame)
    if cv_by == "user":
        held_out, n_folds = _user_folds(model, train, validation, segs, labels, owner, verbose)
    else:
        # held-out evidence of the lower layer: validation sessions, then out-of-fold training sessions
        folds, n_folds = _session_folds(model, train, segs, labels, owner, cv_folds, verbose)
        held_out = [(model, s) for s in validation] + folds
    truths, decisions, scores = [], [], []
    for m, s in held_out:
        dec = recognise_session(m, s.samples)
        match = match_segments(s.segments, [d.segment for d in dec])
        kept = [(g.command, dec[j]) for g, j in zip(s.segments, match) if j is not None]
        truths.append([g for g, _ in kept])
        decisions.append([d.lower for _, d in kept])
        scores.append(np.array([d.score for _, d in kept]).reshape(len(kept), len(COMMANDS)))
    # context statistics: the true command sequences of every interaction session we may learn from
    upper.fit(decisions, truths, context=[s.commands for s in train + validation], scores=scores)
    model.upper = upper
    model.info = {
        "train_sessions": [[s.user, s.session] for s in train],
        "validation_sessions": [[s.user, s.session] for s in validation],
        "cv_folds": n_folds if n_folds >= 2 else 0,
        "cv_by": cv_by,
        "held_out_gestures": int(sum(len(t) for t in truths)),
        "spotting_train_accuracy": spotter.train_accuracy_,
    }
    return model


def _without(model: ImuRecognizer, segs, labels, keep) -> ImuRecognizer:
    """``model`` with its lower HMMs refitted on the training gestures ``keep`` only (same spotter)."""
    fold_lower = clone(model.lower).fit([segs[j] for j in keep], [labels[j] for j in keep])
    return replace(model, lower=fold_lower, upper=None, info={})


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


def recognise_session(model: ImuRecognizer, samples: np.ndarray) -> list[SegmentDecision]:
    """Offline recognition of one whole recording (what the streaming recogniser emits)."""
    V, Y = session_frames(samples, model.rate_hz, model.frame)
    frame_labels = model.spotter.predict(Y)
    symbols = model.lower.symbols(V)
    upper = copy.deepcopy(model.upper)  # the filter's state belongs to this run, not to the model
    if upper is not None:
        upper.reset()
    out = []
    for seg in model.segmenter().segments(frame_labels):
        out.append(decide_segment(model, symbols[seg.start:seg.end], V[seg.start:seg.end], seg, upper=upper))
    return out


def decide_segment(model: ImuRecognizer, symbols: np.ndarray, V: np.ndarray, seg: Segment,
                   window_ll: np.ndarray | None = None, upper: UpperHMM | None = None) -> SegmentDecision:
    """Lower-layer majority decision and, given an ``upper`` filter, its updated decision."""
    if window_ll is None:
        window_ll = np.array([model.lower.window_log_likelihoods(symbols[a:b])
                              for a, b in window_bounds(len(symbols), model.lower.window, model.lower.step)])
    winner, votes = model.lower.decide(window_ll)
    lower_cmd = int(model.lower.classes_[winner])
    full_votes = np.zeros(len(model.commands))
    full_votes[model.lower.classes_] = votes
    lengths = [b - a for a, b in window_bounds(len(symbols), model.lower.window, model.lower.step)]
    frame_ll = (np.asarray(window_ll) / np.asarray(lengths, dtype=float)[:, None]).mean(axis=0)
    # a gesture the lower layer has no HMM for scores far below the others (finite, for the filter)
    score = np.full(len(model.commands), frame_ll.min() - 100.0)
    score[model.lower.classes_] = frame_ll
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
