"""Kidney-resection protocol without physics: gesture -> stage recognition over held-out surgeons x seeds.

The planner-level half of ``bench kidney-resection`` (seed 000 §2.2, §2.4, Table 1).  For each
surgeon (the glove simulator's surgeon, see :data:`planners.surgeon.SURGEON_SEED_BASE`): a
training session builds their own gesture library (10 s rest, ``--repetitions`` repetitions of
each gesture, as ``bench hals``).  Each procedure is a later session of that surgeon (seeded): the
reacting scripted surgeon (:mod:`planners.surgeon`, fixed settings) makes each gesture stage's
gesture when the protocol waits for it, with natural pauses, the simulator's unintended
movements, occasional wrong gestures, and corrections when the system announces a gesture the
hand did not make.  The protocol tree (:mod:`planners.protocol`) runs on the tree clock at 30 Hz
with stand-in actions (:mod:`behaviours.standins`: fixed durations, no robot) and the
library updated online with p chosen by SARSA.

Reported: completion (all six stages within the time limit), stages completed, the stage
triggers recognised right (1 - wrong actions / gesture stages entered), the records recognised
right (records covering a real gesture), bad results, corrections, wrong actions (the robot acted
on a misrecognised gesture), unintended movements and how many became records, gesture attempts
per gesture stage, the latency from the end of the trigger gesture to the stage's start
(recognition + the confirmation time), the procedure's simulated time, and the wall time.

Examples:
  therblig bench kidney-protocol
  therblig bench kidney-protocol --surgeons 2 --seeds 2 --repetitions 10
  therblig bench kidney-protocol --json
  therblig bench kidney-protocol --workers 2        (each surgeon a Ray task)
"""

from __future__ import annotations

import logging
import sys
import time

import numpy as np

from common.checks import nonnegative_int, positive_int
from common.files import to_json

#: Simulated seconds after which a procedure counts as not completed.
TIMEOUT_S = 900.0
TICK_HZ = 30.0


def add_arguments(parser) -> None:
    parser.add_argument("--surgeons", type=positive_int, default=5, help="held-out surgeons (default: 5)")
    parser.add_argument("--seeds", type=positive_int, default=4,
                        help="procedures (later sessions) per surgeon (default: 4; 5 x 4 = 20 procedures)")
    parser.add_argument("--first-surgeon", type=positive_int, default=1, help="number of the first surgeon (default: 1)")
    parser.add_argument("--first-seed", type=nonnegative_int, default=0, help="seed of the first procedure (default: 0)")
    parser.add_argument("--repetitions", type=positive_int, default=30,
                        help="training repetitions per gesture (default: 30, as the paper)")
    parser.add_argument("--protocol", default="kidney_resection",
                        help="a shipped protocol name or a protocol file (default: kidney_resection)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object (progress to stderr)")
    from sweeps import options

    options.add_arguments(parser, unit="surgeon")


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def surgeon_runs(number: int, seeds, repetitions: int, protocol_name: str = "kidney_resection") -> list[dict]:
    """One unit: train surgeon ``number``'s library once, then run each seed's procedure; plain data."""
    from behaviours.bt.clock import ManualClock
    from planners.protocol import run_procedure
    from planners.protocol_file import load_protocol
    from planners.surgeon import prepare_procedure, score_procedure, trained_surgeon
    from behaviours.standins import StandInArms, standin_registry

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    registry = standin_registry()
    semantic, protocol = load_protocol(protocol_name, registry=registry)
    tic = time.perf_counter()
    surgeon, library, segmenter = trained_surgeon(number, repetitions)
    train_s = time.perf_counter() - tic
    runs = []
    for seed in seeds:
        clock = ManualClock()
        proc = prepare_procedure(semantic, protocol, surgeon, library, segmenter, seed, clock, registry)
        arms = StandInArms()
        proc.memory.halt_callbacks += [arms.halt_tool, arms.halt_camera]
        tic = time.perf_counter()
        status = run_procedure(proc.root, proc.memory, clock, tick_hz=TICK_HZ, timeout_s=TIMEOUT_S, arms=arms)
        wall = time.perf_counter() - tic
        score = score_procedure(proc)
        score.update(surgeon=number, seed=seed, success=status.name == "SUCCESS"
                     and score["stage"] == len(protocol.stages), sim_time_s=clock.now(), wall_time_s=wall,
                     train_s=train_s)
        runs.append(score)
    return runs


def run(surgeons, seeds, repetitions: int, protocol_name: str = "kidney_resection", execution=None,
        args=None) -> dict:
    """Every surgeon a unit (its library trained once, its seeds' procedures after), in this process
    or on Ray (``execution``: :func:`sweeps.options.execution`'s keywords)."""
    from planners.protocol_file import load_protocol
    from behaviours.standins import standin_registry
    from sweeps import options
    from sweeps.executor import Unit, check_outcomes, run_units

    _, protocol = load_protocol(protocol_name, registry=standin_registry())
    seeds = list(seeds)
    surgeons = list(surgeons)

    def done(k: int, outcome) -> None:
        if not outcome.ok:
            _progress(f"surgeon {surgeons[k]}: ERROR {outcome.error}")
            return
        for score in outcome.value:
            _progress(f"surgeon {score['surgeon']} seed {score['seed']}: "
                      f"{'completed' if score['success'] else 'NOT completed'} "
                      f"stages {score['stage']}/{len(protocol.stages)} in {score['sim_time_s']:.0f} s sim, "
                      f"{score['bad_results']} bad, {score['corrections']} corrected, "
                      f"{score['wrong_actions']} wrong actions ({score['wall_time_s']:.1f} s wall)")

    t0 = time.perf_counter()
    units = [Unit(n, surgeon_runs, (n, seeds, repetitions, protocol_name)) for n in surgeons]
    listener = options.listener(args, "bench kidney-protocol", None, done) if args is not None else None
    outcomes = run_units(units, listener=listener, **(execution or {}))
    check_outcomes(outcomes, "bench kidney-protocol")
    runs = [score for o in outcomes for score in o.value]
    return _summarise(runs, protocol, time.perf_counter() - t0)


def _summarise(runs, protocol, wall) -> dict:
    gesture_stages = [s.number for s in protocol.stages if s.trigger.is_gesture]
    entered = sum(sum(1 for e in r["stage_log"] if e["gesture"] is not None) for r in runs)
    wrong = sum(r["wrong_actions"] for r in runs)
    lat = np.array([x for r in runs for x in r["stage_latency_s"]] or [np.nan])
    attempts = []
    for r in runs:
        for number in gesture_stages:
            n = sum(1 for g in r["gestures_recognised"] if g["stage_awaited"] == number and g["status"] != "superseded")
            attempts.append(n)
    sim = sum(r["sim_time_s"] for r in runs)
    run_wall = sum(r["wall_time_s"] for r in runs)
    records_gestures = sum(r["records_of_gestures"] for r in runs)
    return {
        "procedures": len(runs),
        "completion_rate": float(np.mean([r["success"] for r in runs])),
        "stages_completed_mean": float(np.mean([r["stage"] for r in runs])),
        "stage_trigger_accuracy": (1.0 - wrong / entered) if entered else float("nan"),
        "record_accuracy": (sum(r["records_recognised_right"] for r in runs) / records_gestures
                            if records_gestures else float("nan")),
        "bad_results": sum(r["bad_results"] for r in runs),
        "corrections": sum(r["corrections"] for r in runs),
        "wrong_actions": wrong,
        "wrong_gestures_made": sum(r["wrong_gestures_made"] for r in runs),
        "unintended_movements": sum(r["unintended_movements"] for r in runs),
        "unintended_records": sum(r["records_of_unintended"] for r in runs),
        "records_per_gesture_stage_mean": float(np.mean(attempts)) if attempts else float("nan"),
        "records_per_gesture_stage_max": int(max(attempts)) if attempts else 0,
        "stage_latency_s_median": float(np.nanmedian(lat)),
        "stage_latency_s_p95": float(np.nanpercentile(lat, 95)),
        "sim_time_s_median": float(np.median([r["sim_time_s"] for r in runs])),
        "real_time_factor": sim / run_wall if run_wall else float("nan"),
        "wall_s": wall,
        "runs": [{k: r[k] for k in ("surgeon", "seed", "success", "stage", "sim_time_s", "bad_results", "corrections",
                                    "wrong_actions", "records", "failure_reason")} for r in runs],
    }


def _table(s) -> str:
    lines = ["Kidney-resection protocol without physics (stand-in actions), held-out surgeons x seeds",
             f"{'surgeon':>7} {'seed':>4} {'done':>5} {'stages':>6} {'sim s':>7} {'records':>7} {'bad':>4} "
             f"{'corr.':>5} {'wrong':>5}"]
    for r in s["runs"]:
        lines.append(f"{r['surgeon']:>7} {r['seed']:>4} {('yes' if r['success'] else 'no'):>5} {r['stage']:>6} "
                     f"{r['sim_time_s']:>7.1f} {r['records']:>7} {r['bad_results']:>4} {r['corrections']:>5} "
                     f"{r['wrong_actions']:>5}")
    lines += [
        f"procedures {s['procedures']}: completion {100 * s['completion_rate']:.1f} %, "
        f"mean stages {s['stages_completed_mean']:.2f}",
        f"stage triggers recognised right {100 * s['stage_trigger_accuracy']:.2f} % "
        f"(wrong actions {s['wrong_actions']}); records recognised right {100 * s['record_accuracy']:.2f} %",
        f"bad results {s['bad_results']}, corrections {s['corrections']}, wrong gestures made "
        f"{s['wrong_gestures_made']}, unintended movements {s['unintended_movements']} "
        f"({s['unintended_records']} became records)",
        f"records per gesture stage: mean {s['records_per_gesture_stage_mean']:.2f}, max "
        f"{s['records_per_gesture_stage_max']}",
        f"gesture end -> stage start: median {s['stage_latency_s_median']:.2f} s, p95 {s['stage_latency_s_p95']:.2f} s "
        f"(includes the confirmation time)",
        f"procedure sim time median {s['sim_time_s_median']:.1f} s; real-time factor {s['real_time_factor']:.1f} "
        f"(no physics); wall {s['wall_s']:.1f} s",
    ]
    return "\n".join(lines)


def main(args) -> int:
    from gestures.errors import GestureError

    if args.repetitions < 3:
        raise GestureError("--repetitions must be at least 3")
    surgeons = range(args.first_surgeon, args.first_surgeon + args.surgeons)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    from sweeps import options

    options.check(args)
    s = run(surgeons, seeds, args.repetitions, args.protocol, execution=options.execution(args), args=args)
    if args.json:
        print(to_json(s))
    else:
        print(_table(s))
    return 0
