"""Array helpers the hot paths share."""

from __future__ import annotations

import numpy as np


def distinct(values) -> np.ndarray:
    """The sorted distinct values of an array, flattened: ``np.unique(values)``, by one sort.

    numpy 2.4's ``np.unique`` without ``return_*`` flags hashes the values before sorting the
    distinct ones: 3.4 s on 3 million int64 keys where sorting takes 0.1 s, and the contact sets
    of every split of faces ask for millions (2.4 s of the YCB mug's 44 s tolerance objective).
    """
    v = np.sort(np.asarray(values).ravel())
    if v.size == 0:
        return v
    keep = np.empty(v.size, dtype=bool)
    keep[0] = True
    np.not_equal(v[1:], v[:-1], out=keep[1:])
    return v[keep]
