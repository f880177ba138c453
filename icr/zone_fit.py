"""Search zones fitted to the regions: zone facets chosen for the regions, not the grasp's hull.

Algorithm 3 bounds finger ``k``'s zone by the facets of the grasp's hull that contain ``w_k``
(:mod:`icr.regions`). Its argument does not need those facets; seven unit vectors that
positively span ``R^6`` serve as well:

**Theorem.** Let ``a_1 .. a_7`` be unit vectors of ``R^6`` of rank 6 with ``sum lam_f a_f = 0``
for some ``lam > 0``, and let the zone of finger ``k`` be
``Z_k = {x : a_f . x >= Q_r for every f != k}``. Every grasp with ``w_k`` in ``Z_k`` for each
``k`` has quality at least ``Q_r``.

*Proof.* For a unit ``u``, write ``u = sum c_f a_f`` (the ``a_f`` span ``R^6``). Adding
``t lam`` with ``t = -min_f c_f / lam_f`` leaves ``u`` unchanged, makes every coefficient
non-negative and that of some finger ``k`` zero: ``u = sum_{f != k} mu_f a_f``, ``mu >= 0``,
and ``sum mu_f >= |u| = 1`` (triangle inequality, ``|a_f| = 1``). So
``u . w_k = sum mu_f a_f . w_k >= Q_r sum mu_f >= Q_r``: the support function of the grasp's
hull is at least ``Q_r`` in every direction, so the hull holds the ball of radius ``Q_r``.

The paper's zones are the case where the ``a_f`` are the facet normals of the grasp's own hull
(facet ``f`` opposite finger ``f``). Freeing them lets a region grow where its zone was tight
while another finger's slack pays for it. The best normal for facet ``f``, given every other
region's contact wrenches, is the one whose least reach over them is largest: the direction of
the point of their convex hull nearest the origin, and that least reach is the distance. It is
a least-distance programme ``min |x|`` subject to ``G x >= 1`` (``a = x / |x|``, reach
``1 / |x|``), which Lawson and Hanson reduce to non-negative least squares
(:func:`scipy.optimize.nnls`).

:func:`widen_by_fitting` uses this to widen certified regions: discs about the aim points are
grown together while the normals fitted to them still reach ``Q_r``; the regions are then grown
again in the fitted zones with the whole-face test (every contact of every face), their aim points
measured, and the rounds repeat while the smallest tolerance grows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

from .positioning import AimPoints, aim_points
from .regions import zone_regions

_ROUNDS = 8  # fitting rounds, at most
_ROUND_GAIN = 0.01  # a round gains when it raises the smallest tolerance by this fraction,
_STALLS = 2  # ... and the rounds stop after this many that do not
_BISECTIONS = 6  # steps of the disc radius search in each round
_WORKING = 256  # points added at once to a least-distance programme's working set
_SPAN_MARGIN = 1e-9  # least positive weight (of unit sum) of a positively spanning set


@dataclass(frozen=True)
class ZoneFan:
    """Seven unit normals ``a_f`` (rows) of zone facets; finger ``k``'s zone is bounded by
    every row but ``k``.

    Attributes
    ----------
    normals : (7, 6) float
    reach : (7,) float
        Least reach of each normal over the wrenches it was fitted to.
    """

    normals: np.ndarray
    reach: np.ndarray

    def zones(self) -> list[np.ndarray]:
        """Zone normals of each finger, ``(6, 6)`` each: every facet normal but its own."""
        return [np.delete(self.normals, k, axis=0) for k in range(len(self.normals))]


def max_margin_normal(points, hint=None) -> tuple[np.ndarray, float] | None:
    """The unit ``a`` maximising ``min_i a . p_i`` over ``points (m, 6)``, and that minimum:
    the direction to the point of ``CH(points)`` nearest the origin, and its distance. None
    when the origin is in the hull (no direction reaches beyond 0).

    Solved as ``min |x|`` subject to ``P x >= 1`` by NNLS (Lawson and Hanson's LDP), first on
    the points least along ``hint`` (default: their mean direction), then with the points the
    solution leaves shortest, until it leaves none short: the answer is measured over every point,
    whatever the working set.
    """
    p = np.asarray(points, dtype=float)
    if len(p) == 0:
        raise ValueError("no points to separate from the origin")
    along = p @ (p.mean(axis=0) if hint is None else np.asarray(hint, dtype=float))
    inside = np.zeros(len(p), dtype=bool)
    inside[_least(along, _WORKING)] = True
    while True:
        x = _least_distance(p[inside])
        if x is None:
            return None
        reach = p @ x
        short = np.flatnonzero((reach < 1 - 1e-9) & ~inside)
        if short.size == 0:
            norm = float(np.linalg.norm(x))
            return x / norm, float(reach.min()) / norm
        inside[short[_least(reach[short], _WORKING)]] = True


def _least(values, k):
    """Indices of the ``k`` smallest ``values`` (all of them when fewer), in no order."""
    if len(values) <= k:
        return np.arange(len(values))
    return np.argpartition(values, k)[:k]


def _least_distance(p) -> np.ndarray | None:
    """``argmin |x|`` subject to ``p x >= 1``, or None when infeasible (Lawson-Hanson)."""
    e = np.vstack([p.T, np.ones(len(p))])  # (7, m)
    f = np.zeros(len(e))
    f[-1] = 1.0
    u, _ = nnls(e, f, maxiter=max(100, 20 * len(p)))
    r = e @ u - f
    if r[-1] > -1e-12:  # the residual is the whole of f: the origin is in the hull
        return None
    return -r[:-1] / r[-1]


def spanning_weight(normals) -> float:
    """The least weight of the positive dependency ``sum lam_f a_f = 0`` (``lam`` of unit sum)
    of seven vectors of rank 6, positive exactly when they positively span ``R^6``; ``-inf``
    when their rank is below 6."""
    a = np.asarray(normals, dtype=float)
    if a.shape != (7, 6):
        raise ValueError(f"a zone fan has seven normals of R^6; got shape {a.shape}")
    _, s, vt = np.linalg.svd(a.T)
    if s[-1] <= 1e-10 * s[0]:
        return -np.inf
    lam = vt[-1]
    lam = lam / lam.sum() if abs(lam.sum()) > 1e-15 else lam
    return float(lam.min())


def fit_fan(surface, regions, hint: ZoneFan | None = None) -> ZoneFan | None:
    """The max-margin zone normals of seven regions (face index lists): normal ``f`` fitted to
    the generators of every region but ``f`` (``hint``: a fan fitted to similar regions, whose
    normals start the working sets). None when some normal reaches no further than 0 or the
    seven do not positively span."""
    gens = [surface.generator_rows(np.asarray(r, dtype=np.int64))[0] for r in regions]
    normals, reach = [], []
    for f in range(len(gens)):
        fit = max_margin_normal(
            np.vstack([g for k, g in enumerate(gens) if k != f]),
            None if hint is None else hint.normals[f],
        )
        if fit is None:
            return None
        normals.append(fit[0])
        reach.append(fit[1])
    fan = ZoneFan(np.array(normals), np.array(reach))
    if spanning_weight(fan.normals) <= _SPAN_MARGIN:
        return None
    return fan


def _disc_radii(surface, seed: int, point, limit: float) -> np.ndarray:
    """For every face, the least radius ``t`` whose disc about ``point`` holds it: a disc is the
    faces reached from ``seed`` over edge neighbours through valid faces with a vertex within
    ``t`` of ``point``, so this is the least over paths from the seed of the largest such distance
    along the path (a bottleneck path); 0 for the seed, which every disc holds. ``inf`` beyond
    ``limit``.

    A minimum spanning tree (scipy) of the neighbour graph, each edge weighed by the larger
    distance of its two faces (the seed's taken as 0), holds a bottleneck path from the seed
    to every face; the largest weight along each tree path is found by pointer doubling. The
    radii are distances of the faces themselves, so exactly those a relaxation over the graph
    gives, in a fraction of its passes (one per ring of faces)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree

    corner = np.linalg.norm(np.asarray(surface.mesh.vertices) - np.asarray(point), axis=1)
    near = corner[np.asarray(surface.mesh.faces)].min(axis=1)
    sub = np.flatnonzero((near <= limit) & surface.valid)
    radius = np.full(surface.n_faces, np.inf)
    radius[seed] = 0.0  # a disc always holds its aim point's face
    if not (near[seed] <= limit and surface.valid[seed]):
        return radius
    root = int(np.searchsorted(sub, seed))
    floor = near[sub].copy()
    floor[root] = 0.0
    graph = surface.neighbours[sub][:, sub].tocoo()
    weight = np.maximum(floor[graph.row], floor[graph.col])
    # the tree ignores weights of zero: the least normal float leaves every distance as it is
    # (a subnormal would vanish where a library flushes them to zero)
    tree = minimum_spanning_tree(
        csr_matrix((weight + np.finfo(float).tiny, (graph.row, graph.col)), shape=graph.shape)
    )
    order, parent = breadth_first_order(tree, root, directed=False, return_predecessors=True)
    up = np.arange(len(sub))
    up[order[1:]] = parent[order[1:]]
    worst = np.zeros(len(sub))
    worst[order] = np.maximum(floor[order], floor[up[order]])  # the edge to the parent
    while True:  # the largest weight over 1, 2, 4, ... edges towards the seed
        further = up[up]
        if np.array_equal(further, up):
            break
        worst = np.maximum(worst, worst[up])
        up = further
    radius[sub[order]] = worst[order]  # faces the seed does not reach stay inf (the seed: 0)
    return radius


@dataclass(frozen=True)
class FittedRegions:
    """Regions in fitted zones (:func:`widen_by_fitting`)."""

    seeds: tuple[int, ...]
    regions: tuple[tuple[int, ...], ...]
    fan: ZoneFan
    aims: AimPoints


def widen_by_fitting(
    surface,
    aims: AimPoints,
    min_quality: float,
    *,
    rounds: int = _ROUNDS,
    within_faces: bool = False,
) -> FittedRegions | None:
    """Regions about ``aims`` (of regions already certified at ``min_quality``) widened in
    fitted zones; None when no fitted zone beats them.

    Each round: find by bisection the largest radius ``t`` such that the discs of radius ``t``
    about the aim points (faces with a vertex within ``t``, connected to the aim point's face)
    admit a positively spanning fan whose normals reach ``min_quality`` over every other disc;
    grow the regions from the aim points' faces in that fan's zones (whole faces) and measure
    them. A round is kept while it raises the smallest tolerance by more than 1 %.
    ``within_faces``: the regions' aim points are searched within faces too
    (:func:`icr.aim_points`), as ``aims`` must then have been.
    """
    start = aims.region_radius  # the discs' scale (their fingertips' clearance aside)
    if not np.isfinite(start) or start <= 0:
        return None
    best: FittedRegions | None = None
    current, hint, stalled = aims, None, 0
    for _ in range(int(rounds)):
        seeds = [int(f) for f in current.faces]
        lo, hi, fan = 0.5 * current.region_radius, 2.5 * current.region_radius, None
        radii = [_disc_radii(surface, s, p, hi) for s, p in zip(seeds, current.points, strict=True)]
        for _ in range(_BISECTIONS):
            t = 0.5 * (lo + hi)
            discs = [np.flatnonzero(r <= t) for r in radii]
            trial = fit_fan(surface, discs, hint=fan or hint)
            if trial is not None and trial.reach.min() >= min_quality:
                lo, fan = t, trial
            else:
                hi = t
        if fan is None:
            break
        hint = fan
        regions = zone_regions(surface, seeds, fan.zones(), min_quality)
        if regions is None:
            break
        measured = aim_points(surface, regions, within_faces=within_faces)
        floor = (best.aims if best is not None else aims).min_radius
        if measured.min_radius > floor:
            best = FittedRegions(tuple(seeds), tuple(regions), fan, measured)
        if not measured.min_radius > floor * (1 + _ROUND_GAIN):
            stalled += 1
            if stalled == _STALLS:
                break
        current = measured  # the next round starts from where this one's aim points went
    return best
