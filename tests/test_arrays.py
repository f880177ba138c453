"""Array helpers against numpy's own answers."""

from __future__ import annotations

import numpy as np

from icr.arrays import distinct


def test_distinct_equals_numpys_unique():
    """The same values, order and dtype as ``np.unique`` (which it replaces in the hot paths),
    for repeated int64 keys, a 2-D array (flattened), floats, one value and none."""
    rng = np.random.default_rng(4)
    keys = rng.integers(0, 500, 20_000) * 10**9 + rng.integers(0, 3, 20_000)
    cases = [
        keys,
        keys.reshape(100, 200),
        rng.random(50).round(1),
        np.array([7]),
        np.array([], int),
    ]
    for values in cases:
        got, want = distinct(values), np.unique(values)
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
