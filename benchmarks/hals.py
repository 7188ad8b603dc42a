"""HALS glove gesture recognition (seed 000 §3): none vs fixed p = 0.5 vs reinforcement learning.

For each simulated surgeon (user): a training session -- a 10 s rest recording that sets the
segmentation thresholds, then 30 repetitions of each gesture (grabbing, scissors, forceps),
segmented by energy and used to train the user's gesture library.  Then a HELD-OUT session on
another day (style shifted, glove recalibrated, style drifting as the user goes): 60 gestures in
random order with rest and occasional unintended movements in between, streamed frame by frame
through the segmenter and recognised in three configurations that see exactly the same data:

  none   recognition only, the library never changes;
  fixed  recognition + online update of eq. (10)-(11) with p = 0.5;
  rl     recognition + online update with p chosen by SARSA (eq. (12)).

The simulated surgeon says "wrong" (the correction call: p = 0, no update) whenever the event
is not the gesture just performed (misrecognised, or an unintended movement); results with CI
below the recogniser's threshold are bad results and never update the library.

Reported per configuration: confusion matrix (rows performed, columns recognised, plus
"missed" when no event covered the gesture), accuracy over the performed gestures, share of
well-detected gestures per CI group, CI = 1.0 rate per user (Table 3), mean CI, ROC AUC
(one-vs-rest over the recognised events, class score = log-likelihood margin), p per CI group
over time (Fig. 12) and the recognition time per gesture (encoding + every forward pass + CI,
measured pinned to one core; wall time, and the thread's CPU time, which stays a valid
single-core figure when other jobs share the machine).  The simulator's difficulty (gestures.glove.simulator.DIFFICULTY)
is fixed; nothing here tunes it.

With --new-surgeon the question is another: can a surgeon who was not in the training data use
a library trained on others?  One library is trained on --train-surgeons other surgeons
(--pool-repetitions repetitions of each gesture each, pooled); every tested surgeon (--users)
then makes 5 prompted calibration repetitions of each gesture, and the library is adapted with
the first 0, 1, 3 and 5 of them
(gestures.hals.calibration; --calibration map, the default: each gesture's repetitions pooled
with the library by MAP re-estimation; --calibration running: eq. (10)-(11) record by record
with running-mean weights p = 1/(k+1)); before either, the surgeon's hand is aligned with the
library's (per selected feature, the quantisation thresholds move by the median over the gestures
of the gap between the library's and the surgeon's medians; --hand-offsets mean takes their mean,
stop 11's rule; --no-align skips it).  Each adapted library recognises the surgeon's held-out
session (another day, 60 gestures, recognition only) and, by default, follows that day's shift
from the hand at rest between gestures against the calibration day's rest recording
(gestures.hals.day_shift; --no-follow-rest recognises with the calibrated library as it is); the
segmentation thresholds come from the surgeon's own 10 s rest recording.  Reported: accuracy
after 0, 1, 3, 5 repetitions, per surgeon and overall, and the recognition time per gesture.

Examples:
  therblig bench hals
  therblig bench hals --new-surgeon --seed 0
  therblig bench hals --users 3 --gestures 30 --seed 1
  therblig bench hals --json --out artefacts/hals
"""

from __future__ import annotations

from common.checks import nonnegative_int, positive_int, writable_out_dir

import copy
import logging
import os
import sys
import time

import numpy as np

from common.files import atomic_output, atomic_write, to_json

CONFIGS = ("none", "fixed", "rl")
CALIBRATION_SCHEDULES = ("running", "map")
DEFAULT_CALIBRATION = "map"
RL_READINGS = ("gain", "ci", "literal")
DEFAULT_RL = "gain"


def _rl_policy(reading: str, seed):
    from gestures.hals import SarsaWeight
    return {"gain": lambda: SarsaWeight(reward="gain", random_state=seed),
            "ci": lambda: SarsaWeight(reward="ci", random_state=seed),
            "literal": lambda: SarsaWeight(reward="ci", per_gesture=False, random_state=seed)}[reading]()
CONFIG_TITLES = {"none": "Only recognition", "fixed": "Recognition + p=0.5",
                 "rl": "Recognition + RL"}


def add_arguments(parser) -> None:
    parser.add_argument("--users", type=positive_int, default=10,
                        help="number of simulated surgeons (default: 10, as the paper)")
    parser.add_argument("--gestures", type=positive_int, default=60,
                        help="gestures per held-out session (default: 60, as the paper)")
    parser.add_argument("--repetitions", type=positive_int, default=30,
                        help="training repetitions per gesture (default: 30, as the paper)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="base random seed (default: 0)")
    parser.add_argument("--rl", choices=RL_READINGS, default=DEFAULT_RL,
                        help="what SARSA (eq. (12)) is rewarded with: 'gain', the rise in the next same-gesture "
                             "record's CI that the update caused (that record scored with and without it); 'ci', "
                             "that record's CI; 'literal', the CI of the next record of any gesture (the paper's "
                             f"wording). Default {DEFAULT_RL}; see docs/hals.md")
    parser.add_argument("--new-surgeon", action="store_true",
                        help="test surgeons who are not in the training data: a library of other surgeons, "
                             "calibrated with 0, 1, 3, 5 repetitions per gesture")
    parser.add_argument("--train-surgeons", type=positive_int, default=8,
                        help="with --new-surgeon: surgeons the shared library is trained on (default 8)")
    parser.add_argument("--pool-repetitions", type=positive_int, default=10,
                        help="with --new-surgeon: training repetitions of each gesture per training surgeon "
                             "(default 10)")
    parser.add_argument("--calibration", choices=CALIBRATION_SCHEDULES, default=DEFAULT_CALIBRATION,
                        help="with --new-surgeon: how the prompted repetitions adapt the library: 'running', "
                             "eq. (10)-(11) record by record with p = 1/(k+1); 'map', all of a gesture's repetitions "
                             "pooled with the library by MAP re-estimation (gestures.hals.calibration). "
                             f"Default {DEFAULT_CALIBRATION}; see docs/hals.md")
    parser.add_argument("--no-align", dest="align", action="store_false",
                        help="with --new-surgeon: do not align the new surgeon's hand with the library before "
                             "calibrating (by default each selected feature's quantisation thresholds move by the "
                             "offset between the library's and the surgeon's per-gesture medians; see docs/hals.md)")
    parser.add_argument("--hand-offsets", choices=("median", "mean"), default="median",
                        help="with --new-surgeon: one offset per feature from the gestures' gaps between the "
                             "library's and the surgeon's medians, their median (default) or their mean (stop 11)")
    parser.add_argument("--no-follow-rest", dest="follow_rest", action="store_false",
                        help="with --new-surgeon: recognise the later session with the calibrated library as it is "
                             "(by default its thresholds follow the day's shift of the hand at rest between gestures, "
                             "against the calibration day's rest recording; gestures.hals.day_shift, docs/hals.md)")
    parser.add_argument("--json", action="store_true",
                        help="print exactly one JSON object on stdout (progress to stderr)")
    parser.add_argument("--out", default=None, type=writable_out_dir,
                        help="directory for PNG plots and a markdown report (created)")
    from sweeps import options

    options.add_arguments(parser, unit="surgeon")


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _one_core() -> str:
    """Pin this process and its BLAS to one core so latencies are single-core figures."""
    note = "unpinned"
    try:
        cpu = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {cpu})
        note = f"pinned to cpu {cpu}"
    except (AttributeError, OSError):  # pragma: no cover - non-Linux
        pass
    try:
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
    except ImportError:  # pragma: no cover
        pass
    return note


def _timed_recognition(library, record, latencies: list, cpu: list) -> None:
    """One full recognition of ``record``: its wall time and the CPU time of this thread (the
    latter stays a valid single-core figure on a machine shared with other jobs)."""
    tic, cpu_tic = time.perf_counter(), time.thread_time()
    library.recognise(record)
    latencies.append(time.perf_counter() - tic)
    cpu.append(time.thread_time() - cpu_tic)


def _cpu_figures(cpu: list) -> dict:
    return {"cpu_ms_median": float(np.median(cpu) * 1e3), "cpu_ms_p95": float(np.percentile(cpu, 95) * 1e3)}


def _truth_of(event, truth):
    """Ground-truth event (label, start, stop) overlapping ``event`` most, or None."""
    best, best_ov = None, 0
    for item in truth:
        ov = min(event.segment.end, item[2]) - max(event.segment.start, item[1])
        if ov > best_ov:
            best, best_ov = item, ov
    return best


def _margin_scores(event_ll: dict, classes) -> np.ndarray:
    ll = np.array([event_ll[c] for c in classes])
    out = np.empty(len(ll))
    top = np.max(ll)
    for i in range(len(ll)):
        other = np.max(np.delete(ll, i))
        out[i] = (ll[i] - other) / (2.0 * max(abs(top), 1e-12))
    return out


def _run_config(name, library, segmenter, recording, seed, rl: str = DEFAULT_RL, follow_rest: bool = False):
    from gestures.hals import FixedWeight, NoUpdate, OnlineRecogniser
    from gestures.hals import StreamingRecogniser

    policy = NoUpdate() if name == "none" else FixedWeight(0.5) if name == "fixed" else _rl_policy(rl, seed)
    online = OnlineRecogniser(copy.deepcopy(library), policy)
    stream = StreamingRecogniser(online, segmenter, follow_rest=follow_rest)
    events = []
    for k, frame in enumerate(recording.features):
        for ev in stream.push(k / segmenter.rate_hz, frame):
            events.append(ev)
            _react(online, ev, recording.events)
    for ev in stream.flush():
        events.append(ev)
        _react(online, ev, recording.events)
    online.confirm()
    return events, online, policy


def _react(online, event, truth) -> None:
    """The simulated surgeon objects when the event is not the gesture just performed."""
    if event.details["status"] == "bad":
        return
    item = _truth_of(event, truth)
    actual = None if item is None or item[0] == "unintended" else item[0]
    if event.label != actual:
        online.correct(actual)


def _score_user(events, recording, classes):
    """Per performed gesture: the event that covers it most (or missed)."""
    from gestures.glove.simulator import GESTURES
    gestures = [e for e in recording.events if e[0] != "unintended"]
    unintended = [e for e in recording.events if e[0] == "unintended"]
    assigned: dict[int, tuple] = {}
    for k, ev in enumerate(events):
        item = _truth_of(ev, recording.events)
        if item is None or item[0] == "unintended":
            continue
        gi = gestures.index(item)
        ov = min(ev.segment.end, item[2]) - max(ev.segment.start, item[1])
        if gi not in assigned or ov > assigned[gi][1]:
            assigned[gi] = (k, ov)
    rows = []
    for gi, (label, a, b) in enumerate(gestures):
        if gi in assigned:
            ev = events[assigned[gi][0]]
            rows.append((label, ev.label, ev.confidence, ev.details["status"],
                         _margin_scores(ev.details["log_likelihoods"], list(GESTURES))))
        else:
            rows.append((label, "missed", 0.0, "missed", None))
    unintended_hits = sum(1 for ev in events
                          if (_truth_of(ev, recording.events) or ("",))[0] == "unintended")
    unintended_bad = sum(1 for ev in events if ev.details["status"] == "bad"
                         and (_truth_of(ev, recording.events) or ("",))[0] == "unintended")
    return rows, len(unintended), unintended_hits, unintended_bad



def _one_thread() -> None:
    """A Ray worker's BLAS on one thread (the worker is not pinned: two workers share the cores)."""
    try:
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
    except ImportError:  # pragma: no cover
        pass


def surgeon_unit(u: int, n_gestures: int, repetitions: int, seed: int, rl: str = DEFAULT_RL) -> dict:
    """One unit: surgeon ``u``'s library trained on earlier sessions, then a later session run
    under each online-update configuration; everything returned is plain data."""
    from gestures.glove.simulator import DIFFICULTY, Surgeon, random_session
    from gestures.glove.training import train_surgeon_library

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    _one_thread()
    user_seed = seed * 1000 + u
    surgeon = Surgeon(user_seed, DIFFICULTY)
    tic = time.perf_counter()
    library, segmenter = train_surgeon_library(surgeon, repetitions, random_state=user_seed)
    train_s = time.perf_counter() - tic
    info = {"user": u + 1, "train_s": train_s,
            "features": [library.feature_names_in_[i] for i in library.selected_features_],
            "n_symbols": int(library.n_symbols_),
            "removed": {g: len(r["removed"]) for g, r in library.training_report_.items()}}
    surgeon.new_session()
    order = random_session(np.random.default_rng(user_seed + 7), n_gestures)
    recording = surgeon.perform(order, unintended=True)
    classes = [str(c) for c in library.classes_]
    configs, latencies, cpu = {}, [], []
    for name in CONFIGS:
        events, online, policy = _run_config(name, library, segmenter, recording, user_seed, rl)
        rows, n_unint, hits, unint_bad = _score_user(events, recording, classes)
        configs[name] = {"rows": rows, "unintended": [n_unint, hits, unint_bad],
                         "bad": sum(o.status == "bad" for o in online.log_),
                         "corrected": sum(o.status == "corrected" for o in online.log_),
                         "updated": sum(o.status == "updated" for o in online.log_)}
        if name == "rl":
            configs[name]["p_history"] = list(policy.history_)
            configs[name]["greedy"] = policy.greedy_weights()
        if name == "none":
            # Recognition time: the library's full recognition of every recorded event.
            for ev in events:
                _timed_recognition(library, recording.features[ev.segment.start:ev.segment.end], latencies, cpu)
    return {"info": info, "configs": configs, "latencies": latencies, "cpu": cpu}


def run(users: int, n_gestures: int, repetitions: int, seed: int, rl: str = DEFAULT_RL, execution=None,
        args=None):
    """Every surgeon one unit (:func:`surgeon_unit`), here or on Ray; pooled in surgeon order."""
    from gestures.glove.simulator import GESTURES
    from sweeps import options
    from sweeps.executor import Unit, check_outcomes, run_units

    on_ray = bool(execution and (execution.get("workers") or execution.get("address")))
    pin = "unpinned (Ray workers, one BLAS thread each)" if on_ray else _one_core()
    results = {c: {"rows": [], "per_user": [], "p_history": [], "greedy": [],
                   "unintended": [0, 0, 0], "bad": 0, "corrected": 0, "updated": 0}
               for c in CONFIGS}
    latencies, cpu, train_info = [], [], []

    def done(k: int, outcome) -> None:
        if not outcome.ok:
            _progress(f"user {k + 1}/{users}: ERROR {outcome.error}")
            return
        v = outcome.value
        acc = {c: np.mean([r[0] == r[1] for r in v["configs"][c]["rows"]]) for c in CONFIGS}
        _progress(f"user {k + 1}/{users}: train {v['info']['train_s']:.1f}s, features "
                  f"{','.join(v['info']['features'])} ({v['info']['n_symbols']} tags); "
                  + ", ".join(f"{c} {100 * acc[c]:.1f}%" for c in CONFIGS))

    t0 = time.perf_counter()
    units = [Unit(u + 1, surgeon_unit, (u, n_gestures, repetitions, seed, rl)) for u in range(users)]
    listener = options.listener(args, "bench hals", None, done) if args is not None else None
    outcomes = run_units(units, listener=listener, **(execution or {}))
    check_outcomes(outcomes, "bench hals")
    for o in outcomes:
        v = o.value
        train_info.append(v["info"])
        latencies += v["latencies"]
        cpu += v["cpu"]
        for name in CONFIGS:
            got, res = v["configs"][name], results[name]
            res["rows"].extend(got["rows"])
            res["per_user"].append(got["rows"])
            for i in range(3):
                res["unintended"][i] += got["unintended"][i]
            for key in ("bad", "corrected", "updated"):
                res[key] += got[key]
            if name == "rl":
                res["p_history"].append(got["p_history"])
                res["greedy"].append(got["greedy"])
    wall = time.perf_counter() - t0
    summary = _summarise(results, latencies, train_info, GESTURES, wall, pin)
    summary["rl_reading"] = rl
    summary.update(_cpu_figures(cpu))
    return summary


CALIBRATION_STEPS = (0, 1, 3, 5)
NEW_SURGEON_OFFSET = 500   # surgeons seed*1000 + 500 + k are tested; training ones are seed*1000 + k


def new_surgeon_unit(library, u: int, n_gestures: int, seed: int, calibration: str = DEFAULT_CALIBRATION,
                     align: bool = True, follow_rest: bool = True, offsets: str = "median") -> dict:
    """One unit: new surgeon ``u`` calibrates the shared ``library`` with 0, 1, 3, 5 repetitions of
    each gesture, then works a later session (the calibrated libraries following the day's shift
    from the hand at rest with ``follow_rest``); plain data back."""
    from gestures.glove.simulator import DIFFICULTY, GESTURES, Surgeon, random_session
    from gestures.glove.training import prompted_records, rest_recording_and_segmenter
    from gestures.hals.calibration import calibrate_library

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    _one_thread()
    user_seed = seed * 1000 + NEW_SURGEON_OFFSET + u
    surgeon = Surgeon(user_seed, DIFFICULTY)
    rest, segmenter = rest_recording_and_segmenter(surgeon)
    cal_X, cal_y = prompted_records(surgeon, segmenter, max(CALIBRATION_STEPS), glitches=False)
    surgeon.new_session()
    recording = surgeon.perform(random_session(np.random.default_rng(user_seed + 7), n_gestures),
                                unintended=True)
    rows, accuracy, latencies, cpu = {}, {}, [], []
    for k in CALIBRATION_STEPS:
        keep = [i for i, g in enumerate(cal_y) if cal_y[:i + 1].count(g) <= k]
        # k = 0: the library as trained, nothing of the surgeon's (no rest reference either)
        follow = bool(follow_rest and k)
        adapted = calibrate_library(library, [cal_X[i] for i in keep], [cal_y[i] for i in keep],
                                    schedule=calibration, align=align, rest=rest if follow else None,
                                    offsets=offsets)
        events, online, _ = _run_config("none", adapted, segmenter, recording, user_seed, follow_rest=follow)
        urows, *_ = _score_user(events, recording, list(GESTURES))
        rows[k] = urows
        accuracy[k] = float(np.mean([r[0] == r[1] for r in urows]))
        if k == 3:      # the day's shift is updated while the hand rests, not in the recognition
            for ev in events:
                _timed_recognition(online.library, recording.features[ev.segment.start:ev.segment.end], latencies, cpu)
    return {"rows": rows, "accuracy": accuracy, "latencies": latencies, "cpu": cpu}


def run_new_surgeon(users: int, n_gestures: int, train_surgeons: int, pool_repetitions: int, seed: int,
                    calibration: str = DEFAULT_CALIBRATION, execution=None, args=None, align: bool = True,
                    follow_rest: bool = True, offsets: str = "median"):
    """Accuracy of a library of other surgeons on new ones after 0, 1, 3, 5 calibration repetitions
    (the shared library trained here; each new surgeon one unit, here or on Ray)."""
    from sweeps import options
    from sweeps.executor import Unit, check_outcomes, run_units
    from gestures.glove import FEATURE_NAMES, RELEVANCE
    from gestures.glove.simulator import DIFFICULTY, GESTURES, Surgeon
    from gestures.glove.training import prompted_records, rest_segmenter
    from gestures.hals import GestureLibrary

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    on_ray = bool(execution and (execution.get("workers") or execution.get("address")))
    pin = "unpinned (Ray workers, one BLAS thread each)" if on_ray else _one_core()
    t0 = time.perf_counter()
    X, y = [], []
    for k in range(train_surgeons):
        surgeon = Surgeon(seed * 1000 + k, DIFFICULTY)
        a, b = prompted_records(surgeon, rest_segmenter(surgeon), pool_repetitions, glitches=True)
        X += a
        y += b
    library = GestureLibrary(relevance=RELEVANCE, feature_names=FEATURE_NAMES, random_state=seed).fit(X, y)
    train_s = time.perf_counter() - t0
    _progress(f"shared library: {train_surgeons} surgeons, {len(X)} records, {train_s:.1f} s; features "
              f"{','.join(library.feature_names_in_[i] for i in library.selected_features_)} ({library.n_symbols_} tags)")
    per_user = {k: [] for k in CALIBRATION_STEPS}
    rows = {k: [] for k in CALIBRATION_STEPS}
    latencies, cpu = [], []

    def done(k: int, outcome) -> None:
        if outcome.ok:
            _progress(f"new surgeon {k + 1}/{users}: " + ", ".join(
                f"{c} reps {100 * outcome.value['accuracy'][c]:.1f}%" for c in CALIBRATION_STEPS))
        else:
            _progress(f"new surgeon {k + 1}/{users}: ERROR {outcome.error}")

    units = [Unit(u + 1, new_surgeon_unit, (library, u, n_gestures, seed, calibration, align, follow_rest,
                                                       offsets))
             for u in range(users)]
    listener = options.listener(args, "bench hals --new-surgeon", None, done) if args is not None else None
    outcomes = run_units(units, listener=listener, **(execution or {}))
    check_outcomes(outcomes, "bench hals --new-surgeon")
    for o in outcomes:
        for k in CALIBRATION_STEPS:
            rows[k].extend(o.value["rows"][k])
            per_user[k].append(o.value["accuracy"][k])
        latencies += o.value["latencies"]
        cpu += o.value["cpu"]
    labels = list(GESTURES)
    cols = labels + ["missed"]
    confusion = {}
    for k in CALIBRATION_STEPS:
        conf = np.zeros((len(labels), len(cols)), dtype=int)
        for true, pred, *_ in rows[k]:
            conf[labels.index(true), cols.index(pred)] += 1
        confusion[k] = conf.tolist()
    return {"accuracy": {str(k): float(np.mean([r[0] == r[1] for r in rows[k]])) for k in CALIBRATION_STEPS},
            "accuracy_per_surgeon": {str(k): per_user[k] for k in CALIBRATION_STEPS},
            "confusion": {str(k): confusion[k] for k in CALIBRATION_STEPS}, "labels": labels,
            "train_surgeons": train_surgeons, "pool_repetitions": pool_repetitions, "train_records": len(X),
            "features": [library.feature_names_in_[i] for i in library.selected_features_],
            "latency_ms_median": float(np.median(latencies) * 1e3),
            "latency_ms_p95": float(np.percentile(latencies, 95) * 1e3), "n_latency": len(latencies),
            **_cpu_figures(cpu),
            "train_s": train_s, "wall_s": time.perf_counter() - t0, "pinning": pin, "calibration": calibration,
            "align": bool(align), "follow_rest": bool(follow_rest), "hand_offsets": offsets}


def _new_surgeon_table(s, users, seed) -> str:
    lines = [f"HALS glove, new surgeons (seed {seed}): library of {s['train_surgeons']} other surgeons "
             f"x {s['pool_repetitions']} repetitions ({s['train_records']} records; features {','.join(s['features'])}), "
             f"adapted with k prompted repetitions per gesture ({s['calibration']}: "
             + ("eq. (10)-(11), p = 1/(k+1)" if s["calibration"] == "running"
                else "MAP pooling with the library, 50 samples per state, neighbour-smoothed counts")
             + (f"; hand aligned first: per-feature offsets, the {s.get('hand_offsets', 'mean')} of the gestures' "
                "median gaps" if s["align"] else "; no hand alignment")
             + ("; the day's shift followed from the hand at rest" if s.get("follow_rest") else "") + ")",
             f"{'surgeon':<10}" + "".join(f"{str(k) + ' reps':>10}" for k in CALIBRATION_STEPS)]
    for u in range(users):
        lines.append(f"{u + 1:<10}" + "".join(f"{100 * s['accuracy_per_surgeon'][str(k)][u]:>9.1f}%"
                                             for k in CALIBRATION_STEPS))
    lines.append(f"{'all':<10}" + "".join(f"{100 * s['accuracy'][str(k)]:>9.2f}%" for k in CALIBRATION_STEPS))
    labels = s["labels"]
    for k in CALIBRATION_STEPS:
        lines.append(f"confusion after {k} repetitions: rows performed, columns recognised")
        lines.append(f"  {'':<10}" + "".join(f"{h:>10}" for h in labels + ["missed"]))
        for lab, row in zip(labels, s["confusion"][str(k)]):
            lines.append(f"  {lab:<10}" + "".join(f"{v:>10}" for v in row))
    lines.append(f"recognition time per gesture (3 repetitions): median {s['latency_ms_median']:.3f} ms, "
                 f"p95 {s['latency_ms_p95']:.3f} ms over {s['n_latency']} records ({s['pinning']}); "
                 f"CPU time median {s['cpu_ms_median']:.3f} ms, p95 {s['cpu_ms_p95']:.3f} ms")
    lines.append(f"training {s['train_s']:.1f} s, wall time {s['wall_s']:.1f} s")
    return "\n".join(lines)


def _summarise(results, latencies, train_info, gestures, wall, pin):
    from sklearn.metrics import roc_auc_score, roc_curve

    labels = list(gestures)
    cols = labels + ["missed"]
    summary = {"configs": {}, "latency_ms_median": float(np.median(latencies) * 1e3),
               "latency_ms_p95": float(np.percentile(latencies, 95) * 1e3),
               "n_latency": len(latencies), "wall_s": wall, "pinning": pin,
               "training": train_info}
    for c in CONFIGS:
        rows = results[c]["rows"]
        conf = np.zeros((len(labels), len(cols)), dtype=int)
        for true, pred, *_ in rows:
            conf[labels.index(true), cols.index(pred)] += 1
        well = [r for r in rows if r[0] == r[1]]
        wrong = [r for r in rows if r[0] != r[1] and r[1] != "missed"]
        ci_well = np.array([r[2] for r in well])
        groups = [float(np.mean((ci_well >= lo) & ((ci_well < hi) if hi < 1.0 else True)))
                  if len(ci_well) else 0.0 for lo, hi in ((0, .5), (.5, .8), (.8, 1.0))]
        per_user_full = []
        for urows in results[c]["per_user"]:
            uw = [r for r in urows if r[0] == r[1]]
            per_user_full.append(float(np.mean([r[2] >= 1.0 - 1e-12 for r in uw])) if uw else 0.0)
        scored = [r for r in rows if r[4] is not None]
        y_true = np.array([[1 if r[0] == g else 0 for g in labels] for r in scored]).ravel()
        y_score = np.array([r[4] for r in scored]).ravel()
        auc = float(roc_auc_score(y_true, y_score)) if len(set(y_true)) == 2 else float("nan")
        fpr, tpr, _ = roc_curve(y_true, y_score) if len(set(y_true)) == 2 else ([0, 1], [0, 1], 0)
        summary["configs"][c] = {
            "confusion": conf.tolist(), "accuracy": float(np.mean([r[0] == r[1] for r in rows])),
            "ci_mean_well": float(ci_well.mean()) if len(ci_well) else 0.0,
            "ci_mean_wrong": float(np.mean([r[2] for r in wrong])) if wrong else float("nan"),
            "ci_groups": groups, "ci_high_share": groups[2],
            "ci_full_rate_per_user": per_user_full, "auc": auc,
            "roc": {"fpr": list(map(float, fpr)), "tpr": list(map(float, tpr))},
            "bad": results[c]["bad"], "corrected": results[c]["corrected"],
            "updated": results[c]["updated"],
            "unintended": dict(zip(("performed", "segmented", "flagged_bad"),
                                   results[c]["unintended"])),
        }
    summary["rl_p_history_user1"] = results["rl"]["p_history"][0] if results["rl"]["p_history"] else []
    summary["rl_greedy_p"] = results["rl"]["greedy"]
    summary["labels"] = labels
    return summary


def _table(s) -> str:
    lines = []
    cfg = s["configs"]
    lines.append(f"HALS glove gesture recognition (seed 000 §3), held-out sessions; RL reward: {s['rl_reading']}")
    lines.append(f"{'configuration':<22}{'accuracy':>9}{'CI mean':>9}{'CI<.5':>8}{'.5-.8':>8}"
                 f"{'>=.8':>8}{'CI=1':>8}{'AUC':>8}{'bad':>6}{'corr.':>7}{'upd.':>6}")
    for c in CONFIGS:
        r = cfg[c]
        g = r["ci_groups"]
        lines.append(f"{CONFIG_TITLES[c]:<22}{100 * r['accuracy']:>8.2f}%{r['ci_mean_well']:>9.3f}"
                     f"{100 * g[0]:>7.1f}%{100 * g[1]:>7.1f}%{100 * g[2]:>7.1f}%"
                     f"{100 * np.mean(r['ci_full_rate_per_user']):>7.1f}%{r['auc']:>8.3f}"
                     f"{r['bad']:>6}{r['corrected']:>7}{r['updated']:>6}")
    lines.append("(CI columns: shares of WELL-DETECTED gestures; bad = CI below threshold, "
                 "no update; corr. = correction calls; upd. = library updates)")
    lines.append("")
    labels = s["labels"]
    for c in CONFIGS:
        lines.append(f"confusion, {CONFIG_TITLES[c]} ({100 * cfg[c]['accuracy']:.2f}%): "
                     "rows performed, columns recognised")
        lines.append(f"  {'':<10}" + "".join(f"{h:>10}" for h in labels + ["missed"]))
        for lab, row in zip(labels, cfg[c]["confusion"]):
            lines.append(f"  {lab:<10}" + "".join(f"{v:>10}" for v in row))
    lines.append("")
    lines.append("Table 3: well-detected gestures with CI = 1.0, per user")
    lines.append(f"  {'user':<8}" + "".join(f"{CONFIG_TITLES[c]:>22}" for c in CONFIGS))
    for u in range(len(cfg["none"]["ci_full_rate_per_user"])):
        lines.append(f"  {u + 1:<8}" + "".join(
            f"{100 * cfg[c]['ci_full_rate_per_user'][u]:>21.2f}%" for c in CONFIGS))
    if s["rl_greedy_p"]:
        greedy = np.array(s["rl_greedy_p"])
        lines.append("")
        lines.append("RL: greedy p at the end of the session per CI group [0,.5) [.5,.8) [.8,1] "
                     f"(mean over users): {', '.join(f'{v:.2f}' for v in greedy.mean(axis=0))}")
    un = cfg["none"]["unintended"]
    lines.append(f"unintended movements: {un['performed']} performed, {un['segmented']} became "
                 f"events, {un['flagged_bad']} of those flagged bad (the rest corrected)")
    lines.append(f"recognition time per gesture: median {s['latency_ms_median']:.3f} ms, "
                 f"p95 {s['latency_ms_p95']:.3f} ms over {s['n_latency']} records "
                 f"({s['pinning']}); CPU time median {s['cpu_ms_median']:.3f} ms, p95 {s['cpu_ms_p95']:.3f} ms")
    lines.append(f"wall time {s['wall_s']:.1f} s")
    return "\n".join(lines)


def _save(fig, path: str) -> None:
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)


def _plots(s, out: str) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out, exist_ok=True)
    files = []
    labels = s["labels"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, c in zip(axes, CONFIGS):
        conf = np.array(s["configs"][c]["confusion"])
        ax.imshow(conf, cmap="Greens")
        for (i, j), v in np.ndenumerate(conf):
            ax.text(j, i, str(v), ha="center", va="center")
        ax.set_xticks(range(len(labels) + 1), labels + ["missed"], rotation=30)
        ax.set_yticks(range(len(labels)), labels)
        ax.set_title(f"{CONFIG_TITLES[c]} ({100 * s['configs'][c]['accuracy']:.2f}%)")
    fig.tight_layout()
    files.append(os.path.join(out, "confusion.png"))
    _save(fig, files[-1])
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    width = 0.25
    for k, c in enumerate(CONFIGS):
        ax.bar(np.arange(3) + (k - 1) * width, 100 * np.array(s["configs"][c]["ci_groups"]),
               width, label=CONFIG_TITLES[c])
    ax.set_xticks(range(3), ["[0, 0.5)", "[0.5, 0.8)", "[0.8, 1.0]"])
    ax.set_ylabel("% of well-detected gestures")
    ax.set_title("CI of well-detected gestures (Fig. 11)")
    ax.legend()
    fig.tight_layout()
    files.append(os.path.join(out, "ci_groups.png"))
    _save(fig, files[-1])
    plt.close(fig)

    hist = s["rl_p_history_user1"]
    fig, axes = plt.subplots(3, 1, figsize=(6, 6), sharex=True)
    names = ["CI in [0.8, 1.0]", "CI in [0.5, 0.8)", "CI in [0.0, 0.5)"]
    for ax, group, title in zip(axes, (2, 1, 0), names):
        pts = [(n, p) for n, g, p in hist if g == group]
        if pts:
            ax.step(*zip(*pts), where="post", marker="o", ms=3)
        ax.set_ylim(0.15, 0.65)
        ax.set_ylabel("p")
        ax.set_title(title, fontsize=9)
    axes[-1].set_xlabel("decision (well-detected gesture)")
    fig.suptitle("Weight p chosen by SARSA, user 1 (Fig. 12)")
    fig.tight_layout()
    files.append(os.path.join(out, "p_evolution.png"))
    _save(fig, files[-1])
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 5))
    for c in CONFIGS:
        roc = s["configs"][c]["roc"]
        ax.plot(roc["fpr"], roc["tpr"], label=f"{CONFIG_TITLES[c]} (AUC {s['configs'][c]['auc']:.3f})")
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.set_xlabel("false positive rate")
    ax.set_ylabel("true positive rate")
    ax.set_title("ROC, one-vs-rest (Fig. 13)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    files.append(os.path.join(out, "roc.png"))
    _save(fig, files[-1])
    plt.close(fig)
    return files


def main(args) -> int:
    from gestures.errors import GestureError

    if args.users < 1 or args.gestures < 1 or args.repetitions < 3:
        raise GestureError("--users and --gestures must be >= 1 and --repetitions >= 3")
    if args.new_surgeon:
        if args.out:
            raise GestureError("--out is not available with --new-surgeon (it prints a table or, with --json, JSON)")
        if args.pool_repetitions < 2:
            raise GestureError("--pool-repetitions must be >= 2 (a gesture needs two repetitions to be fitted)")
        from sweeps import options

        options.check(args)
        s = run_new_surgeon(args.users, args.gestures, args.train_surgeons, args.pool_repetitions, args.seed,
                            args.calibration, execution=options.execution(args), args=args, align=args.align,
                            follow_rest=args.follow_rest, offsets=args.hand_offsets)
        if args.json:
            # the confusions too, so the printed table can be rebuilt from the JSON (_new_surgeon_table)
            print(to_json(s | {"users": args.users, "gestures": args.gestures, "seed": args.seed, "new_surgeon": True}))
        else:
            print(_new_surgeon_table(s, args.users, args.seed))
        return 0
    from sweeps import options

    options.check(args)
    s = run(args.users, args.gestures, args.repetitions, args.seed, args.rl, execution=options.execution(args),
            args=args)
    if args.out:
        files = _plots(s, args.out)
        report = os.path.join(args.out, "report.md")
        text = ("# HALS gesture recognition benchmark\n\n"
                f"`therblig bench hals --users {args.users} --gestures {args.gestures} "
                f"--seed {args.seed}`\n\n```\n{_table(s)}\n```\n\n")
        text += "".join(f"![{os.path.basename(f)}]({os.path.basename(f)})\n\n" for f in files)
        atomic_write(report, text)
        _progress(f"wrote {', '.join(files + [report])}")
    if args.json:
        cfg = s["configs"]
        out = {"accuracy": {c: cfg[c]["accuracy"] for c in CONFIGS},
               "ci_high_share": {c: cfg[c]["ci_high_share"] for c in CONFIGS},
               "ci_mean": {c: cfg[c]["ci_mean_well"] for c in CONFIGS},
               "auc": {c: cfg[c]["auc"] for c in CONFIGS},
               "latency_ms_median": s["latency_ms_median"],
               "latency_ms_p95": s["latency_ms_p95"],
               "cpu_ms_median": s["cpu_ms_median"], "cpu_ms_p95": s["cpu_ms_p95"],
               "users": args.users, "gestures": args.gestures, "seed": args.seed,
               "rl_reading": s["rl_reading"], "wall_s": s["wall_s"]}
        print(to_json(out))
    else:
        print(_table(s))
    return 0
