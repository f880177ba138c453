"""Grasps made of one face per region: enumeration, seeded samples and their qualities."""

from __future__ import annotations

import math

import numpy as np

from .grasp import as_rng
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .quality import grasp_quality, simplex_qualities
from .surface import ContactSurface

_BLOCK = 50_000  # grasps scored per batch


def region_grasps(regions, *, limit: int = 1_000_000, rng=0) -> np.ndarray:
    """Face indices of grasps with one face per region.

    All of them when there are at most ``limit``; otherwise ``limit`` drawn uniformly (with
    replacement) with the given seed.

    Parameters
    ----------
    regions : sequence of sequences of int
        Face indices of each region.
    limit : int
        Most grasps returned.
    rng : numpy.random.Generator, int or None

    Returns
    -------
    faces : (g, k) int
    """
    sizes = [len(r) for r in regions]
    arrays = [np.asarray(r, dtype=np.int64) for r in regions]
    total = math.prod(sizes)
    if total <= limit:
        idx = np.indices(sizes).reshape(len(sizes), -1)
    else:
        gen = as_rng(rng)
        idx = np.stack([gen.integers(0, s, size=limit) for s in sizes])
    return np.stack([arrays[i][idx[i]] for i in range(len(sizes))], axis=1)


def grasp_qualities(
    surface: ContactSurface, grasps, *, progress=None, tolerances: Tolerances = DEFAULT_TOLERANCES
) -> np.ndarray:
    """Quality of each grasp (rows of face indices), ``(g,) float``.

    Seven fingers are scored in batches of simplices; more with qhull, one by one.
    ``progress``, if given, is called with the number of grasps done after each batch.
    """
    grasps = np.asarray(grasps, dtype=np.int64)
    out = np.empty(len(grasps))
    if grasps.shape[1] == 7:
        for start in range(0, len(grasps), _BLOCK):
            block = grasps[start : start + _BLOCK]
            out[start : start + len(block)] = simplex_qualities(surface.wrenches[block], tolerances)
            if progress:
                progress(len(block))
    else:
        for k, g in enumerate(grasps):
            out[k] = grasp_quality(surface.wrenches[g], tolerances)
            if progress and (k + 1) % 1000 == 0:
                progress(1000)
        if progress:
            progress(len(grasps) % 1000)
    return out
