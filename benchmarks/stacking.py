"""Stacking benchmark: does the UR3 build every requested stack?  All six orders x seeds.

Runs the cube-stacking scenario (therblig program -> behaviour tree -> simulated UR3 with
cameras, friction grasps and recovery) for every order of the three cubes on every seed, and
judges each stack from the physics state exactly as `therblig run cube-stacking` does (order
bottom to top, centres aligned within 1 cm).  Per run: success, observed order, failure
reason, sim and wall time; summary: successes, success rate, median real-time factor (sim /
wall time) and median sim time / CPU time of this process (the factor on an unshared core).

An unexpected exception inside one run is retried once, then recorded as that run's failure
(its type and message are the failure reason) and the benchmark carries on with the next run.
Each order x seed is one unit: --workers N runs them on N local Ray workers, --address on a
Ray cluster (docs/scaling.md); the table is the same, in the same order.

examples:
  therblig bench stacking                          (six orders x seeds 1,2,3)
  therblig bench stacking --seeds 4 --json
  therblig bench stacking --orders green,red,blue blue,green,red --seeds 1,2
  therblig bench stacking --workers 2

Progress goes to stderr; --json prints exactly one JSON object on stdout.  The exit status is
0 when the benchmark ran (whatever the success rate), or 1 with --strict if a run failed.
"""

from __future__ import annotations

from common.checks import positive_float

import argparse
import itertools
import os
import statistics
import sys

from common.files import to_json
from benchmarks.motion import parse_orders, parse_seeds
from skills.errors import ConfigurationError

DEFAULT_SEEDS = "1,2,3"


def run_once(order, seed: int, timeout: float) -> dict:
    """One uninstrumented run of the scenario (through the scenario runner); its figures."""
    from scenes.runner import run_scenario
    from scenes.scenarios.cube_stacking import CubeStacking

    run = run_scenario(CubeStacking(order, seed=seed, timeout=timeout))
    result, cpu = run.result, run.episode.cpu_time_s
    return {"order": list(order), "seed": int(seed), "success": bool(result.success),
            "observed_order": result.observed_order, "failure_reason": result.failure_reason,
            "sim_time_s": result.sim_time_s, "wall_time_s": result.wall_time_s,
            "real_time_factor": result.real_time_factor, "ticks": result.ticks, "cpu_time_s": round(cpu, 4),
            "real_time_factor_cpu": round(result.sim_time_s / cpu, 2) if cpu > 0 else None,
            "max_alignment_error_m": result.to_json()["max_alignment_error_m"]}


def summarise(runs) -> dict:
    successes = sum(1 for r in runs if r["success"])
    rtf = [r["real_time_factor"] for r in runs if r.get("real_time_factor") is not None]
    cpu = [r["real_time_factor_cpu"] for r in runs if r.get("real_time_factor_cpu")]
    return {
        "benchmark": "stacking",
        "runs": runs,
        "successes": successes,
        "run_count": len(runs),
        "success_rate": successes / len(runs) if runs else 0.0,
        "real_time_factor_median": statistics.median(rtf) if rtf else None,
        "real_time_factor_min": min(rtf) if rtf else None,
        # sim time over this process's CPU time: the factor on an unshared core
        "real_time_factor_cpu_median": statistics.median(cpu) if cpu else None,
        "sim_time_s_total": sum(r["sim_time_s"] or 0.0 for r in runs),
        "wall_time_s_total": sum(r["wall_time_s"] or 0.0 for r in runs),
        "machine": {"cpus": os.cpu_count()},
    }


def table(summary: dict) -> str:
    head = f"{'order':<16}{'seed':>5}  {'result':<8}{'built':<16}{'sim s':>7}{'wall s':>8}{'RTF':>6}  why"
    lines = [head, "-" * len(head)]
    for r in summary["runs"]:
        rtf = f"{r['real_time_factor']:>6.1f}" if r["real_time_factor"] is not None else f"{'-':>6}"
        sim = f"{r['sim_time_s']:>7.1f}" if r["sim_time_s"] is not None else f"{'-':>7}"
        wall = f"{r['wall_time_s']:>8.2f}" if r["wall_time_s"] is not None else f"{'-':>8}"
        lines.append(f"{','.join(r['order']):<16}{r['seed']:>5}  {'success' if r['success'] else 'FAILURE':<8}"
                     f"{','.join(r['observed_order']) or '-':<16}{sim}{wall}{rtf}  {r['failure_reason']}")
    s = summary
    load = s["machine"].get("load_average_before")
    lines += ["", f"stacks built: {s['successes']}/{s['run_count']} (success rate {s['success_rate']:.3f}); "
              f"real-time factor median {s['real_time_factor_median']:.2f}, min {s['real_time_factor_min']:.2f}; "
              f"sim / CPU time median {s['real_time_factor_cpu_median']:.2f}"
              if s["real_time_factor_median"] is not None else
              f"stacks built: {s['successes']}/{s['run_count']}"]
    if load:
        lines.append(f"load average before {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, after "
                     f"{s['machine']['load_average_after'][0]:.2f} on {s['machine']['cpus']} CPUs")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default=DEFAULT_SEEDS,
                        help=f"comma-separated seeds of the cube placement (default {DEFAULT_SEEDS})")
    parser.add_argument("--orders", nargs="+", default=["all"], metavar="ORDER",
                        help="bottom-to-top orders such as green,red,blue (several allowed), or 'all' "
                        "for the six orders of the three cubes (default all)")
    parser.add_argument("--timeout", type=positive_float, default=240.0,
                        help="seconds of simulation before a run is abandoned (default 240)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    parser.add_argument("--strict", action="store_true", help="exit with status 1 if any run failed")
    from sweeps import options

    options.add_arguments(parser, unit="order x seed")


def failed_run(order, seed: int, reason: str) -> dict:
    """The figures of a run that raised (on both attempts): its reason, no measurements."""
    return {"order": list(order), "seed": seed, "success": False, "observed_order": [],
            "failure_reason": f"error: {reason}", "sim_time_s": None,
            "wall_time_s": None, "real_time_factor": None, "ticks": None, "max_alignment_error_m": None,
            "cpu_time_s": None, "real_time_factor_cpu": None}


def main(args: argparse.Namespace) -> int:
    from sweeps import options
    from sweeps.executor import Unit, run_units

    seeds = parse_seeds(args.seeds)
    orders = parse_orders(args.orders)
    if not args.timeout > 0:
        raise ConfigurationError(f"--timeout must be positive, got {args.timeout}")
    options.check(args)
    load_before = os.getloadavg()
    plan = list(itertools.product(orders, seeds))
    # one unit per order x seed: each builds and closes its own world, here or in a Ray worker
    units = [Unit((",".join(order), seed), run_once, (order, seed, args.timeout)) for order, seed in plan]

    def started(k: int, key) -> None:
        print(f"[{k + 1}/{len(plan)}] {key[0]} seed {key[1]} ...", file=sys.stderr, flush=True)

    def done(k: int, outcome) -> None:
        order, seed = plan[k]
        run = outcome.value if outcome.ok else failed_run(order, seed, outcome.error)
        prefix = f"    [{k + 1}/{len(plan)}] " if getattr(args, "workers", None) or getattr(args, "address", None) else "    "
        print(f"{prefix}{'built' if run['success'] else 'FAILED'} {','.join(run['observed_order'])}"
              + (f" ({run['failure_reason']})" if run["failure_reason"] else "")
              + (f"; sim {run['sim_time_s']:.1f} s, wall {run['wall_time_s']:.2f} s"
                 if run["sim_time_s"] is not None else ""), file=sys.stderr, flush=True)

    outcomes = run_units(units, listener=options.listener(args, "bench stacking", started, done),
                         **options.execution(args))
    # an exception inside one run is that run's failure: the others' figures still count
    runs = [o.value if o.ok else failed_run(order, seed, o.error) for (order, seed), o in zip(plan, outcomes)]
    summary = summarise(runs)
    summary["machine"].update(load_average_before=list(load_before), load_average_after=list(os.getloadavg()))
    if args.json:
        print(to_json(summary))
    else:
        print(table(summary))
    return 1 if args.strict and summary["successes"] < len(runs) else 0
