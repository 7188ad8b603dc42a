"""py_trees behaviours of the endoscope camera: follow a target, show a view (seed 000 §2.2).

Both wrap a skill of :mod:`skills.endoscope` (life: see
:class:`behaviours.skill_behaviour.SkillBehaviour`) and get the camera rig as ``arm`` at set-up
(``BehaviourTree(root).setup(arm=rig, markers={...})``).  Their ports make them usable in
BehaviorTree.CPP XML programs::

    <EndoscopeView preset="hilum"/>                                SUCCESS once the view is shown
    <EndoscopeFollow target="tool" detection="{endoscope/target}"/> RUNNING while it follows

``EndoscopeFollow`` is RUNNING while it follows (it ends only on failure, or after its optional
``duration_s``), writes its latest detection to ``detection``, and stops the magnet smoothly
when preempted; its feedback message says what it is doing (in the dead zone, centring,
searching) or why it failed (camera lost, unreachable magnet pose, target never found).
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Mapping

from py_trees.ports import PortInformation

from skills.base import Skill
from skills.errors import ConfigurationError

from .registry import NodeKind, register
from .skill_behaviour import SkillBehaviour

__all__ = ["EndoscopeFollowBehaviour", "EndoscopeViewBehaviour", "ENDOSCOPE_BEHAVIOURS", "ENDOSCOPE_SKILLS_MODULE"]

ENDOSCOPE_SKILLS_MODULE = "skills.endoscope"


class _EndoscopeBehaviour(SkillBehaviour):
    """Skill lookup in :mod:`skills.endoscope`; the marker colours come with the rig at set-up."""

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name, behaviour_class_name=behaviour_class_name or self.xml_tag)
        self.markers: Mapping[str, Any] = {}

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if kwargs.get("markers") is not None:
            self.markers = dict(kwargs["markers"])

    def skill_class(self) -> Callable[..., Skill]:
        if self.skill_factory is not None:
            return super().skill_class()
        return getattr(importlib.import_module(ENDOSCOPE_SKILLS_MODULE), self.skill_name)


class EndoscopeFollowBehaviour(_EndoscopeBehaviour):
    """Keep ``target`` (``tool`` or ``hand``) centred; RUNNING while following."""

    skill_name, xml_tag = "EndoscopeFollow", "EndoscopeFollow"
    INPUT_PORTS = {
        "target": PortInformation(data_type=str, description="what to keep centred: tool or hand"),
        "dead_zone": PortInformation(data_type=float, default_value=0.10,
                                     description="no motion while the target is this close to the centre "
                                                 "(fraction of the half-diagonal)"),
    }
    OUTPUT_PORTS = {"detection": PortInformation(data_type=object, description="the latest detection of the target")}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        from skills.endoscope import TARGETS, FollowSettings

        target = self.read_input("target")
        if target not in TARGETS:
            raise ConfigurationError(f"unknown endoscope target {target!r}: choose one of {', '.join(TARGETS)}")
        if target not in self.markers:
            raise ConfigurationError(f"{self.name}: no marker colour for {target!r} (set up with markers=...)")
        dead_zone = float(self.read_input("dead_zone"))
        settle = min(FollowSettings().settle, dead_zone)
        settings = FollowSettings(dead_zone=dead_zone, settle=settle)
        if self.skill_factory is not None:  # a fake from a factory keeps the plain signature
            return build(self.arm, target, self.markers[target], settings)
        others = [rgb for name, rgb in self.markers.items() if name != target]  # remembered where seen
        return build(self.arm, target, self.markers[target], settings, others=others)

    def update(self):
        status = super().update()
        if self.skill is not None and getattr(self.skill, "detection", None) is not None:
            self._set_output("detection", self.skill.detection)
        return status


class EndoscopeViewBehaviour(_EndoscopeBehaviour):
    """Show the view ``preset`` (``hilum``, ``hand-port``, ``overview``); SUCCESS once it is shown."""

    skill_name, xml_tag = "EndoscopeView", "EndoscopeView"
    INPUT_PORTS = {"preset": PortInformation(data_type=str, description="hilum, hand-port or overview")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("preset"))


#: XML tag -> class, for a loader's node registry.
ENDOSCOPE_BEHAVIOURS = {"EndoscopeFollow": EndoscopeFollowBehaviour, "EndoscopeView": EndoscopeViewBehaviour}

for _tag, _cls in ENDOSCOPE_BEHAVIOURS.items():
    register(_cls, id=_tag, kind=NodeKind.ACTION)
