"""Positioning tolerance of independent contact regions, and the points to aim at.

With ``coverage="face"`` every point of every region face carries the guarantee, so a finger
may land anywhere inside its region. A region's tolerance about a point ``x`` inside it is the
radius of a disc, measured across the surface, around ``x`` that lies inside the region: any
surface path from ``x`` that leaves the region crosses one of its boundary edges, and is at
least as long as the straight segment from ``x`` to where it crosses. So the Euclidean distance
from ``x`` to the region's boundary edges (edges of only one region face) is a lower bound of
that radius: it never overstates, and it is exact on flat regions.

The aim point of a region is the point of it farthest from its boundary in that sense, searched
over the region's face centroids and vertices: the point a robot should aim each finger at.
The grasp's tolerance is the smallest over its fingers.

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

_EXACT_CANDIDATES = 32  # candidates whose distance is computed exactly after the screen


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


def _point_segment_distances(points, a, b) -> np.ndarray:
    """Distances from each of ``points`` (m, 3) to each segment ``a[k]``-``b[k]``, ``(m, b)``."""
    ab = b - a  # (b, 3)
    ap = points[:, None, :] - a[None]  # (m, b, 3)
    t = np.clip(np.einsum("mkd,kd->mk", ap, ab) / np.einsum("kd,kd->k", ab, ab), 0, 1)
    return np.linalg.norm(ap - t[..., None] * ab[None], axis=2)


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


def _region_candidates(surface, region) -> _Candidates:
    """The centroids and vertices of the region's faces, the farthest from its boundary
    first."""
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
    # screen: distance to points spaced at most `step` along every boundary edge, less step / 2,
    # is a lower bound of the distance to the edges; the best few are then measured exactly
    lengths = np.linalg.norm(b - a, axis=1)
    step = max(float(np.median(lengths)), 1e-12)
    counts = np.maximum(1, np.ceil(lengths / step).astype(int))
    t = np.concatenate([(np.arange(c) + 0.5) / c for c in counts])
    rep = np.repeat(np.arange(len(seg)), counts)
    samples = a[rep] + t[:, None] * (b - a)[rep]
    spacing = (lengths / counts)[rep].max()
    near, _ = cKDTree(samples).query(cand)
    lower = np.maximum(near - spacing / 2, 0.0)
    top = np.argsort(-lower)[:_EXACT_CANDIDATES]
    exact = _point_segment_distances(cand[top], a, b).min(axis=1)
    lower[top] = exact
    first = int(top[np.argmax(exact)])  # the farthest, first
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


def aim_points(surface, regions) -> AimPoints:
    """Aim point of every region and the tolerance about it.

    Parameters
    ----------
    surface : ContactSurface
        The surface the regions index.
    regions : sequence of sequences of int

    Returns
    -------
    AimPoints
    """
    finger_radius = float(surface.finger_radius) if surface.kind == "fingertip" else 0.0
    found = [_region_candidates(surface, r) for r in regions]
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
        Bounds of the least distance between their points: ``upper`` is the least distance
        between their faces' vertices (points of both regions, so the least distance is at most
        that), ``lower`` is ``upper`` less the longest edge of each region's faces (every point
        of a face lies within its longest edge of one of its vertices).
    """

    pair: tuple[int, int]
    upper: float
    lower: float


def region_clearance(surface, regions) -> Clearance | None:
    """The two regions that come nearest each other, with bounds of how near (:class:`Clearance`):
    on a surface of fingertip centres, fingertips of radius ``r`` centred in two regions can
    overlap only if ``lower < 2 r``, and do for some placements if ``upper < 2 r``. None for
    fewer than two regions."""
    if len(regions) < 2:
        return None
    verts = np.asarray(surface.mesh.vertices)
    tris = np.asarray(surface.mesh.faces)
    points, edges = [], []
    for region in regions:
        faces = tris[np.asarray(region, dtype=np.int64)]
        points.append(verts[np.unique(faces)])
        tri = verts[faces]
        edges.append(float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max()))
    trees = [cKDTree(p) for p in points]
    best = None
    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            d = float(trees[j].query(points[i])[0].min())
            if best is None or d < best[0]:
                best = (d, i, j)
    d, i, j = best
    return Clearance((i, j), d, max(d - edges[i] - edges[j], 0.0))
