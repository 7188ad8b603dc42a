"""py_trees behaviours of the laparoscopic tool arm (seed 000 §2.5, Table 1).

Each wraps one skill of :mod:`skills.laparoscopy` (life: see
:class:`behaviours.skill_behaviour.SkillBehaviour`) and gets the tool arm at set-up as ``tool=``
(the camera's behaviours take ``arm=``, so one tree drives both arms)::

    BehaviourTree(root).setup(arm=camera_rig, markers=MARKER_RGB, tool=tool_rig)

Their XML tags and ports (BehaviorTree.CPP v4)::

    <InsertInstrument instrument="forceps"/>       tool change if another instrument is in
    <RetractInstrument/>
    <GraspTissue target="kidney"/>                  forceps
    <RetractTissue/>                                forceps, holding tissue
    <Clip vessel="renal_artery" position="patient"/>  clip applier; position patient, specimen or a fraction
    <Cut vessel="renal_artery"/>                    scissors; refused unless 2 clips patient-side, 1 specimen-side

What the tool did goes on the blackboard (the protocol reads it): :data:`INSTRUMENT_KEY` the
instrument inserted now (``None`` when out), :data:`INSERTED_EVENT_KEY` the latest insertion
(``{"instrument", "time", "count"}``, a new dict per insertion: the perceived event "instrument
inserted"), :data:`GRASPED_KEY`, ``/clips/<vessel>`` (the places of the clips that hold) and
``/cuts/<vessel>``.  Feedback messages say what the tool is doing or why it failed.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable

import py_trees
from py_trees.common import Access
from py_trees.ports import PortInformation

from skills.base import Skill

from .registry import NodeKind, register
from .skill_behaviour import SkillBehaviour

__all__ = ["INSTRUMENT_KEY", "INSERTED_EVENT_KEY", "GRASPED_KEY", "clips_key", "cuts_key", "TOOL_BEHAVIOURS",
           "InsertInstrumentBehaviour", "RetractInstrumentBehaviour", "GraspTissueBehaviour",
           "RetractTissueBehaviour", "ClipBehaviour", "CutBehaviour", "TOOL_SKILLS_MODULE"]

TOOL_SKILLS_MODULE = "skills.laparoscopy"
#: The instrument inserted now (``None``: none is in).
INSTRUMENT_KEY = "/tool/instrument"
#: The latest insertion: ``{"instrument": name, "time": s, "count": n}`` (a new value per insertion).
INSERTED_EVENT_KEY = "/tool/inserted"
#: The tissue the forceps hold (``None``: nothing).
GRASPED_KEY = "/tool/grasped"


def clips_key(vessel: str) -> str:
    """Blackboard key of the places of the clips that hold on ``vessel``."""
    return f"/clips/{vessel}"


def cuts_key(vessel: str) -> str:
    return f"/cuts/{vessel}"


class _ToolBehaviour(SkillBehaviour):
    """Skill lookup in :mod:`skills.laparoscopy`; the tool arm comes at set-up as ``tool=``."""

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name, behaviour_class_name=behaviour_class_name or self.xml_tag)
        self.tool_board = self.attach_blackboard_client(name=f"{self.name} (tool)")
        for key in (INSTRUMENT_KEY, INSERTED_EVENT_KEY, GRASPED_KEY):
            self.tool_board.register_key(key=key, access=Access.WRITE)

    @property
    def skill_name(self) -> str:
        return self.xml_tag

    def setup(self, **kwargs: Any) -> None:
        if kwargs.get("tool") is not None:
            self.arm = kwargs["tool"]
        if kwargs.get("skill_factory") is not None:
            self.skill_factory = kwargs["skill_factory"]

    def initialise(self) -> None:
        if self.arm is None:
            from skills.errors import ConfigurationError

            raise ConfigurationError(f"behaviour {self.name!r} has no tool arm: set the tree up with "
                                     "BehaviourTree(root).setup(tool=tool_rig)")
        super().initialise()

    def skill_class(self) -> Callable[..., Skill]:
        if self.skill_factory is not None:
            return super().skill_class()
        return getattr(importlib.import_module(TOOL_SKILLS_MODULE), self.skill_name)

    def _write(self, key: str, value: Any) -> None:
        if not self.tool_board.is_registered(key=key):
            self.tool_board.register_key(key=key, access=Access.WRITE)
        self.tool_board.set(key, value, overwrite=True)


class InsertInstrumentBehaviour(_ToolBehaviour):
    """Insert ``instrument`` (forceps, clip_applier, scissors) through the trocar; a tool change if
    another one is in.  Writes the inserted instrument and the insertion event."""

    xml_tag = "InsertInstrument"
    INPUT_PORTS = {"instrument": PortInformation(data_type=str, description="forceps, clip_applier or scissors")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("instrument"))

    def on_success(self, value: Any) -> None:
        self._write(INSTRUMENT_KEY, value)
        if getattr(self.skill, "inserted_now", True):  # not when it found the instrument already in
            previous = py_trees.blackboard.Blackboard.storage.get(INSERTED_EVENT_KEY) or {}
            self._write(INSERTED_EVENT_KEY, {"instrument": value, "time": float(self.arm.time()),
                                             "count": int(previous.get("count", 0)) + 1})


class RetractInstrumentBehaviour(_ToolBehaviour):
    """Pull the instrument out of the trocar along its shaft."""

    xml_tag = "RetractInstrument"
    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm)

    def on_success(self, value: Any) -> None:
        self._write(INSTRUMENT_KEY, None)
        self._write(GRASPED_KEY, None)


class GraspTissueBehaviour(_ToolBehaviour):
    """Grasp ``target`` with the forceps (a hilum structure or the kidney)."""

    xml_tag = "GraspTissue"
    INPUT_PORTS = {"target": PortInformation(data_type=str, description="kidney, ureter, renal_artery or renal_vein")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("target"))

    def on_success(self, value: Any) -> None:
        self._write(GRASPED_KEY, value)


class RetractTissueBehaviour(_ToolBehaviour):
    """Pull the tissue the forceps hold back along the shaft, and hold it there."""

    xml_tag = "RetractTissue"
    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm)

    def on_failure(self, reason: str) -> None:
        if "slipped" in reason:
            self._write(GRASPED_KEY, None)


class ClipBehaviour(_ToolBehaviour):
    """Put a clip across ``vessel`` at ``position`` (patient, specimen or a fraction from the kidney);
    a clip that does not hold is retried.  Writes the vessel's clips."""

    xml_tag = "Clip"
    INPUT_PORTS = {
        "vessel": PortInformation(data_type=str, description="ureter, renal_artery or renal_vein"),
        "position": PortInformation(data_type=str, default_value="patient",
                                    description="patient, specimen, or a fraction along the vessel from the kidney"),
    }
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("vessel"), self.read_input("position"))

    def on_success(self, value: Any) -> None:
        vessel = self.skill.vessel_name
        self._write(clips_key(vessel), tuple(self.arm.clips(vessel)))


class CutBehaviour(_ToolBehaviour):
    """Cut ``vessel`` between its clips with the scissors; refused (FAILURE, the counts in the
    feedback) unless two clips hold on the patient's side and one on the specimen's."""

    xml_tag = "Cut"
    INPUT_PORTS = {"vessel": PortInformation(data_type=str, description="ureter, renal_artery or renal_vein")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("vessel"))

    def on_success(self, value: Any) -> None:
        vessel = self.skill.vessel_name
        self._write(cuts_key(vessel), tuple(self.arm.cuts(vessel)))


#: XML tag -> class.
TOOL_BEHAVIOURS = {cls.xml_tag: cls for cls in (InsertInstrumentBehaviour, RetractInstrumentBehaviour,
                                                GraspTissueBehaviour, RetractTissueBehaviour, ClipBehaviour,
                                                CutBehaviour)}

for _tag, _cls in TOOL_BEHAVIOURS.items():
    register(_cls, id=_tag, kind=NodeKind.ACTION)
