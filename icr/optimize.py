"""Algorithm 2 of the paper: improve a force-closure grasp to a locally optimal one.

At each step take ``F_Q``, the facet of the hull nearest the origin, and the candidates strictly
beyond its hyperplane (the open half-space without the origin); a candidate replacing one of the
six vertices of ``F_Q`` gives a new grasp, kept if it is force closure with a higher quality.
The search ends when no candidate improves the quality: a local optimum.

Two rules choose among improving candidates:

- ``"first"``: the paper's rule: candidates in random order, the first that improves wins (with
  the best of its six replacements).
- ``"steepest"``: the candidate and replacement that raise the quality most.

Seven fingers score every candidate exactly by a rank-one update of the simplex's barycentric
matrix (:func:`icr.quality.replacement_scores`); more fingers recompute hulls with qhull.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .errors import NoForceClosureError, ParameterError, check_range
from .grasp import Grasp, as_rng
from .quality import hull_facets, replacement_scores, simplex_facets, simplex_inverse
from .surface import ContactSurface
from .tolerances import DEFAULT_TOLERANCES, Tolerances

METHODS = ("first", "steepest")
_FIRST_CHUNK = 32  # first block of candidates scored by the first-improvement rule


@dataclass(frozen=True)
class OptimizationResult:
    """Outcome of Algorithm 2.

    Attributes
    ----------
    grasp : Grasp
        The locally optimal grasp.
    iterations : int
        Improvements made.
    qualities : tuple of float
        Quality before the first and after each improvement (increasing).
    method : str
        ``"steepest"`` or ``"first"``.
    seconds : float
        Wall time.
    """

    grasp: Grasp
    iterations: int
    qualities: tuple[float, ...]
    method: str
    seconds: float


def _best_replacement_simplex(inv, facets, affine, method, rng, tolerances):
    """(candidate position, vertex position) of the chosen move, or None."""
    jstar = int(np.argmin(facets.distances))
    q = facets.distances[jstar]
    threshold = q * (1 + tolerances.improvement)
    lam_j = inv[jstar] @ affine
    beyond = np.flatnonzero(lam_j < -tolerances.barycentric)
    if beyond.size == 0:
        return None
    # Replacing vertex i leaves the facet opposite i as it is, so the new quality is at most
    # that facet's distance: vertices whose opposite facet is no further than F_Q cannot help.
    verts = np.array([i for i in range(7) if i != jstar and facets.distances[i] > threshold])
    if verts.size == 0:
        return None
    if method == "first":
        beyond = beyond[rng.permutation(beyond.size)]
    start, size = 0, _FIRST_CHUNK if method == "first" else beyond.size
    while start < beyond.size:
        block = beyond[start : start + size]
        scores = replacement_scores(inv, (inv @ affine[:, block]).T, verts, tolerances)
        best_vert = np.argmax(scores, axis=1)
        best_q = scores[np.arange(block.size), best_vert]
        good = np.flatnonzero(best_q > threshold)
        if good.size:
            k = good[0] if method == "first" else good[np.argmax(best_q[good])]
            return block[k], int(verts[best_vert[k]])
        start += size
        size *= 2  # improving candidates are rare near the optimum: scan faster
    return None


def _optimize_simplex(surface, faces, method, rng, max_iterations, tolerances):
    w_all = surface.wrenches
    cand = surface.candidates
    affine = surface.candidate_affine  # (7, c)
    inv = simplex_inverse(w_all[faces], tolerances)
    facets = simplex_facets(inv)
    qualities = [facets.quality]
    for _ in range(max_iterations):
        move = _best_replacement_simplex(inv, facets, affine, method, rng, tolerances)
        if move is None:
            break
        c, i = move
        faces = faces.copy()
        faces[i] = cand[c]
        inv = simplex_inverse(w_all[faces], tolerances)  # from scratch: no drift
        facets = simplex_facets(inv)
        qualities.append(facets.quality)
    return faces, qualities


def _optimize_hull(surface, faces, method, rng, max_iterations, tolerances):
    """Algorithm 2 for more than seven fingers, with qhull for every candidate hull.

    A pre-screen skips candidate moves that cannot improve: for any unit ``u`` the new quality
    is at most the largest ``u . w`` over the new points (the ball of radius ``Q'`` lies in the
    new hull), and with ``u`` the old facet normals that is cheap to evaluate for every move.
    """
    w_all = surface.wrenches
    cand = surface.candidates
    facets = hull_facets(w_all[faces], tolerances)
    qualities = [facets.quality]
    k = len(faces)
    for _ in range(max_iterations):
        jstar = int(np.argmin(facets.distances))
        threshold = facets.distances[jstar] * (1 + tolerances.improvement)
        reach = w_all[cand] @ facets.normals.T  # (c, f)
        beyond = reach[:, jstar] > facets.distances[jstar] + tolerances.barycentric
        beyond[np.isin(cand, faces)] = False
        rows = np.flatnonzero(beyond)
        own = w_all[faces] @ facets.normals.T  # (k, f)
        pairs = []  # (candidate row, vertex position) that may improve
        for i in facets.vertices[jstar]:
            rest = own[np.arange(k) != i].max(axis=0)  # (f,) reach of the points that stay
            bound = np.maximum(reach[rows], rest[None, :]).min(axis=1)
            pairs.extend((r, int(i)) for r in rows[bound > threshold])
        if method == "first":
            pairs = [pairs[k] for k in rng.permutation(len(pairs))]
        best = (threshold, None, None)
        for r, i in pairs:
            trial = faces.copy()
            trial[i] = cand[r]
            f = hull_facets(w_all[trial], tolerances)
            if f is not None and f.quality > best[0]:
                best = (f.quality, trial, f)
                if method == "first":
                    break
        if best[1] is None:
            break
        _, faces, facets = best
        qualities.append(facets.quality)
    return faces, qualities


def optimize_grasp(
    surface: ContactSurface,
    grasp: Grasp,
    *,
    method: str = "first",
    rng=None,
    max_iterations: int = 10000,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> OptimizationResult:
    """Improve a force-closure grasp to a locally optimal one (Algorithm 2).

    Parameters
    ----------
    surface : ContactSurface
    grasp : Grasp
        A force-closure grasp, e.g. from :func:`icr.find_force_closure_grasp`.
    method : {"first", "steepest"}
        The paper's first improvement in random order (default: it reached the higher quality
        on the bundled models, see the benchmark), or steepest ascent.
    rng : numpy.random.Generator, int or None
        Candidate order of the first-improvement rule.
    max_iterations : int
        Improvements allowed (the quality increases strictly, so it always ends).
    tolerances : Tolerances

    Returns
    -------
    OptimizationResult

    Raises
    ------
    NoForceClosureError
        ``grasp`` is not force closure.
    ParameterError
        Unknown ``method``; face indices out of range, repeated or degenerate.
    """
    t0 = time.perf_counter()
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}; got {method!r}")
    check_range("max_iterations", max_iterations, low=1)
    faces = check_grasp_faces(surface, grasp.faces)
    rng = as_rng(rng)
    facets = hull_facets(surface.wrenches[faces], tolerances)
    if facets is None or facets.quality <= 0:
        raise NoForceClosureError(
            f"grasp {list(grasp.faces)} is not force closure; nothing to improve"
        )
    run = _optimize_simplex if len(faces) == 7 else _optimize_hull
    faces, qualities = run(surface, faces, method, rng, max_iterations, tolerances)
    return OptimizationResult(
        grasp=Grasp(faces=tuple(int(f) for f in faces), quality=float(qualities[-1])),
        iterations=len(qualities) - 1,
        qualities=tuple(float(q) for q in qualities),
        method=method,
        seconds=time.perf_counter() - t0,
    )


def check_grasp_faces(surface: ContactSurface, faces) -> np.ndarray:
    """Validate a grasp's face indices against a surface; returns them as an int array."""
    arr = np.asarray(faces)
    if arr.ndim != 1 or arr.size < 7 or not np.issubdtype(arr.dtype, np.integer):
        raise ParameterError(f"a grasp needs at least 7 integer face indices; got {list(faces)}")
    if arr.min() < 0 or arr.max() >= surface.n_faces:
        raise ParameterError(
            f"grasp face indices must be in [0, {surface.n_faces - 1}]; got {arr.tolist()}"
        )
    if len(np.unique(arr)) != arr.size:
        raise ParameterError(f"grasp faces must be distinct; got {arr.tolist()}")
    if not surface.valid[arr].all():
        raise ParameterError(f"grasp uses degenerate faces {arr[~surface.valid[arr]].tolist()}")
    return arr.astype(np.int64)
