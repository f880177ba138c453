"""Conforming red-green refinement of triangle meshes: split chosen faces into four without
leaving T-junctions.

A *red* split cuts a face at its three edge midpoints into four (the central child, the medial
triangle, has the face's centroid). A face left with one split edge gets a *green* split: it is
bisected from the midpoint to the opposite corner, and its two halves share every edge with
their neighbours. A face with two or three split edges is split red instead (the closure, which
spreads as far as it must). Every child lies in its face's plane and keeps its winding, so the
contact wrench of every point is unchanged; a mesh whose faces shared edges still does, so
regions grown over edge neighbours cross from split to unsplit faces (trimesh's subdivision
leaves T-junctions there, across which no edge is shared).

A green split moves a face's centroid off every child's; faces whose centroid must remain one
(a grasp's faces, whose wrenches fix the hull) are passed as ``keep`` and split red instead.
"""

from __future__ import annotations

import numpy as np

_EDGES = np.array([[0, 1], [1, 2], [2, 0]])


def unique_edges(faces, n_vertices: int):
    """The distinct edges of triangles, ``(m, 2)`` with ascending ends in lexicographic order,
    and each face's edges ``(k, k + 1)`` as indices into them, ``(n, 3)``; one integer key per
    edge (15 times ``np.unique(axis=0)``'s speed, the same order)."""
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.sort(faces[:, _EDGES], axis=2).reshape(-1, 2)
    keys, inverse = np.unique(edges[:, 0] * n_vertices + edges[:, 1], return_inverse=True)
    return np.stack([keys // n_vertices, keys % n_vertices], axis=1), inverse.reshape(-1, 3)


def split_conforming(vertices, faces, red, keep=None):
    """One level of red-green refinement.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (n, 3) int
        Consistently wound triangles.
    red : (n,) bool
        Faces to split into four.
    keep : (n,) bool, optional
        Faces split red, never green, if any of their edges is split.

    Returns
    -------
    vertices : (v + m, 3) float
        The old vertices, then the midpoints of the split edges.
    faces : (n', 3) int
        Unsplit faces first (in their order), then each split face's children.
    parent : (n',) int
        The old face each new face lies in.
    central : (n,) int
        The new face whose centroid is each old face's: the face itself where unsplit, the
        medial child of a red split, -1 for a green split.
    red : (n,) bool
        The faces split red after the closure.
    """
    verts = np.asarray(vertices, dtype=float)
    tris = np.asarray(faces, dtype=np.int64)
    n = len(tris)
    red = np.asarray(red, dtype=bool).copy()
    keep = np.zeros(n, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    unique, inverse = unique_edges(tris, len(verts))
    while True:
        split = np.zeros(len(unique), dtype=bool)
        split[inverse[red].ravel()] = True
        count = split[inverse].sum(axis=1)
        more = ~red & ((count >= 2) | (keep & (count >= 1)))
        if not more.any():
            break
        red |= more
    cut = np.flatnonzero(split)
    mid_id = np.full(len(unique), -1, dtype=np.int64)
    mid_id[cut] = len(verts) + np.arange(cut.size)
    new_verts = np.vstack([verts, verts[unique[cut]].mean(axis=1)])
    mid = mid_id[inverse]  # (n, 3): midpoint of edge (k, k+1) of each face, or -1
    green = ~red & (count == 1)
    plain = ~red & ~green
    kept = np.flatnonzero(plain)
    r = np.flatnonzero(red)
    a, b, c = tris[r, 0], tris[r, 1], tris[r, 2]
    m01, m12, m20 = mid[r, 0], mid[r, 1], mid[r, 2]
    red_children = np.stack(
        [
            np.stack([a, m01, m20], axis=1),
            np.stack([m01, b, m12], axis=1),
            np.stack([m20, m12, c], axis=1),
            np.stack([m01, m12, m20], axis=1),  # the medial triangle: the face's centroid
        ],
        axis=1,
    ).reshape(-1, 3)
    g = np.flatnonzero(green)
    j = np.argmax(mid[g] >= 0, axis=1)  # the split edge runs from corner j to corner j + 1
    cj, cj1, cj2 = (tris[g, (j + s) % 3] for s in range(3))
    m = mid[g, j]
    green_children = np.stack(
        [np.stack([cj, m, cj2], axis=1), np.stack([m, cj1, cj2], axis=1)], axis=1
    ).reshape(-1, 3)
    new_faces = np.vstack([tris[kept], red_children, green_children]).astype(np.int64)
    parent = np.concatenate([kept, np.repeat(r, 4), np.repeat(g, 2)])
    central = np.full(n, -1, dtype=np.int64)
    central[kept] = np.arange(kept.size)
    central[r] = kept.size + 4 * np.arange(r.size) + 3
    return new_verts, new_faces, parent, central, red
