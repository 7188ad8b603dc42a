"""The testing kit itself: its fakes behave as the robot interface says, its ticking and
assertions pass on what is so and fail, drawing the tree, on what is not."""

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.bt.timing import Timeout
from planners.compile import compile, make_node
from planners.therbligs import order_to_therbligs
from planners.xml_io import to_xml
from skills.errors import ConfigurationError
from skills.mobile_base import MobileBase
from skills.perception import locate_cube
from skills.robot import Arm, Camera
from skills.velocity import DriveAtVelocity
from therblig.testing import (ANY, SLIP, FakeWorld, Scripted, assert_blackboard, assert_events_in_order,
                              assert_failure_reason, assert_not_ran, assert_ran, assert_status, bind_to_fakes,
                              blackboard_value, count_ticks, describe, find_node, load_program, run_events,
                              run_program, sample_stream, tick_n, tick_until)

pytestmark = pytest.mark.usefixtures("blackboard")


def sequence(*leaves, memory=True):
    return py_trees.composites.Sequence("seq", memory=memory, children=list(leaves))


# -- ticking ----------------------------------------------------------------------------------
def test_tick_until_returns_the_ticks_it_took():
    assert tick_until(sequence(Scripted("a", "S"), Scripted("b", "RRS")), Status.SUCCESS) == 3


def test_tick_until_fails_at_once_with_the_tree_drawn_when_the_root_ends_otherwise():
    b = Scripted("b", "RF")
    b.feedback_message = "gripper jammed"
    root = sequence(Scripted("a", "S"), b)
    with pytest.raises(AssertionError) as caught:
        tick_until(root, Status.SUCCESS, max_ticks=50)
    text = str(caught.value)
    assert "'seq' ended FAILURE after 2 ticks, expected SUCCESS" in text
    assert "b [✕]" in text and "b: gripper jammed" in text and b.ticks == 2


def test_tick_until_gives_up_after_max_ticks_and_says_what_still_runs():
    with pytest.raises(AssertionError, match=r"still RUNNING after 5 ticks(.|\n)*b \[\*\]"):
        tick_until(sequence(Scripted("a", "S"), Scripted("b", "R")), Status.SUCCESS, max_ticks=5)


def test_tick_n_moves_the_clock_only_between_ticks(manual_clock):
    tree = py_trees.trees.BehaviourTree(Timeout(Scripted("work", "R"), "limit", msec=300))
    tree.setup(clock=manual_clock)
    statuses = tick_n(tree, 5, between=lambda: manual_clock.advance(0.1))
    assert statuses == [Status.RUNNING] * 3 + [Status.FAILURE, Status.RUNNING]  # then it starts over
    assert manual_clock.now() == pytest.approx(0.5)


# -- assertions on the tree ---------------------------------------------------------------------
def test_a_tick_counter_tells_ticks_from_starts():
    log = []
    flaky = Scripted("flaky", "RF", log)  # RUNNING once, then FAILURE at every later tick
    tree = py_trees.trees.BehaviourTree(py_trees.decorators.Retry("retry", flaky, num_failures=5))
    counter = count_ticks(tree)
    tick_n(tree, 4)
    # started at tick 1 (RUNNING, fails at tick 2), restarted by the retry at ticks 3 and 4
    assert counter.ticks["flaky"] == 4 and counter.starts["flaky"] == 3
    assert log.count("start flaky") == 3  # the counter agrees with the leaf's own life
    assert counter.ran == ["retry", "flaky"]
    assert_ran(counter, "flaky", starts=3, ticks=4)
    with pytest.raises(AssertionError, match="started 3 times, expected 1"):
        assert_ran(counter, "flaky", starts=1)
    with pytest.raises(AssertionError, match="'flaky' ran"):
        assert_not_ran(counter, "flaky")
    with pytest.raises(AssertionError, match="'ghost' never ran"):
        assert_ran(counter, "ghost")


def test_nodes_are_found_by_name_and_a_wrong_name_lists_the_real_ones():
    root = sequence(Scripted("a", "S"), Scripted("b", "S"))
    assert find_node(root, "b") is root.children[1]
    with pytest.raises(AssertionError, match="no node called 'c' in 'seq'; its nodes are 'seq', 'a', 'b'"):
        find_node(root, "c")
    with pytest.raises(AssertionError, match="2 nodes are called 'a'"):
        find_node(sequence(Scripted("a", "S"), Scripted("a", "S")), "a")


def test_assert_status_reads_the_node_and_shows_the_tree_when_wrong():
    root = sequence(Scripted("a", "S"), Scripted("b", "R"))
    tick_n(root, 1)
    assert_status(root, "b", Status.RUNNING)
    with pytest.raises(AssertionError, match="'a' is SUCCESS, expected FAILURE"):
        assert_status(root, "a", Status.FAILURE)


def test_blackboard_assertions(blackboard):
    blackboard.set("/held", "red")
    assert blackboard_value("held") == "red" and blackboard_value("/held") == "red"
    assert_blackboard("held", "red")
    assert_blackboard("/held", ANY)
    with pytest.raises(AssertionError, match="'/held' is 'red', expected 'blue'"):
        assert_blackboard("held", "blue")
    with pytest.raises(AssertionError, match="no '/cubes/red'; its keys are \\['/held'\\]"):
        blackboard_value("cubes/red")
    assert blackboard_value("cubes/red", default=None) is None


# -- the fakes ----------------------------------------------------------------------------------
def test_the_fakes_implement_the_robot_interfaces(fake_arm, fake_camera, fake_base):
    assert isinstance(fake_camera, Camera) and isinstance(fake_base, MobileBase)
    missing = [m for m in ("forward_kinematics", "inverse_kinematics") if not hasattr(fake_arm, m)]
    assert missing == ["forward_kinematics", "inverse_kinematics"]  # documented: no kinematics
    assert not isinstance(fake_arm, Arm)
    assert fake_arm.limits.dof == len(fake_arm.joint_names) == 6


def test_the_fake_camera_shows_each_cube_where_the_world_has_it_to_the_real_perception(fake_world, fake_camera):
    fake_world.place("red", (0.25, -0.05))
    image = fake_camera.capture()
    for colour, truth in fake_world.cubes.items():
        found = locate_cube(image, colour).position
        assert np.linalg.norm(found - truth) < 0.005, colour  # within half a centimetre (pixels are 4 mm)


def test_a_hidden_cube_is_seen_by_no_camera(fake_world, fake_camera):
    fake_world.hide("red")
    with pytest.raises(Exception, match="red cube not visible"):
        locate_cube(fake_camera.capture(), "red")
    tree = bind_to_fakes(make_node("SearchPrecisely", "SHP red", colour="red", estimate="{cubes/red}",
                                   refined="{cubes/red}"), fake_world)
    py_trees.blackboard.Blackboard.set("/cubes/red", fake_world.estimate("red", "top"))
    tick_until(tree, Status.FAILURE, between=fake_world.advance)
    assert_failure_reason(tree, "not visible to the wrist camera")
    fake_world.show("red")
    tick_until(tree, Status.SUCCESS, between=fake_world.advance)


def test_the_first_grasp_slips_and_the_next_holds(fake_world, blackboard):
    fake_world.slip_first_grasp("red")
    tree = bind_to_fakes(make_node("Grasp", "G red", colour="red", estimate="{cubes/red}"), fake_world)
    blackboard.set("/cubes/red", fake_world.estimate("red", "wrist"))  # after binding: it forgets old beliefs
    tick_until(tree, Status.FAILURE, between=fake_world.advance)
    assert_failure_reason(tree, SLIP)
    assert fake_world.held is None and fake_world.cubes["red"][2] == pytest.approx(0.025)
    tick_until(tree, Status.SUCCESS, between=fake_world.advance)
    assert fake_world.held == "red" and fake_world.starts("Grasp", "red") == 2


@pytest.mark.parametrize("steps", [1, 5])
def test_a_motion_takes_the_scripted_number_of_ticks(steps):
    world = FakeWorld(steps=steps)
    tree = bind_to_fakes(make_node("Search", "SH red", colour="red", estimate="{cubes/red}"), world)
    assert tick_until(tree, Status.SUCCESS, between=world.advance) == steps


def test_scripting_an_unknown_skill_or_cube_is_refused(fake_world):
    with pytest.raises(ConfigurationError, match="no fake skill 'Grab'"):
        fake_world.fail("Grab", "red", "why")
    with pytest.raises(ConfigurationError, match="no 'purple' cube"):
        fake_world.hide("purple")


def test_the_fake_base_drives_at_the_commanded_velocity_and_stops(fake_base):
    drive = DriveAtVelocity(fake_base, (0.4, 0.0))
    drive.start()
    for _ in range(40):  # 4 s
        assert drive.step().status.name == "RUNNING"
        fake_base.step(0.1)
    assert fake_base.velocity()[0] == pytest.approx(0.4)
    x_before = fake_base.pose().x
    assert 1.0 < x_before < 1.6 and abs(fake_base.pose().y) < 1e-9
    drive.cancel()
    for _ in range(30):
        fake_base.step(0.1)
    assert fake_base.stops == 1 and np.allclose(fake_base.velocity(), 0.0, atol=1e-6)
    assert fake_base.pose().x > x_before  # it braked within its limits, not at once


def test_the_fake_base_reads_the_obstacle_it_is_told_of(fake_base):
    assert np.all(fake_base.ranges().ranges == fake_base.max_range)
    fake_base.see_obstacle(0.4)
    assert np.all(fake_base.ranges().ranges == 0.4)
    with pytest.raises(ConfigurationError):
        fake_base.see_obstacle(-1.0)


def test_a_sample_stream_has_a_gap_and_is_the_same_every_time():
    stream = sample_stream(rate=50.0, duration=2.0, dim=3, gap=(0.5, 0.9), seed=1)
    times = np.array([t for t, _ in stream])
    assert len(stream) == 100 - 20 and np.all(np.diff(times) > 0)
    assert not np.any((times >= 0.5) & (times < 0.9))
    assert np.max(np.diff(times)) == pytest.approx(0.42)  # the jump over the gap
    again = sample_stream(rate=50.0, duration=2.0, dim=3, gap=(0.5, 0.9), seed=1)
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(stream, again)) and stream[0][1].shape == (3,)


# -- programs against fakes, and their run logs ---------------------------------------------------
def test_an_exported_program_runs_against_the_fakes_and_its_log_tells_the_order(fake_world, tmp_path):
    xml = to_xml(compile(order_to_therbligs(["blue", "red"])))
    fake_world.fail("TransportLoaded", "red", "dropped: red fell out of the hand during transport")
    run = run_program(xml, fake_world, log=tmp_path / "run.jsonl")
    assert run.status == Status.SUCCESS and fake_world.stack_order() == ["blue", "red"]
    assert_events_in_order(run.log, [("TL red->blue", "FAILURE"), ("SH red", "SUCCESS"), ("G red", "SUCCESS"),
                                     ("TL red->blue", "SUCCESS")])
    with pytest.raises(AssertionError, match="no TL red->blue→FAILURE after"):
        assert_events_in_order(run.log, [("TL red->blue", "SUCCESS"), ("TL red->blue", "FAILURE")])
    assert run_events(run.log)[0][0] == 1 and run.counter.starts["TL red->blue"] == 2


def test_a_program_file_loads_through_the_public_import(tmp_path):
    path = tmp_path / "p.xml"
    path.write_text(to_xml(compile(order_to_therbligs(["blue", "red"]))))
    assert [n.name for n in load_program(path).iterate()] == [n.name for n in load_program(path.read_text()).iterate()]


def test_a_program_that_never_ends_is_reported_with_its_tree(fake_world):
    with pytest.raises(AssertionError, match=r"still running after 5 ticks(.|\n)*SH red"):
        run_program(make_node("Search", "SH red", colour="red", estimate="{cubes/red}"), FakeWorld(steps=10),
                    max_ticks=5)


def test_describe_names_why_failed_nodes_failed():
    leaf = Scripted("G red", "F")
    leaf.feedback_message = "not held: slipped"
    tick_n(leaf, 1)
    assert describe(leaf).endswith("failures:\n  G red: not held: slipped")


def test_the_fake_rig_shows_its_marker_where_it_is_told_and_nothing_when_hidden(fake_rig):
    from skills.endoscope import CameraRig, detect_marker
    from therblig.testing.endoscope import MAGENTA

    assert isinstance(fake_rig, CameraRig)
    fake_rig.blob = (40.0, 30.0)
    seen = detect_marker(fake_rig.frame(), MAGENTA)
    assert seen is not None and abs(seen.u - 40.0) < 1.0 and abs(seen.v - 30.0) < 1.0
    fake_rig.blob = None
    assert detect_marker(fake_rig.frame(), MAGENTA) is None
