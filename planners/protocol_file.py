"""The semantic memory of seed 000 §2.2.1 as data: a versioned JSON protocol file.

A protocol file holds the six semantic units, so that a new surgical protocol is a new file,
not new code::

    {
      "format": "therblig-protocol", "version": 1,
      "description": "free text (optional)",
      "protocols": [                                              S1: <protocolId, protocolName>
        {"id": 1, "name": "KidneyResection", "title": "optional free text",
         "gesture_library": {"kind": "hals-glove",                S4: the gestures it uses
                             "gestures": ["grabbing", "scissors", "forceps"]},
         "stages": [                                              S2: <protocolId, stage, trigger>
           {"stage": 1, "name": "expose", "tool": "hand",
            "trigger": {"gesture": "grabbing"},                   a hand gesture of S4, or
                    or {"event": "instrument_inserted",           a perceived event
                        "instrument": "forceps"},
            "actions": {                                          S3: <protocolId, stage, action>
              "tool":   [{"node": "GraspTissue", "ports": {"target": "kidney"}}],
              "camera": [{"node": "EndoscopeFollow", "ports": {"target": "tool"}}]}}]}],
      "online_update": {"weights": [0.2, 0.3, 0.4, 0.5, 0.6],      S5: the choices of p
                        "ci_groups": [[0.0, 0.5], [0.5, 0.8], [0.8, 1.0]]},   S6
      "recognition": {"ci_threshold": 0.05, "confirmation_s": 1.5}
    }

Field by field:

* ``protocols[].id`` a positive integer and ``name`` an identifier (letters, digits, ``_``,
  ``-``), both unique in the file; ``title`` optional text.
* ``gesture_library.kind``: which recogniser reads the gestures (``hals-glove``: the
  per-surgeon HMM library of :mod:`gestures.hals`; the surgeon's own trained library file is
  bound at run time and must know every gesture listed).  ``gestures``: 1-32 distinct names.
* ``stages``: numbered 1, 2, ... in order.  Stage *k* is entered when its ``trigger`` is seen
  (S2 reads ``<protocol, stage_k, trigger_k>``: the trigger moves the protocol *into* stage
  *k*).  A gesture trigger names a gesture of ``gesture_library``.  An event trigger names a
  perceived event; the one event of this version is ``instrument_inserted`` with the
  ``instrument`` it reports, and some earlier stage must insert that instrument
  (an ``InsertInstrument`` action with that ``instrument`` port), or the trigger could never
  fire.  ``tool`` is Table 1's tool column (free text).
* ``actions.tool`` and ``actions.camera``: lists (possibly empty, at least one action in the
  stage) of ``{"node": TAG, "ports": {port: value}}``.  ``TAG`` must be a registered node type
  of :data:`behaviours.registry.REGISTRY` (or of the registry passed to the loader), an action,
  and ``ports`` must satisfy its entry (required ports given, no unknown port).  The tool's
  actions run in order; the camera's run in parallel with them (see :mod:`planners.protocol`).
* ``online_update.weights`` (S5): 1-10 distinct values in (0, 1); ``ci_groups`` (S6):
  ascending ``[low, high]`` pairs tiling [0, 1].
* ``recognition.ci_threshold``: a valid gesture with a CI below it is a bad result;
  ``confirmation_s``: how long after a valid recognition the robot waits for the surgeon's
  correction before it acts (the seed's voice command must come before the robot moves).

Loading (:func:`load_semantic_memory`, :func:`load_protocol`) checks every field and refuses
unknown keys (a typo never goes unnoticed); any fault raises :class:`ProtocolError` with one
line naming the file and the field (``kidney.json: protocols[0].stages[2].trigger: ...``).
Files are at most :data:`MAX_FILE_BYTES`; :func:`save_semantic_memory` writes atomically.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from common.errors import FileFormatError
from common.files import write_json

__all__ = ["ProtocolError", "Trigger", "Action", "Stage", "Protocol", "SemanticMemory", "FORMAT", "VERSION",
           "MAX_FILE_BYTES", "EVENTS", "PROTOCOLS_DIR", "shipped_protocols", "load_semantic_memory",
           "parse_semantic_memory", "load_protocol", "save_semantic_memory"]

FORMAT = "therblig-protocol"
VERSION = 1
#: The largest protocol file read [bytes].
MAX_FILE_BYTES = 1 << 20
MAX_STAGES = 100
MAX_ACTIONS = 50
MAX_GESTURES = 32
#: The perceived events a trigger may name, with the parameter each one reports.
EVENTS = {"instrument_inserted": "instrument"}
GESTURE_LIBRARY_KINDS = ("hals-glove",)
#: Where the protocols that ship with therblig live (``<name>.json``).
PROTOCOLS_DIR = Path(__file__).resolve().parent / "protocols"

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,63}$")


class ProtocolError(FileFormatError):
    """A protocol file that cannot be used: unreadable, malformed, inconsistent, or unknown."""


@dataclass(frozen=True)
class Trigger:
    """What moves the protocol into a stage: a hand gesture, or a perceived event."""

    gesture: str | None = None
    event: str | None = None
    value: str | None = None          # the event's parameter (the instrument inserted)

    @property
    def is_gesture(self) -> bool:
        return self.gesture is not None

    def describe(self) -> str:
        return f"{self.gesture} gesture" if self.is_gesture else f"{self.event} ({self.value})"

    def to_dict(self) -> dict:
        if self.is_gesture:
            return {"gesture": self.gesture}
        return {"event": self.event, EVENTS[self.event]: self.value}


@dataclass(frozen=True)
class Action:
    """One robot action of S3: a registered node tag and its port values."""

    node: str
    ports: Mapping[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        """``Clip(ureter, patient_1)``: the tag and its direct values (blackboard wiring left out)."""
        args = ", ".join(str(v) for v in self.ports.values() if not str(v).startswith("{"))
        return f"{self.node}({args})"

    def to_dict(self) -> dict:
        return {"node": self.node, "ports": dict(self.ports)}


@dataclass(frozen=True)
class Stage:
    """One stage of S2 with its actions of S3."""

    number: int
    name: str
    tool: str
    trigger: Trigger
    tool_actions: tuple[Action, ...] = ()
    camera_actions: tuple[Action, ...] = ()

    def to_dict(self) -> dict:
        return {"stage": self.number, "name": self.name, "tool": self.tool, "trigger": self.trigger.to_dict(),
                "actions": {"tool": [a.to_dict() for a in self.tool_actions],
                            "camera": [a.to_dict() for a in self.camera_actions]}}


@dataclass(frozen=True)
class Protocol:
    """One protocol of S1 with its gesture library (S4) and stages."""

    id: int
    name: str
    gestures: tuple[str, ...]
    stages: tuple[Stage, ...]
    title: str = ""
    library_kind: str = "hals-glove"

    def stage(self, number: int) -> Stage:
        return self.stages[number - 1]

    def to_dict(self) -> dict:
        out = {"id": self.id, "name": self.name}
        if self.title:
            out["title"] = self.title
        out["gesture_library"] = {"kind": self.library_kind, "gestures": list(self.gestures)}
        out["stages"] = [s.to_dict() for s in self.stages]
        return out


@dataclass(frozen=True)
class SemanticMemory:
    """The six semantic units of one file: S1-S4 in ``protocols``, S5 ``weights``, S6 ``ci_groups``."""

    protocols: tuple[Protocol, ...]
    weights: tuple[float, ...] = (0.2, 0.3, 0.4, 0.5, 0.6)
    ci_groups: tuple[tuple[float, float], ...] = ((0.0, 0.5), (0.5, 0.8), (0.8, 1.0))
    ci_threshold: float = 0.05
    confirmation_s: float = 1.5
    description: str = ""
    source: str = ""

    def protocol(self, key: int | str) -> Protocol:
        """A protocol by its id or name; :class:`ProtocolError` lists the known ones."""
        for p in self.protocols:
            if key == p.id or key == p.name:
                return p
        known = ", ".join(f"{p.id} {p.name}" for p in self.protocols)
        raise ProtocolError(f"{self.source or 'protocol file'}: no protocol {key!r} (known: {known})")

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"format": FORMAT, "version": VERSION}
        if self.description:
            out["description"] = self.description
        out["protocols"] = [p.to_dict() for p in self.protocols]
        out["online_update"] = {"weights": list(self.weights), "ci_groups": [list(g) for g in self.ci_groups]}
        out["recognition"] = {"ci_threshold": self.ci_threshold, "confirmation_s": self.confirmation_s}
        return out


# -- checking ---------------------------------------------------------------------------------
class _Checker:
    def __init__(self, source: str, registry: Any) -> None:
        self.source = source
        self.registry = registry

    def fail(self, where: str, message: str) -> None:
        raise ProtocolError(f"{self.source}: {where}: {message}" if where else f"{self.source}: {message}")

    def obj(self, value: Any, where: str, required: set[str], optional: set[str] = frozenset()) -> dict:
        if not isinstance(value, dict):
            self.fail(where, f"must be an object, got {type(value).__name__}")
        missing = sorted(required - set(value))
        if missing:
            self.fail(where, f"missing field {', '.join(map(repr, missing))}")
        unknown = sorted(set(value) - required - set(optional))
        if unknown:
            allowed = ", ".join(sorted(required | set(optional)))
            self.fail(where, f"unknown field {', '.join(map(repr, unknown))} (fields: {allowed})")
        return value

    def array(self, value: Any, where: str, low: int, high: int) -> list:
        if not isinstance(value, list):
            self.fail(where, f"must be a list, got {type(value).__name__}")
        if not low <= len(value) <= high:
            self.fail(where, f"must hold {low} to {high} entries, holds {len(value)}")
        return value

    def text(self, value: Any, where: str, pattern: re.Pattern | None = None, max_len: int = 500) -> str:
        if not isinstance(value, str) or (pattern is None and len(value) > max_len):
            self.fail(where, f"must be text of at most {max_len} characters, got {value!r:.60}")
        if pattern is not None and not pattern.match(value):
            self.fail(where, f"{value!r:.60} is not a name (a letter, then letters, digits, '_' or '-'; at most 64)")
        return value

    def integer(self, value: Any, where: str, low: int = 1) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            self.fail(where, f"must be a whole number of at least {low}, got {value!r}")
        return value

    def number(self, value: Any, where: str, low: float, high: float, *, open_low: bool = False,
               open_high: bool = False) -> float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if ok:
            ok = (value > low if open_low else value >= low) and (value < high if open_high else value <= high)
        if not ok:
            span = f"{'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
            self.fail(where, f"must be a number in {span}, got {value!r}")
        return float(value)

    # -- the units ------------------------------------------------------------------------
    def action(self, value: Any, where: str) -> Action:
        from behaviours.registry import NodeKind

        self.obj(value, where, {"node"}, {"ports"})
        tag = value["node"]
        if not isinstance(tag, str):
            self.fail(where, f"node must be a tag (text), got {tag!r}")
        if tag not in self.registry:
            self.fail(where, f"action {tag!r} names no registered skill or node "
                             f"(known actions: {', '.join(sorted(t.id for t in self.registry.of_kind(NodeKind.ACTION)))})")
        entry = self.registry.get(tag)
        if entry.kind is not NodeKind.ACTION:
            self.fail(where, f"{tag!r} is a {entry.kind} node; a stage's action must be an action node")
        ports = value.get("ports", {})
        if not isinstance(ports, dict):
            self.fail(where, f"ports must be an object, got {type(ports).__name__}")
        for name, port_value in ports.items():
            if isinstance(port_value, bool) or not isinstance(port_value, (str, int, float)):
                self.fail(f"{where}.ports.{name}", f"must be text or a number, got {port_value!r:.60}")
        try:
            entry.check_attributes({k: str(v) for k, v in ports.items()}, f"{tag}")
        except Exception as exc:  # the registry's one-line ProgramError
            self.fail(where, str(exc))
        return Action(tag, dict(ports))

    def trigger(self, value: Any, where: str, gestures: tuple[str, ...]) -> Trigger:
        if not isinstance(value, dict) or not value:
            self.fail(where, "every stage needs a trigger: {\"gesture\": NAME} or {\"event\": NAME, ...}")
        if "gesture" in value:
            self.obj(value, where, {"gesture"})
            gesture = value["gesture"]
            if gesture not in gestures:
                self.fail(where, f"gesture {gesture!r} is not in the protocol's gesture library "
                                 f"({', '.join(gestures)})")
            return Trigger(gesture=gesture)
        if "event" in value:
            event = value["event"]
            if not isinstance(event, str) or event not in EVENTS:
                self.fail(where, f"unknown event {event!r} (events: {', '.join(EVENTS)})")
            self.obj(value, where, {"event", EVENTS[event]})
            return Trigger(event=event, value=self.text(value[EVENTS[event]], f"{where}.{EVENTS[event]}", _NAME))
        self.fail(where, f"a trigger is {{\"gesture\": NAME}} or {{\"event\": NAME, ...}}, got fields {sorted(value)}")
        raise AssertionError  # unreachable

    def stage(self, value: Any, where: str, number: int, gestures: tuple[str, ...]) -> Stage:
        if isinstance(value, dict) and "trigger" not in value:
            self.fail(where, "the stage has no trigger: every stage needs one (S2)")
        self.obj(value, where, {"stage", "trigger", "actions"}, {"name", "tool"})
        if value["stage"] != number:
            self.fail(f"{where}.stage", f"stages are numbered 1, 2, ... in order: expected {number}, "
                                        f"got {value['stage']!r}")
        name = self.text(value.get("name", f"stage {number}"), f"{where}.name", max_len=80)
        tool = self.text(value.get("tool", ""), f"{where}.tool", max_len=80)
        trigger = self.trigger(value["trigger"], f"{where}.trigger", gestures)
        actions = self.obj(value["actions"], f"{where}.actions", set(), {"tool", "camera"})
        tool_actions = tuple(self.action(a, f"{where}.actions.tool[{i}]")
                             for i, a in enumerate(self.array(actions.get("tool", []), f"{where}.actions.tool",
                                                              0, MAX_ACTIONS)))
        camera_actions = tuple(self.action(a, f"{where}.actions.camera[{i}]")
                               for i, a in enumerate(self.array(actions.get("camera", []),
                                                                f"{where}.actions.camera", 0, MAX_ACTIONS)))
        if not tool_actions and not camera_actions:
            self.fail(f"{where}.actions", "a stage needs at least one action (S3)")
        return Stage(number, name, tool, trigger, tool_actions, camera_actions)

    def protocol(self, value: Any, where: str) -> Protocol:
        self.obj(value, where, {"id", "name", "gesture_library", "stages"}, {"title"})
        pid = self.integer(value["id"], f"{where}.id")
        name = self.text(value["name"], f"{where}.name", _NAME)
        title = self.text(value.get("title", ""), f"{where}.title")
        lib = self.obj(value["gesture_library"], f"{where}.gesture_library", {"kind", "gestures"})
        if lib["kind"] not in GESTURE_LIBRARY_KINDS:
            self.fail(f"{where}.gesture_library.kind", f"unknown kind {lib['kind']!r} "
                                                       f"(kinds: {', '.join(GESTURE_LIBRARY_KINDS)})")
        gestures = tuple(self.text(g, f"{where}.gesture_library.gestures[{i}]", _NAME) for i, g in
                         enumerate(self.array(lib["gestures"], f"{where}.gesture_library.gestures", 1, MAX_GESTURES)))
        if len(set(gestures)) != len(gestures):
            self.fail(f"{where}.gesture_library.gestures", "lists a gesture twice")
        raw = self.array(value["stages"], f"{where}.stages", 1, MAX_STAGES)
        stages = tuple(self.stage(s, f"{where}.stages[{i}]", i + 1, gestures) for i, s in enumerate(raw))
        inserted: set[str] = set()
        for i, stage in enumerate(stages):
            t = stage.trigger
            if t.event == "instrument_inserted" and t.value not in inserted:
                self.fail(f"{where}.stages[{i}].trigger", f"waits for the {t.value!r} instrument to be inserted, "
                                                          f"but no earlier stage inserts it (InsertInstrument)")
            inserted |= {str(a.ports.get("instrument")) for a in stage.tool_actions + stage.camera_actions
                         if a.node == "InsertInstrument"}
        return Protocol(pid, name, gestures, stages, title, lib["kind"])

    def memory(self, data: Any) -> SemanticMemory:
        self.obj(data, "", {"format", "version", "protocols"}, {"description", "online_update", "recognition"})
        if data["format"] != FORMAT:
            self.fail("format", f"is {data['format']!r}, expected {FORMAT!r}")
        if data["version"] != VERSION:
            self.fail("version", f"is {data['version']!r}; this therblig reads version {VERSION}")
        description = self.text(data.get("description", ""), "description", max_len=2000)
        protocols = tuple(self.protocol(p, f"protocols[{i}]")
                          for i, p in enumerate(self.array(data["protocols"], "protocols", 1, 100)))
        for attr in ("id", "name"):
            seen = [getattr(p, attr) for p in protocols]
            dup = sorted({str(v) for v in seen if seen.count(v) > 1})
            if dup:
                self.fail("protocols", f"protocol {attr} {', '.join(dup)} appears twice")
        defaults = SemanticMemory(())
        upd = self.obj(data.get("online_update", {}), "online_update", set(), {"weights", "ci_groups"})
        weights = tuple(self.number(w, f"online_update.weights[{i}]", 0.0, 1.0, open_low=True, open_high=True)
                        for i, w in enumerate(self.array(upd.get("weights", list(defaults.weights)),
                                                         "online_update.weights", 1, 10)))
        if len(set(weights)) != len(weights):
            self.fail("online_update.weights", "lists a weight twice")
        raw_groups = self.array(upd.get("ci_groups", [list(g) for g in defaults.ci_groups]),
                                "online_update.ci_groups", 1, 10)
        groups = []
        for i, g in enumerate(raw_groups):
            pair = self.array(g, f"online_update.ci_groups[{i}]", 2, 2)
            groups.append((self.number(pair[0], f"online_update.ci_groups[{i}][0]", 0.0, 1.0),
                           self.number(pair[1], f"online_update.ci_groups[{i}][1]", 0.0, 1.0)))
        edges_ok = groups[0][0] == 0.0 and groups[-1][1] == 1.0 and all(
            lo < hi for lo, hi in groups) and all(a[1] == b[0] for a, b in zip(groups, groups[1:]))
        if not edges_ok:
            self.fail("online_update.ci_groups", f"must be ascending [low, high] pairs tiling [0, 1], got {raw_groups}")
        rec = self.obj(data.get("recognition", {}), "recognition", set(), {"ci_threshold", "confirmation_s"})
        threshold = self.number(rec.get("ci_threshold", defaults.ci_threshold), "recognition.ci_threshold", 0.0, 1.0)
        confirmation = self.number(rec.get("confirmation_s", defaults.confirmation_s), "recognition.confirmation_s",
                                   0.0, 30.0)
        return SemanticMemory(protocols, weights, tuple(groups), threshold, confirmation, description, self.source)


# -- reading and writing ----------------------------------------------------------------------
def _default_registry(registry: Any) -> Any:
    if registry is not None:
        return registry
    from behaviours.registry import REGISTRY

    return REGISTRY


def parse_semantic_memory(data: Any, source: str = "protocol", registry: Any = None) -> SemanticMemory:
    """Check an already parsed JSON document and build the semantic memory from it."""
    return _Checker(source, _default_registry(registry)).memory(data)


def load_semantic_memory(path: str | os.PathLike, registry: Any = None) -> SemanticMemory:
    """Read and check a protocol file; :class:`ProtocolError` (one line) for anything wrong.

    ``registry`` is the node registry the actions are checked against (default: the project's
    :data:`behaviours.registry.REGISTRY`)."""
    path = Path(path)
    label = path.name
    if not path.is_file():
        raise ProtocolError(f"{path}: no such protocol file")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ProtocolError(f"{label}: {size} bytes is more than a protocol file may hold ({MAX_FILE_BYTES})")
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"{label}: cannot read it ({exc})") from None

    def _no_constants(name: str) -> None:
        raise ValueError(f"{name} is not JSON")

    try:
        data = json.loads(text, parse_constant=_no_constants)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(f"{label}: not valid JSON ({str(exc).splitlines()[0]})") from None
    return parse_semantic_memory(data, label, registry)


def shipped_protocols() -> list[str]:
    """Names of the protocol files that ship with therblig (``planners/protocols/*.json``)."""
    return sorted(p.stem for p in PROTOCOLS_DIR.glob("*.json"))


def load_protocol(name: str = "kidney_resection", registry: Any = None, protocol: int | str | None = None
                  ) -> tuple[SemanticMemory, Protocol]:
    """A shipped protocol file by name (``kidney_resection``) or a path; returns the file's
    semantic memory and its protocol (the first, or the one named by ``protocol``)."""
    candidate = Path(name)
    if candidate.suffix == ".json" or os.sep in str(name):
        path = candidate
    elif name in shipped_protocols():
        path = PROTOCOLS_DIR / f"{name}.json"
    else:
        raise ProtocolError(f"unknown protocol {name!r} (shipped: {', '.join(shipped_protocols())}; "
                            "or give the path of a .json protocol file)")
    memory = load_semantic_memory(path, registry)
    chosen = memory.protocols[0] if protocol is None else memory.protocol(protocol)
    return memory, chosen


def save_semantic_memory(path: str | os.PathLike, memory: SemanticMemory) -> Path:
    """Write ``memory`` as a protocol file (atomically)."""
    return write_json(path, memory.to_dict())
