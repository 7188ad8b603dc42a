"""Shared pieces of the gesture benchmarks: per-class F-scores, confusion pictures, tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def f_scores(y_true, y_pred, labels) -> dict:
    """Per-class F-score (precision and recall of seed 003 §IV) and their mean (macro)."""
    from sklearn.metrics import f1_score

    per = f1_score(list(y_true), list(y_pred), labels=list(labels), average=None, zero_division=0)
    return {"per_class": {str(c): float(v) for c, v in zip(labels, per)}, "macro": float(np.mean(per))}


def confusion(y_true, y_pred, labels) -> list[list[int]]:
    from sklearn.metrics import confusion_matrix

    return confusion_matrix(list(y_true), list(y_pred), labels=list(labels)).tolist()


def confusion_png(matrix, labels, title: str, path: Path) -> Path:
    """A confusion matrix as a picture (rows: true class, columns: predicted), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from common.files import atomic_output

    m = np.asarray(matrix, dtype=float)
    rows = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(labels), 0.8 + 0.5 * len(labels)))
    ax.imshow(rows, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(labels)), [str(c) for c in labels], rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(labels)), [str(c) for c in labels], fontsize=8)
    for i in range(len(labels)):
        for j in range(len(labels)):
            if m[i, j]:
                ax.text(j, i, int(m[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if rows[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def table(rows: list[list], header: list[str]) -> str:
    cells = [header] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()  # noqa: E731
    return "\n".join([line(cells[0]), line(["-" * w for w in widths])] + [line(r) for r in cells[1:]])
