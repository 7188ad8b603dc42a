"""Drive a Pioneer 3-DX with wrist-IMU gestures: a simulated session is recognised and executed.

A simulated user (--user) makes a session of 20 gestures (--seed picks the session; it is
never one the recogniser was trained on).  The IMU stream is pushed, in step with the world
clock, through the multilayer recogniser (spotting network, lower HMMs, upper HMM); each
recognised command goes to the blackboard, and a reactive behaviour tree drives the base with
jerk-limited velocity profiles: forward 0.4 m/s, backward 0.25 m/s, turns on the spot at
0.6 rad/s, stop.  A stop preempts any motion within one tick (30 Hz); a wall guard stops the
base at the safety distance from the arena's walls and reports why.

The recogniser is the one shipped in gestures/imu/data/recogniser.npz (trained on sessions
0-6 of users 0-2, see gestures/imu/pretrained.py); --retrain trains the same one at start-up
instead (one to two minutes).

examples:
  therblig run teleop --user 2 --seed 5
  therblig run teleop --user 0 --seed 1 --json
  therblig run teleop --user 1 --seed 3 --safety-distance 0.5

exit status: 0 when the run ends without a collision, 1 after a collision, 2 on bad input.
"""

from __future__ import annotations

import argparse

from common.checks import nonnegative_float, nonnegative_int
from common.files import to_json
from scenes.scenarios.teleop import DEFAULT_SAFETY_DISTANCE, run


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--user", type=nonnegative_int, default=2,
                        help="simulated user 0, 1 or 2 (the users the recogniser knows; default 2)")
    parser.add_argument("--seed", type=nonnegative_int, default=5,
                        help="which unseen session of that user to stream (default 5)")
    parser.add_argument("--safety-distance", type=nonnegative_float, default=DEFAULT_SAFETY_DISTANCE,
                        help="free space in metres the wall guard keeps in front of the body "
                        f"(default {DEFAULT_SAFETY_DISTANCE:.2f})")
    parser.add_argument("--retrain", action="store_true",
                        help="train the recogniser at start-up instead of loading the shipped model")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    r = run(args.user, args.seed, args.safety_distance, args.retrain)
    if args.json:
        print(to_json(r))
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
