"""Pre-flight checks: every command refuses bad input before it renders, trains or moves anything.

Each case runs through ``therblig.cli.main`` and checks exit code 2, one line on stderr, and that
the work (the scenario run, the demonstration) was never started and nothing was written.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from common import checks
from therblig.cli import main


@pytest.fixture
def started(monkeypatch):
    """Records whether a command got as far as its work: the runner or the demonstration."""
    calls = []
    import therblig.commands.demo_cube_stacking as demo
    import therblig.commands.run_cube_stacking as run

    monkeypatch.setattr(run, "run_scenario", lambda *a, **k: calls.append("run_scenario"))
    monkeypatch.setattr(demo, "demonstrate", lambda *a, **k: calls.append("demonstrate"))
    return calls


def refused(capsys, *argv) -> str:
    code = main(list(argv))
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("therblig: error:"), err
    assert "Traceback" not in err
    return lines[0]


def unwritable_folder(tmp_path) -> str:
    """An existing folder nobody can write into (even root: /proc), else a read-only one."""
    if os.geteuid() == 0:
        return "/proc"
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    return str(folder)


# defect 4: an --out that cannot take the results is discovered before the robot moves
def test_an_existing_folder_that_cannot_be_written_is_refused_before_the_run(capsys, started, tmp_path):
    line = refused(capsys, "run", "cube-stacking", "--out", unwritable_folder(tmp_path))
    assert "cannot create a file in" in line and started == []


def test_program_xml_being_a_folder_is_refused_before_the_run(capsys, started, tmp_path):
    (tmp_path / "program.xml").mkdir()
    line = refused(capsys, "run", "cube-stacking", "--out", str(tmp_path))
    assert "program.xml is a folder" in line and started == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["program.xml"]  # the probe left nothing


def test_demo_out_with_a_folder_in_the_way_is_refused_before_rendering(capsys, started, tmp_path):
    (tmp_path / "demonstration.npz").mkdir()
    refused(capsys, "demo", "cube-stacking", "--out", str(tmp_path))
    assert started == []


def test_an_out_folder_that_does_not_exist_yet_is_accepted_without_being_made(tmp_path):
    assert checks.writable_out_dir(str(tmp_path / "a" / "b")) == tmp_path / "a" / "b"
    assert not (tmp_path / "a").exists()


# defect 6: NaN and infinity refused in demo like in run; a bad manifest refused before rendering
@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "0"])
def test_demo_timeout_must_be_a_positive_finite_number(capsys, started, value):
    line = refused(capsys, "demo", "cube-stacking", "--timeout", value)
    assert "--timeout" in line and started == []


def test_demo_models_missing_or_not_a_manifest_is_refused_before_rendering(capsys, started, tmp_path):
    refused(capsys, "demo", "cube-stacking", "--models", str(tmp_path / "BAD"))
    bad = tmp_path / "manifest.json"
    bad.write_text("{}")
    line = refused(capsys, "demo", "cube-stacking", "--models", str(bad))
    assert "manifest" in line and started == []


@pytest.mark.parametrize("argv", [
    ("run", "cube-stacking", "--timeout", "nan"),
    ("run", "cube-stacking", "--seed", "-1"),
    ("run", "cube-stacking", "--cube-at", "red=nan,0.1"),
    ("run", "teleop", "--safety-distance", "nan"),
    ("run", "endoscope-follow", "--out", ""),
    ("bench", "stacking", "--timeout", "inf"),
    ("bench", "faults", "--timeout", "nan"),
])
def test_nan_inf_and_negative_numbers_are_refused_everywhere(capsys, started, argv):
    refused(capsys, *argv)
    assert started == []


# defect 7: a negative seed is one clear line, not an internal error
def test_bench_hals_negative_seed_is_one_clear_line(capsys):
    line = refused(capsys, "bench", "hals", "--seed", "-1")
    assert "--seed" in line and "internal error" not in line


# defect 9: empty options refused, not replaced by defaults; a cube placed twice refused
@pytest.mark.parametrize("option", ["--order", "--program", "--out"])
def test_an_empty_option_is_refused_not_replaced_by_its_default(capsys, started, option):
    line = refused(capsys, "run", "cube-stacking", option, "")
    assert option in line and "empty" in line and started == []


def test_demo_empty_order_is_refused(capsys, started):
    refused(capsys, "demo", "cube-stacking", "--order", "")
    assert started == []


def test_a_cube_placed_twice_is_refused(capsys, started):
    line = refused(capsys, "run", "cube-stacking", "--cube-at", "red=0.30,0.10", "--cube-at", "red=0.25,-0.1")
    assert "twice" in line and started == []


def test_program_xml_folder_is_refused_before_reading_the_demonstration(capsys, tmp_path):
    demo = tmp_path / "demo.npz"
    demo.write_bytes(b"not read")
    (tmp_path / "out.xml").mkdir()
    line = refused(capsys, "program", "--from-demo", str(demo), "--xml", str(tmp_path / "out.xml"))
    assert "is a folder" in line


@pytest.mark.parametrize("check, text", [
    (checks.finite_float, "nan"), (checks.finite_float, "1e999"), (checks.finite_float, ""),
    (checks.positive_float, "-1"), (checks.positive_int, "0"), (checks.nonnegative_int, "1.5"),
    (checks.nonempty, "  "), (checks.existing_file, "/"),
])
def test_the_shared_checks_refuse_with_argparse_errors(check, text):
    with pytest.raises(argparse.ArgumentTypeError):
        check(text)


def test_the_shared_checks_pass_good_values(tmp_path):
    assert checks.finite_float("-2.5") == -2.5 and checks.positive_int("3") == 3
    assert checks.nonnegative_int("0") == 0 and checks.nonempty("x") == "x"
    assert checks.check_out_dir(tmp_path, ["program.xml"]) == Path(tmp_path)
