"""Algorithm 1 of the paper: find one frictionless force-closure grasp.

Start from random distinct faces; while the grasp is not force closure, take the critical
hyperplanes (facets with the origin strictly on the far side from the centroid ``P``), the
replaceable points (those on every critical facet) and the candidates (points beyond the origin
w.r.t. hyperplanes through it parallel to the critical ones); pair each candidate with the closest
replaceable point and move to the first candidate, in random order, that brings the centroid
closer to the origin, else to the one that brings it closest. Grasps already visited are never
revisited. Effort is bounded: a restart after a dead end or after :data:`_STALL` replacements
that bring the centroid no 1 % nearer the origin, an error after ``max_iterations``.

A random start is seven distinct faces whose wrenches span R^6. Where random draws rarely give
one (a thin plate with fingertips: most usable faces are on its two flat sides, whose wrenches
span three dimensions), it is built one face at a time (:func:`_spanning_start`); where no
seven usable faces span R^6, the object has no force-closure grasp on them, and the error says so.

More than seven fingers: a seven-finger force-closure grasp plus random distinct faces is force
closure (the hull only grows), and Algorithm 2 then improves all of them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .errors import NearSymmetryError, NoForceClosureError, check_range
from .grasp import Grasp, as_rng, check_n_fingers
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .quality import grasp_quality, simplex_facets, simplex_inverse
from .surface import ContactSurface
from .symmetry import describe_direction

_START_ATTEMPTS = 100  # random draws before a start is built (at most 5 were needed on the 14
# bundled and shared meshes, with point contacts and with 8 mm fingertips, seeds 0-9)
_SPAN_POOL = 512  # faces in random order among which each next face of a built start is chosen
_SPAN_RESIDUAL = 1e-6  # ... spanning a new direction by at least this fraction of the spread
_STALL = 100  # replacements without a centroid 1 % nearer the origin before a restart (seeds
# 0-9 needed at most 30 replacements in all on the 14 bundled and shared meshes, and found the
# same grasps with it; the robosuite bottle with point contacts, seed 7, crept towards the
# origin for 5,000, 0.0322 away at the nearest, and gave up: with it, 121 and one restart)


@dataclass(frozen=True)
class SearchResult:
    """Outcome of Algorithm 1.

    Attributes
    ----------
    grasp : Grasp
        The first force-closure grasp found.
    iterations : int
        Steps taken: replacements, and fresh starts after a stall (0 when the random start
        was already force closure).
    distances : tuple of float
        Distance from the origin to the wrench centroid ``P`` at each visited grasp.
    restarts : int
        Fresh random starts after a dead end or a stall (:data:`_STALL`).
    seconds : float
        Wall time.
    """

    grasp: Grasp
    iterations: int
    distances: tuple[float, ...]
    restarts: int
    seconds: float


def check_admits_force_closure(surface: ContactSurface, tolerances: Tolerances) -> None:
    """Raise :class:`NoForceClosureError` if no grasp of the surface can be force closure."""
    report = surface.symmetry
    if not report.admits_force_closure(tolerances):
        raise NearSymmetryError(
            "the object admits no frictionless force-closure grasp: no contact wrench reaches "
            f"beyond {report.quality_bound:.1e} along "
            f"[{describe_direction(report.bound_direction)}]"
            " (a sphere or a body of revolution cannot be held by frictionless fingers, nor can"
            " an open surface whose normals all face one side)"
        )


_EXHAUSTIVE_FACES = 22  # C(22, 7) = 170,544 grasps: enumerated in well under a second


def _check_small_surface(surface, tolerances):
    """On a surface with few candidates, decide by enumeration whether any seven-face grasp is
    force closure, rather than searching until the iteration budget runs out."""
    from itertools import combinations

    from .quality import simplex_qualities

    cand = surface.candidates
    if len(cand) > _EXHAUSTIVE_FACES:
        return
    grasps = np.array(list(combinations(cand.tolist(), 7)))
    if not np.any(simplex_qualities(surface.wrenches[grasps], tolerances) > 0):
        raise NoForceClosureError(
            f"none of the {len(grasps)} seven-face grasps of this {len(cand)}-face mesh is force "
            "closure (checked exhaustively); give a finer mesh, or use face coverage (--coverage "
            "face), which refines large faces"
        )


def _random_start(rng, candidates, wrenches, tolerances):
    """Seven distinct faces whose wrenches span R^6, and their barycentric matrix: random
    draws, then a start built face by face (:func:`_spanning_start`)."""
    for _ in range(_START_ATTEMPTS):
        faces = rng.choice(candidates, size=7, replace=False)
        inv = simplex_inverse(wrenches[faces], tolerances)
        if inv is not None:
            return faces, inv
    return _spanning_start(rng, candidates, wrenches, tolerances)


def _spanning_start(rng, candidates, wrenches, tolerances):
    """Seven faces whose wrenches span R^6 (affinely), chosen one at a time: a random first
    face, then among :data:`_SPAN_POOL` further faces in random order (among all of them if
    none of those will do) the one whose wrench lies farthest from the affine span of those
    chosen; if those seven are too nearly flat for :func:`simplex_inverse`, each next face is
    the farthest of all. Raises :class:`NoForceClosureError` when the candidates' wrenches span
    less than R^6 (naming their rank), or only too thinly for any seven found so."""
    order = rng.permutation(np.asarray(candidates))
    w = wrenches[order]
    for pool in (_SPAN_POOL, len(order)):
        chosen = _spanning_rows(w, pool)
        if len(chosen) < 7:  # every candidate lies within the span of those chosen
            raise NoForceClosureError(
                f"the wrenches of the {len(order)} usable faces span only {len(chosen) - 1} of "
                "the 6 dimensions of force and torque, so no frictionless grasp of them is "
                "force closure"
            )
        inv = simplex_inverse(wrenches[order[chosen]], tolerances)
        if inv is not None:
            return order[chosen], inv
    raise NoForceClosureError(
        f"the wrenches of the {len(order)} usable faces span the 6 dimensions of force and "
        "torque too thinly: even seven chosen each farthest from the span of those before make "
        "a nearly flat simplex; give a finer mesh"
    )


def _spanning_rows(w, pool: int) -> list[int]:
    """Rows of ``w`` chosen greedily from the first: each next one the farthest from the affine
    span of those chosen among the first ``pool`` rows (among all rows if none of those lies
    farther than :data:`_SPAN_RESIDUAL` of the rows' spread), until seven or none is."""
    d = w - w[0]
    spread = float(np.linalg.norm(d, axis=1).max())
    chosen, basis = [0], np.zeros((0, w.shape[1]))
    while len(chosen) < 7:
        r = d - (d @ basis.T) @ basis
        size = np.linalg.norm(r, axis=1)
        k = int(np.argmax(size[:pool]))
        if not size[k] > _SPAN_RESIDUAL * spread:
            k = int(np.argmax(size))
        if not size[k] > _SPAN_RESIDUAL * spread:
            break
        chosen.append(k)
        basis = np.vstack([basis, r[k] / size[k]])
    return chosen


def _first_unvisited(faces, rpos, pool_faces, new_dist, pivot, dist, visited, order):
    """Best-first choice of Algorithm 1: the first candidate in ``order`` that brings the centroid
    closer, else the one that brings it closest, skipping visited grasps; None if all are."""

    def unvisited(ks):
        for k in ks:
            trial = faces.copy()
            trial[rpos[k]] = pool_faces[k]
            if frozenset(trial.tolist()) not in visited:
                return trial
        return None

    ok = order[pivot[order]]
    chosen = unvisited(ok[new_dist[ok] < dist])
    if chosen is None:
        ok = np.flatnonzero(pivot)
        chosen = unvisited(ok[np.argsort(new_dist[ok], kind="stable")])
    return chosen


def _search_simplex(surface, rng, max_iterations, tolerances):
    w_all = surface.wrenches
    cand = surface.candidates
    affine = surface.candidate_affine  # (7, c)
    position = np.full(surface.n_faces, -1)
    position[cand] = np.arange(len(cand))
    visited: set[frozenset] = set()
    faces, inv = _random_start(rng, cand, w_all, tolerances)
    visited.add(frozenset(faces.tolist()))
    distances, restarts = [], 0
    # the last centroid 1 % nearer the origin than the one before it (since the last start),
    # and the replacements since it
    nearest, since = np.inf, 0
    for it in range(max_iterations + 1):
        h = inv[:, 6]
        centroid = w_all[faces].mean(axis=0)
        dist = float(np.linalg.norm(centroid))
        distances.append(dist)
        if np.all(h > tolerances.barycentric):
            q = simplex_facets(inv).quality
            return faces, q, it, distances, restarts
        if it == max_iterations:
            break
        if dist < 0.99 * nearest:
            nearest, since = dist, 0
        elif since >= _STALL:  # wandering: start afresh
            restarts += 1
            faces, inv = _random_start(rng, cand, w_all, tolerances)
            visited.add(frozenset(faces.tolist()))
            nearest, since = np.inf, 0
            continue
        since += 1
        critical = h <= tolerances.barycentric
        replaceable = np.flatnonzero(~critical)
        lam = inv @ affine  # (7, c) barycentric coordinates of every candidate
        # beyond the origin w.r.t. the hyperplane through it parallel to each critical facet:
        # g_j . w < 0, i.e. lambda_j(w) < h_j
        beyond = np.all(lam[critical] < h[critical, None], axis=0)
        beyond[position[faces]] = False
        pool = np.flatnonzero(beyond)
        if pool.size == 0:  # no oriented candidate: any other face may serve
            pool = np.setdiff1d(np.arange(len(cand)), position[faces])
        cw = affine[:6, pool]  # (6, p)
        rw = w_all[faces[replaceable]]  # (r, 6)
        d2 = (rw**2).sum(axis=1)[:, None] - 2 * rw @ cw  # |c - r|^2 up to a per-column constant
        rpos = replaceable[np.argmin(d2, axis=0)]
        pivot = np.abs(lam[rpos, pool]) > tolerances.replacement_pivot
        step = (cw - w_all[faces[rpos]].T) / 7
        new_dist = np.sqrt(((centroid[:, None] + step) ** 2).sum(axis=0))
        chosen = _first_unvisited(
            faces, rpos, cand[pool], new_dist, pivot, dist, visited, rng.permutation(pool.size)
        )
        if chosen is not None:
            new_inv = simplex_inverse(w_all[chosen], tolerances)
        if chosen is None or new_inv is None:
            restarts += 1
            chosen, new_inv = _random_start(rng, cand, w_all, tolerances)
            nearest, since = np.inf, 0
        visited.add(frozenset(chosen.tolist()))
        faces, inv = chosen, new_inv
    raise NoForceClosureError(
        f"no force-closure grasp found in {max_iterations} iterations ({restarts} restarts); "
        "the object may admit none, or raise max_iterations"
    )


def find_force_closure_grasp(
    surface: ContactSurface,
    *,
    n_fingers: int = 7,
    rng=None,
    max_iterations: int = 5000,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> SearchResult:
    """Find a frictionless force-closure grasp (Algorithm 1).

    Parameters
    ----------
    surface : ContactSurface
        From :func:`icr.load_surface`.
    n_fingers : int
        Number of contacts, at least 7.
    rng : numpy.random.Generator, int or None
        Source of the random start and of the candidate order.
    max_iterations : int
        Steps (replacements, and fresh starts after a stall) allowed before giving up.
    tolerances : Tolerances

    Returns
    -------
    SearchResult

    Raises
    ------
    NoForceClosureError
        The object admits no frictionless force closure (e.g. a body of revolution), or none was
        found within ``max_iterations``.
    ParameterError
        ``n_fingers`` below 7 or above the number of usable faces; bad ``rng`` or
        ``max_iterations``.
    """
    t0 = time.perf_counter()
    n_fingers = check_n_fingers(n_fingers, len(surface.candidates))
    check_range("max_iterations", max_iterations, low=1)
    rng = as_rng(rng)
    check_admits_force_closure(surface, tolerances)
    _check_small_surface(surface, tolerances)
    faces, q, it, distances, restarts = _search_simplex(surface, rng, max_iterations, tolerances)
    if n_fingers > 7:
        others = np.setdiff1d(surface.candidates, faces)
        extra = rng.choice(others, size=n_fingers - 7, replace=False)
        faces = np.concatenate([faces, extra])
        q = grasp_quality(surface.wrenches[faces], tolerances)
    grasp = Grasp(faces=tuple(int(f) for f in faces), quality=float(q))
    return SearchResult(
        grasp=grasp,
        iterations=it,
        distances=tuple(distances),
        restarts=restarts,
        seconds=time.perf_counter() - t0,
    )
