"""A py_trees behaviour that runs one :class:`skills.base.Skill` without blocking the tree.

The skill's life maps onto the behaviour's life::

    setup(arm=..., skill_factory=...)   remember the robot (and, in tests, where skills come from)
    initialise()                        read the input ports, build the skill, skill.start()
    update()                            skill.step() -> RUNNING / SUCCESS / FAILURE (reason -> feedback)
    terminate(INVALID) while RUNNING    skill.cancel(): a preempted behaviour stops its motion

The robot is not part of the program: trees are built (or loaded from XML) unbound and get their
arm at set-up time, the py_trees way: ``py_trees.trees.BehaviourTree(root).setup(arm=arm)``
(or :func:`planners.compile.bind`).  Each behaviour names the skill class it runs
(:attr:`SkillBehaviour.skill_type`, imported from ``skills.pick_place``); a ``skill_factory``
mapping ``{skill class name: callable}`` given to ``setup`` replaces it (tests pass fakes
this way).

The hand state lives on the blackboard under :data:`HELD_KEY` (the colour of the held cube, or
``None``); the skill behaviours that change what the hand holds (G, TL, R) keep it up to date.
"""

from __future__ import annotations

from typing import Any, Callable, ClassVar, Mapping

import py_trees
from py_trees.common import Access, Status
from py_trees.ports import NoDataAvailable

from skills.base import Skill, SkillResult, SkillStatus
from skills.errors import ConfigurationError, TherbligError

from .bt.timing import Sleep as _BTSleep
from .ports import PortSpecMixin

__all__ = ["HELD_KEY", "CUBES_NAMESPACE", "cube_key", "PortSpecMixin", "SkillBehaviour", "Sleep"]

HELD_KEY = "/held"
"""Blackboard key of the colour of the cube in the hand (``None`` or absent: the hand is empty)."""

CUBES_NAMESPACE = "/cubes"
"""Blackboard namespace of the latest cube estimates: ``/cubes/<colour>`` holds a CubeEstimate."""


def cube_key(colour: str) -> str:
    """The blackboard key of the latest estimate of ``colour``, e.g. ``/cubes/red``."""
    return f"{CUBES_NAMESPACE}/{colour}"


class SkillBehaviour(PortSpecMixin, py_trees.behaviour.Behaviour):
    """Run one skill: RUNNING while it moves, SUCCESS or FAILURE (with its reason) when it ends.

    Subclasses declare ``INPUT_PORTS``/``OUTPUT_PORTS``, name the skill class they run in
    :attr:`skill_type` and build it in :meth:`make_skill`; :meth:`on_success` and
    :meth:`on_failure` write what the skill found or changed to the blackboard.

    Life:

    * ``setup(arm=..., skill_factory=...)``: keep the arm; nothing moves.
    * ``initialise()``: read the ports, build the skill and ``start()`` it.  Missing input (e.g.
      no estimate yet) or a user-fixable error while starting becomes a FAILURE with that reason.
    * ``update()``: ``step()`` the skill once; never blocks.
    * ``terminate(new_status)``: if the behaviour is interrupted (``INVALID``) while RUNNING, the
      skill is cancelled so the arm stops.
    """

    skill_type: ClassVar[type[Skill] | None] = None
    therblig: ClassVar[str] = ""
    # Starts motion that outlives a tick: BT.CPP reactive nodes (behaviours.bt) halt a running
    # sibling before such a behaviour starts.
    asynchronous: ClassVar[bool] = True
    # The hand-state key is written by G, TL and R, read by Holding.
    hand_access: ClassVar[Access | None] = None

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or type(self).__name__, behaviour_class_name=behaviour_class_name)
        self.arm: Any = None
        self.skill_factory: Mapping[str, Callable[..., Skill]] | None = None
        self.skill: Skill | None = None
        self.last_result: SkillResult | None = None
        self._early_failure: str | None = None
        self.hand = None
        if self.hand_access is not None:
            self.hand = self.attach_blackboard_client(name=f"{self.name} (hand)")
            self.hand.register_key(key=HELD_KEY, access=self.hand_access)

    # -- set-up --------------------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        """Take the robot (``arm=``) and optionally a ``skill_factory`` mapping; nothing moves."""
        if kwargs.get("arm") is not None:
            self.arm = kwargs["arm"]
        if kwargs.get("skill_factory") is not None:
            self.skill_factory = kwargs["skill_factory"]

    @property
    def skill_name(self) -> str:
        """The name of the skill class this behaviour runs (the key of a ``skill_factory``)."""
        return self.skill_type.__name__ if self.skill_type is not None else ""

    def skill_class(self) -> Callable[..., Skill]:
        """The callable that builds this behaviour's skill (a fake from the factory, or the real class)."""
        if self.skill_factory is not None:
            try:
                return self.skill_factory[self.skill_name]
            except KeyError:
                raise ConfigurationError(f"{self.name}: the skill factory has no {self.skill_name!r}") from None
        if self.skill_type is None:
            raise ConfigurationError(f"{self.name}: {type(self).__name__} names no skill class (skill_type)")
        return self.skill_type

    def make_skill(self, build: Callable[..., Skill]) -> Skill:  # pragma: no cover - abstract
        """Read the input ports and build the skill with ``build(self.arm, ...)``."""
        raise NotImplementedError

    def on_success(self, value: Any) -> None:
        """Write what the skill found (``SkillResult.value``) to the output ports or blackboard."""

    def on_failure(self, reason: str) -> None:
        """Record what a failure changed in the world (e.g. a dropped cube leaves the hand)."""

    # -- the hand state ------------------------------------------------------------------
    def set_held(self, colour: str | None) -> None:
        self.hand.set(HELD_KEY, colour)

    # -- life ----------------------------------------------------------------------------
    def initialise(self) -> None:
        """Build and start the skill from the ports; a missing input becomes a FAILURE reason."""
        self.skill, self.last_result, self._early_failure = None, None, None
        if self.arm is None:
            raise ConfigurationError(f"behaviour {self.name!r} has no arm: set the tree up with "
                                     "BehaviourTree(root).setup(arm=arm) or planners.compile.bind(root, arm)")
        try:
            self.skill = self.make_skill(self.skill_class())
            self.skill.start()
        except NoDataAvailable as exc:
            self._early_failure = f"missing input: {exc}"
        except TherbligError as exc:
            self._early_failure = str(exc)
        self.feedback_message = self._early_failure or "started"

    def update(self) -> Status:
        """Step the skill once and translate its status; the failure reason becomes the feedback."""
        if self._early_failure is not None:
            self.feedback_message = self._early_failure
            self.on_failure(self._early_failure)
            return Status.FAILURE
        try:
            result = self.skill.step()
        except TherbligError as exc:
            result = SkillResult.failure(str(exc))
        self.last_result = result
        if result.status is SkillStatus.RUNNING:
            self.feedback_message = result.reason or "running"
            return Status.RUNNING
        if result.status is SkillStatus.SUCCESS:
            self.on_success(result.value)
            self.feedback_message = result.reason or "done"
            return Status.SUCCESS
        reason = result.reason or "failed (no reason given)"
        self.feedback_message = reason
        self.on_failure(reason)
        return Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        """Cancel the skill if the behaviour is preempted while it runs (the arm must stop)."""
        if new_status == Status.INVALID and self.status == Status.RUNNING and self.skill is not None:
            self.skill.cancel()
            self.feedback_message = "cancelled"
        if new_status == Status.INVALID:
            self.skill = None


# BT.CPP's Sleep on the tree's clock (the arm's time() when the tree is set up with arm=...).
Sleep = _BTSleep
