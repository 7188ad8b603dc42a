"""Tag encoding of seed 000 eq. (7).

    e[k] = 1 + d_1[k] + sum_{m=2..x} (prod_{l=1..m-1} c_l) d_m[k]

with d_m[k] in 0..c_m - 1 the symbol of feature m and c_l the NUMBER of centres of feature l
(the text calls them "components of the centre values"; only the counts make the tags unique).
This is a mixed-radix number: every combination of symbols gets a unique tag in 1..prod(c).
hmmlearn counts symbols from 0, so the HMMs see ``e - 1``.
"""

from __future__ import annotations

import numpy as np


def tag_alphabet_size(counts) -> int:
    """Number of distinct tags, prod(c_l)."""
    return int(np.prod(np.asarray(counts, dtype=np.int64)))


def encode_tags(symbols, counts) -> np.ndarray:
    """Tags e[k] (1-based) of a (T, x) array of symbols d_m[k]."""
    d = np.asarray(symbols, dtype=np.int64)
    c = np.asarray(counts, dtype=np.int64)
    if d.ndim == 1:
        d = d[:, None]
    if d.shape[1] != len(c):
        raise ValueError(f"{d.shape[1]} symbol columns for {len(c)} cluster counts")
    if np.any(d < 0) or np.any(d >= c):
        raise ValueError("a symbol lies outside 0..c-1 of its feature")
    weights = np.concatenate([[1], np.cumprod(c[:-1])])
    return 1 + d @ weights


def decode_tags(tags, counts) -> np.ndarray:
    """Inverse of :func:`encode_tags`: symbols (T, x) of 1-based tags."""
    rem = np.asarray(tags, dtype=np.int64) - 1
    out = []
    for c in np.asarray(counts, dtype=np.int64):
        out.append(rem % c)
        rem = rem // c
    return np.stack(out, axis=-1)
