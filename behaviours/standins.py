"""Stand-ins for the surgical skills, to run a protocol tree without physics.

The kidney-resection protocol's actions are the registered node tags ``InsertInstrument``,
``RetractInstrument``, ``GraspTissue``, ``RetractTissue``, ``Clip``, ``Cut`` (the tool arm) and
``EndoscopeFollow``, ``EndoscopeView`` (the camera arm).  :func:`standin_registry` gives a copy of
the node registry in which each of these is a :class:`StandIn`: it takes the same ports, runs for
a fixed time of the tree's clock (:data:`DURATIONS_S`), logs its life in a shared
:class:`StandInArms` and, for ``InsertInstrument``, reports the insertion as the scene would
(``memory.instrument_inserted(instrument, t)`` on the working memory given at set-up, see
:class:`planners.protocol.WorkingMemory`).  Benchmarks use them (``bench kidney-protocol``);
the testing kit re-exports them as :mod:`therblig.testing.surgery`.  ``EndoscopeFollow`` keeps running
until it is halted, as the real one does.

    arms = StandInArms()
    registry = standin_registry()
    tree = compile_protocol(protocol, memory, registry)
    BehaviourTree(tree).setup(memory=memory, arms=arms)
    memory.halt_callbacks += [arms.halt_tool, arms.halt_camera]
"""

from __future__ import annotations

import types
from typing import Any

import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation

from .ports import PortSpecMixin
from .registry import REGISTRY, NodeKind

__all__ = ["StandIn", "STANDINS", "StandInArms", "standin_registry", "DURATIONS_S", "SURGICAL_PORTS", "ARM_OF"]

#: How long each stand-in runs [s of the tree clock]; None: until halted.  Orders of magnitude of
#: the real motions (an insertion through the trocar, a clip, a cut), fixed here once.
DURATIONS_S: dict[str, float | None] = {
    "InsertInstrument": 3.0, "RetractInstrument": 2.5, "GraspTissue": 2.0, "RetractTissue": 1.5,
    "Clip": 1.5, "Cut": 1.5, "EndoscopeView": 1.0, "EndoscopeFollow": None,
}
#: The ports of each tag, as the skill behaviours declare them.
SURGICAL_PORTS: dict[str, tuple[str, ...]] = {
    "InsertInstrument": ("instrument",), "RetractInstrument": (), "GraspTissue": ("target",),
    "RetractTissue": (), "Clip": ("vessel", "position"), "Cut": ("vessel",),
    "EndoscopeFollow": ("target",), "EndoscopeView": ("preset",),
}
ARM_OF = {tag: ("camera" if tag.startswith("Endoscope") else "tool") for tag in SURGICAL_PORTS}


class StandInArms:
    """The two arms as the stand-ins see them: a log of what ran, and halt flags."""

    def __init__(self) -> None:
        self.log: list[tuple[float, str]] = []
        self.moving: dict[str, str | None] = {"tool": None, "camera": None}
        self.halted: dict[str, float | None] = {"tool": None, "camera": None}
        self.clock: Any = None

    def now(self) -> float:
        return float(self.clock.now()) if self.clock is not None else 0.0

    def record(self, text: str) -> None:
        self.log.append((self.now(), text))

    def halt_tool(self) -> None:
        self.halted["tool"], self.moving["tool"] = self.now(), None
        self.record("halt tool arm")

    def halt_camera(self) -> None:
        self.halted["camera"], self.moving["camera"] = self.now(), None
        self.record("halt camera arm")

    def entries(self, prefix: str) -> list[str]:
        return [text for _, text in self.log if text.startswith(prefix)]


class StandIn(PortSpecMixin, py_trees.behaviour.Behaviour, register=False):
    """A surgical action that only takes time (see the module docstring)."""

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}
    tag = "StandIn"

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or self.tag, behaviour_class_name=behaviour_class_name or self.tag)
        self.arms: StandInArms | None = None
        self.memory: Any = None
        self.clock: Any = None
        self.started = 0.0
        self._call: str | None = None

    def setup(self, **kwargs: Any) -> None:
        self.arms = kwargs.get("arms", self.arms)
        self.memory = kwargs.get("memory", self.memory)
        self.clock = kwargs.get("clock", self.clock) or getattr(self.memory, "clock", None)
        if self.arms is not None and self.arms.clock is None:
            self.arms.clock = self.clock

    def _now(self) -> float:
        return float(self.clock.now()) if self.clock is not None else 0.0

    def call(self) -> str:
        """``Tag(port values)``, as the log writes it (read when the action starts)."""
        if self._call is None:
            args = ", ".join(str(self.read_input(p)) for p in SURGICAL_PORTS[self.tag])
            self._call = f"{self.tag}({args})"
        return self._call

    def initialise(self) -> None:
        self.started = self._now()
        self._call = None
        if self.arms is not None:
            self.arms.moving[ARM_OF[self.tag]] = self.call()
            self.arms.record("start " + self.call())

    def update(self) -> Status:
        duration = DURATIONS_S[self.tag]
        if duration is None or self._now() - self.started < duration:
            self.feedback_message = f"{self.call()} running"
            return Status.RUNNING
        if self.tag == "InsertInstrument" and self.memory is not None:
            self.memory.instrument_inserted(str(self.read_input("instrument")), self._now())
        self.feedback_message = f"{self.call()} done"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if self.arms is None:
            return
        if new_status == Status.SUCCESS:
            self.arms.record("done " + self.call())
        elif new_status == Status.INVALID and self.status == Status.RUNNING:
            self.arms.record("halt " + self.call())
        if self.arms.moving.get(ARM_OF[self.tag]) == self.call():
            self.arms.moving[ARM_OF[self.tag]] = None


def _standin_class(tag: str) -> type:
    ports = {p: PortInformation(data_type=str, description=f"the {p}") for p in SURGICAL_PORTS[tag]}
    outputs: dict[str, PortInformation] = {}
    from .endoscope import ENDOSCOPE_BEHAVIOURS

    if tag in ENDOSCOPE_BEHAVIOURS:     # the camera's behaviours exist: take their ports as they are
        ports, outputs = dict(ENDOSCOPE_BEHAVIOURS[tag].INPUT_PORTS), dict(ENDOSCOPE_BEHAVIOURS[tag].OUTPUT_PORTS)
    body = {"tag": tag, "INPUT_PORTS": ports, "OUTPUT_PORTS": outputs,
            "__doc__": f"Stand-in for {tag}: runs for a fixed time, moves nothing."}
    # not in py_trees' global ports registry: the real skill behaviour owns the tag there
    return types.new_class(f"StandIn{tag}", (StandIn,), {"register": False}, lambda ns: ns.update(body))


#: One stand-in class per surgical tag (made once, shared by every stand-in registry).
STANDINS: dict[str, type] = {tag: _standin_class(tag) for tag in SURGICAL_PORTS}


def standin_registry(base: Any = None) -> Any:
    """A copy of ``base`` (default: the node registry) with every surgical tag a :class:`StandIn`."""
    registry = (REGISTRY if base is None else base).copy()
    for tag in SURGICAL_PORTS:
        registry.register(STANDINS[tag], id=tag, kind=NodeKind.ACTION, replace=True)
    return registry
