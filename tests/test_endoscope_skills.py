"""The endoscope skills and behaviours on a fake rig: dead zone, centring, search, failure reasons,
preemption, views, and the XML vocabulary."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status
from py_trees.parsers import behaviour_tree_xml as bt_xml

from behaviours.endoscope import ENDOSCOPE_BEHAVIOURS, EndoscopeFollowBehaviour, EndoscopeViewBehaviour
from skills.base import SkillStatus
from skills.endoscope import CameraRig, EndoscopeFollow, EndoscopeView, FollowSettings, ViewPreset, plan_magnet_path
from skills.errors import ConfigurationError, UnreachableError
from therblig.testing.endoscope import LIMITS, MAGENTA, FakeRig


def _tick(skill, rig, n=1, dt=0.1):
    result = None
    for _ in range(n):
        result = skill.step()
        rig.advance(dt)
    return result


def test_the_fake_rig_is_a_camera_rig():
    assert isinstance(FakeRig(), CameraRig)


def test_a_target_inside_the_dead_zone_moves_nothing():
    rig = FakeRig(blob=(86.0, 62.0))  # about 0.06 of the half-diagonal from the centre
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    result = _tick(skill, rig, 5)
    assert result.status is SkillStatus.RUNNING and "dead zone" in result.reason
    assert rig.follows == []


def test_a_target_off_centre_moves_the_magnet_towards_it_within_the_limits():
    rig = FakeRig(blob=(130.0, 59.0))  # right of the centre: the target lies at +x in the world
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    result = _tick(skill, rig, 1)
    assert result.status is SkillStatus.RUNNING and "centring" in result.reason
    path = rig.follows[-1]
    goal = path.at(path.duration)[0]
    assert goal[0] > 0.02 and abs(goal[1]) < 1e-3
    ts = np.linspace(0.0, path.duration, 400)
    speed = [np.linalg.norm(path.at(t)[1]) for t in ts]
    assert max(speed) <= LIMITS.max_speed + 1e-9


def test_a_lost_target_widens_the_lens_and_searches_then_gives_up_with_the_reason():
    rig = FakeRig(blob=None)
    skill = EndoscopeFollow(rig, "hand", (0.1, 0.75, 0.8), FollowSettings(give_up_s=2.0))
    skill.start()
    _tick(skill, rig, 3)
    assert rig.fov == FollowSettings().search_fov_deg
    assert skill.mode == "search" and rig.follows  # it moves to search, it does not sit still
    result = _tick(skill, rig, 30)
    assert result.status is SkillStatus.FAILURE and result.reason.startswith("target never found")


def test_a_found_target_narrows_the_lens_again():
    rig = FakeRig(blob=None)
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    _tick(skill, rig, 3)
    rig.blob = (90.0, 59.0)  # seen near the centre of the wide view
    _tick(skill, rig, 1)
    assert rig.fov == FollowSettings().fov_deg and skill.mode != "search"


def test_a_target_about_to_leave_the_picture_widens_the_lens():
    rig = FakeRig(blob=(155.0, 110.0))
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    _tick(skill, rig, 1)
    assert rig.fov == FollowSettings().search_fov_deg and skill.mode == "centring"


def test_camera_loss_and_unreachable_magnet_poses_fail_with_their_reason():
    rig = FakeRig()
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    rig.sep = 0.12
    assert skill.step().reason.startswith("camera lost")
    rig.sep, rig.fault_text = LIMITS.nominal_separation, "no WAM configuration reaches it"
    assert skill.step().reason.startswith("unreachable magnet pose")


def test_the_magnet_waits_for_the_camera_when_the_separation_is_unsafe():
    rig = FakeRig(blob=(140.0, 59.0))
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    rig.sep = (LIMITS.safe_separation + LIMITS.lost_separation) / 2
    result = _tick(skill, rig, 1)
    assert "waiting" in result.reason and rig.follows == []


def test_unknown_targets_and_presets_are_refused():
    with pytest.raises(ConfigurationError, match="unknown endoscope target"):
        EndoscopeFollow(FakeRig(), "scalpel", MAGENTA)
    with pytest.raises(ConfigurationError, match="unknown endoscope view"):
        EndoscopeView(FakeRig(), "kidney-top")


def test_a_view_succeeds_once_the_magnet_has_arrived():
    rig = FakeRig()
    skill = EndoscopeView(rig, "hilum")
    skill.start()
    assert rig.fov == 60.0
    result = _tick(skill, rig, 1)
    assert result.status is SkillStatus.RUNNING
    result = _tick(skill, rig, 40)
    assert result.status is SkillStatus.SUCCESS


def test_a_view_outside_the_magnets_region_is_an_unreachable_magnet_pose():
    rig = FakeRig()
    rig.view_presets = lambda: {"far": ViewPreset((0.5, 0.0), 60.0)}
    with pytest.raises(UnreachableError, match="unreachable magnet pose"):
        EndoscopeView(rig, "far").start()
    assert rig.follows == []


def test_magnet_paths_are_jerk_limited_and_start_from_the_current_state():
    state = (np.array([0.0, 0.0]), np.array([0.03, -0.02]), np.array([0.1, 0.0]))
    path = plan_magnet_path(state, (0.1, 0.05), LIMITS, ((-0.2, 0.2), (-0.15, 0.15)))
    p0, v0, a0 = path.at(0.0)
    assert np.allclose(v0, state[1]) and np.allclose(a0, state[2])
    dt = 1e-3
    acc = np.array([path.at(t)[2] for t in np.arange(0.0, path.duration, dt)])
    jerk = np.linalg.norm(np.diff(acc, axis=0) / dt, axis=1)
    assert jerk.max() <= LIMITS.max_jerk * 1.01


# ------------------------------------------------------------------------------ behaviours
def _follow_tree(rig):
    py_trees.blackboard.Blackboard.clear()
    node = EndoscopeFollowBehaviour(name="Follow")
    node.setup_ports(port_remappings={"target": f"/{py_trees.ports.CONST_PREFIX}tool",
                                      "detection": "/endoscope/target"})
    tree = py_trees.trees.BehaviourTree(node)
    tree.setup(arm=rig, markers={"tool": MAGENTA})
    return tree, node


def test_the_follow_behaviour_is_running_while_it_follows_and_writes_the_detection():
    rig = FakeRig(blob=(120.0, 70.0))
    tree, node = _follow_tree(rig)
    for _ in range(5):
        tree.tick()
        rig.advance()
        assert node.status == Status.RUNNING
    assert py_trees.blackboard.Blackboard.get("/endoscope/target").pixels > 0


def test_preempting_the_follow_behaviour_brings_the_magnet_to_rest():
    rig = FakeRig(blob=(150.0, 59.0))
    tree, node = _follow_tree(rig)
    tree.tick()
    rig.advance(0.3)  # the magnet is under way
    assert np.linalg.norm(rig.magnet_state()[1]) > 1e-3
    before = len(rig.follows)
    node.stop(Status.INVALID)
    assert node.feedback_message == "cancelled" and len(rig.follows) == before + 1
    stop = rig.follows[-1]
    assert np.linalg.norm(stop.at(stop.duration)[1]) < 1e-9  # it ends at rest


def test_the_follow_behaviour_fails_with_the_reason_in_its_feedback():
    rig = FakeRig()
    tree, node = _follow_tree(rig)
    tree.tick()
    rig.sep = 0.2
    tree.tick()
    assert node.status == Status.FAILURE and node.feedback_message.startswith("camera lost")


def test_endoscope_programs_load_from_behavior_tree_xml(tmp_path):
    xml = tmp_path / "endoscope.xml"
    xml.write_text('<root BTCPP_format="4" main_tree_to_execute="Main"><BehaviorTree ID="Main">'
                   '<Sequence name="Stage"><EndoscopeView name="Show" preset="hilum"/>'
                   '<EndoscopeFollow name="Track" target="tool" detection="{endoscope/target}"/>'
                   '</Sequence></BehaviorTree></root>')
    py_trees.blackboard.Blackboard.clear()
    root = bt_xml.parse_behaviour_tree_xml(str(xml), main_tree_id="Main", node_registry=dict(ENDOSCOPE_BEHAVIOURS))
    rig = FakeRig()
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(arm=rig, markers={"tool": MAGENTA})
    view = next(n for n in root.iterate() if isinstance(n, EndoscopeViewBehaviour))
    for _ in range(40):
        tree.tick()
        rig.advance()
    assert view.status == Status.SUCCESS
    follow = next(n for n in root.iterate() if isinstance(n, EndoscopeFollowBehaviour))
    assert follow.status == Status.RUNNING


class _Glide:
    """A magnet path at constant velocity (what a fake rig may be following when a frame comes)."""

    duration = 100.0

    def __init__(self, start, velocity):
        self.start, self.velocity = np.asarray(start, float), np.asarray(velocity, float)

    def at(self, t):
        return self.start + self.velocity * t, self.velocity.copy(), np.zeros(2)


def test_the_offset_is_added_to_where_the_magnet_was_when_the_frame_was_taken():
    rig = FakeRig(blob=(130.0, 59.0), frame_age=0.1)
    rig.follow(_Glide((0.0, 0.0), (0.05, 0.0)))
    rig.advance(1.0)  # the magnet is at x = 0.05 now, at 0.045 when the frame was taken
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    skill.step()
    frame = rig.frame()
    offset_x = (130.0 - frame.intrinsics.cx) / frame.intrinsics.fx * rig.depth
    goal = rig.follows[-1].at(rig.follows[-1].duration)[0]
    assert goal[0] == pytest.approx(0.045 + offset_x, abs=2e-3)  # not 0.05 + offset_x


def test_a_target_heading_out_of_the_picture_widens_the_lens_before_it_is_near_the_edge():
    rig = FakeRig(blob=(100.0, 59.0))
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    _tick(skill, rig, 1)
    assert rig.fov == FollowSettings().fov_deg
    rig.blob = (138.0, 59.0)  # 0.58 of the half-diagonal out, and moving 38 px a frame
    _tick(skill, rig, 1)
    assert rig.fov == FollowSettings().search_fov_deg


TEAL = (0.10, 0.75, 0.80)


def test_a_follower_starting_without_its_target_searches_first_where_the_camera_last_saw_it():
    rig = FakeRig(blob=(130.0, 59.0))  # the magenta tool, right of the centre
    hand = EndoscopeFollow(rig, "hand", TEAL, others=[MAGENTA])  # following the (unseen) hand
    hand.start()
    frame = rig.frame()
    seen_at = (130.0 - frame.intrinsics.cx) / frame.intrinsics.fx * rig.depth  # world x of the tool
    hand.step()
    rig.advance(0.1)
    rig.blob = None  # the tool has left the picture by the time its follower starts
    tool = EndoscopeFollow(rig, "tool", MAGENTA)
    tool.start()
    rig.advance(0.1)
    tool.step()
    assert tool.mode == "search" and rig.fov == FollowSettings().search_fov_deg  # at once, not after lost_frames
    rig.advance(0.1)
    tool.step()
    goal = rig.follows[-1].at(rig.follows[-1].duration)[0]
    assert goal[0] == pytest.approx(seen_at, abs=0.01)  # the spiral is centred where it was seen


def test_a_follower_keeps_a_wider_lens_it_starts_with_until_it_has_its_target_near_the_centre():
    rig = FakeRig(blob=(140.0, 100.0))
    rig.fov = 95.0  # the overview's lens
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    assert rig.fov == 95.0
    rig.blob = (81.0, 60.0)
    _tick(skill, rig, 1)
    assert rig.fov == FollowSettings().fov_deg


def test_the_follow_behaviour_has_its_skill_note_where_the_other_markers_are_seen():
    rig = FakeRig(blob=(120.0, 70.0))
    py_trees.blackboard.Blackboard.clear()
    node = EndoscopeFollowBehaviour(name="Follow")
    node.setup_ports(port_remappings={"target": f"/{py_trees.ports.CONST_PREFIX}tool",
                                      "detection": "/endoscope/target"})
    tree = py_trees.trees.BehaviourTree(node)
    tree.setup(arm=rig, markers={"tool": MAGENTA, "hand": TEAL})
    tree.tick()
    assert node.skill.others == (TEAL,)
