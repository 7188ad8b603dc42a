"""Drive a Pioneer 3-DX with whole-body skeleton gestures (seed 003 §IV).

A simulated user (--user, one of the population 0-5) stands 2-3.5 m in front of a 30 Hz
19-joint skeleton tracker and makes a session of 12 commands (--seed picks the session: the
eight commands in a seeded order, then four more motion commands).  The recogniser never saw
this user: at start-up it is trained on the five others (4 repetitions of each command; seed
003's Laban features, Algorithm 1 resampling to T = 60, 12 K-means symbols, one banded
left-right discrete HMM per command; 10-40 s).  The stream is pushed, in step with the world
clock, through the still-frame spotter (a gesture ends after 25 still frames) into the same
reactive behaviour tree as `therblig run teleop`:

  move_forward -> forward 0.4 m/s      move_backward -> backward 0.25 m/s
  turn_left / turn_right -> on the spot at 0.6 rad/s      stop -> stop (preempts in one tick)
  stand_up, sit_down, salute -> recognised and acknowledged (listed, the base does nothing)

A wall guard stops the base at the safety distance from the arena's walls and says why.
--json prints the keys of `therblig run teleop --json` (commands_lower_layer is null: the
recogniser has one layer) and commands_acknowledged; --out DIR writes DIR/run-log.jsonl (replay
it with `therblig replay`) and DIR/result.json.

examples:
  therblig run skeleton-teleop --user 3 --seed 0
  therblig run skeleton-teleop --user 0 --seed 2 --json
  therblig run skeleton-teleop --user 5 --seed 1 --out artefacts/skeleton-teleop

exit status: 0 when the run ends without a collision, 1 after a collision, 2 on bad input.
"""

from __future__ import annotations

import argparse

from common.checks import check_out_dir, nonnegative_float, nonnegative_int, writable_out_dir
from common.files import to_json
from scenes.runner import RUN_LOG
from scenes.scenarios.teleop import DEFAULT_SAFETY_DISTANCE, SKELETON_USERS, run_skeleton


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--user", type=nonnegative_int, default=3,
                        help=f"held-out simulated user 0-{SKELETON_USERS - 1}; the recogniser is trained "
                        "on the others (default 3)")
    parser.add_argument("--seed", type=nonnegative_int, default=0,
                        help="which session of that user to stream (default 0)")
    parser.add_argument("--safety-distance", type=nonnegative_float, default=DEFAULT_SAFETY_DISTANCE,
                        help="free space in metres the wall guard keeps in front of the body "
                        f"(default {DEFAULT_SAFETY_DISTANCE:.2f})")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--out", type=writable_out_dir, default=None,
                        help=f"folder for {RUN_LOG} and result.json")


def main(args: argparse.Namespace) -> int:
    if args.out is not None:
        check_out_dir(args.out, (RUN_LOG, "result.json"))
    r = run_skeleton(args.user, args.seed, args.safety_distance, args.out)
    if args.json:
        print(to_json(r))
    else:
        print(f"skeleton-teleop: user {r['user']} (held out), session {r['session']}")
        print(f"  model: {r['model']}")
        print(f"  true        ({len(r['commands_true'])}): {' '.join(r['commands_true'])}")
        print(f"  recognised  ({len(r['commands_recognised'])}): {' '.join(r['commands_recognised'])}")
        print(f"  executed    ({len(r['commands_executed'])}): {' '.join(r['commands_executed'])}")
        for a in r["commands_acknowledged"]:
            print(f"  acknowledged at t={a['time']:.2f} s: {a['command']} (no base motion)")
        print(f"  accuracy {100 * r['accuracy']:.1f} %, false alarms {r['false_alarms']}, "
              f"median latency {r['latency_ms_median']:.1f} ms" if r["latency_ms_median"] is not None
              else f"  accuracy {100 * r['accuracy']:.1f} %, nothing recognised")
        for g in r["guard_stops"]:
            print(f"  guard stop at t={g['time']:.2f} s: {g['reason']}")
        fp = r["final_pose"]
        print(f"  collisions {r['collisions']}; final pose x={fp['x']:.2f} m y={fp['y']:.2f} m yaw={fp['yaw_deg']:.1f} deg")
        print(f"  {r['sim_time_s']:.1f} s simulated in {r['wall_time_s']:.1f} s wall")
        if args.out is not None:
            print(f"  wrote {args.out}/{RUN_LOG}, {args.out}/result.json")
    return 0 if r["collisions"] == 0 else 1
