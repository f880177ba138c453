"""How far past a result's positioning tolerance any guarantee about its aim points could go.

A result proves that fingers placed within ``t`` of their aim points (measured across the
surface) hold the object with quality at least ``Q_r``. That is a lower bound of what the
object allows there. This module looks for an upper bound. Take a radius ``rho`` and a
placement of every finger within ``rho`` of its aim point whose quality is below ``Q_r``. No
guarantee about those aim points whose fingers may each miss by ``rho`` or more can then hold,
whatever zones or proof it uses: its tolerance (the smallest miss it allows) is below ``rho``.
So the least such ``rho`` bounds from above what widening the regions about these aim points
could ever give. What is left for a better method is the ratio ``rho / t``: the *headroom*.
Other aim points or another grasp are not covered by it.

**Distances.** About each aim point ``a``, the faces of the analysed surface within the largest
radius asked (every surface path shorter than it stays on them) are taken, ``a`` is made a
vertex of its face, and they are split in four until their edges are about ``spacing`` long (a
tenth of the tolerance unless told; fewer splits where they would pass 30,000 faces). libigl's
exact geodesics (:func:`igl.exact_geodesic`, MMP) give each vertex of the split faces its
distance across them from ``a``; each small face's centroid is counted at its nearest corner's
distance plus the straight way to it, a path on the surface, so never below the true distance.
A point counted within ``rho`` truly lies within ``rho``.

**Search.** The candidates of a finger are those vertices and centroids within ``rho`` (at most
``per_disc`` of them, drawn at random, and always the aim point itself). Each gets the exact
contact wrench the README states (:class:`icr.result_audit.StatedWrenches`: the nearest object
point for fingertips). From the aim points and from random placements, each finger in turn
moves to the candidate that lowers the grasp's quality most (every candidate at once,
:func:`icr.quality.simplex_qualities`), until no move lowers it. The least placement found is
measured again with qhull (:func:`icr.result_audit.qhull_quality`). This is a search, not a
proof: a radius where it finds nothing below ``Q_r`` is not thereby guaranteed, but a
placement it does find is a real counterexample.

At ``rho = t`` any placement found below ``Q_r`` would contradict the guarantee itself, so the
search is also an adversarial check of it, harsher than :func:`icr.result_audit.audit`'s
uniform samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

DEFAULT_MULTIPLES = (1.0, 1.05, 1.1, 1.25, 1.5, 2.0, 3.0)
"""Radii tried, as multiples of the result's tolerance."""

_MAX_FACES = 30_000  # faces of the split surface about one aim point, at most (libigl's exact
# geodesics took 0.1 s on 5,000 faces, and grow faster than their number)


@dataclass(frozen=True)
class HeadroomRow:
    """The least quality found with every finger within ``radius_m`` of its aim point.

    Attributes
    ----------
    radius_m : float
    least_quality : float
        qhull's radius of the largest ball about the origin inside the hull of the least
        placement's wrenches (negative: the origin lies outside, no force closure).
    alone : (k,) float
        The least quality found moving one finger only, the others at their aim points
        (:func:`icr.quality.simplex_qualities`: 0 where not force closure), per finger: which
        finger meets the limit first.
    placement : (k, 3) float
        The fingertip centres (or contact points) of the least placement.
    faces : (k,) int
        The analysed surface's face each lies on (with point contacts, whose normal it takes:
        a point on an edge between two faces is a point of each).
    """

    radius_m: float
    least_quality: float
    alone: np.ndarray
    placement: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class Headroom:
    """:func:`tolerance_headroom`'s answer.

    Attributes
    ----------
    tolerance_m, min_quality : float
        The result's tolerance and ``Q_r``.
    rows : tuple of HeadroomRow
        One per radius tried, in increasing order; the search stops after the first radius at
        which it finds a placement below ``Q_r``.
    bound_m : float or None
        That radius: no guarantee about these aim points states it. None: nothing found below
        ``Q_r`` at any radius tried.
    """

    tolerance_m: float
    min_quality: float
    rows: tuple[HeadroomRow, ...]
    bound_m: float | None

    @property
    def ratio(self) -> float | None:
        """``bound_m / tolerance_m``, the most any widening about these aim points could
        multiply the tolerance by (None where no bound was found)."""
        return None if self.bound_m is None else self.bound_m / self.tolerance_m

    @property
    def contradicts(self) -> bool:
        """A placement within the tolerance itself was found below ``Q_r`` (up to the audit's
        rounding, :func:`icr.result_audit.accepted_floor`)."""
        from .result_audit import accepted_floor

        floor = accepted_floor(self.min_quality)
        return any(r.radius_m <= self.tolerance_m and r.least_quality < floor for r in self.rows)


def _disc_points(mesh, face: int, point, limit: float, spacing: float, max_faces: int):
    """Points of ``mesh`` about ``point`` (on face ``face``) with their distance across the
    surface from it, at most ``limit``: ``(points (s, 3), faces (s,), distances (s,))``, the
    faces being those of ``mesh`` they lie on.

    The faces within ``limit`` of ``point`` (every surface path shorter than ``limit`` stays
    on them), ``point`` made a vertex of its face (:func:`_with_source`), are split in four
    until their edges are about ``spacing`` long (:func:`trimesh.remesh.subdivide`; fewer
    splits where they would pass ``max_faces``); libigl's exact geodesics
    (:func:`igl.exact_geodesic`) then give every vertex its distance. The points are those
    vertices, and the centroids of the small faces counted at their nearest corner's distance
    plus the way to it, which never understates."""
    import igl
    from trimesh.remesh import subdivide
    from trimesh.triangles import closest_point

    verts = np.asarray(mesh.vertices, dtype=float)
    tris = np.asarray(mesh.faces, dtype=np.int64)
    point = np.asarray(point, dtype=float)
    corner = np.linalg.norm(verts - point, axis=1)[tris].min(axis=1)
    edge = float(np.asarray(mesh.edges_unique_length).max())
    maybe = np.flatnonzero(corner <= limit + edge)
    near = closest_point(verts[tris[maybe]], np.repeat(point[None], len(maybe), axis=0))
    within = maybe[np.linalg.norm(near - point, axis=1) <= limit]
    # without the surface's degenerate faces (no area, so no point and no shorter path), on
    # which exact geodesics fail
    area = np.asarray(mesh.area_faces)
    within = within[area[within] > 1e-12 * spacing**2]
    sub = np.union1d(within, [face])
    used, local = np.unique(tris[sub], return_inverse=True)
    v, f, parent, source, offset = _with_source(
        verts[used], local.reshape(-1, 3), sub, int(np.searchsorted(sub, face)), point
    )
    lengths = np.linalg.norm(v[f] - v[f[:, [1, 2, 0]]], axis=2)
    levels = int(np.clip(np.ceil(np.log2(max(float(lengths.mean()) / spacing, 1.0))), 0, 6))
    while levels and len(f) * 4**levels > max_faces:
        levels -= 1
    for _ in range(levels):
        v, f, index = subdivide(v, f, return_index=True)
        up = np.empty(len(f), dtype=np.int64)
        for old, new in index.items():
            up[new] = parent[old]
        parent = up
    d = igl.exact_geodesic(
        np.ascontiguousarray(v, dtype=np.float64),
        np.ascontiguousarray(f, dtype=np.int64),
        np.array([source], dtype=np.int64),
        np.array([], dtype=np.int64),
        np.arange(len(v), dtype=np.int64),
        np.array([], dtype=np.int64),
    )
    d = d + offset
    vertex_face = np.full(len(v), -1, dtype=np.int64)
    vertex_face[f.ravel()] = np.repeat(parent, 3)
    centre = v[f].mean(axis=1)
    centre_d = (d[f] + np.linalg.norm(v[f] - centre[:, None], axis=2)).min(axis=1)
    points = np.vstack([v, centre])
    faces = np.concatenate([vertex_face, parent])
    dist = np.concatenate([d, centre_d])
    keep = (dist <= limit) & (faces >= 0) & np.isfinite(dist)
    return points[keep], faces[keep], dist[keep]


def _with_source(v, f, parent, at, point, tol=1e-6):
    """The faces ``f`` (of vertices ``v``, their faces of the whole mesh ``parent``) with
    ``point``, on face ``at``, made a vertex: ``(v, f, parent, source vertex, offset)``. Inside
    the face it splits it in three; on an edge (a barycentric coordinate below ``tol``) it splits
    the two faces of that edge in two, where three faces would leave one without area; at a
    corner the corner is the source. The source is the point of the face nearest ``point`` on
    that face, edge or corner, so that every split face stays flat; ``offset``, the straight way
    from ``point`` to it, is added to every distance (a path on the surface: never understated).
    """
    corners = f[at]
    tri = v[corners]
    e1, e2, q = tri[1] - tri[0], tri[2] - tri[0], point - tri[0]
    gram = np.array([[e1 @ e1, e1 @ e2], [e1 @ e2, e2 @ e2]])
    (s, t), *_ = np.linalg.lstsq(gram, [q @ e1, q @ e2], rcond=None)
    bary = np.array([1 - s - t, s, t])
    small = bary < tol
    if small.sum() >= 2:  # at a corner
        corner = int(corners[np.argmax(bary)])
        return v, f, parent, corner, float(np.linalg.norm(v[corner] - point))
    apex = len(v)
    if not small.any():  # inside: three faces
        source = bary @ tri
        v = np.vstack([v, source[None]])
        a, b, c = corners
        split = np.array([[a, b, apex], [b, c, apex], [c, a, apex]])
        keep = np.ones(len(f), dtype=bool)
        keep[at] = False
        return (
            v,
            np.vstack([f[keep], split]),
            np.concatenate([parent[keep], np.repeat(parent[at], 3)]),
            apex,
            float(np.linalg.norm(source - point)),
        )
    # on the edge opposite the small coordinate: both faces holding that edge split in two
    k = int(np.argmax(small))
    a, b = corners[(k + 1) % 3], corners[(k + 2) % 3]
    edge = v[b] - v[a]
    along = float(np.clip((point - v[a]) @ edge / (edge @ edge), 0.0, 1.0))
    source = v[a] + along * edge
    v = np.vstack([v, source[None]])
    holds = np.flatnonzero(np.isin(f, [a, b]).sum(axis=1) == 2)
    keep = np.ones(len(f), dtype=bool)
    keep[holds] = False
    new_faces, new_parent = [f[keep]], [parent[keep]]
    for h in holds:
        row = f[h]
        i = int(np.flatnonzero((row != a) & (row != b))[0])  # the corner off the edge
        o, x, y = row[i], row[(i + 1) % 3], row[(i + 2) % 3]  # x -> y is the edge, in order
        new_faces.append(np.array([[o, x, apex], [o, apex, y]]))
        new_parent.append(np.repeat(parent[h], 2))
    return (
        v,
        np.vstack(new_faces),
        np.concatenate(new_parent),
        apex,
        float(np.linalg.norm(source - point)),
    )


def _aim_faces(mesh, regions, aims) -> list[int]:
    """The face of each region nearest its aim point (the one it lies on)."""
    from trimesh.triangles import closest_point

    tris = np.asarray(mesh.vertices, dtype=float)[np.asarray(mesh.faces)]
    out = []
    for region, a in zip(regions, aims, strict=True):
        region = np.asarray(region, dtype=np.int64)
        near = closest_point(tris[region], np.repeat(np.asarray(a)[None], len(region), axis=0))
        out.append(int(region[np.argmin(np.linalg.norm(near - a, axis=1))]))
    return out


def _descend(candidates, pick, rounds):
    """Coordinate descent of the quality over one candidate per finger from ``pick``."""
    from .quality import simplex_qualities

    pick = list(pick)
    current = np.stack([w[i] for w, i in zip(candidates, pick, strict=True)])
    q = float(simplex_qualities(current[None])[0])
    for _ in range(rounds):
        moved = False
        for k, w in enumerate(candidates):
            batch = np.repeat(current[None], len(w), axis=0)
            batch[:, k] = w
            scores = simplex_qualities(batch)
            best = int(np.argmin(scores))
            if scores[best] < q:
                pick[k], q, moved = best, float(scores[best]), True
                current[k] = w[best]
        if not moved:
            break
    return pick, q


def tolerance_headroom(
    result,
    surface,
    *,
    multiples=DEFAULT_MULTIPLES,
    spacing: float | None = None,
    per_disc: int = 1500,
    starts: int = 16,
    rounds: int = 12,
    seed: int = 0,
) -> Headroom:
    """The least quality found with each finger within each radius of its aim point.

    Parameters
    ----------
    result : icr.IcrResult
        A result with aim points and a tolerance (face coverage).
    surface : icr.ContactSurface
        Its analysed surface (:func:`icr.load_analysed_surface`).
    multiples : sequence of float
        Radii as multiples of the tolerance, each > 0.
    spacing : float, optional
        Edge length the surface about each aim point is split to, metres (default: a tenth of
        the tolerance).
    per_disc : int
        Points of each disc the search chooses among, at most.
    starts, rounds : int
        Random placements the descent starts from, and its passes over the fingers at most.
    seed : int

    Raises
    ------
    ParameterError
        The result states no tolerance, or an argument is out of range.
    """
    from .quality import simplex_qualities
    from .result_audit import StatedWrenches, accepted_floor, qhull_quality

    if result.aim_points is None or result.tolerance is None:
        raise ParameterError(
            "the result states no positioning tolerance (centroid coverage): compute it with "
            "--coverage face"
        )
    if result.tolerance.get("min_m") is None:
        raise ParameterError(
            "the result's tolerance is unbounded (no region has a boundary): nothing to widen"
        )
    if len(result.aim_points) != 7:
        raise ParameterError(
            f"the headroom search scores seven-finger grasps; this result has "
            f"{len(result.aim_points)} fingers"
        )
    tolerance = float(result.tolerance["min_m"])
    multiples = [float(m) for m in multiples]
    if not multiples or not all(np.isfinite(m) and m > 0 for m in multiples):
        raise ParameterError(f"multiples must be positive and finite; got {multiples}")
    multiples = sorted(multiples)
    for name, value in (("per_disc", per_disc), ("starts", starts)):
        if int(value) < 1:
            raise ParameterError(f"{name} must be at least 1; got {value}")
    if not tolerance > 0:
        raise ParameterError(f"the result's tolerance is {tolerance} m: nothing to widen")
    rng = np.random.default_rng(seed)
    wrenches_at = StatedWrenches(surface)
    aims = np.asarray(result.aim_points, dtype=float)
    aim_faces = _aim_faces(surface.mesh, result.regions, aims)
    aim_wrenches = wrenches_at(aims, aim_faces)
    limit = multiples[-1] * tolerance
    spacing = tolerance / 10 if spacing is None else float(spacing)
    if not spacing > 0:
        raise ParameterError(f"spacing must be positive; got {spacing}")
    discs, discs_faces = [], []
    for a, aim_face in zip(aims, aim_faces, strict=True):
        points, faces, dist = _disc_points(surface.mesh, aim_face, a, limit, spacing, _MAX_FACES)
        w = wrenches_at(points, faces) if len(points) else np.zeros((0, 6))
        discs.append((points, w, dist))
        discs_faces.append(faces)
    floor = accepted_floor(result.min_quality)
    rows, bound_m = [], None
    for m in multiples:
        radius = m * tolerance
        cands, where = [], []
        for k, (points, w, dist) in enumerate(discs):
            inside = np.flatnonzero(dist <= radius)
            if len(inside) > per_disc:
                inside = rng.choice(inside, size=int(per_disc), replace=False)
            # the aim point itself is always a choice: the descent may leave a finger there
            cands.append(np.vstack([aim_wrenches[k][None], w[inside]]))
            where.append(
                (
                    np.vstack([aims[k][None], points[inside]]),
                    np.concatenate([[aim_faces[k]], discs_faces[k][inside]]),
                )
            )
        alone = np.empty(len(cands))
        for k, w in enumerate(cands):
            batch = np.repeat(aim_wrenches[None], len(w), axis=0)
            batch[:, k] = w
            alone[k] = float(simplex_qualities(batch).min())
        # each start's end judged by qhull: simplex_qualities scores 0 for every grasp that is
        # not force closure and for ill-conditioned ones, which need not be the least
        least, least_pick = np.inf, [0] * len(cands)
        for s in range(int(starts)):
            start = [0] * len(cands) if s == 0 else [int(rng.integers(len(w))) for w in cands]
            pick, _ = _descend(cands, start, int(rounds))
            q = qhull_quality(np.stack([w[i] for w, i in zip(cands, pick, strict=True)]))
            if q < least:
                least, least_pick = q, pick
        rows.append(
            HeadroomRow(
                radius,
                least,
                alone,
                np.stack([p[i] for (p, _), i in zip(where, least_pick, strict=True)]),
                np.array([f[i] for (_, f), i in zip(where, least_pick, strict=True)]),
            )
        )
        if rows[-1].least_quality < floor:
            bound_m = radius
            break
    return Headroom(tolerance, float(result.min_quality), tuple(rows), bound_m)
