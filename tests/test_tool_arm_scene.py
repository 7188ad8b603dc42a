"""The UR3 tool arm in the abdomen (PyBullet): the RCM at every physics step, the RCM breach that stops
the arm, the scene's own check of the cut rule, a dropped clip seen and retried, the e-stop of both
arms, and unintended contacts counted."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from scenes.scenarios.kidney_resection import ToolFault, surgical_scene
from scenes.sim.tool_rig import RCM_STOP_ERROR
from skills.base import SkillStatus
from skills.laparoscopy import Clip, Cut, InsertInstrument, ToolSkill
from skills.motion.rcm import trocar_coordinates


def _run(skill, scene, limit_s=40.0, steps_per_tick=4, each_tick=None):
    skill.start()
    t0 = scene.world.time
    while True:
        scene.before_tick()
        result = skill.step()
        if result.status is not SkillStatus.RUNNING:
            return result
        if each_tick is not None:
            each_tick()
        scene.world.step(steps_per_tick)
        assert scene.world.time - t0 < limit_s, f"{skill.name} still running: {result.reason}"


def test_the_rcm_is_measured_at_every_physics_step_and_stays_within_a_millimetre():
    with surgical_scene(camera=False, instrument="clip_applier", inserted=True) as scene:
        steps0, samples0 = scene.world.steps, len(scene.tool.rcm_errors)
        result = _run(Clip(scene.tool, "renal_artery", "patient"), scene)
        assert result.status is SkillStatus.SUCCESS, result.reason
        errors = np.asarray(scene.tool.rcm_errors)[samples0:]
        assert len(errors) == scene.world.steps - steps0  # the shaft stayed in the trocar: every step measured
        assert np.percentile(errors, 99) <= 0.0005 and errors.max() <= 0.001
        report = scene.report()
        assert report["clips"]["renal_artery"] == [0.65]
        assert report["unintended_contacts"] == 0 and report["contacts"] >= 1


def test_a_shaft_pushed_off_its_trocar_stops_the_arm_and_names_the_reason():
    with surgical_scene(camera=False, instrument="clip_applier", inserted=True) as scene:
        skill = Clip(scene.tool, "ureter", "patient")
        arm = scene.tool.arm
        bumped = []

        def bump():
            if scene.world.time > scene.start_time + 0.5 and not bumped:  # knock the shoulder by 0.05 rad
                joint = arm.joint_indices[0]
                q = p.getJointState(arm.body, joint, physicsClientId=scene.world.client)[0]
                p.resetJointState(arm.body, joint, q + 0.05, 0.0, physicsClientId=scene.world.client)
                bumped.append(scene.world.time)

        result = _run(skill, scene, each_tick=bump)
        assert bumped and result.status is SkillStatus.FAILURE
        assert result.reason.startswith("RCM error") and "the arm stopped" in result.reason
        assert max(scene.tool.rcm_errors) > RCM_STOP_ERROR
        with pytest.raises(Exception, match="halted"):
            scene.tool.follow(scene.tool.state()[0])


def test_the_scene_flags_a_cut_made_without_its_clips_even_if_no_skill_checked():
    with surgical_scene(camera=False, instrument="scissors", inserted=True) as scene:
        rig = scene.tool

        class RecklessCut(ToolSkill):  # closes the scissors across the ureter without asking the rule
            name = "RecklessCut"

            def start(self):
                goal, standoff = self.across(rig.structure("ureter"), 0.5, rig.instruments()["scissors"].jaw_length)
                self.approach(goal, standoff)
                self.jaws(False)
                self.jaws(True)

        assert _run(RecklessCut(rig), scene).status is SkillStatus.SUCCESS
        report = scene.report()
        assert report["cuts"]["ureter"] == [pytest.approx(0.5, abs=0.01)]
        assert report["unsafe_cuts"] == 1 and report["cut_rule_breaches"] == 1


def test_a_dropped_clip_is_seen_and_clipped_again():
    fault = ToolFault("clip-dropped", at_s=0.0)
    with surgical_scene(camera=False, instrument="clip_applier", inserted=True, faults=[fault]) as scene:
        skill = Clip(scene.tool, "ureter", "specimen")
        result = _run(skill, scene)
        assert result.status is SkillStatus.SUCCESS and skill.attempts == 2
        assert scene.field.clips_dropped == 1 and scene.report()["clips"]["ureter"] == [0.3]
        assert fault.fired_at is not None and "next clip" in fault.outcome


def test_a_cut_is_refused_by_the_skill_before_the_scissors_move():
    with surgical_scene(camera=False, instrument="scissors", inserted=True) as scene:
        scene.field.clips["renal_vein"].clear()
        with pytest.raises(Exception, match="refusing to cut renal_vein"):
            Cut(scene.tool, "renal_vein").start()
        assert scene.report()["cuts"]["renal_vein"] == []


def test_an_emergency_stop_halts_both_arms_within_a_control_cycle_and_keeps_the_shaft_in_the_trocar():
    with surgical_scene(camera=True, instrument="forceps", inserted=False) as scene:
        skill = InsertInstrument(scene.tool, "forceps")
        skill.start()
        while scene.world.time < scene.start_time + 0.8:  # on its way in
            skill.step()
            scene.world.step(4)
        assert np.linalg.norm(scene.tool.state()[1]) > 0.01
        scene.emergency_stop()
        scene.world.step(1)
        assert skill.step().reason == "emergency stop"
        scene.world.run_for(0.5)
        _, v, _ = scene.tool.state()
        assert np.allclose(v, 0.0, atol=1e-9)
        with pytest.raises(Exception, match="halted"):
            scene.camera.follow(None)
        assert max(scene.tool.rcm_errors) <= 0.001


def test_the_tool_arm_reaches_every_clip_place_on_the_hilum():
    """Kinematics only (no physics): every clip place can be aimed at through the trocar, within the UR3's IK."""
    from scenes.robots.instruments import INSTRUMENTS
    from scenes.worlds.abdomen import HILUM
    from skills.laparoscopy import CLIP_PLACES, Structure
    from skills.motion.rcm import tool_pose
    from scenes.robots.kinematics import pose_from_matrix

    with surgical_scene(camera=False, instrument="clip_applier", inserted=True) as scene:
        rig = scene.tool
        q = rig.arm.joint_positions()
        jaw = INSTRUMENTS["clip_applier"].jaw_length
        for name, tube in HILUM.items():
            s_tube = Structure(name, tube.start, tube.end, tube.radius)
            for s in (*CLIP_PLACES["specimen"], *CLIP_PLACES["patient"]):
                p_ = s_tube.point(s)
                c = np.asarray(rig.port().point)
                d = (p_ - c) / np.linalg.norm(p_ - c)
                coords = trocar_coordinates(c, p_ + 0.5 * jaw * d, np.cross(d, s_tube.direction))
                assert rig.limits().contains(coords)
                q = rig.kinematics.solve(pose_from_matrix(tool_pose(c, coords)), q)


def test_the_smoke_program_of_the_six_stages_exports_to_xml_and_back():
    from planners.xml_io import from_xml, to_xml
    from scenes.scenarios.kidney_resection import smoke_tree

    root = smoke_tree(camera=True)
    text = to_xml(root)
    for tag in ("InsertInstrument", "GraspTissue", "RetractTissue", "Clip", "Cut", "RetractInstrument", "EndoscopeView"):
        assert f"<{tag} " in text
    back = from_xml(text)
    assert to_xml(back.root if hasattr(back, "root") else back) == text


@pytest.mark.parametrize("kwargs,match", [({"effect": "explode", "at_s": 1.0}, "unknown fault"),
                                          ({"effect": "e-stop"}, "exactly one trigger"),
                                          ({"effect": "e-stop", "on_event": "sneeze"}, "unknown tool event"),
                                          ({"effect": "clip-dropped", "at_s": -1.0}, "finite and >= 0")])
def test_a_bad_fault_is_refused_with_a_clear_message(kwargs, match):
    from skills.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match=match):
        ToolFault(**kwargs)


def test_while_the_trocar_path_rests_the_ik_is_skipped_and_its_answer_is_the_one_it_would_give():
    from skills.motion.rcm import tool_pose

    with surgical_scene(camera=False, instrument="forceps", inserted=True) as scene:
        rig = scene.tool
        calls = []
        track = rig._track
        rig._track = lambda target, q: calls.append(1) or track(target, q)
        scene.world.step(120)  # one second at the ready pose
        assert len(calls) < 5  # the first answers settle, then nothing is solved
        coords = rig.state()[0]
        q = rig._q.copy()
        assert np.array_equal(track(tool_pose(rig.trocar, coords), q), q)  # what the IK would answer
        assert np.asarray(rig.rcm_errors)[-100:].max() <= 0.001  # still measured at every step
        assert len(rig.rcm_errors) >= 120


def test_the_ur3_per_step_solve_is_numpys_solve_bit_for_bit():
    """The Newton step's solve goes to LAPACK's dgesv directly: on the UR3's own Jacobians (as
    ScalarChain gives them, a transposed array) and on random systems, with right-hand sides of
    the step's micrometre scale and larger, the very floats np.linalg.solve gives; a singular
    Jacobian still raises numpy's LinAlgError."""
    from scenes.robots.dh import ScalarChain
    from scenes.robots.instruments import ur3_instrument_model
    from scenes.sim.tool_rig import TOOL_ARM_BASE_POSE, solve_square

    chain = ScalarChain(ur3_instrument_model().chain(TOOL_ARM_BASE_POSE.matrix()))
    rng = np.random.default_rng(14)
    for _ in range(3000):
        axes, _, pos = chain.frames(rng.uniform(-3.0, 3.0, size=6).tolist())
        jac = chain.jacobian(axes, pos)
        e = (rng.normal(size=6) * 10 ** rng.uniform(-9, -1)).tolist()
        assert np.array_equal(solve_square(jac, e), np.linalg.solve(jac, e))
        a = rng.normal(size=(6, 6))
        assert np.array_equal(solve_square(a, e), np.linalg.solve(a, e))
    singular = np.ones((6, 6))
    with pytest.raises(ValueError, match="6 x 6"):
        solve_square(np.eye(5), [1.0] * 5)
    with pytest.raises(np.linalg.LinAlgError):
        solve_square(singular, [1.0] * 6)
