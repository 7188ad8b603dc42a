"""Teleoperation: a Pioneer 3-DX driven by wrist-IMU gestures streamed through the recogniser.

A simulated user makes a session of 20 gestures (the seed picks the session; it is never one
the recogniser was trained on).  The IMU stream is pushed, in step with the world clock,
through the multilayer recogniser (spotting network, lower HMMs, upper HMM); each recognised
command goes to the blackboard, and a reactive behaviour tree drives the base with
jerk-limited velocity profiles: forward 0.4 m/s, backward 0.25 m/s, turns on the spot at
0.6 rad/s, stop.  A stop preempts any motion within one tick (30 Hz); a wall guard stops the
base at the safety distance from the arena's walls and reports why.

This module is the scenario as a library (:class:`Teleoperation` for :mod:`scenes.runner`,
:func:`run` for the judged figures); the command ``therblig run teleop`` is
:mod:`therblig.commands.run_teleop`.  The tree is a session, not a task: it runs until the
stream has ended and :data:`TAIL_S` more seconds have passed.  The recogniser is the one shipped
in gestures/imu/data/recogniser.npz (see gestures/imu/pretrained.py), or trained at start-up.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass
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


class Teleoperation(Scenario):
    """One unseen session of ``user`` (``seed`` picks it) driving the base through the recogniser."""

    tick_period = 1.0 / TICK_HZ
    finish_on_completion = False   # a session: the reactive tree runs until the stream is over

    def __init__(self, user: int, seed: int, safety_distance: float = DEFAULT_SAFETY_DISTANCE,
                 retrain: bool = False) -> None:
        from gestures.imu import pretrained
        from gestures.imu.simulator import simulate_session

        if user not in pretrained.USERS:
            raise ConfigurationError(f"--user must be one of {list(pretrained.USERS)} (the users the recogniser "
                                     f"was trained on), got {user}")
        if seed < 0:
            raise ConfigurationError(f"--seed must be a non-negative integer, got {seed}")
        if not 0.05 <= safety_distance <= 2.0:
            raise ConfigurationError(f"--safety-distance must lie in [0.05, 2] m, got {safety_distance}")
        self.user, self.seed, self.safety_distance, self.retrain = user, seed, safety_distance, retrain
        self.wall0 = time.perf_counter()
        self.model = pretrained.train_default() if retrain else pretrained.load_pretrained()
        self.session = simulate_session(user, pretrained.FIRST_UNSEEN_SESSION + seed, pretrained.POPULATION_SEED)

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
        from gestures.imu.streaming import StreamingRecogniser
        from planners.teleop import CommandFeed, teleop_tree

        tree = py_trees.trees.BehaviourTree(teleop_tree(self.safety_distance))
        tree.setup(base=scene.base)
        scene.feed = CommandFeed(StreamingRecogniser(self.model), self.session.timestamps,
                                 self.session.samples, scene.board)
        return tree

    def deadline(self, scene: TeleopScene) -> float:
        return self.session.timestamps[-1] + TAIL_S

    def before_tick(self, scene: TeleopScene) -> None:
        scene.feed.feed_until(scene.world.time)

    def judge(self, scene: TeleopScene, episode: Episode) -> dict:
        from gestures.imu import pretrained
        from gestures.imu.recogniser import match_segments
        from gestures.imu.simulator import COMMANDS
        from gestures.base import Segment

        session, feed, board = self.session, scene.feed, scene.board
        pose = scene.base.pose()
        collisions = scene.base.collisions
        end_time = self.deadline(scene)
        rate = session.sample_rate_hz
        spotted = [Segment(int(round(e.start * rate)), int(round(e.end * rate)), detected=0) for e in feed.events]
        match = match_segments(session.segments, spotted)
        correct = sum(m is not None and feed.events[m].details["index"] == g.command for g, m in zip(session.segments, match))
        return {
            "user": self.user,
            "seed": self.seed,
            "session": pretrained.FIRST_UNSEEN_SESSION + self.seed,
            "model": "trained at start-up" if self.retrain else str(pretrained.PRETRAINED_PATH.name) + " (shipped)",
            "commands_true": [COMMANDS[c] for c in session.commands],
            "commands_recognised": [e.label for e in feed.events],
            "commands_lower_layer": [e.details["lower_command"] for e in feed.events],
            "commands_executed": [e["command"] for e in board.executed],
            "accuracy": correct / len(session.segments),
            "false_alarms": len(feed.events) - sum(m is not None for m in match),
            "guard_stops": board.guard_log,
            "collisions": int(collisions),
            "final_pose": {"x": round(float(pose.x), 4), "y": round(float(pose.y), 4),
                           "yaw_deg": round(math.degrees(float(pose.yaw)), 2)},
            "latency_ms_median": float(np.median([e.latency for e in feed.events]) * 1e3) if feed.events else None,
            "sim_time_s": round(float(end_time), 3),
            "ticks": episode.ticks,
            "wall_time_s": round(time.perf_counter() - self.wall0, 3),
            "real_time_factor": round(float(end_time) / episode.tick_wall_s, 1) if episode.tick_wall_s > 0 else None,
        }


def run(user: int, seed: int, safety_distance: float = DEFAULT_SAFETY_DISTANCE, retrain: bool = False) -> dict:
    """Stream one unseen session into the base and return the judged figures (a JSON-ready dict)."""
    return run_scenario(Teleoperation(user, seed, safety_distance, retrain)).result
