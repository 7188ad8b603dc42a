"""The procedural memory of seed 000 (Table 2, Fig. 3): production rules PR1-PR6 as a py_trees tree.

:func:`compile_protocol` turns a protocol of the semantic memory (:mod:`planners.protocol_file`)
into one tree::

    Fallback "KidneyResection"
      ReactiveSequence "procedure"                    re-checked from the top at every tick
        Perceive                                      PR1: new glove records are recognised
        EmergencyStopClear                            an e-stop fails here -> everything below is halted
        Sequence "stages"
          AwaitTrigger stage=1                        PR6: wait (RUNNING) for stage 1's trigger
          SubTree Stage1                              one SubTree per stage
            Sequence
              EnterStage stage=1                      PR2: the stage is updated
              ChooseWeight                            PR3: p chosen by the RL algorithm (SARSA)
              UpdateLibrary                           PR4: the library updated with p (eq. (10)-(11))
              Parallel success_count=1 "actions"      PR5: the stage's actions
                Sequence "tool"                         the tool's actions in order, then
                  InsertInstrument ... AwaitTrigger stage=2   PR6 again: wait for the next trigger
                Sequence "camera"                       the endoscope (follows while the tool works)
          SubTree Stage2 ...
      SafeStop                                        the procedure failed (e-stop or a skill): both
                                                      arms halted, the tree ends in FAILURE

A stage therefore lasts from its trigger until the next stage's trigger has been accepted: the
camera keeps following while the protocol waits.  The last stage ends when its actions end.

The working memory (:class:`WorkingMemory`, seed §2.2.3) is what the leaves share: the glove
stream through the surgeon's gesture library, the perceived events, the stage, the record
that moved it, the messages to the surgeon and the logs.  The bad-result path of Fig. 3:

* a record whose gesture is not the one the next stage waits for, or whose CI is below the
  protocol's ``ci_threshold``, is a *bad result*: nothing moves, the surgeon gets a message
  (printed when ``echo`` is on, and in :attr:`WorkingMemory.messages`), the protocol waits on;
* a record made while the next stage waits for a perceived event (an instrument insertion) is
  *unanswered*: no gesture is valid then and none is asked for, so it is logged and counted
  (``records_unanswered``) but moves nothing and sends no message (docs/protocol.md);
* a valid record becomes the *candidate*; the robot acts on it only after ``confirmation_s``
  without an objection.  The surgeon's correction (the seed's voice command; a
  ``correction`` event) drops it: relabelled, p = 0 (the library is not updated), no action;
* an ``emergency_stop`` event makes ``EmergencyStopClear`` fail at the next tick: the reactive
  sequence halts every running action in that same tick (a halted skill cancels its motion),
  and ``SafeStop`` halts both arms through the callbacks in :attr:`WorkingMemory.halt_callbacks`.

Perceived events: the tool arm's ``InsertInstrument`` reports each insertion on the blackboard
(:data:`INSERTED_EVENT_KEY`), which ``Perceive`` reads; a scene may also call
:meth:`WorkingMemory.instrument_inserted`.

The leaves get the working memory at set-up (``tree.setup(memory=wm, ...)``, as the endoscope
behaviours get their rig) or from :func:`compile_protocol`.  Times are the tree clock's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Protocol as TypingProtocol

import numpy as np
import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation

from behaviours.bt.blackboard import ROOT
from behaviours.bt.controls import Fallback, ReactiveSequence, Sequence
from behaviours.bt.parallel import Parallel
from behaviours.bt.subtree import SubTree, subtree_scope
from behaviours.ports import PortSpecMixin
from behaviours.registry import REGISTRY, NodeKind, Port, register

from .protocol_file import Protocol, ProtocolError, SemanticMemory, Stage

__all__ = ["run_procedure", "INSERTED_EVENT_KEY", "SurgeryEvent", "Record", "WorkingMemory", "compile_protocol", "PROTOCOL_NODES", "EVENT_KINDS",
           "Perceive", "EmergencyStopClear", "AwaitTrigger", "EnterStage", "ChooseWeight", "UpdateLibrary",
           "SafeStop"]

#: The discrete events of the surgeon's and the scene's stream.
EVENT_KINDS = ("correction", "instrument_inserted", "emergency_stop")
#: Where the tool arm's ``InsertInstrument`` behaviour reports an insertion on the blackboard:
#: ``{"instrument": name, "time": s, "count": n}``, a new value per insertion.  ``Perceive``
#: turns each new value into an ``instrument_inserted`` event.
INSERTED_EVENT_KEY = "/tool/inserted"


@dataclass(frozen=True)
class SurgeryEvent:
    """A discrete event at stream time ``t``: the surgeon's correction (``value``: the gesture it
    really was, or ``None`` for "no gesture"), an instrument inserted (``value``: which), an
    emergency stop."""

    t: float
    kind: str
    value: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in EVENT_KINDS:
            raise ProtocolError(f"unknown event kind {self.kind!r} (kinds: {', '.join(EVENT_KINDS)})")


class Feed(TypingProtocol):
    """Where perception reads from: glove samples and discrete events, in time order."""

    def samples_until(self, t: float) -> Iterable[tuple[float, np.ndarray]]: ...

    def events_until(self, t: float) -> Iterable[SurgeryEvent]: ...


@dataclass
class Record:
    """One recognised glove record and what the protocol made of it."""

    label: str
    ci: float
    start: float
    end: float
    recognised_at: float
    symbols: np.ndarray = field(repr=False, default=None)
    status: str = "candidate"      # candidate, accepted, corrected, bad, superseded, unanswered
    reason: str = ""
    stage_awaited: int | None = None
    p: float | None = None
    relabel: str | None = None
    corrected_at: float | None = None

    def summary(self) -> dict:
        return {"gesture": self.label, "ci": round(float(self.ci), 4), "start": round(self.start, 3),
                "end": round(self.end, 3), "recognised_at": round(self.recognised_at, 3), "status": self.status,
                "reason": self.reason, "stage_awaited": self.stage_awaited, "p": self.p, "relabel": self.relabel}


class WorkingMemory:
    """The working memory of one procedure: perception in, the state the production rules share.

    Parameters
    ----------
    semantic : the file's semantic memory (S5, S6, ``ci_threshold``, ``confirmation_s``).
    protocol : the protocol being run.
    stream : a :class:`gestures.hals.StreamingRecogniser` over the surgeon's plain
        :class:`~gestures.hals.GestureLibrary` (the protocol judges validity and confidence itself).
    policy : chooses p (PR3): ``choose(ci, gesture) -> p``; default SARSA with S5 and S6.
    clock : anything with ``now()`` (the tree's clock).
    feed : the glove and event source (:class:`Feed`); more events can be :meth:`post`-ed.
    echo : print every message to the surgeon.
    """

    def __init__(self, semantic: SemanticMemory, protocol: Protocol, stream: Any, clock: Any, feed: Any = None,
                 policy: Any = None, echo: bool = False) -> None:
        library = stream.library
        missing = [g for g in protocol.gestures if g not in set(map(str, library.classes_))]
        if missing:
            raise ProtocolError(f"protocol {protocol.name}: the surgeon's gesture library does not know "
                                f"{', '.join(missing)} (it knows {', '.join(map(str, library.classes_))})")
        if policy is None:
            from gestures.hals import SarsaWeight
            policy = SarsaWeight(weights=semantic.weights, ci_groups=semantic.ci_groups, random_state=0)
        self.semantic, self.protocol, self.stream, self.library = semantic, protocol, stream, library
        self.clock, self.feed, self.policy, self.echo = clock, feed, policy, echo
        self.stage = 0                           # 0: before the first stage
        self.records: list[Record] = []
        self.candidate: Record | None = None     # valid, waiting out the confirmation time
        self.accepted: Record | None = None      # the record that moved the protocol into the stage
        self.pending_trigger: Record | SurgeryEvent | None = None
        self.waiting_for: int | None = None      # the stage an AwaitTrigger is waiting for now
        self._inserted_seen: tuple | None = None
        value = py_trees.blackboard.Blackboard.storage.get(INSERTED_EVENT_KEY)
        if isinstance(value, dict):              # an insertion from before this procedure is not news
            self._inserted_seen = (value.get("count"), value.get("time"), value.get("instrument"))
        self.inserted: list[SurgeryEvent] = []   # instrument insertions not yet consumed
        self.posted: list[SurgeryEvent] = []     # events posted by the scene or stand-ins
        self.events: list[SurgeryEvent] = []     # every discrete event seen
        self.messages: list[tuple[float, str]] = []
        self.log: list[tuple[float, str]] = []
        self.stage_log: list[dict] = []
        self.listeners: list[Callable[[str, Any], None]] = []
        self.halt_callbacks: list[Callable[[], Any]] = []
        self.estop_at: float | None = None
        self.halted_at: float | None = None
        self.failure_reason: str | None = None
        self.relabelled_: list[tuple[np.ndarray, str | None]] = []

    # -- time, messages ----------------------------------------------------------------------
    def now(self) -> float:
        return float(self.clock.now())

    def note(self, text: str) -> None:
        self.log.append((self.now(), text))

    def tell_surgeon(self, text: str) -> None:
        """A message to the surgeon (the seed's voice message): logged, and printed if echo is on."""
        t = self.now()
        self.messages.append((t, text))
        self.log.append((t, "message: " + text))
        if self.echo:
            print(f"[{t:7.2f} s] robot: {text}", flush=True)

    def _announce(self, what: str, payload: Any) -> None:
        for listener in list(self.listeners):
            listener(what, payload)

    @property
    def next_stage(self) -> Stage | None:
        n = self.stage + 1
        return self.protocol.stage(n) if n <= len(self.protocol.stages) else None

    # -- PR1: perception ---------------------------------------------------------------------
    def post(self, event: SurgeryEvent) -> None:
        """An event from the scene (an instrument inserted) or from a test, seen at the next tick."""
        self.posted.append(event)

    def instrument_inserted(self, instrument: str, t: float | None = None) -> None:
        """The scene (or the tool arm's skill) saw ``instrument`` inserted through the trocar."""
        self.post(SurgeryEvent(self.now() if t is None else float(t), "instrument_inserted", str(instrument)))

    def perceive(self) -> int:
        """Recognise every glove record and take every event up to now; returns how many came."""
        now = self.now()
        items: list[tuple[float, int, Any]] = []
        if self.feed is not None:
            for t, sample in self.feed.samples_until(now):
                for ev in self.stream.push(t, sample):
                    items.append((t, 0, ev))
            items.extend((e.t, 1, e) for e in self.feed.events_until(now))
        self._read_blackboard(now)
        due = [e for e in self.posted if e.t <= now]
        self.posted = [e for e in self.posted if e.t > now]
        items.extend((e.t, 1, e) for e in due)
        for _, kind, item in sorted(items, key=lambda x: (x[0], x[1])):
            if kind == 0:
                self._judge(item)
            else:
                self._event(item)
        return len(items)

    def _read_blackboard(self, now: float) -> None:
        """An insertion the tool arm reported on the blackboard (:data:`INSERTED_EVENT_KEY`)."""
        value = py_trees.blackboard.Blackboard.storage.get(INSERTED_EVENT_KEY)
        if not isinstance(value, dict) or "instrument" not in value:
            return
        stamp = (value.get("count"), value.get("time"), value.get("instrument"))
        if stamp == self._inserted_seen:
            return
        self._inserted_seen = stamp
        t = value.get("time")
        self.post(SurgeryEvent(float(t) if isinstance(t, (int, float)) and t <= now else now, "instrument_inserted",
                               str(value["instrument"])))

    def _judge(self, event: Any) -> None:
        """Fig. 3: a valid record becomes the candidate; anything else is a bad result."""
        nxt = self.next_stage
        rec = Record(str(event.label), float(event.confidence), float(event.start), float(event.end), self.now(),
                     event.details.get("symbols"), stage_awaited=None if nxt is None else nxt.number)
        self.records.append(rec)
        if nxt is not None and not nxt.trigger.is_gesture:
            # Fig. 3 judges a record against the gestures valid in the stage; while the protocol
            # waits for a perceived event no gesture is valid and none is asked for, so there is
            # nothing to repeat: the record is logged, not answered (no message, no action)
            rec.status = "unanswered"
            rec.reason = (f"{rec.label} recognised while stage {self.stage} waits for the "
                          f"{nxt.trigger.describe()}; no gesture is valid now")
            self.note(f"record {rec.label} (CI {rec.ci:.2f}) not answered: {rec.reason}")
            self._announce("unanswered", rec)
            return
        if nxt is None or rec.label != nxt.trigger.gesture:
            rec.status = "bad"
            wanted = ("nothing more" if nxt is None else f"the {nxt.trigger.describe()}")
            rec.reason = f"{rec.label} is not valid now: stage {self.stage} waits for {wanted}"
        elif rec.ci < self.semantic.ci_threshold:
            rec.status = "bad"
            rec.reason = (f"{rec.label} recognised with CI {rec.ci:.2f}, below the threshold "
                          f"{self.semantic.ci_threshold:.2f}")
        elif self.candidate is not None:
            rec.status, rec.reason = "superseded", "a recognised gesture is already waiting for confirmation"
            self.note(f"record {rec.label} ignored: {rec.reason}")
            return
        if rec.status == "bad":
            self.tell_surgeon(f"bad result: {rec.reason}; doing nothing, please repeat the gesture")
            self._announce("bad", rec)
            return
        self.candidate = rec
        self.note(f"recognised {rec.label} (CI {rec.ci:.2f}) for stage {nxt.number}; acting in "
                  f"{self.semantic.confirmation_s:g} s unless corrected")
        self._announce("recognised", rec)

    def _event(self, event: SurgeryEvent) -> None:
        self.events.append(event)
        if event.kind == "emergency_stop":
            if self.estop_at is None:
                self.estop_at = event.t
                self.note("emergency stop")
                self._announce("emergency_stop", event)
        elif event.kind == "instrument_inserted":
            self.inserted.append(event)
            self.note(f"perceived: {event.value} inserted")
        elif event.kind == "correction":
            self._correct(event)

    def _correct(self, event: SurgeryEvent) -> None:
        """The surgeon's correction: the candidate is relabelled and never updates the library (p = 0)."""
        if event.value is not None and event.value not in set(map(str, self.library.classes_)):
            self.note(f"correction to unknown gesture {event.value!r} ignored")
            return
        rec = self.candidate
        if rec is None:
            late = next((r for r in reversed(self.records) if r.status == "accepted"), None)
            self.note("correction with nothing waiting for confirmation" +
                      (f" (the last accepted record, {late.label}, was already acted on)" if late else ""))
            if late is not None and late.relabel is None:
                late.relabel, late.corrected_at = event.value, event.t
            return
        rec.status, rec.p, rec.relabel, rec.corrected_at = "corrected", 0.0, event.value, event.t
        self.relabelled_.append((rec.symbols, event.value))
        self.candidate = None
        what = event.value if event.value is not None else "no gesture"
        self.tell_surgeon(f"corrected: that was {what}, not {rec.label}; doing nothing, waiting for the gesture")

    # -- the rules' effects ------------------------------------------------------------------
    def take_trigger(self, number: int) -> Record | SurgeryEvent | None:
        """The trigger of stage ``number`` if it has been seen (and confirmed), else ``None``."""
        stage = self.protocol.stage(number)
        if stage.trigger.is_gesture:
            rec = self.candidate
            if rec is None or rec.stage_awaited != number \
                    or self.now() < rec.recognised_at + self.semantic.confirmation_s:
                return None
            rec.status, self.candidate, self.accepted = "accepted", None, rec
            return rec
        for event in self.inserted:
            if event.value == stage.trigger.value:
                self.inserted.remove(event)
                self.accepted = None
                return event
        return None

    def enter_stage(self, number: int, trigger: Any) -> None:
        now = self.now()
        if self.stage_log:
            self.stage_log[-1]["end"] = now
        stage = self.protocol.stage(number)
        entry = {"stage": number, "name": stage.name, "trigger": stage.trigger.describe(), "start": now, "end": None,
                 "gesture": None, "ci": None, "gesture_start": None, "gesture_end": None}
        if isinstance(trigger, Record):
            entry.update(gesture=trigger.label, ci=trigger.ci, gesture_start=trigger.start, gesture_end=trigger.end)
        self.stage_log.append(entry)
        self.stage = number
        self.note(f"stage {number} ({stage.name}) entered on the {stage.trigger.describe()}")
        self._announce("stage", number)

    def finish(self) -> None:
        if self.stage_log and self.stage_log[-1]["end"] is None:
            self.stage_log[-1]["end"] = self.now()

    def halt_arms(self, reason: str) -> None:
        self.failure_reason = self.failure_reason or reason
        for halt in self.halt_callbacks:
            halt()
        self.halted_at = self.now()
        self.note(f"both arms halted: {reason}")

    def summary(self) -> dict:
        """What happened, for a run's JSON."""
        return {"stages_completed": self.stage if self.failure_reason is None else max(self.stage - 1, 0),
                "stage": self.stage, "stage_log": [dict(e) for e in self.stage_log],
                "gestures_recognised": [r.summary() for r in self.records],
                "bad_results": sum(r.status == "bad" for r in self.records),
                "corrections": sum(r.status == "corrected" for r in self.records),
                "records_unanswered": sum(r.status == "unanswered" for r in self.records),
                "messages": [{"t": round(t, 3), "text": m} for t, m in self.messages],
                "emergency_stop_at": self.estop_at, "halted_at": self.halted_at,
                "failure_reason": self.failure_reason}


# -- the leaves -------------------------------------------------------------------------------
class _ProtocolLeaf(PortSpecMixin, py_trees.behaviour.Behaviour):
    """A production rule's leaf: reads and writes the working memory given at set-up."""

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or type(self).__name__, behaviour_class_name=behaviour_class_name)
        self.memory: WorkingMemory | None = None
        self.setup_ports({})

    def setup(self, **kwargs: Any) -> None:
        if kwargs.get("memory") is not None:
            self.memory = kwargs["memory"]

    def wm(self) -> WorkingMemory:
        if self.memory is None:
            raise ProtocolError(f"{self.name}: no working memory (set the tree up with memory=...)")
        return self.memory


class _StageLeaf(_ProtocolLeaf):
    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None, *, stage: int = 1) -> None:
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.stage = int(stage)


class Perceive(_ProtocolLeaf):
    """PR1: push the glove samples since the last tick through the recogniser, take the events."""

    asynchronous = False

    def update(self) -> Status:
        wm = self.wm()
        said = len(wm.messages)
        n = wm.perceive()
        told = "; ".join(text for _, text in wm.messages[said:])
        # what the surgeon was just told is the feedback (shown by ascii_tree and the like)
        self.feedback_message = told or (f"{n} new records/events" if n else "nothing new")
        return Status.SUCCESS


class EmergencyStopClear(_ProtocolLeaf):
    """SUCCESS while no emergency stop was given; FAILURE (and so a halt of everything) after."""

    asynchronous = False

    def update(self) -> Status:
        at = self.wm().estop_at
        if at is None:
            self.feedback_message = "no emergency stop"
            return Status.SUCCESS
        self.feedback_message = f"emergency stop at {at:.2f} s"
        return Status.FAILURE


class AwaitTrigger(_StageLeaf):
    """PR6 until the stage's trigger is seen and confirmed: RUNNING, saying what it waits for."""

    def update(self) -> Status:
        wm = self.wm()
        stage = wm.protocol.stage(self.stage)
        trigger = wm.take_trigger(self.stage)
        wm.waiting_for = self.stage if trigger is None else None
        if trigger is None:
            c = wm.candidate
            self.feedback_message = (f"waiting for stage {self.stage}'s {stage.trigger.describe()}" +
                                     (f" ({c.label} recognised, confirming)" if c is not None else ""))
            return Status.RUNNING
        wm.pending_trigger = trigger
        self.feedback_message = f"stage {self.stage} triggered by the {stage.trigger.describe()}"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if self.memory is not None and self.memory.waiting_for == self.stage:
            self.memory.waiting_for = None


class EnterStage(_StageLeaf):
    """PR2: the protocol's stage becomes this one (logged with its trigger)."""

    def update(self) -> Status:
        wm = self.wm()
        wm.enter_stage(self.stage, getattr(wm, "pending_trigger", None))
        self.feedback_message = f"stage {self.stage}"
        return Status.SUCCESS


class ChooseWeight(_ProtocolLeaf):
    """PR3: p = RL_algorithm(CI) for the record that moved the protocol (nothing for an event)."""

    def update(self) -> Status:
        wm = self.wm()
        rec = wm.accepted
        if rec is None or rec.p is not None:
            self.feedback_message = "no gesture record to learn from (event trigger)"
            return Status.SUCCESS
        rec.p = float(wm.policy.choose(rec.ci, rec.label))
        self.feedback_message = f"p = {rec.p:g} for CI {rec.ci:.2f}"
        return Status.SUCCESS


class UpdateLibrary(_ProtocolLeaf):
    """PR4: eq. (10)-(11) on the recognised gesture's model with the chosen p."""

    def update(self) -> Status:
        from gestures.hals.online_update import updated_model

        wm = self.wm()
        rec = wm.accepted
        if rec is None or not rec.p or rec.symbols is None:
            self.feedback_message = "library unchanged"
            return Status.SUCCESS
        lib = wm.library
        lib.replace_model(rec.label, updated_model(lib.model(rec.label), rec.symbols, rec.p, lib.emission_floor))
        wm.accepted = None
        self.feedback_message = f"library updated: {rec.label} with p = {rec.p:g}"
        return Status.SUCCESS


class SafeStop(_ProtocolLeaf):
    """The procedure failed: halt both arms, end in FAILURE saying why."""

    def update(self) -> Status:
        wm = self.wm()
        reason = (f"emergency stop at {wm.estop_at:.2f} s" if wm.estop_at is not None
                  else "a stage's action failed")
        wm.halt_arms(reason)
        wm.finish()
        self.feedback_message = f"safe state: arms halted ({reason})"
        return Status.FAILURE


_STAGE_PORT = Port("stage", type=int, static=True, minimum=1, description="the stage number (S2)")
PROTOCOL_NODES = {cls.__name__: cls for cls in (Perceive, EmergencyStopClear, AwaitTrigger, EnterStage,
                                                 ChooseWeight, UpdateLibrary, SafeStop)}
for _cls in PROTOCOL_NODES.values():
    if _cls.__name__ not in REGISTRY:
        register(_cls, kind=NodeKind.CONDITION if _cls is EmergencyStopClear else NodeKind.ACTION,
                 ports=[_STAGE_PORT] if issubclass(_cls, _StageLeaf) else ())


# -- the compiler -----------------------------------------------------------------------------
def _action_node(registry: Any, action: Any, where: str) -> py_trees.behaviour.Behaviour:
    ports = {k: str(v) for k, v in action.ports.items()}
    return registry.create(action.node, f"{action.describe()}", **ports)


def _stage_subtree(stage: Stage, last: bool, registry: Any) -> SubTree:
    k = stage.number
    tool = [_action_node(registry, a, f"stage {k}") for a in stage.tool_actions]
    if not last:
        tool.append(AwaitTrigger(f"wait for stage {k + 1}", stage=k + 1))
    camera = [_action_node(registry, a, f"stage {k}") for a in stage.camera_actions]
    branches = []
    if tool:
        branches.append(Sequence(f"stage {k} tool", tool))
    if camera:
        branches.append(Sequence(f"stage {k} camera", camera))
    actions = (Parallel(f"stage {k} actions", branches, success_count=1, failure_count=1) if len(branches) > 1
               else branches[0])
    body = Sequence(f"stage {k}: {stage.name}", [
        EnterStage(f"enter stage {k}", stage=k), ChooseWeight(f"choose p (stage {k})"),
        UpdateLibrary(f"update library (stage {k})"), actions])
    attrs = {"ID": f"Stage{k}", "name": f"Stage {k}", "_autoremap": "true"}
    return SubTree(body, attrs, scope=subtree_scope(ROOT, attrs, instance=k))


def compile_protocol(protocol: Protocol, memory: WorkingMemory | None = None, registry: Any = None
                     ) -> py_trees.behaviour.Behaviour:
    """The production rules of ``protocol`` as one tree (see the module docstring).

    ``registry`` builds the stage actions (default :data:`behaviours.registry.REGISTRY`);
    ``memory``, if given, is handed to the protocol's own leaves now (else at ``setup``)."""
    registry = REGISTRY if registry is None else registry
    stages = [AwaitTrigger("wait for stage 1", stage=1)]
    for i, stage in enumerate(protocol.stages):
        stages.append(_stage_subtree(stage, i == len(protocol.stages) - 1, registry))
    procedure = ReactiveSequence("procedure", [Perceive("perceive"), EmergencyStopClear("no emergency stop"),
                                               Sequence("stages", stages)])
    root = Fallback(protocol.name, [procedure, SafeStop("safe stop")])
    if memory is not None:
        for node in root.iterate():
            if isinstance(node, _ProtocolLeaf):
                node.memory = memory
    return root


def run_procedure(root: py_trees.behaviour.Behaviour, memory: WorkingMemory, clock: Any, *, tick_hz: float = 30.0,
                  timeout_s: float = 1800.0, on_tick: Callable[[float], Any] | None = None,
                  **setup: Any) -> Status:
    """Set the tree up and tick it at ``tick_hz`` of ``clock`` (a :class:`~behaviours.bt.clock.ManualClock`
    or anything with ``advance``) until it ends or ``timeout_s`` passes; ``on_tick(t)`` runs
    before every tick (a scene steps its physics there).  Returns the root's last status."""
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(memory=memory, clock=clock, **setup)
    dt = 1.0 / tick_hz
    while True:
        if on_tick is not None:
            on_tick(clock.now())
        root.tick_once()
        if root.status in (Status.SUCCESS, Status.FAILURE):
            break
        if clock.now() >= timeout_s:
            root.stop(Status.INVALID)
            memory.halt_arms(f"timeout: the procedure did not end within {timeout_s:g} s")
            break
        clock.advance(dt)
    memory.finish()
    return root.status
