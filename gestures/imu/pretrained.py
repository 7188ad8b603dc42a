"""The recogniser shipped with the package, and how it was made.

``data/recognizer.npz`` was trained by :func:`build` on the simulated users 0, 1 and 2 of
population :data:`POPULATION_SEED`: sessions 0-4 for the spotting network and the lower HMMs,
sessions 5-6 (and out-of-fold sessions 0-4) for the upper HMM's observation model (the same split
as ``therblig bench imu``).
Scenarios stream other sessions (their indices start at :data:`FIRST_UNSEEN_SESSION`), so they
never show the recogniser data it was trained on.  Rebuild it with
``python -m gestures.imu.pretrained`` (one to two minutes: the lower HMMs are also fitted once per
cross-validation fold for the upper HMM's held-out evidence).
"""

from __future__ import annotations

import sys
from pathlib import Path

from gestures.errors import ModelFileError

PRETRAINED_PATH = Path(__file__).with_name("data") / "recognizer.npz"
POPULATION_SEED = 0
USERS = (0, 1, 2)
TRAIN_SESSIONS = range(0, 5)
VALIDATION_SESSIONS = range(5, 7)
FIRST_UNSEEN_SESSION = 1000


def train_default(verbose: bool = False):
    """Train the default recogniser (deterministic)."""
    import torch

    from gestures.imu.recognizer import train_recognizer
    from gestures.imu.simulator import simulate_session

    torch.set_num_threads(1)
    train = [simulate_session(u, s, POPULATION_SEED) for u in USERS for s in TRAIN_SESSIONS]
    val = [simulate_session(u, s, POPULATION_SEED) for u in USERS for s in VALIDATION_SESSIONS]
    return train_recognizer(train, val, verbose=verbose)


def build(path: Path = PRETRAINED_PATH) -> Path:
    from gestures.imu.persistence import save_recognizer

    return save_recognizer(train_default(verbose=True), path)


def load_pretrained():
    from gestures.imu.persistence import load_recognizer

    if not PRETRAINED_PATH.is_file():
        raise ModelFileError(f"the shipped recogniser {PRETRAINED_PATH} is missing; rebuild it with "
                             "`python -m gestures.imu.pretrained` or use --retrain")
    return load_recognizer(PRETRAINED_PATH)


if __name__ == "__main__":  # pragma: no cover
    print(build(Path(sys.argv[1]) if len(sys.argv) > 1 else PRETRAINED_PATH))
