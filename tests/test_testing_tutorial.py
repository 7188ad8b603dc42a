"""docs/testing.md teaches by complete test files: each must pass as written, outside this repository.

The first Python block is the tutorial's promise ("copy it and run pytest"); it is written to a
temporary folder and run by pytest in a fresh interpreter, with the therblig plugin enabled the
way a user would (installed: nothing to do; from a checkout: ``-p therblig.testing.plugin``).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from importlib.metadata import entry_points
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "testing.md"


def python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", DOC.read_text(encoding="utf-8"), flags=re.S | re.M)


def plugin_installed() -> bool:
    return any(ep.value == "therblig.testing.plugin" for ep in entry_points(group="pytest11"))


def run_pytest(folder: Path, *args: str, enable_plugin: bool = True) -> subprocess.CompletedProcess:
    """pytest on ``folder`` in a fresh interpreter that finds this checkout's therblig first, with
    the plugin enabled as a user of a checkout would (``-p``) unless it is installed already."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
               OMP_NUM_THREADS="1")
    env.pop("PYTEST_ADDOPTS", None)
    plugin = ["-p", "therblig.testing.plugin"] if enable_plugin and not plugin_installed() else []
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *plugin, *args,
                           str(folder)], cwd=folder, env=env, capture_output=True, text=True, timeout=600)


def outcomes(junit: Path) -> dict[str, str]:
    """``{file stem::test name: "passed" | "failed" | ...}`` from pytest's JUnit XML report."""
    result = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        verdict = next((child.tag for child in case if child.tag in ("failure", "error", "skipped")), "passed")
        result[f"{case.get('classname').rsplit('.', 1)[-1]}::{case.get('name')}"] = verdict
    return result


def test_the_tutorial_s_code_blocks_are_test_files_that_pass_outside_the_repository(tmp_path):
    first, *recipes = python_blocks()
    assert "def test_" in first and "fake_world" in first  # the first block is the test file, using fixtures
    assert len(recipes) == 4  # a new skill, a retry, a Groot2 program, a simulated scene
    assert ROOT not in tmp_path.parents
    (tmp_path / "test_my_behaviours.py").write_text(first, encoding="utf-8")
    for i, block in enumerate(recipes):
        (tmp_path / f"test_recipe_{i}.py").write_text(block, encoding="utf-8")
    # and one wrong expectation, so the run shows it can fail
    (tmp_path / "test_wrong.py").write_text("def test_wrong(fake_world):\n    assert fake_world.steps == 4\n")

    done = run_pytest(tmp_path, "--junitxml", str(tmp_path / "report.xml"))

    seen = outcomes(tmp_path / "report.xml")
    assert done.returncode == 1, done.stdout + done.stderr
    assert seen.pop("test_wrong::test_wrong") == "failure"
    assert sum(1 for k in seen if k.startswith("test_my_behaviours::")) == first.count("\ndef test_")
    assert len(seen) == sum(block.count("\ndef test_") for block in (first, *recipes))
    assert all(verdict == "passed" for verdict in seen.values()), done.stdout


def test_pyproject_declares_the_pytest_plugin():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["entry-points"]["pytest11"] == {"therblig": "therblig.testing.plugin"}
    assert any(p.startswith("pytest") for p in project["optional-dependencies"]["test"])


def test_the_repository_s_conftest_loads_the_plugin_once_however_it_is_enabled(tmp_path):
    # this repo's conftest registers the plugin only when it is absent: alone it provides the
    # fixtures, and with -p (or the installed entry point) pytest does not see it twice
    (tmp_path / "conftest.py").write_text((ROOT / "tests" / "conftest.py").read_text(), encoding="utf-8")
    (tmp_path / "test_one.py").write_text("def test_one(fake_arm):\n    assert fake_arm.name == 'fake'\n")
    for enable_plugin in (False, True):
        done = run_pytest(tmp_path, enable_plugin=enable_plugin)
        assert done.returncode == 0 and "1 passed" in done.stdout, (enable_plugin, done.stdout + done.stderr)
