"""The import rule: dependencies point one way, and a test says so for every module.

    therblig -> benchmarks -> sweeps -> scenes -> planners -> behaviours -> skills
                                                               \\-> gestures
                      (everyone) -> common

Every import of every module (at the top, inside functions, relative ones resolved, and
``importlib.import_module("literal")``) is read with :mod:`ast`; an arrow against the rule
fails the test with the file, the line and the rule it breaks.  The checker is run first on a
small tree with known bad imports, so a checker that sees nothing cannot pass silently.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: What each package may import of the project, besides itself.
ALLOWED: dict[str, frozenset[str]] = {
    "common": frozenset(),
    "gestures": frozenset({"common"}),
    "skills": frozenset({"common"}),
    "behaviours": frozenset({"skills", "common"}),
    "planners": frozenset({"behaviours", "skills", "gestures", "common"}),
    "scenes": frozenset({"planners", "behaviours", "skills", "gestures", "common"}),
    "sweeps": frozenset({"scenes", "planners", "behaviours", "skills", "gestures", "common"}),
    "benchmarks": frozenset({"sweeps", "scenes", "planners", "behaviours", "skills", "gestures", "common"}),
    "therblig": frozenset({"benchmarks", "sweeps", "scenes", "planners", "behaviours", "skills", "gestures", "common"}),
}
PACKAGES = frozenset(ALLOWED)


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``, wherever it stands."""
    found: list[tuple[int, str]] = []
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            found.append((node.lineno, name))
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
                   or (isinstance(node.func, ast.Name) and node.func.id in ("import_module", "__import__")))):
            found.append((node.lineno, node.args[0].value))
    return found


def violations(root: Path) -> list[str]:
    """Every import under ``root`` that runs against :data:`ALLOWED`, as ``file:line: why``."""
    problems = []
    for package in sorted(PACKAGES):
        folder = root / package
        if not folder.is_dir():
            continue
        for path in sorted(folder.rglob("*.py")):
            module = _module_name(path, root)
            for line, name in imported_modules(path.read_text(encoding="utf-8"), module,
                                               path.name == "__init__.py"):
                target = name.split(".")[0]
                if target in PACKAGES and target != package and target not in ALLOWED[package]:
                    may = ", ".join(sorted(ALLOWED[package])) or "nothing of the project"
                    problems.append(f"{path.relative_to(root)}:{line}: {package} imports {name} "
                                    f"({package} may import {may})")
    return problems


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return tmp_path


def test_the_checker_finds_every_kind_of_backward_arrow(tmp_path):
    root = _tree(tmp_path, {
        "skills/__init__.py": "",
        "skills/arm.py": "import numpy\nfrom common.errors import TherbligError\n",            # allowed
        "skills/bad.py": "def f():\n    from behaviours.pick import Pick\n",                     # in a function
        "behaviours/__init__.py": "from ..planners import compile\n",                          # relative
        "gestures/glove.py": "import scenes.sim.world\n",                                      # robot side
        "common/files.py": "import importlib\nimportlib.import_module('skills.robot')\n",      # by string
        "scenes/cli.py": "from therblig.registry import SCENARIOS\n",                          # upwards
        "benchmarks/b.py": "from therblig.commands import run_cube_stacking\nimport scenes\n",
        "planners/p.py": "from . import draw\nfrom gestures.base import GestureEvent\n",        # allowed
    })
    found = violations(root)
    assert len(found) == 6, found
    for where, arrow in [("skills/bad.py:2", "skills imports behaviours.pick"),
                         ("behaviours/__init__.py:1", "behaviours imports planners"),
                         ("gestures/glove.py:1", "gestures imports scenes.sim.world"),
                         ("common/files.py:2", "common imports skills.robot"),
                         ("scenes/cli.py:1", "scenes imports therblig.registry"),
                         ("benchmarks/b.py:1", "benchmarks imports therblig.commands")]:
        assert any(f.startswith(where) and arrow in f for f in found), (where, found)


def test_relative_imports_are_resolved_against_their_package():
    assert imported_modules("from ..skills import robot", "behaviours.teleop", False) == [(1, "skills")]
    assert imported_modules("from . import x", "scenes.robots", True) == [(1, "scenes.robots")]
    assert imported_modules("from .dh import DH", "scenes.robots.ur3", False) == [(1, "scenes.robots.dh")]


def test_no_module_of_the_project_imports_against_the_layering():
    assert (ROOT / "scenes" / "__init__.py").exists()  # the rule is checked on the real tree
    problems = violations(ROOT)
    assert not problems, "imports against the layering:\n" + "\n".join(problems)


# -- the application's light commands do not load the simulator -------------------------------
_PROBE = textwrap.dedent("""
    import sys
    from therblig.cli import main
    code = main(sys.argv[1:])
    sys.stdout.flush()
    print("\\nPROBE", code, "pybullet" in sys.modules, "scenes" in sys.modules, file=sys.stderr)
""")


def _probe(*argv: str) -> tuple[str, int, bool, bool]:
    """Run ``therblig ARGV`` in a fresh interpreter; (stdout, exit code, pybullet?, scenes?)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", _PROBE, *argv], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    last = done.stderr.strip().splitlines()[-1].split()
    assert last[0] == "PROBE", done.stderr
    return done.stdout, int(last[1]), last[2] == "True", last[3] == "True"


def test_the_probe_sees_pybullet_when_a_command_loads_it():
    out, code, pybullet, _ = _probe("run", "cube-stacking", "--help")
    assert code == 0 and "--order" in out
    assert pybullet   # the probe can fail: a scenario's command does load the simulator


@pytest.mark.parametrize("argv, expect", [
    (("bench", "imu", "--help"), "--holdout"),
    (("bench", "hals", "--help"), "--repetitions"),
    (("program", "--help"), "--from-demo"),
])
def test_light_commands_do_not_import_pybullet(argv, expect):
    out, code, pybullet, scenes = _probe(*argv)
    assert code == 0 and expect in out, out   # the command really was built and answered
    assert not pybullet and not scenes


def test_the_program_command_reads_a_saved_demonstration_without_the_simulator(tmp_path):
    """The one end-to-end run of `therblig program --from-demo` (it costs a demonstration's
    reading): the program read is the one demonstrated, the XML is written, and neither
    PyBullet nor the scenes were imported to get there."""
    import json

    from gestures.hand_images.demo_file import save_demonstration
    from planners.therbligs import order_to_therbligs
    from scenes.hand.demonstrator import render_demonstration

    path, xml = tmp_path / "demo.npz", tmp_path / "program.xml"
    save_demonstration(path, render_demonstration(["red", "blue", "green"], seed=4))
    out, code, pybullet, scenes = _probe("program", "--from-demo", str(path), "--xml", str(xml), "--json")
    assert code == 0, out
    assert json.loads(out)["recognised_therbligs"] == [str(t) for t in order_to_therbligs(["red", "blue", "green"])]
    assert xml.read_text().lstrip().startswith("<")
    assert not pybullet and not scenes


def test_the_glove_benchmark_runs_without_the_simulator():
    out, code, pybullet, scenes = _probe("bench", "hals", "--users", "2", "--gestures", "4",
                                         "--repetitions", "3", "--json")
    assert code == 0 and out.count("\n") == 1 and '"accuracy"' in out, out
    assert not pybullet and not scenes
