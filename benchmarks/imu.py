"""Continuous wrist-IMU gesture recognition (seed 001 Table 1): lower HMMs alone vs multilayer.

Simulates USERS users with SESSIONS sessions of 20 gestures each (population SEED).  Per user
the sessions are split in order: 50 % training (spotting network, lower HMMs, upper-HMM
transitions), 20 % validation and 30 % held-out test.  The upper HMM's observation model (the
lower layer's confusion matrix and its soft-evidence calibration) is fitted on held-out
evidence only: the validation sessions and, by 5-fold cross-validation over the training
sessions, each training session decoded by lower HMMs trained without it.  With --holdout users, each user's test sessions are recognised by a model
trained and validated on the other users only.  The test sessions are streamed sample by sample through the recogniser on
one thread.

Reported per gesture: accuracy of the lower HMMs alone and of the multilayer model (a gesture
the spotter missed counts as wrong), and overall: spotting frame accuracy, false alarms
(spotted segments that match no gesture), and latency = stream time from the true end of a
gesture to its command event plus the wall time of the sample that produced it (median, p90),
and the wall time of every sample pushed (median, p90, p99, max: the per-sample cost a real-time
stream pays, which is where the adapted streams' adaptation shows).

Examples:
  therblig bench imu
  therblig bench imu --users 3 --sessions 10 --seed 0 --json
  therblig bench imu --out artefacts/imu     # Fig. 11-style plots + report.md
  therblig bench imu --holdout users         # each user tested on a model of the others
  therblig bench imu --evidence decision     # the paper's filter over hard decisions only
  therblig bench imu --frame sensor          # 9-D vectors in the sensor's frame (not turned to the vertical)
  therblig bench imu --holdout users --evidence-from users   # upper HMM calibrated leave-one-user-out
  therblig bench imu --holdout users --workers 2   # the per-user models trained as Ray tasks
  therblig bench imu --holdout users --calibration 5 --forgetting 0.1   # adaptation settings

With --holdout users the test sessions are also run with the model adapted to each new user
(gestures.imu.adaptation): "online" (the upper layer's transitions and, from confident
commands, the lower HMMs learn from the user's own recognised commands as the sessions go,
with forgetting --forgetting per command) and "calibrated" (first --calibration prompted
repetitions of each command move the K-means codebook to the user, adapt the lower HMMs'
emissions and the spotting network's output bias (gestures.imu.spot_adaptation: meant for a user
whose gestures sit just under the trained threshold), then online).  A user's test sessions are
streamed in order and the adaptation carries over from one to the next; every command is
decided before it is learnt from, and the adaptation from it runs at the start of the next
sample (gestures.imu.adaptation.AdaptiveStreamingRecogniser): its time is in that sample's wall
time, not in the event's latency.  The calibration recording is a session of its own (session
index 10000 of the user, commands prompted in turn), never a test session.
"""

from __future__ import annotations

from common.checks import nonnegative_int, positive_float, writable_out_dir

import sys
import time
from pathlib import Path

import numpy as np

from common.files import atomic_output, atomic_write, to_json, write_json
from gestures.errors import GestureError


def add_arguments(parser) -> None:
    parser.add_argument("--users", type=int, default=3, help="simulated users (default 3)")
    parser.add_argument("--sessions", type=int, default=10,
                        help="sessions per user, split 50/20/30 %% train/validation/test (default 10, minimum 3)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="population seed of the simulated users (default 0)")
    parser.add_argument("--holdout", choices=("sessions", "users"), default="sessions",
                        help="what the test data are: held-out sessions of the training users (default), or "
                             "each user in turn, with a model trained on the other users only")
    parser.add_argument("--evidence", choices=("soft", "decision"), default="soft",
                        help="what the upper HMM observes: the lower layer's calibrated per-gesture likelihoods "
                             "(soft, default) or only its majority decision through the confusion matrix "
                             "(decision: seed 001's reading)")
    parser.add_argument("--frame", choices=("gravity", "sensor"), default="gravity",
                        help="frame of the lower layer's 9-D vectors: turned so that z is the forearm's slow "
                             "vertical (gravity, default) or as the sensor reports them (sensor)")
    parser.add_argument("--evidence-from", choices=("sessions", "users"), default="sessions",
                        help="where the upper HMM's held-out evidence comes from: out-of-fold sessions of the "
                             "training users (sessions, default), or leave-one-user-out (users: each training "
                             "user decoded by lower HMMs of the others; no better on the development "
                             "populations' new users, see docs/imu.md)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout (progress on stderr)")
    parser.add_argument("--out", type=writable_out_dir, default=None,
                        help="directory for plots (PNG) and a markdown report (default: none)")
    from sweeps import options

    options.add_arguments(parser, unit="model (one, or one per held-out user with --holdout users)")
    parser.add_argument("--calibration", type=nonnegative_int, default=3,
                        help="with --holdout users: prompted repetitions of each command the new user makes "
                             "before the test sessions, to calibrate the lower HMMs (default 3; 0: none)")
    parser.add_argument("--forgetting", type=positive_float, default=None,
                        help="with --holdout users: forgetting rate of the online adaptation per recognised "
                             "command, in (0, 1] (default 0.05: about 20 commands of memory)")


CALIBRATION_SESSION = 10000  # session index of a new user's prompted calibration recording


def _split(n: int) -> tuple[range, range, range]:
    n_test = max(1, int(round(0.3 * n)))
    n_val = max(1, int(round(0.2 * n)))
    n_train = n - n_test - n_val
    return range(n_train), range(n_train, n_train + n_val), range(n_train + n_val, n)


def _score_session(s, events: list, out: dict) -> list:
    """Match a session's events to its true gestures and add the counts to ``out``; the matches."""
    from gestures.base import Segment
    from gestures.imu.recogniser import match_segments
    from gestures.imu.simulator import COMMANDS

    rate = s.sample_rate_hz
    spotted = []
    for e in events:
        start = int(round(e.start * rate))
        spotted.append(Segment(start, start + int(round((e.end - e.start) * rate)),
                               detected=int(round(e.details["detected_time"] * rate))))
    match = match_segments(s.segments, spotted)
    out["false_alarms"] += len(events) - sum(m is not None for m in match)
    for g, m in zip(s.segments, match):
        out["total"][g.command] += 1
        if m is None:
            out["missed"] += 1
            continue
        e = events[m]
        out["ok_lower"][g.command] += COMMANDS.index(e.details["lower_command"]) == g.command
        out["ok_upper"][g.command] += e.details["index"] == g.command
        true_end = s.timestamps[g.end - 1] + 1.0 / rate
        out["latencies"].append(e.details["detected_time"] + e.details["compute_s"] - true_end)
        out["computes"].append(e.details["compute_s"])
    return match


def _stream(rec, s) -> tuple[list, np.ndarray]:
    """Push a session sample by sample (then flush); its events and the wall time of every push
    (the flush's time last): the per-sample cost, including work a sample does for an earlier one
    (the adapted stream's adaptation runs at the sample after its event)."""
    events, times = [], np.empty(len(s.samples) + 1)
    clock = time.perf_counter
    for i, (t, x) in enumerate(zip(s.timestamps, s.samples)):
        t0 = clock()
        events += rec.push(t, x)
        times[i] = clock() - t0
    t0 = clock()
    events += rec.flush()
    times[-1] = clock() - t0
    return events, times


def _timing(latencies, computes, sample_s) -> dict:
    """The time figures of one row (milliseconds)."""
    ms = lambda v, q: float(np.percentile(v, q) * 1e3) if len(v) else float("nan")
    return {"latency_ms_median": ms(latencies, 50), "latency_ms_p90": ms(latencies, 90),
            "compute_ms_median": ms(computes, 50), "compute_ms_p99": ms(computes, 99),
            "sample_compute_ms_median": ms(sample_s, 50), "sample_compute_ms_p90": ms(sample_s, 90),
            "sample_compute_ms_p99": ms(sample_s, 99), "sample_compute_ms_max": ms(sample_s, 100)}


def run_fold(train_users: list[int], test_users: list[int], tr_idx: list[int], va_idx: list[int],
             te_idx: list[int], seed: int, evidence: str, frame: str, evidence_from: str,
             adapt: bool = False, calibration: int = 3, forgetting: float = 0.05) -> dict:
    """One model: trained on ``train_users``' sessions, its test sessions streamed; the counts.

    A unit of the benchmark: everything it needs is simulated here from the population seed, and
    everything it returns is plain numbers, arrays and the sessions (for the plots).
    """
    import torch

    from gestures.imu.recogniser import session_frames, train_recogniser
    from gestures.imu.simulator import COMMANDS, simulate_session
    from gestures.imu.streaming import StreamingRecogniser
    from gestures.imu.upper_hmm import UpperHMM

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    train = [simulate_session(u, s, seed) for u in train_users for s in tr_idx]
    val = [simulate_session(u, s, seed) for u in train_users for s in va_idx]
    test = [simulate_session(u, s, seed) for u in test_users for s in te_idx]
    model = train_recogniser(train, val, upper=UpperHMM(len(COMMANDS), evidence=evidence), frame=frame,
                             cv_by={"sessions": "session", "users": "user"}[evidence_from], verbose=True)
    train_s = time.perf_counter() - t0
    n_cmd = len(COMMANDS)
    out = {"total": np.zeros(n_cmd), "ok_lower": np.zeros(n_cmd), "ok_upper": np.zeros(n_cmd),
           "latencies": [], "computes": [], "false_alarms": 0, "missed": 0, "spot_right": 0, "spot_total": 0,
           "stream_s": 0.0, "sessions": [], "train_s": train_s, "samples": sum(len(s.samples) for s in test),
           "sample_s": []}
    for s in test:
        rec = StreamingRecogniser(model)
        events, sample_s = _stream(rec, s)
        out["stream_s"] += float(sample_s.sum())
        out["sample_s"].append(sample_s)
        rate = s.sample_rate_hz
        match = _score_session(s, events, out)
        _, Y = session_frames(s.samples, rate)
        frame_pred = model.spotter_.predict(Y)
        out["spot_right"] += int(np.sum(frame_pred == (s.labels >= 0)))
        out["spot_total"] += len(frame_pred)
        out["sessions"].append({"user": s.user, "session": s.session, "events": events, "match": match,
                                "frame_pred": frame_pred, "data": s})
    if adapt:
        out["adaptation"] = {name: _adapted_counts(model, test, seed, calibration if calibrate else 0, forgetting)
                             for name, calibrate in [("online", False)] + ([("calibrated", True)] if calibration > 0 else [])}
    out.update(upper_temperature=model.upper_.temperature_, upper_mix=model.upper_.mix_,
               held_out_gestures=model.info_["held_out_gestures"],
               upper_transition=model.upper_.transmat_.round(3).tolist(),
               upper_emission=model.upper_.emissionprob_.round(3).tolist())
    return out


def _adapted_counts(model, test: list, seed: int, calibration: int, forgetting: float) -> dict:
    """Stream ``test`` (in order per user) through the model adapted to each new user; the counts.

    One :class:`gestures.imu.adaptation.UserAdaptation` per user, calibrated first on
    ``calibration`` prompted repetitions of each command (its own recording, session
    :data:`CALIBRATION_SESSION`), carried over from one of the user's sessions to the next.
    """
    from gestures.imu.adaptation import UserAdaptation
    from gestures.imu.simulator import COMMANDS, simulate_session

    n_cmd = len(COMMANDS)
    out = {"total": np.zeros(n_cmd), "ok_lower": np.zeros(n_cmd), "ok_upper": np.zeros(n_cmd),
           "latencies": [], "computes": [], "false_alarms": 0, "missed": 0, "sample_s": []}
    streams = {}
    for s in test:
        if s.user not in streams:
            ad = UserAdaptation(model, forgetting=forgetting)
            if calibration > 0:
                cal = simulate_session(s.user, CALIBRATION_SESSION, seed, commands=list(range(n_cmd)) * calibration)
                ad.calibrate(cal.samples, cal.segments)
            streams[s.user] = ad.stream()
        rec = streams[s.user]
        rec.reset()  # a new session: the filter's belief starts again (learnt adaptation stays)
        events, sample_s = _stream(rec, s)
        out["sample_s"].append(sample_s)
        _score_session(s, events, out)
    return out


def run(users: int, sessions: int, seed: int, log=lambda m: None, holdout: str = "sessions",
        evidence: str = "soft", frame: str = "gravity", evidence_from: str = "sessions",
        calibration: int = 3, forgetting: float | None = None, *,
        workers: int | None = None, address: str | None = None, listener=None) -> dict:
    """The benchmark's figures; ``workers``/``address`` run its folds on Ray, ``listener(on_unit)``
    makes the :class:`sweeps.executor.Listener` that watches them."""
    from gestures.imu.preprocessing import FRAMES
    from gestures.imu.simulator import COMMANDS
    from gestures.imu.upper_hmm import EVIDENCE_KINDS
    from sweeps.executor import Unit, run_units
    from gestures.imu.adaptation import DEFAULT_FORGETTING

    if users < 1:
        raise GestureError(f"--users must be at least 1, got {users}")
    if sessions < 3:
        raise GestureError(f"--sessions must be at least 3 (train, validation, test), got {sessions}")
    if holdout not in ("sessions", "users"):
        raise GestureError(f"--holdout must be 'sessions' or 'users', got {holdout!r}")
    if evidence not in EVIDENCE_KINDS:
        raise GestureError(f"--evidence must be one of {EVIDENCE_KINDS}, got {evidence!r}")
    if frame not in FRAMES:
        raise GestureError(f"--frame must be one of {FRAMES}, got {frame!r}")
    if holdout == "users" and users < 2:
        raise GestureError("--holdout users needs at least 2 users")
    if evidence_from not in ("sessions", "users"):
        raise GestureError(f"--evidence-from must be sessions or users, got {evidence_from!r}")
    if evidence_from == "users" and users - (holdout == "users") < 2:
        raise GestureError("--evidence-from users needs at least 2 training users")
    forgetting = DEFAULT_FORGETTING if forgetting is None else forgetting
    if not (0.0 < forgetting <= 1.0):
        raise GestureError(f"--forgetting must lie in (0, 1], got {forgetting}")
    if calibration < 0:
        raise GestureError(f"--calibration must be 0 or more repetitions, got {calibration}")
    tr_idx, va_idx, te_idx = _split(sessions)
    # one unit per model: train it, then stream its test sessions (one model for all users, or
    # one per held-out user); each unit runs here or, with workers/address, as a Ray task
    folds = [list(range(users))] if holdout == "sessions" else [[k] for k in range(users)]
    plan = []
    for test_users in folds:
        train_users = list(range(users)) if holdout == "sessions" else [u for u in range(users) if u not in test_users]
        log(f"users {train_users} -> test users {test_users}: {len(train_users) * len(tr_idx)}/"
            f"{len(train_users) * len(va_idx)}/{len(test_users) * len(te_idx)} train/validation/test sessions")
        plan.append(Unit(tuple(test_users), run_fold, (train_users, test_users, list(tr_idx), list(va_idx),
                                                         list(te_idx), seed, evidence, frame, evidence_from,
                                                         holdout == "users", calibration, forgetting)))

    def done(k: int, outcome) -> None:
        if outcome.ok:
            for ps in outcome.value["sessions"]:
                log(f"  user {ps['user']} session {ps['session']}: {len(ps['events'])} events for "
                    f"{len(ps['data'].segments)} gestures")

    from sweeps.options import UnitLog

    watcher = listener(done) if listener is not None else UnitLog(on_unit=done)
    outcomes = run_units(plan, listener=watcher, workers=workers, address=address)
    broken = [f"test users {o.key}: {o.error}" for o in outcomes if not o.ok]
    if broken:
        raise RuntimeError("IMU folds failed on both attempts: " + "; ".join(broken))
    fold_results = [o.value for o in outcomes]
    train_s = sum(f["train_s"] for f in fold_results)
    log(f"trained in {train_s:.1f} s")

    n_cmd = len(COMMANDS)
    total = np.zeros(n_cmd)
    ok_lower = np.zeros(n_cmd)
    ok_upper = np.zeros(n_cmd)
    latencies, computes, false_alarms, missed = [], [], 0, 0
    spot_right = spot_total = 0
    per_session = []
    stream_s = 0.0
    for fold in fold_results:
        total += fold["total"]
        ok_lower += fold["ok_lower"]
        ok_upper += fold["ok_upper"]
        latencies += fold["latencies"]
        computes += fold["computes"]
        false_alarms += fold["false_alarms"]
        missed += fold["missed"]
        spot_right += fold["spot_right"]
        spot_total += fold["spot_total"]
        stream_s += fold["stream_s"]
        per_session += fold["sessions"]
    lower_acc = ok_lower / np.maximum(total, 1)
    upper_acc = ok_upper / np.maximum(total, 1)
    n_samples = sum(f["samples"] for f in fold_results)
    plain_sample_s = np.concatenate([x for f in fold_results for x in f["sample_s"]])
    adaptation = {}
    for name in (fold_results[0].get("adaptation") or {}):
        parts = [f["adaptation"][name] for f in fold_results]
        t = sum(p["total"] for p in parts)
        lo = sum(p["ok_lower"] for p in parts) / np.maximum(t, 1)
        up = sum(p["ok_upper"] for p in parts) / np.maximum(t, 1)
        lat = [x for p in parts for x in p["latencies"]]
        com = [x for p in parts for x in p["computes"]]
        per_sample = np.concatenate([x for p in parts for x in p["sample_s"]])
        adaptation[name] = {
            "lhmm_accuracy_per_gesture": lo.round(4).tolist(), "mhmm_accuracy_per_gesture": up.round(4).tolist(),
            "lhmm_accuracy": float(lo.mean()), "mhmm_accuracy": float(up.mean()),
            "missed_gestures": sum(p["missed"] for p in parts), "false_alarms": sum(p["false_alarms"] for p in parts),
            **_timing(lat, com, per_sample),
        }
    return {
        "users": users, "sessions": sessions, "seed": seed, "holdout": holdout,
        "split": {"train": len(tr_idx), "validation": len(va_idx), "test": len(te_idx)},
        "gestures": list(COMMANDS),
        "test_gestures": total.astype(int).tolist(),
        "lhmm_accuracy_per_gesture": lower_acc.round(4).tolist(),
        "mhmm_accuracy_per_gesture": upper_acc.round(4).tolist(),
        "lhmm_accuracy": float(lower_acc.mean()),
        "mhmm_accuracy": float(upper_acc.mean()),
        "spotting_frame_accuracy": spot_right / max(1, spot_total),
        "adaptation": adaptation,
        "adaptation_settings": {"calibration_repetitions": calibration if holdout == "users" else 0,
                                "forgetting": forgetting} if holdout == "users" else {},
        "missed_gestures": missed,
        "false_alarms": false_alarms,
        "latency_ms_median": float(np.median(latencies) * 1e3) if latencies else float("nan"),
        "latency_ms_p90": float(np.percentile(latencies, 90) * 1e3) if latencies else float("nan"),
        "compute_ms_median": float(np.median(computes) * 1e3) if computes else float("nan"),
        "stream_us_per_sample": stream_s / max(1, n_samples) * 1e6,
        **{k: v for k, v in _timing(latencies, computes, plain_sample_s).items() if k.startswith("sample_")},
        "train_s": train_s,
        "upper_evidence": evidence,
        "feature_frame": frame,
        "evidence_from": evidence_from,
        "upper_temperature": [f["upper_temperature"] for f in fold_results],
        "upper_mix": [f["upper_mix"] for f in fold_results],
        "held_out_gestures": [f["held_out_gestures"] for f in fold_results],
        "upper_transition": fold_results[0]["upper_transition"],
        "upper_emission": fold_results[0]["upper_emission"],
        "_sessions": per_session,
    }


def _table(r: dict) -> str:
    lines = [f"IMU gesture recognition: {r['users']} users x {r['sessions']} sessions "
             f"(train/val/test {r['split']['train']}/{r['split']['validation']}/{r['split']['test']} per user), seed {r['seed']}, "
             f"held out: {r['holdout']}; upper HMM evidence: {r['upper_evidence']} (held out by {r['evidence_from']}); feature frame: {r['feature_frame']}",
             f"{'gesture':<12}{'n':>5}{'LHMM %':>9}{'MHMM %':>9}"]
    for g, n, a, b in zip(r["gestures"], r["test_gestures"], r["lhmm_accuracy_per_gesture"], r["mhmm_accuracy_per_gesture"]):
        lines.append(f"{g:<12}{n:>5}{100 * a:>9.1f}{100 * b:>9.1f}")
    lines.append(f"{'mean':<12}{sum(r['test_gestures']):>5}{100 * r['lhmm_accuracy']:>9.1f}{100 * r['mhmm_accuracy']:>9.1f}")
    lines += [
        f"spotting frame accuracy   {100 * r['spotting_frame_accuracy']:.1f} %",
        f"missed / false alarms     {r['missed_gestures']} / {r['false_alarms']}",
        f"latency end->event        median {r['latency_ms_median']:.1f} ms, p90 {r['latency_ms_p90']:.1f} ms "
        f"(compute at the closing sample: median {r['compute_ms_median']:.2f} ms, one thread)",
        f"upper HMM calibration     tau {', '.join(f'{t:.3g}' for t in r['upper_temperature'])}, "
        f"eps {', '.join(f'{e:.3g}' for e in r['upper_mix'])} "
        f"(from {', '.join(map(str, r['held_out_gestures']))} held-out gestures)",
        f"streaming cost            {r['stream_us_per_sample']:.0f} us/sample; training {r['train_s']:.1f} s",
    ]
    if r.get("adaptation"):
        st = r["adaptation_settings"]
        lines.append(f"adapted to each new user (forgetting {st['forgetting']:g} per command; "
                     f"calibration: {st['calibration_repetitions']} repetitions per command)")
        lines.append(f"{'adaptation':<12}" + "".join(f"{g[:9]:>10}" for g in r["gestures"]) + f"{'mean':>8}{'missed':>8}{'f.a.':>6}")
        rows = [("none", {"lhmm_accuracy_per_gesture": r["lhmm_accuracy_per_gesture"],
                          "mhmm_accuracy_per_gesture": r["mhmm_accuracy_per_gesture"],
                          "lhmm_accuracy": r["lhmm_accuracy"], "mhmm_accuracy": r["mhmm_accuracy"],
                          "missed_gestures": r["missed_gestures"], "false_alarms": r["false_alarms"]})]
        rows += list(r["adaptation"].items())
        for name, a in rows:
            for layer in ("lhmm", "mhmm"):
                lines.append(f"{name + ' ' + layer.upper():<12}"
                             + "".join(f"{100 * v:>10.1f}" for v in a[f"{layer}_accuracy_per_gesture"])
                             + f"{100 * a[f'{layer}_accuracy']:>8.1f}{a['missed_gestures']:>8}{a['false_alarms']:>6}")
        for name, a in r["adaptation"].items():
            lines.append(f"{name}: latency median {a['latency_ms_median']:.1f} ms, p90 {a['latency_ms_p90']:.1f} ms; "
                         f"compute at the closing sample median {a['compute_ms_median']:.2f} ms, "
                         f"p99 {a['compute_ms_p99']:.2f} ms")
    for name, a in [("plain stream", r)] + list((r.get("adaptation") or {}).items()):
        if "sample_compute_ms_p90" in a:
            lines.append(f"per-sample compute, {name}: median {a['sample_compute_ms_median']:.3f} ms, "
                         f"p90 {a['sample_compute_ms_p90']:.3f} ms, p99 {a['sample_compute_ms_p99']:.2f} ms, "
                         f"max {a['sample_compute_ms_max']:.1f} ms")
    return "\n".join(lines)


def _plots(r: dict, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gestures.imu.simulator import COMMANDS

    names = []
    for ps in r["_sessions"][:2]:
        s = ps["data"]
        t = s.timestamps
        truth = s.labels.astype(float)
        lower = np.full(len(t), -1.0)
        upper = np.full(len(t), -1.0)
        for e in ps["events"]:
            a, b = int(round(e.start * s.sample_rate_hz)), int(round(e.end * s.sample_rate_hz))
            lower[a:b] = COMMANDS.index(e.details["lower_command"])
            upper[a:b] = e.details["index"]
        fig, ax = plt.subplots(4, 1, figsize=(12, 8), sharex=True)
        ax[0].plot(t, s.samples[:, 3:], lw=0.6)
        ax[0].set_ylabel("gyro [rad/s]")
        ax[0].set_title(f"user {s.user}, session {s.session} (held out)")
        ax[1].plot(t, ps["frame_pred"], lw=0.6, label="network (hardlim)")
        ax[1].plot(t, (s.labels >= 0).astype(float) * 1.1, lw=0.6, label="truth (x1.1)")
        ax[1].set_ylabel("spotting")
        ax[1].legend(loc="upper right", fontsize=7)
        for k, (dec, name) in enumerate(((lower, "LHMM"), (upper, "MHMM"))):
            a = ax[2 + k]
            a.plot(t, truth, "k-", lw=1.0, label="truth")
            a.plot(t, dec, "r--", lw=1.0, label=name)
            a.set_yticks(range(-1, len(COMMANDS)), ["none", *COMMANDS], fontsize=7)
            a.set_ylabel(name)
            a.legend(loc="upper right", fontsize=7)
        ax[-1].set_xlabel("time [s]")
        fig.tight_layout()
        name = f"session_u{s.user}_s{s.session}.png"
        with atomic_output(out / name, suffix=".png") as tmp:
            fig.savefig(tmp, format="png", dpi=90)
        plt.close(fig)
        names.append(name)
    return names


def main(args) -> int:
    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    from sweeps import options

    options.check(args)
    wall = time.perf_counter()
    r = run(args.users, args.sessions, args.seed, log, args.holdout, args.evidence, args.frame, args.evidence_from,
            args.calibration, args.forgetting, **options.execution(args), listener=lambda on_unit: options.listener(args, "bench imu", None, on_unit))
    r["wall_s"] = time.perf_counter() - wall
    public = {k: v for k, v in r.items() if not k.startswith("_")}
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        pngs = _plots(r, args.out)
        report = ["# IMU gesture recognition benchmark", "", "```", _table(r), "```", "",
                  "Upper-HMM transitions (rows: previous command) and emissions (held-out confusion of the lower layer):", "",
                  "```", to_json({"transition": r["upper_transition"], "emission": r["upper_emission"]}), "```", ""]
        report += [f"![{p}]({p})" for p in pngs]
        atomic_write(args.out / "report.md", "\n".join(report) + "\n")
        write_json(args.out / "result.json", public)
        log(f"wrote {args.out}/report.md and {len(pngs)} plots")
    if args.json:
        print(to_json(public))
    else:
        print(_table(r))
        print(f"wall time {r['wall_s']:.1f} s")
    return 0
