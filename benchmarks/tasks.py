"""Tasks benchmark: programming by demonstration beyond one three-cube tower (issue 15).

For 2 to 6 cubes and three task shapes — ``one`` tower of all the cubes, ``two`` towers (four
cubes or more), ``pads`` (the cubes split over towers standing on pads A and B) — over seeds:

* **given tasks**: the task is compiled (program size: nodes of the tree; compile time) and run
  on the UR3 with cameras (success judged from the physics; simulated and wall time per cube
  moved; real-time factor, and sim time over this process's CPU time: the factor on an
  unshared core);
* **demonstrations**: a simulated teacher builds the same task under the demonstration camera
  (seeded teacher, lighting and desk layout, at :mod:`scenes.hand.difficulty`'s fixed settings),
  the program is read from the images and run by the UR3 on the world of the same seed
  (demonstrated task reproduced);
* **generalisation**: each demonstrated program is run on ``--layouts`` new cube layouts (world
  seeds never used for that demonstration): a program names cubes and places, not positions.

The cube order of each task is drawn from its seed.  Compile time and tree size of every size
and shape are also measured without running (``growth``), for the picture (``--out``:
``tasks.png``, time per cube moved and tree size against the number of cubes).

Every run (a given task, a demonstration, one layout of a demonstrated program) is one unit of
:func:`sweeps.executor.run_units`: in this process by default, or ``--workers N`` Ray workers
(the demonstrations' layouts run once every demonstration has been read).

examples:
  therblig bench tasks                                        (every size and shape, seeds 1,2,3)
  therblig bench tasks --workers 2 --out artefacts/bench      (the same on two Ray workers, with the picture)
  therblig bench tasks --sizes 2,4,6 --shapes one --seeds 1 --json
  therblig bench tasks --demos 0 --layouts 0 --out artefacts/bench   (given tasks only, with the picture)
  therblig bench tasks --read-only --seeds 20:30                (the demonstrations only read, on development seeds)

Progress goes to stderr; --json prints exactly one JSON object on stdout (``success_rate``,
``demo_success_rate``, ``demo_read_rate`` (the program read is the task demonstrated),
``wrong_programs`` (read, not refused, and not the task: never wanted), ``generalisation_rate``,
``rows``: one per task size and shape, and ``runs``).  ``--read-only`` runs no robot: given tasks
are compiled only and a demonstration is reproduced when it is read as its task.  A run that raises is recorded as that run's failure and the benchmark goes on.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from common.checks import nonnegative_int, positive_float, writable_out_dir
from common.files import atomic_output, to_json
from skills.errors import ConfigurationError

SHAPES = ("one", "two", "pads")
DEFAULT_SIZES = "2,3,4,5,6"
DEFAULT_SEEDS = "1,2,3"
DEFAULT_LAYOUTS = 10
#: world seeds of the generalisation layouts: far from the task seeds, one block per demonstration
LAYOUT_SEED_BASE = 1000


def task_for(n: int, shape: str, seed: int):
    """The towers of a task of ``n`` cubes of ``shape``, its cube order drawn from ``seed`` (None: no such task)."""
    from planners.therbligs import Tower
    from scenes.worlds.cube_stacking import ALL_COLOURS

    cubes = [str(c) for c in np.random.default_rng(seed).permutation(list(ALL_COLOURS)[:n])]
    if shape == "one":
        return [Tower(tuple(cubes))]
    if shape == "two":
        if n < 4:
            return None
        k = (n + 1) // 2
        return [Tower(tuple(cubes[:k])), Tower(tuple(cubes[k:]))]
    if shape == "pads":
        k = (n + 1) // 2
        return [Tower(tuple(cubes[:k]), "pad:A"), Tower(tuple(cubes[k:]), "pad:B")]
    raise ConfigurationError(f"unknown task shape {shape!r}; shapes are {', '.join(SHAPES)}")


def moves_of(towers) -> int:
    return sum(len(t.moves()) for t in towers)


def compile_figures(towers, repeats: int = 5) -> tuple[object, int, float]:
    """The compiled tree, its node count and the compile time [s] (median of ``repeats``)."""
    from planners.compile import compile as compile_program
    from planners.therbligs import task_to_therbligs
    from scenes.worlds.cube_stacking import ALL_COLOURS

    program = task_to_therbligs(towers)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        root = compile_program(program, known_objects=list(ALL_COLOURS))
        times.append(time.perf_counter() - t0)
    return root, sum(1 for _ in root.iterate()), statistics.median(times)


def robot_run(towers, root, seed: int, timeout: float, n: int) -> dict:
    from scenes.runner import run_scenario
    from scenes.scenarios.cube_stacking import CubeStacking

    run = run_scenario(CubeStacking(towers, root, seed=seed, timeout=timeout, cubes=n,
                                    pads=any(t.place for t in towers)))
    r, cpu = run.result, run.episode.cpu_time_s
    moved = max(1, moves_of(towers))
    return {"success": bool(r.success), "observed": r.observed_order, "failure_reason": r.failure_reason,
            "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s, "real_time_factor": r.real_time_factor,
            "real_time_factor_cpu": round(r.sim_time_s / cpu, 2) if cpu > 0 else None,
            "sim_s_per_cube": round(r.sim_time_s / moved, 3), "wall_s_per_cube": round(r.wall_time_s / moved, 3),
            # where every cube came to rest: two runs of one unit (two benchmarks, a worker against
            # a plain run) are compared by these, not only by success (issue 15, repro)
            "cube_positions": r.cube_positions}


def _failed(exc: Exception) -> dict:
    return {"success": False, "observed": [], "failure_reason": f"error: {type(exc).__name__}: {exc}",
            "sim_time_s": None, "wall_time_s": None, "real_time_factor": None, "real_time_factor_cpu": None,
            "sim_s_per_cube": None, "wall_s_per_cube": None, "cube_positions": None}


def demo_run(towers, seed: int, timeout: float, n: int, read_only: bool = False) -> dict:
    """Render and read the demonstration of ``towers``; run the program read on the world of ``seed``.

    ``program`` (the therbligs read, as text) is kept when the demonstration was read as the task,
    for the generalisation runs (:func:`layout_unit`).  ``read_only``: no robot run; the
    demonstration counts as reproduced when the towers of the program read are the towers
    demonstrated (``read_right``, which is also kept when the robot runs).
    """
    from planners.compile import compile as compile_program
    from planners.demonstration import DemonstrationError
    from planners.therbligs import towers_from_therbligs
    from scenes.hand.demonstrator import render_demonstration
    from scenes.scenarios.demo_cube_stacking import recognise
    from scenes.worlds.cube_stacking import ALL_COLOURS

    colours = dict(list(ALL_COLOURS.items())[:n])
    pads = any(t.place for t in towers)
    demo = render_demonstration(None, seed, colours=colours, moves=[m for t in towers for m in t.moves()], pads=pads)
    out = {"frames": len(demo), "refused": None, "recognised": None, "reproduced": False, "robot": None,
           "program": None, "layouts": [], "read_right": False}
    try:
        program, _, _ = recognise(demo)
    except DemonstrationError as exc:
        out["refused"] = exc.problems
        return out
    read = towers_from_therbligs(program)
    out["recognised"] = " | ".join(str(t) for t in read)
    if read != list(towers):
        return out
    out["program"] = [str(t) for t in program]
    out["read_right"] = True
    if read_only:
        out["reproduced"] = True
        return out
    root = compile_program(program, known_objects=list(ALL_COLOURS))
    out["robot"] = robot_run(read, root, seed, timeout, n)
    out["reproduced"] = out["robot"]["success"]
    return out


def layout_seeds(seed: int, layouts: int) -> list[int]:
    """The world seeds of a demonstration's generalisation runs: never the demonstration's own."""
    return [LAYOUT_SEED_BASE + 100 * seed + k for k in range(layouts)]


# -- the units (one run each, here or on a Ray worker: see sweeps.executor) -------------------
def given_unit(n: int, shape: str, seed: int, timeout: float, run: bool = True) -> dict:
    """Compile the task of (n, shape, seed) and run it: one given-task run (``run`` False: compiled
    only, ``given`` None)."""
    towers = task_for(n, shape, seed)
    root, nodes, seconds = compile_figures(towers)
    given = None
    if run:
        try:
            given = robot_run(towers, root, seed, timeout, n)
        except Exception as exc:  # noqa: BLE001 - one broken run must not hide the others' figures
            given = _failed(exc)
    return {"cubes": n, "shape": shape, "seed": seed, "task": " | ".join(str(t) for t in towers),
            "tree_nodes": nodes, "compile_ms": round(seconds * 1e3, 3), "given": given, "demo": None}


def demo_unit(n: int, shape: str, seed: int, timeout: float, read_only: bool = False) -> dict:
    """The demonstration of the task of (n, shape, seed), read and run by the robot (or only read)."""
    try:
        return demo_run(task_for(n, shape, seed), seed, timeout, n, read_only)
    except Exception as exc:  # noqa: BLE001
        return {"frames": 0, "refused": [f"error: {type(exc).__name__}: {exc}"], "recognised": None,
                "reproduced": False, "robot": None, "program": None, "layouts": []}


def layout_unit(program: list[str], n: int, layout: int, timeout: float) -> dict:
    """A demonstrated program (therbligs as text) run on the new layout of world seed ``layout``."""
    from planners.compile import compile as compile_program
    from planners.therbligs import parse_therbligs, towers_from_therbligs
    from scenes.worlds.cube_stacking import ALL_COLOURS

    therbligs = parse_therbligs(", ".join(program))
    try:
        again = robot_run(towers_from_therbligs(therbligs), compile_program(therbligs, known_objects=list(ALL_COLOURS)),
                          layout, timeout, n)
    except Exception as exc:  # noqa: BLE001 - one broken run must not hide the others' figures
        again = _failed(exc)
    return {"seed": layout, "success": again["success"], "failure_reason": again["failure_reason"]}


def _rate(flags) -> float | None:
    flags = list(flags)
    return sum(flags) / len(flags) if flags else None


def _round(v, digits: int):
    return None if v is None else round(v, digits)


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def summarise(runs: list[dict], growth: list[dict]) -> dict:
    rows = []
    for key in dict.fromkeys((r["cubes"], r["shape"]) for r in runs):
        mine = [r for r in runs if (r["cubes"], r["shape"]) == key]
        demos = [r["demo"] for r in mine if r.get("demo") is not None]
        layouts = [x["success"] for d in demos for x in d["layouts"]]
        ran = [r["given"] for r in mine if r.get("given") is not None]
        rows.append({
            "cubes": key[0], "shape": key[1], "runs": len(ran),
            "success_rate": _rate(g["success"] for g in ran),
            "tree_nodes": mine[0]["tree_nodes"], "compile_ms": _round(_median(r["compile_ms"] for r in mine), 3),
            "sim_s_per_cube": _median(g["sim_s_per_cube"] for g in ran),
            "wall_s_per_cube": _median(g["wall_s_per_cube"] for g in ran),
            "real_time_factor": _median(g["real_time_factor"] for g in ran),
            "real_time_factor_cpu": _median(g["real_time_factor_cpu"] for g in ran),
            "demo_runs": len(demos), "demo_success_rate": _rate(d["reproduced"] for d in demos),
            "demo_read_rate": _rate(d.get("read_right", False) for d in demos),
            "generalisation_runs": len(layouts), "generalisation_rate": _rate(layouts),
        })
    return {
        "benchmark": "tasks",
        "success_rate": _rate(r["given"]["success"] for r in runs if r.get("given") is not None),
        "demo_success_rate": _rate(r["demo"]["reproduced"] for r in runs if r.get("demo") is not None),
        "demo_read_rate": _rate(r["demo"].get("read_right", False) for r in runs if r.get("demo") is not None),
        "wrong_programs": sum(1 for r in runs if r.get("demo") is not None and r["demo"].get("refused") is None
                              and r["demo"].get("recognised") is not None and not r["demo"].get("read_right")),
        "generalisation_rate": _rate(x["success"] for r in runs if r.get("demo") for x in r["demo"]["layouts"]),
        "rows": rows,
        "growth": growth,
        "runs": runs,
        "machine": {"cpus": os.cpu_count()},
    }


def _fmt(v, spec: str, width: int) -> str:
    return f"{v:{width}{spec}}" if v is not None else f"{'-':>{width}}"


def table(summary: dict) -> str:
    head = (f"{'cubes':>5} {'shape':<5} {'runs':>4} {'success':>8} {'nodes':>6} {'compile ms':>10} {'sim s/cube':>10} "
            f"{'wall s/cube':>11} {'RTF':>5} {'RTF cpu':>7} {'demos':>5} {'demo ok':>7} {'layouts':>7} {'general.':>8}")
    lines = [head, "-" * len(head)]
    for r in summary["rows"]:
        lines.append(f"{r['cubes']:>5} {r['shape']:<5} {r['runs']:>4} {_fmt(r['success_rate'], '.2f', 8)} "
                     f"{r['tree_nodes']:>6} {_fmt(r['compile_ms'], '.2f', 10)} {_fmt(r['sim_s_per_cube'], '.1f', 10)} "
                     f"{_fmt(r['wall_s_per_cube'], '.1f', 11)} {_fmt(r['real_time_factor'], '.2f', 5)} "
                     f"{_fmt(r['real_time_factor_cpu'], '.2f', 7)} {r['demo_runs']:>5} "
                     f"{_fmt(r['demo_success_rate'], '.2f', 7)} {r['generalisation_runs']:>7} "
                     f"{_fmt(r['generalisation_rate'], '.2f', 8)}")
    lines += ["", "growth (compiled, not run): " + ", ".join(
        f"{g['cubes']} cubes {g['shape']}: {g['tree_nodes']} nodes {g['compile_ms']:.2f} ms" for g in summary["growth"])]
    s = summary
    lines.append(f"success rate {_fmt(s['success_rate'], '.3f', 0)}, demonstrations reproduced "
                 f"{_fmt(s['demo_success_rate'], '.3f', 0)}{' (read only: the program read is the task)' if s.get('read_only') else ''}"
                 f", generalisation {_fmt(s['generalisation_rate'], '.3f', 0)}")
    if s.get("demo_read_rate") is not None:
        lines.append(f"demonstrations read as the task {_fmt(s['demo_read_rate'], '.3f', 0)}, "
                     f"wrong programs {s.get('wrong_programs', 0)}")
    failures = [(r["cubes"], r["shape"], r["seed"], r["given"]["failure_reason"]) for r in s["runs"]
                if r.get("given") is not None and not r["given"]["success"]]
    for n, shape, seed, why in failures:
        lines.append(f"  given {n} cubes {shape} seed {seed} failed: {why}")
    for r in s["runs"]:
        d = r.get("demo")
        if d is not None and not d["reproduced"]:
            why = d["refused"] or (d["robot"] or {}).get("failure_reason") or f"read {d['recognised']}"
            lines.append(f"  demo {r['cubes']} cubes {r['shape']} seed {r['seed']} not reproduced: {why}")
    load = s["machine"].get("load_average_before")
    if load:
        lines.append(f"load average before {load[0]:.2f}, after {s['machine']['load_average_after'][0]:.2f} "
                     f"on {s['machine']['cpus']} CPUs")
    return "\n".join(lines)


def picture(summary: dict, path: Path) -> Path:
    """Time per cube moved and tree size against the number of cubes, one line per shape (atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_n) = plt.subplots(1, 2, figsize=(9, 3.6))
    for shape in SHAPES:
        rows = [r for r in summary["rows"] if r["shape"] == shape and r["sim_s_per_cube"] is not None]
        if rows:
            x = [r["cubes"] for r in rows]
            ax_t.plot(x, [r["sim_s_per_cube"] for r in rows], "o-", label=f"{shape}: simulated")
            ax_t.plot(x, [r["wall_s_per_cube"] for r in rows], "s--", label=f"{shape}: wall")
        grown = [g for g in summary["growth"] if g["shape"] == shape]
        if grown:
            ax_n.plot([g["cubes"] for g in grown], [g["tree_nodes"] for g in grown], "o-", label=shape)
    ax_t.set(xlabel="cubes", ylabel="s per cube moved", title="time per cube moved")
    ax_n.set(xlabel="cubes", ylabel="nodes", title="program size (behaviour tree nodes)")
    for ax in (ax_t, ax_n):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def _int_list(text: str, what: str, lo: int, hi: int) -> list[int]:
    values = []
    try:
        for v in str(text).split(","):
            if ":" in v:   # A:B, the numbers from A up to B (not included)
                a, b = v.split(":")
                values += range(int(a), int(b))
            elif v.strip():
                values.append(int(v))
    except ValueError:
        raise ConfigurationError(f"--{what} wants comma-separated whole numbers (or A:B, A up to B), "
                                 f"got {text!r}") from None
    if not values or any(not lo <= v <= hi for v in values):
        raise ConfigurationError(f"--{what} wants whole numbers from {lo} to {hi}, got {text!r}")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", default=DEFAULT_SIZES, help=f"numbers of cubes, 2 to 6 (default {DEFAULT_SIZES})")
    parser.add_argument("--shapes", default=",".join(SHAPES),
                        help=f"task shapes, comma separated, of {', '.join(SHAPES)} (default all)")
    parser.add_argument("--seeds", default=DEFAULT_SEEDS, help=f"task and world seeds, comma separated or A:B (default {DEFAULT_SEEDS})")
    parser.add_argument("--demos", type=nonnegative_int, default=None, metavar="K",
                        help="demonstrate the task for the first K seeds of each size and shape (default: every seed)")
    parser.add_argument("--layouts", type=nonnegative_int, default=DEFAULT_LAYOUTS,
                        help=f"new layouts each demonstrated program runs on (default {DEFAULT_LAYOUTS})")
    parser.add_argument("--read-only", action="store_true",
                        help="no robot runs: given tasks are only compiled, a demonstration counts as reproduced "
                             "when the towers of the program read are the towers demonstrated (no layouts)")
    parser.add_argument("--timeout", type=positive_float, default=400.0,
                        help="seconds of simulation before a run is abandoned (default 400)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir,
                        help="write tasks.png and tasks.json there (and tasks-partial.json as runs finish)")
    from sweeps import options

    options.add_arguments(parser, unit="run (a given task, a demonstration or one layout)")


def main(args: argparse.Namespace) -> int:
    from scenes.worlds.cube_stacking import MAX_CUBES
    from sweeps import options
    from sweeps.executor import Unit, run_units

    sizes = _int_list(args.sizes, "sizes", 2, MAX_CUBES)
    seeds = _int_list(args.seeds, "seeds", 0, 10**9)
    shapes = [s.strip() for s in str(args.shapes).split(",") if s.strip()]
    bad = [s for s in shapes if s not in SHAPES]
    if bad or not shapes:
        raise ConfigurationError(f"--shapes wants some of {', '.join(SHAPES)}, got {args.shapes!r}")
    options.check(args)
    demos = len(seeds) if args.demos is None else args.demos
    read_only = bool(getattr(args, "read_only", False))
    load_before = os.getloadavg()
    growth = []
    for shape in shapes:
        for n in range(2, MAX_CUBES + 1):
            towers = task_for(n, shape, 0)
            if towers is not None:
                _, nodes, seconds = compile_figures(towers)
                growth.append({"cubes": n, "shape": shape, "tree_nodes": nodes, "compile_ms": round(seconds * 1e3, 3)})
    plan = [(n, shape, seed) for n in sizes for shape in shapes for seed in seeds if task_for(n, shape, seed)]
    # first the given tasks and the demonstrations, one run per unit; then every demonstrated
    # program read as its task on its new layouts, one run per unit
    # (seed by seed, so that a grid stopped early has covered every size and shape evenly)
    units = []
    for key in sorted(plan, key=lambda k: (seeds.index(k[2]), k[0], shapes.index(k[1]))):
        units.append(Unit(("given", *key), given_unit, (*key, args.timeout, not read_only)))
        if seeds.index(key[2]) < demos:
            units.append(Unit(("demo", *key), demo_unit, (*key, args.timeout, read_only)))
    partial: list = []
    partial_path = Path(args.out) / "tasks-partial.json" if args.out is not None else None
    total = [len(units)]

    def started(k: int, key) -> None:
        kind, n, shape, seed = key[:4]
        extra = f" layout {key[4]}" if kind == "layout" else ""
        print(f"[{k + 1}/{total[0]}] {kind} {n} cubes {shape} seed {seed}{extra} ...", file=sys.stderr, flush=True)

    def done(k: int, outcome) -> None:
        key = outcome.key
        if outcome.ok:
            v = outcome.value
            if key[0] == "given":
                said = ("compiled" if v["given"] is None else
                        "built" if v["given"]["success"] else "FAILED " + v["given"]["failure_reason"])
            elif key[0] == "demo":
                said = "reproduced" if v["reproduced"] else f"NOT reproduced (read {v['recognised']}, {v['refused']})"
            else:
                said = "built" if v["success"] else "FAILED " + v["failure_reason"]
            print(f"    {' '.join(map(str, key))}: {said}", file=sys.stderr, flush=True)
        partial.append({"key": list(key), "value": outcome.value, "error": outcome.error})
        if partial_path is not None:  # what has finished so far, should the grid be stopped
            from common.files import write_json

            write_json(partial_path, {"benchmark": "tasks", "finished_units": partial})

    outcomes = run_units(units, listener=options.listener(args, "bench tasks", started, done), **options.execution(args))
    given = {o.key[1:]: o for o in outcomes if o.key[0] == "given"}
    demo = {o.key[1:]: o for o in outcomes if o.key[0] == "demo"}
    layouts = [Unit(("layout", *key, seed), layout_unit, (d.value["program"], key[0], seed, args.timeout))
               for key, d in demo.items() if d.ok and d.value["program"] is not None and not read_only
               for seed in layout_seeds(key[2], args.layouts)]
    total[0] = len(layouts)
    done_layouts = run_units(layouts, listener=options.listener(args, "bench tasks (layouts)", started, done),
                             **options.execution(args)) if layouts else []
    runs = []
    for key in plan:
        o = given[key]
        run = o.value if o.ok else {"cubes": key[0], "shape": key[1], "seed": key[2], "task": "",
                                    "tree_nodes": None, "compile_ms": None, "given": _failed(RuntimeError(o.error)),
                                    "demo": None}
        if key in demo:
            d = demo[key]
            run["demo"] = d.value if d.ok else {"frames": 0, "refused": [f"error: {d.error}"], "recognised": None,
                                                "reproduced": False, "robot": None, "program": None, "layouts": []}
            run["demo"]["layouts"] = [
                o.value if o.ok else {"seed": o.key[4], "success": False, "failure_reason": f"error: {o.error}"}
                for o in done_layouts if o.key[1:4] == key]
        runs.append(run)
    summary = summarise(runs, growth)
    summary["read_only"] = read_only
    summary["machine"].update(load_average_before=list(load_before), load_average_after=list(os.getloadavg()),
                              workers=getattr(args, "workers", None))
    if args.out is not None:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        summary["picture"] = str(picture(summary, out / "tasks.png"))
        from common.files import write_json

        write_json(out / "tasks.json", summary)
    print(to_json(summary) if args.json else table(summary))
    return 0
