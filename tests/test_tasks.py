"""Issue 15: more cubes, several towers, pads and the table — grammar, compiler, planner, world, commands."""

import numpy as np
import pytest
from py_trees.common import Status

from planners.compile import compile, level_subtrees, placements
from planners.demonstration import DemonstrationPlanner
from planners.therbligs import (GrammarError, ProgramError, Tower, parse_task, parse_therbligs, task_to_therbligs,
                                towers_from_therbligs, validate)
from skills.workcell import CUBE_COLOURS, PADS
from therblig.testing.fakes import TABLE_Z, FakeWorld

from tests.test_demo_planner import ToyDemo, pick_and_place

SIX = list(CUBE_COLOURS)


# -- the grammar -----------------------------------------------------------------------------
def test_a_release_may_name_a_pad_or_the_table():
    seq = validate(parse_therbligs("TE red, G red, TL red->PAD:a, R red on pad:A, "
                                   "TE blue, G blue, TL blue->red, R blue on red, TE green, G green, TL green->table, "
                                   "R green on table"))
    assert [str(t) for t in seq][2:4] == ["TL red->pad:A", "R red on pad:A"]
    assert towers_from_therbligs(seq) == [Tower(("red", "blue"), "pad:A")]


@pytest.mark.parametrize("program, message", [
    ("TE red, G red, TL red->pad:Z, R red on pad:Z", "unknown pad 'pad:Z'"),
    ("TE pad:A, G pad:A, TL pad:A->red, R pad:A on red", "is a place, not a cube"),
    ("TE red, G red, TL red->pad:A, R red on pad:A, TE blue, G blue, TL blue->pad:A, R blue on pad:A",
     "pad:A already has a cube on top of it"),
])
def test_the_grammar_refuses_unknown_pads_picked_places_and_a_pad_used_twice(program, message):
    with pytest.raises(GrammarError, match=message):
        validate(parse_therbligs(program))


def test_the_table_takes_any_number_of_cubes():
    seq = parse_therbligs("TE red, G red, TL red->table, R red on table, TE blue, G blue, TL blue->table, "
                          "R blue on table")
    assert validate(seq) == seq and towers_from_therbligs(seq) == []


def test_a_task_names_towers_bottom_first_each_maybe_on_a_pad():
    towers = parse_task("red,blue,green | pad:b,yellow,purple", SIX)
    assert towers == [Tower(("red", "blue", "green")), Tower(("yellow", "purple"), "pad:B")]
    assert towers_from_therbligs(task_to_therbligs(towers)) == towers
    assert str(towers[1]) == "pad:B,yellow,purple"


@pytest.mark.parametrize("text, message", [
    ("red,pink", "unknown colour 'pink'"),
    ("red,blue | blue,green", "uses the blue cube twice"),
    ("pad:Q,red", "unknown pad 'pad:Q'"),
    ("pad:A,red | pad:A,blue", "two towers on pad:A"),
    ("red", "one cube and no pad"),
    ("red,pad:A", "a place may only start a tower"),
    ("red,blue |", "empty entry"),
])
def test_a_bad_task_is_refused_naming_the_problem(text, message):
    with pytest.raises(ProgramError, match=message):
        parse_task(text, SIX)
    with pytest.raises(ProgramError, match="at most 3"):
        parse_task("red,blue,green,yellow", SIX, max_height=3)


def test_towers_built_alternately_are_read_as_two_towers():
    program = parse_therbligs("TE blue, G blue, TL blue->red, R blue on red, TE purple, G purple, "
                              "TL purple->yellow, R purple on yellow, TE green, G green, TL green->blue, R green on blue")
    assert towers_from_therbligs(program) == [Tower(("red", "blue", "green")), Tower(("yellow", "purple"))]


# -- the compiler ----------------------------------------------------------------------------
def _fake_world(n=6, pads=False):
    xs = [(0.30, -0.20), (0.30, 0.20), (0.20, 0.25), (0.20, -0.25), (0.35, 0.05), (0.12, 0.28)]
    return FakeWorld({c: (x, y, TABLE_Z) for c, (x, y) in zip(SIX[:n], xs)})


def _run(root, world, max_ticks=6000):
    from planners.compile import bind

    tree = bind(root, world.arm, skill_factory=world.factory())
    for _ in range(max_ticks):
        tree.tick()
        world.advance()
        if tree.root.status in (Status.SUCCESS, Status.FAILURE):
            break
    return tree.root.status


def _on(world, a, b):
    d = world.cubes[a] - world.cubes[b]
    return abs(d[2] - 0.05) < 1e-6 and np.hypot(d[0], d[1]) < 0.01


def test_each_tower_level_is_one_subtree_and_runs_like_the_inline_level():
    towers = parse_task("red,blue,green | pad:A,yellow,purple", SIX)
    root = compile(task_to_therbligs(towers), subtrees=True)
    levels = level_subtrees(root)
    assert [s.subtree_id for s in levels] == ["Level1", "Level2", "Level3", "Level4"]
    assert levels[2].name == "3 yellow on pad:A" and levels[2].bt_attributes["_autoremap"] == "true"
    world = _fake_world(5)
    assert _run(root, world) == Status.SUCCESS
    assert _on(world, "blue", "red") and _on(world, "green", "blue") and _on(world, "purple", "yellow")
    assert np.allclose(world.cubes["yellow"][:2], PADS["A"]) and world.cubes["yellow"][2] == pytest.approx(TABLE_Z)


def test_a_compiled_program_names_its_places_so_it_runs_on_a_new_layout():
    program = parse_therbligs("TE red, G red, TL red->pad:B, R red on pad:B, TE blue, G blue, TL blue->red, "
                              "R blue on red, TE green, G green, TL green->table, R green on table")
    root = compile(program)
    assert placements(root) == [("red", "pad:B"), ("blue", "red"), ("green", "table")]
    for world in (_fake_world(3), FakeWorld({"red": (0.22, 0.1, TABLE_Z), "blue": (0.3, -0.25, TABLE_Z),
                                             "green": (0.32, 0.22, TABLE_Z)})):
        assert _run(compile(program), world) == Status.SUCCESS
        assert np.allclose(world.cubes["red"][:2], PADS["B"]) and _on(world, "blue", "red")
        others = [np.asarray(PADS[k]) for k in PADS] + [world.cubes[c][:2] for c in ("red", "blue")]
        assert min(np.linalg.norm(world.cubes["green"][:2] - o) for o in others) >= 0.10  # a free spot


def test_a_knocked_cube_of_the_first_tower_is_repaired_while_the_second_is_built():
    towers = parse_task("red,blue | yellow,purple", SIX)
    root = compile(task_to_therbligs(towers), subtrees=True)
    world = _fake_world(5)
    world.knock_when("Release", "purple", "blue", (0.12, -0.30))   # the arm knocks tower 1 while building tower 2
    assert _run(root, world) == Status.SUCCESS
    assert world.knocked == [("blue", "Release")]
    assert _on(world, "blue", "red") and _on(world, "purple", "yellow")
    assert world.starts("Release", "blue") == 2  # blue put back on red by the repair


def test_compiled_programs_keep_exporting_and_load_back_with_their_places():
    from planners.xml_io import from_xml, to_xml

    program = task_to_therbligs(parse_task("pad:C,cyan,red | green,yellow", SIX))
    loaded = from_xml(to_xml(compile(program)))
    assert placements(loaded) == [("cyan", "pad:C"), ("red", "cyan"), ("yellow", "green")]


def test_tree_size_and_compile_work_grow_linearly_with_the_number_of_cubes():
    # each cube adds a level and one look to its tower's "how high?" check: nothing more
    sizes = [sum(1 for _ in compile(task_to_therbligs([Tower(tuple(SIX[:n]))])).iterate()) for n in range(2, 7)]
    assert list(np.diff(sizes, 2)) == [0, 0, 0]
    two = [sum(1 for _ in compile(task_to_therbligs([Tower(tuple(SIX[:n])), Tower(tuple(SIX[n:2 * n]))])).iterate())
           for n in (2, 3)]
    assert two[1] - two[0] == 2 * (sizes[1] - sizes[0])  # two towers: twice one tower's growth


# -- the demonstration planner ---------------------------------------------------------------
def test_a_demonstration_of_two_towers_built_alternately_gives_both_towers_in_the_teachers_order():
    demo = ToyDemo({"red": (40, 60), "blue": (100, 50), "yellow": (160, 60), "purple": (70, 130),
                    "green": (140, 140)})
    pick_and_place(demo, "blue", "red", start=(100, 190))
    pick_and_place(demo, "purple", "yellow", start=(110, 180))
    pick_and_place(demo, "green", "blue", start=(120, 185))
    reading = DemonstrationPlanner().read(demo.observations())
    assert [str(t) for t in reading.therbligs if t.kind == "R"] == ["R blue on red", "R purple on yellow",
                                                                     "R green on blue"]
    assert towers_from_therbligs(reading.therbligs) == [Tower(("red", "blue", "green")), Tower(("yellow", "purple"))]
    assert sorted(reading.observed_towers) == [["red", "blue", "green"], ["yellow", "purple"]]


def test_a_cube_released_on_a_marked_pad_is_put_on_the_pad():
    demo = ToyDemo({"red": (40, 60), "blue": (150, 60)})
    demo.cubes["pad:A"] = np.array([100.0, 160.0])  # a pad is not a cube: drawn as the target only
    pick_and_place(demo, "red", "pad:A", start=(100, 190))
    pick_and_place(demo, "blue", "red", start=(110, 185))
    del demo.cubes["pad:A"]
    demo.rows = [(s, h, {k: v for k, v in c.items() if k != "pad:A"}, hid, u) for s, h, c, hid, u in demo.rows]
    obs = demo.observations()
    obs.pads = {"pad:A": np.array([100.0, 160.0])}
    reading = DemonstrationPlanner().read(obs)
    assert towers_from_therbligs(reading.therbligs) == [Tower(("red", "blue"), "pad:A")]


# -- the world and its colours ---------------------------------------------------------------
def test_the_robot_cameras_keep_six_colours_and_the_pads_apart():
    from scenes.worlds.cube_stacking import CubeStackingWorld
    from skills.perception import colour_mask, locate_cube

    with CubeStackingWorld(5, cubes=6, pads=True) as scene:
        image = scene.top_camera.capture()
        for colour in SIX:
            estimate = locate_cube(image, colour)
            assert np.linalg.norm(estimate.position - scene.cube_pose(colour).position) < 0.005, colour
            assert colour_mask(image.rgb, colour).sum() == estimate.pixels  # no stray pixel elsewhere
        assert scene.max_tower_height() == 6


def test_the_demonstration_finder_and_skin_model_keep_six_colours_apart_under_both_lights():
    from gestures.hand_images.objects import CubeFinder
    from gestures.hand_images.recogniser import MODEL_FILE, HandImageRecogniser
    from scenes.hand.demonstrator import wide_layout
    from scenes.hand.desk import DESK_PADS, Desk, TopCamera

    skin = HandImageRecogniser.load(MODEL_FILE).skin_
    layout = wide_layout(5, SIX)
    with Desk(layout, dict(CUBE_COLOURS), camera=TopCamera(centre=(0.0, 0.0)), pads=DESK_PADS) as desk:
        finder = CubeFinder(desk.colours)
        for light in ("on", "off"):
            rgb, _ = desk.render(light, np.random.default_rng(0))
            mask = skin.predict_mask(rgb)
            found = finder.find(rgb, mask)
            v, u = np.nonzero(mask)
            for colour in SIX:
                assert found[colour] is not None, (light, colour)
                centre = desk.camera.pixel_of(layout[colour])
                assert np.linalg.norm(np.asarray(found[colour].centre) - centre) < 4
                if colour not in ("green", "red", "blue"):  # the new colours are never skin
                    assert not ((abs(u - centre[0]) < 12) & (abs(v - centre[1]) < 12)).any(), (light, colour)
            for pad in desk.pads_px().values():  # nor are the pads, nor a cube for the finder
                assert not ((abs(u - pad[0]) < 12) & (abs(v - pad[1]) < 12)).any(), light
                assert all(np.linalg.norm(np.asarray(s.centre) - pad) > 12 for s in found.values())


# -- the command line ------------------------------------------------------------------------
def _cli(capsys, *argv):
    from therblig.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv, message", [
    (["--task", "red,blue | pad:Z,green"], "unknown pad 'pad:Z'"),
    (["--task", "red,blue,red"], "uses the red cube twice"),
    (["--task", "red,pink"], "unknown colour 'pink'"),
    (["--cubes", "3", "--task", "red,yellow"], "needs the yellow cube, but --cubes 3"),
    (["--cubes", "7"], "--cubes must be 2 to 6"),
    (["--order", "red,blue", "--task", "red,blue"], "not both"),
])
def test_a_bad_task_on_the_command_line_is_one_line_and_exit_2(capsys, argv, message):
    for command in ("run", "demo"):
        code, _, err = _cli(capsys, command, "cube-stacking", *argv)
        assert code == 2 and message in err, (command, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_tower_taller_than_the_arm_reaches_is_refused_before_anything_moves(capsys):
    code, out, err = _cli(capsys, "run", "cube-stacking", "--task", ",".join(SIX), "--cube-at", "green=0.36,0.0",
                          "--json")
    assert code == 2 and "taller than the UR3 can build on the green cube" in err and out == ""


def test_the_demonstration_refuses_a_tower_the_robot_cannot_build_before_anything_is_rendered(capsys, monkeypatch):
    import therblig.commands.demo_cube_stacking as demo

    monkeypatch.setattr(demo, "demonstrate", lambda *a, **k: pytest.fail("rendered before the task was checked"))
    code, out, err = _cli(capsys, "demo", "cube-stacking", "--task", "pad:A," + ",".join(SIX), "--json")
    assert code == 2 and "taller than the UR3 can build on pad:A" in err and out == ""
    assert len(err.strip().splitlines()) == 1


# -- the benchmark's pieces ------------------------------------------------------------------
def test_the_benchmark_tasks_and_its_picture(tmp_path):
    from benchmarks.tasks import picture, summarise, table, task_for

    assert task_for(3, "two", 1) is None
    two = task_for(5, "two", 1)
    assert [len(t.cubes) for t in two] == [3, 2] and sorted(c for t in two for c in t.cubes) == sorted(SIX[:5])
    assert [t.place for t in task_for(2, "pads", 1)] == ["pad:A", "pad:B"]
    given = {"success": True, "observed": [], "failure_reason": "", "sim_time_s": 20.0, "wall_time_s": 40.0,
             "real_time_factor": 0.5, "real_time_factor_cpu": 2.0, "sim_s_per_cube": 10.0, "wall_s_per_cube": 20.0}
    runs = [{"cubes": n, "shape": "one", "seed": 1, "task": "", "tree_nodes": 10 * n, "compile_ms": 1.0,
             "given": given, "demo": {"reproduced": n == 2, "layouts": [{"success": True}], "refused": None,
                                      "robot": None, "recognised": ""}} for n in (2, 3)]
    summary = summarise(runs, [{"cubes": 2, "shape": "one", "tree_nodes": 20, "compile_ms": 1.0}])
    assert summary["success_rate"] == 1.0 and summary["demo_success_rate"] == 0.5
    assert summary["generalisation_rate"] == 1.0 and len(summary["rows"]) == 2
    assert "demo 3 cubes one seed 1 not reproduced" in table(summary)
    assert picture(summary, tmp_path / "tasks.png").stat().st_size > 0


def test_the_benchmark_runs_one_unit_per_run_and_new_layouts_never_reuse_a_task_seed():
    from benchmarks.tasks import demo_unit, given_unit, layout_seeds, layout_unit
    from sweeps.executor import Unit

    for fn in (given_unit, demo_unit, layout_unit):  # Ray workers import a unit's function by name
        Unit(("k",), fn)
    seeds = [layout_seeds(seed, 10) for seed in (1, 2, 3)]
    assert all(len(set(s)) == 10 for s in seeds)
    assert not set(seeds[0]) & set(seeds[1]) and not {1, 2, 3} & set(sum(seeds, []))


def test_a_read_only_benchmark_judges_a_demonstration_by_the_program_read_and_never_runs_the_robot(monkeypatch):
    import benchmarks.tasks as bench
    import scenes.hand.demonstrator as demonstrator
    import scenes.scenarios.demo_cube_stacking as scenario
    from planners.demonstration import DemonstrationError

    towers = bench.task_for(4, "two", 1)
    monkeypatch.setattr(demonstrator, "render_demonstration", lambda *a, **k: [None] * 30)
    monkeypatch.setattr(bench, "robot_run", lambda *a, **k: pytest.fail("the robot ran"))
    monkeypatch.setattr(scenario, "recognise", lambda demo: (task_to_therbligs(towers), None, None))
    right = bench.demo_run(towers, 1, 10.0, 4, read_only=True)
    assert right["reproduced"] and right["read_right"] and right["robot"] is None and right["program"]
    other = [Tower(tuple(reversed(t.cubes))) for t in towers]
    monkeypatch.setattr(scenario, "recognise", lambda demo: (task_to_therbligs(other), None, None))
    wrong = bench.demo_run(towers, 1, 10.0, 4, read_only=True)
    assert not wrong["reproduced"] and not wrong["read_right"] and wrong["refused"] is None

    def refuse(demo):
        raise DemonstrationError(["frames 3-9: a grasp, but of no cube seen"])

    monkeypatch.setattr(scenario, "recognise", refuse)
    refused = bench.demo_run(towers, 1, 10.0, 4, read_only=True)
    assert refused["refused"] == ["frames 3-9: a grasp, but of no cube seen"] and not refused["reproduced"]
    compiled = bench.given_unit(4, "two", 1, 10.0, run=False)
    assert compiled["given"] is None and compiled["tree_nodes"] > 0
    runs = [dict(compiled, demo=d) for d in (right, wrong, refused)]
    summary = bench.summarise(runs, [])
    assert summary["success_rate"] is None and summary["rows"][0]["runs"] == 0
    assert summary["demo_read_rate"] == pytest.approx(1 / 3) and summary["wrong_programs"] == 1
    assert "wrong programs 1" in bench.table(summary)


def test_benchmark_seeds_may_be_a_range():
    from benchmarks.tasks import _int_list

    assert _int_list("20:23,30", "seeds", 0, 99) == [20, 21, 22, 30]
    with pytest.raises(Exception, match="A:B"):
        _int_list("20:x", "seeds", 0, 99)


def test_a_given_task_run_again_in_the_same_process_after_another_unit_gives_the_same_run():
    """A bench worker runs unit after unit in one process: a seeded world and a compiled program
    on PyBullet must give the same run whatever ran before it (no client, blackboard or RNG state
    carried over).  Only the wall-clock figures may differ."""
    from benchmarks.tasks import given_unit

    wall = {"wall_time_s", "real_time_factor", "real_time_factor_cpu", "wall_s_per_cube"}

    def run(n, shape):
        given = given_unit(n, shape, 1, 120.0)["given"]
        return {k: v for k, v in given.items() if k not in wall}

    first = run(2, "one")
    other = run(2, "pads")
    again = run(2, "one")
    assert first["success"] and first["cube_positions"] and other["cube_positions"]
    assert again == first
