"""Slow references written differently from the library, for the tests to compare against.

- :func:`quality_qhull`: the quality from qhull's facet equations.
- :func:`quality_exact`: the quality of seven wrenches by enumerating their six-point hyperplanes
  in exact rational arithmetic (``fractions.Fraction``); returns ``Q**2`` exactly.
- :func:`quality_bruteforce`: any number of wrenches, every six-point hyperplane that leaves all
  points on one side is a facet; floating point.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def quality_qhull(wrenches) -> float:
    try:
        hull = ConvexHull(np.asarray(wrenches, dtype=float))
    except QhullError:
        return 0.0
    d = -hull.equations[:, -1]  # unit normals: offset is minus the origin's distance
    return float(d.min()) if d.min() > 0 else 0.0


def _nullvector(rows):
    """A non-zero rational vector v with rows @ v = 0 (rows: list of lists of Fraction)."""
    m = [list(r) for r in rows]
    ncol = len(m[0])
    pivots, r = [], 0
    for c in range(ncol):
        p = next((i for i in range(r, len(m)) if m[i][c] != 0), None)
        if p is None:
            continue
        m[r], m[p] = m[p], m[r]
        piv = m[r][c]
        m[r] = [x / piv for x in m[r]]
        for i in range(len(m)):
            if i != r and m[i][c] != 0:
                f = m[i][c]
                m[i] = [a - f * b for a, b in zip(m[i], m[r], strict=True)]
        pivots.append(c)
        r += 1
    free = [c for c in range(ncol) if c not in pivots]
    if not free:
        return None
    v = [Fraction(0)] * ncol
    v[free[0]] = Fraction(1)
    for i, c in enumerate(pivots):
        v[c] = -m[i][free[0]]
    return v


def quality_exact(wrenches) -> Fraction:
    """``Q**2`` of seven rational wrenches, exactly; 0 if not force closure."""
    w = [[Fraction(x) for x in row] for row in wrenches]
    best = None
    for skip in range(7):
        pts = [w[k] for k in range(7) if k != skip]
        # hyperplane a . x = b through the six points: [p, -1] @ [a, b] = 0
        v = _nullvector([[*p, Fraction(-1)] for p in pts])
        if v is None:
            return Fraction(0)
        a, b = v[:6], v[6]
        other = sum(ai * xi for ai, xi in zip(a, w[skip], strict=True)) - b
        if other == 0:
            return Fraction(0)  # flat simplex
        # the origin (value -b) must be strictly on the side of the seventh point
        if (-b) * other <= 0:
            return Fraction(0)
        d2 = b * b / sum(ai * ai for ai in a)
        best = d2 if best is None else min(best, d2)
    return best


def quality_bruteforce(wrenches) -> float:
    w = np.asarray(wrenches, dtype=float)
    best = np.inf
    found = False
    for subset in itertools.combinations(range(len(w)), 6):
        p = w[list(subset)]
        a = np.linalg.svd(np.hstack([p, -np.ones((6, 1))]))[2][-1]
        normal, b = a[:6], a[6]
        scale = np.linalg.norm(normal)
        if scale < 1e-12:
            continue
        normal, b = normal / scale, b / scale
        side = w @ normal - b
        if np.all(side <= 1e-12):
            pass
        elif np.all(side >= -1e-12):
            normal, b = -normal, -b
        else:
            continue  # points on both sides: not a facet
        found = True
        if b <= 0:  # the origin is not strictly inside this facet's half-space
            return 0.0
        best = min(best, b)
    return float(best) if found else 0.0


def face_quality_qhull(vertex_wrenches, centroid_wrenches) -> float:
    """Face quality from qhull's facets: min over fingers k, their faces' vertex wrenches and
    the facets containing k of the outward distance; -inf when not force closure."""
    try:
        hull = ConvexHull(np.asarray(centroid_wrenches, dtype=float))
    except QhullError:
        return -np.inf
    if -hull.equations[:, -1].max() <= 0:
        return -np.inf
    best = np.inf
    for k, verts in enumerate(vertex_wrenches):
        eq = hull.equations[np.any(hull.simplices == k, axis=1)]
        best = min(best, float((verts @ eq[:, :6].T).min()))
    return best


def regions_by_components(surface, seeds, zone_normals, min_quality, membership="face"):
    """Algorithm 3's regions the slow way: every face's membership of every zone at once, then
    the connected component (scipy's labelling of the member faces' adjacency graph) holding
    each seed; as sets of faces."""
    from scipy.sparse.csgraph import connected_components

    out = []
    everything = np.arange(surface.n_faces)
    for seed, normals in zip(seeds, zone_normals, strict=True):
        if membership == "centroid":
            reach = (surface.wrenches @ np.asarray(normals).T).min(axis=1)
        else:  # every face's generators padded to the widest (not gathered), by chunks
            reach = np.concatenate(
                [
                    (surface.generators(chunk) @ np.asarray(normals).T).min(axis=(1, 2))
                    for chunk in np.array_split(everything, -(-len(everything) // 2048))
                ]
            )
        member = surface.valid & (reach >= min_quality)
        member[seed] = True
        keep = np.flatnonzero(member)
        _, label = connected_components(surface.neighbours[keep][:, keep], directed=False)
        mine = label[np.searchsorted(keep, seed)]
        out.append(set(keep[label == mine].tolist()))
    return out


def faces_around_padded(mesh, features):
    """Faces around each feature row ``(kind, a, b)`` from trimesh's ``vertex_faces`` (padded
    to the largest valence): a face itself, every face around a vertex, the faces around an
    edge's first end that also lie around its second; ``(s, d)`` padded with -1."""
    from icr.fingertip_field import EDGE, FACE, VERTEX

    vf = np.asarray(mesh.vertex_faces)
    out = np.full((len(features), vf.shape[1]), -1, dtype=np.int64)
    for i, (kind, a, b) in enumerate(np.asarray(features).tolist()):
        if kind == FACE:
            out[i, 0] = a
        elif kind == VERTEX:
            out[i] = vf[a]
        elif kind == EDGE:
            both = sorted(set(vf[a][vf[a] >= 0].tolist()) & set(vf[b][vf[b] >= 0].tolist()))
            out[i, : len(both)] = both
    return out


def coplanar_ring_loop(mesh, touched):
    """Each row of faces with the faces sharing a vertex with one of them in its plane, face
    by face in a loop over ``vertex_faces``; ascending, padded with -1."""
    tris = np.asarray(mesh.faces)
    vf = np.asarray(mesh.vertex_faces)
    normals = np.asarray(mesh.face_normals)
    rows = []
    for row in np.asarray(touched):
        ring = set()
        for t in row[row >= 0].tolist():
            ring.add(t)
            for v in tris[t]:
                for g in vf[v][vf[v] >= 0].tolist():
                    if normals[g] @ normals[t] > 1 - 1e-12:
                        ring.add(g)
        rows.append(sorted(ring))
    out = np.full((len(rows), max(map(len, rows), default=0)), -1, dtype=np.int64)
    for k, ring in enumerate(rows):
        out[k, : len(ring)] = ring
    return out


def flat_vertex_normals_padded(mesh):
    """Inward normal of each vertex whose faces (``vertex_faces``, its first listed one's
    normal) are coplanar and that is not on the border; NaN elsewhere."""
    import trimesh

    normals = -np.asarray(mesh.face_normals, dtype=float)
    vf = np.asarray(mesh.vertex_faces)
    out = np.full((len(vf), 3), np.nan)
    edges = np.asarray(mesh.edges_sorted)
    border = set(edges[trimesh.grouping.group_rows(edges, require_count=1)].ravel().tolist())
    for v, row in enumerate(vf):
        row = row[row >= 0]
        if row.size and v not in border and (normals[row] @ normals[row[0]] > 1 - 1e-12).all():
            out[v] = normals[row[0]]
    return out


def disc_radii_relaxed(surface, seed: int, point, limit: float) -> np.ndarray:
    """Bottleneck radii of discs about ``point`` (:func:`icr.zone_fit._disc_radii`) by plain
    relaxation over the neighbour graph until nothing changes: ``r = max(near, min(r, r of the
    neighbours))``, one ring further per pass."""
    corner = np.linalg.norm(np.asarray(surface.mesh.vertices) - np.asarray(point), axis=1)
    near = corner[np.asarray(surface.mesh.faces)].min(axis=1)
    sub = np.flatnonzero((near <= limit) & surface.valid)
    radius = np.full(surface.n_faces, np.inf)
    radius[seed] = 0.0
    if not (near[seed] <= limit and surface.valid[seed]):
        return radius
    graph = surface.neighbours[sub][:, sub].tocsr()
    rows = np.flatnonzero(np.diff(graph.indptr) > 0)
    starts = graph.indptr[rows]
    local = np.full(len(sub), np.inf)
    local[np.searchsorted(sub, seed)] = 0.0
    floor = near[sub]
    while True:
        best = np.full(len(sub), np.inf)
        best[rows] = np.minimum.reduceat(local[graph.indices], starts)
        new = np.minimum(local, np.maximum(floor, best))
        if np.array_equal(new, local):
            break
        local = new
    radius[sub] = local
    return radius


def clearance_every_pair(surface, regions, aims=None):
    """``(pair, upper, lower)`` of :func:`icr.positioning.region_clearance` with every pair's
    nearest vertices searched whole, pairs in index order (the first of a tie kept)."""
    from scipy.spatial import cKDTree

    from icr.positioning import _direction, _gap_along, _vertices_and_edges

    points, edges = _vertices_and_edges(surface, regions)
    centres = [p.mean(axis=0) for p in points] if aims is None else np.asarray(aims, float)
    best, lower = None, np.inf
    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            d = float(cKDTree(points[j]).query(points[i])[0].min())
            if best is None or d < best[0]:
                best = (d, i, j)
            gap = _gap_along(points[i], points[j], _direction(centres[i], centres[j]))
            lower = min(lower, max(d - edges[i] - edges[j], gap, 0.0))
    return (best[1], best[2]), best[0], lower
