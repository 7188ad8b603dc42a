"""The therblig vocabulary, its text form and the hand-state grammar."""

import itertools

import pytest

from planners.therbligs import (GrammarError, ProgramError, Therblig, TherbligKind, order_to_therbligs, parse_therbligs,
                                stack_order_from_therbligs, validate)
from skills.errors import TherbligError

T = TherbligKind
PROGRAM = "TE green, G green, TL green→blue, R green on blue, TE red, G red, TL red->green, R red on green"


def refusal(text, **kwargs):
    with pytest.raises(ProgramError) as info:
        validate(parse_therbligs(text), **kwargs)
    return str(info.value)


def test_each_kind_is_described_in_gilbreths_words():
    words = {T.SH: "search", T.SHP: "search precisely", T.TE: "transport empty", T.G: "grasp",
             T.TL: "transport loaded", T.R: "release"}
    for kind, word in words.items():
        assert kind.description.startswith(word + ":")
        assert kind.__doc__ == kind.description


def test_therblig_text_form():
    assert str(Therblig(T.TE, "green")) == "TE green"
    assert str(Therblig(T.TL, "green", "blue")) == "TL green->blue"
    assert str(Therblig(T.R, "green", "blue")) == "R green on blue"
    assert str(Therblig("SHP", "red")) == "SHP red"  # kinds may be given by name


def test_parse_accepts_both_arrows_on_case_and_separators():
    seq = parse_therbligs(PROGRAM)
    assert [str(t) for t in seq] == ["TE green", "G green", "TL green->blue", "R green on blue",
                                     "TE red", "G red", "TL red->green", "R red on green"]
    assert parse_therbligs("te Green; g GREEN\n tl green -> blue, r green ON blue") == seq[:4]


def test_text_form_parses_back_to_the_same_program():
    seq = order_to_therbligs(["red", "blue", "green"])
    assert parse_therbligs(", ".join(str(t) for t in seq)) == seq


@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("TE green,, G green", "therblig 2: empty item"),
    ("XX green", "unknown therblig 'XX'"),
    ("TL green", "TL needs a target"),
    ("R green", "R needs a target"),
    ("G green->blue", "G takes one object"),
    ("TE green blue", "cannot read"),
])
def test_parse_errors_say_what_is_wrong(text, words):
    with pytest.raises(ProgramError, match=words.replace("(", r"\(")):
        parse_therbligs(text)


def test_program_error_is_a_therblig_error():
    assert issubclass(ProgramError, TherbligError)


def test_a_valid_program_passes_and_sh_shp_are_allowed_anywhere():
    seq = parse_therbligs("SH green, TE green, SHP green, G green, SH blue, TL green->blue, R green on blue")
    assert validate(seq) == seq


@pytest.mark.parametrize("text, position, rule", [
    ("G green, TL green->blue, R green on blue", 1, "G follows TE of the same object"),
    ("TE green, G red", 2, "G follows TE of the same object"),
    ("TL green->blue", 1, "TL follows G of the same object"),
    ("TE green, TL green->blue", 2, "TL follows G of the same object"),
    ("TE green, G green, TL red->blue", 3, "TL follows G of the same object"),
    ("TE green, G green, TL green->green", 3, "TL x->y needs y different from x"),
    ("TE green, G green, R green on blue", 3, "R follows TL of the same object"),
    ("TE green, G green, TL green->blue, R green on red", 4, "R x on y follows TL x->y with the same y"),
    ("TE green, G green, TE red", 3, "TE needs an empty hand"),
    ("TE green, G green, G green", 3, "G needs an empty hand"),
    ("TE red, G red, TL red->blue, R red on blue, TE green, G green, TL green->blue", 7,
     "a cube is placed only on a free cube"),
    ("TE red, G red, TL red->blue, R red on blue, TE blue", 5, "only a free cube can be picked"),
    ("TE green, G green, TL green->blue", 3, "a program ends with an empty hand"),
    ("TE green", 1, "a program ends with an empty hand"),
])
def test_grammar_violations_name_the_position_and_the_rule(text, position, rule):
    message = refusal(text)
    assert message.startswith(f"therblig {position} ("), message
    assert f"(rule: {rule}" in message, message


def test_the_message_of_the_brief_example():
    message = refusal("TE green, G green, TL red->blue")
    assert message == ("therblig 3 (TL red->blue): the hand holds green, not red "
                       "(rule: TL follows G of the same object)")
    assert refusal("TL red->blue") == ("therblig 1 (TL red->blue): TL needs the hand to hold red "
                                       "(rule: TL follows G of the same object)")


def test_unknown_objects_are_refused_when_the_scene_is_known():
    message = refusal("TE green, G green, TL green->purple, R green on purple", known_objects=["green", "red", "blue"])
    assert message.startswith("therblig 3 (TL green->purple): unknown object 'purple'")
    validate(parse_therbligs(PROGRAM), known_objects=["green", "red", "blue"])


def test_lifting_a_placed_cube_frees_the_cube_below():
    seq = parse_therbligs("TE red, G red, TL red->blue, R red on blue, TE red, G red, TL red->green, "
                          "R red on green, TE blue, G blue, TL blue->red, R blue on red")
    assert validate(seq) == seq
    assert stack_order_from_therbligs(seq) == ["green", "red", "blue"]


def test_order_to_therbligs_stacks_bottom_to_top():
    seq = order_to_therbligs(["blue", "red", "green"])
    assert [str(t) for t in seq] == ["TE red", "G red", "TL red->blue", "R red on blue",
                                     "TE green", "G green", "TL green->red", "R green on red"]


@pytest.mark.parametrize("order", list(itertools.permutations(["green", "red", "blue"])))
def test_order_and_stack_order_are_inverse(order):
    assert stack_order_from_therbligs(order_to_therbligs(list(order))) == list(order)


@pytest.mark.parametrize("order, words", [(["red"], "at least two"), (["red", "red"], "each cube once")])
def test_bad_orders_are_refused(order, words):
    with pytest.raises(ProgramError, match=words):
        order_to_therbligs(order)


def test_two_separate_stacks_are_not_one_order():
    seq = parse_therbligs("TE red, G red, TL red->blue, R red on blue, TE green, G green, TL green->yellow, "
                          "R green on yellow")
    with pytest.raises(ProgramError, match="2 stacks"):
        stack_order_from_therbligs(seq)


def test_a_grammar_error_says_which_therblig_broke_the_rule():
    seq = parse_therbligs("TE red, G red, TL red->blue, TE green")
    with pytest.raises(GrammarError, match=r"therblig 4 \(TE green\): the hand still holds red") as info:
        validate(seq)
    assert info.value.position == 4 and isinstance(info.value, ProgramError)
    with pytest.raises(GrammarError, match="red grasped but never released") as info:
        validate(seq[:3])
    assert info.value.position == 3


def test_the_frames_a_therblig_was_seen_in_do_not_change_what_it_is():
    seen = Therblig(TherbligKind.TL, "red", "blue", first_frame=12, last_frame=30)
    assert seen == Therblig(TherbligKind.TL, "red", "blue") and str(seen) == "TL red->blue"
    assert (seen.first_frame, seen.last_frame) == (12, 30)
