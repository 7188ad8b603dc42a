"""Drive a Pioneer 3-DX with wrist-IMU gestures: a simulated session is recognised and executed.

A simulated user (--user) makes a session of 20 gestures (--seed picks the session; it is
never one the recogniser was trained on).  The IMU stream is pushed, in step with the world
clock, through the multilayer recogniser (spotting network, lower HMMs, upper HMM); each
recognised command goes to the blackboard, and a reactive behaviour tree drives the base with
jerk-limited velocity profiles: forward 0.4 m/s, backward 0.25 m/s, turns on the spot at
0.6 rad/s, stop.  A stop preempts any motion within one tick (30 Hz); a wall guard stops the
base at the safety distance from the arena's walls and reports why.

The recogniser is the one shipped in gestures/imu/data/recognizer.npz (trained on sessions
0-6 of users 0-2, see gestures/imu/pretrained.py); --retrain trains the same one at start-up
instead (one to two minutes).

examples:
  therblig run teleop --user 2 --seed 5
  therblig run teleop --user 0 --seed 1 --json
  therblig run teleop --user 1 --seed 3 --safety-distance 0.5

exit status: 0 when the run ends without a collision, 1 after a collision, 2 on bad input.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import py_trees

from skills.errors import ConfigurationError

TICK_HZ = 30.0          # behaviour-tree ticks per second of simulation
TAIL_S = 3.0            # s of simulation after the last sample
ARENA = (6.0, 6.0)      # m


def add_arguments(parser) -> None:
    parser.add_argument("--user", type=int, default=2,
                        help="simulated user 0, 1 or 2 (the users the recogniser knows; default 2)")
    parser.add_argument("--seed", type=int, default=5,
                        help="which unseen session of that user to stream (default 5)")
    parser.add_argument("--safety-distance", type=float, default=0.30,
                        help="free space in metres the wall guard keeps in front of the body (default 0.30)")
    parser.add_argument("--retrain", action="store_true",
                        help="train the recogniser at start-up instead of loading the shipped model")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(user: int, seed: int, safety_distance: float = 0.30, retrain: bool = False) -> dict:
    from gestures.imu import pretrained
    from gestures.imu.recognizer import match_segments
    from gestures.imu.simulator import COMMANDS, simulate_session
    from gestures.imu.spotting import Segment
    from gestures.imu.streaming import StreamingRecognizer
    from planners.teleop import CommandFeed, TeleopBlackboard, teleop_tree
    from scenes.sim.diff_drive import DiffDriveBase
    from scenes.sim.world import World
    from scenes.worlds.arena import build_arena

    if user not in pretrained.USERS:
        raise ConfigurationError(f"--user must be one of {list(pretrained.USERS)} (the users the recogniser "
                                 f"was trained on), got {user}")
    if seed < 0:
        raise ConfigurationError(f"--seed must be a non-negative integer, got {seed}")
    if not 0.05 <= safety_distance <= 2.0:
        raise ConfigurationError(f"--safety-distance must lie in [0.05, 2] m, got {safety_distance}")
    wall0 = time.perf_counter()
    model = pretrained.train_default() if retrain else pretrained.load_pretrained()
    session = simulate_session(user, pretrained.FIRST_UNSEEN_SESSION + seed, pretrained.POPULATION_SEED)

    py_trees.blackboard.Blackboard.clear()
    board = TeleopBlackboard()
    world = World()
    try:
        arena = build_arena(world, ARENA)
        base = DiffDriveBase(world, obstacles=arena.walls)
        tree = py_trees.trees.BehaviourTree(teleop_tree(safety_distance))
        tree.setup(base=base)
        feed = CommandFeed(StreamingRecognizer(model), session.timestamps, session.samples, board)
        steps_per_tick = max(1, int(round(1.0 / (TICK_HZ * world.timestep))))
        end_time = session.timestamps[-1] + TAIL_S
        ticks = 0
        sim0 = time.perf_counter()
        while world.time < end_time:
            feed.feed_until(world.time)
            tree.tick()
            ticks += 1
            world.step(steps_per_tick)
        sim_wall = time.perf_counter() - sim0
        pose = base.pose()
        collisions = base.collisions
    finally:
        world.close()

    rate = session.sample_rate_hz
    spotted = [Segment(int(round(e.start_time * rate)), int(round(e.end_time * rate)), 0) for e in feed.events]
    match = match_segments(session.segments, spotted)
    correct = sum(m is not None and feed.events[m].index == g.command for g, m in zip(session.segments, match))
    return {
        "user": user,
        "seed": seed,
        "session": pretrained.FIRST_UNSEEN_SESSION + seed,
        "model": "trained at start-up" if retrain else str(pretrained.PRETRAINED_PATH.name) + " (shipped)",
        "commands_true": [COMMANDS[c] for c in session.commands],
        "commands_recognised": [e.command for e in feed.events],
        "commands_lower_layer": [e.lower_command for e in feed.events],
        "commands_executed": [e["command"] for e in board.executed],
        "accuracy": correct / len(session.segments),
        "false_alarms": len(feed.events) - sum(m is not None for m in match),
        "guard_stops": board.guard_log,
        "collisions": int(collisions),
        "final_pose": {"x": round(float(pose.x), 4), "y": round(float(pose.y), 4),
                       "yaw_deg": round(math.degrees(float(pose.yaw)), 2)},
        "latency_ms_median": float(np.median([e.latency_s for e in feed.events]) * 1e3) if feed.events else None,
        "sim_time_s": round(float(end_time), 3),
        "ticks": ticks,
        "wall_time_s": round(time.perf_counter() - wall0, 3),
        "real_time_factor": round(float(end_time) / sim_wall, 1) if sim_wall > 0 else None,
    }


def main(args) -> int:
    r = run(args.user, args.seed, args.safety_distance, args.retrain)
    if args.json:
        print(json.dumps(r))
    else:
        print(f"teleop: user {r['user']}, session {r['session']} ({r['model']})")
        print(f"  true        ({len(r['commands_true'])}): {' '.join(r['commands_true'])}")
        print(f"  recognised  ({len(r['commands_recognised'])}): {' '.join(r['commands_recognised'])}")
        print(f"  executed    ({len(r['commands_executed'])}): {' '.join(r['commands_executed'])}")
        print(f"  accuracy {100 * r['accuracy']:.1f} %, false alarms {r['false_alarms']}, "
              f"median latency {r['latency_ms_median']:.1f} ms")
        for g in r["guard_stops"]:
            print(f"  guard stop at t={g['time']:.2f} s: {g['reason']}")
        fp = r["final_pose"]
        print(f"  collisions {r['collisions']}; final pose x={fp['x']:.2f} m y={fp['y']:.2f} m yaw={fp['yaw_deg']:.1f} deg")
        print(f"  {r['sim_time_s']:.1f} s simulated in {r['wall_time_s']:.1f} s wall")
    return 0 if r["collisions"] == 0 else 1
