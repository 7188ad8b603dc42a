"""A scenario sweep's summary (success rate with its Wilson interval, failure reasons, time
distributions), its table, and the report ``--out`` writes: ``report.md``, ``result.json``,
``times.png`` and ``success.png``.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Sequence

from common.files import atomic_output, atomic_write, to_json, write_json
from sweeps.executor import Outcome
from sweeps.scenarios import ScenarioSweep
from sweeps.stats import distribution, wilson_interval

#: What ``--out`` writes, in order.
REPORT_FILES = ("report.md", "result.json", "times.png", "success.png")


def unit_failed_result(seed: int, outcome: Outcome) -> dict:
    """The result entry of a unit that raised or whose worker died on every attempt."""
    return {"seed": int(seed), "success": False, "failure_reason": f"unit failed: {outcome.error}"}


def summarise(sweep: ScenarioSweep, task: dict, seeds: Sequence[int], outcomes: Sequence[Outcome], *,
              workers: int, backend: str, wall_time_s: float) -> dict:
    """The JSON of ``therblig sweep``: ``units``, ``success_rate``, ``workers``, ``results`` (seed order), ..."""
    results = [o.value if o.ok else unit_failed_result(s, o) for s, o in zip(seeds, outcomes)]
    successes = sum(bool(r["success"]) for r in results)
    low, high = wilson_interval(successes, len(results))
    reasons = Counter(r.get("failure_reason") or "(no reason given)" for r in results if not r["success"])
    dists = {k: distribution(r.get(k) for r in results) for k in sweep.summary_keys}
    dists["unit_wall_s"] = distribution(o.wall_s for o in outcomes)
    return {
        "scenario": sweep.name,
        "task": {k: (list(v) if isinstance(v, tuple) else v) for k, v in task.items()},
        "units": len(results),
        "successes": successes,
        "success_rate": successes / len(results) if results else 0.0,
        "success_ci95": [low, high],
        "failure_reasons": dict(reasons.most_common()),
        "unit_failures": [{"seed": int(s), "attempts": o.attempts, "errors": o.errors}
                          for s, o in zip(seeds, outcomes) if not o.ok],
        "retried": [{"seed": int(s), "errors": o.errors} for s, o in zip(seeds, outcomes) if o.ok and o.errors],
        "distributions": dists,
        "timing_keys": sorted(sweep.timing_keys),
        "workers": workers,
        "backend": backend,
        "wall_time_s": round(wall_time_s, 3),
        "results": results,
    }


def _fmt(v) -> str:
    return "-" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))


def table(summary: dict) -> str:
    """The terminal report: success with its interval, reasons, distributions."""
    s = summary
    lo, hi = s["success_ci95"]
    task = ", ".join(f"{k}={','.join(v) if isinstance(v, list) else v}" for k, v in s["task"].items())
    lines = [f"sweep {s['scenario']} ({task}): {s['units']} seeds on {s['workers']} worker(s) ({s['backend']}), "
             f"{s['wall_time_s']:.1f} s wall",
             f"success {s['successes']}/{s['units']} = {s['success_rate']:.3f} "
             f"(95 % Wilson interval {lo:.3f} .. {hi:.3f})"]
    if s["failure_reasons"]:
        lines.append("failure reasons:")
        lines += [f"  {n:>5}  {reason}" for reason, n in s["failure_reasons"].items()]
    if s["retried"]:
        lines.append(f"units retried after a failed attempt: {', '.join(str(r['seed']) for r in s['retried'])}")
    head = f"  {'':24}{'n':>5}{'min':>10}{'median':>10}{'mean':>10}{'p95':>10}{'max':>10}"
    lines += ["distributions:", head]
    for key, d in s["distributions"].items():
        if d is None:
            lines.append(f"  {key:<24}{0:>5}")
            continue
        lines.append(f"  {key:<24}{d['n']:>5}" + "".join(f"{_fmt(d[q]):>10}" for q in ("min", "median", "mean", "p95", "max")))
    return "\n".join(lines)


def markdown(summary: dict) -> str:
    s = summary
    out = [f"# Sweep of {s['scenario']}", "", "```", table(s), "```", "",
           "![unit times](times.png)", "", "![success rate by seed](success.png)", "",
           "## Per seed", "", "| seed | success | failure reason |", "|---:|:---:|---|"]
    out += [f"| {r['seed']} | {'yes' if r['success'] else 'no'} | {r.get('failure_reason') or ''} |" for r in s["results"]]
    out += ["", f"Keys read off the wall clock (they vary between runs): {', '.join(s['timing_keys'])}.", ""]
    return "\n".join(out)


def write_report(summary: dict, out: Path) -> list[str]:
    """``report.md``, ``result.json`` and the two plots into ``out`` (atomically); their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    results = summary["results"]
    written = []
    atomic_write(out / "report.md", markdown(summary))
    written.append(str(out / "report.md"))
    write_json(out / "result.json", summary)
    written.append(str(out / "result.json"))

    keys = [k for k in ("sim_time_s", "wall_time_s") if any(r.get(k) is not None for r in results)]
    fig, axes = plt.subplots(1, max(1, len(keys)), figsize=(4.5 * max(1, len(keys)), 3.2), squeeze=False)
    for ax, key in zip(axes[0], keys):
        ok = [r[key] for r in results if r.get(key) is not None and r["success"]]
        bad = [r[key] for r in results if r.get(key) is not None and not r["success"]]
        ax.hist([ok, bad], bins=20, stacked=True, label=["success", "failure"], color=["tab:green", "tab:red"])
        ax.set_xlabel(key.replace("_s", " [s]").replace("_", " "))
        ax.set_ylabel("units")
        ax.legend(fontsize=7)
    fig.suptitle(f"{summary['scenario']}: time per unit", fontsize=9)
    fig.tight_layout()
    with atomic_output(out / "times.png", suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    written.append(str(out / "times.png"))

    fig, ax = plt.subplots(figsize=(6, 3.2))
    n = list(range(1, len(results) + 1))
    wins = 0
    rate, low, high = [], [], []
    for k, r in enumerate(results, start=1):
        wins += bool(r["success"])
        lo, hi = wilson_interval(wins, k)
        rate.append(wins / k)
        low.append(lo)
        high.append(hi)
    ax.fill_between(n, low, high, alpha=0.3, label="95 % Wilson interval")
    ax.plot(n, rate, label="success rate so far")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("units (seed order)")
    ax.set_ylabel("success rate")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    with atomic_output(out / "success.png", suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    written.append(str(out / "success.png"))
    return written


__all__ = ["REPORT_FILES", "summarise", "table", "markdown", "write_report", "to_json"]
