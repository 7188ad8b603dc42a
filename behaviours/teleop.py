"""Behaviours of gesture teleoperation: drive a mobile base by the latest recognised command.

The command stream (``planners.teleop``) writes the latest command to the blackboard:

* ``/teleop/command``     name of the latest command (``None`` before the first),
* ``/teleop/command_id``  a number that grows with every new command,

and these behaviours read it.  They record what they did:

* ``/teleop/executed``    list of ``{"id", "command", "time"}``, one per command acted on,
* ``/teleop/guard``       why the wall guard holds the base (``None`` while the path is clear),
* ``/teleop/guard_log``   list of ``{"time", "command", "reason"}``, one per guard episode.

All behaviours take the base at set-up time: ``BehaviourTree(root).setup(base=base)``.
They are node types of the registry (:mod:`behaviours.registry`), so a teleoperation tree is
built, exported to BehaviorTree.CPP XML and loaded back like any program: ``CommandIs`` and
``DriveCommand`` take the ``command`` they answer as a port, ``PathBlocked`` its
``safety_distance``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status
from py_trees.ports import PortInformation

from skills.errors import ConfigurationError, TherbligError
from skills.mobile_base import MobileBase
from skills.velocity import AT_REST, DriveAtVelocity, StopBase, braking_distance

from .ports import PortSpecMixin
from .registry import NodeKind, register

__all__ = ["COMMAND_KEY", "COMMAND_ID_KEY", "EXECUTED_KEY", "GUARD_KEY", "GUARD_LOG_KEY",
           "TELEOP_VELOCITIES", "SAFETY_DISTANCE", "CommandIs", "DriveCommand", "StopCommand",
           "PathBlocked", "GuardStop", "HoldStill", "blocked_reason"]

COMMAND_KEY = "/teleop/command"
COMMAND_ID_KEY = "/teleop/command_id"
EXECUTED_KEY = "/teleop/executed"
GUARD_KEY = "/teleop/guard"
GUARD_LOG_KEY = "/teleop/guard_log"

#: Body velocity (v [m/s], ω [rad/s]) each command asks for; turns are on the spot.
TELEOP_VELOCITIES: dict[str, tuple[float, float]] = {
    "forward": (0.4, 0.0),
    "backward": (-0.25, 0.0),
    "stop": (0.0, 0.0),
    "turn_left": (0.0, 0.6),
    "turn_right": (0.0, -0.6),
}

SAFETY_DISTANCE = 0.30  # m of free space the guard keeps between the body and a wall
TURN_MARGIN = 0.03      # m between the body's turning circle and an obstacle
CORRIDOR_MARGIN = 0.12  # m added to each side of the body: a wall met at a slant is seen before the corner is


def _check_command(command: str) -> str:
    if command not in TELEOP_VELOCITIES:
        raise ConfigurationError(f"unknown teleoperation command {command!r}; known: {', '.join(TELEOP_VELOCITIES)}")
    return command


def _check_safety_distance(value: float) -> float:
    value = float(value)
    if not 0.0 < value < 5.0:
        raise ConfigurationError(f"safety distance must lie in (0, 5) m, got {value}")
    return value


_COMMAND = PortInformation(data_type=str, description="the command: " + ", ".join(TELEOP_VELOCITIES))


class _BaseBehaviour(PortSpecMixin, py_trees.behaviour.Behaviour):
    """Holds the base given at set-up and a blackboard client for the teleop keys."""

    KEYS: dict[str, Access] = {}
    INPUT_PORTS: dict[str, PortInformation]
    OUTPUT_PORTS: dict[str, PortInformation]

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None):
        name = name or type(self).__name__
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.base: MobileBase | None = None
        self.bb = self.attach_blackboard_client(name=name)
        for key, access in self.KEYS.items():
            self.bb.register_key(key=key, access=access)

    def setup(self, **kwargs: Any) -> None:
        if kwargs.get("base") is not None:
            self.base = kwargs["base"]

    def _need_base(self) -> MobileBase:
        if self.base is None:
            raise ConfigurationError(f"behaviour {self.name!r} has no base: set the tree up with "
                                     "BehaviourTree(root).setup(base=base)")
        return self.base

    def _read(self, key: str, default=None):
        return self.bb.get(key) if self.bb.exists(key) else default


class _CommandPort:
    """The ``command`` port: a direct value is checked when the node is built, a key when read."""

    INPUT_PORTS = {"command": _COMMAND}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def setup_ports(self, *args, **kwargs) -> None:
        super().setup_ports(*args, **kwargs)
        value = self.direct_value("command")
        if value is not None:
            _check_command(value)

    @property
    def command(self) -> str:
        return _check_command(self.get_input("command"))


class CommandIs(_CommandPort, _BaseBehaviour):
    """SUCCESS while the latest command is ``command``."""

    KEYS = {COMMAND_KEY: Access.READ}

    def update(self) -> Status:
        return Status.SUCCESS if self._read(COMMAND_KEY) == self.command else Status.FAILURE


class _CommandAction(_BaseBehaviour, register=False):
    KEYS = {COMMAND_ID_KEY: Access.READ, EXECUTED_KEY: Access.WRITE}
    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def _log_executed(self, command: str) -> None:
        cid = self._read(COMMAND_ID_KEY)
        log = list(self._read(EXECUTED_KEY, []) or [])
        if not log or log[-1]["id"] != cid:
            log.append({"id": cid, "command": command, "time": round(self._need_base().time(), 4)})
            self.bb.set(EXECUTED_KEY, log)


class DriveCommand(_CommandPort, _CommandAction):
    """Drive at the command's velocity with a jerk-limited profile; RUNNING while it holds it."""

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None):
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.skill: DriveAtVelocity | None = None

    def initialise(self) -> None:
        base = self._need_base()
        command = self.command
        self.skill = DriveAtVelocity(base, TELEOP_VELOCITIES[command])
        self.skill.start()
        self._log_executed(command)
        self.feedback_message = f"driving at {TELEOP_VELOCITIES[command]}"

    def update(self) -> Status:
        result = self.skill.step()
        self.feedback_message = result.reason or self.feedback_message
        return Status.RUNNING if result.status.value == "running" else Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.skill is not None:
            self.skill.cancel()
            self.skill = None


class StopCommand(_CommandAction):
    """Stop the base (jerk-limited, starting in the tick the stop command is first seen)."""

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None):
        super().__init__(name=name or "Stop", behaviour_class_name=behaviour_class_name)
        self.skill: StopBase | None = None

    def initialise(self) -> None:
        base = self._need_base()
        moving = np.any(np.abs(base.velocity()) > AT_REST)
        target = base.active_profile().target if base.active_profile() is not None else np.zeros(2)
        self.skill = StopBase(base)
        if moving or np.any(target != 0.0):  # re-planning a stop at rest would be a no-op anyway
            self.skill.start()
        self._log_executed("stop")

    def update(self) -> Status:
        result = self.skill.step()
        return Status.SUCCESS if result.status.value == "success" else Status.RUNNING


def blocked_reason(base: MobileBase, command: str | None, safety_distance: float = SAFETY_DISTANCE) -> str | None:
    """Why moving as ``command`` asks (or rolling on as the base does) would come too close to
    an obstacle, or ``None`` if the way is clear.

    Straight motion: the sonar hits in the swept corridor (body width + 2 x 12 cm) ahead of (or
    behind) the body; blocked when the free distance minus the braking distance from the
    current speed is below ``safety_distance``.  Turning on the spot: blocked when a hit lies
    within the body's turning circle plus :data:`TURN_MARGIN`.
    """
    if command is None:
        return None
    v_cmd, w_cmd = TELEOP_VELOCITIES[_check_command(command)]
    v_now = float(base.velocity()[0])
    scan = base.ranges()
    length, width = base.footprint
    dirs = np.stack([np.cos(scan.angles), np.sin(scan.angles)], axis=1)
    hits = scan.origins + scan.ranges[:, None] * dirs
    seen = scan.ranges < scan.max_range - 1e-6
    direction = np.sign(v_now) if abs(v_now) > AT_REST else np.sign(v_cmd)
    if direction != 0.0:
        corridor = seen & (np.abs(hits[:, 1]) <= width / 2 + CORRIDOR_MARGIN) & (direction * hits[:, 0] > 0)
        if np.any(corridor):
            free = float(np.min(direction * hits[corridor, 0]) - length / 2)
            braking = abs(braking_distance(base)) if abs(v_now) > AT_REST else 0.0
            if free - braking < safety_distance:
                way = "ahead" if direction > 0 else "behind"
                return (f"{command}: obstacle {free:.2f} m {way}, braking distance {braking:.2f} m, "
                        f"safety distance {safety_distance:.2f} m")
    if w_cmd != 0.0:
        radius = math.hypot(length / 2, width / 2)
        dist = np.linalg.norm(hits[seen], axis=1) if np.any(seen) else np.array([np.inf])
        if float(np.min(dist)) < radius + TURN_MARGIN:
            return f"{command}: obstacle {float(np.min(dist)) - radius:.2f} m outside the turning circle"
    return None


class PathBlocked(_BaseBehaviour):
    """SUCCESS when the current command would take the base too close to an obstacle.

    Once a command is blocked it stays blocked until a new command arrives (otherwise the
    braking distance shrinking during the stop would release the guard, and the base would
    creep on in stops and starts).  Writes the reason to ``/teleop/guard`` (``None`` when
    clear) and opens a new entry in ``/teleop/guard_log`` when a guard episode begins.
    """

    KEYS = {COMMAND_KEY: Access.READ, COMMAND_ID_KEY: Access.READ, GUARD_KEY: Access.WRITE,
            GUARD_LOG_KEY: Access.WRITE}
    INPUT_PORTS = {"safety_distance": PortInformation(
        data_type=float, required=False, default_value=SAFETY_DISTANCE,
        description="free space, m, the guard keeps between the body and an obstacle (0 to 5)")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None):
        super().__init__(name=name or "Path blocked?", behaviour_class_name=behaviour_class_name)
        self._latched: tuple[object, str] | None = None  # (command id, reason) being held

    def setup_ports(self, *args, **kwargs) -> None:
        super().setup_ports(*args, **kwargs)
        value = self.direct_value("safety_distance")
        if value is not None:
            try:
                metres = float(value)
            except ValueError:
                raise ConfigurationError(f"safety distance must be a number of metres, got {value!r}") from None
            _check_safety_distance(metres)

    @property
    def safety_distance(self) -> float:
        return _check_safety_distance(self.get_input("safety_distance"))

    def update(self) -> Status:
        base = self._need_base()
        command = self._read(COMMAND_KEY)
        cid = self._read(COMMAND_ID_KEY)
        previous = self._read(GUARD_KEY)
        if self._latched is not None and self._latched[0] == cid:
            reason = self._latched[1]
        else:
            try:
                reason = blocked_reason(base, command, self.safety_distance)
            except TherbligError as exc:  # a command the base cannot execute is a reason to hold
                reason = str(exc)
            self._latched = (cid, reason) if reason is not None else None
        self.bb.set(GUARD_KEY, reason)
        if reason is not None and previous is None:
            log = list(self._read(GUARD_LOG_KEY, []) or [])
            log.append({"time": round(base.time(), 4), "command": command, "reason": reason})
            self.bb.set(GUARD_LOG_KEY, log)
        self.feedback_message = reason or "clear"
        return Status.SUCCESS if reason is not None else Status.FAILURE


class GuardStop(_BaseBehaviour):
    """Stop the base because the guard said so: RUNNING while it decelerates, then SUCCESS."""

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None):
        super().__init__(name=name or "Guard stop", behaviour_class_name=behaviour_class_name)
        self.skill: StopBase | None = None

    def initialise(self) -> None:
        base = self._need_base()
        self.skill = StopBase(base)
        profile = base.active_profile()
        if profile is None or np.any(profile.target != 0.0):
            self.skill.start()

    def update(self) -> Status:
        result = self.skill.step()
        return Status.SUCCESS if result.status.value == "success" else Status.RUNNING


class HoldStill(_BaseBehaviour):
    """No command yet: keep the base at rest (RUNNING)."""

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None):
        super().__init__(name=name or "Hold still", behaviour_class_name=behaviour_class_name)

    def update(self) -> Status:
        base = self._need_base()
        profile = base.active_profile()
        if profile is not None and np.any(profile.target != 0.0):
            base.stop()
        return Status.RUNNING


register(CommandIs, kind=NodeKind.CONDITION)
register(PathBlocked, kind=NodeKind.CONDITION)
for _action in (DriveCommand, StopCommand, GuardStop, HoldStill):
    register(_action, kind=NodeKind.ACTION)
