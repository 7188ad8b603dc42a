"""Run a scenario over many seeds (Monte Carlo), here or on Ray, and report its success rate.

Each seed is one unit: the scenario runs start to finish with that seed (cube placement,
teleoperation session, scripted surgeon) exactly as `therblig run SCENARIO --seed S` would,
in its own PyBullet world.  The report gives the success rate with its 95 % Wilson interval,
the failure reasons counted, and the distributions of the scenario's figures and times.

By default the seeds run one after another in this process.  --workers N starts a local Ray
instance with N CPUs for the sweep and stops it afterwards; --address joins a running Ray
cluster (docs/scaling.md).  The results are the same, in seed order, whatever runs them (only
the keys read off the wall clock, listed in timing_keys, vary).  A seed whose run raises or
whose worker dies is retried once, then reported as a failed unit; the others still run.

examples:
  therblig sweep cube-stacking --seeds 0:200 --workers 2
  therblig sweep cube-stacking --seeds 0:20 --task order=blue,red --task timeout=120 --json
  therblig sweep teleop --seeds 0:10 --task user=1 --out artefacts/sweep-teleop
  therblig sweep endoscope-follow --seeds 0:8 --task target=hand --task duration=20
  therblig sweep cube-stacking --seeds 0:500 --address head-node:6379

--json prints one object: units, successes, success_rate, success_ci95, failure_reasons,
distributions, workers, backend, wall_time_s and results (one per seed, in seed order, each
with seed, success and the scenario's own keys such as observed_order).  --out writes
report.md, result.json, times.png and success.png.  A progress line (done, failed, running,
time left) goes to stderr, except with --json.

exit status: 0 when every seed ran (whatever the success rate), 1 when a seed's run failed on
both attempts, 2 on bad input (nothing runs).
"""

from __future__ import annotations

import argparse
import sys
import time

from common.checks import check_out_dir, writable_out_dir


def _task_help() -> str:
    from sweeps.scenarios import SWEEPS

    lines = []
    for name, sweep in SWEEPS.items():
        opts = "; ".join(f"{o.name} ({o.help}; default {','.join(o.default) if isinstance(o.default, tuple) else o.default})"
                         for o in sweep.options)
        lines.append(f"{name}: {opts}")
    return " | ".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from sweeps import options
    from sweeps.scenarios import SWEEPS

    parser.add_argument("scenario", metavar="SCENARIO", choices=list(SWEEPS),
                        help=f"the scenario to sweep: {', '.join(SWEEPS)}")
    parser.add_argument("--seeds", default="0:20",
                        help="A:B (A included, B excluded) or comma-separated seeds, mixable: 0:200, 1,5,9, "
                        "0:10,50 (default 0:20)")
    parser.add_argument("--task", action="append", default=[], metavar="KEY=VALUE",
                        help="a task option of the scenario (repeatable): " + _task_help())
    options.add_arguments(parser, unit="seed")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout (no progress line)")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir,
                        help="write report.md, result.json, times.png and success.png")


def main(args: argparse.Namespace) -> int:
    from sweeps import options
    from sweeps.executor import Unit, backend_name, run_units
    from sweeps.progress import ProgressBar
    from sweeps.report import REPORT_FILES, summarise, table, to_json, write_report
    from sweeps.scenarios import SWEEPS, parse_seed_range

    sweep = SWEEPS[args.scenario]
    # every input is checked before the first seed runs
    seeds = parse_seed_range(args.seeds)
    task = sweep.parse_task(args.task)
    sweep.check_request(task, seeds)
    options.check(args)
    if args.out is not None:
        check_out_dir(args.out, REPORT_FILES)

    units = [Unit(seed, sweep.unit, (seed,), task) for seed in seeds]
    progress = ProgressBar(label=f"sweep {sweep.name}", quiet=args.json)
    t0 = time.perf_counter()
    outcomes = run_units(units, listener=progress, **options.execution(args))
    summary = summarise(sweep, task, seeds, outcomes, workers=progress.workers,
                        backend=backend_name(args.workers, args.address), wall_time_s=time.perf_counter() - t0)
    if args.out is not None:
        written = write_report(summary, args.out)
        if not args.json:
            print("wrote " + ", ".join(written), file=sys.stderr)
    if args.json:
        print(to_json(summary))
    else:
        print(table(summary))
    return 1 if summary["unit_failures"] else 0
