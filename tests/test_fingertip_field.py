"""The object faces a fingertip touches from each face of the surface of centres, against coal."""

from __future__ import annotations

import warnings

import coal
import numpy as np
import pytest
import trimesh
from conftest import MODELS, shared_mesh
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

import icr
from icr.fingertip_field import contact_sets, feature_faces, features_of


def _fingertip_surface(path, radius):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return icr.load_surface(path).with_fingertips(radius)


def _coal_nearest(mesh):
    verts = coal.StdVec_Vec3s()
    verts.extend(list(np.asarray(mesh.vertices, dtype=float)))
    tris = coal.StdVec_Triangle()
    tris.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in mesh.faces])
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(mesh.faces), len(mesh.vertices))
    bvh.addSubModel(verts, tris)
    bvh.endModel()

    def nearest(x):
        tf = coal.Transform3s()
        tf.setTranslation(np.asarray(x, dtype=float))
        res = coal.DistanceResult()
        # a point-sized sphere: coal's nearest points are exact away from contact
        coal.distance(bvh, coal.Transform3s(), coal.Sphere(1e-9), tf, coal.DistanceRequest(), res)
        return np.asarray(res.getNearestPoint1(), dtype=float), int(res.b1)

    return nearest


@pytest.mark.parametrize("name", ["knight", "mug"])
def test_coal_contacts_of_region_points_keep_the_guarantee(name):
    """1,000 fingertip centres at random on the certified regions (faces split twice and
    sampled again; a quarter at face corners): the contact coal finds there (nearest point,
    normal from it to the centre) has a wrench inside its region's zone, so every grasp with
    one such finger per region keeps Q_r; the sphere centred there touches the object (its gap
    is the finger radius). Few contacts touch an object face the samples did not record, and no
    two fingertips centred in two regions overlap."""
    path = MODELS / "knight.obj" if name == "knight" else shared_mesh("ycb/025_mug.obj")
    radius = 0.0044 if name == "knight" else 0.008
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = icr.analyse(
            icr.load_surface(path), finger_radius=radius, coverage="face", alpha=0.5, seed=0
        )
    surface, result = p.surface, p.result
    nearest = _coal_nearest(surface.base.mesh)
    rng = np.random.default_rng(0)
    gaps, centres, misses = [], [], 0
    for i, region in enumerate(result.regions):
        picks = rng.choice(np.asarray(region), size=143)
        bary = rng.dirichlet(np.ones(3), size=len(picks))
        bary[:36] = np.eye(3)[rng.integers(0, 3, size=36)]
        points = np.einsum("nk,nkd->nd", bary, surface.mesh.triangles[picks])
        found = [nearest(x) for x in points]
        near = np.array([f[0] for f in found])
        normal = (near - points) / np.linalg.norm(near - points, axis=1, keepdims=True)
        w = icr.contact_wrenches(points, normal, surface.reference_point, surface.torque_length)
        reach = (w @ p.regions.zone_normals[i].T).min(axis=1)
        assert reach.min() >= result.min_quality * (1 - 1e-9), (i, reach.min())
        gaps.append(np.linalg.norm(near - points, axis=1))
        centres.append(points)
        around = feature_faces(surface.base.mesh, near, np.array([f[1] for f in found]))
        for k, f in enumerate(picks):
            recorded = set(surface.touched[f][surface.touched[f] >= 0].tolist())
            misses += not set(around[k][around[k] >= 0].tolist()) <= recorded
    # the flat faces lie on or just under the curved surface of centres (within 5 % of the
    # radius), and above it only where they span one of its creases (the sphere touching two
    # object points at once): never farther than r plus the distance to the nearest vertex of
    # the surface as built, which lies at distance r (the distance is 1-Lipschitz)
    # and fingertips centred in two regions never overlap (icr.widening.kept_apart)
    for i in range(len(centres)):
        for j in range(i + 1, len(centres)):
            assert cdist(centres[i], centres[j]).min() >= 2 * radius * (1 - 1e-9), (i, j)
    gaps, points = np.concatenate(gaps), np.concatenate(centres)
    snapped, _ = cKDTree(np.asarray(surface.fingertip.vertices)).query(points)
    assert gaps.min() >= 0.95 * radius
    assert np.all(gaps <= radius + snapped + 1e-9)
    assert misses <= 10, f"{misses} of 1,001 contacts touch a face the samples did not record"


def test_box_sides_touch_their_own_face(box_surface):
    """On a flat side of the box a fingertip touches that side only: faces of one plane (the
    side's triangles around the one touched), whose corner wrenches are those of point
    contacts there."""
    surface = _fingertip_surface(MODELS / "box.obj", 0.008)
    flat = np.abs(np.abs(surface.normals).max(axis=1) - 1) < 1e-9  # faces parallel to a side
    object_normals = np.round(surface.base.normals, 9)
    planes = [
        len(np.unique(object_normals[t[t >= 0]], axis=0))
        for t in surface.touched[flat & surface.valid]
    ]
    assert np.median(planes) == 1
    # the wrench of a face's centroid is the exact contact's: a normal of the box
    n = surface.wrenches[flat & surface.valid, :3]
    np.testing.assert_allclose(np.abs(n).max(axis=1), 1.0, atol=1e-9)


def test_feature_generators_span_the_true_contacts():
    """For fingertips centred anywhere on a face of the knight's surface of centres, the
    contact coal finds (nearest point, normal from the centre to it) has a wrench that reaches,
    along any direction that all the face's generators reach positively, at least as far as
    the least of them: the property the zone test relies on (``feature_generator_table``)."""
    surface = _fingertip_surface(MODELS / "knight.obj", 0.0044)
    obj = surface.base.mesh
    rng = np.random.default_rng(3)
    faces = rng.choice(np.flatnonzero(surface.valid), size=60, replace=False)
    tri_faces = np.asarray(surface.mesh.faces)[faces]
    sets = contact_sets(
        obj,
        np.asarray(surface.mesh.vertices),
        tri_faces,
        reference_point=surface.reference_point,
        torque_length=surface.torque_length,
    )
    nearest = _coal_nearest(obj)
    checked = missed = 0
    for k, f in enumerate(faces):
        tri = surface.mesh.triangles[f]
        bary = rng.dirichlet(np.ones(3), size=40)
        bary[:3] = np.eye(3)
        x = bary @ tri
        found = [nearest(p) for p in x]
        near = np.array([q[0] for q in found])
        feat = features_of(obj, near, np.array([q[1] for q in found]))
        recorded = {tuple(r) for r in sets.features[k].tolist()}
        known = np.array([tuple(r) in recorded for r in feat.tolist()])
        missed += int((~known).sum())
        n = (near - x) / np.linalg.norm(near - x, axis=1, keepdims=True)
        w = icr.contact_wrenches(x, n, surface.reference_point, surface.torque_length)[known]
        g = sets.generators[k]
        centre = g.mean(axis=0) / np.linalg.norm(g.mean(axis=0))
        for _ in range(20):
            a = centre + 0.3 * rng.standard_normal(6)
            a /= np.linalg.norm(a)
            low = (g @ a).min()
            if low <= 0:
                continue
            checked += 1
            assert (w @ a).min() >= low - 1e-12, (f, (w @ a).min(), low)
    assert checked > 300
    # features touched between the 13 samples of a whole face are rare: 27 of these 2,400
    # (certified regions are faces split twice, each sampled again; see the test above)
    assert missed <= 0.02 * 60 * 40, missed


def test_flat_features_are_interior_to_a_flat_patch():
    """A vertex counts as flat (touched only along the patch's normal) when every face around
    it lies in one plane and it is not on the border of an open mesh, from beyond which it is
    touched along any direction; an edge when its two faces are coplanar."""
    from icr.fingertip_field import (
        _COPLANAR,
        _edge_face_normals,
        _flat_vertex_normals,
        _lookup_edges,
    )

    def coplanar_edges(mesh, edges):
        n_a, n_b = _lookup_edges(
            _edge_face_normals(mesh), edges[:, 0], edges[:, 1], len(mesh.vertices)
        )
        return np.einsum("sd,sd->s", n_a, n_b) > _COPLANAR, n_a

    grid = np.stack(np.meshgrid(np.arange(4.0), np.arange(4.0), indexing="ij"), -1).reshape(-1, 2)
    verts = np.column_stack([grid, np.zeros(len(grid))]) * 0.01
    faces = []
    for i in range(3):
        for j in range(3):
            a, b, c, d = 4 * i + j, 4 * i + j + 1, 4 * (i + 1) + j, 4 * (i + 1) + j + 1
            faces += [(a, c, b), (b, c, d)]
    sheet = trimesh.Trimesh(verts, faces, process=False)
    flat_v = _flat_vertex_normals(sheet)
    interior = {5, 6, 9, 10}
    assert {int(v) for v in np.flatnonzero(np.isfinite(flat_v[:, 0]))} == interior
    np.testing.assert_allclose(np.abs(flat_v[sorted(interior), 2]), 1.0)
    edges = np.asarray(sheet.edges_unique)
    flat, normals = coplanar_edges(sheet, edges)
    inner = np.isin(
        edges[:, 0] * 16 + edges[:, 1],
        np.sort(sheet.face_adjacency_edges, axis=1) @ np.array([16, 1]),
    )
    assert np.array_equal(
        flat, inner
    )  # every inner edge lies in the plane; border ones have one face
    np.testing.assert_allclose(np.abs(normals[flat, 2]), 1.0)
    cube = trimesh.creation.box(extents=(0.02, 0.02, 0.02)).subdivide()
    flat_v = _flat_vertex_normals(cube)
    assert (
        coplanar_edges(cube, np.asarray(cube.edges_unique))[0].sum() == 48
    )  # the sides' inner edges
    assert np.isfinite(flat_v[:, 0]).sum() == 6  # the centres of the sides, not edges or corners


def test_splitting_nothing_keeps_a_fingertip_surface():
    """No face split (an empty set, or zero levels): the same faces, sets and generators, and
    the contact sets are not asked for zero faces (which once raised)."""
    surface = _fingertip_surface(MODELS / "knight.obj", 0.0044)
    every = np.arange(surface.n_faces)
    for faces, levels in (([], 2), ([0, 1], 0)):
        fine, parent, central = surface.subdivided(faces, levels)
        np.testing.assert_array_equal(parent, every)
        np.testing.assert_array_equal(central, every)
        np.testing.assert_array_equal(fine.touched, surface.touched)
        np.testing.assert_array_equal(fine.wrenches, surface.wrenches)
        np.testing.assert_array_equal(fine.generators(every), surface.generators(every))


def test_pieces_of_a_face_with_one_feature_take_it_over_as_sampling_them_finds():
    """Faces split by ``subdivided`` whose samples all touched one feature pass it to their
    pieces without sampling them; against sampling every piece again (``contact_sets``): the
    same features, object faces, generators and centroid wrenches, on a patch of the knight's
    faces split once and then split again (the pieces of pieces inherit in turn)."""
    from icr.fingertip_field import sole_features

    surface = _fingertip_surface(MODELS / "knight.obj", 0.0044)
    one = surface.sole_features[:, 0] >= 0
    patch = np.concatenate(  # faces of one feature and of several, side by side
        [np.flatnonzero(surface.valid & one)[:200], np.flatnonzero(surface.valid & ~one)[:200]]
    )
    once, first, _ = surface.subdivided(patch, 1)
    split = np.flatnonzero(np.isin(first, patch))
    fine, parent, _ = once.subdivided(split, 1)
    sole = once.sole_features
    pieces = np.flatnonzero(np.isin(parent, split))
    inherited = pieces[sole[parent[pieces], 0] >= 0]
    assert inherited.size > 1000 and inherited.size < pieces.size  # both paths are taken
    again = contact_sets(
        surface.base.mesh,
        fine.mesh.vertices,
        fine.mesh.faces[pieces],
        reference_point=surface.reference_point,
        torque_length=surface.torque_length,
    )
    np.testing.assert_array_equal(fine.sole_features[pieces], sole_features(again.features))
    width = again.touched.shape[1]
    np.testing.assert_array_equal(fine.touched[pieces, :width], again.touched)
    assert (fine.touched[pieces, width:] == -1).all()
    for k, f in enumerate(pieces):
        np.testing.assert_array_equal(fine.contact_generators.face(f), again.table.face(k))
    from icr.wrench import contact_wrenches

    np.testing.assert_array_equal(
        fine.wrenches[pieces],
        contact_wrenches(
            again.centroid_contacts,
            again.centroid_normals,
            surface.reference_point,
            surface.torque_length,
        ),
    )


def test_face_lists_agree_with_trimeshs_padded_vertex_faces():
    """The list-based unions of faces around features, coplanar rings and flat-vertex normals
    equal slow references built on trimesh's padded ``vertex_faces`` (tests/reference.py), on
    the refined knight (coplanar pieces, vertices of high valence) and the open sheet."""
    from reference import coplanar_ring_loop, faces_around_padded, flat_vertex_normals_padded

    from icr.fingertip_field import (
        _coplanar_ring,
        _faces_around_rows,
        _flat_vertex_normals,
        _unique_rows,
    )

    knight = icr.load_surface(MODELS / "knight.obj").refined(0.002).mesh
    sheet = trimesh.Trimesh(
        *trimesh.remesh.subdivide(
            np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]),
            np.array([[0, 1, 2], [1, 3, 2]]),
        )
    )
    # the refined knight has vertices of far higher valence than most (the padded case)
    assert np.bincount(np.asarray(knight.faces).ravel()).max() >= 12
    rng = np.random.default_rng(5)
    for mesh in (knight, sheet):
        faces = rng.integers(0, len(mesh.faces), 400)
        bary = rng.dirichlet(np.ones(3), 400)
        bary[:150] = np.eye(3)[rng.integers(0, 3, 150)]  # at vertices
        bary[150:300, rng.integers(0, 3)] = 0  # on edges
        bary /= bary.sum(axis=1, keepdims=True)
        points = np.einsum("nk,nkd->nd", bary, mesh.triangles[faces])
        feats = _unique_rows(features_of(mesh, points, faces).reshape(100, 4, 3))
        got = _faces_around_rows(mesh, feats)
        ref = faces_around_padded(mesh, feats.reshape(-1, 3)).reshape(100, -1)
        for g, r in zip(got, ref, strict=True):
            assert g[g >= 0].tolist() == sorted(set(r[r >= 0].tolist()))
        np.testing.assert_array_equal(_coplanar_ring(mesh, got), coplanar_ring_loop(mesh, got))
        np.testing.assert_array_equal(_flat_vertex_normals(mesh), flat_vertex_normals_padded(mesh))


def test_unpadded_generator_rows_are_each_faces_own():
    """``generator_rows`` gives each face exactly its own generators, in the table's order, and
    the reach over them (``face_reach_of``, one ``reduceat``) equals the minimum over the padded
    array of :meth:`ContactSurface.generators` (padding repeats a face's own generator); on a
    point-contact surface it is the corner wrenches."""
    from icr.regions import face_reach_of

    rng = np.random.default_rng(3)
    tips = _fingertip_surface(MODELS / "knight.obj", 0.0044)
    point = icr.load_surface(MODELS / "knight.obj")
    normals = rng.normal(size=(5, 6))
    for surface in (tips, point):
        faces = rng.choice(surface.n_faces, 300, replace=False)
        for estimate in (False, True):
            rows, begin = surface.generator_rows(faces, estimate=estimate)
            padded = surface.estimate_generators(faces) if estimate else surface.generators(faces)
            ends = np.append(begin[1:], len(rows))
            for k in range(len(faces)):
                own = rows[begin[k] : ends[k]]
                assert len(own) >= 1
                # every padded generator is one of the face's own, and each own one is there
                d = np.abs(padded[k][:, None] - own[None]).max(axis=2)
                assert (d.min(axis=1) == 0).all() and (d.min(axis=0) == 0).all()
            reach = face_reach_of(surface, faces, normals, estimate=estimate)
            # the same dot products; only BLAS's order of summation may differ
            np.testing.assert_allclose(
                reach, (padded @ normals.T).min(axis=1), rtol=1e-12, atol=1e-15
            )


def test_generator_table_blocks_read_as_one_concatenated_table():
    """Replacing faces adds a block instead of copying the rows; every read (padded, gathered,
    one face) must give what a table over the concatenated rows gives, through chains of
    replacements and takes (the reference indexes one ``np.concatenate`` of the blocks), for
    faces whose rows lie in the first block, in later ones, in both, and for no faces."""
    from icr.generator_table import GeneratorTable

    rng = np.random.default_rng(5)

    def random_table(n):
        count = rng.integers(1, 6, size=n)
        start = np.concatenate([[0], np.cumsum(count)[:-1]])
        return GeneratorTable(rng.normal(size=(int(count.sum()), 6)), start, count)

    table = random_table(40)
    for _ in range(4):  # a chain, as certification splits faces of split surfaces
        parent = rng.integers(0, len(table), size=len(table) + 10)
        children = rng.choice(len(parent), size=12, replace=False)
        table = table.take(parent).replaced(children, random_table(12))
    assert len(table.blocks) == 5
    flat = np.concatenate(table.blocks)
    faces = rng.permutation(len(table))[:30]
    first = len(table.blocks[0])
    head = np.flatnonzero(table.start + table.count <= first)  # rows of the first block only
    tail = np.flatnonzero(table.start >= first)  # of later blocks only
    assert head.size and tail.size and (table.start[faces] < first).any()
    assert (table.start[faces] >= first).any()  # faces: rows in both
    for some in (faces, head, tail, head[:0]):
        c = table.count[some]
        width = np.arange(c.max() if c.size else 0)
        idx = table.start[some][:, None] + np.minimum(width, c[:, None] - 1)
        np.testing.assert_array_equal(table.padded(some), flat[idx])
        rows, begin = table.gathered(some)
        expected = [flat[s : s + n] for s, n in zip(table.start[some], c, strict=True)]
        np.testing.assert_array_equal(rows, np.concatenate([np.zeros((0, 6)), *expected]))
        np.testing.assert_array_equal(begin, np.concatenate([[0], np.cumsum(c)[:-1]])[: len(c)])
    for f in faces[:5]:
        np.testing.assert_array_equal(
            table.face(f), flat[table.start[f] : table.start[f] + table.count[f]]
        )


def test_each_mesh_table_is_built_once_when_threads_ask_at_once():
    """The certification measures grasps in two threads, and both ask for the object's tables
    (:func:`icr.fingertip_field._per_mesh`): a table is built by one thread while the others
    wait, and all get that one (without the lock, eight threads asking at once built it
    several times, each getting its own)."""
    import threading
    import time

    from icr.fingertip_field import _per_mesh

    mesh = trimesh.creation.box((0.05, 0.06, 0.07))
    builds = []

    def slow_table(m):
        builds.append(threading.get_ident())
        time.sleep(0.05)  # long enough for every thread to ask before the first is done
        return object()

    got = []
    threads = [
        threading.Thread(target=lambda: got.append(_per_mesh(mesh, slow_table))) for _ in range(8)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(builds) == 1 and len(got) == 8 and all(g is got[0] for g in got)
