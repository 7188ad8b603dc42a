"""The cheaper forms of the six-cube runs' hot paths (issue 15, stop 15) give what the plain forms gave.

Each pins a fast path against the numpy form it replaced: bit for bit where the operations are the
same (a trajectory's positions, the quaternion angle, the colour masks), to rounding where the
arithmetic moved from numpy matrices to plain floats (forward and inverse kinematics).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes.robots.kinematics import InverseKinematics, pose_from_matrix, rotation_error
from scenes.worlds.cube_stacking import CubeStackingWorld
from skills.motion.cartesian import plan_cartesian_line, quaternion_angle
from skills.motion.joint import plan_joint_motion
from skills.perception import (COLOUR_CHANNELS, HUE_TOLERANCE_DEG, MIN_DOMINANCE, MIN_SATURATION, MIN_VALUE,
                               REFERENCE_HUES, _hue_deg, colour_mask)
from skills.robot import Pose
from tests.arm_helpers import Q_START, arm, record_drive_targets  # noqa: F401  (arm: a fixture)

DOWN = np.array([1.0, 0.0, 0.0, 0.0])


def _trajectories(arm):
    joint = plan_joint_motion(Q_START, Q_START + np.array([0.4, -0.3, 0.2, 0.5, -0.6, 0.7]), arm.limits)
    here = arm.forward_kinematics(Q_START)
    line = plan_cartesian_line(arm.forward_kinematics, arm.inverse_kinematics, Q_START,
                               Pose(here.position + np.array([0.03, -0.02, -0.08]), here.orientation), arm.limits)
    return {"joint": joint, "line": line, "both": line.then(plan_joint_motion(line.final_state[0], Q_START, arm.limits))}


@pytest.mark.parametrize("kind", ["joint", "line", "both"])
def test_a_trajectorys_positions_alone_are_those_of_at(arm, kind):
    # equal bit for bit with this machine's BLAS; to rounding is what a BLAS may promise elsewhere
    traj = _trajectories(arm)[kind]
    times = np.concatenate([[-1.0, 0.0], np.linspace(0.0, traj.duration, 997), [traj.duration, traj.duration + 1.0]])
    for t in times:
        np.testing.assert_allclose(traj.position_at(float(t)), np.asarray(traj.at(float(t))[0], dtype=float),
                                   rtol=0.0, atol=1e-12)


def test_the_arm_drives_a_planned_trajectory_to_the_targets_at_gives(arm, monkeypatch):
    # the controller samples position_at; the targets are those of at()[0], clipped, and the secant
    world = arm.world
    traj = _trajectories(arm)["line"]
    sent = record_drive_targets(monkeypatch, arm)
    arm.execute(traj)
    t0, dt = world.time, world.timestep
    world.run_for(min(traj.duration, 0.3))
    moving = [s for s in sent if s[0] - t0 < traj.duration]
    assert len(moving) >= 40
    lower, upper = arm.limits.lower, arm.limits.upper
    after = None  # each step's target is the sample the step before asked for next
    for now, q, qd in moving:
        t = now - t0
        want = after if after is not None else np.minimum(np.maximum(np.asarray(traj.at(t)[0], dtype=float), lower), upper)
        after = np.minimum(np.maximum(np.asarray(traj.at(min(t + dt, traj.duration))[0], dtype=float), lower), upper)
        assert q == want.tolist()
        assert qd == ((after - want) / dt).tolist()


def test_forward_kinematics_in_floats_is_the_dh_chains_pose(arm):
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.uniform(arm.limits.lower, arm.limits.upper)
        fast, plain = arm.forward_kinematics(q), pose_from_matrix(arm.chain.tcp(q))
        np.testing.assert_allclose(fast.position, plain.position, rtol=0, atol=1e-14)
        assert quaternion_angle(fast.orientation, plain.orientation) < 1e-7


def _numpy_solve_from(ik: InverseKinematics, start, target):
    """Damped least squares as it was written on the numpy chain (the reference)."""
    s = ik.settings
    q = start.copy()
    p_t, r_t = target[:3, 3], target[:3, :3]
    ep = er = math.inf
    for iteration in range(s.max_iterations):
        tcp, jac = ik.chain.tcp_and_jacobian(q)
        e = np.concatenate([p_t - tcp[:3, 3], rotation_error(r_t, tcp[:3, :3])])
        ep, er = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        if ep < 0.05 * s.position_tolerance and er < 0.05 * s.orientation_tolerance:
            break
        if iteration >= s.give_up_after and ep > s.give_up_error:
            break
        lam2 = s.damping * min(1.0, ep + er) + 1e-9
        dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), e)
        step = float(np.max(np.abs(dq)))
        if step > s.max_step:
            dq *= s.max_step / step
        q = np.clip(q + dq, ik.limits.lower, ik.limits.upper)
    return q, ep, er


def test_inverse_kinematics_in_floats_takes_the_numpy_solvers_steps(arm):
    rng = np.random.default_rng(5)
    for k in range(40):
        goal = Pose(np.array([rng.uniform(0.15, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(0.03, 0.3)]),
                    np.array([math.cos(k / 7.0), math.sin(k / 7.0), 0.0, 0.0]))
        start = Q_START + rng.normal(0.0, 0.3, 6) * (k % 3)
        start = np.clip(start, arm.limits.lower, arm.limits.upper)
        target = goal.matrix()
        q, ep, er = arm.ik.solve_from(start, target)
        q_ref, ep_ref, er_ref = _numpy_solve_from(arm.ik, start, target)
        np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-9)
        assert (ep <= arm.ik.settings.position_tolerance) == (ep_ref <= arm.ik.settings.position_tolerance)


def test_inverse_kinematics_restarts_draw_the_same_starts_every_call(arm, monkeypatch):
    # the restarts' generator is made only once the attempt from the seed has failed; it must still be
    # seeded afresh for every target, so a call's restarts never depend on the calls before it
    ik = arm.ik
    seed = Q_START.copy()
    real_solve_from, real_random_start = ik.solve_from, ik.random_start
    drawn = []

    def solve_from(start, target):  # the attempt from the seed fails: only restarts can answer
        if np.array_equal(start, seed):
            return start, math.inf, math.inf
        return real_solve_from(start, target)

    def random_start(rng):
        q = real_random_start(rng)
        drawn.append(q.tolist())
        return q

    monkeypatch.setattr(ik, "solve_from", solve_from)
    monkeypatch.setattr(ik, "random_start", random_start)
    goal = Pose(np.array([0.25, 0.05, 0.12]), DOWN)
    first = arm.inverse_kinematics(goal, seed=seed)
    first_draws, drawn[:] = list(drawn), []
    arm.inverse_kinematics(Pose(np.array([0.2, -0.1, 0.2]), DOWN), seed=seed)  # another target between
    drawn[:] = []
    again = arm.inverse_kinematics(goal, seed=seed)
    assert first_draws and drawn == first_draws
    fresh = np.random.default_rng(ik.settings.seed)
    assert first_draws[0] == real_random_start(fresh).tolist()
    assert again.tolist() == first.tolist()
    np.testing.assert_allclose(arm.forward_kinematics(first).position, goal.position, atol=2e-5)


def _former_quaternion_angle(a, b):
    a = np.asarray(a, dtype=float) / np.sqrt(np.asarray(a, dtype=float) @ np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float) / np.sqrt(np.asarray(b, dtype=float) @ np.asarray(b, dtype=float))
    w = a[3] * b[3] + a[:3] @ b[:3]
    v = a[3] * b[:3] - b[3] * a[:3] - np.cross(a[:3], b[:3])
    return float(2.0 * math.atan2(math.sqrt(v @ v), abs(w)))


def test_the_quaternion_angle_written_out_is_the_np_cross_one_bit_for_bit():
    rng = np.random.default_rng(7)
    for k in range(2000):
        a = rng.normal(size=4)
        b = a + rng.normal(size=4) * (1e-5 if k % 2 else 1.0)
        assert quaternion_angle(a, b) == _former_quaternion_angle(a, b)


def _former_colour_mask(rgb, colour):
    img = np.asarray(rgb)[..., :3].astype(np.float32) / 255.0
    vmax, vmin = img.max(axis=2), img.min(axis=2)
    saturation = (vmax - vmin) / np.maximum(vmax, 1e-6)
    if colour in REFERENCE_HUES:
        off = np.abs((_hue_deg(img) - REFERENCE_HUES[colour] + 180.0) % 360.0 - 180.0)
        return ((off <= HUE_TOLERANCE_DEG) & (saturation >= MIN_SATURATION) & (vmax >= MIN_VALUE)
                & (vmax - vmin >= MIN_DOMINANCE))
    channel = COLOUR_CHANNELS[colour]
    others = np.delete(img, channel, axis=2).max(axis=2)
    return ((img[..., channel] >= vmax) & (saturation >= MIN_SATURATION) & (vmax >= MIN_VALUE)
            & (img[..., channel] - others >= MIN_DOMINANCE))


COLOURS = list(COLOUR_CHANNELS) + list(REFERENCE_HUES)


def test_colour_masks_on_the_robot_cameras_images_are_the_whole_image_ones():
    with CubeStackingWorld(11, cubes=6, pads=True) as scene:
        images = [scene.arm.cameras[name].capture().rgb for name in ("top", "wrist")]
    for rgb in images:
        for colour in COLOURS:
            want = _former_colour_mask(rgb, colour)
            assert np.array_equal(colour_mask(rgb, colour), want)
        assert _former_colour_mask(rgb, "red").any() or rgb is images[1]


@pytest.mark.parametrize("colour", COLOURS)
def test_colour_masks_at_the_chroma_edge_are_the_whole_image_ones(colour):
    # every pair of levels in two channels, the third at three levels: the pixels just below and
    # just above the chroma the cubes need, where leaving a pixel out too early would show
    levels = np.arange(256)
    high, low = np.meshgrid(levels, levels)
    for third in (0, 40, 128, 255):
        for a, b in ((0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1)):
            rgb = np.full((256, 256, 3), third, dtype=np.uint8)
            rgb[..., a], rgb[..., b] = high, low
            assert np.array_equal(colour_mask(rgb, colour), _former_colour_mask(rgb, colour))


def test_the_chroma_prefilter_follows_a_lowered_dominance_floor(monkeypatch):
    # the prefilter's level comes from MIN_DOMINANCE when the mask is made, not when the module
    # was imported: with a lower floor, pixels of less chroma are cube-coloured, and none is lost
    import skills.perception as perception
    monkeypatch.setattr(perception, "MIN_DOMINANCE", 0.1)
    levels = np.arange(256)
    high, low = np.meshgrid(levels, levels)
    rgb = np.full((256, 256, 3), 40, dtype=np.uint8)
    rgb[..., 0], rgb[..., 1] = high, low
    img = rgb.astype(np.float32) / 255.0
    others = img[..., 1:].max(axis=2)
    want = ((img[..., 0] >= img.max(axis=2))
            & ((img.max(axis=2) - img.min(axis=2)) / np.maximum(img.max(axis=2), 1e-6) >= MIN_SATURATION)
            & (img.max(axis=2) >= MIN_VALUE) & (img[..., 0] - others >= 0.1))
    got = perception.colour_mask(rgb, "red")
    assert np.array_equal(got, want)
    assert (got & (img[..., 0] - others < MIN_DOMINANCE)).any()  # kept only under the lower floor
