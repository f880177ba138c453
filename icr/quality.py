"""Force closure and the quality of frictionless grasps in the scaled wrench space.

A grasp of ``k`` frictionless contacts with primitive wrenches ``W`` is force closure when the
origin lies strictly inside ``CH(W)``; its quality ``Q`` is the distance from the origin to the
nearest facet of the hull, 0 when it is not force closure.

For seven contacts the hull in R^6 is a simplex, handled without qhull: with
``M = [[w_0 ... w_6], [1 ... 1]]`` (7x7, one column per contact) and ``B = M^-1``, row ``j`` of
``B`` gives the barycentric coordinate ``lambda_j(x) = g_j . x + h_j`` that vanishes on the facet
opposite vertex ``j``. The origin's coordinates are ``h = B[:, 6]``; Lemma 1 of the paper (the
centroid, whose coordinates are all 1/7, and the origin on the same side of every facet) is
``h > 0``, and the distance from the origin to facet ``j`` is ``h_j / |g_j|``. Replacing vertex
``i`` by a point with coordinates ``z`` is a rank-one update of ``B`` (Sherman-Morrison), which
is how Algorithms 1 and 2 score thousands of candidate grasps at once.

More than seven contacts use qhull (``scipy.spatial.ConvexHull``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .numerics import DEFAULT_TOLERANCES, Tolerances

_SIMPLEX_FACETS = np.array([[i for i in range(7) if i != j] for j in range(7)])
_SIMPLEX_FACETS.flags.writeable = False


@dataclass(frozen=True)
class HullFacets:
    """Facets of the convex hull of a grasp's wrenches.

    Attributes
    ----------
    normals : (f, 6) float
        Outward unit normals.
    distances : (f,) float
        Signed distance from the origin to each facet's hyperplane, positive when the origin is
        on the inner side (``normals[f] . x <= distances[f]`` inside; the quality is their minimum).
    vertices : (f, 6) int
        For each facet, the positions (0..k-1) in the grasp of the six wrenches spanning it.
    """

    normals: np.ndarray
    distances: np.ndarray
    vertices: np.ndarray

    @property
    def quality(self) -> float:
        """Distance from the origin to the nearest facet, 0 if the origin is not strictly inside."""
        q = float(self.distances.min())
        return q if q > 0 else 0.0

    def incident(self, position: int) -> np.ndarray:
        """Indices of the facets that contain the grasp's wrench number ``position``."""
        return np.flatnonzero(np.any(self.vertices == position, axis=1))


def simplex_inverse(wrenches, tolerances: Tolerances = DEFAULT_TOLERANCES):
    """Barycentric matrix ``B = M^-1`` of seven wrenches, or None if they span less than R^6.

    Parameters
    ----------
    wrenches : (7, 6) float

    Returns
    -------
    B : (7, 7) float or None
        ``B @ [x, 1]`` are the barycentric coordinates of ``x``.
    """
    m = np.vstack([np.asarray(wrenches, dtype=float).T, np.ones(7)])
    try:
        inv = np.linalg.inv(m)
    except np.linalg.LinAlgError:
        return None
    # Frobenius condition number, an upper bound of the 2-norm one
    if np.linalg.norm(m) * np.linalg.norm(inv) * tolerances.simplex_rank >= 1:
        return None
    return inv


def simplex_facets(inverse: np.ndarray) -> HullFacets:
    """Facets of a simplex from its barycentric matrix (facet ``j`` is opposite vertex ``j``)."""
    g = inverse[:, :6]
    h = inverse[:, 6]
    norms = np.linalg.norm(g, axis=1)
    return HullFacets(normals=-g / norms[:, None], distances=h / norms, vertices=_SIMPLEX_FACETS)


def hull_facets(wrenches, tolerances: Tolerances = DEFAULT_TOLERANCES) -> HullFacets | None:
    """Facets of ``CH(wrenches)``; None when the wrenches span less than R^6.

    Parameters
    ----------
    wrenches : (k, 6) float, k >= 7
    """
    w = np.asarray(wrenches, dtype=float)
    if len(w) == 7:
        inv = simplex_inverse(w, tolerances)
        return None if inv is None else simplex_facets(inv)
    try:
        hull = ConvexHull(w)
    except QhullError:
        return None
    eq = hull.equations  # a . x + b <= 0 inside, |a| = 1
    return HullFacets(normals=eq[:, :6], distances=-eq[:, 6], vertices=hull.simplices)


def grasp_quality(wrenches, tolerances: Tolerances = DEFAULT_TOLERANCES) -> float:
    """Quality ``Q`` of a frictionless grasp: distance from the origin to the nearest facet of the
    hull of its primitive wrenches, 0 when it is not force closure.

    Parameters
    ----------
    wrenches : (k, 6) float, k >= 7
        Scaled primitive wrenches (see :func:`icr.contact_wrenches`).
    """
    facets = hull_facets(wrenches, tolerances)
    return 0.0 if facets is None else facets.quality


def is_force_closure(wrenches, tolerances: Tolerances = DEFAULT_TOLERANCES) -> bool:
    """Whether the origin lies strictly inside the hull of the wrenches (Lemma 1)."""
    w = np.asarray(wrenches, dtype=float)
    if len(w) == 7:
        inv = simplex_inverse(w, tolerances)
        return inv is not None and bool(np.all(inv[:, 6] > tolerances.barycentric))
    return grasp_quality(w, tolerances) > 0


def _conditioned(new_h, g2, col2, cand2, replace, tolerances):
    """Whether the new simplices keep a Frobenius condition number below 1 / simplex_rank:
    ``|B'|_F^2`` is the sum of the new rows' ``|g'_j|^2 + h'_j^2``, and ``|M'|_F^2`` the old
    one with the replaced column's squared norm swapped for the candidate's."""
    inv2 = (g2 + new_h**2).sum(axis=-1)  # (c, r) or (c,)
    cand2 = cand2.reshape((-1,) + (1,) * (inv2.ndim - 1))
    m2 = col2.sum() - col2[replace] + cand2
    return inv2 * m2 * tolerances.simplex_rank**2 < 1


def replacement_scores(
    inverse, coords, replace, tolerances: Tolerances = DEFAULT_TOLERANCES, column_norms=None
):
    """Quality of the simplices obtained by replacing one vertex by each of many candidates.

    The new barycentric matrix is the rank-one update (Sherman-Morrison) ``row'_i = row_i / z_i``
    and ``row'_j = row_j - (z_j / z_i) row_i``, with ``z`` the candidate's coordinates, so each new
    facet distance ``h'_j / |g'_j|`` follows from the old rows and their Gram matrix.

    Parameters
    ----------
    inverse : (7, 7) float
        Barycentric matrix of the current simplex.
    coords : (c, 7) float
        Barycentric coordinates ``inverse @ [w, 1]`` of the candidate wrenches.
    replace : (r,) int
        Positions (0..6) of the vertices that each candidate may replace.
    column_norms : ((7,) float, (c,) float), optional
        Squared norms of ``[w, 1]`` of the current vertices and of the candidates; with them,
        new simplices whose condition number exceeds ``1 / simplex_rank`` score 0 (otherwise
        a run of moves can flatten the simplex).

    Returns
    -------
    quality : (c, r) float
        Quality of each new simplex; 0 where it is not force closure or is degenerate.
    """
    replace = np.atleast_1d(np.asarray(replace, dtype=int))
    h = inverse[:, 6]
    g = inverse[:, :6]
    gram = g @ g.T
    zi = coords[:, replace]  # (c, r)
    ok = zi > tolerances.replacement_pivot  # h'_i = h_i / z_i must be positive
    zi = np.where(ok, zi, 1.0)
    ratio = coords[:, None, :] / zi[:, :, None]  # (c, r, 7)
    new_h = h[None, None, :] - ratio * h[replace][None, :, None]
    g_ii = gram[replace, replace][None, :, None]
    g2 = gram.diagonal()[None, None, :] - 2 * ratio * gram[replace][None, :, :] + ratio**2 * g_ii
    cols = np.arange(len(replace))
    new_h[:, cols, replace] = h[replace][None, :] / zi
    g2[:, cols, replace] = gram[replace, replace][None, :] / zi**2
    ok &= np.all(new_h > tolerances.barycentric, axis=2)
    if column_norms is not None:
        ok &= _conditioned(new_h, g2, column_norms[0], column_norms[1], replace, tolerances)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.min(new_h / np.sqrt(np.maximum(g2, 0.0)), axis=2)
    return np.where(ok & np.isfinite(q), q, 0.0)


def simplex_qualities(wrenches, tolerances: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """Quality of many seven-contact grasps at once.

    Parameters
    ----------
    wrenches : (b, 7, 6) float

    Returns
    -------
    quality : (b,) float
        0 where a grasp is not force closure or its wrenches span less than R^6.
    """
    w = np.asarray(wrenches, dtype=float)
    m = np.concatenate([np.swapaxes(w, 1, 2), np.ones((len(w), 1, 7))], axis=1)
    try:
        inv = np.linalg.inv(m)
    except np.linalg.LinAlgError:  # an exactly singular one in the batch: go one by one
        inv = np.stack([_inverse_or_identity(x, tolerances) for x in m])
    cond = np.linalg.norm(m, axis=(1, 2)) * np.linalg.norm(inv, axis=(1, 2))
    ok = np.isfinite(cond) & (cond * tolerances.simplex_rank < 1)
    h = inv[:, :, 6]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = (h / np.linalg.norm(inv[:, :, :6], axis=2)).min(axis=1)
    ok &= np.all(h > tolerances.barycentric, axis=1)
    return np.where(ok, q, 0.0)


def _inverse_or_identity(m, tolerances):
    inv = simplex_inverse(m[:6].T, tolerances)
    return np.full((7, 7), np.inf) if inv is None else inv


def face_quality(facets: HullFacets, vertex_wrenches) -> float:
    """Quality guaranteed for any contact points on a grasp's faces (``coverage="face"``).

    By the zone argument of :mod:`icr.regions`, a grasp whose finger ``k`` touches anywhere on
    its face keeps quality at least ``min a_f . w`` over the face's vertex wrenches ``w`` and the
    facets ``f`` that contain finger ``k`` (the face's wrenches are the convex hull of its
    vertex wrenches). At most the centroid quality; negative when a face is too large for any
    guarantee.

    Parameters
    ----------
    facets : HullFacets
        Facets of the hull of the grasp's centroid wrenches.
    vertex_wrenches : (k, g, 6) float
        Wrenches spanning each grasp face's wrench set: its three vertices' with the face's
        normal (:meth:`icr.ContactSurface.generators`).
    """
    reach = np.asarray(vertex_wrenches) @ facets.normals.T  # (k, g, f)
    # a finger on no facet (interior to a hull of more than seven) constrains nothing
    terms = (reach[k][:, inc].min() for k in range(len(reach)) if (inc := facets.incident(k)).size)
    return float(min(terms, default=np.inf))


def face_replacement_scores(
    inverse,
    coords,
    vertex_excess,
    owner,
    cand_excess,
    replace,
    threshold=-np.inf,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    column_norms=None,
    min_quality=0.0,
):
    """Face quality of the simplices obtained by replacing one vertex by each of many candidates.

    With ``E_j(x) = h_j - lambda_j(x)``, the outward facet distance of a wrench ``x`` is
    ``a_j . x = E_j(x) / |g_j|``; after replacing vertex ``i`` by a candidate of coordinates
    ``z`` it is ``(E_j(x) - (z_j / z_i) E_i(x)) / |g'_j|`` (``E_i(x) / z_i / |g'_i|`` for
    ``j = i``), by the same rank-one update as :func:`replacement_scores`.

    Parameters
    ----------
    inverse : (7, 7) float
        Barycentric matrix of the current (centroid) simplex.
    coords : (c, 7) float
        Barycentric coordinates of the candidates' centroid wrenches.
    vertex_excess : (7, m) float
        ``E_j`` of the current grasp faces' vertex wrenches.
    owner : (m,) int
        Finger (0..6) of each of those vertices.
    cand_excess : (c, 7, g) float
        ``E_j`` of each candidate face's generators (three vertex wrenches on flat faces).
    replace : (r,) int
        Positions that each candidate may replace.
    threshold : float
        Moves whose cheap upper bound (the new centroid quality, and the candidate face's own
        terms) does not exceed this are not scored in full and get ``-inf``.
    column_norms : see :func:`replacement_scores`
    min_quality : float
        Moves that leave the centroid quality at or below this get ``-inf``: while the face
        quality is negative, flattening the simplex would raise it towards zero.

    Returns
    -------
    face_quality : (c, r) float
        ``-inf`` where the new simplex is not force closure, is degenerate, or was pre-screened.
    """
    replace = np.atleast_1d(np.asarray(replace, dtype=int))
    h = inverse[:, 6]
    g = inverse[:, :6]
    gram = g @ g.T
    out = np.full((len(coords), len(replace)), -np.inf)
    rows = np.arange(7)
    for col, i in enumerate(replace):
        zi = coords[:, i]
        ok = zi > tolerances.replacement_pivot
        zi = np.where(ok, zi, 1.0)
        r = coords / zi[:, None]  # (c, 7)
        r[:, i] = 0.0
        new_h = h[None, :] - r * h[i]
        new_h[:, i] = h[i] / zi
        ok &= np.all(new_h > tolerances.barycentric, axis=1)
        g2 = gram.diagonal()[None, :] - 2 * r * gram[i][None, :] + r**2 * gram[i, i]
        g2[:, i] = gram[i, i] / zi**2
        inv_norm = 1.0 / np.sqrt(np.maximum(g2, 1e-300))  # (c, 7)
        # cheap bound: the new centroid quality and the candidate face's own vertex terms
        numc = cand_excess - r[:, :, None] * cand_excess[:, i, None, :]  # (c, 7, 3)
        numc[:, i, :] = np.inf  # the new face is finger i: facet i does not contain it
        numc *= inv_norm[:, :, None]
        centroid_q = (new_h * inv_norm).min(axis=1)
        ok &= centroid_q > min_quality
        if column_norms is not None:
            ok &= _conditioned(new_h, g2, column_norms[0], column_norms[1], i, tolerances)
        bound = np.minimum(numc.reshape(len(numc), -1).min(axis=1), centroid_q)
        live = np.flatnonzero(ok & (bound > threshold))
        if live.size == 0:
            continue
        keep = owner != i
        ev = vertex_excess[:, keep]  # (7, m')
        rl = r[live]
        num = ev[None, :, :] - rl[:, :, None] * ev[i][None, None, :]  # (l, 7, m')
        num[:, i, :] = ev[i][None, :] / zi[live, None]
        num[:, rows[:, None] == owner[keep][None, :]] = np.inf  # facet j lacks finger j
        num *= inv_norm[live, :, None]
        worst = np.minimum(num.reshape(len(num), -1).min(axis=1), bound[live])
        out[live, col] = np.where(np.isfinite(worst), worst, -np.inf)
    return out
