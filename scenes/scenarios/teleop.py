"""Teleoperation: a Pioneer 3-DX driven by gestures streamed through a recogniser.

One scenario, :class:`Teleoperation`, for every sensor: what differs between them is a
:class:`CommandStream` (the user's recorded stream, the streaming front end that recognises
it, how a recognised label maps to a base command, and how the events are scored against the
truth).  Two streams ship:

- :class:`ImuCommands` (``therblig run teleop``, seed 001 §3.3): a session of 20 wrist-IMU
  gestures through the multilayer recogniser (spotting network, lower HMMs, upper HMM); the
  recogniser is the one shipped in gestures/imu/data/recogniser.npz (see
  gestures/imu/pretrained.py), or trained at start-up;
- :class:`SkeletonCommands` (``therblig run skeleton-teleop``, seed 003 §IV): a held-out
  user's skeleton stream of 12 commands, spotted by 25 still frames and recognised by the
  Laban-feature HMMs trained at start-up on the other users; move forward/backward, turn
  left/right and stop drive the base, stand up, sit down and salute are acknowledged only.

Each recognised command goes to the blackboard, and a reactive behaviour tree drives the base
with jerk-limited velocity profiles: forward 0.4 m/s, backward 0.25 m/s, turns on the spot at
0.6 rad/s, stop.  A stop preempts any motion within one tick (30 Hz); a wall guard stops the
base at the safety distance from the arena's walls and reports why.

This module is the scenario as a library (:class:`Teleoperation` for :mod:`scenes.runner`,
:func:`run` and :func:`run_skeleton` for the judged figures); the commands are
:mod:`therblig.commands.run_teleop` and :mod:`therblig.commands.run_skeleton_teleop`.  The
tree is a session, not a task: it runs until the stream has ended and :data:`TAIL_S` more
seconds have passed.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import py_trees

from scenes.runner import Episode, Scenario, run_scenario
from skills.errors import ConfigurationError

TICK_HZ = 30.0          # behaviour-tree ticks per second of simulation
TAIL_S = 3.0            # s of simulation after the last sample
ARENA = (6.0, 6.0)      # m
DEFAULT_SAFETY_DISTANCE = 0.30  # m of free space the wall guard keeps in front of the body


@dataclass
class TeleopScene:
    """The arena world, the base in it, the blackboard and the stream that feeds it."""

    world: Any
    base: Any
    board: Any
    feed: Any = None


class CommandStream(ABC):
    """The sensor side of a teleoperation session: a recorded stream and how it is recognised.

    Subclasses set ``user``, ``seed``, ``session``, ``model`` (a description of the recogniser),
    ``timestamps`` (s) and ``samples`` (one row per timestamp) in their constructor, after
    checking their input (a :class:`ConfigurationError` before anything is built).
    """

    user: int
    seed: int
    session: int
    model: str
    timestamps: np.ndarray
    samples: np.ndarray

    @abstractmethod
    def front_end(self):
        """A fresh :class:`gestures.base.StreamingFrontEnd` for the stream."""

    def translate(self, label):
        """The base command for a recognised ``label``, or ``None`` to acknowledge it only."""
        return label

    @property
    @abstractmethod
    def commands_true(self) -> list[str]:
        """The commands the user made, in order."""

    @abstractmethod
    def score(self, events: list) -> dict:
        """``accuracy``, ``false_alarms`` and ``commands_lower_layer`` of the recognised events."""


class ImuCommands(CommandStream):
    """One unseen wrist-IMU session of ``user`` (``seed`` picks it), multilayer recogniser."""

    def __init__(self, user: int, seed: int, retrain: bool = False) -> None:
        from gestures.imu import pretrained
        from gestures.imu.simulator import simulate_session

        if user not in pretrained.USERS:
            raise ConfigurationError(f"--user must be one of {list(pretrained.USERS)} (the users the recogniser "
                                     f"was trained on), got {user}")
        _check_seed(seed)
        self.user, self.seed, self.retrain = user, seed, retrain
        self.wall0 = time.perf_counter()
        self.session = pretrained.FIRST_UNSEEN_SESSION + seed
        self.model = "trained at start-up" if retrain else str(pretrained.PRETRAINED_PATH.name) + " (shipped)"
        self.recogniser = pretrained.train_default() if retrain else pretrained.load_pretrained()
        self.recording = simulate_session(user, self.session, pretrained.POPULATION_SEED)
        self.timestamps, self.samples = self.recording.timestamps, self.recording.samples

    def front_end(self):
        from gestures.imu.streaming import StreamingRecogniser
        return StreamingRecogniser(self.recogniser)

    @property
    def commands_true(self) -> list[str]:
        from gestures.imu.simulator import COMMANDS
        return [COMMANDS[c] for c in self.recording.commands]

    def score(self, events: list) -> dict:
        from gestures.base import Segment
        from gestures.imu.recogniser import match_segments

        rec = self.recording
        rate = rec.sample_rate_hz
        spotted = [Segment(int(round(e.start * rate)), int(round(e.end * rate)), detected=0) for e in events]
        match = match_segments(rec.segments, spotted)
        correct = sum(m is not None and events[m].details["index"] == g.command for g, m in zip(rec.segments, match))
        return {"accuracy": correct / len(rec.segments),
                "false_alarms": len(events) - sum(m is not None for m in match),
                "commands_lower_layer": [e.details["lower_command"] for e in events]}


#: the skeleton commands of seed 003 §IV the base acts on; the others are acknowledged only
SKELETON_DRIVE = {"move_forward": "forward", "move_backward": "backward", "turn_left": "turn_left",
                  "turn_right": "turn_right", "stop": "stop"}
SKELETON_USERS = 6          # simulated population: --user is held out, the others train the recogniser
SKELETON_TRAIN_REPS = 4     # repetitions of each command per training user
SKELETON_SESSION_LENGTH = 12
SKELETON_POPULATION_SEED = 0


class SkeletonCommands(CommandStream):
    """A held-out user's skeleton stream (seed 003): still-frame spotting and Laban-feature HMMs.

    The recogniser is trained at start-up on the other ``SKELETON_USERS - 1`` users
    (``train_reps`` isolated repetitions of each of the eight commands); ``seed`` picks the
    session: the eight commands in a seeded order, then four more motion commands (``commands``
    replaces them by commands of one's choice).
    """

    def __init__(self, user: int, seed: int, train_reps: int = SKELETON_TRAIN_REPS, commands=None) -> None:
        if user not in range(SKELETON_USERS):
            raise ConfigurationError(f"--user must be one of {list(range(SKELETON_USERS))} (the simulated "
                                     f"population; the others train the recogniser), got {user}")
        _check_seed(seed)
        if train_reps < 1:
            raise ConfigurationError(f"train_reps must be at least 1, got {train_reps}")
        from gestures.skeleton.simulator import COMMANDS, simulate_gesture, simulate_stream
        from gestures.skeleton import LabanHMMRecogniser

        self.user, self.seed, self.session = user, seed, seed
        self.wall0 = time.perf_counter()
        others = [u for u in range(SKELETON_USERS) if u != user]
        rng = np.random.default_rng([SKELETON_POPULATION_SEED, user, seed, 13])
        order = [str(c) for c in rng.permutation(COMMANDS)]
        order += [str(c) for c in rng.choice(sorted(SKELETON_DRIVE), SKELETON_SESSION_LENGTH - len(order))]
        if commands is not None:
            order = [str(c) for c in commands]
            if not order:
                raise ConfigurationError("a session needs at least one command")
        recs = [simulate_gesture(c, u, r, SKELETON_POPULATION_SEED) for u in others for c in COMMANDS
                for r in range(train_reps)]
        self.recogniser = LabanHMMRecogniser().fit([r.frames for r in recs], [r.command for r in recs])
        self.model = (f"LabanHMMRecogniser trained at start-up on users {others} x {train_reps} repetitions "
                      "(seed 003: T=60, 12 symbols, banded left-right HMMs)")
        self.stream = simulate_stream(order, user, 1 + seed, SKELETON_POPULATION_SEED)
        self.timestamps, self.samples = self.stream.times, self.stream.frames

    def front_end(self):
        from gestures.skeleton.streaming import StillnessSpotter
        return StillnessSpotter(self.recogniser)

    def translate(self, label):
        return SKELETON_DRIVE.get(str(label))

    @property
    def commands_true(self) -> list[str]:
        return [c for c, _, _ in self.stream.truth]

    def score(self, events: list) -> dict:
        """A true gesture is matched to the first unused event overlapping it in time."""
        times, used, correct = self.timestamps, set(), 0
        for command, start, end in self.stream.truth:
            t_start, t_end = times[start], times[end - 1]
            hit = [i for i, e in enumerate(events) if i not in used and e.start <= t_end and e.end >= t_start]
            if hit:
                used.add(hit[0])
                correct += events[hit[0]].label == command
        return {"accuracy": correct / len(self.stream.truth), "false_alarms": len(events) - len(used),
                "commands_lower_layer": None}   # one layer: no lower-layer guess to report


def check_safety_distance(safety_distance: float) -> None:
    if not 0.05 <= safety_distance <= 2.0:
        raise ConfigurationError(f"--safety-distance must lie in [0.05, 2] m, got {safety_distance}")


def _check_seed(seed: int) -> None:
    if seed < 0:
        raise ConfigurationError(f"--seed must be a non-negative integer, got {seed}")


class Teleoperation(Scenario):
    """A :class:`CommandStream` driving the base through its recogniser."""

    tick_period = 1.0 / TICK_HZ
    finish_on_completion = False   # a session: the reactive tree runs until the stream is over

    def __init__(self, source: CommandStream, safety_distance: float = DEFAULT_SAFETY_DISTANCE) -> None:
        check_safety_distance(safety_distance)
        self.source, self.safety_distance = source, safety_distance
        self.wall0 = getattr(source, "wall0", time.perf_counter())   # the wall clock counts training too

    @contextmanager
    def build(self):
        from planners.teleop import TeleopBlackboard
        from scenes.sim.diff_drive import DiffDriveBase
        from scenes.sim.world import World
        from scenes.worlds.arena import build_arena

        py_trees.blackboard.Blackboard.clear()
        board = TeleopBlackboard()
        world = World()
        try:
            arena = build_arena(world, ARENA)
            yield TeleopScene(world=world, base=DiffDriveBase(world, obstacles=arena.walls), board=board)
        finally:
            world.close()

    def bind(self, scene: TeleopScene) -> py_trees.trees.BehaviourTree:
        from planners.teleop import CommandFeed, teleop_tree

        tree = py_trees.trees.BehaviourTree(teleop_tree(self.safety_distance))
        tree.setup(base=scene.base)
        src = self.source
        scene.feed = CommandFeed(src.front_end(), src.timestamps, src.samples, scene.board, translate=src.translate)
        return tree

    def deadline(self, scene: TeleopScene) -> float:
        return float(self.source.timestamps[-1]) + TAIL_S

    def before_tick(self, scene: TeleopScene) -> None:
        scene.feed.feed_until(scene.world.time)

    def judge(self, scene: TeleopScene, episode: Episode) -> dict:
        src, feed, board = self.source, scene.feed, scene.board
        pose = scene.base.pose()
        end_time = self.deadline(scene)
        score = src.score(feed.events)
        return {
            "user": src.user,
            "seed": src.seed,
            "session": src.session,
            "model": src.model,
            "commands_true": src.commands_true,
            "commands_recognised": [str(e.label) for e in feed.events],
            "commands_lower_layer": score["commands_lower_layer"],
            "commands_executed": [e["command"] for e in board.executed],
            "commands_acknowledged": feed.acknowledged,
            "accuracy": score["accuracy"],
            "false_alarms": score["false_alarms"],
            "guard_stops": board.guard_log,
            "collisions": int(scene.base.collisions),
            "final_pose": {"x": round(float(pose.x), 4), "y": round(float(pose.y), 4),
                           "yaw_deg": round(math.degrees(float(pose.yaw)), 2)},
            "latency_ms_median": float(np.median([e.latency for e in feed.events]) * 1e3) if feed.events else None,
            "sim_time_s": round(float(end_time), 3),
            "ticks": episode.ticks,
            "wall_time_s": round(time.perf_counter() - self.wall0, 3),
            "real_time_factor": round(float(end_time) / episode.tick_wall_s, 1) if episode.tick_wall_s > 0 else None,
        }

    def write_artefacts(self, scene: TeleopScene, result: dict, out: Path) -> list[str]:
        from common.files import write_json
        path = out / "result.json"
        write_json(path, result)
        return [str(path)]


def run(user: int, seed: int, safety_distance: float = DEFAULT_SAFETY_DISTANCE, retrain: bool = False) -> dict:
    """Stream one unseen wrist-IMU session into the base and return the judged figures (a JSON-ready dict)."""
    check_safety_distance(safety_distance)
    return run_scenario(Teleoperation(ImuCommands(user, seed, retrain), safety_distance)).result


def run_skeleton(user: int, seed: int, safety_distance: float = DEFAULT_SAFETY_DISTANCE, out=None,
                 train_reps: int = SKELETON_TRAIN_REPS, commands=None) -> dict:
    """Stream a held-out user's skeleton session into the base; the judged figures (JSON-ready).

    With ``out`` the run log (run-log.jsonl) and result.json are written there."""
    check_safety_distance(safety_distance)
    return run_scenario(Teleoperation(SkeletonCommands(user, seed, train_reps, commands), safety_distance), out).result
