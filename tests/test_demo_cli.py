"""`therblig demo cube-stacking`: demonstrate, recognise, compile, run on the UR3, compare stacks."""

import json

from therblig.cli import main as cli


def test_the_robot_repeats_the_demonstrated_stack_and_writes_its_artefacts(tmp_path, capsys):
    out = tmp_path / "demo"
    code = cli(["demo", "cube-stacking", "--order", "red,blue,green", "--seed", "4", "--json", "--out", str(out)])
    result = json.loads(capsys.readouterr().out)
    assert code == 0, result
    assert result["success"] is True
    assert result["demonstrated_order"] == ["red", "blue", "green"]
    assert result["observed_order"] == ["red", "blue", "green"]
    assert result["recognised_therbligs"] == ["TE blue", "G blue", "TL blue->red", "R blue on red",
                                              "TE green", "G green", "TL green->blue", "R green on blue"]
    for name in ("demonstration.npz", "demonstration.gif", "contact_sheet.png", "program.xml", "tree.png",
                 "result.json"):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "result.json").read_text())["success"] is True


def test_bad_orders_are_refused_in_one_line_before_anything_is_rendered(capsys):
    for order in ("red,red,blue", "red,pink", "red"):
        assert cli(["demo", "cube-stacking", "--order", order]) == 2
        err = capsys.readouterr().err
        assert err.startswith("therblig: error:") and err.count("\n") == 1, err


def test_a_negative_seed_is_refused_in_one_line_before_anything_is_rendered(capsys):
    assert cli(["demo", "cube-stacking", "--seed", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("therblig: error: argument --seed:") and "whole number >= 0" in err, err
    assert err.count("\n") == 1, err
