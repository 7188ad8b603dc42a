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


def test_an_overlap_of_the_arms_is_counted_with_the_links_that_overlap_and_where_the_magnet_was():
    from scenes.scenarios.kidney_resection import _work_envelope, surgical_scene

    with surgical_scene(0, camera=True, inserted=True) as scene:
        c, rig = scene.world.client, scene.camera
        scene.before_tick()
        assert scene.arm_overlap_ticks == 0 and scene.overlap_links == {}   # at the start the arms are apart
        # the WAM posed with its magnet over the robot's trocar, where its wrist comes down into the UR3's
        q = rig.kinematics.inverse(rig._magnet_matrix(np.array([-0.05, -0.10])), seed=rig._q).q
        for k, j in enumerate(rig.arm.joint_indices):
            p.resetJointState(rig.arm.body, j, float(q[k]), 0.0, physicsClientId=c)
        tool = scene.tool
        for coords in _work_envelope(scene):   # and the UR3 at the first pose of its work where they meet
            for k, j in enumerate(tool.arm.joint_indices):
                p.resetJointState(tool.arm.body, j, float(tool._initial_q(np.asarray(coords))[k]), 0.0,
                                  physicsClientId=c)
            if p.getClosestPoints(tool.arm.body, rig.arm.body, 0.0, physicsClientId=c):
                break
        assert p.getClosestPoints(tool.arm.body, rig.arm.body, 0.0, physicsClientId=c)
        scene.before_tick()
        assert scene.arm_overlap_ticks == 1
        assert scene.overlap_links and all(n == 1 for n in scene.overlap_links.values())
        assert all(k.count("/") == 1 and k.startswith(("base", "link_")) for k in scene.overlap_links)
        x0, x1, y0, y1 = scene.overlap_magnet_box
        assert x0 <= x1 and y0 <= y1
        report = scene.report()
        assert report["arm_overlap_links"] == scene.overlap_links and report["arm_overlap_magnet_box"] is not None
