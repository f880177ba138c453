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
features touched from ``f`` (``touched``, kept for the contact patches and for comparing
physics' normals with the analysis). That hull is loose on a scan: at a vertex it spans the
normals of every face around it (7.6 degrees apart on the YCB mug, median), while a fingertip
centred on a small face sees the vertex along directions within a degree or two. The zone test
therefore uses :func:`feature_generator_table`: for each feature touched, the wrenches spanning the
contacts with *that* feature from *that* face (a face's normal at the face's corners; the
directions from a vertex or an edge to the face's corners), exact by the same bilinearity.
Algorithm 3's face test holds for every real contact of a fingertip centred on ``f`` whose
feature was recorded. On the YCB mug (8 mm fingertips, alpha 0.5) this raised the certified
quality of Algorithm 2's grasp from 0.060 to 0.113 and the tolerance from 0.57 to 1.05 mm.

Which features a face touches is found at samples: its three vertices, its three edge
midpoints and its centroid, each with its exact nearest object point (libigl), whose feature is
read from its barycentric coordinates in its face. This is sampled, not proven: a feature
touched only between samples is missed. ``tests/test_fingertip_field.py`` checks with coal, at
random points of random faces, that the feature touched lies among the faces recorded.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np
import trimesh

from .arrays import cross, distinct
from .refinement import unique_edges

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
    features : (f, k, 3) int
        The features touched at each face's samples (:func:`features_of`), padded with -1.
    table : icr.generator_table.GeneratorTable
        Wrenches spanning every contact wrench of a fingertip centred on each face and touching
        one of those features (:func:`feature_generator_table`).
    """

    touched: np.ndarray
    centroid_contacts: np.ndarray
    centroid_normals: np.ndarray
    features: np.ndarray | None = None
    table: object | None = None

    @property
    def generators(self) -> np.ndarray | None:
        """The table as ``(f, g, 6)``, each face's rows padded by repeating its last."""
        return None if self.table is None else self.table.padded(np.arange(len(self.table)))

    @property
    def sizes(self) -> np.ndarray:
        """Number of object faces touched from each face, ``(f,) int``."""
        return (self.touched >= 0).sum(axis=1)


def _barycentric_frames(object_mesh):
    """Per object face: its first corner, its two edge vectors from it and the terms of their
    Gram matrix, ``(a, e1, e2, d11, d12, d22, det)``, computed once per mesh (the contact sets
    of every split of faces ask for the features of a million points)."""
    tri = np.asarray(object_mesh.vertices, dtype=float)[np.asarray(object_mesh.faces)]
    a = tri[:, 0]
    e1, e2 = tri[:, 1] - a, tri[:, 2] - a
    d11 = np.einsum("md,md->m", e1, e1)
    d12 = np.einsum("md,md->m", e1, e2)
    d22 = np.einsum("md,md->m", e2, e2)
    return a, e1, e2, d11, d12, d22, d11 * d22 - d12**2


def _barycentric(object_mesh, points, faces):
    """Barycentric coordinates of each point in its object face, ``(s, 3)``."""
    a, e1, e2, d11, d12, d22, det = (
        column[faces] for column in _per_mesh(object_mesh, _barycentric_frames)
    )
    q = points - a
    q1 = np.einsum("md,md->m", q, e1)
    q2 = np.einsum("md,md->m", q, e2)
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
        Ascending, padded with -1.
    """
    features = features_of(object_mesh, points, faces)
    return _faces_around_rows(object_mesh, features[:, None, :])


def _vertex_face_lists(object_mesh):
    """The faces around each vertex as CSR ``(start, faces)``: vertex ``v``'s are
    ``faces[start[v] : start[v + 1]]``, ascending (trimesh's sparse vertex-face matrix;
    ``vertex_faces`` pads every vertex to the largest valence, 94 on the refined 62k-face
    knight)."""
    incidence = object_mesh.faces_sparse.tocsr()
    incidence.sort_indices()
    return incidence.indptr.astype(np.int64), incidence.indices.astype(np.int64)


def _gather(start, values, keys):
    """For each key, the CSR list ``values[start[key] : start[key + 1]]``, concatenated, with
    the position of its key: ``(positions, values)``."""
    counts = start[keys + 1] - start[keys]
    owner = np.repeat(np.arange(len(keys)), counts)
    offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, values[start[keys][owner] + offset]


def _rows_of_pairs(n_rows, row, value, n_values):
    """The distinct values of each row given as (row, value) pairs, ascending, padded with -1."""
    key = distinct(row * n_values + value)
    row, value = key // n_values, key % n_values
    counts = np.bincount(row, minlength=n_rows)
    out = np.full((n_rows, int(counts.max()) if n_rows else 0), -1, dtype=np.int64)
    out[row, np.arange(len(key)) - np.repeat(np.cumsum(counts) - counts, counts)] = value
    return out


def _faces_around_rows(object_mesh, features) -> np.ndarray:
    """The faces around the features of each row of a ``(f, k, 3)`` feature array (a face
    itself, the faces holding both ends of an edge, every face around a vertex), ``(f, w) int``
    ascending and padded with -1, from lists of the faces around each vertex rather than
    arrays padded to the largest valence."""
    f, k = features.shape[:2]
    n = len(object_mesh.faces)
    slots = features.reshape(-1, 3)
    owner = np.repeat(np.arange(f), k)
    start, around = _per_mesh(object_mesh, _vertex_face_lists)
    rows, values = [], []
    at = np.flatnonzero((slots[:, 0] == FACE) | (slots[:, 0] == BACK))
    rows.append(owner[at])
    values.append(slots[at, 1])
    at = np.flatnonzero(slots[:, 0] == VERTEX)
    pos, faces = _gather(start, around, slots[at, 1])
    rows.append(owner[at][pos])
    values.append(faces)
    at = np.flatnonzero(slots[:, 0] == EDGE)
    pos, faces = _gather(start, around, slots[at, 1])  # the faces around one end ...
    other = np.asarray(object_mesh.faces)[faces]
    has = (other == slots[at, 2][pos][:, None]).any(axis=1)  # ... holding the other end too
    rows.append(owner[at][pos[has]])
    values.append(faces[has])
    return _rows_of_pairs(f, np.concatenate(rows), np.concatenate(values), n)


# further samples inside each face (barycentric), beside its vertices, edge midpoints and centroid
_INNER = (
    np.array(
        [(4, 1, 1), (1, 4, 1), (1, 1, 4), (1, 2.5, 2.5), (2.5, 1, 2.5), (2.5, 2.5, 1)], dtype=float
    )
    / 6
)


_PER_MESH = weakref.WeakKeyDictionary()
_PER_MESH_LOCK = threading.RLock()  # the certification splits faces in two threads at once


def _per_mesh(object_mesh, build):
    """``build(object_mesh)``, computed once per mesh object (the object's tables are asked
    for at every split of faces), by one thread while any other asking waits."""
    with _PER_MESH_LOCK:
        tables = _PER_MESH.setdefault(object_mesh, {})
        if build not in tables:
            tables[build] = build(object_mesh)
        return tables[build]


def closest_points(object_mesh, points):
    """The object face nearest each point and the nearest point on it, ``(faces, points)``,
    from one libigl AABB tree per mesh (building it took 35-40 ms of every query on the
    44k-face refined mug, 30 times per certification)."""
    ov = np.asarray(object_mesh.vertices, dtype=np.float64)
    of = np.asarray(object_mesh.faces, dtype=np.int64)
    tree = _per_mesh(object_mesh, _build_tree)
    _, faces, near = tree.squared_distance(ov, of, np.asarray(points, dtype=np.float64))
    return np.asarray(faces, dtype=np.int64), near


def push_directions(centres, contacts) -> tuple[np.ndarray, np.ndarray]:
    """The unit direction from each fingertip centre to its contact, along which it pushes,
    and their distance: ``(normals (s, 3), distances (s,))`` (a zero direction where they
    coincide)."""
    gap = np.asarray(contacts, dtype=float) - np.asarray(centres, dtype=float)
    length = np.linalg.norm(gap, axis=1)
    return gap / np.maximum(length, 1e-300)[:, None], length


def fingertip_contacts(object_mesh, centres):
    """Where fingertips centred at ``centres`` touch the object, at each centre's nearest
    point (:func:`closest_points`), and how they push (:func:`push_directions`):
    ``(faces, points, normals, distances)``."""
    faces, near = closest_points(object_mesh, centres)
    return (faces, near, *push_directions(centres, near))


def _build_tree(object_mesh):
    import igl

    tree = igl.AABB()
    tree.init(
        np.asarray(object_mesh.vertices, dtype=np.float64),
        np.asarray(object_mesh.faces, dtype=np.int64),
    )
    return tree


def _coplanar_neighbours(object_mesh):
    """For each object face, the faces sharing a vertex with it in its plane (itself among
    them), as CSR ``(start, faces)``, ascending."""
    return _per_mesh(object_mesh, _build_coplanar_neighbours)


def _build_coplanar_neighbours(object_mesh):
    tris = np.asarray(object_mesh.faces, dtype=np.int64)
    normals = np.asarray(object_mesh.face_normals)
    start, around = _per_mesh(object_mesh, _vertex_face_lists)
    pos, other = _gather(start, around, tris.ravel())  # faces around each face's corners
    face = pos // 3
    same = np.einsum("px,px->p", normals[other], normals[face]) > 1 - 1e-12
    n = len(tris)
    key = distinct(np.concatenate([np.arange(n) * (n + 1), face[same] * n + other[same]]))
    counts = np.bincount(key // n, minlength=n)
    return np.concatenate([[0], np.cumsum(counts)]), key % n


def _coplanar_ring(object_mesh, touched) -> np.ndarray:
    """Each row with the object faces that share a vertex with one of its faces and lie in that
    face's plane (the pieces of one face of a refined mesh: no other normal, so no wider cone),
    padded with -1."""
    t = np.asarray(touched, dtype=np.int64)
    row, col = np.nonzero(t >= 0)
    start, faces = _coplanar_neighbours(object_mesh)
    pos, ring = _gather(start, faces, t[row, col])
    return _rows_of_pairs(len(t), row[pos], ring, len(object_mesh.faces))


def contact_sets(
    object_mesh,
    vertices,
    faces,
    *,
    vertex_contacts=None,
    vertex_contact_faces=None,
    inner=_INNER,
    coplanar: bool = True,
    reference_point=None,
    torque_length: float = 1.0,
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

    reference_point, torque_length : optional
        With a reference point, the feature generators are computed too, over the whole face
        (:func:`feature_generator_table` without ``clip``). Certifying with the parts of the
        face each feature can be touched from changed which grasps the tolerance objective
        kept, not always for the wider: at full effort the YCB mug's tolerance went from 2.42
        to 2.05 mm and the drill's from 3.10 to 3.18, with fewer boundary splits (6,000 region
        faces on the mug where there had been 72,000). The proof (:mod:`icr.contact_proof`)
        takes the parts.

    Returns
    -------
    ContactSets
    """
    verts = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    if vertex_contacts is None:  # only the vertices of the given faces
        used, local = np.unique(faces, return_inverse=True)
        vertex_contact_faces, vertex_contacts = closest_points(object_mesh, verts[used])
        verts, faces = verts[used], local.reshape(faces.shape)
    unique, inverse = unique_edges(faces, len(verts))
    tri = verts[faces]
    inner_points = np.einsum("sk,fkd->fsd", inner, tri).reshape(-1, 3)
    queries = np.vstack([verts[unique].mean(axis=1), tri.mean(axis=1), inner_points])
    which, near = closest_points(object_mesh, queries)
    m = len(unique)
    feat_vertex = _sided(
        object_mesh,
        features_of(object_mesh, vertex_contacts, vertex_contact_faces),
        verts,
        vertex_contacts,
    )
    feat_query = _sided(object_mesh, features_of(object_mesh, near, which), queries, near)
    nf = len(faces)
    features = _unique_rows(
        np.concatenate(
            [
                feat_vertex[faces],
                feat_query[inverse],
                feat_query[m : m + nf][:, None],
                feat_query[m + nf :].reshape(nf, -1, 3),
            ],
            axis=1,
        )
    )
    touched = _faces_around_rows(object_mesh, features)
    if coplanar:
        touched = _coplanar_ring(object_mesh, touched)
    cent = near[m : m + len(faces)]
    normals, _ = push_directions(verts[faces].mean(axis=1), cent)
    table = None
    if reference_point is not None:
        table = feature_generator_table(
            object_mesh, tri, features, reference_point, torque_length, clip=False
        )
    return ContactSets(
        touched=touched,
        centroid_contacts=cent,
        centroid_normals=normals,
        features=features,
        table=table,
    )


def sole_features(features) -> np.ndarray:
    """The one feature all samples of each face touched, ``(f, 3) int`` (rows of a
    :attr:`ContactSets.features` array), a row of -1 where they touched several (or none)."""
    features = np.asarray(features, dtype=np.int64)
    one = (features[:, :, 0] >= 0).sum(axis=1) == 1
    out = np.full((len(features), 3), -1, dtype=np.int64)
    out[one] = features[one, 0]
    return out


def inherited_sets(
    object_mesh, triangles, features, touched, reference_point, torque_length
) -> ContactSets:
    """The contact sets of faces lying inside faces whose samples all touched one feature,
    given as ``features`` ``(f, 1, 3)`` with those faces' ``touched`` rows: the same feature
    and object faces, with the generators over each new face (:func:`feature_generator_table`
    without ``clip``) and the exact contact of its centroid.

    The samples of a face estimate what it touches, as :func:`contact_sets` does; the proof
    (:mod:`icr.contact_proof`) bounds every feature. A piece lies inside its face, so it
    touches no feature its face cannot touch. Sampling each piece again (13 nearest-point
    queries) found nothing else: with the quick tolerance objective (alpha 0.5, seed 0),
    83,972 pieces on the YCB mug (8 mm fingertips) and 68,044 on the knight (4 mm) took their
    face's feature, and sampled again every one touched that feature alone. At full effort the
    mug's certification sampled 193,000 pieces where it had sampled 655,000, in 19.9 s where
    it took 25.2 s, with the same result bit for bit."""
    tri = np.asarray(triangles, dtype=float)
    _, cent, normals, _ = fingertip_contacts(object_mesh, tri.mean(axis=1))
    features = np.asarray(features, dtype=np.int64)
    return ContactSets(
        touched=np.asarray(touched, dtype=np.int64),
        centroid_contacts=cent,
        centroid_normals=normals,
        features=features,
        table=feature_generator_table(
            object_mesh, tri, features, reference_point, torque_length, clip=False
        ),
    )


FACE, EDGE, VERTEX, BACK = 0, 1, 2, 3
"""Kinds of feature in a feature array's first column: ``BACK`` is a face touched from behind,
which only an object that is no closed body allows (a fingertip past the border of a hole)."""


def _sided(object_mesh, features, centres, contacts) -> np.ndarray:
    """Face features touched from behind (the centre on the inner side of the face) made
    ``BACK``: never on a closed body, whose faces a centre outside it sees from the front."""
    face = features[:, 0] == FACE
    if not face.any() or _per_mesh(object_mesh, _is_closed):
        return features
    outward = np.asarray(object_mesh.face_normals, dtype=float)[features[face, 1]]
    behind = np.einsum("sd,sd->s", centres[face] - contacts[face], outward) < 0
    out = features.copy()
    out[np.flatnonzero(face)[behind], 0] = BACK
    return out


def _is_closed(object_mesh) -> bool:
    return bool(object_mesh.is_volume)


def features_of(object_mesh, points, faces) -> np.ndarray:
    """The feature (face, edge or vertex) on which each point lies, ``(s, 3) int``: rows
    ``(FACE, face, -1)``, ``(EDGE, a, b)`` with vertices ``a < b``, or ``(VERTEX, v, -1)``."""
    tris = np.asarray(object_mesh.faces)
    faces = np.asarray(faces, dtype=np.int64)
    corners = tris[faces]
    bary = _barycentric(object_mesh, np.asarray(points, float), faces)
    small = bary < FEATURE_TOL
    n_small = small.sum(axis=1)
    out = np.stack([np.full(len(faces), FACE), faces, np.full(len(faces), -1)], axis=1)
    at_vertex = np.flatnonzero(n_small >= 2)
    corner = np.argmax(~small[at_vertex], axis=1)
    out[at_vertex] = np.stack(
        [np.full(at_vertex.size, VERTEX), corners[at_vertex, corner], np.full(at_vertex.size, -1)],
        axis=1,
    )
    on_edge = np.flatnonzero(n_small == 1)
    opposite = np.argmax(small[on_edge], axis=1)
    ends = corners[on_edge[:, None], (opposite[:, None] + [1, 2]) % 3]
    ends.sort(axis=1)
    out[on_edge] = np.column_stack([np.full(on_edge.size, EDGE), ends])
    return out


_COPLANAR = 1 - 1e-12
"""Faces whose unit normals' dot product exceeds this lie in one plane."""


def _flat_vertex_normals(object_mesh):
    """Inward normal of the flat patch around each vertex, ``(v, 3)``: NaN where its faces are
    not coplanar or it lies on the mesh's border."""
    normals = -np.asarray(object_mesh.face_normals, dtype=float)
    n_verts = len(object_mesh.vertices)
    start, around = _per_mesh(object_mesh, _vertex_face_lists)
    used = start[1:] > start[:-1]
    first = np.full((n_verts, 3), np.nan)
    first[used] = normals[around[start[1:][used] - 1]]  # its highest-numbered face's, as before
    owner, faces = _gather(start, around, np.arange(n_verts))
    differs = np.einsum("px,px->p", normals[faces], first[owner]) <= _COPLANAR
    flat = used & (np.bincount(owner[differs], minlength=n_verts) == 0)
    # a vertex on the border of an open mesh is touched from beyond the border too
    edges = np.asarray(object_mesh.edges_sorted)
    border = edges[trimesh.grouping.group_rows(edges, require_count=1)]
    flat[border.ravel()] = False
    return np.where(flat[:, None], first, np.nan)


def _unique_rows(per_face: np.ndarray) -> np.ndarray:
    """Each face's distinct features, ``(f, k, 3)``, padded with rows of -1."""
    f = per_face.shape[0]
    base = int(per_face[:, :, 1:].max()) + 2  # indices and -1 as digits: no two rows collide
    key = (per_face[:, :, 0] * base + per_face[:, :, 1]) * base + per_face[:, :, 2] + 1
    order = np.argsort(key, axis=1, kind="stable")
    key = np.take_along_axis(key, order, axis=1)
    rows = np.take_along_axis(per_face, order[:, :, None], axis=1)
    first = np.ones_like(key, dtype=bool)
    first[:, 1:] = key[:, 1:] != key[:, :-1]
    width = int(first.sum(axis=1).max())
    out = np.full((f, width, 3), -1, dtype=np.int64)
    slot = np.cumsum(first, axis=1) - 1
    fi, si = np.nonzero(first)
    out[fi, slot[fi, si]] = rows[fi, si]
    return out


def _edge_face_normals(object_mesh):
    """Inward normals of the two faces of every edge between two faces, as
    ``(sorted keys a * V + b, normals of the first faces, normals of the second)``."""
    normals = -np.asarray(object_mesh.face_normals, dtype=float)
    adj = np.asarray(object_mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    edges = np.sort(
        np.asarray(object_mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2), axis=1
    )
    keys = edges[:, 0] * len(object_mesh.vertices) + edges[:, 1]
    order = np.argsort(keys)
    return keys[order], normals[adj[order, 0]], normals[adj[order, 1]]


def _lookup_edges(table, a, b, n_vertices):
    """The two face normals of each edge ``(a, b)`` (NaN for an edge of one face)."""
    keys, first, second = table
    want = np.minimum(a, b) * n_vertices + np.maximum(a, b)
    n_a = np.full((len(want), 3), np.nan)
    n_b = np.full((len(want), 3), np.nan)
    if len(keys):
        pos = np.clip(np.searchsorted(keys, want), 0, len(keys) - 1)
        hit = keys[pos] == want
        n_a[hit], n_b[hit] = first[pos[hit]], second[pos[hit]]
    return n_a, n_b


def _edge_extremes(ea, eb, corners, n_a, n_b):
    """For fingertips centred in each triangle ``corners`` (s, 3, 3) and touching the inside
    of the edge ``ea``-``eb`` (s, 3): the extreme contacts on the edge and the two extreme
    inward normals, ``(p_lo, p_hi, u_lo, u_hi)``, each ``(s, 3)``.

    Such a centre ``x`` projects inside the edge, so it lies in the part of the triangle between
    the two planes normal to the edge through its ends (a polygon whose vertices are the
    triangle's corners inside that slab and the points where its sides cross the planes), and
    its normal is the direction of ``P (p - x)``, ``P = I - e e^T``: a vector in the plane
    normal to the edge, a convex combination of the polygon vertices' own. Its angle about the
    edge lies between theirs, so it is a combination of the two extreme directions with weights
    summing to at least one. The edge is the nearest feature only for centres in its wedge,
    whose normals lie between the inward normals ``n_a``, ``n_b`` of its two faces: the angles
    are also kept within theirs (where it has two faces, and where the two ranges overlap).
    """
    length = np.linalg.norm(eb - ea, axis=-1)
    e = (eb - ea) / np.maximum(length, 1e-300)[:, None]
    t = np.einsum("sld,sd->sl", corners - ea[:, None, :], e)  # (s, 3)
    # where each side (0-1, 1-2, 2-0) crosses each plane (t = 0, t = length): (s, 3, 2)
    levels = np.stack([np.zeros_like(length), length], axis=1)[:, None, :]
    d_lo = t[:, :, None] - levels
    d_hi = t[:, [1, 2, 0], None] - levels
    crosses = d_lo * d_hi < 0
    w = np.where(crosses, d_lo / np.where(crosses, d_lo - d_hi, 1.0), 0.0)
    side = corners[:, [1, 2, 0]] - corners
    cut = corners[:, :, None, :] + w[..., None] * side[:, :, None, :]
    points = np.concatenate([corners, cut.reshape(-1, 6, 3)], axis=1)  # (s, 9, 3)
    inside = np.concatenate([(t >= 0) & (t <= length[:, None]), crosses.reshape(-1, 6)], axis=1)
    none = ~inside.any(axis=1)  # rounding: keep the corners
    inside[none, :3] = True
    rel = ea[:, None, :] - points  # p - x up to the component along the edge
    perp = rel - np.einsum("snd,sd->sn", rel, e)[:, :, None] * e[:, None, :]
    mean = np.where(inside[:, :, None], perp, 0.0).sum(axis=1)
    e1 = mean / np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-300)
    e2 = cross(e, e1)
    angle = np.arctan2(np.einsum("snd,sd->sn", perp, e2), np.einsum("snd,sd->sn", perp, e1))
    lo_angle = np.where(inside, angle, np.inf).min(axis=1)
    hi_angle = np.where(inside, angle, -np.inf).max(axis=1)
    face_angles = np.stack(
        [np.arctan2(np.einsum("sd,sd->s", n, e2), np.einsum("sd,sd->s", n, e1)) for n in (n_a, n_b)]
    )
    arc_lo, arc_hi = face_angles.min(axis=0), face_angles.max(axis=0)
    lo, hi = np.maximum(lo_angle, arc_lo), np.minimum(hi_angle, arc_hi)
    use = np.isfinite(arc_lo) & np.isfinite(arc_hi) & (lo <= hi) & (arc_hi - arc_lo < np.pi)
    lo_angle, hi_angle = np.where(use, lo, lo_angle), np.where(use, hi, hi_angle)

    def direction(theta):
        return np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2

    # the edge parameters of the polygon: its corners' (all three where it is empty) and the
    # planes it crosses (a polygon without corners in the slab crosses both)
    corner_in = inside[:, :3] | none[:, None]
    t_lo = np.clip(np.where(corner_in, t, np.inf).min(axis=1), 0, length)
    t_hi = np.clip(np.where(corner_in, t, -np.inf).max(axis=1), 0, length)
    crossing = inside[:, 3:].reshape(-1, 3, 2)
    t_lo = np.where(crossing[:, :, 0].any(axis=1), 0.0, t_lo)
    t_hi = np.where(crossing[:, :, 1].any(axis=1), length, t_hi)
    return (
        ea + t_lo[:, None] * e,
        ea + t_hi[:, None] * e,
        direction(lo_angle),
        direction(hi_angle),
    )


def feature_generator_table(
    object_mesh, triangles, features, reference_point, torque_length, *, clip: bool = True
):
    """Wrenches whose convex hull, up to a positive scale, holds the wrench of every fingertip
    centred in each triangle and touching one of its features, as a
    :class:`icr.generator_table.GeneratorTable`.

    A centre ``x`` in a triangle that touches

    - a face ``F``: ``x`` lies in ``F``'s prism (it projects inside ``F``), so in the polygon
      ``P`` the prism cuts from the triangle; the normal is ``F``'s, ``n_F``, and the torque
      ``(x - c) x n_F`` is linear in ``x``: the wrenches of ``(x_l, n_F)`` at ``P``'s corners
      ``x_l``;
    - a vertex ``v``: ``v`` is nearer ``x`` than the points of its edges, so
      ``(x - v) . (w_j - v) <= 0`` for its neighbours ``w_j``, and ``x`` lies in the polygon
      ``P`` those half-spaces cut from the triangle (:data:`MAX_VERTEX_PLANES` of them at
      most: fewer only widen ``P``); the normal is ``(v - x) / |v - x|`` and the torque
      ``(v - c) x n`` is linear in ``n``; ``v - x`` is a convex combination of the ``v - x_l``,
      so ``n`` is a combination of their directions ``n_l`` with weights summing to at least
      one: the wrenches of ``(v, n_l)``;
    - an edge: the contact ``p`` is ``x``'s projection on the edge and the normal lies between
      two extreme directions about it, both found on the part of the triangle that projects
      inside the edge (:func:`_edge_extremes`); the torque is bilinear in ``(p, n)``: the four
      wrenches of the two extreme contacts with the two extreme normals.

    Where ``P`` comes out empty (rounding, for a feature found at a sample on its border) the
    triangle's own corners stand for it, and without ``clip`` they stand for it always (wider
    cones, as the searches' estimates had them before the parts were cut). A combination with
    weights summing to ``s >= 1`` reaches ``s`` times as far along a zone normal as their
    convex combination, so a zone test passed by every generator (at a positive level) holds
    for all those contacts.
    """
    from .generator_table import GeneratorTable

    f, k = features.shape[:2]
    wrench, keep, real = _feature_wrenches(
        object_mesh, triangles, features, reference_point, torque_length, clip
    )
    count = np.bincount(real // k, weights=keep.sum(axis=1), minlength=f).astype(np.int64)
    start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    return GeneratorTable(wrench[keep], start, count)


MAX_VERTEX_PLANES = 16
"""Edges of a vertex whose half-spaces cut the part of a face from which it can be touched:
any subset of these necessary conditions is still necessary, so a vertex of higher valence
only gets a wider part."""


def vertex_neighbours(object_mesh):
    """The vertices sharing an edge with each vertex, as CSR ``(start, neighbours)``."""
    return _per_mesh(object_mesh, _build_vertex_neighbours)


def _build_vertex_neighbours(object_mesh):
    edges = np.asarray(object_mesh.edges_unique, dtype=np.int64)
    ends = np.concatenate([edges, edges[:, ::-1]])
    ends = ends[np.argsort(ends[:, 0], kind="stable")]
    n_v = len(object_mesh.vertices)
    start = np.concatenate([[0], np.cumsum(np.bincount(ends[:, 0], minlength=n_v))])
    return start.astype(np.int64), ends[:, 1].copy()


def polygon_slack(object_mesh) -> float:
    """The slack of every half-space and distance comparison on this object
    (:data:`icr.convex_polygons.SLACK` of its size), computed once per mesh."""
    return _per_mesh(object_mesh, _build_polygon_slack)


def _build_polygon_slack(object_mesh) -> float:
    from .convex_polygons import SLACK

    return SLACK * float(np.linalg.norm(np.ptp(np.asarray(object_mesh.vertices), axis=0)))


def face_prism_planes(object_mesh, faces, slack):
    """The three half-spaces ``(normal (p, 3), offset (p,))`` whose intersection is each face's
    prism (the points projecting inside it), each widened by ``slack``."""
    h = np.asarray(object_mesh.vertices, dtype=float)[np.asarray(object_mesh.faces)[faces]]
    n = np.asarray(object_mesh.face_normals, dtype=float)[faces]
    planes = []
    for k in range(3):
        a, b, opp = h[:, k], h[:, (k + 1) % 3], h[:, (k + 2) % 3]
        inward = cross(n, b - a)
        inward *= np.sign(np.einsum("pd,pd->p", inward, opp - a))[:, None]
        inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-300)
        planes.append((inward, slack - np.einsum("pd,pd->p", inward, a)))
    return planes


def vertex_cone_planes(object_mesh, verts, slack):
    """The half-spaces ``(x - v) . (w_j - v) <= slack`` of each vertex's edges (at most
    :data:`MAX_VERTEX_PLANES`; a missing one is ``0 . x + slack >= 0``), as ``(normal,
    offset)`` pairs of ``normal . x + offset >= 0``."""
    verts = np.asarray(verts, dtype=np.int64)
    vertices = np.asarray(object_mesh.vertices, dtype=float)
    start, neighbours = vertex_neighbours(object_mesh)
    w = vertices[verts]
    first = start[verts]
    valence = start[verts + 1] - first
    planes = []
    for j in range(min(MAX_VERTEX_PLANES, int(valence.max()) if len(verts) else 0)):
        has = valence > j
        u = vertices[neighbours[np.where(has, first + j, 0)]] - w
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
        u = np.where(has[:, None], u, 0.0)
        planes.append((-u, slack + np.einsum("pd,pd->p", u, w)))
    return planes


def _cut_corners(tri, planes):
    """Each triangle's part inside its half-spaces, ``(p, m, 3)`` with a mask of its real
    corners: the triangle itself where the part is empty."""
    from .convex_polygons import clipped

    poly, count, alive = clipped(tri, planes)
    m = max(3, poly.shape[1])
    out = np.zeros((len(tri), m, 3))
    out[:, :3] = tri
    mask = np.zeros((len(tri), m), dtype=bool)
    mask[:, :3] = True
    out[alive] = 0.0
    out[alive, : poly.shape[1]] = poly
    mask[alive] = np.arange(m)[None] < count[:, None]
    return out, mask


def _feature_wrenches(object_mesh, triangles, features, reference_point, torque_length, clip):
    """The generators of each real feature slot (:func:`feature_generator_table`):
    ``(wrenches (r, s, 6), which are real (r, s), real slot indices (r,))``."""
    verts = np.asarray(object_mesh.vertices, dtype=float)
    normals = -np.asarray(object_mesh.face_normals, dtype=float)  # inward
    c = np.asarray(reference_point, dtype=float)
    x = np.asarray(triangles, dtype=float)  # (f, 3, 3)
    k = features.shape[1]
    slots = features.reshape(-1, 3)  # one slot per (face, feature)
    real = np.flatnonzero(slots[:, 0] >= 0)
    kind, a, b = slots[real, 0], slots[real, 1], slots[real, 2]
    owner = real // k
    # a vertex or edge inside a flat patch (the pieces of a refined face) is touched only along
    # the patch's normal: the nearest point of x is that vertex or edge only when x - p is
    # normal to the patch; the directions to the corners would be a needlessly wide cone
    # (on a closed body, where they are seen from the front only)
    closed = _per_mesh(object_mesh, _is_closed)
    face_normal = np.full((len(kind), 3), np.nan)
    at = np.flatnonzero(kind == FACE)
    face_normal[at] = normals[a[at]]
    at = np.flatnonzero(kind == BACK)  # from behind, the fingertip pushes the other way
    face_normal[at] = -normals[a[at]]
    # (the shortcut takes faces within _COPLANAR for one plane, 1.4e-6 rad apart at most: the
    # certification's; with clip, the cut parts and the arcs are exact and as tight)
    at = np.flatnonzero(kind == VERTEX)
    if closed and not clip:
        face_normal[at] = _per_mesh(object_mesh, _flat_vertex_normals)[a[at]]
    edges = np.flatnonzero(kind == EDGE)
    table = _per_mesh(object_mesh, _edge_face_normals)
    n_a, n_b = _lookup_edges(table, a[edges], b[edges], len(verts))
    coplanar = np.einsum("sd,sd->s", n_a, n_b) > _COPLANAR  # False for an edge of one face
    coplanar &= closed
    # with clip, a flat edge keeps both its faces' normals (below), exactly
    flat_edges = edges[coplanar] if clip else edges[:0]
    flat_a, flat_b = n_a[coplanar], n_b[coplanar]
    if not clip:
        face_normal[edges[coplanar]] = n_a[coplanar]
    genuine_face = (kind == FACE) | (kind == BACK)
    kind = np.where(np.isfinite(face_normal[:, 0]), FACE, kind)
    slack = polygon_slack(object_mesh) if clip else 0.0
    # the part of the triangle each feature can be touched from (the triangle for the pieces
    # of a flat patch, whose prism is the patch's)
    corners = np.zeros((len(kind), 3, 3))
    corners[:] = x[owner]
    mask = np.ones((len(kind), 3), dtype=bool)
    parts = []
    at = np.flatnonzero(genuine_face & clip)
    if at.size:
        parts.append(
            (at, *_cut_corners(x[owner[at]], face_prism_planes(object_mesh, a[at], slack)))
        )
    at = np.flatnonzero((kind == VERTEX) & clip)
    if at.size:
        parts.append(
            (at, *_cut_corners(x[owner[at]], vertex_cone_planes(object_mesh, a[at], slack)))
        )
    width = max([6 if flat_edges.size else 4] + [poly.shape[1] for _, poly, _ in parts])
    points = np.zeros((len(kind), width, 3))
    points[:, :3] = corners
    real_row = np.zeros((len(kind), width), dtype=bool)
    real_row[:, :3] = mask
    for at, poly, m in parts:
        points[at] = 0.0
        points[at, : poly.shape[1]] = poly
        real_row[at] = False
        real_row[at, : poly.shape[1]] = m
    gen_n = np.zeros((len(kind), width, 3))
    gen_p = np.zeros((len(kind), width, 3))
    # faces: (x_l, n_F) at the part's corners
    at = np.flatnonzero(kind == FACE)
    gen_n[at] = face_normal[at, None, :]
    gen_p[at] = points[at]
    # vertices: (v, unit(v - x_l)) at the part's corners
    at = np.flatnonzero(kind == VERTEX)
    v = verts[a[at]]
    dv = v[:, None, :] - points[at]
    gen_n[at] = dv / np.maximum(np.linalg.norm(dv, axis=-1, keepdims=True), 1e-300)
    gen_p[at] = v[:, None, :]
    # edges: (p_lo | p_hi, the two extreme directions of P (p - x) over the triangle's part
    # whose projection falls on the edge)
    at = edges[~coplanar]
    if at.size:
        # the arc between the faces' inward normals bounds the directions only when seen from
        # the front, which a closed body guarantees
        arc_a = n_a[~coplanar] if closed else np.full((at.size, 3), np.nan)
        arc_b = n_b[~coplanar] if closed else np.full((at.size, 3), np.nan)
        p_lo, p_hi, u_lo, u_hi = _edge_extremes(
            verts[a[at]], verts[b[at]], x[owner[at]], arc_a, arc_b
        )
        gen_n[at, :4] = np.stack([u_lo, u_hi, u_lo, u_hi], axis=1)
        gen_p[at, :4] = np.stack([p_lo, p_lo, p_hi, p_hi], axis=1)
        real_row[at] = False
        real_row[at, :4] = True
    # flat edges with clip: a contact's normal lies on the arc between the two faces' (its
    # wedge), a combination of theirs with weights summing to one or more, and the torque is
    # linear in the centre: the wrenches of both normals at the triangle's corners
    if flat_edges.size:
        gen_n[flat_edges, :3] = flat_a[:, None, :]
        gen_n[flat_edges, 3:6] = flat_b[:, None, :]
        gen_p[flat_edges, :3] = x[owner[flat_edges]]
        gen_p[flat_edges, 3:6] = x[owner[flat_edges]]
        real_row[flat_edges] = False
        real_row[flat_edges, :6] = True
    wrench = np.empty((len(real), width, 6))
    wrench[:, :, :3] = gen_n
    wrench[:, :, 3:] = cross(gen_p - c, gen_n) / float(torque_length)
    return wrench, real_row, real
