"""The life of a skill: start it, poll it until it ends, cancel it if it is preempted.

Skills are non-blocking so that a behaviour tree can tick while the robot moves: ``step()``
returns RUNNING while a motion executes and SUCCESS or FAILURE (with a named reason) when the
skill is over.  A behaviour in ``behaviours/`` wraps one skill: ``initialise`` → ``start``,
``update`` → ``step``, ``terminate(INVALID)`` → ``cancel``.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any


class SkillStatus(enum.Enum):
    RUNNING = "running"
    SUCCESS = "success"
    FAILURE = "failure"


@dataclass(frozen=True)
class SkillResult:
    """What one poll of a skill says: its status, why it failed, and what it found or did."""

    status: SkillStatus
    reason: str = ""
    value: Any = None

    @classmethod
    def running(cls, reason: str = "") -> "SkillResult":
        return cls(SkillStatus.RUNNING, reason)

    @classmethod
    def success(cls, value: Any = None, reason: str = "") -> "SkillResult":
        return cls(SkillStatus.SUCCESS, reason, value)

    @classmethod
    def failure(cls, reason: str) -> "SkillResult":
        return cls(SkillStatus.FAILURE, reason)


class Skill(ABC):
    """A robot-agnostic, non-blocking action."""

    name: str = "skill"

    @abstractmethod
    def start(self) -> None:
        """Begin the skill (plan and start the first motion). Called once per run."""

    @abstractmethod
    def step(self) -> SkillResult:
        """Advance the skill's own state machine and say how it stands. Never blocks."""

    def cancel(self) -> None:
        """Stop whatever the skill started (a preempted behaviour calls this)."""
