"""The line-of-sight bound: a hand just above the tool's tip hides it from the whole wall."""

import pytest

from scenes.scenarios.endoscope_follow import MAGNET_REGION
from scenes.worlds.abdomen import WALL_Z
from scenes.worlds.occlusion import HandOcclusion

LENS_Z = WALL_Z - 0.016


@pytest.fixture(scope="module")
def occlusion():
    with HandOcclusion(MAGNET_REGION, LENS_Z, grid=(21, 16)) as o:
        yield o


def test_a_palm_just_above_the_tip_hides_it_from_every_lens_position(occlusion):
    assert occlusion.visible_share((0.0, 0.0, 0.09), (0.0, 0.0, 0.07)) == 0.0


def test_a_hand_far_to_the_side_hides_nothing(occlusion):
    assert occlusion.visible_share((0.15, -0.10, 0.08), (-0.12, 0.08, 0.07)) == 1.0


def test_a_hand_beside_the_tip_hides_it_from_some_positions_only(occlusion):
    share = occlusion.visible_share((0.06, 0.0, 0.10), (0.0, 0.0, 0.06))
    assert 0.0 < share < 1.0


def test_a_tip_just_under_the_kidneys_surface_is_hidden_only_when_the_organs_count():
    tip, hand_far = (-0.03, 0.03, 0.05), (0.15, -0.10, 0.08)
    with HandOcclusion(MAGNET_REGION, LENS_Z, grid=(11, 8), organs=True) as with_organs:
        assert with_organs.visible_share(hand_far, tip) == 0.0
    with HandOcclusion(MAGNET_REGION, LENS_Z, grid=(11, 8)) as hand_only:
        assert hand_only.visible_share(hand_far, tip) == 1.0


def test_target_visible_means_seen_from_at_least_one_lens_position(occlusion):
    hidden, beside = ((0.0, 0.0, 0.09), (0.0, 0.0, 0.07)), ((0.06, 0.0, 0.10), (0.0, 0.0, 0.06))
    assert not occlusion.target_visible(*hidden)
    assert occlusion.target_visible(*beside)


def test_the_hands_marker_is_not_hidden_by_its_own_hand_but_by_the_instrument_held_over_it():
    from scenes.worlds.abdomen import AbdomenWorld

    palm = (0.05, 0.0, 0.08)
    marker = AbdomenWorld.target_point("hand", palm, (0.0, 0.0, 0.0))
    with HandOcclusion(MAGNET_REGION, LENS_Z, grid=(21, 16), target="hand") as sight:
        far = (-0.12, 0.08, 0.07)
        assert sight.target_visible(palm, far)
        alone = sight.visible_share(palm, marker, tool_tip=far)  # only the forearm hides it, from low angles
        assert 0.7 < alone < 1.0
        over = (marker[0], marker[1], marker[2] + 0.008)  # the tip just above the marker
        assert sight.visible_share(palm, marker, tool_tip=over) < alone - 0.3


def test_an_unknown_occlusion_target_is_refused():
    from skills.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="unknown occlusion target"):
        HandOcclusion(MAGNET_REGION, LENS_Z, target="scalpel")


def test_the_lens_positions_may_be_moved_between_questions():
    # bench endoscope-occlusion asks a one-lens grid from straight above each tip
    with HandOcclusion(MAGNET_REGION, LENS_Z, grid=(1, 1)) as top:
        palm_beside, tip = (0.06, 0.0, 0.10), (0.0, 0.0, 0.06)
        top.lenses[:] = (0.0, 0.0, LENS_Z)
        above = top.visible_share(palm_beside, tip)
        top.lenses[:] = (0.20, 0.0, LENS_Z)  # now past the hand: the line runs through it
        assert above == 1.0 and top.visible_share(palm_beside, tip) == 0.0


def test_the_robots_instrument_hides_a_tip_it_lies_over_only_when_it_is_in_the_cavity():
    tip, hand_far = (0.0, 0.0, 0.07), (0.15, -0.10, 0.08)
    above = ((0.0, 0.0), (0.0, 0.0))  # one lens position, straight above the tip
    with HandOcclusion(above, LENS_Z, grid=(1, 1), robot_instrument=True) as sight:
        port = (0.0, 0.2, WALL_Z + 0.015)
        over = (0.0, -0.02, 0.10)  # the robot's tip beside, its shaft across the line of sight
        assert not sight.target_visible(hand_far, tip, robot_tip=over, robot_port=port)
        assert sight.target_visible(hand_far, tip, robot_tip=None, robot_port=port)  # out for a tool change


def test_where_the_in_view_share_goes_counts_hidden_frames_and_tool_changes_apart():
    from scenes.scenarios.kidney_resection import attribute_in_view

    port = (0.1, -0.1, WALL_Z + 0.015)
    hidden = ((0.0, 0.0, 0.09), (0.0, 0.0, 0.07), "tool", "2", False, None)   # the palm just above the tip
    clear = ((0.15, -0.10, 0.08), (-0.12, 0.08, 0.07), "tool", "2", False, None)
    changing = ((0.15, -0.10, 0.08), (-0.12, 0.08, 0.07), "tool", "4", True, None)
    figures = attribute_in_view([hidden, clear, clear, changing], [False, True, False, False], port, wall_z=WALL_Z)
    assert figures["visible_somewhere_share"] == 0.75 and figures["hidden_everywhere_frames"] == 1
    assert figures["in_view_share_where_visible"] == round(1 / 3, 4)
    assert figures["tool_change_frames"] == 1 and figures["in_view_share_tool_change"] == 0.0
    assert figures["out_of_view_by_stage"] == {
        "2": {"frames": 3, "out_of_view": 2, "hidden_everywhere": 1, "tool_change": 0},
        "4": {"frames": 1, "out_of_view": 1, "hidden_everywhere": 0, "tool_change": 1}}
    # a frame the camera had the target in counts as seen from somewhere, and the disagreement is counted
    overruled = attribute_in_view([hidden, clear], [True, True], port, wall_z=WALL_Z)
    assert overruled["visible_somewhere_share"] == 1.0 and overruled["in_view_though_lines_hidden_frames"] == 1
    from skills.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="2 frames to attribute but 1"):
        attribute_in_view([clear, clear], [True], port, wall_z=WALL_Z)
