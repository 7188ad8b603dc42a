"""The laparoscopic tool arm: the kidney-resection smoke run (the six stages' tool actions, hand-written)
and what each simulated second costs.

Runs :class:`scenes.scenarios.kidney_resection.KidneyResectionSmoke` without and (unless
``--no-camera``) with the WAM's camera rig, and times, inside the run, the tool arm's per-step
work: the trocar-to-joints stream (tool pose and Newton IK, once per physics step) and the
monitor (the physics' tip pose, the RCM error, jaws, the tissue judge with its contacts).  CPU
seconds are this process's (``time.process_time``), less sensitive than the wall clock to other
processes on the machine; ``real_time_factor`` is simulated over wall-clock seconds of the tick loop.

examples:
  therblig bench tool-arm
  therblig bench tool-arm --no-camera --json
"""

from __future__ import annotations

import argparse
import time

from common.files import to_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=0, help="the camera rig's seed (default 0)")
    parser.add_argument("--no-camera", action="store_true", help="run only without the WAM's camera")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    from sweeps import options

    options.add_arguments(parser, unit="run (tool arm alone, with the camera)")


class _Timed:
    """Wraps a bound method and adds up its CPU time."""

    def __init__(self, fn):
        self.fn, self.seconds, self.calls = fn, 0.0, 0

    def __call__(self, *args):
        t0 = time.process_time()
        try:
            return self.fn(*args)
        finally:
            self.seconds += time.process_time() - t0
            self.calls += 1


def run_once(seed: int, camera: bool) -> dict:
    from scenes.runner import run_episode
    from scenes.scenarios.kidney_resection import KidneyResectionSmoke

    scenario = KidneyResectionSmoke(seed, camera=camera)
    with scenario.build() as scene:
        rig = scene.tool
        stream = _Timed(rig._joints_at)
        rig._joints_at = stream
        world = scene.world
        monitor = _Timed(rig._on_step)
        world.remove_step_callback(rig._on_step)
        world.add_step_callback(monitor)
        result, episode = run_episode(scenario, scene)
        sim = episode.sim_time_s
        out = {k: result[k] for k in ("success", "failure_reason", "stages_completed", "rcm_error_max_mm",
                                      "rcm_error_p99_mm", "rcm_samples", "clips_fired", "clips_dropped",
                                      "unsafe_cuts", "cut_rule_breaches", "contacts", "unintended_contacts",
                                      "arm_overlap_ticks", "ik_fallbacks", "sim_time_s", "real_time_factor",
                                      "cpu_s_per_sim_s")}
        out["camera"] = camera
        out["clips"] = {v: len(s) for v, s in result["clips"].items()}
        out["cuts"] = {v: len(s) for v, s in result["cuts"].items()}
        out["stream_ms_per_sim_s"] = round(1000 * stream.seconds / sim, 2)
        out["monitor_ms_per_sim_s"] = round(1000 * monitor.seconds / sim, 2)
        out["stream_us_per_step"] = round(1e6 * stream.seconds / max(1, stream.calls), 1)
        out["monitor_us_per_step"] = round(1e6 * monitor.seconds / max(1, monitor.calls), 1)
        if scene.camera is not None:
            cam = scene.camera.camera
            out["render_ms_per_frame"] = round(1000 * cam.render_seconds / max(1, cam.frames_rendered), 1)
    return out


def main(args: argparse.Namespace) -> int:
    from skills.errors import ConfigurationError

    if args.seed < 0:
        raise ConfigurationError(f"--seed must be >= 0, got {args.seed}")
    import os

    load_start = round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None
    from sweeps import options
    from sweeps.executor import Unit, check_outcomes, run_units

    options.check(args)
    cameras = [False] if args.no_camera else [False, True]
    outcomes = run_units([Unit("with camera" if c else "tool arm only", run_once, (args.seed, c)) for c in cameras],
                         listener=options.listener(args, "bench tool-arm"), **options.execution(args))
    check_outcomes(outcomes, "bench tool-arm")
    rows = [o.value for o in outcomes]
    load = {"start": load_start, "end": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None}
    if args.json:
        print(to_json({"benchmark": "tool-arm", "seed": args.seed, "runs": rows, "load_average": load}))
        return 0
    keys = ["success", "stages_completed", "rcm_error_max_mm", "rcm_error_p99_mm", "rcm_samples", "clips", "cuts",
            "unsafe_cuts", "cut_rule_breaches", "unintended_contacts", "arm_overlap_ticks", "ik_fallbacks",
            "sim_time_s", "real_time_factor", "cpu_s_per_sim_s", "stream_ms_per_sim_s", "monitor_ms_per_sim_s",
            "stream_us_per_step", "monitor_us_per_step", "render_ms_per_frame"]
    print("tool arm: kidney-resection smoke run (hand-written tool actions of the six stages)")
    print(f"{'metric':<24s}" + "".join(f"{('with camera' if r['camera'] else 'tool arm only'):>22s}" for r in rows))
    for k in keys:
        cells = []
        for r in rows:
            v = r.get(k, "")
            if isinstance(v, dict):
                v = "/".join(str(x) for x in v.values())
            cells.append(f"{str(v):>22s}")
        print(f"{k:<24s}" + "".join(cells))
    print("goals: rcm_error_p99_mm<=0.5 " + ("met" if all(r["rcm_error_p99_mm"] <= 0.5 for r in rows) else "NOT met")
          + ", rcm_error_max_mm<=1 " + ("met" if all(r["rcm_error_max_mm"] <= 1 for r in rows) else "NOT met")
          + ", unsafe_cuts==0 " + ("met" if all(r["unsafe_cuts"] == 0 for r in rows) else "NOT met")
          + ", unintended_contacts==0 " + ("met" if all(r["unintended_contacts"] == 0 for r in rows) else "NOT met"))
    print(f"load average (1 min) at start {load['start']}, at end {load['end']} (wall-clock figures depend on it)")
    return 0 if all(r["success"] for r in rows) else 1
