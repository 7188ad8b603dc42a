"""Motion benchmark: real-time factor, executed vs ruckig-optimal motion time, quintic baseline.

Runs the full cube-stacking scenario (cameras, physics, behaviour tree) for every order x seed
and measures, in simulation time and from the physics state:

  real-time factor      sim time / wall time of run_program (median and min over the runs);
                        the benchmark's own instrumentation is included in the wall time.
                        Also sim time / CPU time of this process during run_program: the
                        factor on an unshared core (wall time grows with other processes' load).
  executed / optimal    every trajectory the arm executed to completion: sim time from the
                        physics step it started to the step the arm reported it finished,
                        summed, over the sum of the trajectories' ruckig-optimal durations.
                        Trajectories preempted by a new command or a stop, and the stops
                        themselves, are counted separately and left out of the ratio.
  quintic / ruckig      the same motions as per-segment rest-to-rest quintic polynomials, each
                        stretched until the same limits hold: a joint move becomes a quintic in
                        joint space between the same start and goal (joint velocity and
                        acceleration limits); a straight-line approach or retreat keeps the same
                        joint path along the line, timed by a quintic blend of the path
                        parameter stretched until the same tool speed and acceleration limits
                        and the joint limits hold.  The quintic bounds no jerk.  The ratio is
                        reported for all motions, joint moves only and straight lines only;
                        peak jerk of both as sampled.
  limits every step     measured joint positions and velocities at every physics step
                        (arm.record()): max |velocity| / limit and max position excess over the
                        joint range (negative = the closest approach stayed inside by that much);
                        "held" allows 1e-6 rad or rad/s, the tolerance of skills.motion.limits.check_limits.

examples:
  therblig bench motion                           (green,red,blue on seeds 3,4,5)
  therblig bench motion --seeds 3 --json
  therblig bench motion --orders all --seeds 1,2,3 --out artefacts/bench-motion
  therblig bench motion --orders all --seeds 1,2,3 --workers 2      (each order x seed a Ray task)

Progress goes to stderr; --json prints exactly one JSON object on stdout.  --out DIR writes
motion.md (report) and velocity_profiles.png (one run's planned and measured joint velocities,
ruckig vs quintic, for a few segments).
"""

from __future__ import annotations

from common.checks import positive_float, writable_out_dir

import argparse
import itertools
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from common.files import to_json
from skills.errors import ConfigurationError
from common.files import atomic_write
from benchmarks.quintic import plan_quintic_path, plan_quintic_through
from skills.motion.trajectory import PathSegment

#: Targets of issue 2 (shown next to the figures; the benchmark never tunes anything to them).
TARGET_REAL_TIME_FACTOR = 10.0
TARGET_EXECUTED_OVER_OPTIMAL = 1.05
#: Sampling step [s] for peak jerk (the same as :func:`skills.motion.limits.peak_jerk`'s default).
JERK_SAMPLE_DT = 0.0005
#: Measured excess [rad, rad/s] still counted as within a limit: the tolerance of
#: :func:`skills.motion.limits.check_limits` (the physics reproduces a speed at its limit to ~1e-8).
LIMIT_TOLERANCE = 1e-6
DEFAULT_SEEDS = "3,4,5"
DEFAULT_ORDERS = ("green,red,blue",)
COLOURS = ("green", "red", "blue")


# ------------------------------------------------------------------------------ the log


@dataclass
class Execution:
    """One trajectory the arm started: ``kind`` is ``"execute"`` or ``"stop"``.

    ``end`` is the first simulation time at which the arm no longer executed it (``None``
    while it runs); ``preempted`` when a new command or a stop replaced it before that.
    For a stop, ``trajectory`` is the one the arm planned itself (it may be ``None`` in
    hand-made logs); only its executed time is accounted.
    """

    kind: str
    start: float
    trajectory: object | None = None
    end: float | None = None
    preempted: bool = False

    @property
    def completed(self) -> bool:
        return self.end is not None and not self.preempted

    @property
    def executed_time(self) -> float:
        return float("nan") if self.end is None else self.end - self.start

    @property
    def motion_kind(self) -> str:
        """``"line"`` for a straight Cartesian line, ``"joint"`` for a joint-space move."""
        if self.kind == "stop" or self.trajectory is None:
            return "stop"
        segments = getattr(self.trajectory, "segments", ())
        return "line" if any(isinstance(s, PathSegment) for s in segments) else "joint"


class MotionLog:
    """Logs every trajectory an arm starts and when each one ends, through the arm's observer hook.

    An observer (:meth:`skills.robot.Arm.add_observer`): a ``"start"`` event opens an entry (a
    stop of zero duration, which never moves, is left out), its ``"end"`` event closes it, as
    completed or preempted.  Nothing of the arm is changed.  Use as a context manager, or
    :meth:`close` to detach and close the last entry.
    """

    def __init__(self, arm):
        self.arm = arm
        self.entries: list[Execution] = []
        self._open_entry: Execution | None = None
        arm.add_observer(self._on_event)
        self._open = True

    def _on_event(self, event) -> None:
        if event.kind == "start":
            if event.cause == "stop" and not float(event.trajectory.duration) > 0.0:
                return  # the arm was at rest already: nothing moves, nothing to log
            entry = Execution(event.cause, event.time, event.trajectory)
            self.entries.append(entry)
            self._open_entry = entry
        elif event.kind == "end":
            entry = self._open_entry
            if entry is not None and entry.trajectory is event.trajectory:
                entry.end, entry.preempted = event.time, event.preempted
                self._open_entry = None

    def close(self) -> "MotionLog":
        if self._open:
            self.arm.remove_observer(self._on_event)
            entry = self._open_entry
            if entry is not None and not self.arm.is_executing():
                entry.end = self.arm.time()
                self._open_entry = None
            self._open = False
        return self

    def __enter__(self) -> "MotionLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ------------------------------------------------------------------------- accounting


def motion_accounting(entries: Sequence[Execution], dt: float) -> dict:
    """Executed vs optimal motion time of the completed trajectories; counts of the others."""
    done = [e for e in entries if e.kind == "execute" and e.completed]
    executed = float(sum(e.executed_time for e in done))
    optimal = float(sum(e.trajectory.optimal_duration for e in done))
    lag = [e.executed_time - float(e.trajectory.duration) for e in done]
    stops = [e for e in entries if e.kind == "stop"]
    return {
        "trajectories_completed": len(done),
        "trajectories_preempted": sum(1 for e in entries if e.kind == "execute" and e.preempted),
        "trajectories_unfinished": sum(1 for e in entries if e.end is None),
        "stops": len(stops),
        "stop_time_s": float(sum(e.executed_time for e in stops if e.end is not None)),
        "executed_motion_s": executed,
        "optimal_motion_s": optimal,
        "executed_over_optimal": executed / optimal if optimal > 0 else float("nan"),
        # each trajectory ends on the first physics step at or after its duration: 0 <= lag < dt
        "max_end_lag_s": max(lag) if lag else 0.0,
        "physics_step_s": dt,
    }


def _jerk_stats(trajectory, limits) -> tuple[float, float]:
    """Peak |jerk| [rad/s³] and its largest ratio to the joint's jerk limit (dense samples)."""
    qddd = trajectory.sample(JERK_SAMPLE_DT)[4]
    if not qddd.size:
        return 0.0, 0.0
    return float(np.max(np.abs(qddd))), float(np.max(np.abs(qddd) / np.asarray(limits.max_jerk)))


def quintic_baseline(entries: Sequence[Execution], limits, with_jerk: bool = True) -> dict:
    """Per-segment quintic baseline for the completed trajectories, against their ruckig times.

    A joint move becomes one rest-to-rest joint-space quintic between its start and goal
    (:func:`plan_quintic_through`); a straight line keeps its joint path and gets a quintic
    timing within the same path and joint limits (:func:`plan_quintic_path`).
    """
    done = [e for e in entries if e.kind == "execute" and e.completed]
    out: dict = {"segments": []}
    totals = {k: [0.0, 0.0] for k in ("all", "joint", "line")}
    peaks = {"ruckig": 0.0, "ruckig_ratio": 0.0, "quintic": 0.0, "quintic_ratio": 0.0}
    for e in done:
        traj = e.trajectory
        if e.motion_kind == "line" and len(traj.segments) == 1 and isinstance(traj.segments[0], PathSegment):
            quintic = plan_quintic_path(traj.segments[0], limits)
        else:
            quintic = plan_quintic_through(np.vstack([traj.start_state[0], traj.final_state[0]]), limits)
        ruckig_t, quintic_t = float(traj.optimal_duration), float(quintic.duration)
        for key in ("all", e.motion_kind):
            totals[key][0] += ruckig_t
            totals[key][1] += quintic_t
        seg = {"kind": e.motion_kind, "start_s": round(e.start, 4), "ruckig_s": round(ruckig_t, 4),
               "quintic_s": round(quintic_t, 4)}
        if with_jerk:
            rj, rr = _jerk_stats(traj, limits)
            qj, qr = _jerk_stats(quintic, limits)
            seg.update(ruckig_peak_jerk=round(rj, 3), quintic_peak_jerk=round(qj, 3))
            peaks["ruckig"], peaks["ruckig_ratio"] = max(peaks["ruckig"], rj), max(peaks["ruckig_ratio"], rr)
            peaks["quintic"], peaks["quintic_ratio"] = max(peaks["quintic"], qj), max(peaks["quintic_ratio"], qr)
        out["segments"].append(seg)
    for key, (r, q) in totals.items():
        out[f"ruckig_{key}_s"] = r
        out[f"quintic_{key}_s"] = q
        out[f"baseline_over_ruckig_{key}"] = q / r if r > 0 else float("nan")
    if with_jerk:
        out.update(ruckig_peak_jerk=peaks["ruckig"], ruckig_peak_jerk_over_limit=peaks["ruckig_ratio"],
                   quintic_peak_jerk=peaks["quintic"], quintic_peak_jerk_over_limit=peaks["quintic_ratio"])
    return out


def limit_check(times, positions, velocities, limits) -> dict:
    """Joint range and speed limits over measured samples (one per physics step)."""
    q, qd = np.asarray(positions), np.asarray(velocities)
    if q.size == 0:
        return {"steps_checked": 0, "max_velocity_over_limit": float("nan"), "max_position_excess_rad": float("nan")}
    vmax = np.asarray(limits.max_velocity)
    ratio = np.abs(qd) / vmax
    excess = np.maximum(q - np.asarray(limits.upper), np.asarray(limits.lower) - q)
    j_v = int(np.argmax(np.max(ratio, axis=0)))
    j_p = int(np.argmax(np.max(excess, axis=0)))
    return {
        "steps_checked": int(q.shape[0]),
        "max_velocity_over_limit": float(np.max(ratio)),
        "max_velocity_joint": j_v + 1,
        "max_position_excess_rad": float(np.max(excess)),
        "max_position_excess_joint": j_p + 1,
        "velocity_limit_held": bool(np.max(np.abs(qd) - vmax) <= LIMIT_TOLERANCE),
        "position_limit_held": bool(np.max(excess) <= LIMIT_TOLERANCE),
    }


def tracking(entries: Sequence[Execution], times, positions) -> dict:
    """How closely the measured joints followed each completed trajectory, and where they ended."""
    t, q = np.asarray(times), np.asarray(positions)
    worst, worst_end = 0.0, 0.0
    for e in entries:
        if e.kind != "execute" or not e.completed or t.size == 0:
            continue
        rows = np.flatnonzero((t >= e.start - 1e-9) & (t <= e.end + 1e-9))
        for k in rows:
            ref = np.asarray(e.trajectory.at(t[k] - e.start)[0])
            worst = max(worst, float(np.max(np.abs(q[k] - ref))))
        if rows.size:
            worst_end = max(worst_end, float(np.max(np.abs(q[rows[-1]] - e.trajectory.final_state[0]))))
    return {"max_tracking_error_rad": worst, "max_end_error_rad": worst_end}


# ------------------------------------------------------------------------------- runs


def parse_seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in str(text).split(",") if s.strip()]
    except ValueError:
        raise ConfigurationError(f"--seeds wants comma-separated whole numbers, got {text!r}") from None
    if not seeds or any(s < 0 for s in seeds):
        raise ConfigurationError(f"--seeds wants non-negative whole numbers, got {text!r}")
    return seeds


def parse_orders(items: Sequence[str]) -> list[list[str]]:
    from scenes.scenarios.cube_stacking import parse_order

    if list(items) == ["all"]:
        return [list(p) for p in itertools.permutations(COLOURS)]
    try:
        return [parse_order(item, COLOURS) for item in items]
    except ConfigurationError as exc:
        raise ConfigurationError("--orders: " + str(exc).replace(" in --order", "").replace("--order ", "")) from None


def run_once(order: Sequence[str], seed: int, *, timeout: float, keep_samples: bool = False) -> dict:
    """One instrumented cube-stacking run; returns its figures (and the raw log if asked)."""
    from planners.compile import compile as compile_program
    from planners.therbligs import order_to_therbligs
    from scenes.runner import run_episode
    from scenes.scenarios.cube_stacking import CubeStacking
    from scenes.worlds.cube_stacking import CubeStackingWorld

    root = compile_program(order_to_therbligs(order), known_objects=list(COLOURS))
    with CubeStackingWorld(seed) as scene:
        arm, world = scene.arm, scene.world
        recorder = arm.record()
        with MotionLog(arm) as log:
            cpu0 = time.process_time()
            result, _ = run_episode(CubeStacking(order, root, seed=seed, timeout=timeout), scene)
            cpu = time.process_time() - cpu0
        recorder.stop()
        t, q, qd = recorder.times, recorder.positions, recorder.velocities
        limits, dt = arm.limits, world.timestep
    outcome = {
        "order": list(order), "seed": int(seed), "success": result.success,
        "observed_order": result.observed_order, "failure_reason": result.failure_reason,
        "sim_time_s": result.sim_time_s, "wall_time_s": result.wall_time_s,
        "real_time_factor": result.real_time_factor, "cpu_time_s": round(cpu, 4),
        "real_time_factor_cpu": round(result.sim_time_s / cpu, 2) if cpu > 0 else None,
    }
    run = run_figures(outcome, log.entries, (t, q, qd), limits, dt)
    if keep_samples:
        run["_log"], run["_samples"], run["_limits"] = log.entries, (t, q, qd), limits
    return run


def run_figures(outcome: dict, entries: Sequence[Execution], samples, limits, dt: float) -> dict:
    """One run's figures: its outcome (order, success, times) plus every accounting above."""
    t, q, qd = samples
    run = dict(outcome)
    run.update(motion_accounting(entries, dt))
    run["idle_time_s"] = run["sim_time_s"] - run["executed_motion_s"] - run["stop_time_s"]
    baseline = quintic_baseline(entries, limits)
    segments = baseline.pop("segments")
    run.update(baseline)
    run["segments"] = segments
    run.update(limit_check(t, q, qd, limits))
    run.update(tracking(entries, t, q))
    return run


def summarise(runs: Sequence[dict]) -> dict:
    """The benchmark's one JSON object: headline figures pooled over the runs, plus each run."""
    rtf = [r["real_time_factor"] for r in runs]
    cpu = [r["real_time_factor_cpu"] for r in runs if r.get("real_time_factor_cpu")]
    total = lambda key: float(sum(r[key] for r in runs))  # noqa: E731
    executed, optimal = total("executed_motion_s"), total("optimal_motion_s")
    ratio = lambda kind: (total(f"quintic_{kind}_s") / total(f"ruckig_{kind}_s")  # noqa: E731
                          if total(f"ruckig_{kind}_s") > 0 else float("nan"))
    summary = {
        "benchmark": "motion",
        "runs": len(runs),
        "successes": sum(1 for r in runs if r["success"]),
        "real_time_factor": statistics.median(rtf),
        "real_time_factor_min": min(rtf),
        # sim time over this process's CPU time: what the wall-clock factor would be on an idle core
        "real_time_factor_cpu": statistics.median(cpu) if cpu else None,
        "executed_over_optimal": executed / optimal if optimal > 0 else float("nan"),
        "executed_motion_s": executed,
        "optimal_motion_s": optimal,
        "trajectories_completed": int(total("trajectories_completed")),
        "trajectories_preempted": int(total("trajectories_preempted")),
        "stops": int(total("stops")),
        "max_end_lag_s": max(r["max_end_lag_s"] for r in runs),
        "baseline_over_ruckig": ratio("all"),
        "baseline_over_ruckig_joint_moves": ratio("joint"),
        "baseline_over_ruckig_straight_lines": ratio("line"),
        "ruckig_peak_jerk": max(r["ruckig_peak_jerk"] for r in runs),
        "ruckig_peak_jerk_over_limit": max(r["ruckig_peak_jerk_over_limit"] for r in runs),
        "quintic_peak_jerk": max(r["quintic_peak_jerk"] for r in runs),
        "quintic_peak_jerk_over_limit": max(r["quintic_peak_jerk_over_limit"] for r in runs),
        "max_velocity_over_limit": max(r["max_velocity_over_limit"] for r in runs),
        "max_position_excess_rad": max(r["max_position_excess_rad"] for r in runs),
        "max_tracking_error_rad": max(r["max_tracking_error_rad"] for r in runs),
        "max_end_error_rad": max(r["max_end_error_rad"] for r in runs),
        "idle_time_s": total("idle_time_s"),
        "targets": {"real_time_factor_min": TARGET_REAL_TIME_FACTOR,
                    "executed_over_optimal_max": TARGET_EXECUTED_OVER_OPTIMAL},
        "machine": {"cpus": os.cpu_count()},
        "per_run": [{k: v for k, v in r.items() if not k.startswith("_")} for r in runs],
    }
    summary["ruckig_jerk_within_limit"] = summary["ruckig_peak_jerk_over_limit"] <= 1.0 + 1e-6
    summary["limits_held_every_step"] = all(r["velocity_limit_held"] and r["position_limit_held"] for r in runs)
    return summary


# ---------------------------------------------------------------------------- output


def _table(summary: dict) -> str:
    lines = []
    head = (f"{'order':<16}{'seed':>5} {'ok':<3}{'sim s':>7}{'wall s':>8}{'RTF':>6}{'traj':>6}{'pre':>5}"
            f"{'stop':>5}{'exec/opt':>10}{'quin/ruck':>10}{'max|v|/lim':>11}{'pos excess':>11}")
    lines += [head, "-" * len(head)]
    for r in summary["per_run"]:
        lines.append(
            f"{','.join(r['order']):<16}{r['seed']:>5} {'yes' if r['success'] else 'NO':<3}{r['sim_time_s']:>7.1f}"
            f"{r['wall_time_s']:>8.2f}{r['real_time_factor']:>6.1f}{r['trajectories_completed']:>6}"
            f"{r['trajectories_preempted']:>5}{r['stops']:>5}{r['executed_over_optimal']:>10.4f}"
            f"{r['baseline_over_ruckig_all']:>10.3f}{r['max_velocity_over_limit']:>11.3f}"
            f"{r['max_position_excess_rad']:>+11.3f}")
        if not r["success"]:
            lines.append(f"    failed: {r['failure_reason'] or 'wrong stack ' + ','.join(r['observed_order'])}")
    s = summary
    rtf_ok = "meets" if s["real_time_factor"] >= TARGET_REAL_TIME_FACTOR else "BELOW"
    eo_ok = "meets" if s["executed_over_optimal"] <= TARGET_EXECUTED_OVER_OPTIMAL else "ABOVE"
    load = s["machine"].get("load_average_before")
    lines += [
        "",
        f"runs: {s['runs']}, stacks built: {s['successes']}/{s['runs']}"
        + (f"; load average before {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, after "
           f"{s['machine']['load_average_after'][0]:.2f} on {s['machine']['cpus']} CPUs" if load else ""),
        f"real-time factor (sim/wall, cameras on)   median {s['real_time_factor']:.2f}, min "
        f"{s['real_time_factor_min']:.2f}   ({rtf_ok} target >= {TARGET_REAL_TIME_FACTOR:g})",
        (f"  sim time / process CPU time              median {s['real_time_factor_cpu']:.2f} "
         "(the factor on an unshared core; wall time suffers from other processes' load)"
         if s.get("real_time_factor_cpu") else "  (no CPU-time figure)"),
        f"executed / ruckig-optimal motion time     {s['executed_over_optimal']:.5f}  "
        f"({s['executed_motion_s']:.3f} s / {s['optimal_motion_s']:.3f} s over {s['trajectories_completed']} "
        f"completed trajectories; worst end lag {s['max_end_lag_s'] * 1000:.2f} ms)   "
        f"({eo_ok} target <= {TARGET_EXECUTED_OVER_OPTIMAL:g})",
        f"  left out: {s['trajectories_preempted']} preempted trajectories, {s['stops']} stops",
        f"quintic baseline / ruckig motion time     all {s['baseline_over_ruckig']:.3f}, joint moves "
        f"{s['baseline_over_ruckig_joint_moves']:.3f}, straight lines {s['baseline_over_ruckig_straight_lines']:.3f}"
        " (lines keep their path)",
        f"peak jerk                                 ruckig {s['ruckig_peak_jerk']:.2f} rad/s^3 "
        f"({s['ruckig_peak_jerk_over_limit']:.4f} of limit), quintic {s['quintic_peak_jerk']:.2f} rad/s^3 "
        f"({s['quintic_peak_jerk_over_limit']:.2f} of limit)",
        f"limits at every physics step (measured)   max |v|/limit {s['max_velocity_over_limit']:.4f}, "
        f"max position excess {s['max_position_excess_rad']:+.4f} rad (negative = inside the range); "
        f"{'held' if s['limits_held_every_step'] else 'BROKEN'} within {LIMIT_TOLERANCE:g}",
        f"tracking (measured vs planned)            max error {s['max_tracking_error_rad'] * 1000:.3f} mrad, "
        f"at the ends {s['max_end_error_rad'] * 1000:.3f} mrad; arm idle {s['idle_time_s']:.2f} s of "
        f"{sum(r['sim_time_s'] for r in s['per_run']):.1f} s sim time",
    ]
    return "\n".join(lines)




def plot_profiles(run: dict, path: Path, max_segments: int = 3) -> None:
    """Planned (ruckig), measured and quintic joint velocities of a few segments of one run."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    entries = [e for e in run["_log"] if e.kind == "execute" and e.completed]
    limits = run["_limits"]
    t_meas, _, qd_meas = run["_samples"]
    joints = [e for e in entries if e.motion_kind == "joint"]
    lines = [e for e in entries if e.motion_kind == "line"]
    chosen = []
    for e in joints[:1] + lines[:1] + sorted(joints, key=lambda e: -e.trajectory.duration):
        if len(chosen) < max_segments and e not in chosen:
            chosen.append(e)  # the first joint move, the first line, then the longest joint moves
    fig, axes = plt.subplots(len(chosen), 1, figsize=(9, 3.2 * len(chosen)), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, e in zip(axes[:, 0], chosen):
        tr = e.trajectory
        ts, _, qd = tr.sample(0.002)[:3]
        quintic = plan_quintic_through(np.vstack([tr.start_state[0], tr.final_state[0]]), limits)
        tq, _, qdq = quintic.sample(0.002)[:3]
        rows = np.flatnonzero((t_meas >= e.start) & (t_meas <= e.end))
        for j in range(limits.dof):
            c = colours[j % len(colours)]
            ax.plot(ts, qd[:, j], color=c, lw=1.6, label=f"joint {j + 1}")
            ax.plot(tq, qdq[:, j], color=c, lw=1.0, ls="--")
            ax.plot(t_meas[rows] - e.start, qd_meas[rows, j], color=c, ls="none", marker=".", ms=2)
        ax.set_title(f"{e.motion_kind} move at t={e.start:.2f} s: ruckig {tr.duration:.3f} s (solid; dots measured), "
                     f"quintic {quintic.duration:.3f} s (dashed)", fontsize=9)
        ax.set_xlabel("time since start [s]")
        ax.set_ylabel("joint velocity [rad/s]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=6, loc="upper right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def write_report(summary: dict, table: str, out: Path, png_name: str | None) -> Path:
    s = summary
    text = [
        "# Motion benchmark (`therblig bench motion`)",
        "",
        "Full cube-stacking scenario with both cameras; figures measured in simulation time and",
        "from the physics state.  See `therblig bench motion --help` for the definitions.",
        "",
        "| figure | value | target |",
        "|---|---|---|",
        f"| real-time factor, median (min) | {s['real_time_factor']:.2f} ({s['real_time_factor_min']:.2f}) "
        f"| >= {TARGET_REAL_TIME_FACTOR:g} |",
        f"| sim time / process CPU time, median | {s['real_time_factor_cpu'] or float('nan'):.2f} | |",
        f"| executed / ruckig-optimal motion time | {s['executed_over_optimal']:.5f} | <= {TARGET_EXECUTED_OVER_OPTIMAL:g} |",
        f"| completed / preempted trajectories, stops | {s['trajectories_completed']} / "
        f"{s['trajectories_preempted']} / {s['stops']} | |",
        f"| quintic / ruckig motion time: all | {s['baseline_over_ruckig']:.3f} | |",
        f"| ... joint moves only | {s['baseline_over_ruckig_joint_moves']:.3f} | |",
        f"| ... straight lines only (as joint-space quintics) | {s['baseline_over_ruckig_straight_lines']:.3f} | |",
        f"| peak jerk ruckig [rad/s³] (of limit) | {s['ruckig_peak_jerk']:.2f} ({s['ruckig_peak_jerk_over_limit']:.4f}) | <= 1 of limit |",
        f"| peak jerk quintic [rad/s³] (of limit) | {s['quintic_peak_jerk']:.2f} ({s['quintic_peak_jerk_over_limit']:.2f}) | not limited |",
        f"| max measured \\|v\\| / limit | {s['max_velocity_over_limit']:.4f} | <= 1 |",
        f"| max measured position excess [rad] | {s['max_position_excess_rad']:+.4f} | <= 0 |",
        f"| max tracking error [mrad] | {s['max_tracking_error_rad'] * 1000:.3f} | |",
        "",
        "Baseline simplification: each completed trajectory (joint move or straight line) is",
        "replaced by one rest-to-rest quintic between its start and goal joint configurations,",
        "stretched until the joint velocity and acceleration limits hold.  For straight lines the",
        "quintic neither keeps the tool on the line nor obeys the line's Cartesian speed limit, so",
        "it can be faster there; the joint-move ratio is the like-for-like comparison.",
        "",
        "```",
        table,
        "```",
    ]
    if png_name:
        text += ["", f"![joint velocity profiles]({png_name})", "",
                 "Solid: ruckig trajectory as planned; dots: measured joint velocity at every physics step;",
                 "dashed: the quintic baseline for the same start and goal."]
    path = out / "motion.md"
    atomic_write(path, ("\n".join(text) + "\n").encode())
    return path


# ------------------------------------------------------------------------------ CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default=DEFAULT_SEEDS,
                        help=f"comma-separated seeds of the cube placement (default {DEFAULT_SEEDS})")
    parser.add_argument("--orders", nargs="+", default=list(DEFAULT_ORDERS), metavar="ORDER",
                        help="one or more bottom-to-top orders, e.g. green,red,blue blue,red,green, "
                        "or 'all' for the six orders of the three cubes (default green,red,blue)")
    parser.add_argument("--timeout", type=positive_float, default=240.0,
                        help="seconds of simulation before a run is abandoned (default 240)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir, help="write motion.md and velocity_profiles.png into DIR")
    from sweeps import options

    options.add_arguments(parser, unit="order x seed")


def main(args: argparse.Namespace) -> int:
    from sweeps import options
    from sweeps.executor import Unit, run_units

    seeds = parse_seeds(args.seeds)
    orders = parse_orders(args.orders)
    if not args.timeout > 0:
        raise ConfigurationError(f"--timeout must be positive, got {args.timeout}")
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    options.check(args)
    load_before = os.getloadavg()
    plan = list(itertools.product(orders, seeds))
    total = len(plan)

    def started(k: int, key) -> None:
        print(f"[{k + 1}/{total}] {key[0]} seed {key[1]} ...", file=sys.stderr, flush=True)

    def done(k: int, outcome) -> None:
        if not outcome.ok:
            print(f"    [{k + 1}/{total}] ERROR: {outcome.error}", file=sys.stderr, flush=True)
            return
        run = outcome.value
        print(f"    [{k + 1}/{total}] {'built' if run['success'] else 'FAILED'}; sim {run['sim_time_s']:.1f} s, wall "
              f"{run['wall_time_s']:.2f} s, RTF {run['real_time_factor']:.1f}, exec/opt "
              f"{run['executed_over_optimal']:.4f}", file=sys.stderr, flush=True)

    first = None
    if out is not None:
        # the velocity-profile picture needs the first run's trajectories, which stay in this process
        started(0, (",".join(plan[0][0]), plan[0][1]))
        first = run_once(plan[0][0], plan[0][1], timeout=args.timeout, keep_samples=True)
    # one unit per order x seed: each builds and closes its own world, here or in a Ray worker
    units = [Unit((",".join(order), seed), run_once, (order, seed), {"timeout": args.timeout})
             for order, seed in plan[1 if first is not None else 0:]]
    offset = 1 if first is not None else 0
    outcomes = run_units(units, listener=options.listener(
        args, "bench motion", lambda k, key: started(k + offset, key), lambda k, o: done(k + offset, o)),
        **options.execution(args))
    runs = ([first] if first is not None else []) + [o.value for o in outcomes if o.ok]
    errors = [{"order": o.key[0], "seed": o.key[1], "error": o.error} for o in outcomes if not o.ok]
    if not runs:
        raise ConfigurationError("every run of bench motion raised: " + "; ".join(
            f"{e['order']} seed {e['seed']}: {e['error']}" for e in errors))
    summary = summarise(runs)
    summary["errors"] = errors
    summary["machine"].update(load_average_before=list(load_before), load_average_after=list(os.getloadavg()))
    table = _table(summary)
    if errors:
        table += "\n" + "\n".join(f"ERROR (left out of the figures): {e['order']} seed {e['seed']}: {e['error']}"
                                   for e in errors)
    if out is not None:
        png = out / "velocity_profiles.png"
        plot_profiles(runs[0], png)
        report = write_report(summary, table, out, png.name)
        print(f"wrote {report} and {png}", file=sys.stderr)
    if args.json:
        print(to_json(summary))
    else:
        print(table)
    return 1 if errors else 0
