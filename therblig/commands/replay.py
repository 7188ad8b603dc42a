"""Replay a recorded run: the tree with every node's status at any moment, and a timeline picture.

A run log (format: docs/run-log.md) is written by behaviours.bt.recorder.RunRecorder attached to
a tree.  Without options the tree is printed as it stood after the last tick; --at T shows it at
time T of the tree's clock (--tick N after the N-th tick).  --timeline draws which nodes ran
when (matplotlib; one row per node, however many there are).  A log of another format, version
or a damaged one is refused with one line (exit 2); a run interrupted mid-line is read up to its
last complete tick.

examples:
  therblig replay artefacts/run/run-log.jsonl
  therblig replay run-log.jsonl --at 12.5
  therblig replay run-log.jsonl --timeline timeline.png --json
"""

from __future__ import annotations

from common.checks import existing_file, finite_float, nonempty, nonnegative_int

import argparse
import math
from typing import Any

from common.files import to_json

STATUS_COLOURS = {"RUNNING": "#f2c14e", "SUCCESS": "#4caf50", "FAILURE": "#e53935", "SKIPPED": "#9e9e9e"}
STATUS_MARKS = {"IDLE": " ", "RUNNING": "~", "SUCCESS": "+", "FAILURE": "x", "SKIPPED": "-"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", metavar="LOG", type=existing_file, help="the run log (JSON lines, docs/run-log.md)")
    when = parser.add_mutually_exclusive_group()
    when.add_argument("--at", type=finite_float, metavar="T", help="show the tree at time T of the tree's clock "
                      "(default: after the last tick)")
    when.add_argument("--tick", type=nonnegative_int, metavar="N", help="show the tree after the N-th tick")
    parser.add_argument("--timeline", metavar="OUT.png", type=nonempty, help="draw which nodes ran when (PNG)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the tree")


def tree_lines(log: Any, statuses: list[str]) -> list[str]:
    """The tree, one node a line: ``[status] tag "name"`` indented by depth."""
    out: list[str] = []

    def walk(uid: int, depth: int) -> None:
        node = log.nodes[uid]
        label = node["tag"] if node["name"] == node["tag"] else f'{node["tag"]} "{node["name"]}"'
        out.append(f"{'  ' * depth}[{STATUS_MARKS[statuses[uid]]}] {statuses[uid]:<7} {label}")
        for child in log.children[uid]:
            walk(child, depth + 1)

    walk(0, 0)
    return out


def draw_timeline(log: Any, path: str) -> str:
    """Write the timeline PNG atomically; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.patches import Patch

    from common.files import atomic_output

    n = len(log.nodes)
    depth = {0: 0}
    order: list[int] = []

    def walk(uid: int) -> None:
        order.append(uid)
        for child in log.children[uid]:
            depth[child] = depth[uid] + 1
            walk(child)

    walk(0)
    spans = log.intervals()
    height = 1.2 + 0.22 * n
    dpi = min(100 if n <= 100 else 60, 60000 / height)  # Agg's limit is 2**16 pixels a side
    fig, ax = plt.subplots(figsize=(11, height), dpi=dpi)
    # one collection per status, however many nodes: drawing stays fast for thousands of rows
    # a status held for no time (a FAILURE retried within the same tick) is drawn as a mark
    boxes: dict[str, list] = {status: [] for status in STATUS_COLOURS}
    marks: dict[str, list] = {status: [] for status in STATUS_COLOURS}
    for row, uid in enumerate(order):
        for a, b, status in spans[uid]:
            if status not in boxes:
                continue
            if b - a > 1e-12:
                boxes[status].append([(a, row - 0.4), (b, row - 0.4), (b, row + 0.4), (a, row + 0.4)])
            else:
                marks[status].append([(a, row - 0.45), (a, row + 0.45)])
    for status in STATUS_COLOURS:
        if boxes[status]:
            ax.add_collection(PolyCollection(boxes[status], facecolors=STATUS_COLOURS[status], edgecolors="face",
                                             linewidths=0.3))
        if marks[status]:
            ax.add_collection(LineCollection(marks[status], colors=STATUS_COLOURS[status], linewidths=2.5))
    labels = []
    for uid in order:
        node = log.nodes[uid]
        name = node["tag"] if node["name"] == node["tag"] else f'{node["tag"]}: {node["name"]}'
        labels.append("  " * depth[uid] + (name if len(name) <= 48 else name[:45] + "..."))
    # labels as plain texts beside the rows (py_trees-sized trees have hundreds of nodes; axis
    # ticks cost ten times more to build than texts)
    ax.set_yticks([])
    to_label = matplotlib.transforms.blended_transform_factory(fig.transFigure, ax.transData)
    for row, label in enumerate(labels):
        fig.text(0.005, row, label, transform=to_label, ha="left", va="center", fontsize=7, family="monospace")
    ax.set_ylim(n - 0.5, -0.5)
    ax.set_xlabel("time of the tree's clock (s)" if log.time_unit == "s" else "tick")
    end = max([b for s in spans.values() for _, b, _ in s] + [log.end_time, log.t0 + 1e-9])
    ax.set_xlim(log.t0, end)
    ax.grid(axis="x", alpha=0.3)
    fig.legend(handles=[Patch(color=c, label=s) for s, c in STATUS_COLOURS.items()], loc="upper right", ncol=4,
               fontsize=7, frameon=False)
    fig.text(0.005, 1 - 0.12 / height, f"{log.path.name}: {len(log.ticks)} ticks, {n} nodes", fontsize=9, va="top")
    fig.subplots_adjust(left=0.36, right=0.98, top=1 - 0.4 / height, bottom=0.6 / height)
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return str(path)


def main(args: argparse.Namespace) -> int:
    from behaviours.bt.recorder import read_log

    log = read_log(args.log)
    if args.at is not None and not math.isfinite(args.at):
        from behaviours.bt.recorder import RunLogError

        raise RunLogError(f"--at must be a finite time, got {args.at}")
    if args.tick is not None:
        statuses, tick = log.statuses_at(tick=args.tick), max(0, min(args.tick, len(log.ticks)))
    else:
        statuses, tick = log.statuses_at(args.at), log.tick_at(args.at)
    t = log.ticks[tick - 1]["t"] if tick > 0 else log.t0
    timeline = draw_timeline(log, args.timeline) if args.timeline else None
    if args.json:
        print(to_json(dict(
            log=str(log.path), ticks=len(log.ticks), truncated=log.truncated, tick=tick, t=t,
            nodes=[dict(uid=n["uid"], path=n["path"], name=n["name"], tag=n["tag"], status=statuses[n["uid"]])
                   for n in log.nodes],
            blackboard=log.blackboard_at(tick=tick), timeline=timeline)))
        return 0
    unit = "s" if log.time_unit == "s" else "ticks"
    print(f"{log.path}: {len(log.ticks)} ticks, {len(log.nodes)} nodes"
          + (" (interrupted: the last line was incomplete)" if log.truncated else ""))
    print(f"after tick {tick} (t = {t:g} {unit}):")
    for line in tree_lines(log, statuses):
        print(line)
    if timeline:
        print(f"wrote {timeline}")
    return 0
