"""Every run recorded: a py_trees visitor and post-tick handler that write a run log, and its reader.

Attach a :class:`RunRecorder` to a ``py_trees.trees.BehaviourTree`` and each tick appends one
line: the tree clock's time, every node's status changes in the order they happened (halts
last) and the blackboard entries that changed.  The format (JSON lines, a versioned header with
the tree's structure) is documented in ``docs/run-log.md``; :func:`read_log` reads it back and
``therblig replay LOG`` prints and draws it.

A log is appended line by line and flushed after every tick, so an interrupted run keeps every
tick written before the interruption (a half-written last line is reported, not fatal).  It is
the one artefact not written through :func:`common.files.atomic_write`: a log that only appeared
at the end of a run would lose exactly the runs one needs to look at.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import py_trees
from py_trees.common import Status

from common.errors import FileFormatError
from common.files import json_safe

from .base import status_name
from .clock import TreeClock

__all__ = ["RunRecorder", "RunLog", "RunLogError", "read_log", "node_tag", "LOG_FORMAT", "LOG_VERSION", "STATUSES"]

LOG_FORMAT = "therblig-run-log"
LOG_VERSION = 1
STATUSES = ("IDLE", "RUNNING", "SUCCESS", "FAILURE", "SKIPPED")


class RunLogError(FileFormatError):
    """A run log that is missing, of another format or version, or damaged beyond its last line."""


def node_tag(node: py_trees.behaviour.Behaviour) -> str:
    """The BT.CPP tag a node is written with (its class name when it has none)."""
    tag = getattr(node, "tag", "") or getattr(node, "_behaviour_class_name", "") or ""
    if tag:
        return str(tag)
    if isinstance(node, py_trees.composites.Sequence):
        return "Sequence" if node.memory else "ReactiveSequence"
    if isinstance(node, py_trees.composites.Selector):
        return "Fallback" if node.memory else "ReactiveFallback"
    return type(node).__name__


def _encode(value: Any) -> Any:
    """A JSON value for a blackboard entry (dataclasses as objects; anything else by its repr)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    try:
        safe = json_safe(value)
        json.dumps(safe, allow_nan=False)
        return safe
    except (TypeError, ValueError):
        return {"repr": repr(value)}


class RunRecorder(py_trees.visitors.VisitorBase):
    """Write a run log of a tree: ``RunRecorder(path, clock=...).attach(tree)``, then tick the tree.

    Args:
        path: the log file (created, or replaced if it exists).
        clock: the tree's clock (``now()`` in seconds); without one the tick count is the time.
        blackboard: also record the blackboard's changes (default True).
    """

    def __init__(self, path: str | os.PathLike, clock: TreeClock | None = None, *, blackboard: bool = True) -> None:
        super().__init__(full=False)
        self.path = Path(path)
        self.clock = clock
        self.record_blackboard = blackboard
        self._fh: IO[str] | None = None
        self._nodes: list[py_trees.behaviour.Behaviour] = []
        self._uid: dict[Any, int] = {}
        self._last: dict[int, str] = {}
        self._visited: list[tuple[int, str]] = []
        self._bb: dict[str, str] = {}
        self.ticks = 0

    # -- life -----------------------------------------------------------------------------
    def attach(self, tree: py_trees.trees.BehaviourTree) -> "RunRecorder":
        """Write the header (the tree's structure) and record every tick of ``tree`` from now on."""
        self.open(tree.root)
        tree.add_visitor(self)
        tree.add_post_tick_handler(self.post_tick)
        return self

    def open(self, root: py_trees.behaviour.Behaviour) -> None:
        self._nodes = list(_preorder(root))
        self._uid = {node.id: i for i, node in enumerate(self._nodes)}
        index = {node.id: i for i, node in enumerate(self._nodes)}
        nodes = []
        for i, node in enumerate(self._nodes):
            entry = {"uid": i, "parent": index.get(node.parent.id) if node.parent is not None else None,
                     "name": node.name, "tag": node_tag(node), "path": _path(node, index)}
            scripts = getattr(node, "scripts", None)
            if isinstance(scripts, dict) and scripts:
                entry["scripts"] = dict(scripts)
            nodes.append(entry)
            self._last[i] = status_name(node.status)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", encoding="utf-8")
        snapshot = self._blackboard_changes()[0] if self.record_blackboard else {}
        header = {"format": LOG_FORMAT, "version": LOG_VERSION, "time_unit": "s" if self.clock else "tick",
                  "t0": self._now(), "nodes": nodes, "statuses": [self._last[i] for i in range(len(nodes))],
                  "blackboard": snapshot}
        self._write(header)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> "RunRecorder":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- visitor --------------------------------------------------------------------------
    def initialise(self) -> None:
        self._visited = []

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        uid = self._uid.get(behaviour.id)
        if uid is not None:
            self._visited.append((uid, "SKIPPED" if behaviour.status == Status.INVALID else behaviour.status.name))

    def post_tick(self, tree: Any = None) -> None:
        """Write this tick's line (called by the tree after each tick; call it yourself without one)."""
        if self._fh is None:
            raise RunLogError(f"{self.path}: the recorder is closed (attach it to a tree first)")
        self.ticks += 1
        changes: list[list[Any]] = []

        def change(uid: int, new: str) -> None:
            old = self._last[uid]
            if new == old or (new == "IDLE" and old == "SKIPPED"):
                return
            item: list[Any] = [uid, old, new]
            if new == "FAILURE" and self._nodes[uid].feedback_message:
                item.append(str(self._nodes[uid].feedback_message))
            changes.append(item)
            self._last[uid] = new

        for uid, status in self._visited:
            change(uid, status)
        for uid, node in enumerate(self._nodes):
            change(uid, status_name(node.status))
        line: dict[str, Any] = {"tick": self.ticks, "t": self._now(), "changes": changes}
        if self.record_blackboard:
            changed, removed = self._blackboard_changes()
            if changed:
                line["blackboard"] = changed
            if removed:
                line["removed"] = removed
        self._visited = []
        self._write(line)

    # -- helpers --------------------------------------------------------------------------
    def _now(self) -> float:
        if self.clock is None:
            return float(self.ticks)
        t = float(self.clock.now())
        return t if math.isfinite(t) else float(self.ticks)

    def _blackboard_changes(self) -> tuple[dict[str, Any], list[str]]:
        storage = py_trees.blackboard.Blackboard.storage
        changed: dict[str, Any] = {}
        seen: dict[str, str] = {}
        for key in sorted(storage):
            value = _encode(storage[key])
            text = json.dumps(value, sort_keys=True)
            seen[key] = text
            if self._bb.get(key) != text:
                changed[key] = value
        removed = sorted(set(self._bb) - set(seen))
        self._bb = seen
        return changed, removed

    def _write(self, obj: dict[str, Any]) -> None:
        assert self._fh is not None
        self._fh.write(json.dumps(obj, allow_nan=False) + "\n")
        self._fh.flush()


def _preorder(root: py_trees.behaviour.Behaviour):
    yield root
    for child in root.children:
        yield from _preorder(child)


def _path(node: py_trees.behaviour.Behaviour, index: dict[Any, int]) -> str:
    """``0/2/1``: child positions from the root (names may hold any character, positions never do)."""
    parts = []
    while node.parent is not None:
        parts.append(str(node.parent.children.index(node)))
        node = node.parent
    return "/".join(["0", *reversed(parts)])


# -- reading ---------------------------------------------------------------------------------
@dataclass
class RunLog:
    """A run log read back: the tree (``nodes``), the initial state and every tick's changes."""

    path: Path
    nodes: list[dict[str, Any]]
    initial: list[str]
    blackboard0: dict[str, Any]
    ticks: list[dict[str, Any]]
    time_unit: str = "s"
    t0: float = 0.0
    truncated: bool = False
    children: dict[int, list[int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.children = {n["uid"]: [] for n in self.nodes}
        for n in self.nodes:
            if n["parent"] is not None:
                self.children[n["parent"]].append(n["uid"])

    @property
    def end_time(self) -> float:
        return self.ticks[-1]["t"] if self.ticks else self.t0

    def tick_at(self, t: float | None) -> int:
        """How many ticks had happened by time ``t`` (all of them for ``None``)."""
        if t is None:
            return len(self.ticks)
        return sum(1 for line in self.ticks if line["t"] <= t + 1e-12)

    def statuses_at(self, t: float | None = None, *, tick: int | None = None) -> list[str]:
        """Every node's status after the last tick at or before ``t`` (or after tick number ``tick``)."""
        n = self.tick_at(t) if tick is None else max(0, min(tick, len(self.ticks)))
        statuses = list(self.initial)
        for line in self.ticks[:n]:
            for change in line["changes"]:
                statuses[change[0]] = change[2]
        return statuses

    def blackboard_at(self, t: float | None = None, *, tick: int | None = None) -> dict[str, Any]:
        n = self.tick_at(t) if tick is None else max(0, min(tick, len(self.ticks)))
        board = dict(self.blackboard0)
        for line in self.ticks[:n]:
            board.update(line.get("blackboard", {}))
            for key in line.get("removed", []):
                board.pop(key, None)
        return board

    def intervals(self) -> dict[int, list[tuple[float, float, str]]]:
        """Per node, ``(start, end, status)`` spans of every status other than IDLE; the last span
        ends one tick period after the last tick."""
        times = [line["t"] for line in self.ticks]
        step = (times[-1] - times[0]) / (len(times) - 1) if len(times) > 1 and times[-1] > times[0] else 1.0
        end = (times[-1] if times else self.t0) + step
        current = {uid: (status, self.t0) for uid, status in enumerate(self.initial)}
        spans: dict[int, list[tuple[float, float, str]]] = {n["uid"]: [] for n in self.nodes}
        for line in self.ticks:
            for change in line["changes"]:
                uid, new = change[0], change[2]
                status, since = current[uid]
                if status != "IDLE":
                    spans[uid].append((since, line["t"], status))
                current[uid] = (new, line["t"])
        for uid, (status, since) in current.items():
            if status != "IDLE":
                spans[uid].append((since, end, status))
        return spans


def _fail(path: Path, message: str) -> RunLogError:
    return RunLogError(f"{path}: not a readable therblig run log ({message})")


#: the largest run log read (a long run of a big tree is a few megabytes)
MAX_LOG_BYTES = 512 << 20


def read_log(path: str | os.PathLike) -> RunLog:
    """Read a run log; raises :class:`RunLogError` (one clear line) for anything else.

    A log larger than :data:`MAX_LOG_BYTES`, a FIFO or device, a line that is not strict JSON
    (NaN, infinity) or nests deeper than 64 levels is refused."""
    from common.files import check_file_size, parse_json

    path = Path(path)
    try:
        check_file_size(path, MAX_LOG_BYTES)
    except FileNotFoundError:
        raise RunLogError(f"{path}: no such run log") from None
    except ValueError as exc:
        raise _fail(path, f"it {exc}") from None
    try:
        lines = path.read_bytes().decode("utf-8").splitlines()
    except UnicodeDecodeError:
        raise _fail(path, "it is not UTF-8 text") from None
    except OSError as exc:
        raise _fail(path, f"it cannot be read: {exc.strerror or exc}") from None
    if not lines:
        raise _fail(path, "it is empty")
    json_loads = parse_json
    try:
        header = json_loads(lines[0])
    except ValueError:
        raise _fail(path, "its first line is not a JSON header") from None
    if not isinstance(header, dict) or header.get("format") != LOG_FORMAT:
        raise _fail(path, f"its header does not say format {LOG_FORMAT!r}")
    if header.get("version") != LOG_VERSION:
        raise _fail(path, f"version {header.get('version')!r}; this therblig reads version {LOG_VERSION}")
    nodes = header.get("nodes")
    statuses = header.get("statuses")
    if not isinstance(nodes, list) or not nodes or not isinstance(statuses, list) or len(statuses) != len(nodes):
        raise _fail(path, "its header has no tree")
    for i, node in enumerate(nodes):
        if not isinstance(node, dict) or node.get("uid") != i or not isinstance(node.get("name"), str) \
                or not isinstance(node.get("tag"), str) or not (node.get("parent") is None or (
                    isinstance(node.get("parent"), int) and 0 <= node["parent"] < i)):
            raise _fail(path, f"node {i} of its header is malformed")
        if statuses[i] not in STATUSES:
            raise _fail(path, f"node {i} has the unknown status {statuses[i]!r}")
    ticks: list[dict[str, Any]] = []
    truncated = False
    for number, text in enumerate(lines[1:], start=2):
        try:
            line = json_loads(text)
        except ValueError:
            if number == len(lines):
                truncated = True  # an interrupted run: the last line was half written
                break
            raise _fail(path, f"line {number} is not JSON") from None
        ok = (isinstance(line, dict) and isinstance(line.get("t"), (int, float)) and not isinstance(line.get("t"), bool)
              and isinstance(line.get("changes"), list)
              and all(isinstance(c, list) and len(c) >= 3 and isinstance(c[0], int) and 0 <= c[0] < len(nodes)
                      and c[1] in STATUSES and c[2] in STATUSES for c in line["changes"])
              and isinstance(line.get("blackboard", {}), dict) and isinstance(line.get("removed", []), list))
        if not ok:
            raise _fail(path, f"line {number} is not a tick record")
        if ticks and line["t"] < ticks[-1]["t"]:
            raise _fail(path, f"line {number}: the time goes backwards")
        ticks.append(line)
    t0 = header.get("t0") or 0.0
    if not isinstance(t0, (int, float)) or isinstance(t0, bool) or not isinstance(header.get("blackboard") or {}, dict):
        raise _fail(path, "its header's t0 or blackboard is malformed")
    return RunLog(path=path, nodes=nodes, initial=list(statuses), blackboard0=dict(header.get("blackboard") or {}),
                  ticks=ticks, time_unit=str(header.get("time_unit", "s")), t0=float(header.get("t0") or 0.0),
                  truncated=truncated)
