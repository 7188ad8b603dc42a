"""Leap-Motion hand postures and gestures (seed 002) on new users.

Simulates USERS users on the Leap-like tracker (population SEED, the fixed difficulty of
gestures.leap.simulator.DIFFICULTY): REPS windows of each of the 16 postures and REPS
repetitions of each of the 9 dynamic gestures.  Every user in turn is held out: the recognisers
are trained on the other users only and tested on that user (leave-one-user-out).

* postures (hand-frame fingertip features, median of a 20-frame window): multiclass SVM vs
  k-NN (k = 5) vs ANBC, seed 002 §4;
* dynamic gestures (palm displacement and orientation relative to the first frame): N-D DTW
  1-NN over all training sequences and with one GRT template per class (both with a 20 %
  Sakoe-Chiba band), vs a left-right discrete HMM over K-means symbols, seed 002 §5; accuracy
  also for gestures with and without hand rotation.

Also: the null-rejection rate of ANBC and ND-DTW (GRT thresholds, coefficient 3) on the
held-out users' own, in-vocabulary gestures: what rejection would cost.  Time per gesture is
feature extraction plus recognition of one window or gesture.

Examples:
  therblig bench leap
  therblig bench leap --json
  therblig bench leap --out artefacts/leap       # confusion matrices (PNG) + report.md
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from benchmarks._report import confusion, confusion_png, table
from common.files import atomic_write, to_json, write_json
from gestures.errors import GestureError


def add_arguments(parser) -> None:
    parser.add_argument("--users", type=int, default=8, help="simulated users (default 8, minimum 2)")
    parser.add_argument("--reps", type=int, default=5, help="repetitions of each posture and gesture per user (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="population seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout (progress on stderr)")
    parser.add_argument("--out", type=Path, default=None, help="directory for confusion matrices (PNG) and report.md")
    from sweeps import options

    options.add_arguments(parser, unit="method x held-out user")


def _check(users: int, reps: int, seed: int) -> None:
    if users < 2:
        raise GestureError(f"--users must be at least 2 (leave-one-user-out), got {users}")
    if reps < 1:
        raise GestureError(f"--reps must be at least 1, got {reps}")
    if seed < 0:
        raise GestureError(f"--seed must be non-negative, got {seed}")


def _make(part: str, name: str):
    """A fresh recogniser of method ``name`` for ``part`` ("postures" or "gestures")."""
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    from gestures.leap import ANBCRecogniser, KNNPostureRecogniser, NDDTWRecogniser, SVMPostureRecogniser

    if part == "postures":
        return {"svm": SVMPostureRecogniser, "knn": KNNPostureRecogniser, "anbc": ANBCRecogniser}[name]()
    return {"nd_dtw": lambda: NDDTWRecogniser(window=0.2),
            "nd_dtw_grt_templates": lambda: NDDTWRecogniser(window=0.2, templates="medoid"),
            "discrete_hmm": lambda: DiscreteHMMRecogniser(n_states=8, n_symbols=12, resample_to=None)}[name]()


POSTURE_METHODS = {"svm": False, "knn": False, "anbc": True}          # name: has null rejection
GESTURE_METHODS = {"nd_dtw": True, "nd_dtw_grt_templates": True, "discrete_hmm": False}


def fold_unit(part: str, name: str, reject: bool, feats, y, subj, u: int) -> dict:
    """One unit: method ``name`` trained on every user but ``u`` and tested on ``u``."""
    tr, te = np.flatnonzero(subj != u), np.flatnonzero(subj == u)
    m = _make(part, name).fit([feats[i] for i in tr], y[tr])
    ts = time.perf_counter()
    p = m.predict([feats[i] for i in te])
    out = {"test": te.tolist(), "pred": list(p), "s_per_item": (time.perf_counter() - ts) / len(te)}
    if reject:
        m.set_params(null_rejection=True, null_label="<null>")
        out["rejected"] = (np.asarray(m.predict([feats[i] for i in te]), dtype=object) == "<null>").tolist()
    return out


def _loso(part, methods, feats, y, subj, users, log, execution=None, listener=None):
    """Leave-one-user-out for every method: predictions, per-item recognition time and rejections
    (each method x held-out user one unit, here or on Ray)."""
    from sweeps.executor import Unit, check_outcomes, run_units

    plan = [(name, u) for name in methods for u in range(users)]
    outcomes = run_units([Unit((part, name, u), fold_unit, (part, name, methods[name], feats, y, subj, u))
                          for name, u in plan], listener=listener, **(execution or {}))
    check_outcomes(outcomes, "bench leap")
    results = {}
    for name in methods:
        pred = np.empty(len(y), dtype=object)
        rejected = np.zeros(len(y), dtype=bool)
        times = []
        for (n, u), o in zip(plan, outcomes):
            if n != name:
                continue
            te = np.asarray(o.value["test"], dtype=int)
            pred[te] = o.value["pred"]
            times.append(o.value["s_per_item"])
            if methods[name]:
                rejected[te] = o.value["rejected"]
        log(f"{name}: accuracy {float(np.mean(pred == y)):.3f} on held-out users")
        results[name] = (pred, 1e3 * float(np.mean(times)), float(np.mean(rejected)) if methods[name] else None)
    return results


def run(users: int = 8, reps: int = 5, seed: int = 0, log=lambda m: None, execution=None, listener=None) -> dict:
    from gestures.leap.features import gesture_features, posture_features
    from gestures.leap.simulator import (DIFFICULTY, GESTURES, POSTURES, ROTATION_GESTURES, simulate_gesture,
                                         simulate_posture)

    _check(users, reps, seed)
    out = {"users": users, "reps": reps, "seed": seed, "difficulty": DIFFICULTY.__dict__}
    # -- postures ----------------------------------------------------------------------------
    t0 = time.perf_counter()
    recs = [simulate_posture(p, u, r, seed) for u in range(users) for p in POSTURES for r in range(reps)]
    log(f"simulated {len(recs)} posture windows in {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    feats = [posture_features(r.frames) for r in recs]
    feat_ms = 1e3 * (time.perf_counter() - t0) / len(recs)
    y = np.array([r.label for r in recs], dtype=object)
    subj = np.array([r.user for r in recs])
    post = {"labels": list(POSTURES), "accuracy": {}, "ms_per_posture": {}, "rejected": {}, "confusion": {}}
    for name, (pred, ms, rej) in _loso("postures", POSTURE_METHODS, feats, y, subj, users, log,
                                       execution, listener).items():
        post["accuracy"][name] = float(np.mean(pred == y))
        post["ms_per_posture"][name] = feat_ms + ms
        post["confusion"][name] = confusion(y, pred, POSTURES)
        if rej is not None:
            post["rejected"][name] = rej
    out["postures"] = post
    # -- dynamic gestures ----------------------------------------------------------------------
    t0 = time.perf_counter()
    recs = [simulate_gesture(g, u, r, seed) for u in range(users) for g in GESTURES for r in range(reps)]
    log(f"simulated {len(recs)} dynamic gestures in {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    feats = [gesture_features(r.frames) for r in recs]
    feat_ms = 1e3 * (time.perf_counter() - t0) / len(recs)
    y = np.array([r.label for r in recs], dtype=object)
    subj = np.array([r.user for r in recs])
    rot = np.isin(y, ROTATION_GESTURES)
    dyn = {"labels": list(GESTURES), "accuracy": {}, "accuracy_rotation": {}, "accuracy_no_rotation": {},
           "ms_per_gesture": {}, "rejected": {}, "confusion": {}}
    for name, (pred, ms, rej) in _loso("gestures", GESTURE_METHODS, feats, y, subj, users, log,
                                       execution, listener).items():
        ok = pred == y
        dyn["accuracy"][name] = float(np.mean(ok))
        dyn["accuracy_rotation"][name] = float(np.mean(ok[rot]))
        dyn["accuracy_no_rotation"][name] = float(np.mean(ok[~rot]))
        dyn["ms_per_gesture"][name] = feat_ms + ms
        dyn["confusion"][name] = confusion(y, pred, GESTURES)
        if rej is not None:
            dyn["rejected"][name] = rej
    out["gestures"] = dyn
    return out


def _table(r: dict) -> str:
    p, g = r["postures"], r["gestures"]
    rej = lambda d, m: f"{100 * d['rejected'][m]:.1f} %" if m in d["rejected"] else "-"  # noqa: E731
    rows = [[m, f"{p['accuracy'][m]:.3f}", f"{p['ms_per_posture'][m]:.2f}", rej(p, m)] for m in p["accuracy"]]
    out = [f"Leap postures (seed 002), {len(p['labels'])} postures, {r['users']} users, leave-one-user-out",
           table(rows, ["method", "accuracy", "ms/posture", "null-rejected"]), ""]
    rows = [[m, f"{g['accuracy'][m]:.3f}", f"{g['accuracy_no_rotation'][m]:.3f}", f"{g['accuracy_rotation'][m]:.3f}",
             f"{g['ms_per_gesture'][m]:.2f}", rej(g, m)] for m in g["accuracy"]]
    out += [f"Leap dynamic gestures, {len(g['labels'])} gestures, leave-one-user-out",
            table(rows, ["method", "accuracy", "no rotation", "rotation", "ms/gesture", "null-rejected"])]
    return "\n".join(out)


def main(args) -> int:
    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    from sweeps import options

    _check(args.users, args.reps, args.seed)
    options.check(args)
    wall = time.perf_counter()
    r = run(args.users, args.reps, args.seed, log, execution=options.execution(args),
            listener=options.listener(args, "bench leap"))
    r["wall_s"] = time.perf_counter() - wall
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        pics = []
        for part in ("postures", "gestures"):
            for m, cm in r[part]["confusion"].items():
                name = f"confusion_{part}_{m}.png"
                confusion_png(cm, r[part]["labels"], f"{part}: {m}, held-out users", args.out / name)
                pics.append(name)
        atomic_write(args.out / "report.md", "# Leap benchmark\n\n```\n" + _table(r) + "\n```\n\n" +
                     "\n".join(f"![{p}]({p})" for p in pics) + "\n")
        write_json(args.out / "result.json", r)
        log(f"wrote {args.out}/report.md, result.json and {len(pics)} confusion matrices")
    if args.json:
        print(to_json(r))
    else:
        print(_table(r))
        print(f"wall time {r['wall_s']:.1f} s")
    return 0
