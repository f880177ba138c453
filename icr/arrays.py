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


def cross(a, b) -> np.ndarray:
    """``np.cross(a, b)`` of ``(..., 3)`` arrays (broadcast), by components: the same values
    (each is ``x * y - z * w`` either way), 5.6 times faster on ``(300000, 6, 3)`` arrays, where
    ``np.cross`` moves the axis and copies (0.43 s of the YCB mug's fingertip surface)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out
