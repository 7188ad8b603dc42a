"""False commands of the wrist-IMU stream where no command was given (issue 14).

Streams minutes of each non-gesture kind of :mod:`gestures.imu.nongesture` (idle, noise, drift,
periodic non-gesture motion, an adversarial left-right sine sweep through the waving band),
worn by simulated user USER, sample by sample through the shipped recogniser (or --model) and
counts the commands it makes: every one is false.  Segments the stream's rejection rule
(``gestures/imu/streaming.py``: too few strokes, too long, too unsure) refused are counted apart.  Reported per kind: false commands, false
commands per minute and which commands they were.  Goal: at most 0.1 per minute on every kind
but the sweep; the sweep is gesture-like motion by design and is reported, not hidden.

Examples:
  therblig bench imu-false-alarms
  therblig bench imu-false-alarms --minutes 10 --json
  therblig bench imu-false-alarms --kinds sweep,drift --model my_imu.npz
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter

from common.checks import existing_file, nonnegative_int
from common.files import to_json

GOAL_PER_MINUTE = 0.1


def _minutes(text) -> float:
    from common.checks import positive_float

    value = positive_float(text)
    if value > 600:
        raise argparse.ArgumentTypeError(f"{text!r} minutes is more than the 600 this benchmark runs")
    return value


def _kinds(text) -> tuple[str, ...]:
    from gestures.imu.nongesture import KINDS

    names = tuple(k.strip() for k in str(text).split(","))
    bad = [k for k in names if k not in KINDS]
    if not text or bad:
        raise argparse.ArgumentTypeError(f"unknown kind(s) {', '.join(bad) or repr(text)} (known: {', '.join(KINDS)})")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"a kind is named twice in {text!r}")
    return names


def add_arguments(parser) -> None:
    from gestures.imu.nongesture import KINDS

    parser.add_argument("--minutes", type=_minutes, default=3.0, help="minutes of each kind (default 3)")
    parser.add_argument("--kinds", type=_kinds, default=KINDS,
                        help=f"comma-separated kinds to stream (default all: {','.join(KINDS)})")
    parser.add_argument("--user", type=nonnegative_int, default=0, help="simulated user wearing the sensor (default 0)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the streams' randomness (default 0)")
    parser.add_argument("--model", type=existing_file, default=None,
                        help="an IMU recogniser file (default: the shipped model)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    from sweeps import options

    options.add_arguments(parser, unit="kind of stream")


def rejected_segments(stream) -> int:
    """Segments the stream rejected, each motion once: a piece the next segment continued was
    decided again with it (that decision is an event or a rejection of its own), so it is left out."""
    return sum(1 for r in stream.rejected if not r.continued)


def kind_row(kind: str, minutes: float, seed: int = 0, user: int = 0, model_path=None) -> dict:
    """One unit: ``minutes`` of one kind of non-gesture stream through the streaming recogniser."""
    import torch

    from gestures.imu.nongesture import nongesture_stream
    from gestures.imu.pretrained import load_pretrained
    from gestures.imu.streaming import StreamingRecogniser

    torch.set_num_threads(1)
    if model_path is None:
        model = load_pretrained()
    else:
        from gestures.imu.persistence import load_recogniser

        model = load_recogniser(model_path)
    t0 = time.perf_counter()
    times, samples = nongesture_stream(kind, minutes, seed=seed, user=user)
    stream = StreamingRecogniser(model)
    events = stream.run(times, samples)
    per_min = len(events) / minutes
    return {"minutes": minutes, "false_commands": len(events), "per_minute": per_min,
            "commands": dict(Counter(e.label for e in events)), "gaps": len(stream.gaps),
            "rejected_segments": rejected_segments(stream),
            "goal_met": per_min <= GOAL_PER_MINUTE, "wall_s": time.perf_counter() - t0}


def run(kinds, minutes: float, seed: int = 0, user: int = 0, model_path=None, log=lambda m: None,
        execution=None, listener=None) -> dict:
    """Every kind of stream a unit, in this process or on Ray (``execution``: ``workers``/``address``)."""
    from sweeps.executor import Unit, check_outcomes, run_units

    kinds = list(kinds)
    units = [Unit(kind, kind_row, (kind, minutes, seed, user, None if model_path is None else str(model_path)))
             for kind in kinds]
    outcomes = run_units(units, listener=listener, **(execution or {}))
    check_outcomes(outcomes, "bench imu-false-alarms")
    rows = {}
    for kind, o in zip(kinds, outcomes):
        rows[kind] = o.value
        log(f"{kind}: {o.value['false_commands']} false commands in {minutes:g} min")
    return {"kinds": rows, "goal_per_minute": GOAL_PER_MINUTE,
            "goal_met_except_sweep": all(r["goal_met"] for k, r in rows.items() if k != "sweep")}


def _table(r: dict) -> str:
    lines = [f"{'stream':10} {'minutes':>7} {'false':>6} {'per min':>8}  commands",
             "-" * 60]
    for kind, row in r["kinds"].items():
        cmds = ", ".join(f"{k} {v}" for k, v in sorted(row["commands"].items())) or "-"
        lines.append(f"{kind:10} {row['minutes']:7g} {row['false_commands']:6d} {row['per_minute']:8.2f}  {cmds}")
    lines.append(f"goal <= {r['goal_per_minute']:g} per minute on all but the sweep: "
                 f"{'met' if r['goal_met_except_sweep'] else 'NOT met'}")
    return "\n".join(lines)


def main(args) -> int:
    from sweeps import options

    if args.model is not None:
        from gestures.imu.persistence import load_recogniser

        load_recogniser(args.model)   # refused before any stream is made
    options.check(args)
    wall = time.perf_counter()
    r = run(args.kinds, args.minutes, args.seed, args.user, args.model,
            log=lambda m: print(m, file=sys.stderr, flush=True), execution=options.execution(args),
            listener=options.listener(args, "bench imu-false-alarms"))
    r["wall_s"] = time.perf_counter() - wall
    if args.json:
        print(to_json(r))
    else:
        print(_table(r))
        print(f"wall time {r['wall_s']:.1f} s")
    return 0
