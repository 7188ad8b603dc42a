"""Small data factories and recogniser factories of the seed-002/003 and modern recognisers.

Each entry is ``(name, make_recogniser, make_data)``: ``make_recogniser()`` returns a fresh,
unfitted recogniser with small settings; ``make_data()`` returns ``(X, y)``, a list of
``(T, D)`` sequences and string labels, small enough to fit in about a second.  The shared
contract suite (tests/test_recogniser_contract.py) can add these entries to its list.
"""

from __future__ import annotations

import importlib.util
from functools import lru_cache

import numpy as np

HAVE_AEON = importlib.util.find_spec("aeon") is not None


@lru_cache(maxsize=None)
def _waves():
    """Three classes of noisy 3-channel waves of varying length (any sensor)."""
    rng = np.random.default_rng(0)
    X, y = [], []
    for label, freq in (("slow", 1.0), ("mid", 2.0), ("fast", 3.5)):
        for _ in range(6):
            T = int(rng.integers(28, 40))
            t = np.linspace(0, 1, T)
            x = np.stack([np.sin(2 * np.pi * freq * t + rng.normal(0, 0.2)),
                          np.cos(2 * np.pi * freq * t), t * freq], axis=1)
            X.append(x + rng.normal(0, 0.1, x.shape))
            y.append(label)
    return X, y


def wave_data():
    X, y = _waves()
    return [x.copy() for x in X], list(y)


@lru_cache(maxsize=None)
def _skeleton():
    from gestures.skeleton.simulator import simulate_gesture

    recs = [simulate_gesture(c, u, r, seed=5) for u in range(2) for c in ("turn_left", "turn_right", "salute")
            for r in range(2)]
    return [r.frames for r in recs], [r.command for r in recs]


def skeleton_data():
    X, y = _skeleton()
    return [x.copy() for x in X], list(y)


@lru_cache(maxsize=None)
def _postures():
    from gestures.leap.features import posture_features
    from gestures.leap.simulator import simulate_posture

    recs = [simulate_posture(p, u, r, seed=5) for u in range(2) for p in ("1", "5", "fist") for r in range(3)]
    return [posture_features(r.frames) for r in recs], [r.label for r in recs]


def posture_data():
    X, y = _postures()
    return [x.copy() for x in X], list(y)


def _laban():
    from gestures.skeleton import LabanHMMRecogniser
    return LabanHMMRecogniser(n_states=4, n_iter=5)


def _hmm():
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    return DiscreteHMMRecogniser(n_states=4, n_symbols=6, n_iter=5)


def _ergodic_hmm():
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    return DiscreteHMMRecogniser(n_states=3, n_symbols=6, topology="ergodic", resample_to=None, n_iter=5)


def _dtw():
    from gestures.leap import NDDTWRecogniser
    return NDDTWRecogniser(window=0.2)


def _dtw_medoid():
    from gestures.leap import NDDTWRecogniser
    return NDDTWRecogniser(templates="medoid")


def _svm():
    from gestures.leap import SVMPostureRecogniser
    return SVMPostureRecogniser()


def _knn():
    from gestures.leap import KNNPostureRecogniser
    return KNNPostureRecogniser(n_neighbors=3)


def _anbc():
    from gestures.leap import ANBCRecogniser
    return ANBCRecogniser()


def _minirocket():
    from gestures.modern import MiniRocketRecogniser
    return MiniRocketRecogniser(n_kernels=840, cv=2)   # the default "auto" policy, 2 folds to stay cheap


ENTRIES = [
    ("laban-hmm", _laban, skeleton_data),
    ("discrete-hmm", _hmm, wave_data),
    ("discrete-hmm-ergodic", _ergodic_hmm, wave_data),
    ("nd-dtw", _dtw, wave_data),
    ("nd-dtw-medoid", _dtw_medoid, wave_data),
    ("svm-posture", _svm, posture_data),
    ("knn-posture", _knn, posture_data),
    ("anbc", _anbc, posture_data),
]
if HAVE_AEON:
    ENTRIES.append(("minirocket", _minirocket, wave_data))
