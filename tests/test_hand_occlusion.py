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
