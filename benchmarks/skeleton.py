"""Skeleton teleoperation commands (seed 003 §IV): Laban features + banded discrete HMMs.

Simulates USERS users x 8 commands x REPS repetitions on the 30 Hz skeleton tracker
(population SEED, the fixed difficulty of gestures.skeleton.simulator.DIFFICULTY), extracts
the Laban features of every recording once, and evaluates the recogniser (T = 60, 12 symbols,
left-right banded HMMs) by the two protocols of §IV:

* 5x5-fold cross-validation: 5 repetitions of a stratified random 5-fold split; the mean
  and spread over the 25 folds of the macro F-score (seed 003 Table I);
* leave-one-subject-out: each user in turn is recognised by a model trained on the others
  only (new users); mean and spread of the per-user macro F-score, per-class F-scores and the
  confusion matrix over all held-out users.

Time per gesture: Laban feature extraction and HMM recognition of one isolated gesture.
Online: each held-out user also performs the 8 commands in one continuous stream, spotted by
25 still frames (StillnessSpotter) and recognised by the leave-that-user-out model; reported
are correct / wrong / missed / false alarms and the mean latency from a gesture's end to its
event.

Examples:
  therblig bench skeleton
  therblig bench skeleton --json
  therblig bench skeleton --out artefacts/skeleton     # confusion matrices (PNG) + report.md
  therblig bench skeleton --users 6 --reps 5           # a quicker, smaller run
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from benchmarks._report import confusion, confusion_png, f_scores, table
from common.files import atomic_write, to_json, write_json
from gestures.errors import GestureError


def add_arguments(parser) -> None:
    parser.add_argument("--users", type=int, default=10, help="simulated users (default 10, as in §IV; minimum 2)")
    parser.add_argument("--reps", type=int, default=10, help="repetitions of each command per user (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="population seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout (progress on stderr)")
    parser.add_argument("--out", type=Path, default=None, help="directory for confusion matrices (PNG) and report.md")
    from sweeps import options

    options.add_arguments(parser, unit="user, fold or held-out user")


def _check(users: int, reps: int, seed: int) -> None:
    if users < 2:
        raise GestureError(f"--users must be at least 2 (leave-one-subject-out), got {users}")
    if reps < 2:
        raise GestureError(f"--reps must be at least 2, got {reps}")
    if seed < 0:
        raise GestureError(f"--seed must be non-negative, got {seed}")
    if users * reps < 5:
        raise GestureError("5-fold cross-validation needs at least 5 recordings of each command")


def features_unit(u: int, reps: int, seed: int) -> dict:
    """One unit: user ``u``'s recordings of every command, simulated and turned into Laban features."""
    from gestures.skeleton import LabanHMMRecogniser
    from gestures.skeleton.simulator import COMMANDS, simulate_gesture

    recs = [simulate_gesture(c, u, r, seed) for c in COMMANDS for r in range(reps)]
    proto = LabanHMMRecogniser()
    t0 = time.perf_counter()
    feats = [proto.features([r.frames])[0] for r in recs]
    return {"feats": feats, "y": [r.command for r in recs], "subj": [r.user for r in recs],
            "feature_s": time.perf_counter() - t0}


def cv_unit(feats, y, tr, te) -> float:
    """One unit: one fold of the 5 x 5-fold cross-validation, its macro F-score."""
    from gestures.skeleton import LabanHMMRecogniser
    from gestures.skeleton.simulator import COMMANDS

    m = LabanHMMRecogniser().fit_features([feats[i] for i in tr], y[tr])
    return f_scores(y[te], m.predict_features([feats[i] for i in te]), COMMANDS)["macro"]


def loso_unit(feats, y, subj, u: int, seed: int) -> dict:
    """One unit: user ``u`` left out; the held-out recordings, then the same user online."""
    from gestures.skeleton import LabanHMMRecogniser
    from gestures.skeleton.simulator import COMMANDS, simulate_stream
    from gestures.skeleton.streaming import StillnessSpotter

    tr, te = np.flatnonzero(subj != u), np.flatnonzero(subj == u)
    m = LabanHMMRecogniser().fit_features([feats[i] for i in tr], y[tr])
    ts = time.perf_counter()
    pred = m.predict_features([feats[i] for i in te])
    rec_s = (time.perf_counter() - ts) / len(te)
    out = {"f": f_scores(y[te], pred, COMMANDS)["macro"], "y_true": list(y[te]), "y_pred": list(pred),
           "rec_s": rec_s, "correct": 0, "wrong": 0, "missed": 0, "false_alarms": 0, "latency_s": []}
    # the same user, online: all commands in one stream, in a user-specific order
    order = list(np.random.default_rng([seed, u, 7]).permutation(COMMANDS))
    stream = simulate_stream(order, u, 0, seed)
    spotter = StillnessSpotter(m)
    events = []
    for t, f in zip(stream.times, stream.frames):
        events += spotter.push(t, f)
    events += spotter.flush()
    used = set()
    for cmd, start, end in stream.truth:
        t_start, t_end = stream.times[start], stream.times[end - 1]
        hit = [i for i, e in enumerate(events) if i not in used and e.start <= t_end and e.end >= t_start]
        if not hit:
            out["missed"] += 1
            continue
        used.add(hit[0])
        e = events[hit[0]]
        out["correct" if e.label == cmd else "wrong"] += 1
        out["latency_s"].append(e.latency)
    out["false_alarms"] = len(events) - len(used)
    out["events"], out["gestures"] = len(events), len(order)
    return out


def _values(outcomes, what: str) -> list:
    from sweeps.executor import check_outcomes

    return [o.value for o in check_outcomes(outcomes, f"bench skeleton ({what})")]


def run(users: int = 10, reps: int = 10, seed: int = 0, log=lambda m: None, execution=None, listener=None) -> dict:
    """Features per user, the 25 cross-validation folds and the held-out users: each one unit,
    here or on Ray (``execution``), gathered in the order of the protocol."""
    from sklearn.model_selection import StratifiedKFold

    from gestures.skeleton.simulator import COMMANDS, DIFFICULTY
    from sweeps.executor import Unit, run_units

    _check(users, reps, seed)
    ex = execution or {}
    t0 = time.perf_counter()
    parts = _values(run_units([Unit(("features", u), features_unit, (u, reps, seed)) for u in range(users)],
                              listener=listener, **ex), "features")
    feats = [f for p in parts for f in p["feats"]]
    y = np.array([c for p in parts for c in p["y"]])
    subj = np.array([s for p in parts for s in p["subj"]])
    feature_ms = 1e3 * sum(p["feature_s"] for p in parts) / len(feats)
    log(f"simulated {len(feats)} recordings and their features in {time.perf_counter() - t0:.1f} s")
    log(f"Laban features: {feature_ms:.1f} ms per gesture")

    folds = [(rep, k, tr, te) for rep in range(5)
             for k, (tr, te) in enumerate(StratifiedKFold(5, shuffle=True, random_state=rep)
                                          .split(np.zeros(len(y)), y))]
    units = [Unit(("cv", rep, k), cv_unit, (feats, y, tr, te)) for rep, k, tr, te in folds]
    units += [Unit(("loso", u), loso_unit, (feats, y, subj, u, seed)) for u in range(users)]
    values = _values(run_units(units, listener=listener, **ex), "folds")
    cv_f = values[:len(folds)]
    for (rep, k, _, _), f in zip(folds, cv_f):
        log(f"5x5 CV replication {rep + 1} fold {k + 1}: F = {f:.3f}")

    loso_f, y_true, y_pred, rec_s = [], [], [], []
    online = {"correct": 0, "wrong": 0, "missed": 0, "false_alarms": 0, "latency_s": []}
    for u, v in enumerate(values[len(folds):]):
        loso_f.append(v["f"])
        y_true += v["y_true"]
        y_pred += v["y_pred"]
        rec_s.append(v["rec_s"])
        for key in ("correct", "wrong", "missed", "false_alarms", "latency_s"):
            online[key] += v[key]
        log(f"leave out user {u}: F = {loso_f[-1]:.3f}; online {v['events']} events for {v['gestures']} gestures")

    loso = f_scores(y_true, y_pred, COMMANDS)
    lat = online.pop("latency_s")
    online["mean_latency_s"] = float(np.mean(lat)) if lat else None
    online["gestures"] = users * len(COMMANDS)
    return {
        "users": users, "reps": reps, "seed": seed, "commands": list(COMMANDS),
        "difficulty": DIFFICULTY.__dict__,
        "cv5x5": {"f_mean": float(np.mean(cv_f)), "f_sd": float(np.std(cv_f)), "folds": len(cv_f)},
        "loso": {"f_mean": float(np.mean(loso_f)), "f_sd": float(np.std(loso_f)), "per_user": loso_f,
                 "per_class": loso["per_class"], "pooled_macro": loso["macro"],
                 "accuracy": float(np.mean(np.array(y_true) == np.array(y_pred))),
                 "confusion": confusion(y_true, y_pred, COMMANDS)},
        "ms_per_gesture": {"features": feature_ms, "recognition": 1e3 * float(np.mean(rec_s)),
                           "total": feature_ms + 1e3 * float(np.mean(rec_s))},
        "online": online,
    }


def _table(r: dict) -> str:
    rows = [["5x5-fold CV", f"{r['cv5x5']['f_mean']:.3f} +/- {r['cv5x5']['f_sd']:.3f}", f"{r['cv5x5']['folds']} folds"],
            ["leave-one-subject-out", f"{r['loso']['f_mean']:.3f} +/- {r['loso']['f_sd']:.3f}",
             f"accuracy {r['loso']['accuracy']:.3f}"]]
    out = [f"Skeleton commands (seed 003): {r['users']} users x {len(r['commands'])} commands x {r['reps']} reps",
           table(rows, ["protocol", "macro F-score", ""]), "",
           table([[c, f"{v:.3f}"] for c, v in r["loso"]["per_class"].items()], ["command (held-out users)", "F-score"]),
           ""]
    ms = r["ms_per_gesture"]
    out.append(f"time per gesture: {ms['total']:.1f} ms (Laban features {ms['features']:.1f} ms, "
               f"HMM recognition {ms['recognition']:.2f} ms)")
    o = r["online"]
    lat = "n/a" if o["mean_latency_s"] is None else f"{o['mean_latency_s']:.2f} s"
    out.append(f"online (25 still frames): {o['correct']}/{o['gestures']} correct, {o['wrong']} wrong, "
               f"{o['missed']} missed, {o['false_alarms']} false alarms; mean latency {lat}")
    return "\n".join(out)


def main(args) -> int:
    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    from sweeps import options

    _check(args.users, args.reps, args.seed)
    options.check(args)
    wall = time.perf_counter()
    r = run(args.users, args.reps, args.seed, log, execution=options.execution(args),
            listener=options.listener(args, "bench skeleton"))
    r["wall_s"] = time.perf_counter() - wall
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        confusion_png(r["loso"]["confusion"], r["commands"], "skeleton commands, leave-one-subject-out",
                      args.out / "confusion_loso.png")
        atomic_write(args.out / "report.md", "# Skeleton commands benchmark\n\n```\n" + _table(r) +
                     "\n```\n\n![confusion](confusion_loso.png)\n")
        write_json(args.out / "result.json", r)
        log(f"wrote {args.out}/report.md, result.json and confusion_loso.png")
    if args.json:
        print(to_json(r))
    else:
        print(_table(r))
        print(f"wall time {r['wall_s']:.1f} s")
    return 0
