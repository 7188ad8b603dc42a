"""The recogniser shipped with the package, and how it was made.

``data/recogniser.npz`` was trained by :func:`train_default` on the simulated users 0, 1 and 2
of population :data:`POPULATION_SEED`: sessions 0-4 for the spotting network and the lower HMMs,
sessions 5-6 (and out-of-fold sessions 0-4) for the upper HMM's observation model (the same split
as ``therblig bench imu``).  Scenarios stream other sessions (their indices start at
:data:`FIRST_UNSEEN_SESSION`), so they never show the recogniser data it was trained on.
Rebuild it with ``therblig models rebuild --only imu`` (one to two minutes: the lower HMMs are
also fitted once per cross-validation fold for the upper HMM's held-out evidence).
"""

from __future__ import annotations

from pathlib import Path

from gestures.errors import ImuModelFileError

PRETRAINED_PATH = Path(__file__).with_name("data") / "recogniser.npz"
POPULATION_SEED = 0
USERS = (0, 1, 2)
TRAIN_SESSIONS = range(0, 5)
VALIDATION_SESSIONS = range(5, 7)
FIRST_UNSEEN_SESSION = 1000


def train_default(verbose: bool = False):
    """Train the default recogniser (deterministic)."""
    import torch

    from gestures.imu.recogniser import train_recogniser
    from gestures.imu.simulator import simulate_session

    torch.set_num_threads(1)
    train = [simulate_session(u, s, POPULATION_SEED) for u in USERS for s in TRAIN_SESSIONS]
    val = [simulate_session(u, s, POPULATION_SEED) for u in USERS for s in VALIDATION_SESSIONS]
    return train_recogniser(train, val, verbose=verbose)


def build(path: Path = PRETRAINED_PATH, verbose: bool = True) -> Path:
    """Train the default recogniser and save it at ``path``."""
    from gestures.imu.persistence import save_recogniser

    return save_recogniser(train_default(verbose=verbose), path)


def load_pretrained():
    from gestures.imu.persistence import load_recogniser

    if not PRETRAINED_PATH.is_file():
        raise ImuModelFileError(f"the shipped recogniser {PRETRAINED_PATH} is missing; rebuild it with "
                                "`therblig models rebuild --only imu` or use --retrain")
    return load_recogniser(PRETRAINED_PATH)
