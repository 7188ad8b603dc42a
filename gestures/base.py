"""The one contract every gesture recogniser of therblig follows.

A *recogniser* is a scikit-learn estimator over a list of sequences, each a ``(T, D)`` array of
``T`` samples of ``D`` channels (or, for static postures, an ``(N, D)`` array of samples):

* ``fit(X, y)`` learns and returns ``self``; parameters are constructor arguments, learned
  state ends in ``_`` (``classes_``, ``n_channels_``), so ``get_params`` and
  :func:`sklearn.base.clone` work;
* ``predict(X)`` answers one label per sequence, given back exactly as the labels ``fit`` saw
  (any hashable: strings, integers, ...);
* ``predict_proba(X)`` answers an ``(n, n_classes)`` array whose rows sum to 1, columns in the
  order of ``classes_``;
* ``score(X, y)`` is the accuracy.

Every method checks its input before touching any state and raises a specific
:class:`~gestures.errors.GestureError` (NaN, wrong channel count, too-short sequence, empty
list, unknown label), so a call that raises changes nothing.

A *streaming front end* turns a live sample stream into events with one signature:
``push(t, sample) -> list[GestureEvent]``, ``flush() -> list[GestureEvent]`` at the end of a
stream, and ``reset()``.  Every front end reports :class:`GestureEvent` and describes the stretch
of samples it recognised with a :class:`Segment`.  Filter state (for example the upper HMM's
belief) lives in the stream, never in the estimator, so one trained model can serve many
streams.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Hashable, Sequence

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from gestures.errors import (FeatureCountError, InvalidSampleError, NotFittedError,
                             SegmentTooShortError, TrainingDataError)

__all__ = ["GestureEvent", "Segment", "SequenceRecogniser", "StreamingFrontEnd",
           "check_sequence", "check_sequences", "check_labels"]


@dataclass(frozen=True)
class Segment:
    """A stretch of a stream that holds one gesture: sample indices ``[start, end)`` and, where
    the stream has a clock, the times of its first sample and of the end of its last one.

    ``detected`` is the index of the sample that closed the segment (a spotter's end counter
    fires some samples after the gesture ends); ``truncated`` says it was cut at a maximum
    length (the gesture may go on).
    """

    start: int
    end: int
    start_time: float | None = None
    end_time: float | None = None
    truncated: bool = False
    detected: int | None = None

    @property
    def n_samples(self) -> int:
        return self.end - self.start

    def __len__(self) -> int:
        return self.end - self.start


@dataclass(frozen=True)
class GestureEvent:
    """A recognised gesture.

    ``label`` is the class as given to ``fit``; ``confidence`` in [0, 1] is the recogniser's own
    measure (a posterior, the confidence index of seed 000 eq. (9), ...); ``start`` and ``end``
    are stream times of the gesture; ``latency`` is the delay in seconds from the gesture's end
    to this event on a real-time stream (waiting plus computing).  ``details`` carries what a
    particular recogniser knows beyond that (the lower layer's vote, log-likelihoods, ...).
    """

    label: Hashable
    confidence: float
    start: float
    end: float
    latency: float
    segment: Segment | None = None
    details: dict[str, Any] = field(default_factory=dict, compare=False)


class StreamingFrontEnd(ABC):
    """Push samples one at a time, receive :class:`GestureEvent`s."""

    @abstractmethod
    def push(self, t: float, sample: Any) -> list[GestureEvent]:
        """Feed one sample taken at stream time ``t`` (seconds); return the events it closed.

        A sample that cannot be used raises a :class:`~gestures.errors.GestureError` and
        changes nothing."""

    def flush(self) -> list[GestureEvent]:
        """End of the stream: close what is open and return its events (default: none)."""
        return []

    @abstractmethod
    def reset(self) -> None:
        """Forget everything about the stream so far (a new stream starts)."""


# -- input checks shared by every recogniser -----------------------------------------------
def check_sequence(x, n_channels: int | None = None, min_length: int = 1,
                   what: str = "sequence") -> np.ndarray:
    """``x`` as a float ``(T, D)`` array, or a specific :class:`GestureError` saying what is wrong.

    A 1-D array is one channel (``(T,)`` becomes ``(T, 1)``)."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidSampleError(f"{what} is not a real numeric array: {exc}") from None
    if np.iscomplexobj(np.asarray(x)):
        raise InvalidSampleError(f"{what} holds complex numbers; samples must be real")
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InvalidSampleError(
            f"{what} must be a 2-D array (samples x channels); got shape {arr.shape}")
    if n_channels is not None and arr.shape[1] != n_channels:
        raise FeatureCountError(
            f"{what} has {arr.shape[1]} channels per sample; the recogniser was fitted on {n_channels}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise InvalidSampleError(f"{what} holds NaN or infinite values (first at sample {bad})")
    if len(arr) < min_length:
        raise SegmentTooShortError(
            f"{what} has {len(arr)} samples; at least {min_length} are needed")
    return np.ascontiguousarray(arr)


def batch_items(X, noun: str = "sequence", shape: str = "(T, D)", item_ndim: int = 2) -> list:
    """``X`` as the non-empty list of items a recogniser's batch call takes, each item still to
    be checked by the caller.  One bare item (an array of ``item_ndim`` dimensions) is refused
    with how to pass it: the contract's commonest mistake, which ``list()`` would otherwise
    split into rows.  ``noun``/``shape`` name the items in the messages ("segment", "(n, D)")."""
    if isinstance(X, np.ndarray) and X.ndim == item_ndim:
        raise InvalidSampleError(f"X must be a list of {shape} {noun}s (or a {item_ndim + 1}-D array); got one "
                                 f"{item_ndim}-D array (wrap a single {noun} in a list)")
    try:
        items = list(X)
    except TypeError:
        raise InvalidSampleError(f"X must be a list of {shape} {noun}s") from None
    if not items:
        raise InvalidSampleError(f"X is empty: give at least one {noun}")
    return items


def check_sequences(X, n_channels: int | None = None, min_length: int = 1) -> list[np.ndarray]:
    """A non-empty list of sequences, each checked by :func:`check_sequence`, all of one width."""
    items = batch_items(X)
    out = [check_sequence(x, n_channels, min_length, what=f"sequence {i}") for i, x in enumerate(items)]
    widths = {a.shape[1] for a in out}
    if len(widths) > 1:
        raise FeatureCountError(f"sequences have different channel counts {sorted(widths)}")
    return out


def check_labels(y, n: int) -> list:
    """``y`` as a list of ``n`` hashable labels (kept as given)."""
    try:
        labels = list(y)
    except TypeError:
        raise TrainingDataError("y must be a sequence of labels") from None
    if len(labels) != n:
        raise TrainingDataError(f"{len(labels)} labels for {n} sequences")
    for lab in labels:
        try:
            hash(lab)
        except TypeError:
            raise TrainingDataError(f"label {lab!r} is not hashable") from None
        if isinstance(lab, float) and not np.isfinite(lab):
            raise TrainingDataError("a label is NaN or infinite")
    return [lab.item() if isinstance(lab, np.generic) else lab for lab in labels]


class SequenceRecogniser(ClassifierMixin, BaseEstimator):
    """Base class of sequence recognisers: input checks, label bookkeeping, ``predict`` from
    ``predict_proba``.

    A subclass implements ``_fit(sequences, labels)`` (labels as indices into ``classes_``) and
    ``_predict_proba(sequences) -> (n, n_classes)``; it may override ``predict`` when its decision
    is not the most probable class (for example a null class).  ``min_length`` is the shortest
    sequence it accepts.
    """

    min_length: int = 1

    # -- to implement ------------------------------------------------------------------------
    def _fit(self, sequences: list[np.ndarray], y_index: np.ndarray) -> None:  # pragma: no cover
        raise NotImplementedError

    def _predict_proba(self, sequences: list[np.ndarray]) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    # -- the contract --------------------------------------------------------------------------
    def fit(self, X: Sequence, y: Sequence) -> "SequenceRecogniser":
        sequences = check_sequences(X, min_length=self._min_length())
        labels = check_labels(y, len(sequences))
        classes = _ordered_unique(labels)
        if len(classes) < 2:
            raise TrainingDataError("fit needs sequences of at least two classes")
        index = {c: i for i, c in enumerate(classes)}
        self._fit(sequences, np.array([index[c] for c in labels]))
        self.classes_ = np.array(classes, dtype=object) if _mixed(classes) else np.array(classes)
        self.n_channels_ = sequences[0].shape[1]
        return self

    def predict_proba(self, X: Sequence) -> np.ndarray:
        sequences = self._checked(X)
        proba = np.asarray(self._predict_proba(sequences), dtype=float)
        return proba / proba.sum(axis=1, keepdims=True)

    def predict(self, X: Sequence) -> np.ndarray:
        proba = self.predict_proba(X)
        return self.classes_[np.argmax(proba, axis=1)]

    # -- helpers -------------------------------------------------------------------------------
    def _min_length(self) -> int:
        return int(getattr(self, "min_length", 1) or 1)

    def _checked(self, X) -> list[np.ndarray]:
        if not hasattr(self, "classes_"):
            raise NotFittedError(f"{type(self).__name__} is not fitted: call fit first")
        return check_sequences(X, self.n_channels_, self._min_length())


def _ordered_unique(labels: list) -> list:
    try:
        return sorted(set(labels))
    except TypeError:  # labels of mixed types: keep first-seen order
        return list(dict.fromkeys(labels))


def _mixed(classes: list) -> bool:
    return len({type(c) for c in classes}) > 1
