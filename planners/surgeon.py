"""The scripted surgeon of a protocol run: what the surgeon does, seeded, and how they react.

The glove data come from the glove simulator (:mod:`gestures.glove.live`, the same surgeon whose
library was trained on an earlier session); this module decides, piece by piece, what the
hand does and which discrete events the surgeon gives:

* while the protocol waits for a gesture (an ``AwaitTrigger`` of a gesture stage is running and
  nothing is waiting for confirmation) the surgeon makes that stage's gesture, then pauses
  naturally; with :attr:`SurgeonScript.wrong_gesture_probability` the hand makes another of the
  protocol's gestures instead (a wrong gesture).  After a bad result the protocol still waits,
  so the surgeon simply makes the gesture again;
* otherwise (the robot works, an instrument is being inserted) the hand pauses; pauses hold
  the glove simulator's unintended movements (``Difficulty.unintended_probability``);
* when the system announces a recognised gesture that is not what the hand did (a
  misrecognition, or an unintended movement taken for a gesture) the surgeon corrects it
  (a ``correction`` event with the gesture really made, or none) after a reaction time drawn
  from :attr:`SurgeonScript.reaction_s`;
* optionally an emergency stop at a given time.

:data:`SCRIPT` holds the fixed settings; benchmarks use it as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gestures.glove.live import LiveGlove

from .protocol import SurgeryEvent, WorkingMemory

__all__ = ["SurgeonScript", "SCRIPT", "ScriptedSurgeon"]


@dataclass(frozen=True)
class SurgeonScript:
    """The scripted surgeon's fixed behaviour (never tuned by a benchmark)."""

    wrong_gesture_probability: float = 0.08   # an intended stage gesture comes out as another one
    reaction_s: tuple = (0.4, 0.9)            # announcement -> the surgeon's spoken correction
    wait_piece_s: float = 0.5                 # while a recognition is being confirmed: the hand rests


SCRIPT = SurgeonScript()


class ScriptedSurgeon:
    """Feed of a protocol run (``samples_until``, ``events_until``): a reacting, seeded surgeon.

    ``surgeon`` is a :class:`gestures.glove.simulator.Surgeon` already moved to the procedure's
    session; call :meth:`attach` with the run's working memory before the first tick.
    """

    def __init__(self, surgeon: Any, seed: int, script: SurgeonScript = SCRIPT,
                 emergency_stop_at: float | None = None) -> None:
        self.script = script
        self.rng = np.random.default_rng(seed)
        self.glove = LiveGlove(surgeon, self._decide)
        self.memory: WorkingMemory | None = None
        self.scheduled: list[SurgeryEvent] = []
        if emergency_stop_at is not None:
            self.scheduled.append(SurgeryEvent(float(emergency_stop_at), "emergency_stop"))
        self.performed: list[tuple[str, str, float]] = []   # (intended, made, start time)
        self.corrections: list[SurgeryEvent] = []
        self._last_was_gesture = False

    def attach(self, memory: WorkingMemory) -> None:
        self.memory = memory
        memory.listeners.append(self._heard)

    # -- the hand ---------------------------------------------------------------------------
    def _decide(self, t: float) -> tuple:
        wm = self.memory
        if self._last_was_gesture:
            self._last_was_gesture = False
            return ("pause", True)
        nxt = wm.next_stage if wm is not None else None
        waiting = wm is not None and wm.waiting_for is not None and nxt is not None \
            and nxt.number == wm.waiting_for and nxt.trigger.is_gesture
        if not waiting:
            return ("pause", True)
        if wm.candidate is not None:
            return ("rest", self.script.wait_piece_s)
        intended = nxt.trigger.gesture
        made = intended
        others = [g for g in wm.protocol.gestures if g != intended]
        if others and self.rng.random() < self.script.wrong_gesture_probability:
            made = others[int(self.rng.integers(len(others)))]
        self.performed.append((intended, made, t))
        self._last_was_gesture = True
        return ("gesture", made)

    # -- the voice ----------------------------------------------------------------------------
    def _heard(self, what: str, payload: Any) -> None:
        if what != "recognised":
            return
        truth = self.glove.truth_of(payload.start, payload.end)
        if truth == payload.label:
            return
        value = truth if truth in self.memory.protocol.gestures else None
        lo, hi = self.script.reaction_s
        event = SurgeryEvent(self.memory.now() + float(self.rng.uniform(lo, hi)), "correction", value)
        self.scheduled.append(event)
        self.corrections.append(event)

    # -- the feed -----------------------------------------------------------------------------
    def samples_until(self, t: float):
        return self.glove.samples_until(t)

    def events_until(self, t: float) -> list[SurgeryEvent]:
        due = sorted((e for e in self.scheduled if e.t <= t), key=lambda e: e.t)
        self.scheduled = [e for e in self.scheduled if e.t > t]
        return due

    def truth_of(self, start: float, end: float) -> str | None:
        return self.glove.truth_of(start, end)
