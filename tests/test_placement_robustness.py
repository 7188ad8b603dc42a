"""Placements that stay right when the bench is disturbed (issue 15, stops 13 and 14).

Causes of given-task failures on development seeds, each pinned here:
* TE and TL aimed their joint motion over their own (low) target and swept the hand, or the held
  cube, through a taller tower on the way: they now cross the table above the tallest cube known;
* SHP of a place target looked past a cube held low or tilted, saw only part of the target and
  estimated its centre off: it now wants the target's whole top face (``full_view``);
* a check's look (SearchClear) took a sighting with half the face in view, 2.2 cm off, and an
  intact tower was "repaired": it now looks on (other camera, park) for the whole face;
* that repair grasped a cube from under another: SHP of a pick now wants half the top face
  (``PICK_FULL_VIEW``), which a covered cube does not show.
"""

import dataclasses

import numpy as np
import py_trees
import pytest

from behaviours.pick_place import tallest_top
from planners.compile import compile, forget_world_state, make_node
from planners.therbligs import order_to_therbligs
from skills.base import SkillStatus
from skills.perception import CUBE_SIZE, CubeEstimate, locate_cube
from skills.pick_place import (APPROACH_HEIGHT, CHECK_FULL_VIEW, PICK_FULL_VIEW, TARGET_FULL_VIEW, TRAVEL_CLEARANCE,
                               Grasp, SearchClear, SearchPrecisely, TransportEmpty, TransportLoaded, _face_share,
                               _top_face_pixels)
from therblig.testing import FakeWorld
from therblig.testing.fakes import fake_limits
from scenes.worlds.cube_stacking import CubeStackingWorld


def _estimate(colour, z):
    return CubeEstimate(colour, np.array([0.25, 0.0, z]), 0.0, "top", 0.0, 100)


@pytest.fixture
def blackboard():
    forget_world_state()
    yield py_trees.blackboard.Blackboard
    forget_world_state()


def test_the_tallest_top_is_that_of_the_highest_cube_estimate_but_the_held_one(blackboard):
    assert tallest_top() is None
    blackboard.set("/cubes/red", _estimate("red", CUBE_SIZE / 2))            # on the table
    blackboard.set("/cubes/blue", _estimate("blue", 2.5 * CUBE_SIZE))        # level 2 of a tower
    blackboard.set("/cubes/green", _estimate("green", 1.5 * CUBE_SIZE))
    assert tallest_top() == pytest.approx(3 * CUBE_SIZE)
    assert tallest_top(but="blue") == pytest.approx(2 * CUBE_SIZE)          # blue is in the hand


def _run(skill, scene, seconds=20.0, each_step=None):
    skill.start()
    deadline = scene.world.time + seconds
    while scene.world.time < deadline:
        result = skill.step()
        if result.status is not SkillStatus.RUNNING:
            return result
        for _ in range(4):
            scene.world.step(1)
            if each_step is not None:
                each_step()
    raise AssertionError("the skill did not finish")


def _tcp(scene):
    return np.array(scene.arm.forward_kinematics(scene.arm.joint_positions()).position, dtype=float)


def _tcp_z(scene):
    return float(_tcp(scene)[2])


def _rises_before_crossing(path, travel_z):
    """How far [m] the hand has moved across the table (x, y) when it first reaches ``travel_z``."""
    risen = next(k for k, p in enumerate(path) if p[2] >= travel_z - 2e-3)
    return float(np.hypot(*(path[risen][:2] - path[0][:2])))


def test_te_crosses_above_a_tower_taller_than_its_target_and_arrives_no_lower():
    with CubeStackingWorld(2) as scene:
        red = locate_cube(scene.top_camera.capture(), "red")
        blue = locate_cube(scene.top_camera.capture(), "blue")
        clear_top = 3 * CUBE_SIZE  # a three-cube tower stands somewhere on the table
        travel_z = clear_top + CUBE_SIZE / 2 + TRAVEL_CLEARANCE
        assert red.position[2] + CUBE_SIZE / 2 + APPROACH_HEIGHT < travel_z  # the plain goal is lower
        # start low, as after a release: the hand over blue, below the travel height
        assert _run(TransportEmpty(scene.arm, blue), scene).status is SkillStatus.SUCCESS
        assert _tcp_z(scene) < travel_z - 0.01
        path = [_tcp(scene)]
        result = _run(TransportEmpty(scene.arm, red, clear_top=clear_top), scene,
                      each_step=lambda: path.append(_tcp(scene)))
        assert result.status is SkillStatus.SUCCESS
        assert _rises_before_crossing(path, travel_z) < 3e-3  # straight up first, then across
        heights = [p[2] for p in path]
        risen = next(k for k, z in enumerate(heights) if z >= travel_z - 2e-3)
        assert min(heights[risen:]) >= travel_z - 3e-3  # once risen, across at the travel height
        assert _tcp_z(scene) == pytest.approx(travel_z, abs=3e-3)
        end = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
        assert np.hypot(*(end[:2] - red.position[:2])) < 3e-3  # over the cube all the same


def test_te_goes_where_it_always_did_when_nothing_stands_higher_than_its_target():
    with CubeStackingWorld(2) as scene:
        red = locate_cube(scene.top_camera.capture(), "red")
        result = _run(TransportEmpty(scene.arm, red, clear_top=CUBE_SIZE), scene)  # cubes on the table only
        assert result.status is SkillStatus.SUCCESS
        assert _tcp_z(scene) == pytest.approx(red.position[2] + CUBE_SIZE / 2 + APPROACH_HEIGHT, abs=3e-3)


class _Camera:
    def __init__(self, image):
        self.image, self.name = image, "wrist"

    def capture(self):
        return self.image


class _Gripper:
    def __init__(self, holding):
        self.holding = holding

    def finger_contact(self):
        return self.holding


@dataclasses.dataclass
class _Arm:
    cameras: dict
    gripper: _Gripper = dataclasses.field(default_factory=lambda: _Gripper(True))  # a place target: a cube held


def _wrist_view_of(colour):
    """A wrist image looking down at ``colour`` from its pre-place height, and the cube's estimate."""
    with CubeStackingWorld(2) as scene:
        cube = locate_cube(scene.top_camera.capture(), colour)
        run = _run(TransportEmpty(scene.arm, cube, height=APPROACH_HEIGHT + CUBE_SIZE), scene)
        assert run.status is SkillStatus.SUCCESS
        return scene.wrist_camera.capture(), cube


def test_shp_of_a_place_target_wants_its_whole_top_face():
    image, estimate = _wrist_view_of("blue")
    whole = locate_cube(image, "blue", source="wrist")
    assert whole.pixels >= 0.9 * _top_face_pixels(image, whole)  # an undisturbed look sees it all
    arm = _Arm({"wrist": _Camera(image)})
    seen = _run_bare(SearchPrecisely(arm, "blue", estimate, full_view=0.9))
    assert seen.status is SkillStatus.SUCCESS

    # the near third of the face hidden, as behind a cube held low in the hand
    rows = np.nonzero(np.any(_blue_mask(image), axis=1))[0]
    cut = rows.max() - (rows.max() - rows.min()) // 3
    hidden = dataclasses.replace(image, rgb=image.rgb.copy())
    hidden.rgb[cut:, :] = (60, 60, 60)
    arm = _Arm({"wrist": _Camera(hidden)})
    refused = _run_bare(SearchPrecisely(arm, "blue", estimate, full_view=0.9))
    assert refused.status is SkillStatus.FAILURE and "the held cube hides part of it" in refused.reason
    # without full_view the same look is taken, and its centre is off toward the part in view
    taken = _run_bare(SearchPrecisely(arm, "blue", estimate))
    assert taken.status is SkillStatus.SUCCESS
    assert np.hypot(*(taken.value.position[:2] - whole.position[:2])) > 0.005


def _blue_mask(image):
    from skills.perception import colour_mask

    return colour_mask(image.rgb, "blue")


def _run_bare(skill):
    skill.start()
    for _ in range(10):
        result = skill.step()
        if result.status is not SkillStatus.RUNNING:
            return result
    raise AssertionError("SHP did not finish")


def test_tl_carries_the_held_cube_up_and_across_above_a_taller_tower():
    with CubeStackingWorld(2) as scene:
        red = locate_cube(scene.top_camera.capture(), "red")
        blue = locate_cube(scene.top_camera.capture(), "blue")
        assert _run(TransportEmpty(scene.arm, red), scene).status is SkillStatus.SUCCESS
        assert _run(Grasp(scene.arm, red), scene).status is SkillStatus.SUCCESS
        lifted_z = _tcp_z(scene)
        clear_top = 3 * CUBE_SIZE
        travel_z = clear_top + CUBE_SIZE / 2 + TRAVEL_CLEARANCE
        assert lifted_z < travel_z - 0.01  # G leaves the hand lower than the tower's top needs
        path = [_tcp(scene)]
        result = _run(TransportLoaded(scene.arm, "red", blue, clear_top=clear_top), scene,
                      each_step=lambda: path.append(_tcp(scene)))
        assert result.status is SkillStatus.SUCCESS and scene.arm.gripper.finger_contact()
        assert _rises_before_crossing(path, travel_z) < 3e-3  # the held cube goes straight up first
        heights = [p[2] for p in path]
        risen = next(k for k, z in enumerate(heights) if z >= travel_z - 2e-3)
        assert min(heights[risen:]) >= travel_z - 3e-3  # across at the travel height, never lower
        end = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
        assert end[2] == pytest.approx(travel_z, abs=3e-3)
        assert np.hypot(*(end[:2] - blue.position[:2])) < 3e-3


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_shp_past_the_held_cube_sees_the_whole_target_face_and_its_centre(seed):
    # The real SHP of a place target: red held over blue at TL's pre-place height, the wrist
    # camera looking past red at blue.  Undisturbed, the whole face shows (the reviewer measured
    # 1.057-1.079 of it) and the estimate is within a millimetre; TARGET_FULL_VIEW must pass it.
    with CubeStackingWorld(seed) as scene:
        red = locate_cube(scene.top_camera.capture(), "red")
        blue = locate_cube(scene.top_camera.capture(), "blue")
        for skill in (TransportEmpty(scene.arm, red), Grasp(scene.arm, red), TransportLoaded(scene.arm, "red", blue)):
            assert _run(skill, scene).status is SkillStatus.SUCCESS
        assert scene.arm.gripper.finger_contact()  # red is in the hand, between camera and target
        seen = _run(SearchPrecisely(scene.arm, "blue", blue, full_view=TARGET_FULL_VIEW), scene)
        assert seen.status is SkillStatus.SUCCESS, seen.reason
        face = _face_share(scene.wrist_camera.capture(), seen.value)
        assert face.pixels == seen.value.pixels and face.share >= TARGET_FULL_VIEW
        truth = scene.cube_pose("blue").position
        assert np.hypot(*(seen.value.position[:2] - truth[:2])) < 1e-3


class _Stand:
    """An arm the skills are built with and started on, never run: nothing here moves."""

    def stop(self):
        pass


def _built(node):
    """The skill ``node`` builds when it starts, bound to no skill factory (the skill classes)."""
    node.setup(arm=_Stand())
    node.initialise()
    assert node.skill is not None, node.feedback_message
    return node.skill


def test_te_and_tl_are_built_to_clear_the_tallest_cube_on_the_blackboard(blackboard):
    blackboard.set("/cubes/red", _estimate("red", CUBE_SIZE / 2))
    blackboard.set("/cubes/blue", _estimate("blue", 2.5 * CUBE_SIZE))   # level 2 of a tower
    blackboard.set("/cubes/green", _estimate("green", 1.5 * CUBE_SIZE))
    te = _built(make_node("TransportEmpty", "TE red", estimate="{cubes/red}"))
    assert isinstance(te, TransportEmpty) and te.clear_top == pytest.approx(3 * CUBE_SIZE)
    tl = _built(make_node("TransportLoaded", "TL blue", colour="blue", onto="{cubes/red}"))
    assert isinstance(tl, TransportLoaded)
    assert tl.clear_top == pytest.approx(2 * CUBE_SIZE)  # the held cube's own estimate is left out


def test_shp_is_built_with_the_full_view_its_port_asks(blackboard):
    blackboard.set("/cubes/blue", _estimate("blue", CUBE_SIZE / 2))
    shp = _built(make_node("SearchPrecisely", "SHP blue", colour="blue", estimate="{cubes/blue}",
                           refined="{cubes/blue}", full_view=str(TARGET_FULL_VIEW)))
    assert isinstance(shp, SearchPrecisely) and shp.full_view == TARGET_FULL_VIEW
    plain = _built(make_node("SearchPrecisely", "SHP blue", colour="blue", estimate="{cubes/blue}",
                             refined="{cubes/blue}"))
    assert plain.full_view == 0.0  # any sighting, as the check's SHP after R


def test_the_compiled_place_targets_shp_asks_for_the_whole_face_and_a_picks_for_half():
    root = compile(order_to_therbligs(["blue", "red", "green"]))
    asked = {n.name: float(n.port_spec.get("full_view", 0.0)) for n in root.iterate()
             if type(n).__name__ == "SearchPrecisely"}
    assert asked["SHP blue"] == asked["SHP red"] == TARGET_FULL_VIEW  # the place targets (blue, then red)
    picks = [n for n in root.iterate() if type(n).__name__ == "SearchPrecisely" and n.name in ("SHP red", "SHP green")
             and any(a.name.endswith("pick red") or a.name.endswith("pick green") for a in _ancestors(n))]
    assert len(picks) == 2 and {float(n.port_spec["full_view"]) for n in picks} == {PICK_FULL_VIEW}
    checks = [n for n in root.iterate() if type(n).__name__ == "SearchPrecisely" and n.name.endswith("(check)")]
    assert checks and all("full_view" not in n.port_spec for n in checks)  # after R: any sighting


def _ancestors(node):
    while node.parent is not None:
        node = node.parent
        yield node


@pytest.mark.parametrize("seed", [1, 2])
def test_shp_of_a_pick_refuses_a_cube_with_another_standing_on_it_and_takes_a_free_one(seed):
    import pybullet as p

    with CubeStackingWorld(seed) as scene:
        blue = scene.cube_pose("blue")
        p.resetBasePositionAndOrientation(scene.cubes["red"], (*blue.position[:2], blue.position[2] + CUBE_SIZE),
                                          blue.orientation.tolist(), physicsClientId=scene.world.client)
        scene.world.run_for(0.5)
        covered = locate_cube(scene.top_camera.capture(), "blue")  # a sliver beside red, seen from above
        assert _run(TransportEmpty(scene.arm, covered), scene).status is SkillStatus.SUCCESS
        taken = _run(SearchPrecisely(scene.arm, "blue", covered), scene)
        assert taken.status is SkillStatus.SUCCESS  # without full_view a sliver of its side is a sighting
        refused = _run(SearchPrecisely(scene.arm, "blue", covered, full_view=PICK_FULL_VIEW), scene)
        assert refused.status is SkillStatus.FAILURE and "another cube on it" in refused.reason
        assert "shows only" in refused.reason and "of its top face" in refused.reason
        green = locate_cube(scene.top_camera.capture(), "green")
        assert _run(TransportEmpty(scene.arm, green), scene).status is SkillStatus.SUCCESS
        free = _run(SearchPrecisely(scene.arm, "green", green, full_view=PICK_FULL_VIEW), scene)
        assert free.status is SkillStatus.SUCCESS, free.reason


@dataclasses.dataclass
class _LookingArm:
    """An arm that only looks: fixed images for its cameras, and it never moves (no park)."""

    cameras: dict

    def joint_positions(self):
        return np.zeros(6)


def _hide_near_part(image, share):
    """``image`` with the near ``share`` of blue's rows painted grey (as behind the hand)."""
    rows = np.nonzero(np.any(_blue_mask(image), axis=1))[0]
    cut = rows.max() - int((rows.max() - rows.min()) * share)
    hidden = dataclasses.replace(image, rgb=image.rgb.copy())
    hidden.rgb[cut:, :] = (60, 60, 60)
    return hidden


def test_a_checks_look_with_part_of_the_face_in_view_looks_on_and_takes_the_whole_face():
    image, _ = _wrist_view_of("blue")
    whole = locate_cube(image, "blue", source="wrist")
    partial = _hide_near_part(image, 0.3)
    face = _face_share(partial, locate_cube(partial, "blue", source="top"))
    assert not face.below(0.5) and face.below(CHECK_FULL_VIEW)  # counted as seen before stop 14
    arm = _LookingArm({"top": _Camera(partial), "wrist": _Camera(image)})
    looked = _run_bare(SearchClear(arm, "blue"))
    assert looked.status is SkillStatus.SUCCESS and looked.value.source == "wrist"
    assert np.hypot(*(looked.value.position[:2] - whole.position[:2])) < 1e-3
    # the same look with half the face enough takes the top camera's partial sighting, its centre off
    old = _run_bare(SearchClear(arm, "blue", full_view=0.5))
    assert old.value.source == "top" and np.hypot(*(old.value.position[:2] - whole.position[:2])) > 0.005


def test_a_checks_look_that_never_sees_the_whole_face_takes_the_fullest_partial_sighting():
    image, _ = _wrist_view_of("blue")
    less, more = _hide_near_part(image, 0.4), _hide_near_part(image, 0.2)
    arm = _LookingArm({"top": _Camera(less), "wrist": _Camera(more)})
    looked = _run_bare(SearchClear(arm, "blue"))
    assert looked.status is SkillStatus.SUCCESS and looked.value.source == "wrist"
    assert "fullest" in looked.reason
    hidden = _LookingArm({"top": _Camera(_hide_near_part(image, 0.7)), "wrist": _Camera(_hide_near_part(image, 0.8))})
    assert _run_bare(SearchClear(hidden, "blue")).status is SkillStatus.FAILURE  # under half: not a sighting


class _ParkingArm(_LookingArm):
    """A looking arm with a park pose: parking swaps the top camera's image for ``after_park``."""

    def __init__(self, cameras, after_park):
        super().__init__(cameras)
        self.after_park, self.q = after_park, np.full(6, 0.3)
        self.limits = fake_limits()

    def joint_positions(self):
        return self.q.copy()

    def execute(self, trajectory):
        self.q = np.zeros(6)
        self.cameras["top"] = _Camera(self.after_park)

    def is_executing(self):
        return False


def test_once_parked_a_checks_look_counts_only_what_the_park_look_sees():
    """The park move may knock the tower: a partial sighting from before it must not pass the check."""
    image, _ = _wrist_view_of("blue")
    partial = _hide_near_part(image, 0.3)  # between half and CHECK_FULL_VIEW: looks on
    gone = _hide_near_part(image, 1.0)  # blue nowhere in the park look
    arm = _ParkingArm({"top": _Camera(partial), "wrist": _Camera(partial)}, after_park=gone)
    looked = SearchClear(arm, "blue", park=np.zeros(6))
    result = _run_bare(looked)
    assert looked.parked and result.status is SkillStatus.FAILURE, result.reason
    assert "after moving the arm out of the way" in result.reason
    # a park look with part of the face in view is its own fullest sighting and is taken
    arm = _ParkingArm({"top": _Camera(partial), "wrist": _Camera(partial)}, after_park=_hide_near_part(image, 0.2))
    taken = _run_bare(SearchClear(arm, "blue", park=np.zeros(6)))
    assert taken.status is SkillStatus.SUCCESS and "fullest" in taken.reason
    seen_after = locate_cube(_hide_near_part(image, 0.2), "blue", source="top")
    assert np.allclose(taken.value.position, seen_after.position)


def test_a_skill_factory_that_takes_full_view_gets_it_and_one_that_does_not_still_works(blackboard):
    world = FakeWorld(steps=1)
    blackboard.set("/cubes/blue", world.estimate("blue", "top"))
    spec = dict(colour="blue", estimate="{cubes/blue}", refined="{cubes/blue}", full_view=str(TARGET_FULL_VIEW))
    shp = make_node("SearchPrecisely", "SHP blue", **spec)
    shp.setup(arm=world.arm, skill_factory=world.factory())  # the kit's fake takes full_view
    shp.initialise()
    assert shp.skill.full_view == TARGET_FULL_VIEW
    built_with = []

    def plain(arm, colour, estimate):  # a factory written before full_view
        built_with.append((colour, estimate))
        return world.factory()["SearchPrecisely"](arm, colour, estimate)

    shp = make_node("SearchPrecisely", "SHP blue", **spec)
    shp.setup(arm=world.arm, skill_factory={**world.factory(), "SearchPrecisely": plain})
    shp.initialise()
    assert shp.skill is not None and [c for c, _ in built_with] == ["blue"]


def test_a_skill_factory_that_takes_clear_top_gets_it_and_one_that_does_not_still_works(blackboard):
    world = FakeWorld(steps=1)
    blackboard.set("/cubes/red", world.estimate("red", "top"))
    blackboard.set("/cubes/blue", _estimate("blue", 2.5 * CUBE_SIZE))   # level 2 of a tower
    given = {}

    def te_taking(arm, estimate, clear_top=None):   # a factory written for the new keyword
        given["TE"] = clear_top
        return world.factory()["TransportEmpty"](arm, estimate)

    def tl_taking(arm, colour, onto, **kwargs):      # or taking any keyword
        given["TL"] = kwargs.get("clear_top")
        return world.factory()["TransportLoaded"](arm, colour, onto)

    factory = {**world.factory(), "TransportEmpty": te_taking, "TransportLoaded": tl_taking}
    for node in (make_node("TransportEmpty", "TE red", estimate="{cubes/red}"),
                 make_node("TransportLoaded", "TL red", colour="red", onto="{cubes/blue}")):
        node.setup(arm=world.arm, skill_factory=factory)
        node.initialise()
        assert node.skill is not None, node.feedback_message
    assert given["TE"] == pytest.approx(3 * CUBE_SIZE)
    assert given["TL"] == pytest.approx(3 * CUBE_SIZE)   # red, the held cube, is left out
    # the kit's own fakes take no clear_top: built as before
    te = make_node("TransportEmpty", "TE red", estimate="{cubes/red}")
    te.setup(arm=world.arm, skill_factory=world.factory())
    te.initialise()
    assert te.skill is not None, te.feedback_message
