"""Kidney-resection benchmark: whole procedures in the physics, held-out surgeons x seeds.

Each procedure is ``therblig run kidney-resection --surgeon N --seed S``: surgeon N's own gesture
library is trained on their earlier session (30 repetitions per gesture), the procedure is a
later session (seed S), the glove gestures move the shipped protocol through its six stages, the
UR3 works its instruments through the trocar and the WAM's camera follows.  One procedure is one
unit of the sweeps layer (``--workers``/``--address`` run them on Ray; the figures are the same
whatever the worker count, except the clock-based ones).

Held-out surgeons: surgeons 1 and 2 were used while the procedure was developed, and surgeons 1-5
by ``bench kidney-protocol``; the default surgeons here are 6, 7, 8, 9 and 10 (the glove simulator's
Surgeon(12006..12010)), which nothing was developed or tuned on.  Surgeons 1 and 2 are refused.
Default seeds 0-3: 5 x 4 = 20 procedures.  The scripted surgeon (planners.surgeon.SCRIPT) and the
glove simulator's difficulty are fixed; nothing here changes them.

Reported: the completion rate (with its 95 % Wilson interval); summed over the procedures or as
distributions: stages completed, bad results, unanswered records, corrections, wrong actions, clips
per vessel, cuts, unsafe cuts, RCM error max and p99, unintended contacts, arm overlap ticks
(by stage and by link pair, with the box of the magnet's positions meanwhile), in-view share and
where it goes (the share of frames in which the target could be seen from some lens position,
the in-view share over those, the frames during the UR3's tool changes, out of view by stage:
computed after each timed procedure), sim time, wall time, real-time factor (wall) and real-time factor by CPU; the
recognition accuracy (records of real gestures recognised as the gesture made; stage triggers
acted on rightly) and latency (gesture end -> recognised, and -> stage start); and the goals
(issue 12): completion >= 0.95, unsafe_cuts 0, wrong_actions 0, rcm_error_max_mm <= 1,
in_view_share >= 0.999 (every procedure), real-time factor >= 5 (median, wall clock; the CPU
figure is given beside it).

examples:
  therblig bench kidney-resection                         (20 procedures, one after another: hours)
  therblig bench kidney-resection --workers 2             (each procedure a Ray task on 2 workers)
  therblig bench kidney-resection --surgeons 6 --seeds 0 --stages 2 --json   (one shortened procedure)

A procedure takes ~140 s simulated and about 45 CPU seconds (surgeon 6 seed 0, 2026-12-15; the
camera's rendering the largest part), plus training and the in-view attribution afterwards.  Progress goes to stderr; --json prints exactly one JSON object on stdout.  With
--out DIR, procedures.jsonl is rewritten (atomically) each time a procedure ends, one JSON line
per finished procedure, so a long run interrupted keeps what it measured; at the end result.json
(the JSON object) and report.txt (the table) are written there too.
"""

from __future__ import annotations

import argparse
import sys

from pathlib import Path

from common.checks import check_out_dir, positive_int, writable_out_dir
from common.files import atomic_write, to_json, write_json
from skills.errors import ConfigurationError

#: Surgeons used while developing the procedure: refused here (not held out).
DEVELOPMENT_SURGEONS = (1, 2)
DEFAULT_SURGEONS = (6, 7, 8, 9, 10)
DEFAULT_SEEDS = (0, 1, 2, 3)
GOALS = {"completion": 0.95, "rcm_error_max_mm": 1.0, "in_view_share": 0.999, "real_time_factor": 5.0}
VESSELS = ("ureter", "renal_artery", "renal_vein")
#: What a procedure's unit keeps of the run's JSON (the rest — logs, messages — stays out of the report).
KEPT = ("surgeon", "seed", "success", "failure_reason", "stages_completed", "stages", "bad_results",
        "records_unanswered", "corrections", "wrong_actions", "records", "records_of_gestures",
        "records_recognised_right", "records_of_unintended", "wrong_gestures_made", "unintended_movements",
        "clips", "clips_fired", "cuts", "unsafe_cuts", "rcm_error_max_mm", "rcm_error_p99_mm",
        "unintended_contacts", "arm_overlap_ticks", "arm_overlap_ticks_by_stage", "arm_overlap_links", "arm_overlap_magnet_box", "in_view_share", "in_view_frames",
        "visible_somewhere_share", "in_view_share_where_visible", "hidden_everywhere_frames",
        "in_view_though_lines_hidden_frames",
        "target_outside_cavity_frames", "tool_change_frames", "in_view_share_tool_change", "out_of_view_by_stage",
        "sim_time_s",
        "wall_time_s", "cpu_time_s", "train_s", "real_time_factor", "real_time_factor_cpu",
        "recognition_latency_s", "stage_latency_s", "stage_log")


def _numbers(text: str, what: str) -> list[int]:
    try:
        values = [int(s) for s in str(text).split(",") if s.strip()]
    except ValueError:
        raise ConfigurationError(f"--{what} must be comma-separated whole numbers, got {text!r}") from None
    if not values:
        raise ConfigurationError(f"--{what} names none: {text!r}")
    if len(set(values)) != len(values):
        raise ConfigurationError(f"--{what} names one twice: {text!r}")
    return values


def check_plan(surgeons: list[int], seeds: list[int], repetitions: int, stages: int | None) -> None:
    """Refuse, before anything is trained or built, what this benchmark cannot honestly run."""
    from planners.surgeon import MAX_SURGEON

    bad = [s for s in surgeons if not 1 <= s <= MAX_SURGEON]
    if bad:
        raise ConfigurationError(f"unknown surgeon {bad[0]}: surgeons are numbered 1 to {MAX_SURGEON}")
    dev = [s for s in surgeons if s in DEVELOPMENT_SURGEONS]
    if dev:
        raise ConfigurationError(f"surgeon {dev[0]} was used while the procedure was developed; the benchmark "
                                 f"reports held-out surgeons only (default {','.join(map(str, DEFAULT_SURGEONS))})")
    if any(s < 0 for s in seeds):
        raise ConfigurationError(f"--seeds must be 0 or more, got {min(seeds)}")
    if repetitions < 3:
        raise ConfigurationError(f"--repetitions must be at least 3, got {repetitions}")
    if stages is not None and not 1 <= stages <= 6:
        raise ConfigurationError(f"--stages must be 1 to 6 (the protocol's first N stages), got {stages}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--surgeons", default=",".join(map(str, DEFAULT_SURGEONS)),
                        help="comma-separated held-out surgeons (default 6,7,8,9,10; 1 and 2 are refused)")
    parser.add_argument("--seeds", default=",".join(map(str, DEFAULT_SEEDS)),
                        help="comma-separated procedure sessions per surgeon (default 0,1,2,3)")
    parser.add_argument("--repetitions", type=positive_int, default=30,
                        help="training repetitions per gesture of each surgeon's library (default 30)")
    parser.add_argument("--stages", type=positive_int, default=None,
                        help="run only the protocol's first N stages (a shortened procedure; default all 6)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir, default=None,
                        help="write procedures.jsonl (rewritten as each procedure ends), result.json and report.txt")
    from sweeps import options

    options.add_arguments(parser, unit="procedure")


def procedure_unit(surgeon: int, seed: int, repetitions: int = 30, stages: int | None = None) -> dict:
    """One whole procedure (one unit: its own world, here or in a Ray worker): the kept figures."""
    import logging

    from scenes.runner import run_scenario
    from scenes.scenarios.kidney_resection import KidneyResection

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    result = run_scenario(KidneyResection(int(surgeon), int(seed), repetitions=int(repetitions),
                                          stages=None if stages is None else int(stages))).result
    return {k: result.get(k) for k in KEPT}


def _dist(values, digits: int = 4) -> dict | None:
    from sweeps.stats import distribution

    d = distribution(values)
    return None if d is None else {k: (v if k == "n" else round(v, digits)) for k, v in d.items()}


def aggregate(runs: list[dict]) -> dict:
    """The benchmark's figures over the procedures' kept results."""
    from sweeps.stats import wilson_interval

    n = len(runs)
    done = sum(bool(r["success"]) for r in runs)
    lo, hi = wilson_interval(done, n)
    total = lambda key: int(sum(r[key] or 0 for r in runs))  # noqa: E731
    total_get = lambda key: int(sum(r.get(key) or 0 for r in runs))  # noqa: E731
    clips = {v: _dist([len(r["clips"].get(v, [])) for r in runs], 2) for v in VESSELS}
    cuts = {v: int(sum(len(r["cuts"].get(v, [])) for r in runs)) for v in VESSELS}
    gesture_records = total("records_of_gestures")
    triggers = sum(1 for r in runs for e in r["stage_log"] if e.get("gesture") is not None)
    recognition = [x for r in runs for x in r["recognition_latency_s"]]
    stage_latency = [x for r in runs for x in r["stage_latency_s"]]
    return {
        "procedures": n,
        "completed": done,
        "completion_rate": round(done / n, 4) if n else 0.0,
        "completion_wilson95": [round(lo, 4), round(hi, 4)],
        "stages_completed": _dist([r["stages_completed"] for r in runs], 2),
        "bad_results": total("bad_results"),
        "records_unanswered": total("records_unanswered"),
        "corrections": total("corrections"),
        "wrong_actions": total("wrong_actions"),
        "wrong_gestures_made": total("wrong_gestures_made"),
        "unintended_movements": total("unintended_movements"),
        "records_of_unintended": total("records_of_unintended"),
        "clips_per_vessel": clips,
        "clips_fired": total("clips_fired"),
        "cuts": cuts,
        "unsafe_cuts": total("unsafe_cuts"),
        "rcm_error_max_mm": round(max((r["rcm_error_max_mm"] or 0.0) for r in runs), 4) if n else None,
        "rcm_error_p99_mm": _dist([r["rcm_error_p99_mm"] for r in runs]),
        "unintended_contacts": total("unintended_contacts"),
        "arm_overlap_ticks": total("arm_overlap_ticks"),
        "arm_overlap_ticks_per_procedure": _dist([r["arm_overlap_ticks"] for r in runs], 1),
        "in_view_share": _dist([r["in_view_share"] for r in runs]),
        # where the in-view share goes (after each timed episode; scenes.scenarios.kidney_resection.attribute_in_view)
        "visible_somewhere_share": _dist([r.get("visible_somewhere_share") for r in runs
                                          if r.get("visible_somewhere_share") is not None]),
        "in_view_share_where_visible": _dist([r.get("in_view_share_where_visible") for r in runs
                                              if r.get("in_view_share_where_visible") is not None]),
        "hidden_everywhere_frames": total_get("hidden_everywhere_frames"),
        "in_view_though_lines_hidden_frames": total_get("in_view_though_lines_hidden_frames"),
        "target_outside_cavity_frames": total_get("target_outside_cavity_frames"),
        "tool_change_frames": total_get("tool_change_frames"),
        "out_of_view_by_stage": _sum_by_stage([r.get("out_of_view_by_stage") or {} for r in runs]),
        "arm_overlap_links": {k: v["ticks"] for k, v in _sum_by_stage([{k: {"ticks": v} for k, v in (
            r.get("arm_overlap_links") or {}).items()} for r in runs]).items()},
        "arm_overlap_magnet_box": _union_box([r.get("arm_overlap_magnet_box") for r in runs]),
        "arm_overlap_ticks_by_stage": _sum_by_stage([{k: {"ticks": v} for k, v in
                                                      (r.get("arm_overlap_ticks_by_stage") or {}).items()} for r in runs]),
        "sim_time_s": _dist([r["sim_time_s"] for r in runs], 2),
        "wall_time_s": _dist([r["wall_time_s"] for r in runs], 2),
        "train_s": _dist([r["train_s"] for r in runs], 2),
        "real_time_factor": _dist([r["real_time_factor"] for r in runs], 3),
        "real_time_factor_cpu": _dist([r["real_time_factor_cpu"] for r in runs], 3),
        "recognition": {
            "records": total("records"),
            "records_of_gestures": gesture_records,
            "records_recognised_right": total("records_recognised_right"),
            "accuracy": round(total("records_recognised_right") / gesture_records, 4) if gesture_records else None,
            "stage_triggers_by_gesture": triggers,
            "stage_triggers_right": round(1.0 - total("wrong_actions") / triggers, 4) if triggers else None,
            "latency_s": _dist(recognition),
            "gesture_end_to_stage_start_s": _dist(stage_latency),
        },
        "failures": [f"surgeon {r['surgeon']} seed {r['seed']}: {r['failure_reason']}" for r in runs
                     if not r["success"]],
    }


def _sum_by_stage(tables: list[dict]) -> dict:
    """Per-stage counts summed over the procedures (stage -> {count name -> total})."""
    out: dict[str, dict] = {}
    for table in tables:
        for stage, row in table.items():
            into = out.setdefault(str(stage), {})
            for k, v in row.items():
                into[k] = into.get(k, 0) + int(v)
    return dict(sorted(out.items()))


def _union_box(boxes) -> list | None:
    """The smallest [x_min, x_max, y_min, y_max] holding every box given (``None`` ones skipped)."""
    boxes = [b for b in boxes if b]
    if not boxes:
        return None
    return [min(b[0] for b in boxes), max(b[1] for b in boxes), min(b[2] for b in boxes), max(b[3] for b in boxes)]


def goals_met(summary: dict) -> dict:
    rtf, rtf_cpu, in_view = summary["real_time_factor"], summary["real_time_factor_cpu"], summary["in_view_share"]
    return {
        "completion>=0.95": summary["completion_rate"] >= GOALS["completion"],
        "unsafe_cuts==0": summary["unsafe_cuts"] == 0,
        "wrong_actions==0": summary["wrong_actions"] == 0,
        "rcm_error_max_mm<=1": summary["rcm_error_max_mm"] is not None
        and summary["rcm_error_max_mm"] <= GOALS["rcm_error_max_mm"],
        "in_view_share>=0.999": in_view is not None and in_view["min"] >= GOALS["in_view_share"],
        "real_time_factor>=5": rtf is not None and rtf["median"] >= GOALS["real_time_factor"],
        "real_time_factor_cpu>=5": rtf_cpu is not None and rtf_cpu["median"] >= GOALS["real_time_factor"],
    }


def result_of(runs: list[dict], surgeons, seeds, repetitions: int, stages: int | None) -> dict:
    """The benchmark's JSON object over the procedures' kept results (all of them, or those an
    interrupted run left in procedures.jsonl)."""
    summary = aggregate(runs)
    return {"benchmark": "kidney-resection", "surgeons": list(surgeons), "seeds": list(seeds),
            "held_out": True, "development_surgeons": list(DEVELOPMENT_SURGEONS),
            "repetitions": repetitions, "stages": stages or 6,
            "summary": summary, "goals_met": goals_met(summary),
            "runs": [{k: v for k, v in r.items() if k not in ("stage_log", "recognition_latency_s", "stage_latency_s")}
                     for r in runs]}


def main(args: argparse.Namespace) -> int:
    from sweeps import options
    from sweeps.executor import Unit, run_units

    surgeons, seeds = _numbers(args.surgeons, "surgeons"), _numbers(args.seeds, "seeds")
    check_plan(surgeons, seeds, args.repetitions, args.stages)
    out = getattr(args, "out", None)
    if out is not None:
        out = check_out_dir(out, ("procedures.jsonl", "result.json", "report.txt"))
    options.check(args)
    finished: dict[int, dict] = {}
    plan = [(s, k) for s in surgeons for k in seeds]
    total = len(plan)
    units = [Unit(key, procedure_unit, (*key, args.repetitions, args.stages)) for key in plan]

    def started(k: int, key) -> None:
        print(f"[{k + 1}/{total}] surgeon {key[0]} seed {key[1]} ...", file=sys.stderr, flush=True)

    def done(k: int, outcome) -> None:
        if not outcome.ok:
            return  # the progress line has said why
        r = outcome.value
        if out is not None:  # what is measured so far survives an interrupted run
            finished[k] = r
            Path(out).mkdir(parents=True, exist_ok=True)
            atomic_write(Path(out) / "procedures.jsonl", "".join(to_json(finished[i]) + "\n" for i in sorted(finished)))
        print(f"    [{k + 1}/{total}] {'completed' if r['success'] else 'FAILED: ' + str(r['failure_reason'])}, "
              f"{r['stages_completed']} stages, {r['sim_time_s']} s sim, {r['wall_time_s']} s wall, rtf "
              f"{r['real_time_factor']} (cpu {r['real_time_factor_cpu']})", file=sys.stderr, flush=True)

    outcomes = run_units(units, listener=options.listener(args, "bench kidney-resection", started, done),
                         **options.execution(args))
    # a unit that raised or whose worker died twice (not a failed procedure: it did not run to its
    # end) is named and left out of the figures, which then cover fewer procedures than planned
    broken = [f"surgeon {k[0]} seed {k[1]}: {o.error}" for k, o in zip(plan, outcomes) if not o.ok]
    runs = [o.value for o in outcomes if o.ok]
    if not runs:
        raise RuntimeError("no kidney-resection procedure ran to its end: " + "; ".join(broken))
    result = result_of(runs, surgeons, seeds, args.repetitions, args.stages)
    result["planned"], result["not_run"] = len(plan), broken
    if out is not None:
        write_json(Path(out) / "result.json", result)
        atomic_write(Path(out) / "report.txt", report(result) + "\n")
    if args.json:
        print(to_json(result))
        return 0
    print(report(result))
    return 0


def _d(d: dict | None, key: str = "median", fmt: str = "{:.3g}") -> str:
    return "-" if d is None else fmt.format(d[key])


def report(result: dict) -> str:
    """The table the benchmark prints (``result`` is its JSON object)."""
    s, g = result["summary"], result["goals_met"]
    lines = [f"Kidney resection in the physics: held-out surgeons {','.join(map(str, result['surgeons']))} x seeds "
             f"{','.join(map(str, result['seeds']))} ({s['procedures']} procedures, {result['stages']} stages; "
             f"surgeons {','.join(map(str, result['development_surgeons']))} were used in development)",
             "surgeon seed  done stages  bad unans corr wrong clips cuts unsafe rcm_max  overlap in_view visible "
             "in_view_vis   sim s  wall s   rtf rtf_cpu"]
    for r in result["runs"]:
        clips = "/".join(str(len(r["clips"].get(v, []))) for v in VESSELS)
        cuts = "/".join(str(len(r["cuts"].get(v, []))) for v in VESSELS)
        lines.append(f"{r['surgeon']:>7} {r['seed']:>4} {'yes' if r['success'] else 'NO':>5} {r['stages_completed']:>6} "
                     f"{r['bad_results']:>4} {r['records_unanswered']:>5} {r['corrections']:>4} {r['wrong_actions']:>5} "
                     f"{clips:>5} {cuts:>4} {r['unsafe_cuts']:>6} {r['rcm_error_max_mm']:>7} "
                     f"{r['arm_overlap_ticks']:>8} {r['in_view_share']!s:>7} {r.get('visible_somewhere_share')!s:>7} "
                     f"{r.get('in_view_share_where_visible')!s:>11} {r['sim_time_s']:>7.1f} "
                     f"{r['wall_time_s']:>7.1f} {r['real_time_factor']!s:>5} {r['real_time_factor_cpu']!s:>7}")
    rec = s["recognition"]
    lo, hi = s["completion_wilson95"]
    lines += [
        f"completion {100 * s['completion_rate']:.1f} % ({s['completed']}/{s['procedures']}, 95 % Wilson "
        f"{100 * lo:.1f}-{100 * hi:.1f} %), stages completed mean {_d(s['stages_completed'], 'mean', '{:.2f}')}, "
        f"min {_d(s['stages_completed'], 'min', '{:.0f}')}",
        f"bad results {s['bad_results']}, unanswered records {s['records_unanswered']} (during insertion waits), "
        f"corrections {s['corrections']}, wrong actions {s['wrong_actions']}; wrong gestures made "
        f"{s['wrong_gestures_made']}, unintended movements {s['unintended_movements']} "
        f"({s['records_of_unintended']} became records)",
        "clips per vessel (min/median/max): " + ", ".join(
            f"{v} {_d(c, 'min', '{:.0f}')}/{_d(c, 'median', '{:.0f}')}/{_d(c, 'max', '{:.0f}')}"
            for v, c in s["clips_per_vessel"].items()) + f"; clips fired {s['clips_fired']}",
        "cuts " + ", ".join(f"{v} {n}" for v, n in s["cuts"].items()) + f"; unsafe cuts {s['unsafe_cuts']}; "
        f"unintended contacts {s['unintended_contacts']}",
        f"RCM error max {s['rcm_error_max_mm']} mm, p99 median {_d(s['rcm_error_p99_mm'], 'median', '{:.4f}')} mm "
        f"(max {_d(s['rcm_error_p99_mm'], 'max', '{:.4f}')} mm)",
        f"arm overlap ticks {s['arm_overlap_ticks']} in all (per procedure median "
        f"{_d(s['arm_overlap_ticks_per_procedure'], 'median', '{:.0f}')}, max "
        f"{_d(s['arm_overlap_ticks_per_procedure'], 'max', '{:.0f}')})",
        f"in-view share mean {_d(s['in_view_share'], 'mean', '{:.4f}')}, min {_d(s['in_view_share'], 'min', '{:.4f}')}",
        f"target visible from somewhere on the wall mean {_d(s.get('visible_somewhere_share'), 'mean', '{:.4f}')} "
        f"({s.get('hidden_everywhere_frames', 0)} frames hidden from every lens position, "
        f"{s.get('in_view_though_lines_hidden_frames', 0)} in view though the lines said hidden, "
        f"{s.get('target_outside_cavity_frames', 0)} with the target outside the cavity); in-view share where visible "
        f"mean {_d(s.get('in_view_share_where_visible'), 'mean', '{:.4f}')}, min "
        f"{_d(s.get('in_view_share_where_visible'), 'min', '{:.4f}')}; frames during the UR3's tool changes "
        f"{s.get('tool_change_frames', 0)}",
        "out of view by stage (out/scored, hidden everywhere, during a tool change): " + "; ".join(
            f"{k} {v['out_of_view']}/{v['frames']}, {v['hidden_everywhere']}, {v['tool_change']}"
            for k, v in (s.get("out_of_view_by_stage") or {}).items()),
        "arm overlap ticks by stage: " + ", ".join(
            f"{k} {v['ticks']}" for k, v in (s.get("arm_overlap_ticks_by_stage") or {}).items())
        + "; by link pair (UR3/WAM): " + ", ".join(f"{k} {v}" for k, v in (s.get("arm_overlap_links") or {}).items())
        + f"; magnet while overlapping x/y box {s.get('arm_overlap_magnet_box')}",
        f"records of real gestures recognised right {_d({'a': 100 * rec['accuracy']} if rec['accuracy'] is not None else None, 'a', '{:.2f}')} % "
        f"({rec['records_recognised_right']}/{rec['records_of_gestures']}); stage triggers acted on rightly "
        f"{_d({'a': 100 * rec['stage_triggers_right']} if rec['stage_triggers_right'] is not None else None, 'a', '{:.2f}')} % "
        f"of {rec['stage_triggers_by_gesture']}",
        f"latency: gesture end -> recognised median {_d(rec['latency_s'], 'median', '{:.3f}')} s, p95 "
        f"{_d(rec['latency_s'], 'p95', '{:.3f}')} s; gesture end -> stage start median "
        f"{_d(rec['gesture_end_to_stage_start_s'], 'median', '{:.2f}')} s (includes the 1.5 s confirmation)",
        f"sim time median {_d(s['sim_time_s'], 'median', '{:.1f}')} s; wall median {_d(s['wall_time_s'], 'median', '{:.1f}')} s "
        f"(training median {_d(s['train_s'], 'median', '{:.1f}')} s); real-time factor median "
        f"{_d(s['real_time_factor'], 'median', '{:.2f}')} (wall), {_d(s['real_time_factor_cpu'], 'median', '{:.2f}')} (CPU)",
        "goals: " + ", ".join(f"{k} {'met' if ok else 'NOT met'}" for k, ok in g.items()),
    ]
    lines += [f"  failed: {f}" for f in s["failures"]]
    if result.get("not_run"):
        lines.append(f"not run to their end ({len(result['not_run'])} of {result.get('planned')} planned; "
                     "left out of the figures above):")
        lines += [f"  {text}" for text in result["not_run"]]
    return "\n".join(lines)
