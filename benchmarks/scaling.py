"""Scaling of the execution layer: the same sweep in this process, on 1 and on 2 Ray workers.

Two sweeps of synthetic units (sweeps/probe.py), whose work is a fixed number of iterations
(so their results are identical wherever they run; the count is measured once at start-up to
take about --unit-seconds here):

  busy    --units units of about --unit-seconds each: wall time in this process, then with
          each worker count; speed-up = wall(1 worker) / wall(N workers), efficiency =
          speed-up / N, and the overhead per unit left when the units' own time is taken off:
          (N x wall - sum of the units' times) / units
  empty   --empty-units near-empty units: wall time / units with one worker is what the
          execution layer adds to every unit (submit, schedule, return); with N workers,
          wall / units is the least time between two units finishing (the driver's rate)

The busy sweep is timed in --rounds rounds; each round runs it in this process, on 1 worker and
on 2 workers back to back, so that a drift of this shared host's speed (units here vary by
10-20 % from minute to minute) falls on every configuration of a round alike.  The speed-ups
are the medians of the rounds' ratios; every round is printed.  Each round also runs the units on
2 plain processes (multiprocessing, no Ray): in-process wall / that wall is the machine's own
ceiling for two processes, which on a VM whose two vCPUs share a physical core is well below 2.

Ray's own start-up is timed apart (once per command, not per unit).  From the empty-unit
figures the benchmark predicts the efficiency of sweeps of 1 s units on 8, 64 and 512 workers
(docs/scaling.md explains the model).  The machine is shared: the load average before and
after is reported, and a loaded machine lowers the speed-up.

examples:
  therblig bench scaling
  therblig bench scaling --units 8 --unit-seconds 2 --json
  therblig bench scaling --rounds 5

Needs Ray (pip install 'therblig[cluster]').  Progress goes to stderr; --json prints exactly one
JSON object on stdout.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import sys
import time

import numpy as np

from common.checks import positive_float, positive_int
from common.files import to_json

WORKER_COUNTS = (1, 2)
PREDICT_FOR = (8, 64, 512)
GOALS = {"speed_up_2_workers": 1.8, "overhead_ms_per_unit": 50.0}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--units", type=positive_int, default=8, help="busy units per sweep (default 8)")
    parser.add_argument("--unit-seconds", type=positive_float, default=1.0,
                        help="about how long one busy unit takes here, in seconds (default 1)")
    parser.add_argument("--empty-units", type=positive_int, default=200,
                        help="near-empty units for the overhead per unit (default 200)")
    parser.add_argument("--rounds", type=positive_int, default=3,
                        help="rounds of (in process, 1 worker, 2 workers), back to back; the speed-ups "
                             "are the medians over rounds (default 3)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")


def _log(msg: str) -> None:
    print(f"[scaling] {msg}", file=sys.stderr, flush=True)


def predict(latency_s: float, driver_s: float, unit_s: float, workers: int) -> dict:
    """Efficiency of a long sweep of ``unit_s`` units on ``workers`` workers.

    Each unit costs its worker ``unit_s + latency_s``; the driver hands out and collects one
    unit every ``driver_s`` at best.  Workers are busy as long as the driver keeps up
    (``workers * driver_s <= unit_s + latency_s``); beyond that the driver's rate is the limit.
    """
    per_worker = unit_s + latency_s
    throughput = min(workers / per_worker, 1.0 / driver_s if driver_s > 0 else math.inf)  # units per second
    efficiency = throughput * unit_s / workers
    return {"workers": workers, "units_per_s": round(throughput, 2), "efficiency": round(efficiency, 4),
            "speed_up": round(efficiency * workers, 1), "driver_bound": workers * driver_s > per_worker}


def main(args: argparse.Namespace) -> int:
    from sweeps import probe
    from sweeps.executor import Unit, import_ray, run_units, start_local_ray

    ray = import_ray()
    load_before = os.getloadavg()
    iterations = probe.iterations_for(args.unit_seconds)
    _log(f"{iterations} iterations make about {args.unit_seconds:g} s here; load average {load_before[0]:.2f}")
    busy = [Unit(s, probe.work, (s, iterations)) for s in range(args.units)]
    empty = [Unit(s, probe.noop, (s,)) for s in range(args.empty_units)]

    if ray.is_initialized():
        ray.shutdown()
    t = time.perf_counter()
    start_local_ray(ray, max(WORKER_COUNTS))
    startup_s = time.perf_counter() - t
    _log(f"Ray started with {max(WORKER_COUNTS)} CPUs in {startup_s:.1f} s")
    rounds: list[dict] = []
    empties: dict[int, dict] = {}
    reference = None
    try:
        run_units(empty[:4], workers=max(WORKER_COUNTS))  # start the worker processes before timing
        for k in range(args.rounds):
            # One round times the same sweep in this process and on each worker count, back to
            # back, so that a drift of the machine's speed (a shared host) falls on all of them.
            t = time.perf_counter()
            outcomes = run_units(busy)
            here = {"wall_s": round(time.perf_counter() - t, 3),
                    "unit_time_s": round(sum(o.wall_s or 0.0 for o in outcomes), 3)}
            if reference is None:
                reference = [o.value for o in outcomes]
            rows = []
            for workers in WORKER_COUNTS:
                t = time.perf_counter()
                outcomes = run_units(busy, workers=workers)
                wall = time.perf_counter() - t
                unit_time = sum(o.wall_s or 0.0 for o in outcomes)
                rows.append({"workers": workers, "wall_s": round(wall, 3), "unit_time_s": round(unit_time, 3),
                             "identical_results": [o.value for o in outcomes] == reference,
                             "failed_units": sum(not o.ok for o in outcomes),
                             "busy_overhead_ms_per_unit": round(1000 * (workers * wall - unit_time) / len(busy), 2)})
                _log(f"round {k + 1}/{args.rounds}: {workers} worker(s): {args.units} units in {wall:.2f} s")
            # the machine's own ceiling: the same units on plain processes, no Ray at all
            with multiprocessing.get_context("spawn").Pool(max(WORKER_COUNTS)) as pool:
                pool.starmap(probe.noop, [(s,) for s in range(2 * max(WORKER_COUNTS))], chunksize=1)  # started
                t = time.perf_counter()
                plain = pool.starmap(probe.work, [u.args for u in busy], chunksize=1)
                plain_wall = round(time.perf_counter() - t, 3)
            _log(f"round {k + 1}/{args.rounds}: in process {here['wall_s']:.2f} s, "
                 f"{max(WORKER_COUNTS)} plain processes {plain_wall:.2f} s")
            one, two = rows[0], rows[-1]
            rounds.append({"round": k + 1, "in_process": here, "runs": rows,
                           "plain_processes_wall_s": plain_wall,
                           "plain_identical": plain == reference,
                           "speed_up": round(one["wall_s"] / two["wall_s"], 3),
                           "speed_up_vs_in_process": round(here["wall_s"] / two["wall_s"], 3),
                           "machine_ceiling": round(here["wall_s"] / plain_wall, 3)})
        for workers in WORKER_COUNTS:
            t = time.perf_counter()
            run_units(empty, workers=workers)
            empty_wall = time.perf_counter() - t
            empties[workers] = {"workers": workers, "empty_wall_s": round(empty_wall, 3),
                                "empty_ms_per_unit": round(1000 * empty_wall / len(empty), 3)}
            _log(f"{workers} worker(s): {len(empty)} empty units in {empty_wall:.2f} s")
    finally:
        ray.shutdown()
    load_after = os.getloadavg()
    speed_up = float(np.median([r["speed_up"] for r in rounds]))
    speed_up_here = float(np.median([r["speed_up_vs_in_process"] for r in rounds]))
    ceiling = float(np.median([r["machine_ceiling"] for r in rounds]))
    latency_s = empties[WORKER_COUNTS[0]]["empty_ms_per_unit"] / 1000.0   # one worker: a unit's round trip
    driver_s = empties[WORKER_COUNTS[-1]]["empty_ms_per_unit"] / 1000.0   # the most workers: the driver's rate
    overhead = empties[WORKER_COUNTS[0]]["empty_ms_per_unit"]
    identical = all(r["identical_results"] for rnd in rounds for r in rnd["runs"]) and all(
        rnd["plain_identical"] for rnd in rounds)
    result = {
        "benchmark": "scaling",
        "units": args.units, "unit_seconds_target": args.unit_seconds, "iterations_per_unit": iterations,
        "empty_units": args.empty_units, "rounds": args.rounds,
        "in_process_s": float(np.median([r["in_process"]["wall_s"] for r in rounds])),
        "ray_startup_s": round(startup_s, 2),
        "per_round": rounds,
        "runs": [{"workers": w,
                  "wall_s": float(np.median([next(x for x in r["runs"] if x["workers"] == w)["wall_s"] for r in rounds])),
                  **empties[w]} for w in WORKER_COUNTS],
        "speed_up": round(speed_up, 3),
        "efficiency": round(speed_up / WORKER_COUNTS[-1], 3),
        "speed_up_vs_in_process": round(speed_up_here, 3),
        # in-process wall / wall of the same units on plain processes (multiprocessing, no Ray):
        # what two processes can gain on this machine at all, whatever runs them
        "machine_ceiling": round(ceiling, 3),
        "overhead_ms_per_unit": overhead,
        "identical_results": identical,
        "predicted_1s_units": [predict(latency_s, driver_s, 1.0, n) for n in PREDICT_FOR],
        "goals_met": {"speed_up_2_workers>=1.8": speed_up >= GOALS["speed_up_2_workers"],
                      "speed_up_2_workers_vs_in_process>=1.8": speed_up_here >= GOALS["speed_up_2_workers"],
                      "overhead_ms_per_unit<=50": overhead <= GOALS["overhead_ms_per_unit"],
                      "identical_results": identical},
        "machine": {"cpus": os.cpu_count(), "load_average_before": list(load_before),
                    "load_average_after": list(load_after)},
    }
    if args.json:
        print(to_json(result))
        return 0
    print(f"scaling: {args.units} units of ~{args.unit_seconds:g} s ({iterations} iterations), "
          f"{args.empty_units} empty units, {args.rounds} rounds; Ray start-up {startup_s:.1f} s (once per command)")
    print(f"{'round':>6}{'here s':>9}" + "".join(f"{f'{w} worker s':>12}{'units s':>9}" for w in WORKER_COUNTS)
          + f"{'plain s':>9}{'speed-up':>10}{'vs here':>9}{'ceiling':>9}  identical")
    for r in rounds:
        print(f"{r['round']:>6}{r['in_process']['wall_s']:>9.2f}"
              + "".join(f"{x['wall_s']:>12.2f}{x['unit_time_s']:>9.2f}" for x in r["runs"])
              + f"{r['plain_processes_wall_s']:>9.2f}{r['speed_up']:>10.2f}{r['speed_up_vs_in_process']:>9.2f}"
              + f"{r['machine_ceiling']:>9.2f}  "
              + ("yes" if all(x["identical_results"] for x in r["runs"]) else "NO"))
    for w in WORKER_COUNTS:
        print(f"empty units, {w} worker(s): {empties[w]['empty_ms_per_unit']:.2f} ms/unit")
    print(f"median over rounds: speed-up with {WORKER_COUNTS[-1]} workers {speed_up:.2f} "
          f"(efficiency {result['efficiency']:.2f}); vs in process {speed_up_here:.2f}; "
          f"overhead per unit {overhead:.2f} ms")
    print(f"machine ceiling: {max(WORKER_COUNTS)} plain processes (no Ray) run the same units {ceiling:.2f} x "
          f"faster than one process (median over rounds); Ray reaches {speed_up_here / ceiling:.2f} of it")
    print("predicted for 1 s units: " + ", ".join(
        f"{p['workers']} workers efficiency {p['efficiency']:.3f}{' (driver-bound)' if p['driver_bound'] else ''}"
        for p in result["predicted_1s_units"]))
    print("goals: " + ", ".join(f"{g} {'met' if ok else 'NOT met'}" for g, ok in result["goals_met"].items()))
    print(f"load average before {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, after "
          f"{load_after[0]:.2f} on {os.cpu_count()} CPUs")
    return 0
