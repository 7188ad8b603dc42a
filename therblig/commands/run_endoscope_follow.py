"""Follow the surgeon's instrument tip or hand with the magnetically anchored endoscope camera.

A scripted surgeon (--seed picks the motions: reaching, pulling tissue, pausing, quick moves)
works inside the abdominal simulator of seed 000 §2.5 for --duration seconds while a Barrett
WAM moves the external magnet that holds the mini-camera against the abdominal wall.  The
endoscope first shows the --view preset, then keeps the --target centred: it finds it in the
rendered RGB-D image by colour (the tool's magenta tip band, the teal patch on the glove), holds still while
the target stays in the dead zone, moves the magnet with jerk-limited ruckig motion within the
speed the magnetic coupling allows, and widens its lens and searches when the target is lost.

examples:
  therblig run endoscope-follow --seed 3
  therblig run endoscope-follow --seed 3 --target hand --json
  therblig run endoscope-follow --seed 1 --duration 20 --out artefacts/endoscope

--json prints one object with success, in_view_share, centring_error_median,
centring_error_p95, camera_lost, camera_jerk_peak_over_limit, camera_moving_share, sim_time_s,
wall_time_s, real_time_factor (and more: in_view_share_where_visible is the in-view share over
only the frames in which some camera position on the wall could see the target past the
surgeon's hand, visible_somewhere_share the share of those frames; docs/endoscope.md).  --out writes endoscope.gif (the endoscope's view,
the detected target ringed), outside.png, tree.txt, program.xml, result.json and run-log.jsonl
(every tick of the tree, for `therblig replay`).

exit status: 0 when the camera followed to the end, 1 when the run ended with a named reason
(camera lost, unreachable magnet pose, target never found), 2 on bad input.
"""

from __future__ import annotations

from common.checks import writable_out_dir

import argparse
import json
import sys
from pathlib import Path


def _number(kind, what: str):
    def parse(text: str):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be {'an integer' if kind is int else 'a number'}, "
                                             f"got {text!r}") from None
    return parse


def add_arguments(parser) -> None:
    parser.add_argument("--seed", type=_number(int, "--seed"), default=0,
                        help="the scripted surgeon's motions (integer 0..1000000; default 0)")
    parser.add_argument("--target", default="tool",
                        help="what to keep centred: tool (the instrument's tip) or hand (default tool)")
    parser.add_argument("--duration", type=_number(float, "--duration"), default=30.0,
                        help="seconds the surgeon works, 1..600 (default 30)")
    parser.add_argument("--view", default="overview",
                        help="the view shown first: hilum, hand-port or overview (default overview)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--out", type=writable_out_dir, default=None, help="folder for the GIF, pictures, tree and result.json")


def main(args) -> int:
    from scenes.runner import RUN_LOG
    from scenes.scenarios.endoscope_follow import check_request, run

    # every input is checked before the scene is built
    check_request(args.seed, args.target, args.duration, args.view)
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        from skills.errors import ConfigurationError

        raise ConfigurationError(f"--out {args.out} exists and is not a folder")
    from skills.errors import UnreachableError

    try:
        result = run(args.seed, args.target, args.duration, args.view, out=args.out)
    except UnreachableError as exc:  # the start view itself out of the WAM's reach: a robot failure
        print(f"therblig: endoscope-follow failed: unreachable magnet pose: {exc}", file=sys.stderr)
        return 1
    r = result.summary
    if r.get("outputs"):  # the pictures, tree and result first, the run log last
        r["outputs"] = [p for p in r["outputs"] if Path(p).name != RUN_LOG] + [
            p for p in r["outputs"] if Path(p).name == RUN_LOG]
    if args.json:
        print(json.dumps(r))
    else:
        print(f"endoscope-follow: seed {r['seed']}, target {r['target']}, {r['sim_time_s']:.1f} s simulated "
              f"in {r['wall_time_s']:.1f} s (real-time factor {r['real_time_factor']})")
        print(f"  in view {100 * r['in_view_share']:.1f} % of {r['frames']} frames; centring error median "
              f"{r['centring_error_median']}, p95 {r['centring_error_p95']}")
        if r.get("in_view_share_where_visible") is not None:
            print(f"  in view {100 * r['in_view_share_where_visible']:.1f} % of the frames in which the target could "
                  f"be seen from the wall ({100 * r['visible_somewhere_share']:.1f} % of them)")
        print(f"  camera moving {100 * r['camera_moving_share']:.1f} % of frames; lost {r['camera_lost']} times; "
              f"peak jerk / limit {r['camera_jerk_peak_over_limit']}")
        print("  SUCCESS" if r["success"] else f"  FAILED: {r['failure_reason']}")
        for path in r.get("outputs", []):
            print(f"  wrote {path}")
    return 0 if r["success"] else 1
