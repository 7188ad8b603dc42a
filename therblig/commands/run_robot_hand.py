"""A humanlike robot hand shows the Leap signs of a user it has never seen (seed 002).

A simulated user (--user, one of the population 0-5) signs a session over a Leap-like hand
tracker (palm pose and 21 joints at 100 Hz for postures, 60 Hz for gestures; --seed picks the
session): the 16 postures 0-9, A, B, C, L, Y and fist in a seeded order with 6 dynamic gestures
(swipes, push, circle, rolls, wave) among them, the hand leaving the tracker's view between
signs.  At start-up a multiclass SVM (postures) and an N-D DTW 1-NN (gestures) are trained on
the five other users (3 repetitions each, as `therblig bench leap` trains; 5-20 s).  The stream
is pushed, in step with the world clock, through the streaming front end (a sign ends when the
hand has been out of view for 0.25 s; a palm that travels over 60 mm or turns over 20 degrees
makes it a dynamic gesture), and the robot hand on its stand shows each recognised posture with
its fingers and turns its wrist for each dynamic gesture (joint targets:
scenes/hand/robot_hand.py), at servo speed.

--json prints one object: signs_true, signs_recognised, postures_shown, gestures_shown,
accuracy (shown vs made; also posture_accuracy, gesture_accuracy), mean_latency_ms (end of a
sign to the hand showing it), success (the hand reached every recognised sign),
failure_reason, sim_time_s, wall_time_s.  --out DIR writes DIR/contact_sheet.png (the hand in
every posture it showed, red where it differs from the one made), DIR/result.json and
DIR/run-log.jsonl (replay it with `therblig replay`).

examples:
  therblig run robot-hand --user 4 --seed 0
  therblig run robot-hand --user 1 --seed 3 --json
  therblig run robot-hand --user 2 --seed 1 --out artefacts/robot-hand

exit status: 0 when the hand showed every recognised sign, 1 when it did not, 2 on bad input.
"""

from __future__ import annotations

import argparse

from common.checks import check_out_dir, nonnegative_int, writable_out_dir
from common.files import to_json
from scenes.runner import RUN_LOG
from scenes.scenarios.robot_hand import CONTACT_SHEET, LEAP_USERS, RESULT, check_request, run


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--user", type=nonnegative_int, default=4,
                        help=f"held-out simulated user 0-{LEAP_USERS - 1}; the recognisers are trained on "
                        "the others (default 4)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="which session of that user (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--out", type=writable_out_dir, default=None,
                        help=f"folder for {CONTACT_SHEET}, {RESULT} and {RUN_LOG}")


def main(args: argparse.Namespace) -> int:
    check_request(args.user, args.seed)
    if args.out is not None:
        check_out_dir(args.out, (CONTACT_SHEET, RESULT, RUN_LOG))
    r = run(args.user, args.seed, args.out)
    if args.json:
        print(to_json(r))
    else:
        print(f"robot-hand: user {r['user']} (held out), session {r['seed']}; {r['model']}")
        print(f"  made      ({len(r['signs_true'])}): {' '.join(r['signs_true'])}")
        print(f"  recognised ({len(r['signs_recognised'])}): {' '.join(r['signs_recognised'])}")
        print(f"  postures shown: {' '.join(r['postures_shown'])}")
        print(f"  wrist turned for: {' '.join(r['gestures_shown'])}")
        pa, ga = r["posture_accuracy"], r["gesture_accuracy"]
        print(f"  accuracy {100 * r['accuracy']:.1f} % (postures {100 * pa:.1f} %, gestures {100 * ga:.1f} %), "
              f"mean latency {r['mean_latency_ms']} ms from the end of a sign to the hand showing it")
        print(("SUCCESS: the hand showed every recognised sign" if r["success"] else f"FAILURE: {r['failure_reason']}"))
        print(f"  {r['sim_time_s']:.1f} s simulated in {r['wall_time_s']:.1f} s wall")
        if args.out is not None:
            print(f"  wrote {args.out}/{CONTACT_SHEET}, {args.out}/{RESULT}, {args.out}/{RUN_LOG}")
    return 0 if r["success"] else 1
