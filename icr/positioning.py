"""Positioning tolerance of independent contact regions, and the points to aim at.

With ``coverage="face"`` every point of every region face carries the guarantee, so a finger
may land anywhere inside its region. A region's tolerance about a point ``x`` inside it is the
radius of a disc, measured across the surface, around ``x`` that lies inside the region: any
surface path from ``x`` that leaves the region crosses one of its boundary edges, and is at
least as long as the straight segment from ``x`` to where it crosses. So the Euclidean distance
from ``x`` to the region's boundary edges (edges of only one region face) is a lower bound of
that radius: it never overstates, and it is exact on flat regions.

The aim point of a region is the point of it farthest from its boundary in that sense: the
point a robot should aim each finger at. It is searched over the region's face centroids and
vertices, then over a grid of 91 points on each face about the best eight of them (the farthest
point is where three boundary edges are equally far, inside a face; on the drill's regions,
8 mm fingertips, the grid put the aim points 0 to 0.14 mm farther from the boundary). Every
value is a true distance of a point of the region, so the search may miss the farthest point
by a grid step but never overstates. The grasp's tolerance is the smallest over its fingers.

Fingertips must also miss each other. On a surface of fingertip centres two spheres of radius
``r`` overlap exactly when their centres are closer than ``2 r``; fingers that each miss their
aim point by at most ``t`` keep their centres at least ``d - 2 t`` apart, ``d`` the least
distance between two aim points. So the tolerance is also at most ``(d - 2 r) / 2`` (zero when
the aim points themselves are closer than ``2 r``): on the robosuite can (6.4 mm fingertips)
the tolerance objective's regions, before this bound, put two aim points 11.1 mm apart, and
fingertips aimed there overlapped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .arrays import distinct

_EXACT_CANDIDATES = 32  # candidates whose distance is computed exactly after the screen
_FINE_AROUND = 8  # best candidates about which the faces are searched finely
_FINE_DIVISIONS = 12  # ... at points of this barycentric grid on each face
_FINE_EXACT = 256  # fine points whose distance is computed exactly, at most
_FINE_GRID = (
    np.array(
        [
            (i, j, _FINE_DIVISIONS - i - j)
            for i in range(_FINE_DIVISIONS + 1)
            for j in range(_FINE_DIVISIONS + 1 - i)
        ],
        dtype=float,
    )
    / _FINE_DIVISIONS
)


@dataclass(frozen=True)
class AimPoints:
    """Where to aim each finger, and how far it may miss.

    Attributes
    ----------
    points : (k, 3) float, metres
        Aim point of each region, on the analysed surface.
    faces : (k,) int
        A region face containing each aim point.
    radii : (k,) float, metres
        Distance from each aim point to its region's boundary (a lower bound of the geodesic
        one); ``inf`` for a region without boundary.
    finger_radius : float, metres
        Radius of the fingertips centred on the analysed surface (0: point contacts).
    """

    points: np.ndarray
    faces: np.ndarray
    radii: np.ndarray
    finger_radius: float = 0.0

    @property
    def apart(self) -> float:
        """The largest miss that keeps every two fingertips apart, ``(d - 2 r) / 2`` for aim
        points at least ``d`` apart, at least 0 (metres); ``inf`` for point contacts."""
        if self.finger_radius <= 0 or len(self.points) < 2:
            return np.inf
        d = np.linalg.norm(self.points[:, None] - self.points[None], axis=2)
        d[np.diag_indices(len(d))] = np.inf
        return max(0.5 * float(d.min()) - self.finger_radius, 0.0)

    @property
    def region_radius(self) -> float:
        """The smallest distance from an aim point to its region's boundary (metres)."""
        return float(self.radii.min())

    @property
    def min_radius(self) -> float:
        """Each finger may miss its aim point by up to this (metres): it stays in its region
        and clear of the other fingertips."""
        return min(self.region_radius, self.apart)

    def to_dict(self) -> dict:
        finite = [float(r) if np.isfinite(r) else None for r in self.radii]
        low, apart = self.min_radius, self.apart
        return {
            "radii_m": finite,
            "min_m": low if np.isfinite(low) else None,
            "apart_m": apart if np.isfinite(apart) else None,
        }


def aim_contacts(surface, aims: AimPoints) -> tuple[dict, ...]:
    """Where each finger aimed at its aim point touches the object, and the direction it
    pushes: ``{"point", "normal", "centre": (x, y, z), "face": int}`` per finger, metres.

    With fingertips the aim point ``x`` is the fingertip's centre: it touches the object at
    its nearest point ``p`` (libigl, exact), pushing along ``n = (p - x) / |p - x|``, on
    object face ``face`` (the faces ``contact_patches`` index); ``centre = p - r n`` is where
    the centre is when the sphere touches there, ``x`` moved along ``n``: the analysed faces
    are chords of the curved surface of centres, so ``x`` may lie inside it (by 0.28 mm, 3.5 %
    of the radius, at an aim point on the box's rounded edge, 8 mm fingertips). With point
    contacts the aim point is the contact and the centre, ``n`` its face's inward normal and
    ``face`` that face of the analysed surface.
    """
    points = np.asarray(aims.points, dtype=float).reshape(-1, 3)
    if surface.kind == "fingertip":
        from .fingertip_field import fingertip_contacts

        faces, near, normals, _ = fingertip_contacts(surface.base.mesh, points)
        centres = near - float(surface.finger_radius) * normals
    else:
        faces = np.asarray(aims.faces, dtype=np.int64)
        near, normals = points, np.asarray(surface.normals, dtype=float)[faces]
        centres = points
    return tuple(
        {
            "point": tuple(float(x) for x in p),
            "normal": tuple(float(x) for x in n),
            "centre": tuple(float(x) for x in c),
            "face": int(f),
        }
        for p, n, c, f in zip(near, normals, centres, faces, strict=True)
    )


def _segment_distances(x, a, b) -> np.ndarray:
    """Distances from points ``x`` to segments ``a``-``b``, all ``(..., 3)`` broadcast
    together, ``(...)``."""
    ab = b - a
    ax = x - a
    t = np.clip(np.einsum("...d,...d->...", ax, ab) / np.einsum("...d,...d->...", ab, ab), 0, 1)
    return np.linalg.norm(ax - t[..., None] * ab, axis=-1)


def _point_segment_distances(points, a, b) -> np.ndarray:
    """Distances from each of ``points`` (m, 3) to each segment ``a[k]``-``b[k]``, ``(m, b)``."""
    return _segment_distances(points[:, None, :], a[None], b[None])


def boundary_edges(surface, region) -> np.ndarray:
    """Vertex pairs of the edges that only one face of ``region`` has, ``(b, 2) int``."""
    mesh = surface.mesh
    face_edges = np.asarray(mesh.faces_unique_edges)
    ids, counts = np.unique(face_edges[np.asarray(region, dtype=np.int64)], return_counts=True)
    return np.asarray(mesh.edges_unique)[ids[counts == 1]]


def boundary_distance(surface, point, region) -> float:
    """Euclidean distance from ``point`` to the boundary edges of ``region`` (``inf`` if none)."""
    seg = boundary_edges(surface, region)
    if seg.size == 0:
        return np.inf
    verts = np.asarray(surface.mesh.vertices)
    point = np.asarray(point, dtype=float)[None]
    return float(_point_segment_distances(point, verts[seg[:, 0]], verts[seg[:, 1]]).min())


def region_tolerances(surface, seed_faces, regions) -> np.ndarray:
    """Tolerance radius (m) of each region around the centroid of its seed face.

    Parameters
    ----------
    surface : ContactSurface
    seed_faces : (k,) int
        The grasp's faces.
    regions : sequence of sequences of int
        Face indices of each region (each containing its seed face).

    Returns
    -------
    radii : (k,) float, metres
        ``inf`` for a region without boundary (the whole of a closed surface).
    """
    return np.array(
        [
            boundary_distance(surface, surface.points[seed], region)
            for seed, region in zip(seed_faces, regions, strict=True)
        ]
    )


@dataclass(frozen=True)
class _Candidates:
    """Points of one region that may be its aim point, with lower bounds of their distances to
    its boundary (exact for the best few) and the boundary's edges."""

    points: np.ndarray
    faces: np.ndarray
    radii: np.ndarray
    a: np.ndarray
    b: np.ndarray


def _screened(points, a, b, lengths, step, most, *, every_contender: bool = False):
    """Lower bounds of the distances from ``points`` to the segments ``a``-``b``: the distance
    to samples spaced at most ``step`` along every segment, less half their spacing. The
    ``most`` best bounds are then measured exactly, or with ``every_contender`` the points that
    may be the farthest first (their distance to a sample, an upper bound, above the best lower
    bound), ``most`` at most; returns ``(lower, exact)``, ``exact`` the indices measured."""
    counts = np.maximum(1, np.ceil(lengths / step).astype(int))
    rep = np.repeat(np.arange(len(a)), counts)
    first = np.cumsum(counts) - counts
    t = (np.arange(counts.sum()) - first[rep] + 0.5) / counts[rep]  # (j + 0.5) / c on each
    samples = a[rep] + t[:, None] * (b - a)[rep]
    spacing = float((lengths / counts).max())
    tree = cKDTree(samples)
    upper, _ = tree.query(points, workers=-1)  # every core: bit for bit the same
    lower = np.maximum(upper - spacing / 2, 0.0)
    exact = np.argsort(-lower)[:most]
    if every_contender:
        maybe = np.flatnonzero(upper >= lower.max())
        first = maybe[np.argsort(-upper[maybe])[:most]]
        exact = np.concatenate([first, exact[~np.isin(exact, first)]])[:most]
    # the nearest segment's nearest point lies within `upper` of the point and within half the
    # spacing of one of that segment's samples: only segments with a sample within
    # upper + spacing / 2 are measured
    balls = tree.query_ball_point(points[exact], upper[exact] * (1 + 1e-9) + spacing / 2)
    sizes = np.array([len(x) for x in balls])
    owner = np.repeat(np.arange(len(exact)), sizes)
    seg = rep[np.concatenate(balls).astype(np.int64)]
    gap = _segment_distances(points[exact][owner], a[seg], b[seg])
    lower[exact] = np.minimum.reduceat(gap, np.concatenate([[0], np.cumsum(sizes)[:-1]]))
    return lower, exact


def _region_candidates(surface, region, within_faces: bool = True) -> _Candidates:
    """The centroids and vertices of the region's faces, and (``within_faces``) grid points on
    the faces about the best of them, the farthest from its boundary first."""
    region = np.asarray(region, dtype=np.int64)
    verts = np.asarray(surface.mesh.vertices)
    faces = np.asarray(surface.mesh.faces)[region]
    seg = boundary_edges(surface, region)
    if seg.size == 0:
        empty = np.empty((0, 3))
        return _Candidates(surface.points[region[:1]], region[:1], np.array([np.inf]), empty, empty)
    # candidates: the centroids, then the vertices, of the region's faces
    cand = np.vstack([surface.points[region], verts[faces[:, 0]]])
    owner = np.concatenate([region, region])
    a, b = verts[seg[:, 0]], verts[seg[:, 1]]
    lengths = np.linalg.norm(b - a, axis=1)
    step = max(float(np.median(lengths)), 1e-12)
    lower, top = _screened(cand, a, b, lengths, step, _EXACT_CANDIDATES)
    if not within_faces:
        first = int(top[np.argmax(lower[top])])
        order = np.concatenate([[first], np.delete(np.arange(len(cand)), first)])
        return _Candidates(cand[order], owner[order], lower[order], a, b)
    # then points spread finely over the faces about the best few (the farthest point is where
    # three boundary edges are equally far, rarely a centroid or a corner), screened against
    # samples as fine as their grid and measured exactly wherever they may be the farthest
    best = cand[top[np.argsort(-lower[top])[:_FINE_AROUND]]]
    tri = verts[faces]
    reach = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    centre = surface.points[region]
    about = np.flatnonzero(
        (np.linalg.norm(centre[:, None] - best[None], axis=2) <= 1.5 * reach[:, None]).any(axis=1)
    )
    fine = np.einsum("gk,fkd->fgd", _FINE_GRID, tri[about]).reshape(-1, 3)
    fine_step = min(step, float(reach[about].max()) / _FINE_DIVISIONS)
    fine_lower, fine_top = _screened(
        fine, a, b, lengths, fine_step, _FINE_EXACT, every_contender=True
    )
    cand = np.vstack([cand, fine])
    owner = np.concatenate([owner, np.repeat(region[about], len(_FINE_GRID))])
    lower = np.concatenate([lower, fine_lower])
    exact = np.concatenate([top, len(lower) - len(fine_lower) + fine_top])
    first = int(exact[np.argmax(lower[exact])])  # the farthest, first
    order = np.concatenate([[first], np.delete(np.arange(len(cand)), first)])
    return _Candidates(cand[order], owner[order], lower[order], a, b)


def _kept_apart(found, finger_radius: float, rounds: int = 64) -> list[int]:
    """Which candidate of each region to aim at so that the tolerance, fingertips' clearance
    included (:attr:`AimPoints.min_radius`), is largest: each region's farthest candidate, then
    while two aim points are what bounds it, the one of them whose move raises it most moves to
    another of its candidates (coordinate ascent; every value compared is a true bound)."""
    choice = [0] * len(found)
    k = len(found)

    def pair_terms(points):
        d = np.linalg.norm(points[:, None] - points[None], axis=2)
        d[np.diag_indices(k)] = np.inf
        return 0.5 * d - finger_radius

    for _ in range(rounds):
        points = np.array([c.points[i] for c, i in zip(found, choice, strict=True)])
        radii = np.array([c.radii[i] for c, i in zip(found, choice, strict=True)])
        pairs = pair_terms(points)
        value = min(float(radii.min()), float(pairs.min()))
        if float(pairs.min()) >= float(radii.min()):
            break  # a region's own boundary bounds it: no move can help
        i, j = np.unravel_index(np.argmin(pairs), pairs.shape)
        best = (value, None, None)
        for m in (int(i), int(j)):
            others = np.delete(np.arange(k), m)
            rest = min(
                float(radii[others].min()),
                float(pairs[np.ix_(others, others)].min()) if k > 2 else np.inf,
            )
            c = found[m]
            apart = 0.5 * np.linalg.norm(c.points[:, None] - points[others][None], axis=2).min(
                axis=1
            )
            got = np.minimum(np.minimum(c.radii, apart - finger_radius), rest)
            n = int(np.argmax(got))
            if got[n] > best[0] * (1 + 1e-9) + 1e-15:
                best = (float(got[n]), m, n)
        if best[1] is None:
            break
        choice[best[1]] = best[2]
    return choice


def aim_points(surface, regions, *, within_faces: bool = True) -> AimPoints:
    """Aim point of every region and the tolerance about it.

    Parameters
    ----------
    surface : ContactSurface
        The surface the regions index.
    regions : sequence of sequences of int
    within_faces : bool
        Search the faces about the best centroids and corners finely (the default). Without it
        only centroids and corners are candidates: what the search for wide regions compares,
        as it measures thousands of region sets (:mod:`icr.widening`).

    Returns
    -------
    AimPoints
    """
    finger_radius = float(surface.finger_radius) if surface.kind == "fingertip" else 0.0
    found = [_region_candidates(surface, r, within_faces) for r in regions]
    choice = [0] * len(found)
    if finger_radius > 0 and len(found) > 1:
        choice = _kept_apart(found, finger_radius)
    radii = []
    for c, i in zip(found, choice, strict=True):
        exact = np.inf
        if c.a.size:
            exact = float(_point_segment_distances(c.points[i : i + 1], c.a, c.b).min())
        radii.append(exact)
    return AimPoints(
        points=np.array([c.points[i] for c, i in zip(found, choice, strict=True)]).reshape(-1, 3),
        faces=np.array([c.faces[i] for c, i in zip(found, choice, strict=True)], dtype=np.int64),
        radii=np.array(radii, dtype=float),
        finger_radius=finger_radius,
    )


@dataclass(frozen=True)
class Clearance:
    """How close two regions come to each other.

    Attributes
    ----------
    pair : (int, int)
        The two regions nearest each other.
    upper, lower : float, metres
        Bounds of the least distance between the points of two regions: ``upper`` is the least
        distance between the faces' vertices of ``pair`` (points of both regions, so their least
        distance is at most that); ``lower`` bounds every pair of regions from below, the larger
        of the least vertex distance less the longest edge of each region's faces (every point
        of a face lies within its longest edge of one of its vertices) and the gap between the
        two regions along the line of their aim points (or of their vertices' means): points
        ``x``, ``y`` of the two have ``|y - x| >= (y - x) . u`` for a unit ``u``.
    """

    pair: tuple[int, int]
    upper: float
    lower: float


def _vertices_and_edges(surface, regions):
    """Each region's distinct vertices ``(v_i, 3)`` and its faces' longest edge (metres)."""
    verts = np.asarray(surface.mesh.vertices)
    tris = np.asarray(surface.mesh.faces)
    points, edges = [], []
    for region in regions:
        faces = tris[np.asarray(region, dtype=np.int64)]
        points.append(verts[distinct(faces)])
        tri = verts[faces]
        edges.append(float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max()))
    return points, edges


def _gap_along(points_i, points_j, u) -> float:
    """The least of ``(y - x) . u`` over ``x`` of ``points_i`` and ``y`` of ``points_j``: a
    lower bound of the distance between any point of the hull of one and of the other."""
    return float((points_j @ u).min() - (points_i @ u).max())


def _direction(a, b) -> np.ndarray:
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    n = float(np.linalg.norm(d))
    return d / n if n > 0 else d


def region_clearance(surface, regions, aims=None) -> Clearance | None:
    """The two regions that come nearest each other, with bounds of how near (:class:`Clearance`):
    on a surface of fingertip centres, fingertips of radius ``r`` centred in two regions can
    overlap only if ``lower < 2 r``, and do for some placements if ``upper < 2 r``. ``aims``:
    the regions' aim points ``(k, 3)``, whose lines give the gap bound (:func:`separated_regions`
    cuts regions apart along them). None for fewer than two regions.

    Pairs are taken nearest first by their bounding spheres; a pair whose vertices all lie
    farther apart than both the least distance found and the lower bound (plus the two longest
    edges), by a margin of :data:`_CAP_MARGIN` beyond rounding, can change neither, and its
    nearest-vertex search stops there: the pair and both bounds are those of searching every
    pair whole, ties (the first pair in index order) included."""
    if len(regions) < 2:
        return None
    points, edges = _vertices_and_edges(surface, regions)
    mid = np.array([p.mean(axis=0) for p in points])  # the bounding spheres' centres
    centres = mid if aims is None else np.asarray(aims, dtype=float)
    trees = [cKDTree(p) for p in points]
    reach = [float(np.linalg.norm(p - c, axis=1).max()) for p, c in zip(points, mid, strict=True)]
    pairs = [(i, j) for i in range(len(regions)) for j in range(i + 1, len(regions))]
    apart = {}  # no two vertices of the pair are nearer than this (less the margin)
    for i, j in pairs:
        centres_apart = float(np.linalg.norm(mid[i] - mid[j]))
        scale = centres_apart + reach[i] + reach[j]
        apart[(i, j)] = centres_apart - reach[i] - reach[j] - _CAP_MARGIN * scale
    best, lower = None, np.inf
    for i, j in sorted(pairs, key=lambda ij: apart[ij]):
        cap = max(np.inf if best is None else best[0], lower + edges[i] + edges[j])
        cap *= 1 + _CAP_MARGIN
        if apart[(i, j)] > cap:
            continue
        d = _nearest_within(trees[j], points[i], cap)
        if not np.isfinite(d):
            continue  # every vertex pair beyond both bounds: changes neither
        if best is None or (d, i, j) < best:
            best = (d, i, j)
        gap = _gap_along(points[i], points[j], _direction(centres[i], centres[j]))
        lower = min(lower, max(d - edges[i] - edges[j], gap, 0.0))
    d, i, j = best
    return Clearance((i, j), d, lower)


_CAP_MARGIN = 1e-9
"""Relative margin of the clearance searches' caps: a distance beyond a cap by this much is
beyond it whatever the rounding of the sums compared with it (about 1e-16 of them)."""


def _nearest_within(tree, points, cap=np.inf) -> float:
    """The least distance from ``points`` to the points of ``tree``, exactly where it is at
    most ``cap``; ``inf`` where every point is farther (the search stops at ``cap``)."""
    bound = np.nextafter(cap, np.inf) if np.isfinite(cap) else np.inf
    return float(tree.query(points, distance_upper_bound=bound)[0].min())


def clearance_beside_seeds(surface, regions, aims=None) -> Clearance | None:
    """:func:`region_clearance` of the regions without their first faces (the grasp's, which
    :func:`separated_regions` never cuts; a region of one face keeps it)."""
    return region_clearance(surface, [f[1:] if len(f) > 1 else f for f in regions], aims)


def separated_regions(surface, regions, aim_points_, seeds=()) -> tuple[tuple, int]:
    """Regions cut apart so that fingertips centred anywhere in two of them never overlap:
    ``(regions, faces removed)``.

    On a surface of fingertip centres, spheres of radius ``r`` overlap when their centres come
    closer than ``2 r``. For two regions ``i``, ``j`` that come that close, with aim points
    ``a_i``, ``a_j`` (``d_ij`` apart, unit ``u`` from ``a_i`` to ``a_j``, midpoint ``m``),
    region ``i`` keeps only the faces whose corners all lie on its side of the plane
    ``(x - m) . u = -r`` and region ``j`` those beyond ``(x - m) . u = r``: faces are the hulls
    of their corners, so every two points ``x``, ``y`` of the kept faces have
    ``|y - x| >= (y - x) . u >= 2 r``. Removing faces keeps the guarantee (any grasp of the cut
    regions is one of the regions'), and the tolerance discs about the aim points are kept
    whole (Euclidean), since a miss ``t <= (d - 2 r) / 2`` (:attr:`AimPoints.apart`) keeps
    ``(x - m) . u <= t - d_ij / 2 <= -r``; a face crossing the plane inside such a disc's
    surface reach may go, so measure the tolerance again on the cut regions. ``seeds``: a face
    per region that stays (the grasp's; region ``i`` starts with it), even when it crosses a
    plane. Regions of a surface without fingertips come back as they are.
    """
    r = float(surface.finger_radius) if surface.kind == "fingertip" else 0.0
    out = [np.asarray(f, dtype=np.int64) for f in regions]
    if r <= 0 or len(out) < 2:
        return tuple(tuple(int(f) for f in x) for x in out), 0
    aims = np.asarray(aim_points_, dtype=float)
    tri = np.asarray(surface.mesh.triangles)
    keep = [np.ones(len(x), dtype=bool) for x in out]
    seed_of = list(seeds) + [None] * (len(out) - len(seeds))
    points, edges = _vertices_and_edges(surface, out)
    trees = [cKDTree(x) for x in points]
    for i in range(len(out)):
        for j in range(i + 1, len(out)):
            cap = (2 * r + edges[i] + edges[j]) * (1 + _CAP_MARGIN)
            near = _nearest_within(trees[j], points[i], cap)  # inf: beyond the cap
            if near - edges[i] - edges[j] >= 2 * r:
                continue  # too far apart for fingertips to meet
            u = _direction(aims[i], aims[j])
            m = 0.5 * (aims[i] + aims[j])
            # corners' positions along u, relative to the midpoint: (faces, 3)
            si = (tri[out[i]] - m) @ u
            sj = (tri[out[j]] - m) @ u
            if si.max() <= -r and sj.min() >= r:
                continue  # apart already along this line
            if float(np.linalg.norm(aims[j] - aims[i])) <= 2 * r:
                continue  # aim points too close to cut between (the tolerance is nil)
            keep[i] &= si.max(axis=1) <= -r
            keep[j] &= sj.min(axis=1) >= r
    removed = 0
    for k, x in enumerate(out):
        if seed_of[k] is not None:
            keep[k] |= x == int(seed_of[k])
        removed += int((~keep[k]).sum())
        out[k] = x[keep[k]]
    return tuple(tuple(int(f) for f in x) for x in out), removed
