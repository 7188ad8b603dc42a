"""Adapting the gesture spotter of seed 001 §2.1 to a new user (issue 18).

The spotting network was trained on other people.  A user who waves more weakly or more slowly
than they did gives frames whose network output hovers just under the hard limit of eq. (1):
the counters see runs of gesture frames too short to open a segment, or a segment cut into
fragments, and the gesture is missed; nothing downstream can give it back.  What differs is
mostly *how far* the user's motion lies from the trained decision boundary, so one number is
adapted: an offset ``δ`` added to the output unit's bias (``b2`` of eq. (1)), i.e. the network
says "gesture" when ``logit(output) + δ >= 0``.  The hidden layer, the features and the two
counters stay as trained.

``δ`` is maximum a posteriori under a logistic likelihood of labelled frames of this user and
a Gaussian prior ``δ ~ N(0, prior_sd²)`` (``prior_sd`` in logit units; against the thousands of
frames of a calibration recording the prior barely acts, so ``δ`` is in effect a maximum-likelihood
fit of the frames):

    δ* = argmin  Σ_i w_i [softplus(z_i + δ) - y_i (z_i + δ)] + δ² / (2 prior_sd²)

with ``z_i`` the trained network's logit of frame ``i`` and ``y_i`` its label (convex in ``δ``,
solved by Newton's method).  The labelled frames come from two places:

* **calibration** (prompted gestures: the frames of each prompted gesture are 1, the rest 0),
  weight 1, kept for the whole session of use;
* **online** (as the session goes, no ground truth): the frames of every segment the recogniser
  made a *confident* command of are 1, the frames of the rest before it (less a margin at both
  ends) are 0; every batch's weight is multiplied by ``λ = 1 - forgetting`` at each new
  confident command, so the user's recent motion counts most (the same forgetting rate as the rest of
  :mod:`gestures.imu.adaptation`).  A batch whose weight falls below
  :data:`MIN_BATCH_WEIGHT` is dropped.

The prompted calibration is what can find gestures the trained spotter misses: its labels are
true.  The online part cannot see a gesture it missed (it is labelled rest), so it only keeps
``δ`` where the user's recent recognised gestures put it; it is an option.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from gestures.errors import GestureError, TrainingDataError
from gestures.imu.spotting import GestureSpotter, _sigmoid

__all__ = ["SpotterAdaptation", "DEFAULT_PRIOR_SD", "MIN_BATCH_WEIGHT", "REST_MARGIN_S"]

#: sd of the Gaussian prior on the output-bias offset, in logit units.
DEFAULT_PRIOR_SD = 1.0
#: an online batch whose weight (λ to the power of its age in commands) falls below this is dropped.
MIN_BATCH_WEIGHT = 0.01
#: seconds of rest next to a segment that are not labelled rest online (the counters' lag, a
#: slow start of the next gesture).
REST_MARGIN_S = 0.3
_NEWTON_STEPS = 30


class SpotterAdaptation:
    """The output-bias offset ``δ`` of one user's (private) spotter; see the module docstring.

    ``spotter`` is changed in place (its ``b2_``): pass a copy, never a shared model.
    """

    def __init__(self, spotter: GestureSpotter, forgetting: float, prior_sd: float = DEFAULT_PRIOR_SD):
        if not hasattr(spotter, "w1_"):
            raise GestureError("the spotter to adapt is not fitted")
        f = float(forgetting)
        if not (np.isfinite(f) and 0.0 <= f <= 1.0):
            raise GestureError(f"forgetting must lie in [0, 1], got {forgetting}")
        if not (np.isfinite(prior_sd) and prior_sd > 0):
            raise GestureError(f"prior_sd must be > 0, got {prior_sd}")
        self.spotter = spotter
        self.forgetting = f
        self.prior_sd = float(prior_sd)
        self.trained_bias_ = float(spotter.b2_)
        self.offset_ = 0.0
        self._calibration: tuple[np.ndarray, np.ndarray] | None = None
        self._online: deque = deque()   # (z, y, weight) per taught command, oldest first

    def trained_logits(self, Y: np.ndarray) -> np.ndarray:
        """The trained network's output logit (before the offset) of spotting-feature rows ``Y``."""
        sp = self.spotter
        Z = (np.atleast_2d(np.asarray(Y, dtype=float)) - sp.mean_) / sp.scale_
        return _sigmoid(Z @ sp.w1_.T + sp.b1_) @ sp.w2_ + self.trained_bias_

    def calibrate(self, Y: np.ndarray, labels: np.ndarray) -> "SpotterAdaptation":
        """Prompted frames: spotting features ``Y`` (n, d) and labels (1 gesture, 0 rest)."""
        Y = np.asarray(Y, dtype=float)
        y = np.asarray(labels).astype(float).reshape(-1)
        if Y.ndim != 2 or len(Y) != len(y) or len(y) == 0:
            raise TrainingDataError(f"spotter calibration needs frames (n, d) and n labels, got {Y.shape} and {y.shape}")
        if not set(np.unique(y)) <= {0.0, 1.0} or y.min() == y.max():
            raise TrainingDataError("spotter calibration needs both gesture (1) and rest (0) frames, nothing else")
        self._calibration = (self.trained_logits(Y), y)
        self._refit()
        return self

    def observe(self, Y_gesture: np.ndarray, Y_rest: np.ndarray) -> None:
        """One confident command: its segment's frames (gesture) and the rest before it."""
        lam = 1.0 - self.forgetting
        self._online = deque((z, y, w * lam) for z, y, w in self._online if w * lam >= MIN_BATCH_WEIGHT)
        parts = [(np.asarray(Y_gesture, dtype=float), 1.0), (np.asarray(Y_rest, dtype=float), 0.0)]
        z = np.concatenate([self.trained_logits(Y) for Y, _ in parts if len(Y)] or [np.zeros(0)])
        y = np.concatenate([np.full(len(Y), lab) for Y, lab in parts if len(Y)] or [np.zeros(0)])
        if len(z):
            self._online.append((z, y, 1.0))
        self._refit()

    def _evidence(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zs, ys, ws = [], [], []
        if self._calibration is not None:
            zs.append(self._calibration[0]); ys.append(self._calibration[1])
            ws.append(np.ones(len(self._calibration[0])))
        for z, y, w in self._online:
            zs.append(z); ys.append(y); ws.append(np.full(len(z), w))
        if not zs:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        return np.concatenate(zs), np.concatenate(ys), np.concatenate(ws)

    def _refit(self) -> None:
        z, y, w = self._evidence()
        inv_var = 1.0 / self.prior_sd ** 2
        d = self.offset_
        for _ in range(_NEWTON_STEPS):
            p = _sigmoid(z + d)
            grad = float(np.sum(w * (p - y))) + d * inv_var
            hess = float(np.sum(w * p * (1.0 - p))) + inv_var
            step = grad / hess
            d -= float(np.clip(step, -1.0, 1.0))  # damped: the logistic's curvature vanishes far out
            if abs(step) < 1e-6:
                break
        self.offset_ = float(d)
        self.spotter.b2_ = self.trained_bias_ + self.offset_
        # the network's own bias too, so that a saved adapted model (its state dict) keeps the
        # offset; the spotter computes with ``b2_``, which stays the exact float
        with torch.no_grad():
            self.spotter.network_.output.bias.fill_(self.spotter.b2_)

    def info(self) -> dict:
        return {"spotter_offset": self.offset_, "online_batches": len(self._online),
                "calibration_frames": 0 if self._calibration is None else len(self._calibration[0])}
