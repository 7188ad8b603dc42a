"""One sweep entry per registered scenario: the unit a seed runs, its task options and its clocks.

A unit runs one seed of a scenario start to finish through :mod:`scenes.runner` (or the
scenario's own ``run``) and returns a JSON-ready dict that starts with ``seed`` and ``success``
and then holds the scenario's own result keys, the same ones ``therblig run SCENARIO --json``
prints.  Every unit builds its own PyBullet world (one physics client, DIRECT mode, no GUI)
and closes it before it returns, so units share nothing and run in any process.

``timing_keys`` are the keys read off the wall clock (wall time, real-time factor, per-frame
costs); they vary between runs of the same seed.  Everything else is a function of the seed
and the task options, and is identical whatever process or worker count ran the unit.

Task options (``--task KEY=VALUE`` of ``therblig sweep``) are parsed and checked here before
any unit starts.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from common.checks import nonnegative_float, positive_float
from sweeps.executor import SweepError


@dataclass(frozen=True)
class TaskOption:
    """``--task NAME=VALUE``: how the text is read, its default and what it means."""

    name: str
    parse: Callable[[str], Any]
    default: Any
    help: str


@dataclass(frozen=True)
class ScenarioSweep:
    """What a sweep needs of a scenario: the unit function, its task options and its wall-clock keys."""

    name: str
    unit: Callable[..., dict]
    options: tuple[TaskOption, ...]
    timing_keys: frozenset[str]
    check: Callable[[dict, Sequence[int]], None] | None = None
    max_seed: int | None = None
    summary_keys: tuple[str, ...] = field(default_factory=tuple)   # numeric keys whose distribution is reported

    def parse_task(self, items: Sequence[str]) -> dict:
        """``["order=blue,red", "timeout=60"]`` → the unit's keyword arguments (defaults filled in)."""
        known = {o.name: o for o in self.options}
        task = {o.name: o.default for o in self.options}
        given: set[str] = set()
        for item in items or []:
            name, sep, text = str(item).partition("=")
            name = name.strip()
            if not sep or name not in known:
                choices = ", ".join(f"{o.name}=…" for o in self.options) or "none"
                raise SweepError(f"--task wants KEY=VALUE with KEY one of the {self.name} options "
                                 f"({choices}), got {item!r}")
            if name in given:
                raise SweepError(f"--task gives {name} twice")
            given.add(name)
            try:
                task[name] = known[name].parse(text.strip())
            except (argparse.ArgumentTypeError, ValueError) as exc:
                raise SweepError(f"--task {name}: {exc}") from None
        return {k.replace("-", "_"): v for k, v in task.items()}

    def check_request(self, task: dict, seeds: Sequence[int]) -> None:
        if self.max_seed is not None and seeds and max(seeds) > self.max_seed:
            raise SweepError(f"{self.name} seeds lie in [0, {self.max_seed}], got {max(seeds)}")
        if self.check is not None:
            self.check(task, seeds)


# -- cube stacking -------------------------------------------------------------------------------
def _order(text: str) -> tuple[str, ...]:
    from scenes.scenarios.cube_stacking import parse_order
    from scenes.worlds.cube_stacking import COLOURS

    return tuple(parse_order(text, list(COLOURS)))


def cube_stacking_unit(seed: int, order: Sequence[str] = ("green", "red", "blue"), timeout: float = 240.0) -> dict:
    """One cube-stacking run of ``seed`` (the cube placement): the command's JSON and the CPU time."""
    from scenes.runner import run_scenario
    from scenes.scenarios.cube_stacking import CubeStacking

    run = run_scenario(CubeStacking(list(order), seed=int(seed), timeout=float(timeout)))
    result = run.result.to_json()
    out = {"seed": int(seed), "success": bool(result.pop("success"))}
    out.update(result)
    out["cpu_time_s"] = round(run.episode.cpu_time_s, 4)
    return out


# -- teleoperation -------------------------------------------------------------------------------
def _user(text: str) -> int:
    from gestures.imu.pretrained import USERS

    user = int(text)
    if user not in USERS:
        raise ValueError(f"the user must be one of {', '.join(map(str, USERS))} (the recogniser's users), got {text}")
    return user


def _safety(text: str) -> float:
    value = nonnegative_float(text)
    if not 0.05 <= value <= 2.0:
        raise ValueError(f"the safety distance must lie in [0.05, 2] m, got {text}")
    return value


def teleop_unit(seed: int, user: int = 2, safety_distance: float = 0.30) -> dict:
    """One unseen teleoperation session (``seed``) of ``user``; success is a run without collision."""
    from scenes.scenarios.teleop import run

    result = run(int(user), int(seed), float(safety_distance))
    out = {"seed": int(seed), "success": result["collisions"] == 0,
           "failure_reason": f"{result['collisions']} collision(s) with the arena's walls" if result["collisions"] else ""}
    out.update((k, v) for k, v in result.items() if k != "seed")
    return out


# -- endoscope -----------------------------------------------------------------------------------
def _choice(names: Callable[[], Sequence[str]], what: str) -> Callable[[str], str]:
    def parse(text: str) -> str:
        if text not in names():
            raise ValueError(f"unknown {what} {text!r}: choose one of {', '.join(names())}")
        return text
    return parse


def _targets() -> Sequence[str]:
    from skills.endoscope import TARGETS

    return TARGETS


def _views() -> Sequence[str]:
    from scenes.worlds.abdomen import VIEW_PRESETS

    return list(VIEW_PRESETS)


def _modes() -> Sequence[str]:
    from scenes.scenarios.endoscope_follow import MODES

    return MODES


def _check_endoscope(task: dict, seeds: Sequence[int]) -> None:
    from scenes.scenarios.endoscope_follow import check_request

    for seed in seeds[:1] or [0]:
        check_request(seed, task["target"], task["duration"], task["view"], task["mode"])


def endoscope_unit(seed: int, target: str = "tool", duration: float = 30.0, view: str = "overview",
                   mode: str = "follow") -> dict:
    """One endoscope-follow run with the scripted surgeon of ``seed``: the command's JSON."""
    from scenes.scenarios.endoscope_follow import run

    summary = run(int(seed), target, float(duration), view, mode).summary
    out = {"seed": int(seed), "success": bool(summary["success"])}
    out.update((k, v) for k, v in summary.items() if k not in ("seed", "success"))
    out["failure_reason"] = out.get("failure_reason") or ""
    return out


# -- skeleton teleoperation and the robot hand ------------------------------------------------------
def _population(size: Callable[[], int], what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        user = int(text)
        if not 0 <= user < size():
            raise ValueError(f"the user must be one of 0-{size() - 1} ({what}), got {text}")
        return user
    return parse


def _skeleton_users() -> int:
    from scenes.scenarios.teleop import SKELETON_USERS

    return SKELETON_USERS


def _leap_users() -> int:
    from scenes.scenarios.robot_hand import LEAP_USERS

    return LEAP_USERS


def skeleton_teleop_unit(seed: int, user: int = 0, safety_distance: float = 0.30) -> dict:
    """One skeleton-driven teleoperation session (``seed``) of held-out ``user``; success: no collision."""
    from scenes.scenarios.teleop import run_skeleton

    result = run_skeleton(int(user), int(seed), float(safety_distance))
    out = {"seed": int(seed), "success": result["collisions"] == 0,
           "failure_reason": f"{result['collisions']} collision(s) with the arena's walls" if result["collisions"] else ""}
    out.update((k, v) for k, v in result.items() if k != "seed")
    return out


def robot_hand_unit(seed: int, user: int = 0) -> dict:
    """One signing session (``seed``) of held-out ``user`` shown by the robot hand: the command's JSON."""
    from scenes.scenarios.robot_hand import run

    result = run(int(user), int(seed))
    out = {"seed": int(seed), "success": bool(result["success"])}
    out.update((k, v) for k, v in result.items() if k not in ("seed", "success"))
    out["failure_reason"] = out.get("failure_reason") or ""
    return out


# -- the kidney resection --------------------------------------------------------------------------
def _surgeon(text: str) -> int:
    from planners.surgeon import MAX_SURGEON

    number = int(text)
    if not 1 <= number <= MAX_SURGEON:
        raise ValueError(f"the surgeon must be one of 1-{MAX_SURGEON}, got {text}")
    return number


def _stages(text: str) -> int:
    number = int(text)
    if not 1 <= number <= 6:
        raise ValueError(f"stages must be 1 to 6 (the protocol's first N stages), got {text}")
    return number


def kidney_resection_unit(seed: int, surgeon: int = 1, stages: int = 6) -> dict:
    """One kidney resection (procedure session ``seed``) of ``surgeon``: the command's JSON."""
    from scenes.runner import run_scenario
    from scenes.scenarios.kidney_resection import KidneyResection

    result = run_scenario(KidneyResection(int(surgeon), int(seed), stages=int(stages))).result
    out = {"seed": int(seed), "success": bool(result["success"])}
    out.update((k, v) for k, v in result.items() if k not in ("seed", "success"))
    out["failure_reason"] = out.get("failure_reason") or ""
    return out


SWEEPS: dict[str, ScenarioSweep] = {
    "cube-stacking": ScenarioSweep(
        name="cube-stacking", unit=cube_stacking_unit,
        options=(TaskOption("order", _order, ("green", "red", "blue"), "bottom-to-top colours, e.g. blue,red"),
                 TaskOption("timeout", positive_float, 240.0, "seconds of simulation before a run is abandoned")),
        timing_keys=frozenset({"wall_time_s", "real_time_factor", "cpu_time_s"}),
        summary_keys=("sim_time_s", "wall_time_s", "max_alignment_error_m")),
    "teleop": ScenarioSweep(
        name="teleop", unit=teleop_unit,
        options=(TaskOption("user", _user, 2, "simulated user 0, 1 or 2"),
                 TaskOption("safety-distance", _safety, 0.30, "free space in metres the wall guard keeps")),
        timing_keys=frozenset({"wall_time_s", "real_time_factor", "latency_ms_median"}),
        summary_keys=("accuracy", "false_alarms", "sim_time_s", "wall_time_s", "latency_ms_median")),
    "endoscope-follow": ScenarioSweep(
        name="endoscope-follow", unit=endoscope_unit,
        options=(TaskOption("target", _choice(_targets, "target"), "tool", "tool (the instrument's tip) or hand"),
                 TaskOption("duration", positive_float, 30.0, "seconds the surgeon works, 1..600"),
                 TaskOption("view", _choice(_views, "view"), "overview", "the view shown first"),
                 TaskOption("mode", _choice(_modes, "mode"), "follow", "follow, fixed or no-dead-zone")),
        timing_keys=frozenset({"wall_time_s", "real_time_factor", "cpu_s_per_sim_s", "render_ms_per_frame"}),
        check=_check_endoscope, max_seed=1_000_000,
        summary_keys=("in_view_share", "centring_error_median", "camera_moving_share", "sim_time_s", "wall_time_s")),
    "skeleton-teleop": ScenarioSweep(
        name="skeleton-teleop", unit=skeleton_teleop_unit,
        options=(TaskOption("user", _population(_skeleton_users, "the simulated skeleton users"), 0,
                            "held-out simulated user; the recogniser trains on the others"),
                 TaskOption("safety-distance", _safety, 0.30, "free space in metres the wall guard keeps")),
        timing_keys=frozenset({"wall_time_s", "real_time_factor", "latency_ms_median"}),
        summary_keys=("accuracy", "false_alarms", "sim_time_s", "wall_time_s", "latency_ms_median")),
    "robot-hand": ScenarioSweep(
        name="robot-hand", unit=robot_hand_unit,
        options=(TaskOption("user", _population(_leap_users, "the simulated Leap users"), 0,
                            "held-out simulated user; the recognisers train on the others"),),
        timing_keys=frozenset({"wall_time_s", "real_time_factor", "mean_latency_ms"}),
        summary_keys=("accuracy", "mean_latency_ms", "sim_time_s", "wall_time_s")),
    "kidney-resection": ScenarioSweep(
        name="kidney-resection", unit=kidney_resection_unit,
        options=(TaskOption("surgeon", _surgeon, 1, "the simulated surgeon (their own gesture library), 1-10000"),
                 TaskOption("stages", _stages, 6, "run only the protocol's first N stages (a shortened procedure)")),
        timing_keys=frozenset({"wall_time_s", "real_time_factor", "train_s", "cpu_time_s", "real_time_factor_cpu"}),
        summary_keys=("stages_completed", "bad_results", "records_unanswered", "corrections", "wrong_actions",
                      "rcm_error_max_mm", "arm_overlap_ticks", "in_view_share", "sim_time_s", "wall_time_s")),
}


def parse_seed_range(text: str, limit: int = 100_000) -> list[int]:
    """``"0:200"`` → 0..199, ``"3,5,9"`` → those, ``"0:4,10"`` → 0..3 and 10 (order kept, no repeats)."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if ":" in part:
                a, b = part.split(":", 1)
                lo, hi = int(a), int(b)
                if hi <= lo:
                    raise SweepError(f"--seeds {part!r}: a range A:B needs B > A (B is excluded)")
                if hi - lo > limit:
                    raise SweepError(f"--seeds {part!r} has {hi - lo} seeds; at most {limit} in one sweep")
                seeds.extend(range(lo, hi))
            else:
                seeds.append(int(part))
        except ValueError:
            raise SweepError(f"--seeds wants A:B (A included, B excluded) or comma-separated whole numbers, "
                             f"got {text!r}") from None
    if not seeds:
        raise SweepError(f"--seeds names no seed: {text!r} (e.g. 0:200 or 1,2,3)")
    if any(s < 0 for s in seeds):
        raise SweepError(f"--seeds must be 0 or more, got {min(seeds)}")
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"--seeds names a seed twice: {text!r}")
    if len(seeds) > limit:
        raise SweepError(f"--seeds names {len(seeds)} seeds; at most {limit} in one sweep")
    return seeds
