"""The motion benchmark's accounting: what it logs, how it counts, what its JSON object holds."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from benchmarks import motion as bench
from common.files import to_json
from skills.errors import MotionError
from skills.motion.cartesian import plan_cartesian_line
from skills.motion.joint import plan_joint_motion
from tests.arm_helpers import Q_START, arm  # noqa: F401  (arm: a fixture)

Q_GOAL = np.array([-0.20, -1.30, -1.60, 1.00, -1.20, 1.40])


def run_until_idle(arm, extra_steps: int = 5) -> None:
    while arm.is_executing():
        arm.world.step()
    arm.world.step(extra_steps)


def test_a_trajectory_run_to_completion_ends_within_one_physics_step_of_its_duration(arm):
    traj = plan_joint_motion(Q_START, Q_GOAL, arm.limits)
    arm.world.step(3)
    with bench.MotionLog(arm) as log:
        started = arm.world.time
        arm.execute(traj)
        run_until_idle(arm)
    (entry,) = log.entries
    assert entry.kind == "execute" and entry.completed and entry.start == started
    dt = arm.world.timestep
    assert 0.0 <= entry.executed_time - traj.duration < dt
    acc = bench.motion_accounting(log.entries, dt)
    assert acc["trajectories_completed"] == 1 and acc["trajectories_preempted"] == 0 and acc["stops"] == 0
    assert acc["optimal_motion_s"] == pytest.approx(traj.optimal_duration)
    assert 1.0 <= acc["executed_over_optimal"] < 1.0 + dt / traj.duration


def test_a_stopped_trajectory_is_counted_as_preempted_and_the_stop_separately(arm):
    traj = plan_joint_motion(Q_START, Q_GOAL, arm.limits)
    with bench.MotionLog(arm) as log:
        arm.execute(traj)
        arm.world.step(int(0.5 * traj.duration / arm.world.timestep))
        arm.stop()
        run_until_idle(arm)
    first, stop = log.entries
    assert first.preempted and not first.completed
    assert first.executed_time == pytest.approx(0.5 * traj.duration, abs=arm.world.timestep)
    assert stop.kind == "stop" and stop.completed and stop.executed_time > 0
    acc = bench.motion_accounting(log.entries, arm.world.timestep)
    assert (acc["trajectories_completed"], acc["trajectories_preempted"], acc["stops"]) == (0, 1, 1)
    assert math.isnan(acc["executed_over_optimal"])  # nothing completed: no ratio to report


def test_a_new_command_preempts_the_running_one(arm):
    with bench.MotionLog(arm) as log:
        arm.execute(plan_joint_motion(Q_START, Q_GOAL, arm.limits))
        arm.world.step(60)
        second = plan_joint_motion(arm.joint_positions(), Q_START, arm.limits)
        arm.execute(second)
        run_until_idle(arm)
    first, last = log.entries
    assert first.preempted and first.executed_time == pytest.approx(60 * arm.world.timestep)
    assert last.completed and 0.0 <= last.executed_time - second.duration < arm.world.timestep


def test_a_refused_command_is_not_logged_and_closing_restores_the_arm(arm):
    log = bench.MotionLog(arm)
    far = plan_joint_motion(Q_GOAL, Q_START, arm.limits)  # starts far from where the arm is
    with pytest.raises(MotionError):
        arm.execute(far)
    log.close()
    assert log.entries == []
    assert "execute" not in vars(arm) and "stop" not in vars(arm)  # the log never patches the arm
    arm.execute(plan_joint_motion(Q_START, Q_GOAL, arm.limits))
    run_until_idle(arm)
    assert log.entries == []  # a closed log sees nothing more


def test_the_quintic_baseline_is_the_closed_form_stretch_of_each_segment(arm):
    moves = [(Q_START, Q_GOAL), (Q_GOAL, Q_START + 0.3)]
    entries = []
    for k, (a, b) in enumerate(moves):
        traj = plan_joint_motion(a, b, arm.limits)
        entries.append(bench.Execution("execute", float(k), traj, end=k + traj.duration))
    entries.append(bench.Execution("stop", 5.0, None, end=5.2))  # stops are not part of the baseline
    base = bench.quintic_baseline(entries, arm.limits)
    vmax, amax = arm.limits.max_velocity, arm.limits.max_acceleration
    expected = []
    for a, b in moves:
        d = np.abs(b - a)
        expected.append(max(np.max(1.875 * d / vmax), np.max(np.sqrt(10 / math.sqrt(3) * d / amax))))
    ruckig_total = sum(e.trajectory.duration for e in entries[:2])
    assert base["quintic_all_s"] == pytest.approx(sum(expected))
    assert base["baseline_over_ruckig_all"] == pytest.approx(sum(expected) / ruckig_total)
    assert base["baseline_over_ruckig_joint"] == pytest.approx(base["baseline_over_ruckig_all"])
    assert math.isnan(base["baseline_over_ruckig_line"])
    # ruckig honours its jerk limit; the quintic's peak is 60 |Δ| / T³ at its ends
    assert base["ruckig_peak_jerk_over_limit"] <= 1.0 + 1e-6
    peak_quintic = max(float(np.max(60 * np.abs(b - a))) / T**3 for (a, b), T in zip(moves, expected))
    assert base["quintic_peak_jerk"] == pytest.approx(peak_quintic, rel=1e-6)


def test_a_straight_line_counts_as_a_line_in_the_baseline(arm):
    start = arm.forward_kinematics(Q_START)
    goal = type(start)(start.position + np.array([0.0, 0.0, -0.05]), start.orientation)
    line = plan_cartesian_line(arm.forward_kinematics, arm.inverse_kinematics, Q_START, goal, arm.limits)
    entry = bench.Execution("execute", 0.0, line, end=line.duration)
    assert entry.motion_kind == "line"
    base = bench.quintic_baseline([entry], arm.limits, with_jerk=False)
    assert base["ruckig_line_s"] == pytest.approx(line.optimal_duration) and base["ruckig_joint_s"] == 0


def test_the_limit_check_reports_the_worst_speed_ratio_and_position_excess(arm):
    limits = arm.limits
    q = np.tile(Q_START, (4, 1))
    qd = np.zeros((4, 6))
    qd[2, 1] = -0.5 * limits.max_velocity[1]
    q[3, 4] = limits.upper[4] + 0.01
    out = bench.limit_check(np.arange(4) * 0.004, q, qd, limits)
    assert out["max_velocity_over_limit"] == pytest.approx(0.5) and out["max_velocity_joint"] == 2
    assert out["max_position_excess_rad"] == pytest.approx(0.01) and out["max_position_excess_joint"] == 5
    assert out["velocity_limit_held"] and not out["position_limit_held"]
    qd[1, 0] = limits.max_velocity[0] + 1e-3  # a speed visibly above its limit is reported
    assert not bench.limit_check(np.arange(4) * 0.004, q, qd, limits)["velocity_limit_held"]


def test_the_json_object_has_the_headline_keys_and_is_strict_json(arm):
    recorder = arm.record()
    with bench.MotionLog(arm) as log:
        arm.execute(plan_joint_motion(Q_START, Q_GOAL, arm.limits))
        run_until_idle(arm)
    recorder.stop()
    outcome = {"order": ["red", "blue"], "seed": 0, "success": True, "observed_order": ["red", "blue"],
               "failure_reason": "", "sim_time_s": arm.world.time, "wall_time_s": 1.0,
               "real_time_factor": arm.world.time}
    run = bench.run_figures(outcome, log.entries, (recorder.times, recorder.positions, recorder.velocities),
                            arm.limits, arm.world.timestep)
    summary = json.loads(to_json(bench.summarise([run])))
    for key in ("real_time_factor", "executed_over_optimal", "baseline_over_ruckig", "ruckig_peak_jerk",
                "quintic_peak_jerk", "max_velocity_over_limit", "max_position_excess_rad", "per_run"):
        assert key in summary
    assert summary["baseline_over_ruckig_straight_lines"] is None  # no line in this run: no ratio
    assert summary["limits_held_every_step"] and summary["ruckig_jerk_within_limit"]
    assert summary["max_tracking_error_rad"] < 0.01


def test_bench_motion_json_prints_exactly_one_object_for_a_short_real_run(capsys):
    args = argparse.Namespace(seeds="3", orders=["red,blue"], timeout=120.0, json=True, out=None)
    assert bench.main(args) == 0
    out = capsys.readouterr().out
    summary = json.loads(out)  # one object, nothing else on stdout
    (run,) = summary["per_run"]
    assert run["success"] and summary["trajectories_completed"] >= 6  # TE, G down/up, TL, R down/up
    # every completed trajectory ends on the first physics step at or after its duration
    slack = run["trajectories_completed"] * run["physics_step_s"] / summary["optimal_motion_s"]
    assert 1.0 <= summary["executed_over_optimal"] <= 1.0 + slack
    assert summary["limits_held_every_step"] and summary["max_position_excess_rad"] <= 0.0
