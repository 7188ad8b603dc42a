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


# -- one procedure, ready to tick ---------------------------------------------------------------
#: Surgeon ``n`` (1-based) is the glove simulator's ``Surgeon(SURGEON_SEED_BASE + n)``; the tests
#: never use these surgeons (they run on synthetic libraries), so every surgeon is held out.
SURGEON_SEED_BASE = 12_000
MAX_SURGEON = 10_000


def check_surgeon(number: Any) -> int:
    if isinstance(number, bool) or not isinstance(number, (int, np.integer)) or not 1 <= number <= MAX_SURGEON:
        from .protocol_file import ProtocolError
        raise ProtocolError(f"unknown surgeon {number!r}: surgeons are numbered 1 to {MAX_SURGEON}")
    return int(number)


def trained_surgeon(number: int, repetitions: int = 30):
    """``(surgeon, library, segmenter)``: surgeon ``number`` after the training session that built
    their own library (the procedure is a later session: see :func:`procedure_session`)."""
    from gestures.glove.simulator import Surgeon
    from gestures.glove.training import train_surgeon_library

    number = check_surgeon(number)
    surgeon = Surgeon(SURGEON_SEED_BASE + number)
    library, segmenter = train_surgeon_library(surgeon, repetitions, random_state=number)
    return surgeon, library, segmenter


def procedure_session(surgeon: Any, seed: int) -> Any:
    """A copy of a trained ``surgeon`` on another day (seeded): the procedure's session."""
    import copy

    day = copy.deepcopy(surgeon)
    day.rng = np.random.default_rng([SURGEON_SEED_BASE, int(seed)])
    day.new_session()
    return day


@dataclass
class Procedure:
    """Everything one protocol run needs: the working memory, its surgeon and the compiled tree."""

    memory: WorkingMemory
    surgeon: ScriptedSurgeon
    root: Any


def prepare_procedure(semantic: Any, protocol: Any, surgeon: Any, library: Any, segmenter: Any, seed: int,
                      clock: Any, registry: Any = None, emergency_stop_at: float | None = None,
                      echo: bool = False) -> Procedure:
    """The surgeon's library (a copy: the procedure updates it online), the reacting scripted
    surgeon on the procedure's session, the working memory and the protocol's tree."""
    import copy

    from gestures.hals import SarsaWeight, StreamingRecogniser

    from .protocol import compile_protocol

    day = procedure_session(surgeon, seed)
    scripted = ScriptedSurgeon(day, seed, emergency_stop_at=emergency_stop_at)
    policy = SarsaWeight(weights=semantic.weights, ci_groups=semantic.ci_groups, random_state=seed)
    memory = WorkingMemory(semantic, protocol, StreamingRecogniser(copy.deepcopy(library), segmenter), clock,
                           feed=scripted, policy=policy, echo=echo)
    scripted.attach(memory)
    return Procedure(memory, scripted, compile_protocol(protocol, memory, registry))


def score_procedure(procedure: Procedure) -> dict:
    """The run's protocol figures against the ground truth of the glove stream.

    ``gestures_true``: the gestures the hand made (intended, made); ``wrong_actions``: stages
    entered on a record that was not the trigger gesture (a misrecognition the robot acted on);
    ``recognition``: of the records that covered a real gesture, how many were recognised as it.
    """
    memory, scripted = procedure.memory, procedure.surgeon
    truth = [(r, scripted.truth_of(r.start, r.end)) for r in memory.records]
    wrong = [r for r, t in truth if r.status == "accepted" and t != r.label]
    real = [(r, t) for r, t in truth if t not in (None, "unintended")]
    stage_latency = [e["start"] - e["gesture_end"] for e in memory.stage_log if e["gesture_end"] is not None]
    out = memory.summary()
    out.update({
        "gestures_true": [{"intended": i, "made": m, "t": round(t, 3)} for i, m, t in scripted.performed],
        "wrong_gestures_made": sum(i != m for i, m, _ in scripted.performed),
        "unintended_movements": sum(1 for label, *_ in scripted.glove.truth if label == "unintended"),
        "records": len(memory.records),
        "records_of_gestures": len(real),
        "records_recognised_right": sum(r.label == t for r, t in real),
        "records_of_unintended": sum(t == "unintended" for _, t in truth),
        "wrong_actions": len(wrong),
        "corrections_given": len(scripted.corrections),
        "stage_latency_s": stage_latency,
        "recognition_latency_s": [r.recognised_at - r.end for r in memory.records],
    })
    return out
