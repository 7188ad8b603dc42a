"""Endoscope benchmark: the follower against a fixed camera and a follower without dead zone.

Runs the endoscope-follow scenario for every seed x target (tool, hand) in three modes, side by
side in one run, on the same scripted surgeon (fixed difficulty, scenes.worlds.surgeon):

  follow         the EndoscopeFollow skill (dead zone 0.10 of the half-diagonal, hysteresis)
  fixed          the camera stays at the start view (overview) the whole time
  no-dead-zone   the same follower re-centring at any error

For each mode it reports, over all runs: in_view_share (share of frames in which the ground-truth
target projects inside the image, unoccluded), the same share over only the frames in which some
camera position on the wall could see the target at all (in_view_share_where_visible: the line
casting of `bench endoscope-occlusion`; the rest of the gap to 1 is the follower's, while
1 - visible_somewhere_share is the frames the hand hides the tip from everywhere), the centring error's median and 95th percentile
(over all frames, normalised by the half-diagonal), camera losses, the peak commanded jerk over
its limit (magnet and WAM joints, every physics step), the share of frames in which the camera
moves (a calm picture moves little), and the real-time factor with the camera rendering: by the
wall clock (which depends on what else shares the machine; the load average is printed) and by
this process' CPU time.
Goals (issue 11): in view >= 0.999, median error <= 0.10, no loss, jerk within limits, less motion
than no-dead-zone, real-time factor >= 5.

examples:
  therblig bench endoscope                   (seeds 0,1,2; 30 s each)
  therblig bench endoscope --seeds 0,1 --duration 20 --json
  therblig bench endoscope --workers 2          (each seed x target x mode a Ray task; same table)

Progress goes to stderr; --json prints exactly one JSON object on stdout.
"""

from __future__ import annotations

from common.checks import positive_float

import argparse
import os
import sys

import numpy as np

from common.files import to_json
from skills.errors import ConfigurationError

MODES = ("follow", "fixed", "no-dead-zone")
TARGETS = ("tool", "hand")
GOALS = {"in_view_share": 0.999, "centring_error_median": 0.10, "real_time_factor": 5.0}


def _load() -> float | None:
    """The machine's 1-minute load average (None where the system does not tell)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ConfigurationError(f"--seeds must be comma-separated integers, got {text!r}") from None
    if not seeds or any(s < 0 for s in seeds):
        raise ConfigurationError(f"--seeds must be non-negative integers, got {text!r}")
    return seeds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated surgeon seeds (default 0,1,2)")
    parser.add_argument("--duration", type=positive_float, default=30.0, help="seconds per run (default 30)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    from sweeps import options

    options.add_arguments(parser, unit="seed x target x mode")


def _aggregate(runs: list[dict]) -> dict:
    def values(key):
        return [r[key] for r in runs if r.get(key) is not None]

    return {
        "runs": len(runs),
        "success_share": round(float(np.mean([r["success"] for r in runs])), 4),
        "in_view_share": round(float(np.mean(values("in_view_share"))), 4),
        "in_view_share_min": round(float(np.min(values("in_view_share"))), 4),
        "in_view_share_where_visible": round(float(np.mean(values("in_view_share_where_visible"))), 4),
        "in_view_share_where_visible_min": round(float(np.min(values("in_view_share_where_visible"))), 4),
        "visible_somewhere_share": round(float(np.mean(values("visible_somewhere_share"))), 4),
        "centring_error_median": round(float(np.median(values("centring_error_median"))), 4),
        "centring_error_p95": round(float(np.median(values("centring_error_p95"))), 4),
        "camera_lost": int(sum(values("camera_lost"))),
        "camera_jerk_peak_over_limit": round(float(np.max(values("camera_jerk_peak_over_limit"))), 4),
        "camera_moving_share": round(float(np.mean(values("camera_moving_share"))), 4),
        "real_time_factor_median": round(float(np.median(values("real_time_factor"))), 2),
        "render_ms_per_frame": round(float(np.median(values("render_ms_per_frame"))), 1),
        "cpu_s_per_sim_s_median": round(float(np.median(values("cpu_s_per_sim_s"))), 4),
        # simulated seconds per CPU second of this process: the real-time factor the loop's own
        # cost allows, whatever else shares the machine
        "real_time_factor_by_cpu": round(1.0 / float(np.median(values("cpu_s_per_sim_s"))), 2),
        "occluded_share": round(float(np.mean(values("occluded_share"))), 4),
        "failures": [f"seed {r['seed']} {r['target']}: {r['failure_reason']}" for r in runs if not r["success"]],
    }


def run_summary(seed: int, target: str, mode: str, duration: float) -> dict:
    """One run of the scenario (one unit: its own world, here or in a Ray worker); its summary."""
    from scenes.scenarios.endoscope_follow import run

    return run(seed, target, duration, "overview", mode).summary


def main(args: argparse.Namespace) -> int:
    from scenes.scenarios.endoscope_follow import check_request

    from sweeps import options
    from sweeps.executor import Unit, run_units

    seeds = _seeds(args.seeds)
    for seed in seeds:
        check_request(seed, "tool", args.duration, "overview")
    options.check(args)
    load_start = _load()
    runs: dict[str, list[dict]] = {m: [] for m in MODES}
    plan = [(seed, target, mode) for seed in seeds for target in TARGETS for mode in MODES]
    total = len(plan)
    units = [Unit(key, run_summary, (*key, args.duration)) for key in plan]
    parallel = args.workers is not None or args.address is not None

    def started(k: int, key) -> None:
        print(f"[{k + 1}/{total}] seed {key[0]} {key[1]} {key[2]} ...", file=sys.stderr, flush=True)

    def done(k: int, outcome) -> None:
        if not outcome.ok:
            return  # the progress line has said why
        r = outcome.value
        print(f"    {f'[{k + 1}/{total}] ' if parallel else ''}in view {r['in_view_share']}, error median "
              f"{r['centring_error_median']}, moving {r['camera_moving_share']}, rtf {r['real_time_factor']}, "
              f"cpu s / sim s {r['cpu_s_per_sim_s']}", file=sys.stderr, flush=True)

    outcomes = run_units(units, listener=options.listener(args, "bench endoscope", started, done),
                         **options.execution(args))
    broken = [f"seed {k[0]} {k[1]} {k[2]}: {o.error}" for k, o in zip(plan, outcomes) if not o.ok]
    if broken:  # the aggregates need every run: name the broken ones and stop
        raise RuntimeError("endoscope runs failed on both attempts: " + "; ".join(broken))
    for (_, _, mode), outcome in zip(plan, outcomes):
        runs[mode].append(outcome.value)
    summary = {m: _aggregate(runs[m]) for m in MODES}
    load = {"start": load_start, "end": _load()}
    f = summary["follow"]
    goals = {
        "in_view_share>=0.999": f["in_view_share_min"] >= GOALS["in_view_share"],
        "centring_error_median<=0.10": f["centring_error_median"] <= GOALS["centring_error_median"],
        "camera_lost==0": f["camera_lost"] == 0,
        "jerk_within_limits": f["camera_jerk_peak_over_limit"] <= 1.0 + 1e-6,
        "less_motion_than_no_dead_zone": f["camera_moving_share"] < summary["no-dead-zone"]["camera_moving_share"],
        "real_time_factor>=5": f["real_time_factor_median"] >= GOALS["real_time_factor"],
        "real_time_factor_by_cpu>=5": f["real_time_factor_by_cpu"] >= GOALS["real_time_factor"],
    }
    result = {"benchmark": "endoscope", "seeds": seeds, "targets": list(TARGETS), "duration_s": args.duration,
              "modes": summary, "goals_met": goals, "load_average": load,
              "runs": {m: runs[m] for m in MODES}}
    if args.json:
        print(to_json(result))
        return 0
    rows = [("in view share (mean)", "in_view_share"), ("in view share (min)", "in_view_share_min"),
            ("in view where visible (mean)", "in_view_share_where_visible"),
            ("in view where visible (min)", "in_view_share_where_visible_min"),
            ("visible somewhere (mean)", "visible_somewhere_share"),
            ("centring error median", "centring_error_median"), ("centring error p95", "centring_error_p95"),
            ("camera lost", "camera_lost"), ("peak jerk / limit", "camera_jerk_peak_over_limit"),
            ("camera moving share", "camera_moving_share"), ("real-time factor", "real_time_factor_median"),
            ("real-time factor by CPU", "real_time_factor_by_cpu"),
            ("render ms / frame", "render_ms_per_frame"), ("cpu s / sim s (median)", "cpu_s_per_sim_s_median"),
            ("occluded share (mean)", "occluded_share"), ("success share", "success_share")]
    print(f"endoscope benchmark: seeds {','.join(map(str, seeds))} x targets tool,hand, {args.duration:g} s each")
    print(f"{'metric':30s}" + "".join(f"{m:>16s}" for m in MODES))
    for label, key in rows:
        print(f"{label:30s}" + "".join(f"{summary[m][key]!s:>16s}" for m in MODES))
    print("per run (follow | no-dead-zone | fixed): in view, in view where visible, error median, moving share;"
          " visible somewhere")
    for a, b, c in zip(runs["follow"], runs["no-dead-zone"], runs["fixed"]):
        print(f"  seed {a['seed']} {a['target']:4s}  " + " | ".join(
            f"{r['in_view_share']} {r['in_view_share_where_visible']} {r['centring_error_median']} "
            f"{r['camera_moving_share']}" for r in (a, b, c)) + f"; {a['visible_somewhere_share']}")
    print("goals: " + ", ".join(f"{g} {'met' if ok else 'NOT met'}" for g, ok in goals.items()))
    print(f"load average (1 min) at start {load['start']}, at end {load['end']} (wall-clock figures depend on it)")
    for m in MODES:
        for failure in summary[m]["failures"]:
            print(f"  {m}: {failure}")
    return 0
