"""Online recognition with the dynamic gesture library (seed 000 §2.4, Fig. 3 and Fig. 7).

Workflow of one record:

1. ``recognise(record)``: forward log-likelihoods, winner and CI.  A *bad result* -- CI below
   ``min_confidence``, or a gesture the caller says is not valid in the current protocol stage
   -- is reported as such and never updates the library.  Otherwise the recognition is
   *pending*: the surgeon may still object.
2. ``correct(label=None)``: the surgeon's voice command "that was wrong / not a gesture".  The
   pending update is dropped (p = 0), the library is unchanged, and the record can be
   relabelled (kept in ``relabelled_`` for a later retraining).
3. ``confirm()`` -- or simply the next ``recognise`` (no objection) -- applies eq. (10)-(11)
   with the weight p chosen by the policy (none, fixed p, or SARSA on the CI).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gestures.errors import EmptyLibraryError, GestureError, UnknownGestureError
from gestures.hals.confidence import confidence_index
from gestures.hals.library import GestureLibrary, Recognition
from gestures.hals.online_update import updated_model
from gestures.hals.sarsa import NoUpdate


@dataclass
class Outcome:
    """What happened to one record."""

    recognition: Recognition
    status: str                 # "pending", "updated", "kept" (p = 0), "corrected", "bad"
    reason: str = ""
    p: float = 0.0
    relabel: str | None = None

    @property
    def label(self) -> str:
        return self.recognition.label

    @property
    def confidence(self) -> float:
        return self.recognition.confidence


@dataclass
class OnlineRecogniser:
    """A gesture library that keeps learning from the surgeon's confirmed gestures."""

    library: GestureLibrary
    policy: object = field(default_factory=NoUpdate)
    min_confidence: float = 0.05
    log_: list = field(default_factory=list, init=False)
    relabelled_: list = field(default_factory=list, init=False)
    _pending: Outcome | None = field(default=None, init=False, repr=False)
    _pending_record: object = field(default=None, init=False, repr=False)
    _before: dict = field(default_factory=dict, init=False, repr=False)  # gesture -> model before its last update

    def __post_init__(self):
        self.library._check_fitted()
        if not 0.0 <= self.min_confidence <= 1.0:
            raise GestureError("min_confidence must lie in [0, 1]")

    def recognise(self, record, valid_gestures=None) -> Outcome:
        """Recognise a record; the previous pending one is confirmed first (no objection)."""
        recognition = self.library.recognise(record)   # validates before any state change
        if valid_gestures is not None:
            unknown = set(valid_gestures) - set(self.library.classes_.tolist())
            if unknown:
                raise UnknownGestureError(f"unknown gesture(s) {sorted(unknown)} in the stage")
        self.confirm()
        if recognition.confidence < self.min_confidence:
            outcome = Outcome(recognition, "bad",
                              f"confidence {recognition.confidence:.2f} below "
                              f"{self.min_confidence:.2f}")
        elif valid_gestures is not None and recognition.label not in valid_gestures:
            outcome = Outcome(recognition, "bad",
                              f"{recognition.label} is not valid in the current stage")
        else:
            outcome = Outcome(recognition, "pending")
            self._pending, self._pending_record = outcome, record
        self.log_.append(outcome)
        return outcome

    def confirm(self) -> Outcome | None:
        """Apply the pending update (eq. (10)-(11)) with the policy's weight p."""
        outcome = self._pending
        if outcome is None:
            return None
        label = outcome.recognition.label
        baseline = self._baseline(outcome.recognition)
        # a policy rewarded by CI gain also gets the CI without the last update (others: as before)
        p = float(self.policy.choose(outcome.confidence, label) if baseline is None
                  else self.policy.choose(outcome.confidence, label, baseline))
        if p > 0.0:
            hmm = self.library.model(label)
            self._before[label] = hmm
            new = updated_model(hmm, outcome.recognition.symbols, p,
                                self.library.emission_floor)
            self.library.replace_model(label, new)
            outcome.status, outcome.p = "updated", p
        else:
            outcome.status = "kept"
        self._pending, self._pending_record = None, None
        return outcome

    def _baseline(self, recognition) -> float | None:
        """The record's CI had its gesture's last update not been made (None: never updated);
        only a policy rewarded by CI gain needs it."""
        if getattr(self.policy, "reward", "ci") != "gain" or recognition.label not in self._before:
            return None
        ll = dict(recognition.log_likelihoods)
        ll[recognition.label] = self._before[recognition.label].log_likelihood(recognition.symbols)
        return confidence_index(list(ll.values()))

    def correct(self, label: str | None = None) -> Outcome:
        """The last record was misrecognised or unintended: p = 0, optionally relabel it."""
        last = self._pending or (self.log_[-1] if self.log_ else None)
        if last is None:
            raise EmptyLibraryError("nothing to correct: no record was recognised yet")
        if label is not None and label not in set(self.library.classes_.tolist()):
            raise UnknownGestureError(
                f"cannot relabel as {label!r}; known gestures: {', '.join(map(str, self.library.classes_))}")
        if last.status in ("updated", "kept"):
            raise GestureError("the last record was already confirmed; correct it before the "
                               "next gesture is recognised")
        record = self._pending_record
        if label is not None:
            self.relabelled_.append((last.recognition.symbols, label, record))
        last.status, last.p, last.relabel = "corrected", 0.0, label
        self._pending, self._pending_record = None, None
        return last
