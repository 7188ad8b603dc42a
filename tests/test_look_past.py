"""Looking past an occluder from the depth image (skills.look_past) and the follower that does it:
a target hidden where it was seen moves the camera towards the occluder's nearest edge by the
parallax it needs; a target lost off the picture is searched for as before; the displacement is
given back once the frames show it is no longer needed."""

from __future__ import annotations

import numpy as np
import pytest

from skills.endoscope import EndoscopeFollow, FollowSettings
from skills.look_past import clear_shifts, least_bias_scale, look_past, occluded, target_point
from skills.robot import CameraIntrinsics, RGBDImage
from therblig.testing.endoscope import MAGENTA, FakeRig

F = 86.0


def _frame(depth: np.ndarray) -> RGBDImage:
    h, w = depth.shape
    k = CameraIntrinsics(w, h, F, F, w / 2, h / 2 - 1)
    return RGBDImage(np.zeros((h, w, 3), np.uint8), depth.astype(np.float32), k, np.eye(4), 0.0)


def _scene(occluder=(70, 90, 20, 100), near=0.04, far=0.10) -> RGBDImage:
    depth = np.full((120, 160), far)
    u0, u1, v0, v1 = occluder
    depth[v0:v1, u0:u1] = near
    return _frame(depth)


def test_a_target_behind_something_nearer_is_occluded_and_one_off_to_the_side_is_not():
    frame = _scene()
    assert occluded(frame, (80, 59), 0.10, margin=0.02)
    assert not occluded(frame, (30, 59), 0.10, margin=0.02)
    assert not occluded(frame, (80, 59), 0.05, margin=0.02)  # the "occluder" is behind a nearer target


def test_a_line_is_clear_only_from_where_it_passes_the_occluder():
    # a 20 px wide bar (u 70..89) at 4 cm in front of a target 10 cm away behind its middle
    frame = _scene()
    target = target_point(frame, (80, 59), 0.10)
    half_bar = 10 / F * 0.04  # the bar's half width at its depth [m]
    # from a shift d the line crosses the bar's depth at d + (t - d) * 0.4, i.e. 0.6 d from the
    # target's vertical: clear once 0.6 d > half_bar + radius
    radius = 0.003
    need = (half_bar + radius) / 0.6
    clear = clear_shifts(frame, target, [[0.0, 0.0], [0.8 * need, 0.0], [1.2 * need, 0.0], [-1.2 * need, 0.0],
                                          [0.0, 1.2 * need]], margin=0.02, radius=radius)
    assert clear.tolist() == [False, False, True, True, False]  # the bar runs along v: no way past it along y


def test_looking_past_takes_the_shortest_clear_shift_that_keeps_the_target_in_the_picture():
    frame = _scene()
    target = target_point(frame, (80, 59), 0.10)
    shift = look_past(frame, target, margin=0.02, radius=0.003, fov_deg=100.0, max_shift=0.15)
    assert abs(shift[1]) < 1e-9 and 0.0 < abs(shift[0]) <= 0.03  # sideways across the bar, not along it
    assert clear_shifts(frame, target, [shift], 0.02, 0.003)[0]
    # the region may bar one side: then the other
    right_only = look_past(frame, target, 0.02, 0.003, 100.0, 0.15, allowed=lambda d: d[:, 0] > 0)
    assert right_only[0] > 0


def test_a_farther_occluder_needs_a_longer_move():
    target = target_point(_scene(), (80, 59), 0.10)
    near = np.linalg.norm(look_past(_scene(near=0.04), target, 0.02, 0.003, 100.0, 0.15))
    far = np.linalg.norm(look_past(_scene(near=0.07), target, 0.02, 0.003, 100.0, 0.15))
    assert far > near  # less parallax between the occluder and the target


def test_no_clear_line_within_reach_is_no_move():
    # the whole picture covered 2.5 cm in front of the target: the line from a shift of 15 cm
    # crosses that depth 3.75 cm from the target's vertical, well inside what the frame shows covered
    frame = _scene(occluder=(0, 160, 0, 120), near=0.075)
    assert look_past(frame, target_point(frame, (80, 59), 0.10), 0.02, 0.003, 100.0, 0.15) is None


def test_the_displacement_is_given_back_as_far_as_the_occluder_allows():
    # a camera displaced 3 cm along image +x sees the target (10 cm away) right of a bar 4 cm away
    # whose edge lies 9 mm left of the target's vertical: all the way or half way back the line
    # crosses the bar, a quarter of the way back it passes it by more than the radius
    frame = _scene(occluder=(40, 60, 0, 120))
    target = target_point(frame, (80, 59), 0.10)
    bias = np.array([0.03, 0.0])
    assert least_bias_scale(frame, target, bias, margin=0.02, radius=0.003) == 0.75
    nothing_near = _scene(occluder=(0, 1, 0, 1), near=0.2)
    assert least_bias_scale(nothing_near, target, bias, margin=0.02, radius=0.003) == 0.0


def _follow(rig):
    skill = EndoscopeFollow(rig, "tool", MAGENTA)
    skill.start()
    skill.step()
    rig.advance(0.1)
    return skill


def test_the_follower_looks_past_what_hides_its_target_instead_of_searching():
    rig = FakeRig(blob=(86.0, 59.0), depth=0.10)
    skill = _follow(rig)
    rig.occluder = (60, 90, 0, 120)  # the glove comes over the tip; its nearest edge is to the right
    skill.step()
    assert skill.mode == "look-past" and rig.follows
    goal = rig.follows[-1].at(rig.follows[-1].duration)[0]
    assert goal[0] > 0.005  # towards image +x (world +x): across the bar's nearer edge, not its far one
    assert skill.bias[0] > 0


def test_a_target_lost_off_the_picture_is_searched_for_as_before():
    rig = FakeRig(blob=(86.0, 59.0), depth=0.10)
    skill = _follow(rig)
    rig.blob = None  # gone, with nothing in front of where it was
    for _ in range(3):
        skill.step()
        rig.advance(0.1)
    assert skill.mode == "search" and not skill.bias.any()


def test_the_follower_gives_back_the_displacement_once_nothing_is_near_the_target():
    rig = FakeRig(blob=(86.0, 59.0), depth=0.10)
    skill = _follow(rig)
    rig.occluder = (60, 90, 0, 120)
    skill.step()
    rig.advance(0.1)
    assert skill.bias.any()
    rig.occluder, rig.blob = None, (110.0, 59.0)  # seen again, nothing in front any more
    skill.step()
    assert not skill.bias.any() and skill.mode == "centring"


def test_the_follower_can_be_told_not_to_look_past():
    rig = FakeRig(blob=(86.0, 59.0), depth=0.10)
    skill = EndoscopeFollow(rig, "tool", MAGENTA, FollowSettings(look_past=False))
    skill.start()
    skill.step()
    rig.advance(0.1)
    rig.occluder = (60, 90, 0, 120)
    for _ in range(3):
        skill.step()
        rig.advance(0.1)
    assert skill.mode == "search"


def test_looking_past_in_vain_gives_way_to_the_search_and_the_give_up_time_still_counts():
    rig = FakeRig(blob=(86.0, 59.0), depth=0.10)
    skill = EndoscopeFollow(rig, "tool", MAGENTA, FollowSettings(give_up_s=4.0))
    skill.start()
    skill.step()
    rig.advance(0.1)
    rig.occluder = (60, 90, 0, 120)  # in front for good (the fake's picture never changes)
    modes = []
    result = None
    for _ in range(60):
        result = skill.step()
        modes.append(skill.mode)
        rig.advance(0.1)
        if result.status.name == "FAILURE":
            break
    assert modes[0] == "look-past" and "search" in modes
    assert "look-past" not in modes[modes.index("search"):]  # no looking again before it is seen again
    assert result.status.name == "FAILURE" and result.reason.startswith("target never found")
    assert len(modes) <= 4.0 / 0.1 + 3


def test_by_default_anything_a_centimetre_in_front_of_the_target_hides_it_as_the_scorers_count():
    margin = FollowSettings().occluder_margin
    assert occluded(_scene(near=0.085), (80, 59), 0.10, margin)  # a forearm 1.5 cm over the tip's surface
    assert not occluded(_scene(near=0.095), (80, 59), 0.10, margin)  # 5 mm: the scorer still sees the tip
