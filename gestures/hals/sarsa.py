"""Choice of the update weight p by SARSA (seed 000 eq. (12)) and the simpler policies.

States are the three CI groups of eq. (18), actions the weights p in {0.2, ..., 0.6} (eq. (17));
both are constructor arguments (``ci_groups``, ``weights``) so a protocol's S5 and S6 set them.

When is the reward observed?  Choosing p for a record of gesture g changes only lambda_g
(eq. (10)-(11)).  Its consequence is the CI the updated lambda_g earns the next time the
surgeon makes g; the next record of ANOTHER gesture is scored by a model this choice did not
touch, so rewarding with it (the literal "next recognition") credits p mostly with which
gesture happens to come next.  We therefore read r_{h+1} of eq. (12) per gesture: the reward of
the choice made for a record of g is the CI of the next confirmed record of g, and s_{h+1},
a_{h+1} are that record's CI group and the p chosen for it.  With ``per_gesture=False`` the
reward is the CI of the next confirmed record of any gesture (the literal reading).

    delta_h = alpha (r_{h+1} + gamma Q(s_{h+1}, a_{h+1}) - Q(s_h, a_h)),   Q(s_h, a_h) += delta_h

with a_{h+1} the action actually chosen (epsilon-greedy) in s_{h+1}: on-policy SARSA.  One
Q-table is shared by all gestures (the paper learns three p, one per CI group).
epsilon is 0.4 for the first 20 decisions and 0.2 afterwards (§3); ties between equal
Q-values are broken at random so the untrained table does not always pick p = 0.2.

What is rewarded (``reward``):

* ``"ci"`` (the paper's reading, default): r_{h+1} is the CI of the next record.
* ``"gain"``: r_{h+1} is how much the update raised that CI: the CI of the next record of g
  under the updated lambda_g minus its CI under lambda_g as it was before the update (the caller,
  :class:`gestures.hals.dynamic.OnlineRecogniser`, scores the record both ways and passes
  ``baseline``).  The CI of the next record varies from record to record (sd ~0.17 among
  well-detected records) far more than any choice of p moves it (~0.005); scoring the same
  record under both models removes that variation from the reward, so the Q-values compare the
  actions and not the records they happened to meet.  Needs ``per_gesture=True``.
"""

from __future__ import annotations

import numpy as np

from gestures.errors import GestureError
from gestures.hals.confidence import CI_GROUPS, ci_group

WEIGHTS = (0.2, 0.3, 0.4, 0.5, 0.6)
REWARDS = ("ci", "gain")


class NoUpdate:
    """Recognition only: the library is never changed."""

    name = "none"

    def choose(self, ci: float, gesture=None, baseline: float | None = None) -> float:
        return 0.0


class FixedWeight:
    """Update every well-detected record with the same weight (the paper's p = 0.5)."""

    name = "fixed"

    def __init__(self, p: float = 0.5):
        self.p = p

    def choose(self, ci: float, gesture=None, baseline: float | None = None) -> float:
        return self.p


class SarsaWeight:
    """Learn p per CI group by SARSA with an epsilon-greedy schedule."""

    name = "rl"

    def __init__(self, alpha: float = 0.3, gamma: float = 0.9, epsilon_start: float = 0.4,
                 epsilon_after: float = 0.2, switch_after: int = 20,
                 weights=WEIGHTS, per_gesture: bool = True, reward: str = "ci",
                 random_state: int | None = None, ci_groups=CI_GROUPS):
        if reward not in REWARDS:
            raise GestureError(f"reward must be one of {REWARDS}, got {reward!r}")
        if reward == "gain" and not per_gesture:
            raise GestureError("the 'gain' reward compares two models of one gesture: it needs per_gesture=True")
        self.reward = reward
        self.alpha = alpha
        self.gamma = gamma
        self.epsilon_start = epsilon_start
        self.epsilon_after = epsilon_after
        self.switch_after = switch_after
        self.weights = tuple(weights)
        self.per_gesture = per_gesture
        self.random_state = random_state
        self.ci_groups = tuple(tuple(g) for g in ci_groups)
        self.q_ = np.zeros((len(self.ci_groups), len(self.weights)))
        self.decisions_ = 0
        self.pending_ = {}            # gesture (or None) -> (state, action) awaiting its reward
        self.history_ = []            # (decision number, group, p) of every choice
        self._rng = np.random.default_rng(random_state)

    @property
    def epsilon(self) -> float:
        return self.epsilon_start if self.decisions_ < self.switch_after else self.epsilon_after

    def _act(self, state: int) -> int:
        if self._rng.random() < self.epsilon:
            return int(self._rng.integers(len(self.weights)))
        row = self.q_[state]
        best = np.flatnonzero(row == row.max())
        return int(best[0] if len(best) == 1 else self._rng.choice(best))

    def choose(self, ci: float, gesture=None, baseline: float | None = None) -> float:
        """Reward the pending choice of this record's gesture with ``ci`` (``"gain"``: with
        ``ci - baseline``, ``baseline`` the record's CI before that choice's update), then choose p."""
        key = gesture if self.per_gesture else None
        state = ci_group(ci, self.ci_groups)
        action = self._act(state)
        if key in self.pending_:
            s, a = self.pending_[key]
            r = ci if self.reward == "ci" else (ci - baseline if baseline is not None else None)
            if r is not None:
                self.q_[s, a] += self.alpha * (r + self.gamma * self.q_[state, action] - self.q_[s, a])
        self.pending_[key] = (state, action)
        self.decisions_ += 1
        p = self.weights[action]
        self.history_.append((self.decisions_, state, p))
        return p

    def greedy_weights(self) -> list[float]:
        """The p each CI group would take without exploration."""
        return [self.weights[int(np.argmax(row))] for row in self.q_]
