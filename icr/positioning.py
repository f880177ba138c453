"""Positioning tolerance of independent contact regions.

With ``coverage="face"`` every point of every region face carries the guarantee, so a finger
may land anywhere inside its region. The tolerance of region ``i`` is the radius of a
geodesic disc around its grasp point (the centroid of the grasp face) that lies inside the
region: here the Euclidean distance from the point to the region's boundary, a lower bound of
the largest such radius (a surface path from the point across the boundary is at least as
long as the straight line to where it crosses), and exact on flat regions. The grasp's
tolerance is the smallest over its fingers: each finger may miss its point by up to that.
"""

from __future__ import annotations

import numpy as np


def _segment_distances(point, a, b) -> np.ndarray:
    """Distances from ``point`` to the segments ``a[k]``-``b[k]``."""
    ab = b - a
    t = np.clip(np.einsum("kd,kd->k", point - a, ab) / np.einsum("kd,kd->k", ab, ab), 0, 1)
    return np.linalg.norm(a + t[:, None] * ab - point, axis=1)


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
    mesh = surface.mesh
    face_edges = np.asarray(mesh.faces_unique_edges)  # (n, 3) ids into edges_unique
    edges = np.asarray(mesh.edges_unique)
    verts = np.asarray(mesh.vertices)
    out = np.empty(len(seed_faces))
    for i, (seed, region) in enumerate(zip(seed_faces, regions, strict=True)):
        ids, counts = np.unique(face_edges[np.asarray(region, dtype=np.int64)], return_counts=True)
        boundary = ids[counts == 1]  # edges of only one region face
        if boundary.size == 0:
            out[i] = np.inf
            continue
        seg = edges[boundary]
        out[i] = _segment_distances(surface.points[seed], verts[seg[:, 0]], verts[seg[:, 1]]).min()
    return out
