"""A small recogniser trained once per test run (fixed seeds; a few seconds)."""

from __future__ import annotations

from functools import lru_cache

import torch

from gestures.imu.recogniser import train_recogniser
from gestures.imu.simulator import simulate_session

torch.set_num_threads(1)

POPULATION = 7  # a population of simulated users the benchmark does not use by default


@lru_cache(maxsize=None)
def session(user: int, index: int):
    return simulate_session(user, index, POPULATION)


@lru_cache(maxsize=None)
def small_model():
    from gestures.imu.lower_hmm import LowerHMMClassifier
    from gestures.imu.spotting import GestureSpotter

    train = [session(u, s) for u in range(2) for s in range(2)]
    val = [session(u, 2) for u in range(2)]
    return train_recogniser(train, val, spotter=GestureSpotter(epochs=250, max_restarts=1),
                            lower=LowerHMMClassifier(n_iter=10, n_restarts=2))
