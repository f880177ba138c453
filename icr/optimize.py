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

On a surface of fingertip centres an optimum with two fingertips overlapping (centres nearer
than twice the radius) is searched for again with moves that may neither make two overlap nor
bring them nearer than they already are (:mod:`icr.finger_spacing`).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np

from .errors import NoForceClosureError, ParameterError, check_range
from .finger_spacing import Spacing
from .grasp import Grasp, as_rng
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .quality import (
    face_quality,
    face_replacement_scores,
    hull_facets,
    replacement_scores,
    simplex_facets,
    simplex_inverse,
)
from .surface import ContactSurface

METHODS = ("first", "steepest")
COVERAGES = ("centroid", "face")
FACE_PHASE_FLOOR = 0.5
_FIRST_CHUNK = 32  # first block of candidates scored by the first-improvement rule
_FULL_CHUNK = 4096  # largest block scored at once (bounds memory)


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
        Centroid quality before the first and after each improvement (increasing).
    method : str
        ``"steepest"`` or ``"first"``.
    seconds : float
        Wall time.
    face_qualities : tuple of float
        With ``coverage="face"``, the face quality through the second phase (increasing).
    """

    grasp: Grasp
    iterations: int
    qualities: tuple[float, ...]
    method: str
    seconds: float
    face_qualities: tuple[float, ...] = ()


def _best_replacement_simplex(
    inv, facets, affine, norms2, faces_pos, method, rng, tolerances, allowed=None
):
    """(candidate position, vertex position) of the move chosen for the centroid quality;
    ``allowed(block, verts)``: which of those moves may be made (:func:`_scan`)."""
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

    col2 = norms2[faces_pos]

    def score(block):
        return replacement_scores(
            inv, (inv @ affine[:, block]).T, verts, tolerances, column_norms=(col2, norms2[block])
        )

    return _scan(beyond, score, verts, threshold, method, rng, allowed)


def _scan(pool, score, verts, threshold, method, rng, allowed=None):
    """Score candidate blocks; the first improving candidate in random order ("first") or the
    best of all ("steepest"). Returns (candidate position, vertex position) or None.
    ``allowed(block, verts)``: a ``(b, m) bool`` mask of the moves that may be made (fingertips
    kept apart, :class:`icr.finger_spacing.Spacing`); None: all."""
    if method == "first":
        pool = pool[rng.permutation(pool.size)]
    start, size = 0, _FIRST_CHUNK if method == "first" else _FULL_CHUNK
    best = (threshold, None)
    while start < pool.size:
        block = pool[start : start + size]
        scores = score(block)
        if allowed is not None:
            scores = np.where(allowed(block, verts), scores, -np.inf)
        best_vert = np.argmax(scores, axis=1)
        best_q = scores[np.arange(block.size), best_vert]
        good = np.flatnonzero(best_q > best[0])
        if good.size:
            k = good[0] if method == "first" else good[np.argmax(best_q[good])]
            best = (best_q[k], (int(block[k]), int(verts[best_vert[k]])))
            if method == "first":
                break
        start += size
        if method == "first":
            size = min(2 * size, _FULL_CHUNK)  # improving candidates are rare near the optimum
    return best[1]


def _face_state(inv, facets, surface, faces):
    """Face quality of the current grasp, and the excess E_j of its faces' vertex wrenches."""
    excess = inv[:, 6][:, None] - inv @ surface.generator_affine(faces)  # (7, 7 g)
    owner = np.repeat(np.arange(7), excess.shape[1] // 7)
    norms = np.linalg.norm(inv[:, :6], axis=1)
    dist = excess / norms[:, None]  # outward distances a_j . w_v
    dist[np.arange(7)[:, None] == owner[None, :]] = np.inf
    flat = int(np.argmin(dist))
    return float(dist.flat[flat]), excess, owner, flat // dist.shape[1]


def _best_face_replacement(
    inv, facets, surface, faces, norms2, faces_pos, floor, method, rng, tolerances, allowed=None
):
    """(candidate position, vertex position) of the move chosen for the face quality, keeping
    the centroid quality above ``floor``."""
    qf, excess, owner, jstar = _face_state(inv, facets, surface, faces)
    threshold = qf + tolerances.improvement * max(abs(qf), 1e-12)
    # the facet opposite i survives replacing i, with its terms over the other fingers' faces
    norms = np.linalg.norm(inv[:, :6], axis=1)
    kept = [(excess[i, owner != i] / norms[i]).min() for i in range(7)]
    verts = np.array([i for i in range(7) if i != jstar and kept[i] > threshold])
    if verts.size == 0:
        return None
    cand = surface.candidates
    pool = np.flatnonzero(~np.isin(cand, faces))
    affine = surface.candidate_affine
    col2 = norms2[faces_pos]

    def score(block):
        cexcess = inv[:, 6][:, None] - inv @ surface.generator_affine(cand[block])  # (7, g b)
        cexcess = cexcess.reshape(7, len(block), -1).transpose(1, 0, 2)
        coords = (inv @ affine[:, block]).T
        return face_replacement_scores(
            inv,
            coords,
            excess,
            owner,
            cexcess,
            verts,
            threshold,
            tolerances,
            column_norms=(col2, norms2[block]),
            min_quality=floor,
        )

    return _scan(pool, score, verts, threshold, method, rng, allowed)


def _optimize_simplex(
    surface, faces, method, rng, max_iterations, objective, tolerances, floor=0.0, spacing=None
):
    """Algorithm 2 on seven fingers for the centroid or the face quality ("objective");
    ``spacing``: fingertips kept apart (:mod:`icr.finger_spacing`)."""
    w_all = surface.wrenches
    cand = surface.candidates
    affine = surface.candidate_affine
    norms2 = (affine**2).sum(axis=0)
    position = np.full(surface.n_faces, -1)
    position[cand] = np.arange(len(cand))
    inv = simplex_inverse(w_all[faces], tolerances)
    facets = simplex_facets(inv)

    def value():
        if objective == "face":
            return _face_state(inv, facets, surface, faces)[0]
        return facets.quality

    qualities = [value()]
    for _ in range(max_iterations):
        allowed = None
        if spacing is not None:

            def allowed(block, verts, faces=faces):
                return spacing.allowed(cand[block], faces, verts)

        if objective == "face":
            move = _best_face_replacement(
                inv,
                facets,
                surface,
                faces,
                norms2,
                position[faces],
                floor,
                method,
                rng,
                tolerances,
                allowed,
            )
        else:
            move = _best_replacement_simplex(
                inv, facets, affine, norms2, position[faces], method, rng, tolerances, allowed
            )
        if move is None:
            break
        c, i = move
        trial = faces.copy()
        trial[i] = cand[c]
        new_inv = simplex_inverse(w_all[trial], tolerances)  # from scratch: no drift
        if new_inv is None:  # the move was scored conditioned; rounding said otherwise
            break
        faces, inv = trial, new_inv
        facets = simplex_facets(inv)
        qualities.append(value())
    return faces, qualities


def _hull_objective(facets, surface, faces, coverage):
    """(objective, limiting facet) for the qhull path: the nearest facet, or for face coverage
    the facet that attains the face quality."""
    if coverage == "centroid":
        j = int(np.argmin(facets.distances))
        return facets.distances[j], j
    reach = surface.estimate_generators(faces) @ facets.normals.T  # (k, g, f)
    best = (np.inf, 0)
    for k in range(len(faces)):
        inc = facets.incident(k)
        if inc.size == 0:  # interior finger: unconstrained
            continue
        vals = reach[k][:, inc].min(axis=0)
        j = int(np.argmin(vals))
        if vals[j] < best[0]:
            best = (float(vals[j]), int(inc[j]))
    return best


def _optimize_hull(
    surface, faces, method, rng, max_iterations, coverage, tolerances, floor=0.0, spacing=None
):
    """Algorithm 2 for more than seven fingers, with qhull for every candidate hull;
    ``spacing``: fingertips kept apart (:mod:`icr.finger_spacing`).

    A pre-screen skips candidate moves that cannot improve: for any unit ``u`` the new quality
    (and so the face quality, never larger) is at most the largest ``u . w`` over the new
    points, and with ``u`` the old facet normals that is cheap to evaluate for every move.
    """
    w_all = surface.wrenches
    cand = surface.candidates
    facets = hull_facets(w_all[faces], tolerances)
    value, jstar = _hull_objective(facets, surface, faces, coverage)
    qualities = [value]
    k = len(faces)
    for _ in range(max_iterations):
        threshold = value + tolerances.improvement * max(abs(value), 1e-12)
        reach = w_all[cand] @ facets.normals.T  # (c, f)
        if coverage == "centroid":  # the paper: candidates beyond the nearest facet
            beyond = reach[:, jstar] > facets.distances[jstar] + tolerances.barycentric
        else:
            beyond = np.ones(len(cand), dtype=bool)
        beyond[np.isin(cand, faces)] = False
        rows = np.flatnonzero(beyond)
        own = w_all[faces] @ facets.normals.T  # (k, f)
        pairs = []  # (candidate row, vertex position) that may improve
        for i in facets.vertices[jstar]:
            rest = own[np.arange(k) != i].max(axis=0)  # (f,) reach of the points that stay
            bound = np.maximum(reach[rows], rest[None, :]).min(axis=1)
            may = rows[bound > threshold]
            if spacing is not None and may.size:
                may = may[spacing.allowed(cand[may], faces, [i])[:, 0]]
            pairs.extend((r, int(i)) for r in may)
        if method == "first":
            pairs = [pairs[k] for k in rng.permutation(len(pairs))]
        best = (threshold, None, None, None)
        for r, i in pairs:
            trial = faces.copy()
            trial[i] = cand[r]
            f = hull_facets(w_all[trial], tolerances)
            if f is None or f.quality <= floor:
                continue
            v, j = _hull_objective(f, surface, trial, coverage)
            if v > best[0]:
                best = (v, trial, f, j)
                if method == "first":
                    break
        if best[1] is None:
            break
        value, faces, facets, jstar = best
        qualities.append(value)
    return faces, qualities


def optimize_grasp(
    surface: ContactSurface,
    grasp: Grasp,
    *,
    method: str = "first",
    coverage: str = "centroid",
    rng=None,
    max_iterations: int = 10000,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    spaced: bool = True,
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
    coverage : {"centroid", "face"}
        ``"centroid"`` maximises the quality of the face centroids (the paper). ``"face"`` then
        goes on to maximise the face quality, guaranteed wherever on its faces each finger
        touches (:func:`icr.quality.face_quality`), which is what regions with
        ``coverage="face"`` are built on; moves in that second phase keep the centroid quality
        above ``FACE_PHASE_FLOOR`` times the first phase's optimum (while the face quality is
        negative, a flatter simplex would raise it towards zero).
    rng : numpy.random.Generator, int or None
        Candidate order of the first-improvement rule.
    max_iterations : int
        Improvements allowed (the quality increases strictly, so it always ends).

    spaced : bool
        On a surface of fingertip centres, an optimum whose fingertips overlap is searched for
        again from the same start with moves that keep them apart
        (:class:`icr.finger_spacing.Spacing`): the optimum is a grasp a hand can place (unless
        the start's fingertips overlap and no move mends them), not two fingertips in one
        place. False: the paper's moves alone (the tolerance objective's further starts: its
        search moves from them, and its result's grasp is its regions' aim points, whose
        clearance ``tolerance.apart_m`` states).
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
    if coverage not in COVERAGES:
        raise ParameterError(f"coverage must be one of {COVERAGES}; got {coverage!r}")
    run = _optimize_simplex if len(faces) == 7 else _optimize_hull

    def phases(rng, spacing):
        found, qualities = run(
            surface, faces, method, rng, max_iterations, "centroid", tolerances, spacing=spacing
        )
        face_qualities = []
        if coverage == "face":
            floor = FACE_PHASE_FLOOR * qualities[-1]
            found, face_qualities = run(
                surface,
                found,
                method,
                rng,
                max_iterations,
                "face",
                tolerances,
                floor=floor,
                spacing=spacing,
            )
        return found, qualities, face_qualities

    # fingertips: the paper's moves where their optimum keeps the fingertips apart; where it
    # puts two of them in one place, the search again from the same start and random state
    # with moves that keep them apart (restricting every run would change the optimum where
    # no restriction was needed: on the YCB mug, 8 mm fingertips, seed 0, Q_r fell from
    # 0.0587 to 0.0534 and the tolerance objective's tolerance from 2.42 to 1.27 mm)
    spacing = Spacing.of(surface) if spaced else None
    again = copy.deepcopy(rng) if spacing is not None else None
    found, qualities, face_qualities = phases(rng, None)
    if spacing is not None and not spacing.spaced(found):
        found, qualities, face_qualities = phases(again, spacing)
    faces = found
    final = hull_facets(surface.wrenches[faces], tolerances)
    face_q = face_quality(final, surface.estimate_generators(faces)) if coverage == "face" else None
    return OptimizationResult(
        grasp=Grasp(faces=tuple(int(f) for f in faces), quality=final.quality, face_quality=face_q),
        iterations=len(qualities) - 1 + max(len(face_qualities) - 1, 0),
        qualities=tuple(float(q) for q in qualities),
        method=method,
        seconds=time.perf_counter() - t0,
        face_qualities=tuple(float(q) for q in face_qualities),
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
