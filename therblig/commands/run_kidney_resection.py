"""The whole kidney resection of seed 000 §2.5: the surgeon's glove gestures move the protocol from
stage to stage, and each stage's actions run on both arms in the abdominal simulator.

Surgeon N (1 to 10000) is a simulated surgeon whose own gesture library was trained on an earlier
session (--repetitions of each gesture); the procedure is a later session, seeded by --seed: the
scripted surgeon makes each stage's gesture when the protocol waits for it, with natural pauses,
unintended movements, occasional wrong gestures and spoken corrections.  The protocol
(planners/protocols/kidney_resection.json: six stages, docs/protocol.md) runs as one behaviour
tree: the UR3 works its laparoscopic instruments through the trocar (forceps, clip applier,
scissors: two clips on the patient's side and one on the specimen's of the ureter, the renal
artery and the renal vein, then a cut between them) while the WAM's magnetic camera follows.

examples:
  therblig run kidney-resection --surgeon 1 --seed 0
  therblig run kidney-resection --surgeon 2 --seed 5 --json
  therblig run kidney-resection --surgeon 1 --seed 0 --out artefacts/kidney
  therblig run kidney-resection --surgeon 1 --seed 0 --stages 2     (a shortened procedure)

--json prints one object: success, stages_completed, stage_log, gestures_true,
gestures_recognised, bad_results, corrections, wrong_actions, clips (per vessel), cuts,
unsafe_cuts, rcm_error_max_mm, rcm_error_p99_mm, unintended_contacts, sim_time_s, wall_time_s,
real_time_factor, failure_reason (and more: in_view_share, arm_overlap_ticks, records_unanswered,
view_clearance_mm, real_time_factor_cpu, ...).  Where the in-view share goes, worked out after the
timed procedure: visible_somewhere_share (frames in which some camera position on the wall could
see the target past the surgeon's hand, forearm and instrument, the UR3's instrument and the
organs), in_view_share_where_visible, tool_change_frames (the UR3's instrument out: counted apart)
and out_of_view_by_stage; where the arms overlap: arm_overlap_ticks_by_stage, arm_overlap_links.
--out writes run-log.jsonl (every tick, for `therblig replay`), program.xml (the protocol tree,
BehaviorTree.CPP v4), result.json, endoscope.gif (the camera's view, one frame every 0.5 s,
played 5x faster), outside.png (the set-up from outside), timeline.png (stages, the gestures
made and recognised, their CI) and tree.png (the protocol tree; Graphviz's dot if installed —
Debian package graphviz — else matplotlib).

exit status: 0 when the procedure is completed, 1 when it failed (the reason is printed),
2 on bad input (nothing moves).
"""

from __future__ import annotations

import argparse
import math
import sys

from common.checks import check_out_dir, nonnegative_int, positive_float, positive_int, writable_out_dir
from common.files import to_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--surgeon", type=positive_int, default=1,
                        help="the simulated surgeon, 1 to 10000 (default 1); each has their own gesture library")
    parser.add_argument("--seed", type=nonnegative_int, default=0,
                        help="the procedure's session: the surgeon's pauses, slips and corrections (default 0)")
    parser.add_argument("--protocol", default="kidney_resection",
                        help="a shipped protocol name or a protocol file (default kidney_resection)")
    parser.add_argument("--repetitions", type=positive_int, default=None,
                        help="training repetitions per gesture of the surgeon's library (at least 3; default 30)")
    parser.add_argument("--stages", type=positive_int, default=None,
                        help="run only the protocol's first N stages (a shortened procedure; default all)")
    parser.add_argument("--timeout", type=positive_float, default=None,
                        help="simulated seconds before the procedure counts as not completed (default 900)")
    parser.add_argument("--emergency-stop-at", type=positive_float, default=None, metavar="S",
                        help="the surgeon calls an emergency stop S seconds into the procedure")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir,
                        help="write run-log.jsonl, program.xml (the protocol tree), result.json, endoscope.gif, "
                        "outside.png, timeline.png and tree.png")


ARTEFACTS = ("result.json", "program.xml", "endoscope.gif", "outside.png", "timeline.png", "tree.png")


def main(args: argparse.Namespace) -> int:
    import logging

    from scenes.runner import RUN_LOG, run_scenario
    from scenes.scenarios.kidney_resection import (PROCEDURE_TIMEOUT_S, TRAINING_REPETITIONS, KidneyResection)
    from skills.errors import ConfigurationError

    if args.timeout is not None and not math.isfinite(args.timeout):
        raise ConfigurationError(f"--timeout must be a finite number of seconds, got {args.timeout}")
    if args.out is not None:
        check_out_dir(args.out, (RUN_LOG, *ARTEFACTS))
    # every input is checked here, before the surgeon is trained or the world is built
    scenario = KidneyResection(args.surgeon, args.seed, protocol=args.protocol,
                               repetitions=TRAINING_REPETITIONS if args.repetitions is None else args.repetitions,
                               stages=args.stages,
                               max_sim_s=PROCEDURE_TIMEOUT_S if args.timeout is None else args.timeout,
                               emergency_stop_at=args.emergency_stop_at, keep_frames=args.out is not None)
    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    run = run_scenario(scenario, out=args.out)
    r = run.result
    if run.artefacts and scenario.drawing_backend not in (None, "graphviz"):
        from planners.draw import GRAPHVIZ_HINT

        print(f"note: {GRAPHVIZ_HINT}", file=sys.stderr)
    if run.artefacts and not args.json:
        print("wrote " + ", ".join(run.artefacts), file=sys.stderr)
    if args.json:
        print(to_json(r))
    else:
        print(f"kidney-resection: surgeon {r['surgeon']}, seed {r['seed']}: {r['stages_completed']} of {r['stages']} "
              f"stages in {r['sim_time_s']:.1f} s simulated, {r['wall_time_s']:.1f} s wall "
              f"(real-time factor {r['real_time_factor']})")
        for e in r["stage_log"]:
            print(f"  stage {e['stage']}: {e.get('trigger')} at {e['start']:.1f} s")
        print(f"  gestures made {len(r['gestures_true'])}, recognised {len(r['gestures_recognised'])}, bad results "
              f"{r['bad_results']}, corrections {r['corrections']}, wrong actions {r['wrong_actions']}")
        print("  clips " + ", ".join(f"{v} {len(c)}" for v, c in r["clips"].items())
              + "; cuts " + ", ".join(f"{v} {len(c)}" for v, c in r["cuts"].items())
              + f"; unsafe cuts {r['unsafe_cuts']}")
        print(f"  RCM error max {r['rcm_error_max_mm']} mm, p99 {r['rcm_error_p99_mm']} mm; unintended contacts "
              f"{r['unintended_contacts']}")
        print("  SUCCESS" if r["success"] else f"  FAILED: {r['failure_reason']}")
    if not r["success"] and args.json:
        print(f"therblig: kidney-resection failed: {r['failure_reason']}", file=sys.stderr)
    return 0 if r["success"] else 1
