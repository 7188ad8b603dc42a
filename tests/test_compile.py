"""The compiler: which nodes it inserts, in what order, with which bounds; printing and drawing."""

import py_trees
import pytest
from py_trees.common import Status

from behaviours.pick_place import Grasp, PutDown, Search, SearchClear, SearchPrecisely
from skills.pick_place import PICK_FULL_VIEW
from behaviours.control import Fallback, Sequence
from planners.compile import ForceFailure, RetryUntilSuccessful, bind, compile, make_node, placements
from planners.draw import ascii_tree, draw_tree
from planners.therbligs import ProgramError, order_to_therbligs, parse_therbligs
from therblig.testing.fakes import FakeWorld, run


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def leaves(root):
    return [n.name for n in root.iterate() if not n.children]


def test_searches_are_inserted_around_every_pick_and_place():
    root = compile(parse_therbligs("TE green, G green, TL green->blue, R green on blue"))
    assert leaves(root) == ["SH green (survey)", "SH blue (survey)",
                            "SH green (look)", "green at level 1 on blue?", "blue tower 1 high",  # how high? (a fresh look)
                            "nothing stands on blue yet",
                            "1 green on blue already?",  # the level is placed only if the look did not find it
                            "holding green", "SH green", "TE green", "SHP green", "G green", "let green settle",
                            "SH blue", "TL green->blue", "let green settle",
                            "SHP blue", "put green back",  # the last look at the target, else put back
                            "R green on blue", "SHP green (check)", "green on blue?", "let green settle",
                            "let the towers come to rest",  # the tower, at the end and at rest
                            "SH green (look)", "green at level 1 on blue?"]
    root = compile(parse_therbligs("TE green, G green, TL green->blue, R green on blue"), settle_time=0)
    assert [n for n in leaves(root) if "settle" in n] == []


def test_each_level_is_checked_first_and_placed_only_if_it_is_not_there():
    root = compile(order_to_therbligs(["blue", "red", "green"]), subtrees=False)  # the levels inline
    assert isinstance(root, Sequence)  # BT.CPP's Sequence (behaviours.bt): resumes a RUNNING child
    survey, build = root.children
    assert survey.name == "look at the table"
    assert leaves(survey) == ["SH red (survey)", "SH blue (survey)", "SH green (survey)"]
    assert isinstance(build, RetryUntilSuccessful) and build.num_attempts == 3  # two repairs
    how_high, *levels = build.children[0].children
    # every pass first looks down the tower once, top first: the first cube seen at its level says
    # how high the tower stands (from above only its top face shows)
    assert isinstance(how_high, Fallback) and how_high.name == "how high is the tower on blue?"
    assert leaves(how_high) == ["SH green (look)", "green at level 2 on blue?", "blue tower 2 high",
                                "SH red (look)", "red at level 1 on blue?", "blue tower 1 high",
                                "nothing stands on blue yet"]
    assert [c.name for c in levels] == ["1 red on blue", "2 green on red", "tower intact?"]
    for k, level in enumerate(levels[:2], start=1):
        assert isinstance(level, Fallback)
        assert [c.name for c in level.children] == [f"{level.name} already?", level.name.replace(" ", " put ", 1)]
        assert level.children[0].code == f"@tower_blue >= {k}"  # what the look found, not a look of its own
    assert leaves(levels[2]) == ["let the towers come to rest", "SH green (look)", "green at level 2 on blue?"]
    by_name = {n.name: n for n in root.iterate()}
    assert isinstance(by_name["SH green (look)"], SearchClear)
    assert by_name["green at level 2 on blue?"].port_spec == {"cube": "{cubes/green}", "base": "{cubes/blue}",
                                                              "level": "2"}


def test_before_release_the_target_must_still_be_at_its_level_or_the_cube_goes_back():
    root = compile(order_to_therbligs(["blue", "red", "green"]))
    by_name = {n.name: n for n in root.iterate()}
    guard = by_name["red still at level 1? or put green back"]
    look, back = guard.children
    assert [c.name for c in look.children] == ["SHP red", "red at level 1 on blue?"]
    assert isinstance(back, ForceFailure) and isinstance(back.decorated, PutDown)
    assert back.decorated.port_spec == {"colour": "green", "at": "{cubes/green}"}  # where green was picked
    # on the base, the last look is SHP alone (the base is level 0 wherever it stands)
    assert [c.name for c in by_name["SHP blue or put red back"].children] == ["SHP blue", "then fail (red put back)"]


def test_put_back_is_not_a_placement():
    root = compile(order_to_therbligs(["blue", "red", "green"]))
    assert any(isinstance(n, PutDown) for n in root.iterate())
    assert placements(root) == [("red", "blue"), ("green", "red")]


def test_levels_follow_the_towers_a_program_builds():
    root = compile(parse_therbligs("TE red, G red, TL red->blue, R red on blue, "
                                   "TE green, G green, TL green->yellow, R green on yellow"), subtrees=False)  # the levels inline
    build = root.children[1].children[0]
    assert [c.name for c in build.children] == ["how high are the towers?", "1 red on blue", "2 green on yellow",
                                                "every tower intact?"]
    assert [c.name for c in build.children[0].children] == ["how high is the tower on blue?",
                                                             "how high is the tower on yellow?"]
    assert build.children[1].children[0].code == "@tower_blue >= 1"
    assert build.children[2].children[0].code == "@tower_yellow >= 1"
    assert leaves(build.children[3]) == ["let the towers come to rest", "SH red (look)", "red at level 1 on blue?",
                                         "SH green (look)", "green at level 1 on yellow?"]


def test_sh_and_shp_in_the_input_are_not_doubled():
    plain = compile(parse_therbligs("TE green, G green, TL green->blue, R green on blue"))
    with_searches = compile(parse_therbligs("SH green, TE green, SHP green, G green, SH blue, TL green->blue, "
                                            "R green on blue"))
    assert leaves(plain) == leaves(with_searches)


def test_ports_wire_estimates_through_the_blackboard():
    root = compile(order_to_therbligs(["blue", "red"]))
    by_name = {n.name: n for n in root.iterate()}
    assert by_name["SH red"].port_spec == {"colour": "red", "estimate": "{cubes/red}"}
    assert by_name["SHP red"].port_spec == {"colour": "red", "estimate": "{cubes/red}", "refined": "{cubes/red}",
                                           "full_view": str(PICK_FULL_VIEW)}  # a pick: half its face must show
    assert by_name["TL red->blue"].port_spec == {"colour": "red", "onto": "{cubes/blue}"}
    assert isinstance(by_name["SH red"], Search) and isinstance(by_name["G red"], Grasp)


def test_retry_bounds_are_the_compiler_parameters():
    root = compile(order_to_therbligs(["blue", "red"]), max_grasp_attempts=4, max_replace_attempts=5, max_repairs=1)
    retries = {n.name: n.num_attempts for n in root.iterate() if isinstance(n, RetryUntilSuccessful)}
    assert retries == {"build (up to 1 repairs)": 2, "1 carry red to blue (5 attempts)": 5,
                       "1 pick red (4 attempts)": 4}


@pytest.mark.parametrize("kwargs", [{"max_grasp_attempts": 0}, {"max_replace_attempts": 1.5}, {"max_repairs": -1},
                                    {"max_repairs": True}])
def test_bad_bounds_are_refused(kwargs):
    with pytest.raises(ProgramError, match="at least"):
        compile(order_to_therbligs(["blue", "red"]), **kwargs)


def test_the_target_is_looked_at_closely_before_release_unless_told_not_to():
    names = leaves(compile(order_to_therbligs(["blue", "red"])))
    assert names.index("TL red->blue") < names.index("SHP blue") < names.index("R red on blue")
    root = compile(order_to_therbligs(["blue", "red"]))
    shp = {n.name: n for n in root.iterate()}["SHP blue"]
    # it must see blue's whole top face: past a held cube hanging low, part of it is hidden (issue 15)
    assert isinstance(shp, SearchPrecisely) and shp.port_spec == {"colour": "blue", "estimate": "{cubes/blue}",
                                                                  "refined": "{cubes/blue}", "full_view": "0.9"}
    names = leaves(compile(order_to_therbligs(["blue", "red"]), refine_target=False))
    assert "SHP blue" not in names and "put red back" not in names


def test_the_survey_can_be_left_out():
    root = compile(order_to_therbligs(["blue", "red"]), survey=False)
    assert leaves(root)[0] == "SH red (look)" and not any("survey" in n for n in leaves(root))


def test_a_cube_missing_from_the_table_stops_the_program_before_anything_moves():
    world = FakeWorld()
    world.fail("Search", "green", "no green pixels in the top camera image")
    bt, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"])), world)
    assert status == Status.FAILURE
    assert {s for s, c in world.log} == {"Search"}
    assert "no green pixels" in bt.root.children[0].children[-1].feedback_message


def test_without_the_check_the_place_ends_with_release():
    root = compile(order_to_therbligs(["blue", "red"]), check_placement=False)
    put = {n.name: n for n in root.iterate()}["1 put red on blue"]
    assert leaves(put)[-1] == "R red on blue"


def test_a_program_that_breaks_the_grammar_is_refused_before_a_tree_is_built():
    with pytest.raises(ProgramError, match=r"therblig 1 \(G green\).*rule: G follows TE"):
        compile(parse_therbligs("G green, TL green->blue, R green on blue"))
    with pytest.raises(ProgramError, match="unknown object 'pink'"):
        compile(parse_therbligs("TE pink, G pink, TL pink->blue, R pink on blue"), known_objects=["red", "blue"])


def test_make_node_refuses_unknown_tags_and_dotted_names():
    with pytest.raises(ProgramError, match="unknown node tag 'Jump'"):
        make_node("Jump", "j")
    with pytest.raises(ProgramError, match="dots"):
        make_node("Holding", "a.b", cube="red")


def test_compiled_tree_is_unbound_until_bind():
    root = compile(order_to_therbligs(["blue", "red"]))
    assert all(getattr(n, "arm", None) is None for n in root.iterate())
    world = FakeWorld()
    bt = bind(root, world.arm, skill_factory=world.factory())
    assert all(n.arm is world.arm for n in bt.root.iterate() if hasattr(n, "arm"))
    with pytest.raises(ProgramError):
        bind(root, None)


@pytest.mark.parametrize("order", [["green", "red", "blue"], ["red", "blue", "green"]])
def test_every_order_runs_to_its_stack_in_the_fake_world(order):
    world = FakeWorld()
    _, status, ticks = run(compile(order_to_therbligs(order)), world)
    assert status == Status.SUCCESS
    assert world.stack_order() == order


def test_ascii_tree_shows_every_node():
    root = compile(order_to_therbligs(["blue", "red"]))
    text = ascii_tree(root)
    for node in root.iterate():
        assert node.name in text
    assert "SH red" in ascii_tree(root, unicode=False)


def test_draw_tree_always_writes_a_picture(tmp_path):
    root = compile(order_to_therbligs(["blue", "red", "green"]))
    path = tmp_path / "tree.png"
    used = draw_tree(root, path)
    assert used in ("graphviz", "matplotlib")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["tree.png"]  # no temporary file left behind
    used = draw_tree(root, tmp_path / "mpl.png", backend="matplotlib")
    assert used == "matplotlib" and (tmp_path / "mpl.png").stat().st_size > 1000


def test_without_graphviz_auto_falls_back_and_graphviz_says_how_to_install(tmp_path, monkeypatch):
    import planners.draw as draw
    from skills.errors import ConfigurationError

    monkeypatch.setattr(draw.shutil, "which", lambda name: None)
    root = compile(order_to_therbligs(["blue", "red"]))
    assert draw_tree(root, tmp_path / "auto.png") == "matplotlib"
    with pytest.raises(ConfigurationError, match="apt-get install graphviz"):
        draw_tree(root, tmp_path / "dot.png", backend="graphviz")
    assert not (tmp_path / "dot.png").exists()


def test_bind_forgets_an_earlier_runs_beliefs_but_keeps_the_programs_port_values():
    world = FakeWorld()
    run(compile(order_to_therbligs(["blue", "red"])), world)
    bb = py_trees.blackboard.Blackboard
    assert bb.exists("/cubes/red") and bb.get("/held") is None
    bb.set("/held", "red")
    root = compile(order_to_therbligs(["blue", "green"]))
    bind(root, FakeWorld().arm)
    assert not bb.exists("/cubes/red") and not bb.exists("/held")
    _, status, _ = run(root, FakeWorld())
    assert status == Status.SUCCESS
