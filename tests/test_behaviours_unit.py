"""Skill behaviours and conditions, ticked against fake skills (no physics), with the testing kit."""

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.skill_behaviour import HELD_KEY
from planners.compile import ReactiveFallback, bind, compile, failure_reason, make_node
from planners.therbligs import order_to_therbligs
from skills.errors import ConfigurationError
from skills.perception import CUBE_SIZE, CubeEstimate
from therblig.testing import TABLE_Z, FakeWorld, blackboard_value, tick_until
from therblig.testing.fakes import run

pytestmark = pytest.mark.usefixtures("blackboard")  # the kit's fixture: an empty blackboard per test


def put(key, value):
    py_trees.blackboard.Blackboard.set(key, value)


def bound(node, world):
    node.setup(arm=world.arm, skill_factory=world.factory())
    return node


def test_search_is_running_while_the_skill_runs_then_writes_the_estimate():
    world = FakeWorld(steps=4)
    sh = bound(make_node("Search", "SH red", colour="red", estimate="{cubes/red}"), world)
    assert tick_until(sh, Status.SUCCESS) == 4  # RUNNING for the skill's first three polls
    est = blackboard_value("/cubes/red")
    assert isinstance(est, CubeEstimate) and est.colour == "red"
    np.testing.assert_allclose(est.position, world.cubes["red"])


def test_search_passes_the_previous_estimate_as_prior():
    world = FakeWorld(steps=1)
    sh = bound(make_node("Search", "SH red", colour="red", estimate="{cubes/red}"), world)
    tick_until(sh, Status.SUCCESS)
    first = blackboard_value("/cubes/red")
    tick_until(sh, Status.SUCCESS)
    assert sh.skill is not None and sh.skill.prior is first


def test_search_precisely_refines_the_estimate_in_place():
    world = FakeWorld(steps=2)
    put("/cubes/red", CubeEstimate("red", np.array([0.31, 0.11, TABLE_Z]), source="top"))
    shp = bound(make_node("SearchPrecisely", "SHP red", colour="red", estimate="{cubes/red}",
                          refined="{cubes/red}"), world)
    tick_until(shp, Status.SUCCESS)
    assert blackboard_value("/cubes/red").source == "wrist"
    np.testing.assert_allclose(blackboard_value("/cubes/red").position, world.cubes["red"])


def test_grasp_sets_the_held_cube_and_a_failure_reason_reaches_the_feedback():
    world = FakeWorld(steps=2)
    put("/cubes/red", world.estimate("red", "wrist"))
    g = bound(make_node("Grasp", "G red", colour="red", estimate="{cubes/red}"), world)
    tick_until(g, Status.SUCCESS)
    assert blackboard_value(HELD_KEY) == "red"

    world.fail("Grasp", "red", "not held: the cube slipped out while lifting")
    tick_until(g, Status.FAILURE)
    assert g.feedback_message == "not held: the cube slipped out while lifting"
    assert blackboard_value(HELD_KEY) is None


def test_dropped_during_transport_empties_the_hand():
    world = FakeWorld(steps=2)
    put("/cubes/blue", world.estimate("blue", "top"))
    put(HELD_KEY, "red")
    world.fail("TransportLoaded", "red", "dropped: red fell out of the hand during transport")
    tl = bound(make_node("TransportLoaded", "TL red->blue", colour="red", onto="{cubes/blue}"), world)
    tick_until(tl, Status.FAILURE)
    assert tl.feedback_message.startswith("dropped")
    assert blackboard_value(HELD_KEY) is None


def test_missing_input_is_a_failure_that_names_the_port():
    world = FakeWorld()
    te = bound(make_node("TransportEmpty", "TE red", estimate="{cubes/red}"), world)
    assert tick_until(te, Status.FAILURE) == 1
    assert "missing input" in te.feedback_message and "estimate" in te.feedback_message
    assert world.log == []  # nothing was started


def test_a_behaviour_without_an_arm_says_how_to_bind_one():
    te = make_node("TransportEmpty", "TE red", estimate="{cubes/red}")
    with pytest.raises(ConfigurationError, match="setup\\(arm=arm\\)"):
        te.tick_once()


def test_preemption_cancels_the_running_skill():
    world = FakeWorld(steps=10)
    put("/cubes/red", world.estimate("red", "wrist"))
    g = make_node("Grasp", "G red", colour="red", estimate="{cubes/red}")
    # A higher-priority branch that fails once, then succeeds and takes over.
    interrupt = py_trees.behaviours.StatusQueue("stop!", queue=[Status.FAILURE, Status.FAILURE],
                                                eventually=Status.SUCCESS)
    root = ReactiveFallback("guarded grasp", children=[interrupt, g])
    bt = bind(root, world.arm, skill_factory=world.factory(), forget=False)
    bt.tick()
    bt.tick()
    assert g.status == Status.RUNNING and world.cancelled == []
    skill = g.skill
    bt.tick()
    assert root.status == Status.SUCCESS
    assert g.status == Status.INVALID
    assert skill.cancelled and world.cancelled == [("Grasp", "red")]
    assert world.arm.stopped == 1


def test_a_finished_skill_is_not_cancelled():
    world = FakeWorld(steps=1)
    put("/cubes/red", world.estimate("red", "wrist"))
    g = bound(make_node("Grasp", "G red", colour="red", estimate="{cubes/red}"), world)
    tick_until(g, Status.SUCCESS)
    g.stop(Status.INVALID)
    assert world.cancelled == []


# -- conditions -------------------------------------------------------------------------------
def test_holding_needs_both_the_blackboard_and_the_fingers():
    world = FakeWorld()
    holding = bound(make_node("Holding", "holding red", cube="red"), world)
    holding.tick_once()
    assert holding.status == Status.FAILURE and "empty" in holding.feedback_message
    put(HELD_KEY, "red")
    holding.tick_once()
    assert holding.status == Status.FAILURE and "fingers feel nothing" in holding.feedback_message
    world.arm.gripper.contact = True
    holding.tick_once()
    assert holding.status == Status.SUCCESS
    put(HELD_KEY, "blue")
    holding.tick_once()
    assert holding.status == Status.FAILURE and "holds blue" in holding.feedback_message


@pytest.mark.parametrize("offset, expected", [
    ((0.0, 0.0, CUBE_SIZE), Status.SUCCESS),
    ((0.006, 0.006, CUBE_SIZE + 0.009), Status.SUCCESS),   # 8.5 mm off, 9 mm high: inside 1 cm
    ((0.008, 0.008, CUBE_SIZE), Status.FAILURE),           # 11.3 mm apart horizontally
    ((0.0, 0.0, CUBE_SIZE + 0.012), Status.FAILURE),       # too high
    ((0.0, 0.0, 0.0), Status.FAILURE),                     # side by side at the same height
])
def test_on_checks_height_and_alignment(offset, expected):
    b = CubeEstimate("blue", np.array([0.2, 0.2, TABLE_Z]))
    put("/cubes/blue", b)
    put("/cubes/red", CubeEstimate("red", b.position + np.array(offset)))
    on = make_node("On", "red on blue?", a="{cubes/red}", b="{cubes/blue}")
    on.tick_once()
    assert on.status == expected, on.feedback_message


def test_on_without_an_estimate_fails_and_says_so():
    on = make_node("On", "red on blue?", a="{cubes/red}", b="{cubes/blue}")
    on.tick_once()
    assert on.status == Status.FAILURE and "no estimate" in on.feedback_message


def test_on_tolerance_is_a_port():
    b = CubeEstimate("blue", np.array([0.2, 0.2, TABLE_Z]))
    put("/cubes/blue", b)
    put("/cubes/red", CubeEstimate("red", b.position + np.array([0.015, 0.0, CUBE_SIZE])))
    on = make_node("On", "loose", a="{cubes/red}", b="{cubes/blue}", tolerance="0.02")
    on.tick_once()
    assert on.status == Status.SUCCESS


# -- compiled trees in the fake world ---------------------------------------------------------
def test_compiled_program_stacks_the_cubes():
    world = FakeWorld()
    _, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"])), world)
    assert status == Status.SUCCESS
    assert world.stack_order() == ["blue", "red", "green"]
    assert world.log[:3] == [("Search", "red"), ("Search", "blue"), ("Search", "green")]  # the survey
    # level 1 is not there yet (neither green at level 2 nor red at level 1 is seen): pick and carry red
    assert world.log[3:5] == [("SearchClear", "green"), ("SearchClear", "red")]
    assert [s for s, c in world.log][5:11] == ["Search", "TransportEmpty", "SearchPrecisely", "Grasp", "Search",
                                               "TransportLoaded"]
    assert world.starts("PutDown") == 0
    assert world.log[-1] == ("SearchClear", "green")  # the final look at the tower's top


def test_a_grasp_that_does_not_hold_is_searched_again_and_retried():
    world = FakeWorld()
    world.slip_first_grasp("red", times=2)
    _, status, _ = run(compile(order_to_therbligs(["blue", "red"]), max_grasp_attempts=3), world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red"]
    assert world.starts("Grasp", "red") == 3
    # every retry searched again from the top camera and refined again before grasping
    picks = [s for s, c in world.log if c == "red" and s != "SearchClear"][1:13]  # after the survey
    assert picks == ["Search", "TransportEmpty", "SearchPrecisely", "Grasp"] * 3


def test_grasp_retries_are_bounded_and_the_failure_says_why():
    world = FakeWorld()
    world.fail("Grasp", "red", "missed: the fingers closed to 0.0 cm on nothing", times=100)
    bt, status, _ = run(compile(order_to_therbligs(["blue", "red"]), max_grasp_attempts=3,
                                max_replace_attempts=2), world)
    assert status == Status.FAILURE
    assert world.starts("Grasp", "red") == 3 * 2 * 3  # grasps x carries x (1 build + 2 repairs)
    assert world.starts("TransportLoaded") == 0
    reason = failure_reason(bt.root)
    assert reason.startswith("G red: missed")
    carry = {n.name: n for n in bt.root.iterate()}["1 carry red to blue (2 attempts)"]
    assert "gave up after 2 attempts" in carry.feedback_message and "missed" in carry.feedback_message
    build = bt.root.children[1]
    assert "gave up after 3 attempts" in build.feedback_message and "G red: missed" in build.feedback_message


def test_a_cube_dropped_during_transport_is_found_again_and_replaced():
    world = FakeWorld()
    world.fail("TransportLoaded", "green", "dropped: green fell out of the hand during transport")
    _, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"])), world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red", "green"]
    assert world.starts("TransportLoaded", "green") == 2
    assert world.starts("Grasp", "green") == 2
    # after the drop, green was searched for again before the second grasp
    after_drop = world.log[[i for i, e in enumerate(world.log) if e == ("TransportLoaded", "green")][0] + 1:]
    assert after_drop[:2] == [("Search", "green"), ("TransportEmpty", "green")]


def test_after_a_drop_the_tree_lets_the_cube_settle_before_searching_again():
    world = FakeWorld(steps=1)
    world.fail("TransportLoaded", "red", "dropped: red fell out of the hand during transport")
    searched_at = []
    original = world.factory()["Search"]

    def timed_search(arm, colour, prior=None):
        searched_at.append((colour, world.clock))
        return original(arm, colour, prior)

    factory = {**world.factory(), "Search": timed_search}
    root = compile(order_to_therbligs(["blue", "red"]), settle_time=1.0)
    bt = bind(root, world.arm, skill_factory=factory)
    dropped_at = None
    while bt.root.status in (Status.INVALID, Status.RUNNING):
        bt.tick()
        if dropped_at is None and world.starts("TransportLoaded") == 1 and world.held is None:
            dropped_at = world.clock
        world.clock += 0.1
    assert bt.root.status == Status.SUCCESS
    red_searches = [t for c, t in searched_at if c == "red"]
    assert len(red_searches) == 3  # survey, first pick, the pick after the drop
    assert red_searches[-1] - dropped_at >= 1.0 - 1e-9


def test_a_cube_that_slides_off_after_release_is_replaced():
    world = FakeWorld()
    world.slides_off["red"] = 1
    _, status, _ = run(compile(order_to_therbligs(["blue", "red"])), world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red"]
    assert world.starts("Release", "red") == 2


def test_replacing_is_bounded():
    world = FakeWorld()
    world.fail("TransportLoaded", "red", "dropped: red is not in the hand", times=100)
    bt, status, _ = run(compile(order_to_therbligs(["blue", "red"]), max_replace_attempts=2, max_repairs=1), world)
    assert status == Status.FAILURE
    assert world.starts("TransportLoaded", "red") == 2 * 2
    assert failure_reason(bt.root).startswith("TL red->blue: dropped")


def test_without_the_placement_check_the_final_look_at_the_tower_still_notices_a_slid_off_cube():
    world = FakeWorld()
    world.slides_off["red"] = 1
    bt, status, _ = run(compile(order_to_therbligs(["blue", "red"]), check_placement=False), world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red"]
    assert world.starts("Release", "red") == 2
    build = bt.root.children[1]
    assert build.failures == 1


def test_without_any_check_a_slid_off_cube_goes_unnoticed():
    world = FakeWorld()
    world.slides_off["red"] = 1
    _, status, _ = run(compile(order_to_therbligs(["blue", "red"]), check_placement=False, max_repairs=0), world)
    assert status == Status.FAILURE  # the tower check says what the placement check did not look at
    world = FakeWorld()
    world.slides_off["red"] = 1
    root = compile(order_to_therbligs(["blue", "red"]), check_placement=False)
    tower_check = root.children[1].children[0].children[-1]
    root.children[1].children[0].remove_child(tower_check)
    _, status, _ = run(root, world)
    assert status == Status.SUCCESS  # the tree believes it is done ...
    assert world.stack_order() != ["blue", "red"]  # ... but the world says otherwise


# -- the tower: checks, put back, repair ------------------------------------------------------
def test_a_target_knocked_away_during_transport_sends_the_held_cube_back_and_the_tower_is_rebuilt():
    world = FakeWorld()
    world.knock_when("TransportLoaded", "red", "green", (0.35, -0.25))  # far: the wrist camera misses it
    bt, status, _ = run(compile(order_to_therbligs(["blue", "green", "red"])), world)
    assert world.knocked == [("green", "TransportLoaded")]
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "green", "red"]
    assert world.starts("PutDown", "red") == 1
    assert world.starts("Release", "green") == 2 and world.starts("Release", "red") == 1
    put_down = world.log.index(("PutDown", "red"))
    assert ("Release", "red") not in world.log[:put_down]  # red never went onto the displaced green
    build = bt.root.children[1]
    assert build.failures == 1 and "SHP green" in build.last_failure


def test_a_target_knocked_off_but_still_in_view_is_seen_below_its_level():
    world = FakeWorld()
    world.knock_when("TransportLoaded", "red", "green", (0.20, 0.27))  # 7 cm from blue: the wrist camera sees it
    bt, status, _ = run(compile(order_to_therbligs(["blue", "green", "red"])), world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "green", "red"]
    assert world.starts("PutDown", "red") == 1
    assert "green at level 1 on blue?: green is not at level 1" in bt.root.children[1].last_failure


def test_intact_levels_pass_by_a_look_alone_during_a_repair():
    world = FakeWorld()
    world.slides_off["green"] = 1  # the top cube slides off once: level 1 stays
    _, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"])), world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red", "green"]
    assert world.starts("Grasp", "red") == 1 and world.starts("Release", "red") == 1  # not moved again
    assert world.starts("Release", "green") == 2


def test_a_placed_tower_is_not_touched_again():
    world = FakeWorld()
    world.cubes["red"] = world.cubes["blue"] + np.array([0.0, 0.0, CUBE_SIZE])  # someone already did level 1
    _, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"])), world)
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red", "green"]
    assert world.starts("Grasp", "red") == 0 and world.starts("Release", "green") == 1


def test_repairs_are_bounded_and_say_why():
    world = FakeWorld()
    world.slides_off["red"] = 100
    bt, status, _ = run(compile(order_to_therbligs(["blue", "red"]), max_repairs=2), world)
    assert status == Status.FAILURE
    assert world.starts("Release", "red") == 3
    assert "gave up after 3 attempts" in bt.root.children[1].feedback_message
    assert failure_reason(bt.root).startswith("SHP red (check): red cube not visible")  # it slid far off


# -- AtLevel, SearchClear, PutDown ------------------------------------------------------------
@pytest.mark.parametrize("offset, source, expected, says", [
    ((0.0, 0.0, 2 * CUBE_SIZE), "top", Status.SUCCESS, "at level 2"),
    ((0.02, 0.0, 2 * CUBE_SIZE + 0.008), "wrist", Status.SUCCESS, "offset 2.0 cm"),  # over the base's face
    ((0.0, 0.0, CUBE_SIZE), "top", Status.FAILURE, "5.0 cm above blue, expected 10.0"),
    ((0.03, 0.0, 2 * CUBE_SIZE), "top", Status.FAILURE, "3.0 cm beside it"),
    ((0.0, 0.0, 2 * CUBE_SIZE), "memory", Status.FAILURE, "from memory"),
])
def test_at_level_needs_a_sighting_at_the_right_height_over_the_base(offset, source, expected, says):
    b = CubeEstimate("blue", np.array([0.2, 0.2, TABLE_Z]))
    put("/cubes/blue", b)
    put("/cubes/red", CubeEstimate("red", b.position + np.array(offset), source=source))
    at = make_node("AtLevel", "red at level 2 on blue?", cube="{cubes/red}", base="{cubes/blue}", level="2")
    at.tick_once()
    assert at.status == expected and says in at.feedback_message


def test_at_level_without_an_estimate_fails_and_says_so():
    at = make_node("AtLevel", "red at level 1?", cube="{cubes/red}", base="{cubes/blue}", level="1")
    at.tick_once()
    assert at.status == Status.FAILURE and "no estimate" in at.feedback_message


class _ArmWithJoints:
    def __init__(self, q):
        self.q = np.array(q, dtype=float)

    def joint_positions(self):
        return self.q.copy()


def test_search_clear_parks_where_the_arm_was_set_up_and_writes_a_fresh_estimate():
    world = FakeWorld(steps=1)
    sh = make_node("SearchClear", "SH red (look)", colour="red", estimate="{cubes/red}")
    arm = _ArmWithJoints([0.1, -1.0, 1.0, 0.0, 0.5, 0.0])
    sh.setup(arm=arm, skill_factory=world.factory())
    arm.q[:] = 0.0  # the arm moves on; the park pose stays the one it was set up in
    np.testing.assert_allclose(sh.park, [0.1, -1.0, 1.0, 0.0, 0.5, 0.0])
    sh.setup(park=[0.0] * 6)
    np.testing.assert_allclose(sh.park, 0.0)
    sh.arm = world.arm
    tick_until(sh, Status.SUCCESS)
    assert sh.skill.park is sh.park and blackboard_value("/cubes/red").source == "top"


def test_put_down_empties_the_hand_and_sets_the_cube_on_the_table():
    world = FakeWorld(steps=1)
    world.held, world.arm.gripper.contact = "red", True
    put(HELD_KEY, "red")
    put("/cubes/red", CubeEstimate("red", np.array([0.3, 0.1, TABLE_Z]), source="wrist"))
    down = bound(make_node("PutDown", "put red back", colour="red", at="{cubes/red}"), world)
    tick_until(down, Status.SUCCESS)
    assert blackboard_value(HELD_KEY) is None and world.held is None
    np.testing.assert_allclose(world.cubes["red"], [0.3, 0.1, TABLE_Z])


def test_the_last_look_waits_for_the_tower_to_come_to_rest():
    # the top cube's release leaves the tower swaying: it looks intact for a moment, then falls
    world = FakeWorld()
    world.fall_after("Release", "green", "green", (0.35, -0.05), delay=0.8)
    _, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"])), world)
    for _ in range(10):  # the world settles before it is judged
        world.advance()
    assert world.knocked == [("green", "falling")]
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red", "green"]  # seen fallen: rebuilt
    assert world.starts("Release", "green") == 2


def test_without_the_wait_a_tower_that_falls_after_the_last_look_is_believed():
    # what the wait is for: with no settle time the tree ends before the fall, believing a tower the world lost
    world = FakeWorld()
    world.fall_after("Release", "green", "green", (0.35, -0.05), delay=0.8)
    _, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"]), settle_time=0), world)
    for _ in range(10):  # the world settles before it is judged
        world.advance()
    assert status == Status.SUCCESS and world.stack_order() == ["blue", "red"]
