"""Conforming red-green refinement, against trimesh's subdivision and a brute-force search for
T-junctions."""

import numpy as np
import pytest
import trimesh
from trimesh.remesh import subdivide

from icr.refinement import split_conforming


def _triangle_set(vertices, faces):
    """Each triangle as the sorted tuple of its rounded corner coordinates."""
    tri = np.round(np.asarray(vertices)[np.asarray(faces)], 12)
    return sorted(tuple(sorted(map(tuple, t))) for t in tri)


def _t_junctions(vertices, faces):
    """Vertices lying inside an edge of some face (brute force over every vertex and edge)."""
    v = np.asarray(vertices)
    found = 0
    for f in np.asarray(faces):
        for i in range(3):
            a, b = v[f[i]], v[f[(i + 1) % 3]]
            ab = b - a
            t = (v - a) @ ab / (ab @ ab)
            dist = np.linalg.norm(v - a - t[:, None] * ab, axis=1)
            found += int(np.sum((t > 1e-9) & (t < 1 - 1e-9) & (dist < 1e-12)))
    return found


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=1)


def test_splitting_every_face_is_trimeshs_subdivision(sphere):
    red = np.ones(len(sphere.faces), dtype=bool)
    v, f, parent, central, _ = split_conforming(sphere.vertices, sphere.faces, red)
    v_ref, f_ref = subdivide(sphere.vertices, sphere.faces)
    assert _triangle_set(v, f) == _triangle_set(v_ref, f_ref)
    np.testing.assert_array_equal(np.bincount(parent), np.full(len(sphere.faces), 4))
    # the medial child keeps its face's centroid
    np.testing.assert_allclose(
        v[f[central]].mean(axis=1), sphere.triangles_center, rtol=0, atol=1e-15
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_partial_split_leaves_no_t_junction(sphere, seed):
    rng = np.random.default_rng(seed)
    red = rng.random(len(sphere.faces)) < 0.2
    keep = ~red & (rng.random(len(sphere.faces)) < 0.2)
    v, f, parent, central, closed = split_conforming(sphere.vertices, sphere.faces, red, keep)
    # trimesh's own split of the same faces leaves T-junctions: the brute force sees them
    v_t, f_t = subdivide(sphere.vertices, sphere.faces, face_index=np.flatnonzero(red))
    assert _t_junctions(v_t, f_t) > 0
    assert _t_junctions(v, f) == 0
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    np.testing.assert_allclose(mesh.area, sphere.area, rtol=1e-12)
    # children lie in their face's plane, wound the same way
    normals = trimesh.triangles.normals(v[f])[0]
    np.testing.assert_allclose(normals, sphere.face_normals[parent], atol=1e-12)
    assert (closed >= red).all()
    counts = np.bincount(parent, minlength=len(sphere.faces))
    assert set(counts[closed].tolist()) == {4}
    assert set(counts[~closed].tolist()) <= {1, 2}
    # kept faces are never bisected, and every face with a child of its centroid has one
    assert (counts[keep] != 2).all()
    at = central >= 0
    np.testing.assert_array_equal(at, counts != 2)
    np.testing.assert_allclose(
        v[f[central[at]]].mean(axis=1), sphere.triangles_center[at], rtol=0, atol=1e-15
    )
