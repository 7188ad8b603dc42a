"""Hand-written perception for the protocol tests: gesture records and events at given times.

``HandWrittenFeed`` plays a list of ``("gesture", t, label, ci)`` and ``("event", t, kind, value)``
items: a gesture item is a record the recogniser reports at time ``t`` (its segment ends 0.5 s
earlier) with the given CI, its tags encoded by a real (small, synthetic) gesture library so
that the online update of PR4 has something to learn from.
"""

from __future__ import annotations

import numpy as np

from gestures.base import GestureEvent, Segment
from gestures.hals import GestureLibrary
from planners.protocol import SurgeryEvent
from tests import hals_synthetic

KIDNEY_NAMES = {"lift": "grabbing", "wave": "scissors", "pinch": "forceps"}


def synthetic_library(names=None, seed=3, per_class=8):
    """A small gesture library on the synthetic 3-channel records, labels renamed by ``names``."""
    names = names or {c: c for c in hals_synthetic.CLASSES}
    X, y = hals_synthetic.dataset(seed, per_class)
    lib = GestureLibrary(relevance=hals_synthetic.RELEVANCE, random_state=0).fit(X, [names[c] for c in y])
    return lib, {names[c]: hals_synthetic.record(np.random.default_rng(seed + 1), c) for c in hals_synthetic.CLASSES}


class HandWrittenStream:
    """Stands where the StreamingRecogniser stands: a sample is already the event to report."""

    def __init__(self, library):
        self.library = library

    def push(self, t, sample):
        return [sample]


class HandWrittenFeed:
    def __init__(self, items, library, records):
        self.gestures = []
        self.events = []
        for item in items:
            if item[0] == "gesture":
                _, t, label, ci = item
                symbols = library.encode(records[label])
                details = {"status": "ok", "reason": "", "log_likelihoods": {}, "symbols": symbols}
                self.gestures.append((t, GestureEvent(label, ci, t - 2.5, t - 0.5, 0.0, Segment(0, len(symbols)),
                                                      details)))
            else:
                _, t, kind, value = item
                self.events.append(SurgeryEvent(t, kind, value))

    def samples_until(self, t):
        due = [item for item in self.gestures if item[0] <= t]
        self.gestures = [item for item in self.gestures if item[0] > t]
        return due

    def events_until(self, t):
        due = [e for e in self.events if e.t <= t]
        self.events = [e for e in self.events if e.t > t]
        return due
