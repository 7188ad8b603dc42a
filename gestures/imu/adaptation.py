"""Adapting a trained IMU recogniser to a new user (issue 18).

A recogniser trained on some people meets a person it has never seen.  Two things can be
learnt from that person without a full training set:

* **calibration** (optional, before use): a few prompted repetitions of each command.  First the
  K-means codebook is moved to the user (``codebook_relevance``, below); then the lower
  HMMs' emission rows are re-estimated by *maximum a posteriori* adaptation of discrete HMMs
  (Gauvain & Lee 1994): the state posteriors of each calibration gesture under its own
  command's HMM (forward-backward) give expected symbol counts ``E[i, k]``, and

      B'[i, k] = (r B[i, k] + E[i, k]) / (r + sum_k E[i, k])

  with ``r`` (``relevance``, in frames per state) how much the trained model weighs against the
  user's data.  A state the user's gestures hardly visit keeps its trained row; a state they
  fill is pulled to the user's own symbols.

  Why the codebook moves too: emission MAP alone hardly changes anything (stop 12 in
  docs/imu.md: a mean row change of 0.03-0.05 in L1 on the development populations), because
  the state posteriors it counts with are computed under the trained model, which assigns each
  frame to a state that already emits its symbol.  A new user's errors are in the symbols
  themselves: a forward wave of a user whose strap and wrist differ from the training users'
  falls into the codebook cells of *stop*, and no re-weighting of emissions separates two
  gestures that emit the same symbols.  So each centroid ``c_k`` (standardised units) is moved
  by MAP to the calibration gestures' frames ``z`` nearest to it,

      c'_k = (ρ c_k + Σ z) / (ρ + n_k),

  ``ρ`` (``codebook_relevance``, frames per centroid) playing the role ``r`` plays for the
  emissions; a centroid the user's gestures never come near stays where it was, so symbol
  ``k`` keeps its meaning and the trained HMMs stay valid.  The scaler, the transitions inside
  the gesture HMMs, the spotting network's weights and the soft-evidence calibration are kept;
  only the network's output bias moves (stop 13, :mod:`gestures.imu.spot_adaptation`: a MAP offset
  fitted to the calibration recording's frames, meant for a user who waves more weakly than
  the training users, whose gestures the trained spotter misses).

* **online adaptation** (as the session goes): every command the recogniser emits teaches
  (self-training on the user's *recognised* commands, no ground truth):

  - the upper layer's transitions: ``A' ∝ κ A + N`` with ``N[i, j]`` the user's recognised
    ``i → j`` transitions, each count multiplied by the forgetting factor ``λ`` at every new
    transition (``forgetting = 1 - λ``: the user's habits are remembered over about
    ``1 / forgetting`` commands; κ = ``context_strength`` pseudo-transitions per row keep the
    population's prior);
  - optionally the lower layer, with the same MAP rule, from each segment whose upper-layer
    posterior is at least ``min_posterior`` (a confident decision; a wrong label taught to the
    lower layer is what self-training must avoid).  Its expected counts decay with the same λ.

All of it happens on a private copy (:attr:`UserAdaptation.model_`): the shared trained model
is never changed, so one file serves every user.  Why a MAP rule and not a refit: with 3
repetitions per command (~1000 frames for 20 states) a Baum-Welch refit on the user alone
overfits, while MAP falls back on the trained rows wherever the user gave little evidence.
"""

from __future__ import annotations

import copy
import time
from collections import deque

import numpy as np
from hmmlearn.hmm import CategoricalHMM

from gestures.errors import GestureError, NotFittedError, TrainingDataError
from gestures.imu.preprocessing import FeatureExtractor
from gestures.imu.recogniser import ImuRecogniser
from gestures.imu.simulator import command_index
from gestures.imu.spot_adaptation import REST_MARGIN_S, SpotterAdaptation
from gestures.imu.spotting import SpotFeatures

__all__ = ["UserAdaptation", "AdaptiveStreamingRecogniser", "DEFAULT_FORGETTING", "DEFAULT_RELEVANCE",
           "DEFAULT_CODEBOOK_RELEVANCE"]

#: 1 - λ per recognised command: a user's habits are remembered over about 20 commands.
DEFAULT_FORGETTING = 0.05
#: MAP relevance factor of the lower HMMs' emissions, in frames per state.
DEFAULT_RELEVANCE = 30.0
#: MAP relevance factor of the K-means centroids, in frames per centroid (calibration moves the
#: codebook to the user; None keeps the trained codebook, the design before stop 12).
DEFAULT_CODEBOOK_RELEVANCE = 30.0


def _check_unit(value, what: str, closed_low: bool = True) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0.0 or v > 1.0 or (not closed_low and v == 0.0):
        raise GestureError(f"{what} must lie in {'[' if closed_low else '('}0, 1], got {value}")
    return v


class UserAdaptation:
    """One user's adapted copy of a trained :class:`ImuRecogniser`.

    ``forgetting`` (1 - λ): how fast the user's own statistics fade, per recognised command;
    ``context_strength`` (κ): the population's transition matrix as pseudo-transitions per row;
    ``relevance`` (r): frames per state the trained emissions weigh in the MAP rule;
    ``codebook_relevance`` (ρ): frames per centroid the trained codebook weighs when calibration
    moves it to the user (None: calibration keeps the codebook and adapts the emissions only);
    ``online_lower``: whether confident recognised commands also adapt the lower HMMs;
    ``min_posterior``: the upper-layer posterior a command needs to teach the lower layer (and,
    with ``online_spotting``, the spotter);
    ``adapt_spotter``: calibration also moves the spotting network's output bias to the user
    (:mod:`gestures.imu.spot_adaptation`; False: the trained spotter, the design before stop 13);
    ``online_spotting``: confident recognised commands keep adapting that bias, with the same
    forgetting rate;
    ``soft_context``: the transition counts are the filter's expected transitions
    ``ξ[i, j] = P(previous = i, current = j | evidence)`` rather than one count for the pair of
    decided commands (a near tie teaches both readings in proportion, not the one that won).
    """

    def __init__(self, model: ImuRecogniser, forgetting: float = DEFAULT_FORGETTING,
                 context_strength: float = 10.0, relevance: float = DEFAULT_RELEVANCE,
                 online_lower: bool = True, online_context: bool = True, min_posterior: float = 0.9,
                 codebook_relevance: float | None = DEFAULT_CODEBOOK_RELEVANCE, adapt_spotter: bool = True,
                 online_spotting: bool = False, soft_context: bool = False):
        if not isinstance(model, ImuRecogniser):
            raise GestureError(f"need a trained ImuRecogniser, got {type(model).__name__}")
        model._check_streamable()
        if model.upper_ is None:
            raise NotFittedError("the recogniser has no upper layer to adapt; train it on sessions")
        self.forgetting = _check_unit(forgetting, "forgetting")
        self.min_posterior = _check_unit(min_posterior, "min_posterior")
        if not (np.isfinite(context_strength) and context_strength > 0):
            raise GestureError(f"context_strength must be > 0, got {context_strength}")
        if not (np.isfinite(relevance) and relevance > 0):
            raise GestureError(f"relevance must be > 0, got {relevance}")
        if codebook_relevance is not None and not (np.isfinite(codebook_relevance) and codebook_relevance > 0):
            raise GestureError(f"codebook_relevance must be > 0 (or None: keep the codebook), got {codebook_relevance}")
        self.codebook_relevance = None if codebook_relevance is None else float(codebook_relevance)
        self.context_strength = float(context_strength)
        self.relevance = float(relevance)
        self.online_lower = bool(online_lower)
        self.online_context = bool(online_context)
        self.adapt_spotter = bool(adapt_spotter)
        self.online_spotting = bool(online_spotting)
        self.soft_context = bool(soft_context)
        self.model_ = copy.deepcopy(model)
        self.spotting_ = SpotterAdaptation(self.model_.spotter_, self.forgetting)
        lower, upper = self.model_.lower_, self.model_.upper_
        self.prior_transitions_ = upper.transmat_.copy()
        self.prior_emissions_ = lower.emissionprob_.copy()
        self.prior_centroids_ = lower.centroids_.copy()
        self.transition_counts_ = np.zeros_like(upper.transmat_)
        self.emission_counts_ = np.zeros_like(lower.emissionprob_)      # online, decaying
        self.calibration_counts_ = np.zeros_like(lower.emissionprob_)   # calibration, kept
        self.calibrated_gestures_ = 0
        self.taught_gestures_ = 0
        self.observed_commands_ = 0
        self._last_command: int | None = None

    # -- the lower layer ---------------------------------------------------------------------
    def _expected_counts(self, c: int, symbols: np.ndarray) -> np.ndarray:
        """(N, M) expected symbol counts per state of one gesture under HMM ``c`` (forward-backward)."""
        lower = self.model_.lower_
        hmm = CategoricalHMM(n_components=lower.n_states, n_features=lower.n_symbols)
        hmm.startprob_, hmm.transmat_, hmm.emissionprob_ = (lower.startprob_[c], lower.transmat_[c],
                                                             lower.emissionprob_[c])
        _, gamma = hmm.score_samples(np.asarray(symbols, dtype=int)[:, None])
        counts = np.zeros((lower.n_states, lower.n_symbols))
        np.add.at(counts.T, np.asarray(symbols, dtype=int), gamma)
        return counts

    def _refresh_emissions(self) -> None:
        lower = self.model_.lower_
        E = self.calibration_counts_ + self.emission_counts_
        r = self.relevance
        B = (r * self.prior_emissions_ + E) / (r + E.sum(axis=2, keepdims=True))
        B = np.maximum(B, lower.emission_floor)
        lower.emissionprob_ = B / B.sum(axis=2, keepdims=True)

    def _class_of(self, command: int) -> int:
        classes = self.model_.lower_.classes_.tolist()
        if command not in classes:
            raise GestureError(f"the lower layer has no HMM for command {command}")
        return classes.index(command)

    def _move_codebook(self, V: np.ndarray, frames: np.ndarray) -> None:
        """One MAP step of the K-means centroids towards the calibration gestures' ``frames``
        (indices into ``V``), each frame counted for the trained centroid nearest to it."""
        lower = self.model_.lower_
        lower.centroids_ = self.prior_centroids_.copy()
        if self.codebook_relevance is None or len(frames) == 0:
            return
        Z = (V[frames] - lower.mean_) / lower.scale_
        nearest = lower.symbols(V[frames])
        M = len(self.prior_centroids_)
        n = np.bincount(nearest, minlength=M).astype(float)
        total = np.zeros_like(self.prior_centroids_)
        np.add.at(total, nearest, Z)
        rho = self.codebook_relevance
        lower.centroids_ = (rho * self.prior_centroids_ + total) / (rho + n[:, None])

    def calibrate(self, samples, segments, iterations: int = 2) -> "UserAdaptation":
        """Adapt the codebook and the lower HMMs to prompted calibration gestures.

        ``samples`` is one continuous recording (n, 6) of the new user; ``segments`` the
        prompted gestures in it, each with ``start``, ``end`` (sample indices) and ``command``
        (index or name), e.g. :class:`~gestures.imu.simulator.GestureSegment`.  The features
        are computed over the whole recording (the filters and the gravity estimate settle as
        in use).  The codebook moves first (``codebook_relevance``), from the trained centroids
        again at every call; then ``iterations`` MAP re-estimations of the emissions (state
        posteriors under the adapted model), over the symbols of the moved codebook.
        """
        x = np.asarray(samples, dtype=float)
        if x.ndim != 2 or x.shape[1] != 6 or not np.all(np.isfinite(x)):
            raise TrainingDataError(f"calibration samples must be a finite (n, 6) array, got shape {x.shape}")
        segs = list(segments)
        if not segs:
            raise TrainingDataError("calibration needs at least one prompted gesture")
        parsed = []
        for s in segs:
            a, b = int(s.start), int(s.end)
            if not 0 <= a < b <= len(x):
                raise TrainingDataError(f"calibration gesture [{a}, {b}) lies outside the recording of {len(x)} samples")
            parsed.append((a, b, self._class_of(command_index(s.command))))
        if int(iterations) < 1:
            raise GestureError(f"iterations must be at least 1, got {iterations}")
        V = FeatureExtractor(self.model_.rate_hz, self.model_.frame).transform(x)
        if self.adapt_spotter:
            prompted = np.zeros(len(x))
            for a, b, _ in parsed:
                prompted[a:b] = 1.0
            if prompted.min() == 1.0:
                raise TrainingDataError(
                    "the calibration recording has no rest between its prompted gestures, so the spotter "
                    "cannot be adapted from it: record some rest between them, or use "
                    "UserAdaptation(adapt_spotter=False)")
            self.spotting_.calibrate(SpotFeatures(self.model_.rate_hz).transform(x), prompted)
        self._move_codebook(V, np.concatenate([np.arange(a, b) for a, b, _ in parsed]))
        symbols = self.model_.lower_.symbols(V)
        for _ in range(int(iterations)):
            counts = np.zeros_like(self.calibration_counts_)
            for a, b, c in parsed:
                counts[c] += self._expected_counts(c, symbols[a:b])
            self.calibration_counts_ = counts
            self._refresh_emissions()
        self.calibrated_gestures_ = len(parsed)
        return self

    # -- online ------------------------------------------------------------------------------
    def observe(self, command: int, posterior=None, symbols=None, previous_belief=None,
                spotting=None) -> None:
        """Learn from one recognised command (its upper-layer ``posterior`` and the segment's
        lower-layer ``symbols``); call in stream order.  A new session: :meth:`new_session`.

        ``previous_belief``: the filter's posterior before this command (for ``soft_context``);
        ``spotting``: (gesture frames, rest frames) of spotting features (for ``online_spotting``).
        """
        cmd = command_index(command)
        lam = 1.0 - self.forgetting
        if self.online_context and self._last_command is not None:
            self.transition_counts_ *= lam
            if self.soft_context and previous_belief is not None and posterior is not None:
                self.transition_counts_ += self._expected_transitions(previous_belief, posterior)
            else:
                self.transition_counts_[self._last_command, cmd] += 1.0
            A = self.context_strength * self.prior_transitions_ + self.transition_counts_
            upper = self.model_.upper_
            upper.transmat_ = A / A.sum(axis=1, keepdims=True)
        self._last_command = cmd
        self.observed_commands_ += 1
        confident = posterior is not None and float(np.max(posterior)) >= self.min_posterior
        if self.online_lower and confident and symbols is not None and len(symbols) > 0:
            self.emission_counts_ *= lam
            c = self._class_of(cmd)
            self.emission_counts_[c] += self._expected_counts(c, np.asarray(symbols, dtype=int))
            self._refresh_emissions()
            self.taught_gestures_ += 1
        if self.online_spotting and confident and spotting is not None:
            self.spotting_.observe(*spotting)

    def _expected_transitions(self, previous_belief, posterior) -> np.ndarray:
        """ξ[i, j] ∝ α_prev(i) A[i, j] b_j: the filter's joint posterior of the last two commands,
        from its belief before the step and after it (the posterior is b ⊙ (α_prev A), normalised)."""
        A = self.model_.upper_.transmat_
        a = np.asarray(previous_belief, dtype=float)
        post = np.asarray(posterior, dtype=float)
        predicted = a @ A
        xi = a[:, None] * A * (post / np.maximum(predicted, 1e-300))[None, :]
        return xi / xi.sum()

    def new_session(self) -> None:
        """A new session begins: no transition into its first command (the learnt state stays)."""
        self._last_command = None

    def stream(self) -> "AdaptiveStreamingRecogniser":
        """A streaming recogniser over the adapted model that keeps adapting it."""
        return AdaptiveStreamingRecogniser(self)

    def info(self) -> dict:
        return {"calibrated_gestures": self.calibrated_gestures_, "observed_commands": self.observed_commands_,
                "taught_gestures": self.taught_gestures_, "forgetting": self.forgetting,
                "codebook_relevance": self.codebook_relevance, **self.spotting_.info()}


#: seconds of spotting features an adaptive stream keeps for online spotting adaptation.
SPOT_HISTORY_S = 12.0
#: seconds after the stream's start, a reset or a gap whose frames are not labelled rest (the
#: spotting features start from zero state there; their longest window, 1.6 s, fills again).
SETTLE_S = 1.6


class _RecordingSpotFeatures(SpotFeatures):
    """Spotting features that also keep their last rows (the frames a command and its rest span)."""

    def __init__(self, rate_hz: float, keep: int):
        self.history = deque(maxlen=keep)
        super().__init__(rate_hz)

    def step(self, sample):
        y = super().step(sample)
        self.history.append(y)
        return y


def _streaming_base():
    from gestures.imu.streaming import StreamingRecogniser  # streaming imports recogniser; keep the module light
    return StreamingRecogniser


class AdaptiveStreamingRecogniser(_streaming_base()):
    """:class:`~gestures.imu.streaming.StreamingRecogniser` whose every command also feeds
    :meth:`UserAdaptation.observe`: a command is decided by the model as it was, then taught.

    **When the adaptation runs.**  The command event is handed out first; the adaptation from it
    (:meth:`UserAdaptation.observe`: the transitions, the lower HMMs' MAP step on the closed
    segment, the spotter's refit) runs at the start of the *next* :meth:`push` that passes the
    input checks (a refused sample changes nothing), before that sample's first step: before its symbol, frame label or window scores and
    before any later decision.  The model every decision sees is therefore exactly the one it
    saw when the adaptation ran inside the closing sample (the next sample was the first to use
    the adapted model either way): decisions are unchanged, only where the time is counted
    moves.  The adaptation's time is in that next sample's wall time (and in the ``compute_s``
    of an event it closed, though none can: a segment is at least ``min_length`` frames), not
    in the event's ``compute_s`` and ``latency``; ``last_adaptation_s`` holds the last one's
    time.  Work still owed when the stream ends or a new session begins is done by
    :meth:`flush` and :meth:`reset` (and by :meth:`complete_adaptation`, to look at the adapted
    model between samples); a gap in the stream does not drop it (it runs before the gap is
    seen).  Each command is learnt from exactly once.  The equivalence holds for one stream of a
    :class:`UserAdaptation` at a time, with nothing else changing it between samples: call
    :meth:`complete_adaptation` before :meth:`UserAdaptation.calibrate` or before pushing to a
    second stream of the same adaptation.  The frames to teach the spotter
    (``online_spotting``) are chosen when the command is decided (where the next rest begins
    depends on it); only their rows are gathered later.

    With ``online_spotting`` the spotter learns from labelled frames, so only frames whose label
    is known are used: a command's segment is gesture; rest is what lies between two taught
    segments, less :data:`REST_MARGIN_S` next to *any* segment the spotter opened (a fragment
    it dropped or a segment the stream rejected may be a gesture it half saw: neither label is
    known there), and never across a gap in the stream (the spotting features start again
    after one; frames from before it are not used as rest).  No frame of the first
    :data:`SETTLE_S` after the stream's start, a :meth:`reset` or a gap is used as *rest* (the
    features are still filling from zero state); a command's segment is gesture wherever it lies.
    """

    def __init__(self, adaptation: UserAdaptation):
        self.adaptation = adaptation
        self._owed = None                 # the adaptation from the last event, not yet run
        self.last_adaptation_s = 0.0      # wall time of the last adaptation run
        self.adaptations = 0              # adaptations run (one per event)
        super().__init__(adaptation.model_)
        if adaptation.online_spotting:
            self.spot = _RecordingSpotFeatures(self.rate_hz, int(round(SPOT_HISTORY_S * self.rate_hz)))
        # reset() (run by the base class's __init__) set _rest_from, the first frame the next rest
        # batch may start at, and _spans, the (start, end) frames of every segment the spotter closed

    def reset(self) -> None:
        """A new session: the adaptation owed from the last one's last command runs first
        (it belongs to that session), then the filter and the stream start again."""
        if hasattr(self, "adaptation"):
            self.complete_adaptation()
        super().reset()
        if hasattr(self, "adaptation"):
            self.adaptation.new_session()
        if hasattr(self.spot, "history"):
            self.spot.history.clear()     # frame indices start again at 0
        # the spotting features start from zero state at frame 0, as after a gap: settle first
        self._rest_from = int(round(SETTLE_S * self.rate_hz))
        self._spans = deque()

    def push(self, t, sample):
        if not self.adaptation.online_spotting:
            return super().push(t, sample)
        was_open, start, gaps = self.segmenter.in_gesture, self.segmenter.start, len(self.gaps)
        frame = self.frame
        events = super().push(t, sample)
        if len(self.gaps) > gaps:
            # the features restart at this sample: nothing before it is rest of the frames after
            # it, and an open segment was discarded (half a gesture, not rest)
            this_frame = self.spot.history[-1]     # computed after the reset: kept
            self.spot.history.clear()
            self.spot.history.append(this_frame)
            self._rest_from = frame + int(round(SETTLE_S * self.rate_hz))
            self._spans.clear()
        if was_open and not self.segmenter.in_gesture and start is not None:
            self._spans.append((start, frame + 1))
        oldest = frame - len(self.spot.history) + 1
        while self._spans and self._spans[0][1] < oldest:
            self._spans.popleft()
        return events

    @property
    def adaptation_owed(self) -> bool:
        """Whether the last event's adaptation is still to run (until the next sample)."""
        return self._owed is not None

    def complete_adaptation(self) -> None:
        """Run the adaptation owed from the last event now (nothing if none is owed)."""
        owed, self._owed = self._owed, None
        if owed is None:
            return
        t0 = time.perf_counter()
        command, posterior, symbols, belief, spotting = owed
        if spotting is not None:
            spotting = spotting()
        self.adaptation.observe(command, posterior, symbols, previous_belief=belief, spotting=spotting)
        self.last_adaptation_s = time.perf_counter() - t0
        self.adaptations += 1

    def _before_sample(self) -> None:
        self.complete_adaptation()    # inside this sample's wall time, before its first step

    def flush(self):
        events = super().flush()
        self.complete_adaptation()    # the stream ends: the last command is still learnt from
        return events

    def _decide(self, seg, t, t0):
        symbols = np.array(self._seg_sym[: seg.end - seg.start])
        belief = None if self.upper is None else self.upper.belief.copy()
        event = super()._decide(seg, t, t0)
        if event is None:  # rejected by the stream (too few strokes, too long, too unsure): nothing to learn
            return None
        spotting = self._spotting_selection(seg) if self.adaptation.online_spotting else None
        # owed to the next sample: the event is handed out with the model it was decided by
        self._owed = (event.details["index"], event.details["posterior"], symbols, belief, spotting)
        return event

    def _spotting_frames(self, seg):
        """(gesture, rest) spotting features of a taught segment: its frames, and those of the rest
        since the previous taught segment (or :data:`SETTLE_S` after the stream's start, a reset or
        the last gap), less
        :data:`REST_MARGIN_S` next to every segment the spotter closed."""
        return self._spotting_selection(seg)()

    def _spotting_selection(self, seg):
        """Choose the frames of :meth:`_spotting_frames` now (and move where the next rest begins);
        the returned function gathers their rows (later, with the adaptation)."""
        hist = list(self.spot.history)           # the rows themselves are not changed later
        last = self.frame
        first = last - len(hist) + 1             # frame index of hist[0]; this frame is hist[-1]
        margin = int(round(REST_MARGIN_S * self.rate_hz))

        def rows(frames):
            keep = [f - first for f in frames if first <= f <= last]
            return np.array([hist[i] for i in keep]) if keep else np.zeros((0, self.spot.n_features))

        rest_from = max(first, self._rest_from)
        rest = np.arange(rest_from, seg.start - margin)
        for a, b in self._spans:
            rest = rest[(rest < a - margin) | (rest >= b + margin)]
        self._rest_from = seg.end + margin
        gesture = range(seg.start, seg.end)
        return lambda: (rows(gesture), rows(rest))
