"""What a fingertip centred anywhere on a face of the surface of centres touches, and its wrenches.

A spherical fingertip of radius ``r`` centred at ``x`` on the surface of centres :math:`S_r`
touches the object at its nearest point ``p``, with inward normal ``n = (p - x) / r`` and wrench
``(n, (p - c) x n / lambda)`` (every point of the line through ``p`` along ``n`` gives that
torque). On a triangle mesh ``p`` lies on a *feature*: inside a face ``F`` (then ``n`` is ``F``'s
normal), on an edge (``n`` between the normals of its two faces) or at a vertex (``n`` in the
cone of the normals of the faces around it). In every case the wrench is a convex combination,
up to a positive scale, of the point-contact wrenches ``(n_F, (q - c) x n_F / lambda)`` of the
corners ``q`` of the faces ``F`` around the feature: the torque is bilinear in ``(p, n)``, so
over an edge and the arc of normals between its faces it is extreme at the edge's ends and the
two faces' normals, and a normalised convex combination ``n = sum mu_F n_F / |...|`` only
lengthens a positive reach ``a . w`` (``|sum mu_F n_F| <= 1``).

So the contact wrenches of a face ``f`` of the analysed surface lie in the convex hull of the
point-contact wrenches of the corners of the object faces it *touches*: the faces around the
features touched from ``f``. A zone test passed by those corner wrenches (minus nothing: this is
exact) holds for every real contact of a fingertip centred on ``f``: Algorithm 3's face test on
the object, applied to the faces the fingertip reaches from ``f``. Neither a flat face's normal
nor a bound on its tilt enters (on a 16k-face YCB scan the true normal turns by 4 to 8 degrees
across a 2.5 mm face, which would cost more than the whole quality).

Which features a face touches is found at samples: its three vertices, its three edge
midpoints and its centroid, each with its exact nearest object point (libigl), whose feature is
read from its barycentric coordinates in its face. This is sampled, not proven: a feature
touched only between samples is missed. ``tests/test_fingertip_field.py`` checks with coal, at
random points of random faces, that the feature touched lies among the faces recorded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FEATURE_TOL = 1e-7
"""A barycentric coordinate below this puts the nearest point on the face's edge (two below:
at its vertex); libigl's nearest points on an edge carry rounding of about 1e-15."""


@dataclass(frozen=True)
class ContactSets:
    """The object faces a fingertip touches from each face of a surface of centres.

    Attributes
    ----------
    touched : (f, k) int
        Object faces around the features touched from each face, padded with -1.
    centroid_contacts : (f, 3) float, metres
        Object point touched from each face's centroid.
    centroid_normals : (f, 3) float
        Inward contact normal there.
    """

    touched: np.ndarray
    centroid_contacts: np.ndarray
    centroid_normals: np.ndarray

    @property
    def sizes(self) -> np.ndarray:
        """Number of object faces touched from each face, ``(f,) int``."""
        return (self.touched >= 0).sum(axis=1)


def _barycentric(points, triangles):
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    e1, e2, q = b - a, c - a, points - a
    d11 = np.einsum("md,md->m", e1, e1)
    d12 = np.einsum("md,md->m", e1, e2)
    d22 = np.einsum("md,md->m", e2, e2)
    q1 = np.einsum("md,md->m", q, e1)
    q2 = np.einsum("md,md->m", q, e2)
    det = d11 * d22 - d12**2
    v = (d22 * q1 - d12 * q2) / det
    w = (d11 * q2 - d12 * q1) / det
    return np.stack([1 - v - w, v, w], axis=1)


def feature_faces(object_mesh, points, faces) -> np.ndarray:
    """Faces around the feature (face, edge or vertex) on which each point lies.

    Parameters
    ----------
    object_mesh : trimesh.Trimesh
    points : (s, 3) float
        Points on the mesh (nearest points).
    faces : (s,) int
        The face each lies on.

    Returns
    -------
    around : (s, d) int
        Padded with -1.
    """
    tris = np.asarray(object_mesh.faces)
    vf = np.asarray(object_mesh.vertex_faces)  # (v, d) padded with -1
    faces = np.asarray(faces, dtype=np.int64)
    bary = _barycentric(np.asarray(points, float), np.asarray(object_mesh.vertices)[tris[faces]])
    small = bary < FEATURE_TOL
    n_small = small.sum(axis=1)
    d = vf.shape[1]
    out = np.full((len(faces), d), -1, dtype=np.int64)
    out[:, 0] = faces
    # at a vertex: every face around it
    at_vertex = np.flatnonzero(n_small >= 2)
    if at_vertex.size:
        corner = np.argmax(~small[at_vertex], axis=1)  # the one coordinate not small
        out[at_vertex] = vf[tris[faces[at_vertex], corner]]
    # on an edge: the faces that have both its ends
    on_edge = np.flatnonzero(n_small == 1)
    if on_edge.size:
        opposite = np.argmax(small[on_edge], axis=1)
        ends = tris[faces[on_edge]][
            np.arange(on_edge.size)[:, None], (opposite[:, None] + [1, 2]) % 3
        ]
        fa, fb = vf[ends[:, 0]], vf[ends[:, 1]]
        shared = (fa[:, :, None] == fb[:, None, :]).any(axis=2) & (fa >= 0)
        out[on_edge] = np.where(shared, fa, -1)
    return out


# further samples inside each face (barycentric), beside its vertices, edge midpoints and centroid
_INNER = (
    np.array(
        [(4, 1, 1), (1, 4, 1), (1, 1, 4), (1, 2.5, 2.5), (2.5, 1, 2.5), (2.5, 2.5, 1)], dtype=float
    )
    / 6
)


def _coplanar_ring(object_mesh, touched) -> np.ndarray:
    """Each row with the object faces that share a vertex with one of its faces and lie in that
    face's plane (the pieces of one face of a refined mesh: no other normal, so no wider cone),
    padded with -1."""
    tris = np.asarray(object_mesh.faces)
    vf = np.asarray(object_mesh.vertex_faces)
    normals = np.asarray(object_mesh.face_normals)
    rows = []
    width = 0
    for t in touched:
        t = t[t >= 0]
        cand = vf[tris[t]]  # (k, 3, d) faces around each touched face's corners
        n = normals[np.maximum(cand, 0)]  # (k, 3, d, 3)
        same = np.einsum("kvdx,kx->kvd", n, normals[t]) > 1 - 1e-12
        cand = np.where(same & (cand >= 0), cand, -1)
        ring = np.unique(np.concatenate([t, cand.ravel()]))
        ring = ring[ring >= 0]
        rows.append(ring)
        width = max(width, len(ring))
    out = np.full((len(touched), width), -1, dtype=np.int64)
    for k, ring in enumerate(rows):
        out[k, : len(ring)] = ring
    return out


def contact_sets(
    object_mesh,
    vertices,
    faces,
    *,
    vertex_contacts=None,
    vertex_contact_faces=None,
    inner=_INNER,
    coplanar: bool = True,
) -> ContactSets:
    """The object faces touched by fingertips centred on each of the given faces.

    Parameters
    ----------
    object_mesh : trimesh.Trimesh
        The object.
    vertices : (v, 3) float, metres
    faces : (f, 3) int
        Faces of (an approximation of) the surface of fingertip centres.
    vertex_contacts, vertex_contact_faces : optional
        Nearest object points of the vertices and their faces, when known.
    inner : (s, 3) float
        Barycentric samples inside each face, beside its vertices, edge midpoints and centroid.
    coplanar : bool
        Add the object faces in the plane of a touched face that share a vertex with it (the
        other pieces of a refined face). Without it, 12 of 5,000 random centres on the
        knight's usable faces (4 mm fingertips) touched a face the samples missed, all of
        them sharing a vertex with a recorded one; adding every such face removed the misses
        but its wider cone of normals left no grasp a face guarantee, so only the coplanar
        ones are added.

    Returns
    -------
    ContactSets
    """
    import igl

    verts = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    ov = np.asarray(object_mesh.vertices, dtype=np.float64)
    of = np.asarray(object_mesh.faces, dtype=np.int64)
    if vertex_contacts is None:
        _, vertex_contact_faces, vertex_contacts = igl.point_mesh_squared_distance(verts, ov, of)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1, 3)
    tri = verts[faces]
    inner_points = np.einsum("sk,fkd->fsd", inner, tri).reshape(-1, 3)
    queries = np.vstack([verts[unique].mean(axis=1), tri.mean(axis=1), inner_points])
    _, which, near = igl.point_mesh_squared_distance(queries, ov, of)
    m = len(unique)
    around_vertex = feature_faces(object_mesh, vertex_contacts, vertex_contact_faces)
    around_query = feature_faces(object_mesh, near, which)
    nf = len(faces)
    per_face = np.concatenate(
        [
            around_vertex[faces].reshape(nf, -1),
            around_query[inverse].reshape(nf, -1),
            around_query[m : m + nf],
            around_query[m + nf :].reshape(nf, -1),
        ],
        axis=1,
    )
    # unique per row, -1 last
    per_face = np.sort(np.where(per_face < 0, np.iinfo(np.int64).max, per_face), axis=1)
    dup = np.zeros_like(per_face, dtype=bool)
    dup[:, 1:] = per_face[:, 1:] == per_face[:, :-1]
    per_face[dup] = np.iinfo(np.int64).max
    per_face = np.sort(per_face, axis=1)
    width = int((per_face < np.iinfo(np.int64).max).sum(axis=1).max())
    touched = per_face[:, :width]
    touched[touched == np.iinfo(np.int64).max] = -1
    if coplanar:
        touched = _coplanar_ring(object_mesh, touched)
    cent = near[m : m + len(faces)]
    gap = cent - verts[faces].mean(axis=1)
    normals = gap / np.maximum(np.linalg.norm(gap, axis=1, keepdims=True), 1e-300)
    return ContactSets(touched=touched, centroid_contacts=cent, centroid_normals=normals)
