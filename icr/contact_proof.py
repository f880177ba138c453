"""Every object feature a fingertip centred anywhere on a triangle can touch, proven.

:mod:`icr.fingertip_field` finds the features (faces, edges, vertices of the object) touched from
a face of the surface of centres at 13 samples of it: a feature touched only between samples is
missed. Here the set is proven: :func:`touchable_features` returns, for each triangle ``T``, a
set that holds every feature on which the nearest object point of some centre ``x`` in ``T``
lies. The argument:

1. **Upper bounds on the distance over ``T``.** The distance to any one closed face ``H`` is
   convex, so over ``T`` it lies below its interpolation between ``T``'s corners, an affine
   function ``L_H``: ``d(x) <= L_H(x)`` for every ``x`` in ``T``. The bounds ``L_H`` of the
   faces nearest ``T``'s corners and centroid are kept, and ``U``, the least of their largest
   corner values and of ``d(centroid) + rho`` (the distance is 1-Lipschitz; ``rho`` is ``T``'s
   largest corner distance from its centroid).
2. **Every face within ``U``.** The nearest point ``p`` of ``x`` is at most ``U`` from ``x``, so
   it lies on a face whose centroid is within ``U + rho + rho_H`` of ``T``'s centroid: a
   k-d tree over the object's face centroids (scipy) finds all of them; faces far larger than
   most are tested against every triangle.
3. **Which features of those faces can be nearest.** ``p`` inside a face ``H`` needs ``x`` in
   ``H``'s prism (its projection inside ``H``) at height at most ``U``, on ``H``'s outer side
   when the object is a closed body (from behind, the segment to ``p`` would enter the body
   first); ``p`` inside an edge needs ``x`` in the slab between the planes normal to the edge at
   its ends and in its wedge (``(x - p) . u <= 0`` for the direction ``u`` into each of its
   faces, else a point of that face is nearer), within ``U`` of the edge; ``p`` at a vertex ``w``
   needs ``(x - w) . (w_j - w) <= 0`` for its neighbours ``w_j`` (else a point of that edge is
   nearer), within ``U`` of ``w``; on a closed body, an edge or a flat vertex only from its outer
   side (the sum of its faces' outward normals); and in every case ``x``'s distance to the
   feature must be at most each ``L_H(x)``. Each condition but the distances is a half-space, so
   each test clips ``T`` by them (a convex polygon, :mod:`icr.convex_polygons`), then asks
   whether some point of it is near enough: for a face its height is affine (more half-spaces);
   for an edge or a vertex ``|P (x - w)|^2 - L_H(x)^2`` is a quadratic, whose least over the
   polygon is found exactly. A feature failing a test is touched from no centre of ``T``; every
   other is kept. (Cheaper lower bounds on the distances, from heights over ``T``'s plane and
   distances across it, first drop most candidates, which lie beside ``T``.)

Each step only ever keeps more than it must (slack of ``1e-9`` of the object's size on every
comparison), so the set is a superset of the true one, and the generators of
:func:`icr.fingertip_field.feature_generator_table` for it span every contact wrench of a
fingertip centred anywhere on ``T``: a zone test passed by them is a proof, not a sample
(:func:`proven_reach`).
"""

from __future__ import annotations

import os

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .arrays import cross, distinct
from .convex_polygons import clipped, least_excess, polygon_distance, unit_normals
from .fingertip_field import (
    BACK,
    EDGE,
    FACE,
    VERTEX,
    _flat_vertex_normals,
    _per_mesh,
    closest_points,
    face_prism_planes,
    fingertip_contacts,
    polygon_slack,
    vertex_cone_planes,
)

_LARGE_FACES = 0.99
"""Faces of radius above this quantile are tested against every triangle, not by the tree
(a scan's few large faces would widen every query)."""


def touchable_features(object_mesh, triangles) -> np.ndarray:
    """Every feature of ``object_mesh`` on which the nearest point of some centre in each
    triangle can lie, as ``(f, k, 3) int`` rows of :func:`icr.fingertip_field.features_of`'s form
    (``(FACE, face, -1)``, ``(EDGE, a, b)`` with ``a < b``, ``(VERTEX, v, -1)``, and
    ``(BACK, face, -1)`` for a face seen from behind where the object is no closed body),
    padded with -1.

    Parameters
    ----------
    object_mesh : trimesh.Trimesh
    triangles : (f, 3, 3) float, metres
        Faces of (an approximation of) the surface of fingertip centres, outside the object.
    """
    tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    n_tri = len(tri)
    if n_tri == 0:
        return np.full((0, 1, 3), -1, dtype=np.int64)
    geo = _per_mesh(object_mesh, _Geometry)
    slack = polygon_slack(object_mesh)
    centre = tri.mean(axis=1)
    rho = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    bound, slope, level = _distance_bound(object_mesh, geo, tri, centre, rho)
    bound = bound + slack
    t_idx, h_idx = _faces_within(geo, centre, rho, bound, unit_normals(tri))
    keys = _candidate_keys(geo, t_idx, h_idx)
    t_of, key = keys // geo.n_keys, keys % geo.n_keys
    near = key < geo.n_faces  # the faces' own bound was their pair's
    at = np.flatnonzero(~near)
    near[at] = _may_reach(geo, tri, centre, rho, bound, t_of[at], key[at])
    t_of, key = t_of[near], key[near]
    keep = np.zeros(len(key), dtype=bool)
    is_face = key < geo.n_faces
    is_edge = (key >= geo.n_faces) & (key < geo.n_faces + geo.n_edges)
    is_vertex = key >= geo.n_faces + geo.n_edges
    at = np.flatnonzero(is_face)
    affine = (slope, level, t_of[at])
    keep[at] = _face_test(object_mesh, geo, tri[t_of[at]], key[at], affine, slack, +1)
    back = np.zeros(0, dtype=np.int64)
    if not geo.closed:  # faces seen from behind too, each a feature of its own
        seen = _face_test(object_mesh, geo, tri[t_of[at]], key[at], affine, slack, -1)
        back = at[seen]
    at = np.flatnonzero(is_edge)
    keep[at] = _edge_test(
        object_mesh,
        geo,
        tri[t_of[at]],
        key[at] - geo.n_faces,
        bound[t_of[at]],
        (slope, level, t_of[at]),
        slack,
    )
    at = np.flatnonzero(is_vertex)
    keep[at] = _vertex_test(
        object_mesh,
        geo,
        tri[t_of[at]],
        key[at] - geo.n_faces - geo.n_edges,
        bound[t_of[at]],
        (slope, level, t_of[at]),
        slack,
    )
    behind = np.zeros(len(key), dtype=bool)
    behind[back] = True
    t_of = np.concatenate([t_of[keep], t_of[behind]])
    behind = np.concatenate([np.zeros(int(keep.sum()), dtype=bool), np.ones(back.size, bool)])
    key = np.concatenate([key[keep], key[back]])
    order = np.argsort(t_of, kind="stable")
    t_of, key, behind = t_of[order], key[order], behind[order]
    rows = np.full((len(key), 3), -1, dtype=np.int64)
    face = key < geo.n_faces
    rows[face, 0], rows[face, 1] = np.where(behind[face], BACK, FACE), key[face]
    edge = (key >= geo.n_faces) & (key < geo.n_faces + geo.n_edges)
    rows[edge, 0] = EDGE
    rows[edge, 1:] = geo.edges[key[edge] - geo.n_faces]
    vert = key >= geo.n_faces + geo.n_edges
    rows[vert, 0], rows[vert, 1] = VERTEX, key[vert] - geo.n_faces - geo.n_edges
    counts = np.bincount(t_of, minlength=n_tri)
    out = np.full((n_tri, max(int(counts.max()), 1), 3), -1, dtype=np.int64)
    slot = np.arange(len(key)) - np.repeat(np.cumsum(counts) - counts, counts)
    out[t_of, slot] = rows
    return out


SPLIT_LEVELS = 3
"""How many times :func:`proven_reach` splits a triangle whose bound falls below its target:
the bound over a piece is tighter (fewer features, smaller parts of them), and the least over
the pieces bounds the whole. On spot (8 mm fingertips) one region face bounded at 0.50 Q_r as a
whole, whose contacts at 50,000 random points all reached 1.34 Q_r or more."""


def proven_reach(
    object_mesh,
    triangles,
    zone_normals,
    reference_point,
    torque_length,
    *,
    target: float | None = None,
    levels: int = SPLIT_LEVELS,
):
    """The least ``a . w`` over every contact wrench ``w`` of a fingertip centred anywhere on
    each triangle and every normal ``a`` of its zone, bounded below exactly: over the
    generators of every touchable feature (:func:`touchable_features`), ``(f,) float``. It is
    a bound where positive (the generators' weights sum to one or more, which only lengthens
    a positive reach), which is all a zone test at ``Q_r > 0`` asks; ``-inf`` for a triangle
    with no touchable feature (not outside the body).
    ``target``: a triangle bounded below it is split into four and bounded again, piece by
    piece, ``levels`` times at most (:data:`SPLIT_LEVELS`); its bound is the least over its
    pieces. With ``0 < target < inf``, a triangle with a piece whose centroid, outside the
    body, has its own contact reach less than ``target`` (by more than rounding:
    :func:`_true_reach`, :data:`_SHORT_FLOOR`) is not split further: that contact is one of the
    triangle's, and a bound at or above a positive target is no larger than any of its
    contacts' reach, so no split could prove it; its bound stays the least over its pieces so
    far (looser than splitting to the end might give). A triangle is found below ``target``
    exactly when splitting to the end finds it so.

    ``zone_normals`` is ``(z, 6)`` (one zone for every triangle) or ``(f, z, 6)``."""
    tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    if len(tri) == 0:
        return np.zeros(0)
    a = np.asarray(zone_normals, dtype=float)
    per = a.ndim == 3
    reach = _bound(object_mesh, tri, a, reference_point, torque_length)
    if target is None:
        return reach
    whole = reach.copy()
    owner = np.flatnonzero(reach < target)
    pieces = tri[owner]
    done = np.full(len(tri), np.inf)  # the least bound of each triangle's pieces that passed
    for _ in range(int(levels)):
        if owner.size == 0:
            break
        # a triangle with a true contact below a positive target stays below it however
        # split: a bound at or above it is positive, so no larger than any true contact's
        # reach (an infinite target: every triangle split to the end, for its tightest bound)
        if 0 < target < np.inf:
            true = _true_reach(
                object_mesh, pieces, a[owner] if per else a, reference_point, torque_length
            )
            short = true < target - max(_SHORT_MARGIN * target, _SHORT_FLOOR)
            if short.any():  # only a centre outside the body gives a contact the proof bounds
                short[short] = _outside(object_mesh, pieces[short].mean(axis=1))
                going = ~np.isin(owner, owner[short])
                owner, pieces = owner[going], pieces[going]
                if owner.size == 0:
                    break
        mid = (pieces + pieces[:, [1, 2, 0]]) / 2  # midpoints of sides 01, 12, 20
        pieces = np.concatenate(
            [
                np.stack([pieces[:, 0], mid[:, 0], mid[:, 2]], axis=1),
                np.stack([mid[:, 0], pieces[:, 1], mid[:, 1]], axis=1),
                np.stack([mid[:, 2], mid[:, 1], pieces[:, 2]], axis=1),
                mid,
            ]
        )
        owner = np.tile(owner, 4)
        low = _bound(object_mesh, pieces, a[owner] if per else a, reference_point, torque_length)
        passed = low >= target
        np.minimum.at(done, owner[passed], low[passed])
        reach[np.unique(owner)] = np.inf
        np.minimum.at(reach, owner[~passed], low[~passed])
        owner, pieces = owner[~passed], pieces[~passed]
    fixed = np.isfinite(done) & ~np.isfinite(reach)  # every piece passed
    reach[fixed] = done[fixed]
    both = np.isfinite(done) & np.isfinite(reach)
    reach[both] = np.minimum(reach[both], done[both])
    # a piece takes its own distance bounds, so it may keep a feature its whole excluded: both
    # bounds hold, and the larger is kept
    return np.maximum(reach, whole)


_SHORT_MARGIN = 1e-9
_SHORT_FLOOR = 1e-12
"""How far below the target a true contact's reach must fall before its triangle stops being
split: ``1e-9`` of the target, and at least ``1e-12`` (the unit wrenches' rounding is about
``1e-16`` of the coordinates over the distance to the object: ``2e-13`` for a 1 m object and
1 mm fingertips), so rounding never stops one whose splits could reach the target."""


def _true_reach(object_mesh, triangles, zone_normals, reference_point, torque_length):
    """The least ``a . w`` over the zone's normals of one true contact of each triangle: the
    fingertip centred on its centroid, touching the centroid's nearest object point, pushing
    from the centre to it (``(f,) float``; ``inf`` where the centroid lies within
    :func:`icr.fingertip_field.polygon_slack` of the object, whose direction rounding decides).
    For a centroid outside the body it is at least the triangle's least reach, so a bound
    never exceeds it (:func:`_outside` tells which are)."""
    from .wrench import contact_wrenches

    _, near, normals, length = fingertip_contacts(object_mesh, triangles.mean(axis=1))
    w = contact_wrenches(near, normals, reference_point, torque_length)
    if zone_normals.ndim == 3:
        reach = np.einsum("pd,pzd->pz", w, zone_normals).min(axis=1)
    else:
        reach = (w @ zone_normals.T).min(axis=1)
    return np.where(length > polygon_slack(object_mesh), reach, np.inf)


def _outside(object_mesh, points) -> np.ndarray:
    """Whether each point lies outside the body: on a closed body where libigl's fast winding
    number is below one half (inside, the nearest point's direction pushes outward, which is
    no contact); on a mesh that is no closed body, everywhere (a fingertip may touch a face
    from behind, as :func:`touchable_features` allows)."""
    import igl

    geo = _per_mesh(object_mesh, _Geometry)
    if not geo.closed:
        return np.ones(len(points), dtype=bool)
    return igl.fast_winding_number(geo.vertices, geo.faces, np.asarray(points, dtype=float)) < 0.5


CHUNK = 4096
"""Triangles bounded at once, at most: the candidates of a chunk take about 100 MB; chunks run
on every core (numpy releases the interpreter in its array loops)."""

MIN_CHUNK = 512
"""Triangles bounded at once, at least, where fewer than :data:`CHUNK` per core would leave a
core idle (a region of the YCB mug's quick result has about 2,700 faces: one chunk, one core)."""


def _bound(object_mesh, tri, a, reference_point, torque_length) -> np.ndarray:
    """:func:`proven_reach` of whole triangles, by chunks on every core."""
    cores = os.cpu_count() or 1
    size = min(CHUNK, max(MIN_CHUNK, -(-len(tri) // cores)))  # every core busy, if enough
    if len(tri) <= size:
        return _bound_chunk(object_mesh, tri, a, reference_point, torque_length)
    from concurrent.futures import ThreadPoolExecutor

    _per_mesh(object_mesh, _Geometry)  # built once, before the threads ask
    starts = range(0, len(tri), size)

    def run(lo):
        part = a[lo : lo + size] if a.ndim == 3 else a
        return _bound_chunk(object_mesh, tri[lo : lo + size], part, reference_point, torque_length)

    with ThreadPoolExecutor(max_workers=max(1, min(cores, len(starts)))) as pool:
        return np.concatenate(list(pool.map(run, starts)))


def _bound_chunk(object_mesh, tri, a, reference_point, torque_length) -> np.ndarray:
    from .fingertip_field import feature_generator_table

    features = touchable_features(object_mesh, tri)
    out = np.full(len(tri), -np.inf)  # no feature at all: no centre of it outside the body
    some = np.flatnonzero((features[:, :, 0] >= 0).any(axis=1))
    if some.size == 0:
        return out
    tri, features = tri[some], features[some]
    if a.ndim == 3:
        a = a[some]
    table = feature_generator_table(object_mesh, tri, features, reference_point, torque_length)
    rows, begin = table.gathered(np.arange(len(tri)))
    if a.ndim == 2:
        reach = (rows @ a.T).min(axis=1)
    else:
        owner = np.repeat(np.arange(len(tri)), table.count)
        reach = np.einsum("rd,rzd->rz", rows, a[owner]).min(axis=1)
    out[some] = np.minimum.reduceat(reach, begin)
    return out


class _Geometry:
    """What the tests ask of an object mesh, built once per mesh."""

    def __init__(self, mesh):
        self.vertices = np.asarray(mesh.vertices, dtype=float)
        self.faces = np.asarray(mesh.faces, dtype=np.int64)
        self.triangles = self.vertices[self.faces]
        self.n_faces = len(self.faces)
        self.edges = np.asarray(mesh.edges_unique, dtype=np.int64)  # (e, 2), a < b
        self.n_edges = len(self.edges)
        self.n_keys = self.n_faces + self.n_edges + len(self.vertices)
        self.face_edges = np.asarray(mesh.faces_unique_edges, dtype=np.int64)  # (f, 3)
        self.normals = np.asarray(mesh.face_normals, dtype=float)  # outward
        # a closed body: a centre outside it never has its nearest point inside a face it lies
        # behind (the segment to that point would enter the body first)
        self.closed = bool(mesh.is_volume)
        self.centres = self.triangles.mean(axis=1)
        self.radii = np.linalg.norm(self.triangles - self.centres[:, None], axis=2).max(axis=1)
        cut = float(np.quantile(self.radii, _LARGE_FACES))
        small = self.radii <= cut
        self.cut = cut
        self.small = np.flatnonzero(small)
        self.large = np.flatnonzero(~small)
        self.tree = cKDTree(self.centres[self.small])
        # each edge's faces (two at most; an edge of more gets no wedge planes)
        directed = np.asarray(mesh.edges_unique_inverse, dtype=np.int64)
        owner = np.arange(len(directed)) // 3
        counts = np.bincount(directed, minlength=self.n_edges)
        order = np.argsort(directed, kind="stable")
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.edge_faces = np.full((self.n_edges, 2), -1, dtype=np.int64)
        two = counts <= 2
        self.edge_faces[two, 0] = owner[order[first[two]]]
        second = two & (counts == 2)
        self.edge_faces[second, 1] = owner[order[first[second] + 1]]


def _distance_bound(object_mesh, geo, tri, centre, rho):
    """Upper bounds on the distance to the object over each triangle: a constant ``U`` and
    affine ones, ``(U (f,), g (f, j, 3), g0 (f, j))`` with ``d(x) <= g . x + g0`` on the
    triangle for each ``j``.

    The distance to one closed object face is convex, so on the triangle it lies below its
    interpolation between the corners (an affine function); ``j`` runs over the faces nearest
    the centroid and each corner. ``U`` is the least of those functions' largest corner values
    and of ``d(centroid) + rho`` (the distance is 1-Lipschitz)."""
    n = len(tri)
    faces, near = closest_points(object_mesh, np.vstack([centre, tri.reshape(-1, 3)]))
    bound = np.linalg.norm(near[:n] - centre, axis=1) + rho
    nearest = np.column_stack([faces[:n], faces[n:].reshape(n, 3)])
    # the gradient in the triangle's plane of the affine function with given corner values
    e = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]], axis=2)  # (f, 3, 2)
    gram = np.einsum("fdi,fdj->fij", e, e)
    pinv = np.linalg.solve(gram, np.transpose(e, (0, 2, 1)))  # (f, 2, 3)
    g = np.empty((n, nearest.shape[1], 3))
    g0 = np.empty((n, nearest.shape[1]))
    for j in range(nearest.shape[1]):
        h = geo.triangles[nearest[:, j]]
        d = np.empty((n, 3))
        for corner in range(3):
            q = trimesh.triangles.closest_point(h, tri[:, corner])
            d[:, corner] = np.linalg.norm(q - tri[:, corner], axis=1)
        bound = np.minimum(bound, d.max(axis=1))
        g[:, j] = np.einsum("fi,fid->fd", d[:, 1:] - d[:, :1], pinv)
        g0[:, j] = d[:, 0] - np.einsum("fd,fd->f", g[:, j], tri[:, 0])
    return bound, g, g0


def _faces_within(geo, centre, rho, bound, normals):
    """Pairs ``(triangle, object face)`` whose centroids lie within ``U + rho + rho_H``, less
    those the bound of :func:`_may_reach` (heights over the triangle's plane and distances
    across it) puts beyond ``U``: a superset of the faces within ``U`` of each triangle."""
    reach = bound + rho
    t_parts, h_parts = [], []

    def keep(t, h, gap):
        """The pairs that may come within U: first by the centroids alone (a face's points
        lie within rho_H of its centroid), then by its corners' heights."""
        n = normals[t]
        rise = np.einsum("pd,pd->p", geo.centres[h] - centre[t], n)
        spread = np.sqrt(np.maximum(gap**2 - rise**2, 0.0))
        across = np.maximum(spread - rho[t] - geo.radii[h], 0.0)
        height = np.maximum(np.abs(rise) - geo.radii[h], 0.0)
        ok = (gap <= reach[t] + geo.radii[h]) & (height**2 + across**2 <= bound[t] ** 2)
        t, h, n, across = t[ok], h[ok], n[ok], across[ok]
        corner = np.einsum("pkd,pd->pk", geo.triangles[h] - centre[t][:, None], n)
        height = np.where(
            (corner > 0).all(axis=1) | (corner < 0).all(axis=1), np.abs(corner).min(axis=1), 0.0
        )
        ok = height**2 + across**2 <= bound[t] ** 2
        t_parts.append(t[ok])
        h_parts.append(h[ok])

    # every pair within the widest reach at once (C-level, no per-point lists), by chunks of
    # triangles of like reach so that the pairs of a widest reach stay few
    order = np.argsort(reach)
    for lo in range(0, len(order), 4096):
        part = order[lo : lo + 4096]
        pairs = cKDTree(centre[part]).sparse_distance_matrix(
            geo.tree, float(reach[part].max() + geo.cut), output_type="ndarray"
        )
        keep(part[pairs["i"]], geo.small[pairs["j"]], pairs["v"])
    if geo.large.size:
        for lo in range(0, len(centre), 2048):
            hi = min(lo + 2048, len(centre))
            d = np.linalg.norm(centre[lo:hi, None] - geo.centres[geo.large][None], axis=2)
            tt, hh = np.nonzero(d <= reach[lo:hi, None] + geo.radii[geo.large][None])
            keep(tt + lo, geo.large[hh], d[tt, hh])
    return (
        np.concatenate(t_parts).astype(np.int64),
        np.concatenate(h_parts).astype(np.int64),
    )


def _may_reach(geo, tri, centre, rho, bound, t_of, key) -> np.ndarray:
    """Whether each candidate feature may come within ``U`` of its triangle, by a lower bound
    on their distance: its points' height over the triangle's plane and, across the plane,
    the distance of their shadow from the triangle's centroid less the triangle's radius (the
    two parts of one point pair's distance, so ``h^2 + s^2 <= d^2``). Cheaper than the exact
    distances and as tight on a smooth patch, where most candidates lie beside the triangle."""
    normal = unit_normals(tri)[t_of]
    origin = centre[t_of]
    n_f, n_e = geo.n_faces, geo.n_edges
    # each feature as a segment (a face: its bounding circle about its centroid)
    a = np.empty((len(key), 3))
    b = np.empty((len(key), 3))
    extra = np.zeros(len(key))
    face = key < n_f
    a[face] = b[face] = geo.centres[key[face]]
    extra[face] = geo.radii[key[face]]
    edge = (key >= n_f) & (key < n_f + n_e)
    ends = geo.edges[key[edge] - n_f]
    a[edge], b[edge] = geo.vertices[ends[:, 0]], geo.vertices[ends[:, 1]]
    vert = key >= n_f + n_e
    a[vert] = b[vert] = geo.vertices[key[vert] - n_f - n_e]
    ha = np.einsum("pd,pd->p", a - origin, normal)
    hb = np.einsum("pd,pd->p", b - origin, normal)
    height = np.where(ha * hb > 0, np.minimum(np.abs(ha), np.abs(hb)), 0.0)
    height = np.maximum(height - extra, 0.0)
    sa = a - origin - ha[:, None] * normal  # shadows relative to the centroid
    sb = b - origin - hb[:, None] * normal
    d = sb - sa
    t = np.clip(
        -np.einsum("pd,pd->p", sa, d) / np.maximum(np.einsum("pd,pd->p", d, d), 1e-300), 0, 1
    )
    across = np.linalg.norm(sa + t[:, None] * d, axis=1) - rho[t_of] - extra
    across = np.maximum(across, 0.0)
    return height**2 + across**2 <= bound[t_of] ** 2


def _candidate_keys(geo, t_idx, h_idx) -> np.ndarray:
    """The distinct ``(triangle, feature)`` keys of the candidate faces' features: each face,
    its three edges and its three vertices, as ``triangle * n_keys + feature``."""
    feats = np.column_stack(
        [
            h_idx,
            geo.n_faces + geo.face_edges[h_idx],
            geo.n_faces + geo.n_edges + geo.faces[h_idx],
        ]
    )
    return distinct(t_idx[:, None] * geo.n_keys + feats)


def _face_test(mesh, geo, tri, faces, affine, slack, side) -> np.ndarray:
    """A centre in each triangle can lie in the prism of the object face, its distance to the
    face's plane below each affine bound on the distance to the object, on the face's outer
    side (``side`` 1) or inner side (-1: asked only where the object is no closed body)."""
    planes = face_prism_planes(mesh, faces, slack)
    n = geo.normals[faces]
    level = np.einsum("pd,pd->p", n, geo.triangles[faces, 0])
    slope, offset, owner = affine
    for j in range(slope.shape[1]):  # |n . x - level| <= g . x + g0
        g, g0 = slope[owner, j], offset[owner, j]
        planes.append((g - n, g0 + level + slack))
        planes.append((g + n, g0 - level + slack))
    planes.append((side * n, slack - side * level))  # on the side asked for
    keep = np.zeros(len(tri), dtype=bool)
    keep[clipped(tri, planes)[2]] = True
    return keep


def _within(tri, a, b, bound, affine, slack, planes) -> np.ndarray:
    """Some point of each triangle within the half-spaces lies within ``U`` of the segment
    ``a b`` (first the whole triangle's distance, which most candidates fail, then the clipped
    polygon's) and no farther from its line (a point where ``a == b``) than each affine bound
    on the distance to the object allows."""
    normal = unit_normals(tri)
    count = np.full(len(tri), 3, dtype=np.int64)
    near = polygon_distance(tri, count, normal, a, b, slack) <= bound + slack
    at = np.flatnonzero(near)
    poly, count, alive = clipped(tri[at], [(u[at], o[at]) for u, o in planes])
    at = at[alive]
    near[:] = False
    close = polygon_distance(poly, count, normal[at], a[at], b[at], slack) <= bound[at] + slack
    at, poly, count = at[close], poly[close], count[close]
    slope, offset, owner = affine
    line = b[at] - a[at]
    line /= np.maximum(np.linalg.norm(line, axis=1, keepdims=True), 1e-300)
    for j in range(slope.shape[1]):
        g, g0 = slope[owner[at], j], offset[owner[at], j]
        low = least_excess(poly, count, normal[at], a[at], line, g, g0, slack)
        ok = low <= 2 * (bound[at] + slack) * slack
        at, poly, count, line = at[ok], poly[ok], count[ok], line[ok]
    near[at] = True
    return near


def _edge_test(mesh, geo, tri, edges, bound, affine, slack) -> np.ndarray:
    """A centre in each triangle can have its nearest point inside the edge: in the edge's
    slab and wedge, within ``U`` of it."""
    a = geo.vertices[geo.edges[edges, 0]]
    b = geo.vertices[geo.edges[edges, 1]]
    e = b - a
    e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
    planes = [
        (e, slack - np.einsum("pd,pd->p", e, a)),
        (-e, slack + np.einsum("pd,pd->p", e, b)),
    ]
    for side in range(2):
        face = geo.edge_faces[edges, side]
        corners = geo.triangles[np.maximum(face, 0)]
        # the corner of the face off the edge
        off = np.abs(cross(corners - a[:, None], e[:, None])).sum(axis=2)
        u = corners[np.arange(len(a)), np.argmax(off, axis=1)] - a
        u -= np.einsum("pd,pd->p", u, e)[:, None] * e
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
        u = np.where((face >= 0)[:, None], u, 0.0)
        planes.append((-u, slack + np.einsum("pd,pd->p", u, a)))
    if geo.closed:  # seen from outside the body: along the sum of its faces' outward normals
        faces = geo.edge_faces[edges]
        two = (faces >= 0).all(axis=1)
        out = np.where(two[:, None], geo.normals[faces[:, 0]] + geo.normals[faces[:, 1]], 0.0)
        planes.append((out, slack - np.einsum("pd,pd->p", out, a)))
    return _within(tri, a, b, bound, affine, slack, planes)


def _vertex_test(mesh, geo, tri, verts, bound, affine, slack) -> np.ndarray:
    """A centre in each triangle can have the vertex as its nearest point: on the vertex's
    side of the plane normal to each of its edges, within ``U`` of it."""
    w = geo.vertices[verts]
    planes = vertex_cone_planes(mesh, verts, slack)
    if geo.closed:  # a flat vertex of a body is seen from outside it only
        out = -_per_mesh(mesh, _flat_vertex_normals)[verts]
        out = np.where(np.isfinite(out), out, 0.0)
        planes.append((out, slack - np.einsum("pd,pd->p", out, w)))
    return _within(tri, w, w, bound, affine, slack, planes)
