"""behaviours/bt/ sits below planners and scenes: it imports only common, py_trees and itself."""

import ast
from pathlib import Path

BT = Path(__file__).resolve().parents[1] / "behaviours" / "bt"


def test_behaviours_bt_imports_nothing_above_it():
    allowed = {"common", "py_trees", "numpy"}
    for path in BT.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            for name in names:
                top = name.split(".")[0]
                project = {"planners", "scenes", "skills", "gestures", "therblig", "benchmarks", "behaviours"}
                assert top not in project or top in allowed, f"{path.name} imports {name}"
