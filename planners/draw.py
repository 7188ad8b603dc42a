"""Show a behaviour tree: as text for the terminal, as a picture for a report.

:func:`draw_tree` renders with Graphviz (``py_trees.display.dot_tree`` + pydot) when the
``dot`` program is installed, and otherwise draws the same tree with matplotlib, so a picture is
always written.  It returns which one it used.  For the Graphviz look: ``apt-get install graphviz``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import py_trees

from common.files import atomic_output

__all__ = ["ascii_tree", "draw_tree", "GRAPHVIZ_HINT"]

GRAPHVIZ_HINT = "Graphviz 'dot' not found (apt-get install graphviz); drew the tree with matplotlib instead"


def _root_of(tree: Any) -> py_trees.behaviour.Behaviour:
    return tree.root if isinstance(tree, py_trees.trees.BehaviourTree) else tree


def ascii_tree(tree: Any, *, show_status: bool = False, unicode: bool = True) -> str:
    """The tree as indented text (py_trees' own rendering); ``show_status`` marks each node's last status."""
    render = py_trees.display.unicode_tree if unicode else py_trees.display.ascii_tree
    return render(_root_of(tree), show_status=show_status)


def draw_tree(tree: Any, path_png: str | os.PathLike, *, backend: str = "auto") -> str:
    """Write a PNG picture of ``tree`` to ``path_png``; return ``"graphviz"`` or ``"matplotlib"``.

    ``backend="auto"`` uses Graphviz when ``dot`` is on the PATH, else matplotlib.
    """
    if backend not in ("auto", "graphviz", "matplotlib"):
        raise ValueError(f"backend must be 'auto', 'graphviz' or 'matplotlib', got {backend!r}")
    root = _root_of(tree)
    path = Path(path_png)
    use_dot = backend == "graphviz" or (backend == "auto" and shutil.which("dot") is not None)
    if use_dot and shutil.which("dot") is None:
        from skills.errors import ConfigurationError

        raise ConfigurationError("Graphviz 'dot' is not installed: apt-get install graphviz "
                                 "(or draw with backend='matplotlib')")
    with atomic_output(path, suffix=path.suffix or ".png") as tmp:
        if use_dot:
            py_trees.display.dot_tree(root).write_png(tmp)
            used = "graphviz"
        else:
            _draw_matplotlib(root, tmp)
            used = "matplotlib"
    return used


def _kind(node: py_trees.behaviour.Behaviour) -> tuple[str, str]:
    """(symbol, face colour) in py_trees' dot palette; BT.CPP's nodes (behaviours.bt) by their tag."""
    tag = getattr(node, "tag", "")
    if tag in ("Sequence", "SequenceWithMemory", "ReactiveSequence"):
        return ("⇉" if tag.startswith("Reactive") else "→"), "#ffa500"
    if tag in ("Fallback", "ReactiveFallback"):
        return ("⁇" if tag.startswith("Reactive") else "?"), "#00ffff"
    if tag in ("Parallel", "ParallelAll"):
        return "‖", "#ffd700"
    if tag in ("RetryUntilSuccessful", "Repeat"):
        return "↻", "#f8f8ff"
    if tag == "SubTree":
        return "⊞", "#e0e0ff"
    if isinstance(node, py_trees.composites.Sequence):
        return ("→" if node.memory else "⇉"), "#ffa500"
    if isinstance(node, py_trees.composites.Selector):
        return ("?" if node.memory else "⁇"), "#00ffff"
    if isinstance(node, py_trees.composites.Parallel):
        return "‖", "#ffd700"
    if isinstance(node, py_trees.decorators.Decorator):
        return "↻" if isinstance(node, py_trees.decorators.Retry) else "◇", "#f8f8ff"
    return "", "#d3d3d3"


def _draw_matplotlib(root: py_trees.behaviour.Behaviour, target: str) -> None:
    """A left-to-right tree: depth along x, one row per leaf, parents centred on their children."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib import pyplot as plt

    rows: dict[int, float] = {}
    depth: dict[int, int] = {}
    order: list[py_trees.behaviour.Behaviour] = []
    next_row = [0]

    def place(node: py_trees.behaviour.Behaviour, d: int) -> float:
        order.append(node)
        depth[id(node)] = d
        if node.children:
            ys = [place(child, d + 1) for child in node.children]
            rows[id(node)] = (ys[0] + ys[-1]) / 2.0
        else:
            rows[id(node)] = float(next_row[0])
            next_row[0] += 1
        return rows[id(node)]

    place(root, 0)
    n_rows, max_depth = max(next_row[0], 1), max(depth.values())
    label_width = max(len(n.name) for n in order) + 4
    col = 0.072 * label_width  # inches per depth level
    fig_w = min(40.0, 1.0 + col * (max_depth + 1))
    fig_h = min(60.0, 0.8 + 0.38 * n_rows)
    fig, ax = plt.subplots(figsize=(fig_w, fig_h))
    ax.set_xlim(-0.2, max_depth + 1.0)
    ax.set_ylim(n_rows - 0.4, -0.6)
    ax.axis("off")
    for node in order:
        x, y = depth[id(node)], rows[id(node)]
        for child in node.children:
            ax.plot([x + 0.05, depth[id(child)]], [y, rows[id(child)]], color="#888888", lw=0.8, zorder=1)
        symbol, face = _kind(node)
        text = f"{symbol} {node.name}" if symbol else node.name
        ax.text(x, y, text, ha="left", va="center", fontsize=8, zorder=2,
                bbox=dict(boxstyle="round,pad=0.25", fc=face, ec="#444444", lw=0.6))
    ax.set_title("→ sequence   ? fallback   ↻ retry   grey: action/condition", fontsize=8, loc="left")
    fig.tight_layout()
    fig.savefig(target, dpi=110, format="png")
    plt.close(fig)
