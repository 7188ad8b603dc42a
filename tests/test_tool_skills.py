"""The laparoscopic tool skills and behaviours on a fake tool arm: trocar coordinates, the clip places,
the cut rule enforced before the scissors close, clip retries, tool changes and their blackboard event,
and the XML vocabulary."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.laparoscopy import GRASPED_KEY, INSERTED_EVENT_KEY, INSTRUMENT_KEY, TOOL_BEHAVIOURS, clips_key
from behaviours.registry import REGISTRY
from scenes.robots.instruments import CLIP_TOLERANCES, INSTRUMENTS
from scenes.worlds.surgical_field import jaw_capture, segment_distance, segment_distances
from skills.base import SkillStatus
from skills.errors import ConfigurationError
from skills.laparoscopy import (Clip, Cut, GraspTissue, InsertInstrument, RetractInstrument, RetractTissue, Structure,
                                ToolRig, clip_position, cut_permitted, cut_position)
from skills.motion.rcm import axis_distance, tool_pose, trocar_coordinates
from therblig.testing.laparoscopy import FakeToolRig


def _run(skill, rig, limit_s=60.0, dt=0.02):
    skill.start()
    t0 = rig.time()
    while True:
        result = skill.step()
        if result.status is not SkillStatus.RUNNING:
            return result
        rig.advance(dt)
        assert rig.time() - t0 < limit_s, f"{skill.name} still running: {result.reason}"


# -- trocar coordinates -----------------------------------------------------------------------------
@pytest.mark.parametrize("coords", [(0.0, 0.0, 0.1, 0.0), (0.4, -0.3, 0.2, 1.0), (-0.8, 0.7, -0.03, -2.5)])
def test_every_trocar_pose_puts_the_shaft_through_the_trocar_point(coords):
    trocar = np.array([0.1, -0.04, 0.215])
    pose = tool_pose(trocar, coords)
    assert axis_distance(trocar, pose[:3, 3], pose[:3, 2]) < 1e-12
    assert np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3))
    back = trocar_coordinates(trocar, pose[:3, 3], pose[:3, 0])
    assert np.allclose(back, coords) or coords[2] < 0  # a tip above the trocar has the reversed direction


def test_zero_trocar_coordinates_point_straight_down():
    pose = tool_pose((0, 0, 0.2), (0, 0, 0.05, 0))
    assert np.allclose(pose[:3, 2], [0, 0, -1]) and np.allclose(pose[:3, 3], [0, 0, 0.15])


# -- the rule and the places --------------------------------------------------------------------------
def test_a_cut_needs_two_clips_on_the_patients_side_and_one_on_the_specimens():
    assert cut_permitted([0.3, 0.65, 0.78], 0.475)[0]
    ok, why = cut_permitted([0.3, 0.65], 0.475)
    assert not ok and "1 clip on the patient's side" in why
    assert not cut_permitted([0.65, 0.78], 0.5)[0]
    assert cut_position([0.3, 0.65, 0.78]) == pytest.approx(0.475)
    assert cut_position([0.5]) is None


def test_clip_places_fill_each_side_in_order_and_refuse_nonsense():
    assert clip_position("patient", []) == 0.65
    assert clip_position("patient", [0.65]) == 0.78
    assert clip_position("specimen", [0.65, 0.78]) == 0.30
    assert clip_position("0.4", []) == 0.4
    with pytest.raises(ConfigurationError, match="fraction"):
        clip_position("1.5", [])
    with pytest.raises(ConfigurationError, match="patient"):
        clip_position("middle", [])
    with pytest.raises(ConfigurationError, match="no free clip place"):
        clip_position("specimen", [0.30, 0.18])


# -- the jaws' geometry (the scene's judgement) ---------------------------------------------------------
VESSEL = Structure("v", (-0.05, 0.0, 0.03), (0.05, 0.0, 0.03), 0.003)
JAWS = INSTRUMENTS["clip_applier"]


def _down_across(tip_x=0.0, depth_into=0.007, tilt_deg=0.0):
    """Jaws pointing straight down, opening along x rotated by tilt about z; tip below the vessel's axis."""
    t = math.radians(tilt_deg)
    rot = np.array([[math.cos(t), -math.sin(t), 0.0], [math.sin(t), math.cos(t), 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1, -1, -1])
    # the vessel runs along x: closing across it means opening along y, so turn the frame by 90°
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) @ rot
    tip = np.array([tip_x, 0.0, 0.03 - depth_into])
    return rot, tip


def test_a_clip_holds_on_a_vessel_across_the_middle_of_the_jaws():
    rot, tip = _down_across()
    inside, s, why = jaw_capture(rot, tip, JAWS, VESSEL, CLIP_TOLERANCES.min_alignment, CLIP_TOLERANCES.margin)
    assert inside and s == pytest.approx(0.5) and why == ""


@pytest.mark.parametrize("kwargs,reason", [({"tilt_deg": 40.0}, "tilted"), ({"depth_into": 0.001}, "hinge and tip"),
                                           ({"depth_into": 0.0135}, "hinge and tip")])
def test_a_clip_does_not_hold_on_a_tilted_or_half_caught_vessel(kwargs, reason):
    rot, tip = _down_across(**kwargs)
    inside, _, why = jaw_capture(rot, tip, JAWS, VESSEL, CLIP_TOLERANCES.min_alignment, CLIP_TOLERANCES.margin)
    assert not inside and reason in why


def test_segment_distances_match_simple_cases():
    d = segment_distances(np.array([0.0, 0, 1]), np.array([0.0, 0, 2]), np.array([[1.0, 0, 0], [-1.0, 0, 5]]),
                          np.array([[1.0, 0, 3], [1.0, 0, 5]]))
    assert d == pytest.approx([1.0, 3.0])


def test_the_per_step_distance_in_floats_is_the_vectorised_one():
    """segment_distance (the tissue judge's per-step test) answers as segment_distances, also for
    parallel segments, crossing ones and a point-like obstacle."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    b[0] = a[0]                                   # a point
    b[1] = a[1] + np.array([0.0, 0.0, 1.0])       # parallel to the shaft below
    p0, p1 = np.array([0.1, 0.2, 0.0]), np.array([0.1, 0.2, 2.0])
    d2 = b - a
    expected = segment_distances(p0, p1, a, b)
    got = [segment_distance(tuple(p0), tuple(p1), tuple(a[i]), tuple(d2[i]), float(d2[i] @ d2[i]))
           for i in range(len(a))]
    assert np.max(np.abs(np.array(got) - expected)) < 1e-12


# -- the skills on a fake arm ------------------------------------------------------------------------------
def test_the_fake_is_a_tool_rig():
    assert isinstance(FakeToolRig(), ToolRig)


def test_clip_puts_a_clip_where_it_was_asked_and_a_failed_clip_is_retried():
    rig = FakeToolRig(clip_holds=[False, True])
    skill = Clip(rig, "vessel", "patient")
    result = _run(skill, rig)
    assert result.status is SkillStatus.SUCCESS, result.reason
    assert skill.attempts == 2 and len(rig.closings) == 2
    assert rig.clips("vessel") == (pytest.approx(0.65, abs=1e-3),)


def test_clip_gives_up_after_its_attempts_with_the_reason():
    rig = FakeToolRig(clip_holds=[False, False, False])
    result = _run(Clip(rig, "vessel", "specimen"), rig)
    assert result.status is SkillStatus.FAILURE and "after 3 attempts" in result.reason


def test_cut_refuses_without_enough_clips_and_never_closes_the_scissors():
    rig = FakeToolRig(instrument="scissors")
    rig.put_clips("vessel", [0.3, 0.65])
    skill = Cut(rig, "vessel")
    with pytest.raises(ConfigurationError, match="1 clip on the patient's side"):
        skill.start()
    assert rig.closings == [] and rig.cuts("vessel") == ()


def test_cut_checks_again_before_the_blades_close():
    rig = FakeToolRig(instrument="scissors")
    rig.put_clips("vessel", [0.3, 0.65, 0.78])
    skill = Cut(rig, "vessel")
    skill.start()
    dropped = False
    while True:
        result = skill.step()
        if result.status is not SkillStatus.RUNNING:
            break
        if not dropped and rig.state()[0][2] > 0.17:  # on its way in: a clip comes off
            rig.remove_clip("vessel")
            dropped = True
        rig.advance(0.02)
    assert dropped and result.status is SkillStatus.FAILURE and "refusing to cut" in result.reason
    assert rig.closings == [] and rig.cuts("vessel") == ()


def test_cut_between_the_clips():
    rig = FakeToolRig(instrument="scissors")
    rig.put_clips("vessel", [0.3, 0.65, 0.78])
    result = _run(Cut(rig, "vessel"), rig)
    assert result.status is SkillStatus.SUCCESS and rig.cuts("vessel") == (pytest.approx(0.475, abs=1e-3),)


def test_the_wrong_instrument_or_a_retracted_one_is_a_clear_error():
    with pytest.raises(ConfigurationError, match="needs the scissors, but the clip_applier is mounted"):
        Cut(FakeToolRig(), "vessel").start()
    with pytest.raises(ConfigurationError, match="not inserted"):
        Clip(FakeToolRig(inserted=False), "vessel").start()
    with pytest.raises(ConfigurationError, match="unknown structure"):
        Clip(FakeToolRig(), "aorta").start()
    with pytest.raises(ConfigurationError, match="unknown instrument"):
        InsertInstrument(FakeToolRig(), "stapler")


def test_a_tool_change_retracts_exchanges_outside_and_inserts_the_next():
    rig = FakeToolRig(instrument="forceps")
    depths = []
    skill = InsertInstrument(rig, "scissors")
    skill.start()
    while (result := skill.step()).status is SkillStatus.RUNNING:
        depths.append((rig.state()[0][2], rig.instrument()))
        rig.advance(0.02)
    assert result.status is SkillStatus.SUCCESS and rig.instrument() == "scissors"
    # nothing was exchanged inside the abdomen: with no instrument mounted the tip was out of the trocar
    assert all(d <= rig.port().retracted_depth + 1e-6 for d, name in depths if name is None)
    assert min(d for d, _ in depths) == pytest.approx(rig.port().retracted_depth)
    assert rig.state()[0] == pytest.approx(rig.port().ready)


def test_grasp_and_retract_tissue_with_the_forceps():
    rig = FakeToolRig(instrument="forceps")
    assert _run(GraspTissue(rig, "kidney"), rig).status is SkillStatus.SUCCESS
    depth = rig.state()[0][2]
    result = _run(RetractTissue(rig), rig)
    assert result.status is SkillStatus.SUCCESS and rig.grasped() == "kidney"
    assert rig.state()[0][2] == pytest.approx(depth - 0.015)
    assert _run(RetractInstrument(rig), rig).status is SkillStatus.SUCCESS
    assert rig.grasped() is None and rig.state()[0][2] == pytest.approx(rig.port().retracted_depth)


def test_a_grasp_that_does_not_take_fails_with_the_reason():
    rig = FakeToolRig(instrument="forceps", grasp_takes=False)
    result = _run(GraspTissue(rig, "kidney"), rig)
    assert result.status is SkillStatus.FAILURE and "closed on nothing" in result.reason


def test_a_halted_arm_fails_the_running_skill_with_its_reason():
    rig = FakeToolRig()
    skill = Clip(rig, "vessel")
    skill.start()
    skill.step()
    rig.halted = "emergency stop"
    assert skill.step().reason == "emergency stop"


# -- behaviours, the blackboard and XML --------------------------------------------------------------------
@pytest.fixture(autouse=True)
def _fresh_blackboard():
    py_trees.blackboard.Blackboard.clear()  # before the nodes are made: their constant ports live there
    yield
    py_trees.blackboard.Blackboard.clear()


def _tree(root, rig):
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(tool=rig)
    return tree


def _tick_until_done(tree, rig, limit=5000):
    for _ in range(limit):
        tree.tick()
        if tree.root.status in (Status.SUCCESS, Status.FAILURE):
            return tree.root.status
        rig.advance(1 / 30)
    raise AssertionError("the tree never finished")


def test_the_tool_behaviours_are_registered_with_the_protocols_tags():
    for tag, ports in {"InsertInstrument": {"instrument"}, "RetractInstrument": set(), "GraspTissue": {"target"},
                       "RetractTissue": set(), "Clip": {"vessel", "position"}, "Cut": {"vessel"},
                       "EndoscopeFollow": {"target", "dead_zone", "detection"}, "EndoscopeView": {"preset"}}.items():
        assert {p.name for p in REGISTRY.get(tag).ports} == ports
    assert set(TOOL_BEHAVIOURS) == {"InsertInstrument", "RetractInstrument", "GraspTissue", "RetractTissue", "Clip", "Cut"}


def test_an_insertion_is_an_event_on_the_blackboard():
    rig = FakeToolRig(instrument="forceps", inserted=False)
    root = py_trees.composites.Sequence("S", memory=True, children=[
        REGISTRY.create("InsertInstrument", "In1", instrument="forceps"),
        REGISTRY.create("GraspTissue", target="kidney"),
        REGISTRY.create("InsertInstrument", "In2", instrument="clip_applier"),
        REGISTRY.create("Clip", vessel="vessel", position="patient")])
    tree = _tree(root, rig)
    assert _tick_until_done(tree, rig) == Status.SUCCESS
    board = py_trees.blackboard.Blackboard.storage
    assert board[INSTRUMENT_KEY] == "clip_applier"
    assert board[INSERTED_EVENT_KEY]["count"] == 2 and board[INSERTED_EVENT_KEY]["instrument"] == "clip_applier"
    assert board[GRASPED_KEY] == "kidney"
    assert board[clips_key("vessel")] == (pytest.approx(0.65, abs=1e-3),)


def test_a_refused_cut_fails_its_behaviour_with_the_counts():
    rig = FakeToolRig(instrument="scissors")
    rig.put_clips("vessel", [0.65, 0.78])
    node = REGISTRY.create("Cut", vessel="vessel")
    tree = _tree(node, rig)
    assert _tick_until_done(tree, rig) == Status.FAILURE
    assert "1 clip on the patient's side and 1 on the specimen's side" in node.feedback_message
    assert rig.closings == []


def test_a_program_of_tool_nodes_goes_to_xml_and_back():
    from planners.xml_io import from_xml, to_xml

    root = py_trees.composites.Sequence("Stage4", memory=True, children=[
        REGISTRY.create("InsertInstrument", instrument="clip_applier"),
        REGISTRY.create("Clip", vessel="renal_artery", position="specimen"),
        REGISTRY.create("Cut", vessel="renal_artery"), REGISTRY.create("RetractInstrument")])
    text = to_xml(root)
    assert '<Clip name="Clip" vessel="renal_artery" position="specimen"' in text or 'position="specimen"' in text
    back = from_xml(text)
    back_root = back.root if hasattr(back, "root") else back
    assert [type(n).__name__ for n in back_root.children] == [
        "InsertInstrumentBehaviour", "ClipBehaviour", "CutBehaviour", "RetractInstrumentBehaviour"]
    assert to_xml(back_root) == text


def test_a_tool_node_without_a_tool_arm_says_how_to_set_it_up():
    node = REGISTRY.create("RetractInstrument")
    py_trees.trees.BehaviourTree(node).setup()
    with pytest.raises(ConfigurationError, match="setup\\(tool=tool_rig\\)"):
        node.tick_once()
