"""The kidney-resection scene: the hand's fingers show the glove sample being played, and a view
preset that would bring the WAM into the UR3 is refused before anything moves."""

import numpy as np
import pybullet as p
import pytest

from gestures.glove.features import glove_features
from gestures.glove.hand_model import joint_frames
from gestures.glove.live import LiveGlove
from gestures.glove.simulator import Surgeon
from skills.errors import ConfigurationError


def test_the_fingers_show_the_posture_the_streamed_features_came_from():
    from scenes.sim.world import World
    from scenes.worlds.glove_hand import GloveHand

    surgeon = Surgeon(7)
    glove = LiveGlove(surgeon, lambda t: ("gesture", "grabbing"))
    assert glove.posture is None
    played = list(glove.samples_until(0.8))
    features = played[-1][1]
    # the posture kept is the one whose glove features were just streamed
    assert np.allclose(glove_features(joint_frames(glove.posture, surgeon.hand)), features)
    world = World()
    try:
        hand = GloveHand(world, surgeon.hand)
        wrist = np.array([0.10, -0.05, 0.09])
        hand.place(wrist, glove.posture)
        expected = joint_frames(glove.posture, surgeon.hand)[:, 3, :3, 3] + wrist
        assert np.allclose(hand.fingertips(), expected, atol=1e-6)     # drawn where the glove model puts them
        still = hand.fingertips()
        hand.place(wrist, np.zeros((5, 4)))                             # another posture: the fingers move
        assert np.max(np.linalg.norm(hand.fingertips() - still, axis=1)) > 0.01
    finally:
        world.close()


def test_the_protocol_views_keep_the_arms_apart_and_a_view_into_the_ur3_is_refused():
    from planners.protocol_file import load_protocol
    from scenes.scenarios.kidney_resection import (ARM_CLEARANCE_M, check_views_clear, protocol_view_uses,
                                                   surgical_scene)

    _, protocol = load_protocol("kidney_resection")
    uses = protocol_view_uses(protocol)
    assert uses == [("stage 3", "hilum", True), ("stage 6", "hand-port", False)]
    with surgical_scene(0, camera=True) as scene:
        c = scene.world.client
        before = [p.getJointState(a.body, j, physicsClientId=c)[0] for a in (scene.tool.arm, scene.camera.arm)
                  for j in a.joint_indices]
        clear = check_views_clear(scene, uses)
        assert set(clear) == {"stage 3", "stage 6"} and min(clear.values()) >= 1000 * ARM_CLEARANCE_M
        # the overview's magnet sits over the trocar: with the instrument at work the WAM's wrist meets the UR3
        with pytest.raises(ConfigurationError, match=r"stage 9: the view preset 'overview' .* into the UR3 working"):
            check_views_clear(scene, [("stage 9", "overview", True)])
        after = [p.getJointState(a.body, j, physicsClientId=c)[0] for a in (scene.tool.arm, scene.camera.arm)
                 for j in a.joint_indices]
        assert np.allclose(before, after)                                 # the check moved nothing
