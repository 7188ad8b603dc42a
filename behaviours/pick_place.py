"""The behaviours of the six basic skills (seed 004 §4.1): SH, SHP, TE, G, TL and R, and two helpers.

Each wraps the skill of the same name in :mod:`skills.pick_place`, imported here (see
:class:`behaviours.skill_behaviour.SkillBehaviour` for the life of a skill behaviour).
Ports say where each one reads and writes, so a program exported to BehaviorTree.CPP XML
shows its data flow::

    <Search colour="red" estimate="{cubes/red}"/>                               SH  writes the estimate
    <TransportEmpty estimate="{cubes/red}"/>                                     TE  reads it
    <SearchPrecisely colour="red" estimate="{cubes/red}" refined="{cubes/red}"/> SHP refines it in place
    <Grasp colour="red" estimate="{cubes/red}"/>                                 G   sets /held = red
    <TransportLoaded colour="red" onto="{cubes/blue}"/>                          TL  'dropped' clears /held
    <Release colour="red" onto="{cubes/blue}"/>                                  R   clears /held
    <SearchClear colour="red" estimate="{cubes/red}"/>    SH for checks: fresh or FAILURE, parks the arm if hidden
    <PutDown colour="red" at="{cubes/red}"/>              puts red back on the table at its estimate, clears /held
"""

from __future__ import annotations

import inspect
from typing import Any, Callable

import numpy as np
import py_trees
from py_trees.common import Access
from py_trees.ports import NoDataAvailable, PortInformation

from skills import pick_place as skills
from skills.base import Skill
from skills.perception import CUBE_SIZE, CubeEstimate

from .registry import NodeKind, register
from .skill_behaviour import CUBES_NAMESPACE, SkillBehaviour

__all__ = ["Search", "SearchPrecisely", "TransportEmpty", "Grasp", "TransportLoaded", "Release", "SearchClear",
           "PutDown", "SKILL_BEHAVIOURS"]

_COLOUR = PortInformation(data_type=str, description="colour of the cube this therblig acts on")


def _estimate(what: str) -> PortInformation:
    return PortInformation(data_type=CubeEstimate, description=what)


class Search(SkillBehaviour):
    """SH: find ``colour`` with the camera above the workspace and write its estimate.

    The previous estimate on the same key (if any) is passed to the skill as its prior, used when
    the arm hides the cube from the camera.
    """

    skill_type, therblig = skills.Search, "SH"
    INPUT_PORTS = {"colour": _COLOUR}
    OUTPUT_PORTS = {"estimate": _estimate("where the top camera sees the cube (written on success)")}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        prior = None
        try:
            prior = self.get_last_output("estimate")
        except (NoDataAvailable, KeyError, AttributeError):
            prior = None
        return build(self.arm, self.read_input("colour"), prior)

    def on_success(self, value: Any) -> None:
        self._set_output("estimate", value)


class SearchPrecisely(SkillBehaviour):
    """SHP: look at ``colour`` with the wrist camera near ``estimate``; write the refined estimate.

    ``full_view`` (optional): fail unless that share of the cube's top face shows (see
    :class:`skills.pick_place.SearchPrecisely`); the compiled trees ask it of a place target.  A
    skill factory's stand-in gets it when its signature takes ``full_view`` (or ``**kwargs``);
    one with the plain signature is built as before, without it.
    """

    skill_type, therblig = skills.SearchPrecisely, "SHP"
    INPUT_PORTS = {"colour": _COLOUR, "estimate": _estimate("where the cube is believed to be"),
                   "full_view": PortInformation(data_type=float, required=False, default_value=0.0,
                                                description="share of the top face that must show (0: any sighting)")}
    OUTPUT_PORTS = {"refined": _estimate("where the wrist camera sees the cube (written on success)")}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        full_view = float(self.read_input("full_view"))
        if full_view > 0.0 and (self.skill_factory is None or _accepts(build, "full_view")):
            return build(self.arm, self.read_input("colour"), self.read_input("estimate"), full_view=full_view)
        return build(self.arm, self.read_input("colour"), self.read_input("estimate"))

    def on_success(self, value: Any) -> None:
        self._set_output("refined", value)


def _accepts(build: Callable[..., Skill], keyword: str) -> bool:
    """Whether ``build`` (a skill factory's callable) takes the keyword argument ``keyword``.

    Factories written before a skill gained a keyword keep working: they are built without it.
    """
    try:
        parameters = inspect.signature(build).parameters.values()
    except (TypeError, ValueError):  # no signature to read (a builtin): build it the plain way
        return False
    return any(p.name == keyword and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
               or p.kind is p.VAR_KEYWORD for p in parameters)


def tallest_top(but: str | None = None) -> float | None:
    """The highest cube top [m] among the cube estimates on the blackboard (``but`` left out), or None.

    What TE and TL must carry the hand over (:meth:`skills.pick_place.GeneratorSkill.travel`): the
    estimates are the robot's latest sightings of every cube, a tower's top among them.
    """
    storage = py_trees.blackboard.Blackboard.storage
    tops = [float(v.position[2]) + CUBE_SIZE / 2.0 for k, v in storage.items()
            if k.startswith(CUBES_NAMESPACE + "/") and isinstance(v, CubeEstimate) and v.colour != but]
    return max(tops) if tops else None


class TransportEmpty(SkillBehaviour):
    """TE: open the hand and move it to the pre-grasp pose above ``estimate``.

    The hand crosses the table above the tallest cube the blackboard knows (:func:`tallest_top`);
    a skill factory's stand-in gets ``clear_top`` when its signature takes it (as SHP's
    ``full_view``).
    """

    skill_type, therblig = skills.TransportEmpty, "TE"
    INPUT_PORTS = {"estimate": _estimate("the cube to reach")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        if self.skill_factory is None or _accepts(build, "clear_top"):
            return build(self.arm, self.read_input("estimate"), clear_top=tallest_top())
        return build(self.arm, self.read_input("estimate"))


class Grasp(SkillBehaviour):
    """G: grasp the cube at ``estimate``; on success the hand holds ``colour`` (``/held``)."""

    skill_type, therblig = skills.Grasp, "G"
    hand_access = Access.WRITE
    INPUT_PORTS = {"colour": _COLOUR, "estimate": _estimate("the cube to grasp (refined by SHP)")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("estimate"))

    def on_success(self, value: Any) -> None:
        self.set_held(self.read_input("colour"))

    def on_failure(self, reason: str) -> None:
        self.set_held(None)  # 'missed' or 'not held': nothing is in the hand


class TransportLoaded(SkillBehaviour):
    """TL: carry ``colour`` to above ``onto``; a ``dropped`` failure empties the hand (``/held``).

    The held cube crosses the table above the tallest other cube the blackboard knows
    (:func:`tallest_top`); a skill factory's stand-in gets ``clear_top`` when its signature
    takes it (as SHP's ``full_view``).
    """

    skill_type, therblig = skills.TransportLoaded, "TL"
    hand_access = Access.WRITE
    INPUT_PORTS = {"colour": _COLOUR, "onto": _estimate("the cube to carry it to")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        colour = self.read_input("colour")
        if self.skill_factory is None or _accepts(build, "clear_top"):
            return build(self.arm, colour, self.read_input("onto"), clear_top=tallest_top(but=colour))
        return build(self.arm, colour, self.read_input("onto"))

    def on_failure(self, reason: str) -> None:
        if reason.startswith("dropped"):
            self.set_held(None)


class Release(SkillBehaviour):
    """R: put ``colour`` down on ``onto`` and retreat; on success the hand is empty (``/held``)."""

    skill_type, therblig = skills.Release, "R"
    hand_access = Access.WRITE
    INPUT_PORTS = {"colour": _COLOUR, "onto": _estimate("the cube to put it on")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("colour"), self.read_input("onto"))

    def on_success(self, value: Any) -> None:
        self.set_held(None)

    def on_failure(self, reason: str) -> None:
        if reason.startswith("dropped"):
            self.set_held(None)


class SearchClear(SkillBehaviour):
    """SH for a check: write a fresh top-camera estimate of ``colour``, or fail; never from memory.

    If the arm hides the cube, the skill moves the arm to its park configuration and looks again.
    The park configuration is the arm's joint configuration when the tree is set up (the start of
    the run, where the arm stands clear of the camera), or ``setup(park=q)``.
    """

    skill_type, therblig = skills.SearchClear, "SH"
    INPUT_PORTS = {"colour": _COLOUR}
    OUTPUT_PORTS = {"estimate": _estimate("where the top camera sees the cube now (written on success)")}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.park: np.ndarray | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if kwargs.get("park") is not None:
            self.park = np.asarray(kwargs["park"], dtype=float)
        elif kwargs.get("arm") is not None and hasattr(self.arm, "joint_positions"):
            self.park = np.asarray(self.arm.joint_positions(), dtype=float).copy()  # set up at the start of a run

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("colour"), self.park)

    def on_success(self, value: Any) -> None:
        self._set_output("estimate", value)


class PutDown(SkillBehaviour):
    """Put the held ``colour`` back on the table at ``at`` (not a release onto a cube: not an R).

    Used when the cube it was to go on has been knocked away; on success the hand is empty.
    """

    skill_type, therblig = skills.PutDown, ""
    hand_access = Access.WRITE
    INPUT_PORTS = {"colour": _COLOUR, "at": _estimate("where on the table to set it (where it was picked)")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def make_skill(self, build: Callable[..., Skill]) -> Skill:
        return build(self.arm, self.read_input("colour"), self.read_input("at"))

    def on_success(self, value: Any) -> None:
        self.set_held(None)

    def on_failure(self, reason: str) -> None:
        if reason.startswith("dropped"):
            self.set_held(None)


SKILL_BEHAVIOURS = (Search, SearchPrecisely, TransportEmpty, Grasp, TransportLoaded, Release, SearchClear, PutDown)
"""The skill behaviours by class; their class names are their XML tags."""

for _behaviour in SKILL_BEHAVIOURS:
    register(_behaviour, kind=NodeKind.ACTION)
