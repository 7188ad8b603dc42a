"""What ``therblig run kidney-resection --out DIR`` leaves besides the run log, the XML and the JSON:
the endoscope's view as a GIF, the set-up seen from outside, the procedure's timeline and the
protocol tree as a picture.

- ``endoscope.gif``: the frames the WAM's camera rendered anyway (160 x 120), one every
  :data:`GIF_PERIOD_S` of simulated time, played :data:`GIF_SPEED` times faster than real time,
  each stamped with its time and stage;
- ``outside.png``: the two arms, the trocar and the surgeon's hand through the open front side;
- ``timeline.png`` (matplotlib): the stages, the gestures the hand really made (and its
  unintended movements), the records the recogniser made of them (coloured by what the protocol
  did: accepted, bad, corrected, unanswered, superseded), and each record's confidence index
  against the protocol's threshold;
- ``tree.png``: the protocol tree, drawn by :func:`planners.draw.draw_tree` (Graphviz when ``dot``
  is installed — Debian package ``graphviz`` — else matplotlib).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["GIF_PERIOD_S", "GIF_SPEED", "FrameKeeper", "write_gif", "outside_view", "write_png", "write_timeline"]

#: One GIF frame per this much simulated time [s], and how much faster than real time it plays.
GIF_PERIOD_S = 0.5
GIF_SPEED = 5.0
_GESTURE_COLOURS = {"grabbing": "#1f77b4", "scissors": "#d62728", "forceps": "#2ca02c", "unintended": "#999999"}
_STATUS_MARKERS = {"accepted": "o", "bad": "x", "corrected": "s", "unanswered": "^", "superseded": "d",
                   "candidate": "."}


class FrameKeeper:
    """Keeps one camera frame (RGB, with its time and the stage then) every ``period`` s."""

    def __init__(self, clock, stage, period: float = GIF_PERIOD_S) -> None:
        self.clock, self.stage, self.period = clock, stage, float(period)
        self.frames: list[tuple[float, int, np.ndarray]] = []
        self._next = 0.0

    def __call__(self, frame) -> None:
        t = float(self.clock())
        if t + 1e-9 < self._next:
            return
        self._next = t + self.period
        self.frames.append((t, int(self.stage()), np.asarray(frame.rgb, dtype=np.uint8).copy()))


def write_gif(frames: Sequence[tuple[float, int, np.ndarray]], path: Path) -> Path | None:
    """The kept frames as one looping GIF, stamped ``t s · stage k`` (None when there are none)."""
    from PIL import Image, ImageDraw

    from common.files import atomic_output

    if not frames:
        return None
    tiles = []
    for t, stage, rgb in frames:
        img = Image.fromarray(rgb)
        ImageDraw.Draw(img).text((3, 2), f"{t:5.1f} s  stage {stage}", fill=(255, 255, 255))
        tiles.append(img.convert("P", palette=Image.ADAPTIVE, colors=128))
    duration_ms = int(round(1000 * GIF_PERIOD_S / GIF_SPEED))
    with atomic_output(path, suffix=".gif") as tmp:
        tiles[0].save(tmp, format="GIF", save_all=True, append_images=tiles[1:], duration=duration_ms, loop=0,
                      optimize=True)
    return path


def outside_view(world, front_wall: int | None = None, width: int = 640, height: int = 480) -> np.ndarray:
    """The set-up from outside and in front (-y): both arms, the trocar and, inside, the organs, the
    instrument and the surgeon's hand: RGB (height, width, 3).  The front side wall
    (``front_wall``, the abdomen's ``side_ym``) is moved out of the picture for the render
    (:func:`scenes.worlds.abdomen.outside_view`)."""
    from scenes.worlds.abdomen import outside_view as abdomen_outside_view

    return abdomen_outside_view(world, front_wall, eye=(-0.10, -1.00, 0.42), target=(0.05, 0.0, 0.17), fov_deg=55,
                                width=width, height=height)


def write_png(rgb: np.ndarray, path: Path) -> Path:
    from PIL import Image

    from common.files import atomic_output

    with atomic_output(path, suffix=".png") as tmp:
        Image.fromarray(rgb).save(tmp, format="PNG")
    return path


def write_timeline(result: dict, truth: Sequence[tuple[str, float, float]], ci_threshold: float, path: Path) -> Path:
    """Stages, true gestures, recognised records and their CI over the procedure's time (one PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from common.files import atomic_output

    end = max([float(result.get("sim_time_s") or 0.0)] + [float(b) for _, _, b in truth] + [1.0])
    fig, (ax, ci_ax) = plt.subplots(2, 1, figsize=(12, 5.2), sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
    rows = {"stage": 2.0, "hand (truth)": 1.0, "recognised": 0.0}
    for entry in result.get("stage_log", []):
        a = float(entry["start"])
        b = float(entry["end"]) if entry.get("end") is not None else end
        ax.broken_barh([(a, max(b - a, 0.05))], (rows["stage"] - 0.35, 0.7),
                       facecolors=plt.cm.Pastel1((entry["stage"] - 1) % 9), edgecolors="black", linewidth=0.5)
        ax.text(a + 0.4, rows["stage"], f"{entry['stage']}", va="center", fontsize=8)
    for label, a, b in truth:
        ax.broken_barh([(a, b - a)], (rows["hand (truth)"] - 0.3, 0.6), facecolors=_GESTURE_COLOURS.get(label, "k"))
    records = result.get("gestures_recognised", [])
    for r in records:
        colour = _GESTURE_COLOURS.get(r["gesture"], "k")
        ax.broken_barh([(r["start"], max(r["end"] - r["start"], 0.05))], (rows["recognised"] - 0.3, 0.6),
                       facecolors=colour, alpha=0.55)
        ax.plot([(r["start"] + r["end"]) / 2], [rows["recognised"]], marker=_STATUS_MARKERS.get(r["status"], "."),
                color="black", markersize=5, linestyle="none")   # what the protocol did with the record
        ci_ax.plot([r["recognised_at"]], [r["ci"]], marker=_STATUS_MARKERS.get(r["status"], "."), color=colour,
                   linestyle="none", markersize=6)
    ax.set_yticks(list(rows.values()), list(rows))
    ax.set_ylim(-0.7, 2.7)
    ax.set_title(f"kidney resection, surgeon {result.get('surgeon')}, seed {result.get('seed')}: "
                 f"{result.get('stages_completed')} of {result.get('stages')} stages, "
                 f"{result.get('bad_results')} bad results, {result.get('corrections')} corrections", fontsize=10)
    handles = [Patch(color=c, label=g) for g, c in _GESTURE_COLOURS.items()]
    handles += [Line2D([], [], marker=m, color="black", linestyle="none", label=s)
                for s, m in _STATUS_MARKERS.items() if s != "candidate"]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ci_ax.axhline(ci_threshold, color="grey", linestyle="--", linewidth=0.8)
    ci_ax.text(0.2, ci_threshold, f" CI threshold {ci_threshold:g}", va="bottom", fontsize=7, color="grey")
    ci_ax.set_ylim(0, 1.05)
    ci_ax.set_ylabel("CI")
    ci_ax.set_xlabel("procedure time [s]")
    ci_ax.set_xlim(0, end)
    fig.tight_layout()
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return path
