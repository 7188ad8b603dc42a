"""Synthetic N-D gesture records for the HALS tests: any sensor stream, not only the glove."""

import numpy as np

CLASSES = ("lift", "wave", "pinch")
RELEVANCE = np.full(3, 0.3)


def record(rng, label, noise=0.05):
    n = int(rng.integers(50, 90))
    t = np.linspace(0, 1, n)
    t = t + rng.uniform(-0.1, 0.1) * np.sin(np.pi * t) / np.pi
    a = rng.uniform(0.8, 1.2)
    x = np.zeros((n, 3))
    if label == "lift":
        x[:, 0] = a * np.sin(np.pi * t) ** 2
    elif label == "wave":
        x[:, 1] = a * np.sin(2 * np.pi * t) * np.sin(np.pi * t)
    else:
        x[:, 2] = -a * np.sin(np.pi * t) ** 2
        x[:, 0] = 0.4 * a * np.sin(np.pi * t) ** 2
    return x + rng.normal(0, noise, size=x.shape)


def dataset(seed, per_class):
    rng = np.random.default_rng(seed)
    X, y = [], []
    for _ in range(per_class):
        for c in CLASSES:
            X.append(record(rng, c))
            y.append(c)
    return X, y
