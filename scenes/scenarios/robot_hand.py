"""A robot hand shows a held-out user's Leap signs: postures with its fingers, gestures with its wrist.

A simulated user (seed 002's Leap-like tracker) signs a session: the 16 postures in a seeded
order with 6 dynamic gestures among them, taking the hand out of the tracker's view between
signs.  The recognisers never saw this user: at start-up a multiclass SVM (postures) and an
N-dimensional DTW 1-NN (gestures) are trained on the other users of the population, as
``bench leap`` does.  The stream goes sample by sample, in step with the world clock, through
the streaming front end :class:`gestures.leap.streaming.SignSpotter`; each recognised sign is
written to the blackboard with its joint targets (:mod:`scenes.hand.robot_hand`, the one table
of postures and wrist turns) and the tree's :class:`behaviours.robot_hand.ShowSign` moves the
humanlike hand on its stand there at servo speed.

Judged: the signs shown against the signs made (accuracy; posture and gesture accuracy), the
mean latency from the end of a sign to the hand showing it, and success: the hand reached
every sign the recogniser reported before the next one came (``failure_reason`` names the
first it did not).  This module is the scenario as a library (:class:`RobotHandSigns`,
:func:`run`); the command is :mod:`therblig.commands.run_robot_hand`.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import py_trees

from scenes.runner import Episode, Scenario, run_scenario
from skills.errors import ConfigurationError

TICK_HZ = 30.0
TAIL_S = 1.5                # s of simulation after the last frame (the last gap, then the motion)
LEAP_USERS = 6              # simulated population: --user is held out, the others train
TRAIN_REPS = 3              # training repetitions of each posture and gesture per user
SESSION_GESTURES = 6        # dynamic gestures in a session (with all 16 postures)
POPULATION_SEED = 0
RESULT = "result.json"
CONTACT_SHEET = "contact_sheet.png"


@dataclass
class HandScene:
    world: Any
    hand: Any
    camera: Any
    board: Any
    keep_pictures: bool = False
    pictures: list = field(default_factory=list)   # (label shown, true label, rgb) per posture shown
    feed: Any = None


def check_request(user: int, seed: int) -> None:
    if user not in range(LEAP_USERS):
        raise ConfigurationError(f"--user must be one of {list(range(LEAP_USERS))} (the simulated population; "
                                 f"the others train the recognisers), got {user}")
    if seed < 0:
        raise ConfigurationError(f"--seed must be a non-negative integer, got {seed}")


def session_signs(user: int, seed: int) -> list[str]:
    """The signs of session ``seed``: the 16 postures in a seeded order, 6 gestures among them."""
    from gestures.leap.simulator import GESTURES, POSTURES

    rng = np.random.default_rng([POPULATION_SEED, user, seed, 23])
    signs = [str(s) for s in rng.permutation(POSTURES)]
    for g in rng.choice(GESTURES, SESSION_GESTURES, replace=False):
        signs.insert(int(rng.integers(1, len(signs) + 1)), str(g))
    return signs


class _SignFeed:
    """Pushes the stream through the front end; posts each sign with its targets to the blackboard."""

    def __init__(self, spotter, signing, board):
        self.spotter, self.signing, self.board = spotter, signing, board
        self.events: list = []
        self._next = 0
        self._flushed = False

    def feed_until(self, t: float) -> None:
        from scenes.hand.robot_hand import GESTURE_WRIST_DEG, posture_joints

        times, frames = self.signing.times, self.signing.frames
        new = []
        while self._next < len(times) and times[self._next] <= t:
            new += self.spotter.push(times[self._next], frames[self._next])
            self._next += 1
        if self._next == len(times) and not self._flushed and t >= times[-1] + self.spotter.gap_s:
            new += self.spotter.flush()    # the hand has left the view after the last sign
            self._flushed = True
        for e in new:
            self.events.append(e)
            kind = e.details["kind"]
            self.board.set("/robot_hand/sign", {
                "id": len(self.events), "label": str(e.label), "kind": kind,
                "joints": posture_joints(str(e.label)) if kind == "posture" else None,
                "wrist": np.radians(GESTURE_WRIST_DEG[str(e.label)]) if kind == "gesture" else np.zeros(3)})


class RobotHandSigns(Scenario):
    """One session of held-out ``user`` (``seed`` picks it) shown by the robot hand.

    ``signs`` replaces the seeded session (:func:`session_signs`) by signs of one's choice."""

    tick_period = 1.0 / TICK_HZ
    finish_on_completion = False

    def __init__(self, user: int, seed: int, keep_pictures: bool = False, train_reps: int = TRAIN_REPS,
                 signs: list[str] | None = None):
        check_request(user, seed)
        if train_reps < 1:
            raise ConfigurationError(f"train_reps must be at least 1, got {train_reps}")
        from gestures.leap import NDDTWRecogniser, SVMPostureRecogniser
        from gestures.leap.features import gesture_features, posture_features
        from gestures.leap.simulator import GESTURES, POSTURES, simulate_gesture, simulate_posture
        from gestures.leap.streaming import simulate_signing

        self.wall0 = time.perf_counter()
        self.user, self.seed, self.keep_pictures = user, seed, keep_pictures
        others = [u for u in range(LEAP_USERS) if u != user]
        P = [simulate_posture(s, u, r, POPULATION_SEED) for u in others for s in POSTURES for r in range(train_reps)]
        G = [simulate_gesture(g, u, r, POPULATION_SEED) for u in others for g in GESTURES for r in range(train_reps)]
        self.postures = SVMPostureRecogniser().fit([posture_features(r.frames) for r in P], [r.label for r in P])
        self.gestures = NDDTWRecogniser(window=0.2).fit([gesture_features(r.frames) for r in G], [r.label for r in G])
        self.model = (f"SVM postures + ND-DTW gestures trained at start-up on users {others} x {train_reps} "
                      "repetitions")
        signs = session_signs(user, seed) if signs is None else list(signs)
        if not signs:
            raise ConfigurationError("a session needs at least one sign")
        self.signing = simulate_signing(signs, user, seed, POPULATION_SEED)

    @contextmanager
    def build(self):
        from py_trees.common import Access

        from scenes.hand.robot_hand import RobotHand
        from scenes.sim.camera import PyBulletCamera, look_at
        from scenes.sim.world import World

        py_trees.blackboard.Blackboard.clear()
        board = py_trees.blackboard.Client(name="leap feed")
        board.register_key(key="/robot_hand/sign", access=Access.WRITE)
        world = World()
        try:
            hand = RobotHand(world.client)
            camera = PyBulletCamera(world, "front", 120, 160, 38.0,
                                    world_from_camera=look_at((-0.55, -0.12, 0.50), (0.0, 0.0, 0.43)))
            yield HandScene(world=world, hand=hand, camera=camera, board=board, keep_pictures=self.keep_pictures)
        finally:
            world.close()

    def bind(self, scene: HandScene) -> py_trees.trees.BehaviourTree:
        from behaviours.robot_hand import ShowSign
        from gestures.leap.streaming import SignSpotter

        tree = py_trees.trees.BehaviourTree(ShowSign(period=self.tick_period))
        tree.setup(hand=scene.hand, clock=lambda: scene.world.time)
        scene.feed = _SignFeed(SignSpotter(self.postures, self.gestures), self.signing, scene.board)
        if scene.keep_pictures:
            from py_trees.common import Access
            scene.shown_reader = py_trees.blackboard.Client(name="contact sheet")
            scene.shown_reader.register_key(key="/robot_hand/shown", access=Access.READ)
            scene.pictured = 0
        return tree

    def deadline(self, scene: HandScene) -> float:
        return float(self.signing.times[-1]) + TAIL_S

    def before_tick(self, scene: HandScene) -> None:
        scene.feed.feed_until(scene.world.time)
        if scene.keep_pictures and scene.shown_reader.exists("/robot_hand/shown"):
            shown = scene.shown_reader.get("/robot_hand/shown")
            for s in shown[scene.pictured:]:
                if s["kind"] == "posture":
                    truth = self._truth_of(scene.feed.events[s["id"] - 1])
                    scene.pictures.append((s["label"], truth[0] if truth else None, scene.camera.capture().rgb))
            scene.pictured = len(shown)

    def _truth_of(self, event):
        """The sign made whose frames the event covers (None for a spurious event)."""
        for sign in self.signing.truth:
            if event.start <= sign[3] and event.end >= sign[2]:
                return sign
        return None

    def judge(self, scene: HandScene, episode: Episode) -> dict:
        from py_trees.common import Access

        reader = py_trees.blackboard.Client(name="judge")
        for key in ("/robot_hand/shown", "/robot_hand/missed"):
            reader.register_key(key=key, access=Access.READ)
        shown = list(reader.get("/robot_hand/shown")) if reader.exists("/robot_hand/shown") else []
        missed = list(reader.get("/robot_hand/missed")) if reader.exists("/robot_hand/missed") else []
        events = scene.feed.events
        shown_by_id = {s["id"]: s for s in shown}
        truth = self.signing.truth
        correct = {"posture": 0, "gesture": 0}
        latencies = []
        matched = set()
        for i, e in enumerate(events, start=1):
            t = self._truth_of(e)
            if t is None or i not in shown_by_id:
                continue
            latencies.append(shown_by_id[i]["time"] - t[3])
            if t[0] not in matched and str(e.label) == t[0]:
                matched.add(t[0])
                correct[t[1]] += 1
        n = {k: sum(1 for s in truth if s[1] == k) for k in correct}
        not_reached = [e for i, e in enumerate(events, start=1) if i not in shown_by_id]
        failure = None
        if not events:
            failure = "the recognisers reported no sign"
        elif not_reached:
            e = not_reached[0]
            failure = (f"the hand did not reach {e.details['kind']} {str(e.label)!r} (recognised at "
                       f"t={e.end + e.latency:.2f} s) before the next sign or the end")
        end_time = self.deadline(scene)
        return {
            "user": self.user,
            "seed": self.seed,
            "model": self.model,
            "signs_true": [s[0] for s in truth],
            "signs_recognised": [str(e.label) for e in events],
            "postures_shown": [s["label"] for s in shown if s["kind"] == "posture"],
            "gestures_shown": [s["label"] for s in shown if s["kind"] == "gesture"],
            "signs_missed": [s["label"] for s in missed],
            "accuracy": (correct["posture"] + correct["gesture"]) / len(truth),
            "posture_accuracy": correct["posture"] / n["posture"] if n["posture"] else None,
            "gesture_accuracy": correct["gesture"] / n["gesture"] if n["gesture"] else None,
            "mean_latency_ms": round(1e3 * float(np.mean(latencies)), 1) if latencies else None,
            "mean_recognition_latency_ms": round(1e3 * float(np.mean([e.latency for e in events])), 1) if events else None,
            "success": failure is None,
            "failure_reason": failure,
            "sim_time_s": round(float(end_time), 3),
            "ticks": episode.ticks,
            "wall_time_s": round(time.perf_counter() - self.wall0, 3),
            "real_time_factor": round(float(end_time) / episode.tick_wall_s, 1) if episode.tick_wall_s > 0 else None,
        }

    def write_artefacts(self, scene: HandScene, result: dict, out: Path) -> list[str]:
        from common.files import write_json

        paths = []
        if scene.pictures:
            paths.append(str(_contact_sheet(scene.pictures, out / CONTACT_SHEET)))
        write_json(out / RESULT, result)
        return paths + [str(out / RESULT)]


def _contact_sheet(pictures, path: Path) -> Path:
    """One tile per posture shown: the hand, what it shows and what the user made."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from common.files import atomic_output

    cols = min(6, len(pictures))
    rows = -(-len(pictures) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(1.6 * cols, 2.2 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (shown, true, rgb) in zip(axes.ravel(), pictures):
        ax.imshow(rgb)
        ok = shown == true
        ax.set_title(f"{shown}" + ("" if ok else f" (made {true})"), fontsize=9, color="black" if ok else "red")
    fig.suptitle("robot hand: postures shown", fontsize=10)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return path


def run(user: int, seed: int, out=None, train_reps: int = TRAIN_REPS, signs: list[str] | None = None) -> dict:
    """Sign one session to the robot hand; the judged figures (JSON-ready).  With ``out``:
    run-log.jsonl, contact_sheet.png and result.json there."""
    scenario = RobotHandSigns(user, seed, keep_pictures=out is not None, train_reps=train_reps, signs=signs)
    return run_scenario(scenario, out).result
