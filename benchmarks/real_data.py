"""Real recordings: the project's sequence recognisers side by side with the field's baselines.

The data sets are the recordings aeon ships (no download): BasicMotions (wrist
accelerometer and gyroscope, 6 channels, 4 activities), GunPoint (one channel, hand x
position, 2 classes) and JapaneseVowels (12 cepstral channels, 9 speakers, 7-29 samples), each
on its published train/test split.  Every method is trained on the train split and scored on
the test split in the same run:

* the project's recognisers (names without a prefix, list PROJECT_METHODS): N-D DTW 1-NN
  (full and 10 % band), the left-right discrete HMM on each series as it is, the skeleton
  pipeline's back end (Algorithm 1 to T = 60, 12 K-means symbols, banded HMMs) on the raw
  channels, the glove gesture library of seed 000 (defaults but min_length=2: the series are
  cut by hand, there is no twitch to gate), the IMU lower layer of seed 001 (K-means symbols
  and 20-state HMMs, its defaults) on the raw channels, and MiniRocket under the project's
  contract;
* where the recordings come from an IMU (BasicMotions: wrist accelerometer then gyroscope at
  10 Hz, IMU_DATASETS), the whole lower layer of seed 001 on raw samples too
  (imu_lower_hmm_eq3: the eq. (3) vectors at 10 Hz, cut-off derived from the rate, then the
  lower HMMs with 1 s windows);
* aeon's baselines (``aeon_``): 1-NN DTW with a full window and with a 10 % window, and the
  MiniRocket classifier (on JapaneseVowels the baseline series are zero-padded to the longest
  length, as aeon's MiniRocket needs equal lengths).

MiniRocket's length policy (gestures/modern/minirocket.py): the project's recogniser runs at its
default, ``length_policy="auto"``, which picks resampling or zero-padding by cross-validation on
the train split only; the policy it chose and the cross-validated accuracies are reported
(``length_policy`` in the JSON, on stderr while running).

MiniRocket draws its kernels' biases at random.  ``--random-states 0,1,2`` runs the project's
and aeon's MiniRocket once per state and reports the spread of their accuracies (``random_states``
in the JSON, a table after each data set's): the main table keeps the first state's result, so
the option measures how much the draw matters and never picks a best one.  The other methods
run once at their own defaults.

Reported: test accuracy and prediction time per series, as wall clock (ms/series) and as
this process's CPU time (cpu ms/series: on a shared, loaded machine the wall clock counts the
other processes' turns too; aeon's numba kernels are compiled on a few series before the timed
run).
With --json: {"datasets": {NAME: {"accuracy": {METHOD: ...}, "ms_per_series": {METHOD: ...},
"cpu_ms_per_series": {METHOD: ...}, "best_project": METHOD, "best_baseline": METHOD}}}, plus,
when minirocket ran, "length_policy": {"chosen": "resample" | "pad", "cv_accuracy": {POLICY: ...}}
and, with more than one random state, "random_states": {METHOD: {"states": [...],
"accuracy": [...]}} for minirocket and aeon_minirocket.

Needs the optional extra: pip install therblig[bench].

Examples:
  therblig bench real-data
  therblig bench real-data --json
  therblig bench real-data --datasets GunPoint --methods nd_dtw_w10,aeon_1nn_dtw_w10
  therblig bench real-data --methods minirocket,aeon_minirocket --random-states 0,1,2
"""

from __future__ import annotations

import sys
import time
from typing import Callable

import numpy as np

from benchmarks._report import table
from common.files import to_json
from gestures.errors import GestureError, MissingDependencyError

DATASETS = ("BasicMotions", "GunPoint", "JapaneseVowels")


def _nd_dtw(window):
    def make():
        from gestures.leap import NDDTWRecogniser
        return NDDTWRecogniser(window=window)
    return make


def _discrete_hmm():
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    return DiscreteHMMRecogniser(n_states=8, n_symbols=12, resample_to=None)


def _skeleton_style_hmm():
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    return DiscreteHMMRecogniser(n_states=8, n_symbols=12, resample_to=60, band=3)


def _minirocket(random_state: int = 0):
    from gestures.modern import MiniRocketRecogniser
    return MiniRocketRecogniser(random_state=random_state)


def _glove_library():
    from gestures.hals import GestureLibrary
    return GestureLibrary(min_length=2)


def _imu_lower_hmm():
    from gestures.imu.lower_hmm import LowerHMMClassifier
    return LowerHMMClassifier()


def _imu_lower_layer(rate_hz: float):
    from gestures.imu.isolated import IsolatedImuRecogniser
    return IsolatedImuRecogniser(rate_hz=rate_hz)


# The project's sequence recognisers: name -> factory of a fresh recogniser under the shared
# contract (fit on a list of (T, D) arrays and labels, predict a list).  One line per entry.
PROJECT_METHODS: dict[str, Callable] = {
    "nd_dtw": _nd_dtw(None),
    "nd_dtw_w10": _nd_dtw(0.1),
    "discrete_hmm": _discrete_hmm,
    "skeleton_style_hmm": _skeleton_style_hmm,
    "glove_library": _glove_library,
    "imu_lower_hmm": _imu_lower_hmm,
    "minirocket": _minirocket,
}

# Data sets recorded by an IMU (accelerometer x, y, z then gyroscope x, y, z): name -> rate (Hz)
IMU_DATASETS = {"BasicMotions": 10.0}
# Methods that need raw IMU samples: name -> factory of the rate
IMU_METHODS: dict[str, Callable] = {"imu_lower_hmm_eq3": _imu_lower_layer}

ALL_PROJECT = list(PROJECT_METHODS) + list(IMU_METHODS)


def _aeon_knn(window: float):
    def make():
        from aeon.classification.distance_based import KNeighborsTimeSeriesClassifier
        return KNeighborsTimeSeriesClassifier(distance="dtw", distance_params={"window": window}, n_neighbors=1)
    return make


def _aeon_minirocket(random_state: int = 0):
    from aeon.classification.convolution_based import MiniRocketClassifier
    return MiniRocketClassifier(random_state=random_state)


# aeon's baselines: name -> (factory, needs equal lengths)
BASELINES: dict[str, tuple[Callable, bool]] = {
    "aeon_1nn_dtw": (_aeon_knn(1.0), False),
    "aeon_1nn_dtw_w10": (_aeon_knn(0.1), False),
    "aeon_minirocket": (_aeon_minirocket, True),
}

# Methods whose factory takes the random state of --random-states (the kernel draw)
SEEDED = ("minirocket", "aeon_minirocket")


def add_arguments(parser) -> None:
    parser.add_argument("--datasets", default=",".join(DATASETS),
                        help=f"comma-separated data sets (default all: {','.join(DATASETS)})")
    parser.add_argument("--methods", default=None,
                        help="comma-separated methods (default all: " + ",".join(ALL_PROJECT + list(BASELINES))
                        + "; imu_lower_hmm_eq3 needs raw IMU samples and runs on BasicMotions only)")
    parser.add_argument("--random-states", default="0", metavar="S,S,...",
                        help="comma-separated random states of the project's and aeon's MiniRocket (default 0); "
                             "with several, each runs once per state and the spread of their accuracies is "
                             "reported (the main table keeps the first state's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout (progress on stderr)")
    from sweeps import options

    options.add_arguments(parser, unit="data set x method")


def _aeon():
    try:
        import aeon  # noqa: F401
    except ImportError:
        raise MissingDependencyError("bench real-data needs aeon: pip install therblig[bench]") from None


def load(name: str):
    """``(X_train, y_train, X_test, y_test)``: lists of ``(T, D)`` arrays and string labels."""
    _aeon()
    from aeon import datasets

    loaders = {"BasicMotions": datasets.load_basic_motions, "GunPoint": datasets.load_gunpoint,
               "JapaneseVowels": datasets.load_japanese_vowels}
    if name not in loaders:
        raise GestureError(f"unknown data set {name!r}; known: {', '.join(DATASETS)}")
    out = []
    for split in ("train", "test"):
        X, y = loaders[name](split=split)
        out += [[np.asarray(x, dtype=float).T for x in X], [str(v) for v in y]]
    return tuple(out)


def _to_aeon(seqs: list[np.ndarray], pad_to: int | None):
    """aeon's collection layout: (n, D, T) when lengths agree (or padded), else a list of (D, T)."""
    if pad_to is not None:
        return np.stack([np.vstack([s, np.zeros((pad_to - len(s), s.shape[1]))]).T for s in seqs])
    if len({len(s) for s in seqs}) == 1:
        return np.stack([s.T for s in seqs])
    return [s.T.copy() for s in seqs]


def _few(y: list) -> list[int]:
    """Indices of two series of every class (a warm-up set)."""
    seen: dict = {}
    for i, c in enumerate(y):
        seen.setdefault(c, []).append(i)
    return [i for idx in seen.values() for i in idx[:2]]


def _parse(text: str | None, known, what: str) -> list[str]:
    if text is None:
        return list(known)
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise GestureError(f"unknown {what} {', '.join(unknown) or '(none given)'}; known: {', '.join(known)}")
    return names


def _states(text: str) -> list[int]:
    try:
        states = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise GestureError(f"--random-states must be comma-separated whole numbers, got {text!r}") from None
    if not states or min(states) < 0 or len(set(states)) != len(states):
        raise GestureError(f"--random-states must be distinct whole numbers >= 0, got {text!r}")
    return states


def method_unit(name: str, m: str, random_state: int | None = None) -> dict | None:
    """One unit: method ``m`` trained on data set ``name``'s train split and timed on its test split
    (``None`` when the method does not apply to the data set); ``random_state`` goes to the
    factories of :data:`SEEDED` (``None``: their default 0)."""
    if m in IMU_METHODS and name not in IMU_DATASETS:
        return None   # needs raw IMU samples
    Xtr, ytr, Xte, yte = load(name)
    longest = max(len(s) for s in Xtr + Xte)
    equal = len({len(s) for s in Xtr + Xte}) == 1
    if m in BASELINES:  # compile aeon's numba kernels on a few series first: not timed
        make, needs_equal = BASELINES[m]
        if m in SEEDED and random_state is not None:
            make = (lambda f, rs: lambda: f(rs))(make, random_state)
        pad = None if equal or not needs_equal else longest
        few = _few(ytr)
        make().fit(_to_aeon([Xtr[i] for i in few], pad), np.array([ytr[i] for i in few])).predict(
            _to_aeon(Xte[:2], pad))
    t0 = time.perf_counter()
    if m in PROJECT_METHODS or m in IMU_METHODS:
        make = PROJECT_METHODS.get(m) or (lambda: IMU_METHODS[m](IMU_DATASETS[name]))
        if m in SEEDED and random_state is not None:
            make = (lambda f, rs: lambda: f(rs))(make, random_state)
        model = make().fit(Xtr, ytr)
        fit_s = time.perf_counter() - t0
        t0, c0 = time.perf_counter(), time.process_time()
        pred = model.predict(Xte)
    else:
        pad = None if equal or not needs_equal else longest
        model = make().fit(_to_aeon(Xtr, pad), np.array(ytr))
        fit_s = time.perf_counter() - t0
        X_aeon = _to_aeon(Xte, pad)
        t0, c0 = time.perf_counter(), time.process_time()
        pred = model.predict(X_aeon)
    out = {"ms": 1e3 * (time.perf_counter() - t0) / len(Xte),
           "cpu": 1e3 * (time.process_time() - c0) / len(Xte),
           "accuracy": float(np.mean(np.asarray(pred, dtype=str) == np.asarray(yte))), "fit_s": fit_s}
    if hasattr(model, "length_policy_"):
        out["length_policy"] = {"chosen": model.length_policy_, "cv_accuracy": dict(model.length_policy_scores_)}
    return out


def run(datasets=DATASETS, methods=None, log=lambda m: None, execution=None, listener=None,
        random_states=(0,)) -> dict:
    """Every data set x method one unit (:func:`method_unit`; the :data:`SEEDED` methods one per
    random state), here or on Ray; reported in order."""
    from sweeps.executor import Unit, check_outcomes, run_units

    _aeon()
    methods = ALL_PROJECT + list(BASELINES) if methods is None else list(methods)
    states = [int(s) for s in random_states] or [0]
    plan = [(name, m, rs if m in SEEDED else None) for name in datasets for m in methods
            for rs in (states if m in SEEDED else [None])]
    for name in datasets:
        Xtr, _, Xte, _ = load(name)
        log(f"{name}: {len(Xtr)} train / {len(Xte)} test series, {Xtr[0].shape[1]} channels")
    outcomes = run_units([Unit(key, method_unit, key) for key in plan], listener=listener, **(execution or {}))
    check_outcomes(outcomes, "bench real-data")
    result = {}
    for name in datasets:
        acc, ms, cpu, spread, policy = {}, {}, {}, {}, None
        for (dataset, m, rs), o in zip(plan, outcomes):
            if dataset != name or o.value is None:
                continue
            v = o.value
            seed = "" if rs is None else f" (random state {rs})"
            log(f"  {name} {m}{seed}: accuracy {v['accuracy']:.3f}, {v['ms']:.2f} ms per series, {v['cpu']:.2f} ms "
                f"CPU (fit {v['fit_s']:.1f} s)" + (f"; length policy {v['length_policy']['chosen']}, cross-validated "
                                                   f"{v['length_policy']['cv_accuracy']}" if "length_policy" in v else ""))
            if rs is not None:
                spread.setdefault(m, {"states": [], "accuracy": []})
                spread[m]["states"].append(rs)
                spread[m]["accuracy"].append(v["accuracy"])
            if m in acc:       # a further random state: only in the spread
                continue
            acc[m], ms[m], cpu[m] = v["accuracy"], v["ms"], v["cpu"]
            if m == "minirocket":
                policy = v.get("length_policy")
        proj = [m for m in acc if not m.startswith("aeon_")]
        base = [m for m in acc if m.startswith("aeon_")]
        result[name] = {"accuracy": acc, "ms_per_series": ms, "cpu_ms_per_series": cpu,
                        "best_project": max(proj, key=acc.get) if proj else None,
                        "best_baseline": max(base, key=acc.get) if base else None}
        if policy is not None:
            result[name]["length_policy"] = policy
        if len(states) > 1 and spread:
            result[name]["random_states"] = spread
    return {"datasets": result}


def _table(r: dict) -> str:
    out = []
    for name, d in r["datasets"].items():
        rows = [[m, f"{d['accuracy'][m]:.3f}", f"{d['ms_per_series'][m]:.2f}", f"{d['cpu_ms_per_series'][m]:.2f}"]
                for m in d["accuracy"]]
        out += [f"{name}: best project {d['best_project']}, best baseline {d['best_baseline']}",
                table(rows, ["method", "accuracy", "ms/series", "cpu ms/series"])]
        if "length_policy" in d:
            p = d["length_policy"]
            cv = ", ".join(f"{k} {v:.3f}" for k, v in p["cv_accuracy"].items()) or "not cross-validated"
            out.append(f"minirocket length policy: {p['chosen']} ({cv} on the train split)")
        if "random_states" in d:
            srows = [[m, " ".join(f"{a:.3f}" for a in s["accuracy"]), f"{np.mean(s['accuracy']):.3f}",
                      f"{max(s['accuracy']) - min(s['accuracy']):.3f}"] for m, s in d["random_states"].items()]
            states = ",".join(str(s) for s in next(iter(d["random_states"].values()))["states"])
            out += [f"random states {states}:", table(srows, ["method", "accuracy per state", "mean", "max - min"])]
        out.append("")
    return "\n".join(out).rstrip()


def main(args) -> int:
    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    datasets = _parse(args.datasets, DATASETS, "data set")
    methods = _parse(args.methods, ALL_PROJECT + list(BASELINES), "method")
    states = _states(args.random_states)
    from sweeps import options

    options.check(args)
    r = run(datasets, methods, log, execution=options.execution(args), listener=options.listener(args, "bench real-data"),
            random_states=states)
    print(to_json(r) if args.json else _table(r))
    return 0
