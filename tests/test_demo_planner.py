"""Spatial and temporal rules (§5.3): recognised frames -> therbligs with cubes, or a refusal."""

import numpy as np
import pytest

from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.recogniser import Observations
from planners.demonstration import (SPATIAL_RULES, DemonstrationError, DemonstrationPlanner, SpatialRules,
                                    _displacements, _runs, _seen_whole, resting_on_limit, to_program)
from planners.therbligs import Therblig, TherbligKind, stack_order_from_therbligs

MPP = 0.0025     # metres per pixel
HAND_RADIUS = 12  # pixels from the hand centre to its fingertips, in this toy world


class ToyDemo:
    """Frames of a 2-D toy world: a hand (centre, shape) and cubes seen from above."""

    def __init__(self, cubes):
        self.cubes = {k: np.array(v, float) for k, v in cubes.items()}
        self.rows = []

    def frames(self, shape, hand_from, hand_to, n, carry=None, hide=(), undetermined=False):
        for i in range(n):
            s = (i + 1) / n
            hand = (1 - s) * np.asarray(hand_from, float) + s * np.asarray(hand_to, float)
            if carry:
                self.cubes[carry] = hand + [0, -HAND_RADIUS]
            self.rows.append((shape, hand.copy(), {k: v.copy() for k, v in self.cubes.items()},
                              set(hide), undetermined))
        return self

    def observations(self):
        n = len(self.rows)
        names = list(self.cubes)
        shapes = np.array([-1 if u else HAND_SHAPES.index(s) for s, _, _, _, u in self.rows])
        hand = np.array([h for _, h, _, _, _ in self.rows])
        centre = {k: np.full((n, 2), np.nan) for k in names}
        gap = {k: np.full(n, np.nan) for k in names}
        for t, (_, h, cubes, hidden, _) in enumerate(self.rows):
            for k in names:
                if k in hidden:
                    continue
                centre[k][t] = cubes[k]
                gap[k][t] = max(0.0, np.linalg.norm(cubes[k] - h) - HAND_RADIUS)
        scores = np.full((n, 7), np.nan)
        return Observations(np.arange(n) / 15.0, shapes, scores, hand, [None] * n, centre, gap, MPP)


def pick_and_place(demo, cube, onto, start, stack_offset=(0, 0), hide_during_carry=False,
                   skip_release=False, undetermined_pick=False, placed_offset=(0, 0)):
    """TE to ``cube``, G, TL to ``onto``, R, retreat: the toy version of the demonstrator."""
    c = demo.cubes[cube]
    above = c + [0, HAND_RADIUS]
    target = demo.cubes[onto] + np.asarray(stack_offset) + [0, HAND_RADIUS]
    demo.frames("open", start, start, 3)
    demo.frames("reach", start, above, 8)
    demo.frames("pregrasp", above, above, 4)
    if undetermined_pick:
        demo.frames("hold", above, target, 14, carry=cube, undetermined=True)
        demo.cubes[cube] = demo.cubes[onto].copy()
    else:
        demo.frames("pinch", above, above, 5)
        demo.frames("hold", above, target, 14, carry=cube, hide=(cube,) if hide_during_carry else ())
        if skip_release:
            return demo
        demo.cubes[cube] = demo.cubes[onto] + placed_offset   # it now sits on top (off centre by placed_offset)
    demo.frames("release", target, target, 4)
    demo.frames("open", target, target + [0, -40], 6)
    return demo


def toy_cubes():
    return {"blue": (60, 60), "green": (140, 70), "red": (100, 140)}


def test_table_13_covers_every_shape_and_situation():
    for shape, rules in SPATIAL_RULES.items():
        assert set(rules) == {"moving", "near", "carried", "unknown", "free"}, shape
        assert all(rules.values()), shape


def test_one_pick_and_place_becomes_te_g_tl_r_with_its_cubes():
    demo = pick_and_place(ToyDemo(toy_cubes()), "green", "blue", start=(100, 190))
    reading = DemonstrationPlanner().read(demo.observations())
    got = [(t.kind, t.obj, t.target) for t in reading.therbligs]
    assert got == [("TE", "green", None), ("G", "green", None), ("TL", "green", "blue"), ("R", "green", "blue")]
    # the program's own vocabulary, each therblig with the frames it was seen in
    assert reading.therbligs == [Therblig(TherbligKind.TE, "green"), Therblig(TherbligKind.G, "green"),
                                 Therblig(TherbligKind.TL, "green", "blue"), Therblig(TherbligKind.R, "green", "blue")]
    frames = [(t.first_frame, t.last_frame) for t in reading.therbligs]
    assert all(a <= b < c for (a, b), (c, _) in zip(frames, frames[1:]))
    assert stack_order_from_therbligs(reading.therbligs) == ["blue", "green"]
    assert reading.observed_order == ["blue", "green"]


def test_two_picks_build_the_demonstrated_stack_and_a_valid_program():
    demo = ToyDemo(toy_cubes())
    pick_and_place(demo, "red", "green", start=(100, 190))
    pick_and_place(demo, "blue", "red", start=(120, 150))
    reading = DemonstrationPlanner().read(demo.observations())
    assert stack_order_from_therbligs(reading.therbligs) == ["green", "red", "blue"]
    program = [str(t) for t in to_program(reading)]
    assert program == ["TE red", "G red", "TL red->green", "R red on green",
                       "TE blue", "G blue", "TL blue->red", "R blue on red"]


def test_an_open_hand_after_a_grasp_is_read_as_release_not_transport_empty():
    # Fig. 19: from G the candidates TE/R of an open hand near the cube resolve to R
    demo = ToyDemo(toy_cubes())
    demo.frames("reach", (60, 190), (60, 72), 6)
    demo.frames("pinch", (60, 72), (60, 72), 4)
    demo.frames("open", (60, 72), (60, 72), 4)
    planner = DemonstrationPlanner()
    obs = demo.observations()
    states, _, _ = planner.track(obs, planner.rules.situations(obs)[0])
    assert states[-1] == "R" and "TE" not in states[10:]


def test_a_carry_hidden_by_the_hand_is_still_one_carry():
    demo = pick_and_place(ToyDemo(toy_cubes()), "green", "blue", start=(100, 190), hide_during_carry=True)
    reading = DemonstrationPlanner().read(demo.observations())
    assert [t.kind for t in reading.therbligs] == ["TE", "G", "TL", "R"]
    assert reading.therbligs[2].target == "blue"


def test_a_grasp_never_released_is_refused_with_where():
    demo = pick_and_place(ToyDemo(toy_cubes()), "green", "blue", start=(100, 190), skip_release=True)
    with pytest.raises(DemonstrationError) as err:
        DemonstrationPlanner().read(demo.observations())
    text = " ".join(err.value.problems)
    assert "green grasped but never released" in text
    assert "rule: a program ends with an empty hand" in text  # the one therblig grammar said so
    assert "frames" in text


def test_an_undetermined_stretch_that_hides_a_pick_is_refused():
    demo = pick_and_place(ToyDemo(toy_cubes()), "green", "blue", start=(100, 190), undetermined_pick=True)
    with pytest.raises(DemonstrationError) as err:
        DemonstrationPlanner().read(demo.observations())
    text = " ".join(err.value.problems)
    assert "green moved" in text and "undetermined" in text


def test_a_cube_released_on_the_desk_is_refused():
    demo = ToyDemo(toy_cubes())
    c = demo.cubes["green"] + [0, HAND_RADIUS]
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("pinch", c, c, 5)
    demo.frames("hold", c, (100, 30), 12, carry="green")
    demo.frames("release", (100, 30), (100, 30), 4)
    demo.frames("open", (100, 30), (100, 10), 5)
    with pytest.raises(DemonstrationError, match="released on the desk"):
        DemonstrationPlanner().read(demo.observations())


def test_frames_no_rule_explains_are_refused_with_the_rule_they_break():
    demo = ToyDemo(toy_cubes())
    c = demo.cubes["green"] + [0, HAND_RADIUS]
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("pinch", c, c, 5)
    demo.frames("hold", c, (100, 60), 6, carry="green")
    n = DemonstrationPlanner().max_unexplained + 2
    demo.frames("point", (100, 60), (100, 60), n)   # pointing while carrying: no therblig fits
    with pytest.raises(DemonstrationError, match="cannot follow TL"):
        DemonstrationPlanner().read(demo.observations())


def test_a_demonstration_without_a_hand_is_refused():
    demo = ToyDemo(toy_cubes())
    demo.frames("open", (0, 0), (0, 0), 5, undetermined=True)
    with pytest.raises(DemonstrationError, match="no therbligs"):
        DemonstrationPlanner().read(demo.observations())


def test_two_misread_frames_near_a_cube_do_not_switch_a_reach_into_a_grasp():
    # a transitive open -> point read confidently as pinch for two frames: G could never
    # return to TE (Fig. 19), so the machine waits for min_run agreeing frames
    demo = ToyDemo(toy_cubes())
    c = demo.cubes["green"] + [0, HAND_RADIUS]
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("pinch", c, c, 2)
    demo.frames("point", c, (100, 150), 8)
    planner = DemonstrationPlanner()
    assert planner.min_run > 2
    obs = demo.observations()
    states, _, problems = planner.track(obs, planner.rules.situations(obs)[0])
    assert set(states) == {"TE"} and not problems


def test_the_resting_limit_splits_a_cube_on_another_from_two_cubes_side_by_side():
    # on another: centre within the top face (at most a half diagonal off); side by side on
    # the desk: centres at least one edge apart; the limit lies between, for any cube size
    for edge in (0.03, 0.05, 0.08):
        assert edge / np.sqrt(2) < resting_on_limit(edge) < edge
    assert SpatialRules().resting_m == pytest.approx(resting_on_limit(0.05))
    assert SpatialRules(cube_m=0.04).resting_m == pytest.approx(resting_on_limit(0.04))
    assert SpatialRules(place_m=0.02).resting_m == 0.02


def off_centre(metres):
    return np.array([1.0, 1.0]) / np.sqrt(2) * metres / MPP      # along the diagonal, in pixels


def test_a_cube_released_off_centre_but_over_the_top_face_rests_on_the_cube_below():
    demo = pick_and_place(ToyDemo(toy_cubes()), "green", "blue", start=(100, 190), placed_offset=off_centre(0.034))
    reading = DemonstrationPlanner().read(demo.observations())
    assert stack_order_from_therbligs(reading.therbligs) == ["blue", "green"]


def test_a_cube_released_beside_another_is_on_the_desk_and_refused():
    demo = pick_and_place(ToyDemo(toy_cubes()), "green", "blue", start=(100, 190), placed_offset=off_centre(0.052))
    with pytest.raises(DemonstrationError, match="released on the desk"):
        DemonstrationPlanner().read(demo.observations())


def test_where_cubes_rest_is_measured_with_the_hand_away_from_them():
    # while the hand and the carried cube cover part of a cube, its visible part's centre is
    # pulled away (here 3.5 cm each, opposite ways): the cube below is read where it rested
    # before the grasp, the released cube once the hand is more than near_m away
    demo = pick_and_place(ToyDemo(toy_cubes()), "green", "blue", start=(100, 190))
    away = demo.rows[-1][1]
    demo.frames("open", away, away + [0, -30], 8)
    obs = demo.observations()
    rules = SpatialRules()
    for name, pull in (("blue", 0.035), ("green", -0.035)):
        covered = np.flatnonzero(obs.cube_gap_px[name] * MPP <= rules.near_m)
        assert len(covered) and covered[-1] < len(obs.shapes) - rules.settle_frames
        obs.cube_centre[name][covered] += off_centre(pull)
    reading = DemonstrationPlanner(rules).read(obs)
    assert stack_order_from_therbligs(reading.therbligs) == ["blue", "green"]


def test_a_cube_the_carry_passes_over_is_not_taken_for_the_hidden_cube_grasped():
    # demo cube-stacking seed 13: red, hidden in the hand all through its carry, goes onto
    # green on blue; blue, seen only as slivers beside green, "moves" 2 cm as the hand and
    # red cover one sliver after the other.  The grasped cube is the one the hand was near.
    demo = ToyDemo(toy_cubes())
    pick_and_place(demo, "green", "blue", start=(100, 190))
    first = len(demo.rows)
    pick_and_place(demo, "red", "green", start=(120, 150), hide_during_carry=True)
    obs = demo.observations()
    obs.cube_pixels = {k: np.where(np.isnan(c[:, 0]), 0, 400) for k, c in obs.cube_centre.items()}
    obs.cube_pixels["blue"][first - 10:] = 30            # under green: slivers of its sides
    carry = [t for t in range(first, len(demo.rows)) if demo.rows[t][0] == "hold"]
    letting_go = [t for t in range(first, len(demo.rows)) if demo.rows[t][0] == "release"]
    obs.cube_centre["red"][letting_go] = np.nan                  # still under the opening hand
    obs.cube_centre["blue"][carry[len(carry) // 2]:letting_go[-1] + 1] += [8.0, 0.0]   # 2 cm: a sliver's jump
    reading = DemonstrationPlanner().read(obs)
    assert [str(t) for t in to_program(reading)][4:] == ["TE red", "G red", "TL red->green", "R red on green"]
    assert stack_order_from_therbligs(reading.therbligs) == ["blue", "green", "red"]


def _reach_and_pinch(demo, c, pinch_frames=5):
    """The teacher's open hand comes in from the teacher's side, reaches the cube at ``c`` and
    pinches it (the opening of every toy pick below)."""
    demo.frames("open", (100, 190), (100, 190), 3)
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("pregrasp", c, c, 4)
    demo.frames("pinch", c, c, pinch_frames)


def _hold_misread_at_the_edge(placed_offset=(0.0, 0.0)):
    """A carry whose hold, at the image's edge (the pads), is read as release and then reach for
    two thirds of a second while the hand pauses mid-carry: frame by frame, TL -> R -> TE, and
    the carry that goes on cannot follow TE (bench tasks, development seed 20, 3 cubes on pads,
    where the misread frames lay just before the true release; an opening hand near a cube now
    also allows TE, so the misreading is followed here by more of the carry)."""
    demo = ToyDemo(toy_cubes())
    c, target = demo.cubes["green"] + [0, HAND_RADIUS], demo.cubes["blue"] + [0, HAND_RADIUS]
    mid = (c + target) / 2
    _reach_and_pinch(demo, c)
    demo.frames("hold", c, mid, 8, carry="green")
    demo.frames("release", mid, mid, 5, carry="green")      # misread hold, the hand paused
    demo.frames("reach", mid, mid, 5, carry="green")        # misread hold
    demo.frames("hold", mid, target, 14, carry="green")
    demo.cubes["green"] = demo.cubes["blue"] + placed_offset
    demo.frames("release", target, target, 5)
    demo.frames("open", target, target + [0, -40], 6)
    return demo


def test_a_hold_misread_as_release_then_reach_is_read_again_as_a_whole():
    planner = DemonstrationPlanner()
    obs = _hold_misread_at_the_edge().observations()
    _, _, problems = planner.track(obs, planner.rules.situations(obs)[0])
    assert problems and "cannot follow TE" in problems[0]       # frame by frame: stuck after the misreading
    reading = planner.read(obs)                                 # the whole demonstration: one pick and place
    assert [str(t) for t in reading.therbligs] == ["TE green", "G green", "TL green->blue", "R green on blue"]
    states, _, problems = planner.decode(obs, planner.rules.situations(obs)[0])
    assert not problems and states.index("R") > states.index("TL")
    assert [k for k, _, _ in _runs(states)] == ["TE", "G", "TL", "R", "TE"]


def test_a_second_reading_that_does_not_add_up_leaves_the_first_refusal():
    # read as a whole, green is released beside blue, on the desk: no program, the first refusal stands
    planner = DemonstrationPlanner()
    obs = _hold_misread_at_the_edge(placed_offset=off_centre(0.052)).observations()
    with pytest.raises(DemonstrationError, match="released on the desk"):
        planner._read_states(obs, *planner.rules.situations(obs), *planner.decode(obs, planner.rules.situations(obs)[0]))
    with pytest.raises(DemonstrationError, match="cannot follow TE"):
        planner.read(obs)


def test_a_short_carry_whose_cube_hides_in_the_hand_mid_way_is_still_a_carry():
    # development seed 25, two cubes 12 cm apart: the carry shows "moving" in few frames, one
    # of them with the cube hidden in the hand (G, TL or R could be); that frame must not undo
    # the switch to TL, else the grasp is released with no carry ("has not been carried")
    demo = ToyDemo({"green": (90, 118), "red": (109, 70), "blue": (40, 40)})
    c, target = demo.cubes["green"] + [0, HAND_RADIUS], demo.cubes["red"] + [0, HAND_RADIUS]
    _reach_and_pinch(demo, c)
    demo.frames("hold", c, c, 6, carry="green")
    here = c
    for k, s in enumerate(np.linspace(0, 1, 9)[1:]):
        step = c + (target - c) * s
        demo.frames("hold", here, step, 1, carry="green", hide=("green",) if k == 4 else ())
        here = step
    demo.frames("hold", target, target, 6, carry="green")
    demo.cubes["green"] = demo.cubes["red"].copy()
    demo.frames("release", target, target, 6)
    demo.frames("open", target, target + [0, -40], 6)
    obs = demo.observations()
    planner = DemonstrationPlanner()
    assert "unknown" in planner.rules.situations(obs)[0][25:40]
    reading = planner.read(obs)
    assert [str(t) for t in reading.therbligs] == ["TE green", "G green", "TL green->red", "R green on red"]


def test_a_grasp_released_far_from_where_it_was_grasped_was_carried():
    # development seed 25, five cubes: the carried cube never showed "moving" (here: a carry
    # too slow for the motion rule), and G went straight to R; the hand went 15 cm holding it
    demo = ToyDemo(toy_cubes())
    c, target = demo.cubes["green"] + [0, HAND_RADIUS], demo.cubes["blue"] + [0, HAND_RADIUS]
    _reach_and_pinch(demo, c)
    demo.frames("hold", c, target, 60, carry="green")
    demo.cubes["green"] = demo.cubes["blue"].copy()
    demo.frames("release", target, target, 6)
    demo.frames("open", target, target + [0, -40], 6)
    obs = demo.observations()
    planner = DemonstrationPlanner()
    situations = planner.rules.situations(obs)[0]
    assert "moving" not in situations
    states, _, _ = planner.track(obs, situations)
    assert "TL" not in states                                   # frame by frame: G, then R
    reading = planner.read(obs)
    assert [str(t) for t in reading.therbligs] == ["TE green", "G green", "TL green->blue", "R green on blue"]


def test_a_grasp_released_where_it_was_grasped_is_no_carry():
    demo = ToyDemo(toy_cubes())
    c = demo.cubes["green"] + [0, HAND_RADIUS]
    _reach_and_pinch(demo, c, pinch_frames=8)
    demo.frames("release", c, c, 6)
    demo.frames("open", c, c + [0, -40], 6)
    with pytest.raises(DemonstrationError) as err:
        DemonstrationPlanner().read(demo.observations())
    assert any("green has not been carried" in p for p in err.value.problems)   # no carry made up


def _tall_tower(lean_px=15):
    """Four cubes stacked on green, each seen ``lean_px`` (3.75 cm) farther out than the one below
    (a tall tower seen from above: perspective), the cubes below hidden once covered."""
    demo = ToyDemo({"green": (140, 70), "red": (100, 140), "blue": (60, 60), "yellow": (40, 150)})
    covered = []
    for cube, onto, start in (("red", "green", (100, 190)), ("blue", "red", (120, 150)), ("yellow", "blue", (90, 160))):
        c = demo.cubes[cube] + [0, HAND_RADIUS]
        target = demo.cubes[onto] + [lean_px, 0] + [0, HAND_RADIUS]
        hide = tuple(covered)
        demo.frames("open", start, start, 3, hide=hide)
        demo.frames("reach", start, c, 8, hide=hide)
        demo.frames("pregrasp", c, c, 4, hide=hide)
        demo.frames("pinch", c, c, 5, hide=hide)
        demo.frames("hold", c, target, 14, carry=cube, hide=hide)
        demo.cubes[cube] = demo.cubes[onto] + [lean_px, 0]
        covered.append(onto)
        hide = tuple(covered)
        demo.frames("release", target, target, 4, hide=hide)
        demo.frames("open", target, target + [0, -40], 6, hide=hide)
    return demo


def test_a_cube_at_the_bottom_of_a_tall_tower_is_covered_not_carried():
    """Seen from above, the top of a tall tower lies farther than the resting limit from its
    bottom cube (development seed 20, five cubes): the bottom cube is still under the cubes
    placed on it, one within the limit of the next, not hidden in the hand and carried away."""
    demo = _tall_tower()
    obs = demo.observations()
    assert np.linalg.norm(demo.cubes["blue"] - demo.cubes["green"]) * MPP > resting_on_limit(0.05)
    situations, which = DemonstrationPlanner().rules.situations(obs)
    third_pick = range(2 * 44, len(situations))     # every frame after blue went on red
    assert not [t for t in third_pick if which[t] == "green"]
    reading = DemonstrationPlanner().read(obs)
    assert stack_order_from_therbligs(reading.therbligs) == ["green", "red", "blue", "yellow"]


def test_a_cube_is_under_a_chain_of_cubes_only_if_each_was_last_seen_after_the_one_below():
    planner = DemonstrationPlanner()
    obs = _tall_tower().observations()
    t = 2 * 44 + 10                                  # the third pick: blue is seen at (170, 70)
    assert obs.cube_centre["blue"][t] == pytest.approx([170.0, 70.0])
    # green last seen at frame 5, red beside it (3.75 cm) and within the limit of blue seen now
    placed_after = {"green": (5, None, np.array([140.0, 70.0])), "red": (8, None, np.array([155.0, 70.0]))}
    assert planner.rules.under_a_cube(obs, t, "green", placed_after)
    # red last seen before green was: red cannot have been put on it
    seen_before = {"green": (5, None, np.array([140.0, 70.0])), "red": (2, None, np.array([155.0, 70.0]))}
    assert not planner.rules.under_a_cube(obs, t, "green", seen_before)


def test_the_cube_pinched_beside_the_hand_is_grasped_not_one_hidden_under_a_large_palm():
    """Development stream 6 no. 13 (hand x1.21): while the fingers pinch green, seen beside them,
    the large palm and wrist cover blue, 11 cm behind; a hidden cube outranks a near one in the
    frame's situation, so every grasp frame named blue.  Green is what the carry moved."""
    demo = ToyDemo(toy_cubes())
    green = demo.cubes["green"] + [0, HAND_RADIUS]
    under_palm = ("red",)
    demo.frames("open", (100, 190), (100, 190), 3)
    demo.frames("reach", (100, 190), green, 8)
    demo.frames("pregrasp", green, green, 4, hide=under_palm)
    demo.frames("pinch", green, green, 5, hide=under_palm)
    target = demo.cubes["blue"] + [0, HAND_RADIUS]
    lifted = green + 0.3 * (target - green)
    demo.frames("hold", green, lifted, 5, carry="green", hide=under_palm)   # the palm leaves red late
    demo.frames("hold", lifted, target, 9, carry="green")
    demo.cubes["green"] = demo.cubes["blue"].copy()
    demo.frames("release", target, target, 4)
    demo.frames("open", target, target + [0, -40], 6)
    obs = demo.observations()
    _, which = DemonstrationPlanner().rules.situations(obs)
    grasp_and_lift = [t for t, row in enumerate(demo.rows) if row[0] == "pinch" or (row[0] == "hold" and "red" in row[3])]
    assert {which[t] for t in grasp_and_lift} == {"red"}          # the situation names the hidden cube
    reading = DemonstrationPlanner().read(obs)
    assert [str(t) for t in to_program(reading)] == ["TE green", "G green", "TL green->blue", "R green on blue"]


def test_a_tie_between_the_cubes_named_in_a_grasp_goes_to_the_one_named_first():
    """Not to a set's order, which changes with PYTHONHASHSEED from one process to the next."""
    from types import SimpleNamespace
    obs = SimpleNamespace(cube_gap_px={}, metres_per_pixel=0.001)
    runs = [(TherbligKind.G, 0, 3)]          # a grasp with no carry after it: the names decide
    planner = DemonstrationPlanner()
    assert planner._grasped(obs, runs, 0, ["blue", "red", "red", "blue"]) == "blue"
    assert planner._grasped(obs, runs, 0, ["red", "blue", "blue", "red"]) == "red"
    assert planner._grasped(obs, runs, 0, [None, "red", "blue", "blue"]) == "blue"



def _neighbour_touched_while_the_carried_cube_hides(slow):
    """Green is pinched with yellow side by side with it (5 cm, centre to centre): hand pixels come
    within ``near_m`` of yellow in the grasp, yet no frame names it.  Green, carried to blue, is
    hidden in the hand for most of the carry and while it is let go; its one sighting in the carry (``TL``) is a sliver
    behind the fingers whose centre lags 1 cm from where it rested: green under-measured.
    Yellow, partly hidden by the lifting hand and arm, shows a centre 2-3 cm off in the carry.
    It never moves: once the hand is away it is seen where it always was.

    Not ``slow``: a 14-frame carry, green hidden from its second frame ("moving" once the hand
    is 4 cm on), the sliver in TL's second frame; yellow 2 cm off, then under the arm (unseen).
    ``slow``: a 60-frame carry too slow for "moving", G -> R read as a carry from where the hand
    is 4 cm from the grasp (:meth:`_carries_between`); green, a lagging sliver for the first 14
    frames, hidden after; yellow 3 cm off all through the carry."""
    demo = ToyDemo({"blue": (60, 60), "green": (140, 70), "red": (100, 140), "yellow": (160, 70)})
    rest = demo.cubes["green"].copy()
    c, target = rest + [0, HAND_RADIUS], demo.cubes["blue"] + [0, HAND_RADIUS]
    _reach_and_pinch(demo, c)
    n = 60 if slow else 14
    seen = 14 if slow else 1                              # frames green is seen at the carry's start
    carry = np.arange(len(demo.rows), len(demo.rows) + n)
    first = c + (target - c) * seen / n
    demo.frames("hold", c, first, seen, carry="green")
    demo.frames("hold", first, target, n - seen, carry="green", hide=("green",))
    demo.cubes["green"] = demo.cubes["blue"].copy()
    demo.frames("release", target, target, 6, hide=("green",))    # still under the letting-go hand
    demo.frames("open", target, target + [0, -40], 6)
    obs = demo.observations()
    lag = rest + (target - c) / np.linalg.norm(target - c) * 0.01 / MPP    # 1 cm from where it rested
    if slow:
        obs.cube_centre["green"][carry[:seen]] = lag
        obs.cube_centre["yellow"][carry] += [0.03 / MPP, 0.0]
    else:
        sliver = carry[6]
        obs.cube_centre["green"][sliver], obs.cube_gap_px["green"][sliver] = lag, 0.0
        obs.cube_centre["yellow"][carry[:3]] += [0.02 / MPP, 0.0]
        obs.cube_centre["yellow"][carry[3:]] = np.nan
    return demo, obs


@pytest.mark.parametrize("slow", [False, True])
def test_a_touched_neighbour_whose_centre_shifts_is_not_read_as_the_cube_carried(slow):
    """Never a wrong program: the reading is the demonstrated pick of green onto blue, or a refusal.
    The case a reviewer feared: yellow, a candidate only because a hand pixel touched it (never
    named), "moved" in the carry more than green, whose last sighting in it is early and lags.
    Until stop 16 both variants were refused (yellow taken for the grasped cube, then "yellow
    released on the desk"); now both are read (why: the test below)."""
    demo, obs = _neighbour_touched_while_the_carried_cube_hides(slow)
    planner = DemonstrationPlanner()
    # the scenario holds: yellow touched in the grasp, never named; in the carry it "moved"
    # move_m or more, and more than green
    situations, which = planner.rules.situations(obs)
    states, _, _ = planner.track(obs, situations)
    runs = _runs(planner._carries_between(obs, states))
    (_, a, b), = [run for run, nxt in zip(runs, runs[1:]) if run[0] == "G" and nxt[0] == "TL"]
    assert "yellow" not in which[a:b + 1]
    assert (obs.cube_gap_px["yellow"][a:b + 1] * MPP <= planner.rules.near_m).any()
    carry = next(run for run in runs if run[0] == "TL")
    moved = _displacements(obs, carry[1], carry[2])
    assert moved["yellow"] >= planner.rules.move_m and moved["yellow"] > moved["green"]
    reading = planner.read(obs)
    assert [str(t) for t in to_program(reading)] == ["TE green", "G green", "TL green->blue", "R green on blue"]


@pytest.mark.parametrize("slow", [False, True])
def test_the_cube_carried_is_measured_where_the_carry_left_it_not_by_its_last_sliver(slow):
    """Development demonstration 5 cubes one tower, seed 26: red, carried 14 cm onto the tower, was
    seen in the carry only as slivers from its start (3.7 cm), while the tower's top, shifted by the
    hand over it, "moved" 3.9 cm and was taken as grasped: refused ("yellow has a cube on top of
    it").  The same here: green lags 1 cm in its last sighting in the carry, yellow (touched, never
    carried) 2-3 cm.  Where green is first seen whole after the carry, before the next grasp, it
    is 18-20 cm from where the carry found it; yellow is seen whole where it always was.  Before: refused
    ("yellow released on the desk"); now the pick of green is read."""
    demo, obs = _neighbour_touched_while_the_carried_cube_hides(slow)
    planner = DemonstrationPlanner()
    states, _, _ = planner.track(obs, planner.rules.situations(obs)[0])
    runs = _runs(planner._carries_between(obs, states))
    carry = next(run for run in runs if run[0] == "TL")
    by_the_carry = _displacements(obs, carry[1], carry[2])
    left_by_it = _displacements(obs, carry[1], carry[2], until=len(obs.shapes))
    assert by_the_carry["green"] < planner.rules.move_m < by_the_carry["yellow"]
    assert left_by_it["green"] > 0.18                      # onto blue, 20 cm from where it rested
    assert left_by_it["yellow"] == by_the_carry["yellow"] and left_by_it["red"] == by_the_carry["red"]
    reading = planner.read(obs)
    assert [str(t) for t in to_program(reading)] == ["TE green", "G green", "TL green->blue", "R green on blue"]


def test_where_the_carry_left_a_cube_counts_only_before_the_next_grasp():
    """A cube first seen whole after a later pick moved it was not moved by this carry: red, seen
    where it rests through the first carry and then hidden until the second pick has put it on
    green, is measured for the first carry where it was (``until``: the second grasp's first
    frame); counted to the end, its place on green would make it the first carry's cube."""
    demo = ToyDemo(toy_cubes())
    pick_and_place(demo, "green", "blue", start=(100, 190))
    second = len(demo.rows)
    pick_and_place(demo, "red", "green", start=(120, 150))
    obs = demo.observations()
    planner = DemonstrationPlanner()
    states, _, _ = planner.track(obs, planner.rules.situations(obs)[0])
    runs = _runs(planner._carries_between(obs, states))
    _, a, b = next(run for run in runs if run[0] == "TL")
    regrasp = [run for run in runs if run[0] == "G"][1][1]
    assert b < second < regrasp
    obs.cube_centre["red"][b + 1:len(obs.shapes) - 6] = np.nan     # hidden until it rests on green
    assert _displacements(obs, a, b, until=regrasp)["red"] == pytest.approx(0.0)
    assert _displacements(obs, a, b, until=len(obs.shapes))["red"] > planner.rules.displaced_m


def _short_carry_beside_a_base_seen_as_slivers():
    """Green carried 5 cm onto blue, its neighbour (touched by the hand in the grasp), hidden in
    the hand through the carry and seen whole on blue after it, 3.7 cm from where it rested (the
    top of a stack, nearer the camera, is seen shifted).  Blue, covered by the hand in the carry
    and by green after, shows only 20-pixel slivers of its 400 from the carry on, their centre
    pulled 4.1 cm out: the sliver "moved" more than the cube carried.  The figures are those of
    development seed 53 (purple's slivers 4.1 cm, red 3.7 cm): a sliver lies inside its cube's
    image, so its pull stays under about an edge (``cube_m``); one pulled farther would be a cube
    that moved, and is not given way to (the nudged neighbour's test below)."""
    demo = ToyDemo({"blue": (60, 60), "green": (80, 60), "red": (100, 140)})
    pick_and_place(demo, "green", "blue", start=(100, 190), hide_during_carry=True)
    obs = demo.observations()
    obs.cube_pixels = {k: np.where(np.isnan(c[:, 0]), 0.0, 400.0) for k, c in obs.cube_centre.items()}
    carry = np.flatnonzero(np.isnan(obs.cube_centre["green"][:, 0]))
    covered = np.arange(carry[0], len(obs.shapes))
    obs.cube_pixels["blue"][covered] = 20.0
    obs.cube_centre["blue"][covered] += [0.0, -0.041 / MPP]
    obs.cube_centre["green"][carry[-1] + 1:] += [0.013 / MPP, 0.0]    # perspective on the stack
    return obs


def test_a_sliver_that_moved_more_does_not_outweigh_the_cube_carried_and_seen_whole():
    """Development demonstration 5 cubes one tower, seed 53 (hand x0.76): purple, the tower's top,
    "moved" 4.1 cm as slivers under the hand and then under red; red, carried onto it and seen
    whole there, 3.7 cm.  Purple was taken as grasped, and the layout refused the demonstration.
    A measure that ends on a sliver gives way to one between whole views.  Before: blue grasped,
    refused ("blue released on the desk"); now the pick of green onto blue."""
    obs = _short_carry_beside_a_base_seen_as_slivers()
    planner = DemonstrationPlanner()
    states, _, _ = planner.track(obs, planner.rules.situations(obs)[0])
    runs = _runs(planner._carries_between(obs, states))
    grasp = next(run for run in runs if run[0] == "G")
    _, a, b = next(run for run in runs if run[0] == "TL")
    moved = _displacements(obs, a, b, until=len(obs.shapes))
    assert moved["blue"] > moved["green"] >= planner.rules.move_m
    assert (obs.cube_gap_px["blue"][grasp[1]:grasp[2] + 1] * MPP <= planner.rules.near_m).any()
    reading = planner.read(obs)
    assert [str(t) for t in to_program(reading)] == ["TE green", "G green", "TL green->blue", "R green on blue"]
    assert reading.observed_towers == [["blue", "green"]]


def test_a_sliver_that_moved_is_still_the_cube_carried_when_no_cube_is_seen_whole_after():
    # the same, but green is not seen whole after the carry either (half of it under the hand to the
    # end): no measure between whole views, so the largest counts, as before, and the demonstration
    # is refused, not read as a pick of green
    obs = _short_carry_beside_a_base_seen_as_slivers()
    seen = ~np.isnan(obs.cube_centre["green"][:, 0])
    after = np.arange(len(obs.shapes)) > np.flatnonzero(~seen)[-1]
    obs.cube_pixels["green"][after] = 200.0
    with pytest.raises(DemonstrationError, match="blue released on the desk"):
        DemonstrationPlanner().read(obs)


def _carried_then_slivers_beside_a_nudged_neighbour(nudge_m, blue_at, nudge_from):
    """Green, 5 cm beside yellow, carried onto blue at ``blue_at``, hidden in the hand; the
    fingers nudge yellow ``nudge_m`` towards green's empty place from carry frame ``nudge_from``
    on (a real move, seen whole after); from the carry's end green and blue show only slivers
    (the hand over them, then red put on green).  The truth: green on blue, red on green."""
    demo = ToyDemo({"blue": blue_at, "green": (140, 70), "red": (100, 140), "yellow": (160, 70)})
    pick_and_place(demo, "green", "blue", start=(100, 190), hide_during_carry=True)
    first = len(demo.rows)
    pick_and_place(demo, "red", "green", start=(60, 20))
    obs = demo.observations()
    obs.cube_pixels = {k: np.where(np.isnan(c[:, 0]), 0.0, 400.0) for k, c in obs.cube_centre.items()}
    carry = np.flatnonzero(np.isnan(obs.cube_centre["green"][:first, 0]))
    obs.cube_centre["yellow"][carry[nudge_from]:] += [-nudge_m / MPP, 0.0]   # nudged, stays there
    for name in ("green", "blue"):
        obs.cube_pixels[name][carry[-1] + 1:] = 20.0
    return obs


def _carried_far_then_slivers_beside_a_nudged_neighbour(nudge_m):
    """Green carried 20 cm onto blue; yellow nudged as the fingers lift green."""
    return _carried_then_slivers_beside_a_nudged_neighbour(nudge_m, (60, 60), 8)


@pytest.mark.parametrize("nudge_m", [0.016, 0.025, 0.035])
def test_a_nudged_neighbour_never_stands_in_for_a_cube_carried_far_and_seen_only_as_slivers(nudge_m):
    """A reviewer's counter-example (stop 16): a sliver's measure gave way to any touched cube seen
    whole that moved ``move_m``, so yellow, nudged 1.6-3.5 cm, was taken for the cube grasped and
    the program read put yellow on green -- a wrong program, just where the final checks cannot
    see green.  Green's measure (20 cm) is no sliver's pull (under about ``cube_m``), so nothing
    gives way, and the demonstration is refused because green is not seen after its release.
    (Yellow does end within ``resting_m`` of green's old place, 1.5-3.4 cm from it: that bound
    alone would not refuse this; the next test is the case where only the release's rule does.)"""
    obs = _carried_far_then_slivers_beside_a_nudged_neighbour(nudge_m)
    planner = DemonstrationPlanner()
    states, _, _ = planner.track(obs, planner.rules.situations(obs)[0])
    runs = _runs(planner._carries_between(obs, states))
    grasp = next(run for run in runs if run[0] == "G")
    _, a, b = next(run for run in runs if run[0] == "TL")
    regrasp = [run for run in runs if run[0] == "G"][1][1]
    moved = _displacements(obs, a, b, until=regrasp)
    # the scenario holds: yellow touched in the grasp, seen whole after the carry having moved
    # move_m or more; green moved farthest, more than a sliver's pull, and is not seen whole after
    assert (obs.cube_gap_px["yellow"][grasp[1]:grasp[2] + 1] * MPP <= planner.rules.near_m).any()
    assert moved["yellow"] >= planner.rules.move_m and _seen_whole(obs, "yellow", b + 1, regrasp)
    assert moved["green"] > planner.rules.cube_m and not _seen_whole(obs, "green", b + 1, regrasp)
    with pytest.raises(DemonstrationError, match="not seen whole after its release.*green"):
        planner.read(obs)


def _carried_short_then_slivers_beside_a_nudged_neighbour(nudge_m):
    """A second reviewer's counter-example (stop 16): green carried only 5 cm, onto blue beside
    it; yellow, green's other neighbour, nudged in the carry's last frames."""
    return _carried_then_slivers_beside_a_nudged_neighbour(nudge_m, (120, 70), -2)


@pytest.mark.parametrize("nudge_m", [0.016, 0.02, 0.03])
def test_a_nudged_neighbour_the_hand_never_let_go_of_is_not_the_cube_carried(nudge_m):
    """Green's short carry is within a sliver's pull and yellow ends on green's old place, so both
    bounds of the give-way rule hold; but the hand let go of green over blue, never of yellow, and
    only a cube the release let go of can be the one carried.  Before that rule the program read
    put yellow on green (a wrong program); now the demonstration is refused."""
    obs = _carried_short_then_slivers_beside_a_nudged_neighbour(nudge_m)
    planner = DemonstrationPlanner()
    states, _, _ = planner.track(obs, planner.rules.situations(obs)[0])
    runs = _runs(planner._carries_between(obs, states))
    _, a, b = next(run for run in runs if run[0] == "TL")
    regrasp = [run for run in runs if run[0] == "G"][1][1]
    moved = _displacements(obs, a, b, until=regrasp)
    green_before = obs.cube_centre["green"][0]
    yellow_end = obs.cube_centre["yellow"][b + 1]
    # the scenario holds: both bounds of the give-way rule are met by yellow
    assert moved["green"] <= planner.rules.cube_m and not _seen_whole(obs, "green", b + 1, regrasp)
    assert moved["yellow"] >= planner.rules.move_m and _seen_whole(obs, "yellow", b + 1, regrasp)
    assert np.linalg.norm(yellow_end - green_before) * MPP <= planner.rules.resting_m
    with pytest.raises(DemonstrationError, match="not seen whole after its release.*green"):
        planner.read(obs)


def test_a_refusal_names_a_touched_cube_never_seen_whole_after_the_grasp():
    # the same with yellow, too, only slivers from the carry on: it was never released, but the
    # grasp touched it and where it rests is not known either, so the refusal names it with the frames
    obs = _carried_far_then_slivers_beside_a_nudged_neighbour(0.016)
    carry = np.flatnonzero(np.isnan(obs.cube_centre["green"][:, 0]))
    obs.cube_pixels["yellow"][carry[0]:] = 20.0
    with pytest.raises(DemonstrationError, match=r"not seen whole after a grasp touched it, so where it rests is "
                                                 r"not known: yellow \(touched by the grasp at frames \d+-\d+"):
        DemonstrationPlanner().read(obs)


def _green_carried_over_blue():
    """The toy cubes; the hand reaches for green, grasps it and carries it over blue (not yet let
    go).  Returns the demonstration and the hand's place over blue."""
    demo = ToyDemo(toy_cubes())
    c, target = demo.cubes["green"] + [0, HAND_RADIUS], demo.cubes["blue"] + [0, HAND_RADIUS]
    demo.frames("open", (100, 190), (100, 190), 3)
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("pregrasp", c, c, 4)
    demo.frames("pinch", c, c, 5)
    demo.frames("hold", c, target, 14, carry="green")
    return demo, target


def _hold_read_as_reach_over_the_target(misread=16):
    """Green carried onto blue; over blue the hand holds it still for ``misread`` frames, read as
    reach (a hold high over a tall tower, near the camera), then lets go.  Blue, under green, is
    not seen while the hand is over it."""
    demo, target = _green_carried_over_blue()
    demo.frames("reach", target, target, misread, carry="green", hide=("blue",))
    demo.frames("release", target, target, 4, hide=("blue",))
    demo.frames("open", target, target + [0, -40], 6)
    return demo.observations()


def test_a_hold_read_as_reach_over_the_place_is_the_carry_going_on():
    """Development demonstration 6 cubes one tower, seed 26 (hand x1.00): the hold over the
    five-cube tower read as reach for 1.5 s refused it ("'reach' with the hand near allows only TE,
    which cannot follow TL").  A reach near a cube that lies ``displaced_m`` from where it rested
    ("carried") may be the carry going on; the same reach near a cube where it rests stays TE."""
    obs = _hold_read_as_reach_over_the_target()
    planner = DemonstrationPlanner()
    situations, which = planner.rules.situations(obs)
    hover = [t for t in range(len(situations)) if HAND_SHAPES[obs.shapes[t]] == "reach" and t > 20]
    still = hover[1:]                                         # the first is still "moving"
    assert {situations[t] for t in still} == {"carried"} and {which[t] for t in still} == {"green"}
    assert len(still) > planner.max_unexplained
    early = [t for t in range(11) if situations[t] != "free"]
    assert all(situations[t] == "near" for t in early)       # the reach to green, where it rests
    reading = planner.read(obs)
    assert [str(t) for t in to_program(reading)] == ["TE green", "G green", "TL green->blue", "R green on blue"]


def test_a_reach_near_a_carried_cube_never_turns_a_release_into_a_carry():
    # after the release (R) the hand, not withdrawn, reaching on over the cube it just placed (20 cm
    # from where it rested: "carried") is TE (Fig. 19 has no R -> TL): the pick of red that follows
    # is read, not a carry of green going on.  Blue, under green, is hidden from above.  The
    # grammar alone forbids R -> TL, so the program's check would hold without the "carried"
    # column; what this pins is that those frames are "carried" (the new column is reached) and
    # that reading them so leaves the release and the next pick as they were.
    demo, target = _green_carried_over_blue()
    demo.cubes["green"] = demo.cubes["blue"].copy()
    demo.frames("release", target, target, 4)
    reach = range(len(demo.rows), len(demo.rows) + 8)
    demo.frames("reach", target, target, len(reach), hide=("blue",))     # straight on, no retreat
    pick_and_place(demo, "red", "green", start=target)
    obs = demo.observations()
    planner = DemonstrationPlanner()
    situations, which = planner.rules.situations(obs)
    assert {situations[t] for t in reach} == {"carried"} and {which[t] for t in reach} == {"green"}
    reading = planner.read(obs)
    assert [str(t) for t in to_program(reading)] == ["TE green", "G green", "TL green->blue", "R green on blue",
                                                     "TE red", "G red", "TL red->green", "R red on green"]


def test_a_pregrasp_read_as_release_before_the_grasp_is_the_reach_not_a_refusal():
    # the claw opening for the grasp, read as release for 0.9 s with the hand near the cube and
    # empty: an opening hand allows TE as well as R, so the reach goes on into the grasp
    # (before: "hand shape 'release' with the hand near allows only R, which cannot follow TE")
    demo = ToyDemo(toy_cubes())
    c, target = demo.cubes["green"] + [0, HAND_RADIUS], demo.cubes["blue"] + [0, HAND_RADIUS]
    demo.frames("open", (100, 190), (100, 190), 3)
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("release", c, c, 14)                 # the pregrasp dwell, misread
    demo.frames("pinch", c, c, 5)
    demo.frames("hold", c, target, 14, carry="green")
    demo.cubes["green"] = demo.cubes["blue"].copy()
    demo.frames("release", target, target, 4)
    demo.frames("open", target, target + [0, -40], 6)
    reading = DemonstrationPlanner().read(demo.observations())
    assert [str(t) for t in to_program(reading)] == ["TE green", "G green", "TL green->blue", "R green on blue"]


def test_a_release_read_while_the_hand_is_empty_never_adds_a_pick():
    # the same opening hand near a cube after a place (the hand empty, TE): no R is read from it,
    # and a cube that moved while only such frames were seen is still refused
    demo = ToyDemo(toy_cubes())
    pick_and_place(demo, "green", "blue", start=(100, 190))
    c = demo.cubes["red"] + [0, HAND_RADIUS]
    demo.frames("reach", (100, 150), c, 8)
    demo.frames("release", c, c, 14)
    demo.cubes["red"] = demo.cubes["red"] + [0, -30]      # red moved with no grasp or carry seen
    demo.frames("open", c, c + [0, 40], 6)
    with pytest.raises(DemonstrationError, match="red moved .* no carry of red"):
        DemonstrationPlanner().read(demo.observations())


def test_a_grasp_read_late_names_the_cube_the_carry_took_not_a_touched_one_that_jittered():
    # the pinch misread as a point, so G begins with the hold of the lift; red, grasped, is hidden
    # in the hand from then on and touched in no frame read as G, while blue, hidden under the
    # wrist (the hidden cube a frame names), reappears in the carry with its centre pulled 2.6 cm:
    # the carry took red 0.2 m.  Before: blue was grasped, and "red moved ... but no carry of red".
    demo = ToyDemo({"red": (100, 120), "green": (150, 60), "blue": (96, 146)})
    c, target = demo.cubes["red"] + [0, HAND_RADIUS], demo.cubes["green"] + [0, HAND_RADIUS]
    demo.frames("open", (100, 190), (100, 190), 3)
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("point", c, c, 5)                                    # the pinch, misread
    lifted, later = c + 0.3 * (target - c), c + 0.5 * (target - c)
    demo.frames("hold", c, c, 5, hide=("red", "blue"))              # lifting: G from here
    demo.frames("hold", c, lifted, 6, carry="red", hide=("red", "blue"))
    demo.frames("hold", lifted, later, 4, carry="red", hide=("red", "blue"))
    demo.cubes["blue"] = demo.cubes["blue"] + [0, 10.4]              # 2.6 cm: its centre pulled
    demo.frames("hold", later, target, 6, carry="red", hide=("red",))
    demo.cubes["red"] = demo.cubes["green"].copy()
    demo.frames("release", target, target, 4)
    demo.frames("open", target, target + [0, -40], 6)
    obs = demo.observations()
    planner = DemonstrationPlanner()
    # the scenario holds: blue is named in the grasp and, in the carry, moved between move_m
    # and displaced_m (jittered, not carried away); red was carried
    situations, which = planner.rules.situations(obs)
    states, _, _ = planner.track(obs, situations)
    runs = _runs(planner._carries_between(obs, states))
    (_, a, b), = [run for run, nxt in zip(runs, runs[1:]) if run[0] == "G" and nxt[0] == "TL"]
    assert "blue" in which[a:b + 1] and "red" not in which[a:b + 1]
    carry = next(run for run in runs if run[0] == "TL")
    moved = _displacements(obs, carry[1], carry[2])
    assert moved["blue"] == pytest.approx(0.026, abs=0.002)
    assert planner.rules.move_m < moved["blue"] < planner.rules.displaced_m <= moved["red"]
    reading = planner.read(obs)
    assert [str(t) for t in to_program(reading)] == ["TE red", "G red", "TL red->green", "R red on green"]


def test_a_cube_knocked_away_from_the_hand_is_not_named_for_a_grasp_read_late():
    # green is pinched, carried hidden 10 cm and put back 2.5 cm from where it was; meanwhile red,
    # seen in every frame and never within 7.5 cm of the hand in the grasp or the carry, is knocked
    # 5.5 cm onto pad:A.  No touched cube was carried displaced_m, and red moved that far, but the
    # hand never came to it: not a pick of red (before: "TE red, G red, TL red->pad:A, R red on
    # pad:A", a wrong program), a refusal.
    demo = ToyDemo({"blue": (60, 60), "green": (140, 70), "red": (100, 140)})
    c = demo.cubes["green"] + [0, HAND_RADIUS]
    away, back = c + [0, 40], c + [10, 0]
    demo.frames("open", (100, 190), (100, 190), 3)
    demo.frames("reach", (100, 190), c, 8)
    demo.frames("pregrasp", c, c, 4)
    demo.frames("pinch", c, c, 5)
    demo.frames("hold", c, away, 8, carry="green", hide=("green",))
    demo.cubes["red"] = np.array([100.0, 162.0])                    # knocked 5.5 cm onto the pad
    demo.frames("hold", away, back, 8, carry="green", hide=("green",))
    demo.frames("release", back, back, 4)
    demo.frames("open", back, back + [0, -40], 6)
    obs = demo.observations()
    obs.pads = {"pad:A": np.array([100.0, 160.0])}
    planner = DemonstrationPlanner()
    # the scenario holds: red moved displaced_m or more in the carry, green less, and red is
    # seen in every frame, never within 7.5 cm of the hand from the grasp to the end of the carry
    states, _, _ = planner.track(obs, planner.rules.situations(obs)[0])
    runs = _runs(planner._carries_between(obs, states))
    grasp = next(run for run in runs if run[0] == "G")
    carry = next(run for run in runs if run[0] == "TL")
    moved = _displacements(obs, carry[1], carry[2])
    assert moved["red"] >= planner.rules.displaced_m > moved["green"]
    assert not np.isnan(obs.cube_centre["red"]).any()
    assert (obs.cube_gap_px["red"][grasp[1]:carry[2] + 1] * MPP >= 0.075).all()
    with pytest.raises(DemonstrationError) as err:
        planner.read(obs)
    text = " ".join(err.value.problems)
    assert "green released on the desk" in text and "no carry of red" in text


@pytest.mark.parametrize("bad", [dict(near_m=0.0), dict(move_m=-0.01), dict(displaced_m=float("nan")),
                                 dict(cube_m=float("inf")), dict(pad_m=0), dict(place_m=-0.02),
                                 dict(near_m="3 cm"), dict(displaced_m=0.015), dict(move_m=0.05)])
def test_spatial_rules_refuse_a_distance_that_is_not_finite_and_positive_or_displaced_not_beyond_move(bad):
    with pytest.raises(ValueError, match=f"SpatialRules.{next(iter(bad))}|displaced_m .* must exceed move_m"):
        SpatialRules(**bad)


def test_spatial_rules_accept_their_defaults_and_place_m_none():
    rules = SpatialRules(place_m=None, displaced_m=0.05, move_m=0.02)
    assert rules.resting_m == pytest.approx(resting_on_limit(rules.cube_m))


def _base_hidden_then_slivers(shift_px=18.0):
    """Red onto green, blue onto red; green hidden by a large hand from the third frame until red
    is put on it, then seen only as 20-pixel slivers whose centre perspective pulls ``shift_px``
    (4.5 cm) out: green's full view (400 pixels) is three of its 51 sightings."""
    demo = ToyDemo(toy_cubes())
    pick_and_place(demo, "red", "green", start=(100, 190))
    placed = len(demo.rows)
    pick_and_place(demo, "blue", "red", start=(120, 150))
    obs = demo.observations()
    obs.cube_pixels = {k: np.where(np.isnan(c[:, 0]), 0, 400) for k, c in obs.cube_centre.items()}
    pixels, centre = obs.cube_pixels["green"], obs.cube_centre["green"]
    pixels[3:placed - 4], centre[3:placed - 4] = 0, np.nan
    pixels[placed - 4:] = 20
    centre[placed - 4:] = centre[0] + [-shift_px, 0.0]
    return obs


def test_a_cube_seen_whole_only_at_the_start_is_not_well_seen_as_slivers():
    # the 90th percentile of green's pixel counts is a sliver's; its first sightings are whole
    obs = _base_hidden_then_slivers()
    pixels = obs.cube_pixels["green"]
    assert np.percentile(pixels[pixels > 0], 90) == 20
    assert not obs.well_seen("green")[pixels == 20].any()
    assert obs.well_seen("green")[pixels == 400].all()
    # a cube seen whole most of the time is judged as before
    assert obs.well_seen("red")[obs.cube_pixels["red"] == 400].all()


def test_the_base_of_a_tower_seen_only_as_slivers_is_read_where_it_stood():
    """Development demonstration 5 cubes one tower, seed 82 (hand x1.25): the bottom cube, covered
    by the hand at the start and by the tower after, counted its slivers as well seen, and its last
    "well-seen" centre, 4.3 cm out, was not under its tower ("the last frames show the stack
    red,yellow,blue,green").  Its whole view is what its first sightings show."""
    obs = _base_hidden_then_slivers()
    assert np.linalg.norm(obs.cube_centre["green"][-1] - obs.cube_centre["red"][-1]) * MPP > resting_on_limit(0.05)
    reading = DemonstrationPlanner().read(obs)
    assert reading.observed_towers == [["green", "red", "blue"]]
    assert [str(t) for t in to_program(reading)] == ["TE red", "G red", "TL red->green", "R red on green",
                                                     "TE blue", "G blue", "TL blue->red", "R blue on red"]


def _hidden_pick_with_a_large_start_view(start_px=700.0):
    """Red onto green, then blue's pick onto red hidden by undetermined frames; every count is 400
    pixels except blue's first five sightings, ``start_px`` (a wide-angle camera, or a start that
    is not every cube free on the desk, can show a cube 1.6-1.7 times larger than later)."""
    demo = ToyDemo(toy_cubes())
    pick_and_place(demo, "red", "green", start=(100, 190))
    pick_and_place(demo, "blue", "red", start=(120, 150), undetermined_pick=True)
    obs = demo.observations()
    obs.cube_pixels = {k: np.where(np.isnan(c[:, 0]), 0.0, 400.0) for k, c in obs.cube_centre.items()}
    pixels = obs.cube_pixels["blue"]
    pixels[np.flatnonzero(pixels > 0)[:5]] = start_px
    return obs


def test_a_large_start_view_does_not_leave_a_cube_never_well_seen():
    """Reviewer's case: a start view of 1.75 times the later whole view (700 against 400 pixels)
    made every later frame of blue not well seen, so its hidden move went unchecked and the
    demonstration was read as "R red on green", towers [[green, red]]: a wrong program.  The first
    sightings count only when the percentile is a sliver of them; blue's move is refused."""
    obs = _hidden_pick_with_a_large_start_view()
    assert obs.well_seen("blue")[obs.cube_pixels["blue"] == 400].all()
    with pytest.raises(DemonstrationError, match="blue moved .* no carry of blue"):
        DemonstrationPlanner().read(obs)


def test_one_stack_whose_last_frames_show_no_tower_is_refused():
    """Red put on green 3 cm off its centre (within the resting limit, 4.3 cm), then its last
    sighting 1.75 cm further out (below the 2 cm a hidden move needs): 4.75 cm off green, so the
    last frames show no tower at all.  A program of one stack was accepted then (only a tower seen
    was compared), while a stack of three whose top lies off it, or several towers, were refused:
    a stack the last frames do not show is refused."""
    demo = pick_and_place(ToyDemo(toy_cubes()), "red", "green", start=(100, 190), placed_offset=(12, 0))
    demo.frames("open", demo.rows[-1][1], (100, 190), 8).frames("open", (100, 190), (100, 190), 8)
    obs = demo.observations()
    obs.cube_centre["red"][-1] += [7.0, 0.0]
    assert DemonstrationPlanner().observed_towers(obs) == []
    with pytest.raises(DemonstrationError, match=r"build \['green', 'red'\] but the last frames show no tower"):
        DemonstrationPlanner().read(obs)


def test_a_tower_whose_top_is_never_seen_whole_after_its_release_is_refused_saying_so():
    """A reviewer's case: red carried hidden onto green, then only half of it in view (the hand
    over the tower to the end).  Its end place is then from before the pick, so no tower shows;
    the refusal says why (red not seen whole after its release, and the frames) instead of
    claiming there is no tower."""
    demo = pick_and_place(ToyDemo(toy_cubes()), "red", "green", start=(100, 190), hide_during_carry=True)
    obs = demo.observations()
    obs.cube_pixels = {k: np.where(np.isnan(c[:, 0]), 0.0, 400.0) for k, c in obs.cube_centre.items()}
    obs.cube_pixels["red"][len(obs.shapes) - 10:] = 200.0
    with pytest.raises(DemonstrationError, match=r"no tower; not seen whole after its release, so where it rests "
                                                 r"is not known: red \(released at frames \d+-\d+"):
        DemonstrationPlanner().read(obs)


@pytest.mark.parametrize("later_px, start_counts", [(108.0, True), (132.0, False)])
def test_the_start_view_counts_only_when_later_views_are_slivers_of_it(later_px, start_counts):
    # 400 pixels in the first five sightings, then later_px: 0.27 of the start is a sliver (below
    # 0.3), 0.33 is not, and the percentile of the counts is the whole view as before
    n = 60
    counts = np.full(n, later_px)
    counts[:5] = 400.0
    obs = Observations(np.arange(n) / 15.0, np.zeros(n, int), np.full((n, len(HAND_SHAPES)), np.nan),
                       np.full((n, 2), np.nan), [None] * n, {"red": np.zeros((n, 2))}, {"red": np.full(n, 50.0)},
                       MPP, {"red": counts})
    later_well_seen = obs.well_seen("red")[5:]
    assert obs.well_seen("red")[:5].all()
    assert later_well_seen.all() != start_counts
