"""Fault benchmark: does cube stacking recover from knocked, moved, removed cubes, slippery fingers,
lost sensor samples, stale or blank camera frames and a jammed joint — or fail saying why?

Each fault of the catalogue (scenes.faults, fired at a time or an event such as the first grasp
or a transport) runs on every seed of the cube-stacking scenario through the scenario runner.
Each run is classified:

  recovered         the judge says success and the physics agrees
  named failure     the run failed and says why (a leaf's feedback, or a therblig error's message)
  false success     the judge says success but the physics' own check disagrees (ground truth
                    from PyBullet: every cube one cube above the one below, centres within 1 cm,
                    flat, at rest, and still standing a second later)
  hang              the simulated deadline or the wall-clock budget ran out
  unnamed failure   the run failed without saying why, or with an unexpected exception

Limit violations: physics steps at which the commanded motion (position, velocity,
acceleration, jerk) or the measured joint state (position, velocity) leaves the robot's limits,
counted through the arm's observer hook.  Goals: false successes 0, hangs 0, limit violations
0, every failure named.

examples:
  therblig bench faults                        (every fault x seeds 1,2,3)
  therblig bench faults --seeds 4 --json
  therblig bench faults --faults slippery-fingers jammed-base-joint --seeds 1,2

Progress goes to stderr; --json prints exactly one JSON object on stdout.
"""

from __future__ import annotations

from common.checks import positive_float

import argparse
import sys
import time

from common.errors import TherbligError
from common.files import to_json
from benchmarks.motion import parse_seeds
from skills.errors import ConfigurationError

DEFAULT_SEEDS = "1,2,3"
DEFAULT_ORDER = ("green", "red", "blue")
DEFAULT_TIMEOUT = 150.0  # s of simulation per run
DEFAULT_WALL_BUDGET = 300.0  # s of wall-clock time per run
CLASSES = ("recovered", "named_failure", "false_success", "hang", "unnamed_failure")


def catalogue(order, seed: int):
    """The faults, by name, for a stack ``order`` (bottom first); fresh objects for one run."""
    from scenes import faults as f

    bottom, middle, top = order
    return {
        "knock-tower-while-carrying": f.Fault("knock-tower-while-carrying", f.OnEvent("transporting", 2, 0.5),
                                              f.KnockCube(middle, speed=0.6)),
        "move-target-while-carrying": f.Fault("move-target-while-carrying", f.OnEvent("transporting", 1, 0.3),
                                              f.MoveCube(bottom, offset=(0.0, 0.04))),
        "knock-tower-after-release": f.Fault("knock-tower-after-release", f.OnEvent("released", 1, 0.5),
                                             f.KnockCube(middle, speed=0.8, bearing=0.0)),
        "remove-cube": f.Fault("remove-cube", f.AtTime(1.0), f.RemoveCube(top)),
        "swap-cubes": f.Fault("swap-cubes", f.AtTime(0.5), f.SwapCubes(bottom, middle)),
        "tip-cube": f.Fault("tip-cube", f.OnEvent("grasp_closed", 1), f.TipCube(top)),
        "slippery-fingers": f.Fault("slippery-fingers", f.OnEvent("transporting", 1), f.ZeroGripFriction()),
        "tactile-dropouts": f.Fault("tactile-dropouts", f.AtTime(0.0), f.DropTactileSamples(0.3, seed=seed)),
        "stale-wrist-frames": f.Fault("stale-wrist-frames", f.AtTime(0.0), f.DelayFrames("wrist", 2)),
        "blank-top-camera": f.Fault("blank-top-camera", f.AtTime(0.0), f.BlankFrames("top", 3.0)),
        "blank-wrist-while-carrying": f.Fault("blank-wrist-while-carrying", f.OnEvent("transporting", 1),
                                              f.BlankFrames("wrist", 5.0)),
        "jammed-base-joint": f.Fault("jammed-base-joint", f.OnEvent("grasp_closed", 1), f.HoldJoint(0)),
    }


FAULT_NAMES = tuple(catalogue(DEFAULT_ORDER, 0))


def is_named(reason: str) -> bool:
    """A reason names the failure when it says why, not only where: ``"leaf: why"``."""
    where, sep, why = str(reason or "").partition(": ")
    return bool(sep and where.strip() and why.strip())


def classify(run: dict) -> str:
    """One of :data:`CLASSES` for a run record (see :func:`run_once` for its fields)."""
    if run.get("hang") or run.get("timed_out"):
        return "hang"
    if run.get("error_type") and not run.get("error_named"):
        return "unnamed_failure"
    if run.get("success"):
        return "recovered" if run.get("truth_stacked") else "false_success"
    if run.get("error_type"):
        return "named_failure"  # a therblig error: its message says what went wrong
    return "named_failure" if is_named(run.get("failure_reason", "")) else "unnamed_failure"


def run_once(fault_name: str, seed: int, *, order=DEFAULT_ORDER, timeout: float = DEFAULT_TIMEOUT,
             wall_budget_s: float = DEFAULT_WALL_BUDGET) -> dict:
    """One run of cube stacking with one fault; its record and class."""
    from scenes.faults import Hang, WithFaults
    from scenes.runner import run_scenario
    from scenes.scenarios.cube_stacking import CubeStacking

    fault = catalogue(order, seed)[fault_name]
    scenario = WithFaults(CubeStacking(order, seed=seed, timeout=timeout), [fault], wall_budget_s=wall_budget_s)
    record = {"fault": fault_name, "seed": int(seed), "success": False, "truth_stacked": None, "truth_why": "",
              "failure_reason": "", "observed_order": [], "timed_out": False, "hang": False,
              "error_type": None, "error_named": False, "fired_at_s": None, "sim_time_s": None}
    wall0 = time.perf_counter()
    try:
        run = run_scenario(scenario)
        result = run.result
        record.update(success=bool(result.success), failure_reason=result.failure_reason,
                      observed_order=result.observed_order, timed_out=bool(run.episode.timed_out),
                      sim_time_s=result.sim_time_s)
    except Hang as exc:
        record.update(hang=True, failure_reason=str(exc))
    except TherbligError as exc:
        record.update(error_type=type(exc).__name__, error_named=True, failure_reason=str(exc))
    except Exception as exc:  # noqa: BLE001 - an unexpected exception is what this benchmark looks for
        record.update(error_type=type(exc).__name__, failure_reason=f"{type(exc).__name__}: {exc}")
    if scenario.truth is not None:
        record.update(truth_stacked=scenario.truth["stacked"], truth_why=scenario.truth["why"])
    monitor = scenario.monitor
    record["limit_violations"] = monitor.total if monitor is not None else 0
    record["limit_violations_by_kind"] = dict(monitor.violations) if monitor is not None else {}
    record["steps_checked"] = monitor.steps if monitor is not None else 0
    record["fired_at_s"] = None if fault.fired_at is None else round(fault.fired_at, 3)
    record["wall_time_s"] = round(time.perf_counter() - wall0, 2)
    record["class"] = classify(record)
    return record


def summarise(runs: list[dict]) -> dict:
    count = {c: sum(1 for r in runs if r["class"] == c) for c in CLASSES}
    per_fault = {}
    for r in runs:
        row = per_fault.setdefault(r["fault"], {**{c: 0 for c in CLASSES}, "runs": 0, "limit_violations": 0,
                                                "not_fired": 0, "reasons": []})
        row["runs"] += 1
        row[r["class"]] += 1
        row["limit_violations"] += r["limit_violations"]
        row["not_fired"] += r["fired_at_s"] is None
        if r["class"] != "recovered" and r["failure_reason"] not in row["reasons"]:
            row["reasons"].append(r["failure_reason"])
    return {"benchmark": "faults", "runs": len(runs), "recovered": count["recovered"],
            "named_failures": count["named_failure"], "false_successes": count["false_success"],
            "hangs": count["hang"], "unnamed_failures": count["unnamed_failure"],
            "limit_violations": sum(r["limit_violations"] for r in runs),
            "steps_checked": sum(r["steps_checked"] for r in runs),
            "not_fired": sum(1 for r in runs if r["fired_at_s"] is None),
            "per_fault": per_fault, "run_records": runs}


def table(summary: dict) -> str:
    head = f"{'fault':<28}{'runs':>5}{'recov':>6}{'named':>6}{'false':>6}{'hang':>5}{'unnam':>6}{'limit':>6}  reasons"
    lines = [head, "-" * len(head)]
    for name, row in summary["per_fault"].items():
        why = "; ".join(r for r in row["reasons"] if r)[:120]
        lines.append(f"{name:<28}{row['runs']:>5}{row['recovered']:>6}{row['named_failure']:>6}"
                     f"{row['false_success']:>6}{row['hang']:>5}{row['unnamed_failure']:>6}"
                     f"{row['limit_violations']:>6}  {why}")
    s = summary
    lines += ["", f"runs {s['runs']}: recovered {s['recovered']}, named failures {s['named_failures']}, "
              f"false successes {s['false_successes']}, hangs {s['hangs']}, unnamed failures "
              f"{s['unnamed_failures']}; limit violations {s['limit_violations']} in {s['steps_checked']} "
              f"physics steps; faults that never fired {s['not_fired']}"]
    return "\n".join(lines)


def _fault_name(text: str) -> str:
    if text not in FAULT_NAMES:
        raise argparse.ArgumentTypeError(f"unknown fault {text!r}; the faults are {', '.join(FAULT_NAMES)}")
    return text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default=DEFAULT_SEEDS,
                        help=f"comma-separated seeds of the cube placement (default {DEFAULT_SEEDS})")
    parser.add_argument("--faults", nargs="+", type=_fault_name, metavar="FAULT", default=list(FAULT_NAMES),
                        help="which faults to inject (default all: " + ", ".join(FAULT_NAMES) + ")")
    parser.add_argument("--timeout", type=positive_float, default=DEFAULT_TIMEOUT,
                        help=f"seconds of simulation per run before it counts as a hang (default {DEFAULT_TIMEOUT:g})")
    parser.add_argument("--wall-budget", type=positive_float, default=DEFAULT_WALL_BUDGET,
                        help=f"seconds of wall-clock time per run before it counts as a hang "
                        f"(default {DEFAULT_WALL_BUDGET:g})")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    from sweeps import options

    options.add_arguments(parser, unit="fault x seed")


def main(args: argparse.Namespace) -> int:
    from sweeps import options
    from sweeps.executor import Unit, run_units

    seeds = parse_seeds(args.seeds)
    if len(set(args.faults)) != len(args.faults):
        raise ConfigurationError("--faults names a fault twice")
    options.check(args)
    plan = [(f, s) for f in args.faults for s in seeds]
    # one unit per fault x seed (its own world), here or as Ray tasks; the table keeps plan order
    units = [Unit(key, run_once, key, {"timeout": args.timeout, "wall_budget_s": args.wall_budget}) for key in plan]

    def done(k: int, outcome) -> None:
        if not outcome.ok:
            return
        run, (fault, seed) = outcome.value, plan[k]
        print(f"[{k + 1}/{len(plan)}] {fault} seed {seed}: {run['class']}"
              + (f" ({run['failure_reason']})" if run["failure_reason"] else "")
              + (f"; {run['limit_violations']} limit violations" if run["limit_violations"] else "")
              + ("" if run["fired_at_s"] is not None else "; the fault never fired"),
              file=sys.stderr, flush=True)

    outcomes = run_units(units, listener=options.listener(args, "bench faults", None, done), **options.execution(args))
    broken = [f"{k[0]} seed {k[1]}: {o.error}" for k, o in zip(plan, outcomes) if not o.ok]
    if broken:  # every run must be classified: name the broken ones and stop
        raise RuntimeError("fault runs failed on both attempts: " + "; ".join(broken))
    runs = [o.value for o in outcomes]
    summary = summarise(runs)
    print(to_json(summary) if args.json else table(summary))
    return 0
