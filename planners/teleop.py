"""Gesture teleoperation: recognised commands -> blackboard -> a reactive behaviour tree.

:func:`teleop_tree` builds the tree (a selector re-evaluated from the top on every tick)::

    Teleop (selector, no memory)
    ├── Guard:   Path blocked?  -> Guard stop            (highest priority)
    ├── Stop:    Command is stop? -> Stop
    ├── Forward: Command is forward? -> Drive forward
    ├── Backward, Turn left, Turn right: likewise
    └── Hold still                                        (no command yet)

Because nothing in it has memory (BT.CPP's ``ReactiveFallback`` and ``ReactiveSequence``), a
new command takes effect in the first tick that sees it: a stop preempts any motion within one
tick, and the guard preempts everything.  The tree is built from the node registry like the
cube-stacking programs, so it exports to BehaviorTree.CPP v4 XML (:func:`planners.xml_io.to_xml`)
and loads back (:func:`planners.xml_io.from_xml`) the same way.

:class:`CommandFeed` pushes sensor samples through a streaming front end and writes each
recognised command to the blackboard (``/teleop/command`` and a growing ``/teleop/command_id``).
"""

from __future__ import annotations

import py_trees
from py_trees.common import Access

from behaviours.teleop import (COMMAND_ID_KEY, COMMAND_KEY, EXECUTED_KEY, GUARD_KEY, GUARD_LOG_KEY,
                               SAFETY_DISTANCE, TELEOP_VELOCITIES)
from skills.errors import ConfigurationError

from .compile import make_node

__all__ = ["teleop_tree", "CommandFeed", "TeleopBlackboard"]

_MOTIONS = ("forward", "backward", "turn_left", "turn_right")


def teleop_tree(safety_distance: float = SAFETY_DISTANCE) -> py_trees.behaviour.Behaviour:
    """The reactive teleoperation tree (unbound: set it up with ``setup(base=base)``)."""
    branches = [
        make_node("ReactiveSequence", "Guard", children=[
            make_node("PathBlocked", "Path blocked?", safety_distance=repr(float(safety_distance))),
            make_node("GuardStop", "Guard stop")]),
        make_node("ReactiveSequence", "Stop", children=[
            make_node("CommandIs", "Command is stop?", command="stop"),
            make_node("StopCommand", "Stop")]),
    ]
    for motion in _MOTIONS:
        branches.append(make_node("ReactiveSequence", motion.replace("_", " ").capitalize(), children=[
            make_node("CommandIs", f"Command is {motion}?", command=motion),
            make_node("DriveCommand", f"Drive {motion}", command=motion)]))
    branches.append(make_node("HoldStill", "Hold still"))
    return make_node("ReactiveFallback", "Teleop", children=branches)


class TeleopBlackboard:
    """The teleop keys on the blackboard: written by the feed, read back for reports."""

    def __init__(self, name: str = "teleop feed"):
        self.client = py_trees.blackboard.Client(name=name)
        for key in (COMMAND_KEY, COMMAND_ID_KEY, EXECUTED_KEY, GUARD_KEY, GUARD_LOG_KEY):
            self.client.register_key(key=key, access=Access.WRITE)
        self.reset()

    def reset(self) -> None:
        self.client.set(COMMAND_KEY, None)
        self.client.set(COMMAND_ID_KEY, 0)
        self.client.set(EXECUTED_KEY, [])
        self.client.set(GUARD_KEY, None)
        self.client.set(GUARD_LOG_KEY, [])

    def post(self, command: str) -> int:
        """Make ``command`` the latest command; returns its id."""
        if command not in TELEOP_VELOCITIES:
            raise ConfigurationError(f"unknown teleoperation command {command!r}; known: {', '.join(TELEOP_VELOCITIES)}")
        cid = int(self.client.get(COMMAND_ID_KEY)) + 1
        self.client.set(COMMAND_KEY, command)
        self.client.set(COMMAND_ID_KEY, cid)
        return cid

    @property
    def command(self):
        return self.client.get(COMMAND_KEY)

    @property
    def executed(self) -> list[dict]:
        return list(self.client.get(EXECUTED_KEY))

    @property
    def guard(self):
        return self.client.get(GUARD_KEY)

    @property
    def guard_log(self) -> list[dict]:
        return list(self.client.get(GUARD_LOG_KEY))


class CommandFeed:
    """Stream sensor samples through a streaming front end; each command event is posted to the blackboard.

    ``feed_until(t)`` pushes every sample stamped up to ``t`` (the world clock), so the robot
    acts on a command when it would have been recognised in real time.  ``translate`` maps a
    recognised label to a teleoperation command (default: the label itself); a label it maps
    to ``None`` is a command the base does not act on (a skeleton's salute): it is recorded in
    ``acknowledged`` (time, label) and nothing is posted.
    """

    def __init__(self, recogniser, timestamps, samples, board: TeleopBlackboard, translate=None):
        self.recogniser = recogniser
        self.timestamps = timestamps
        self.samples = samples
        self.board = board
        self.translate = translate if translate is not None else (lambda label: label)
        self.events: list = []
        self.acknowledged: list[dict] = []
        self._next = 0

    @property
    def finished(self) -> bool:
        return self._next >= len(self.timestamps)

    def feed_until(self, t: float) -> list:
        new = []
        while self._next < len(self.timestamps) and self.timestamps[self._next] <= t:
            for event in self.recogniser.push(self.timestamps[self._next], self.samples[self._next]):
                command = self.translate(event.label)
                if command is None:
                    self.acknowledged.append({"time": round(float(self.timestamps[self._next]), 3),
                                              "command": str(event.label)})
                else:
                    self.board.post(command)
                new.append(event)
            self._next += 1
        self.events.extend(new)
        return new
