"""The compiler: which nodes it inserts, in what order, with which bounds; printing and drawing."""

import py_trees
import pytest
from py_trees.common import Status

from behaviours.pick_place import Grasp, Search, SearchPrecisely
from planners.compile import RetryUntilSuccessful, bind, compile, make_node
from planners.draw import ascii_tree, draw_tree
from planners.therbligs import ProgramError, order_to_therbligs, parse_therbligs
from tests.fake_arm import FakeWorld, run


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def leaves(root):
    return [n.name for n in root.iterate() if not n.children]


def test_searches_are_inserted_around_every_pick_and_place():
    root = compile(parse_therbligs("TE green, G green, TL green->blue, R green on blue"))
    assert leaves(root) == ["SH green (survey)", "SH blue (survey)", "holding green", "SH green", "TE green",
                            "SHP green", "G green", "let green settle", "SH blue", "TL green->blue",
                            "let green settle", "SHP blue", "R green on blue", "SHP green (check)", "green on blue?",
                            "let green settle"]
    root = compile(parse_therbligs("TE green, G green, TL green->blue, R green on blue"), settle_time=0)
    assert [n for n in leaves(root) if "settle" in n] == []


def test_one_placement_unit_per_release_in_program_order():
    root = compile(order_to_therbligs(["blue", "red", "green"]))
    assert isinstance(root, py_trees.composites.Sequence) and root.memory
    assert [c.name for c in root.children] == ["look at the table", "1 red on blue (2 attempts)",
                                               "2 green on red (2 attempts)"]
    assert leaves(root.children[0]) == ["SH red (survey)", "SH blue (survey)", "SH green (survey)"]


def test_sh_and_shp_in_the_input_are_not_doubled():
    plain = compile(parse_therbligs("TE green, G green, TL green->blue, R green on blue"))
    with_searches = compile(parse_therbligs("SH green, TE green, SHP green, G green, SH blue, TL green->blue, "
                                            "R green on blue"))
    assert leaves(plain) == leaves(with_searches)


def test_ports_wire_estimates_through_the_blackboard():
    root = compile(order_to_therbligs(["blue", "red"]))
    by_name = {n.name: n for n in root.iterate()}
    assert by_name["SH red"].port_spec == {"colour": "red", "estimate": "{cubes/red}"}
    assert by_name["SHP red"].port_spec == {"colour": "red", "estimate": "{cubes/red}", "refined": "{cubes/red}"}
    assert by_name["TL red->blue"].port_spec == {"colour": "red", "onto": "{cubes/blue}"}
    assert isinstance(by_name["SH red"], Search) and isinstance(by_name["G red"], Grasp)


def test_retry_bounds_are_the_compiler_parameters():
    root = compile(order_to_therbligs(["blue", "red"]), max_grasp_attempts=4, max_replace_attempts=5)
    retries = {n.name: n.num_attempts for n in root.iterate() if isinstance(n, RetryUntilSuccessful)}
    assert retries == {"1 red on blue (5 attempts)": 5, "1 pick red (4 attempts)": 4}


@pytest.mark.parametrize("kwargs", [{"max_grasp_attempts": 0}, {"max_replace_attempts": 1.5}])
def test_bad_bounds_are_refused(kwargs):
    with pytest.raises(ProgramError, match="at least 1"):
        compile(order_to_therbligs(["blue", "red"]), **kwargs)


def test_the_target_is_looked_at_closely_before_release_unless_told_not_to():
    names = leaves(compile(order_to_therbligs(["blue", "red"])))
    assert names.index("TL red->blue") < names.index("SHP blue") < names.index("R red on blue")
    root = compile(order_to_therbligs(["blue", "red"]))
    shp = {n.name: n for n in root.iterate()}["SHP blue"]
    assert isinstance(shp, SearchPrecisely) and shp.port_spec == {"colour": "blue", "estimate": "{cubes/blue}",
                                                                  "refined": "{cubes/blue}"}
    assert "SHP blue" not in leaves(compile(order_to_therbligs(["blue", "red"]), refine_target=False))


def test_the_survey_can_be_left_out():
    root = compile(order_to_therbligs(["blue", "red"]), survey=False)
    assert leaves(root)[0] == "holding red" and not any("survey" in n for n in leaves(root))


def test_a_cube_missing_from_the_table_stops_the_program_before_anything_moves():
    world = FakeWorld()
    world.fail("Search", "green", "no green pixels in the top camera image")
    bt, status, _ = run(compile(order_to_therbligs(["blue", "red", "green"])), world)
    assert status == Status.FAILURE
    assert {s for s, c in world.log} == {"Search"}
    assert "no green pixels" in bt.root.children[0].children[-1].feedback_message


def test_without_the_check_the_place_ends_with_release():
    root = compile(order_to_therbligs(["blue", "red"]), check_placement=False)
    assert leaves(root)[-1] == "R red on blue"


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
