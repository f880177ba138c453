"""The object faces a fingertip touches from each face of the surface of centres, against coal."""

from __future__ import annotations

import warnings

import coal
import numpy as np
import pytest
from conftest import MODELS, shared_mesh

import icr
from icr.fingertip_field import feature_faces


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


def _misses(surface, faces, rng, n, nearest):
    """Random fingertip centres on the given faces whose contact feature (coal) touches an
    object face not recorded for their face, and the gaps to the object."""
    picks = rng.choice(faces, size=n)
    bary = rng.dirichlet(np.ones(3), size=n)
    points = np.einsum("nk,nkd->nd", bary, surface.mesh.triangles[picks])
    found = [nearest(x) for x in points]
    near = np.array([f[0] for f in found])
    around = feature_faces(surface.base.mesh, near, np.array([f[1] for f in found]))
    missing = 0
    for k, f in enumerate(picks):
        recorded = set(surface.touched[f][surface.touched[f] >= 0].tolist())
        missing += not set(around[k][around[k] >= 0].tolist()) <= recorded
    return missing, np.linalg.norm(near - points, axis=1)


@pytest.mark.parametrize("name", ["knight", "mug"])
def test_coal_contacts_of_region_points_lie_among_the_recorded_faces(name):
    """1,000 fingertip centres at random on the certified regions (faces split twice and
    sampled again): the object face coal finds nearest, and every face around its feature, is
    among the faces recorded for that face, so the contact's wrench lies in the hull the zone
    test used; the sphere centred there touches the object (its gap is the finger radius)."""
    path = MODELS / "knight.obj" if name == "knight" else shared_mesh("ycb/025_mug.obj")
    radius = 0.0044 if name == "knight" else 0.008
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = icr.analyse(
            icr.load_surface(path), finger_radius=radius, coverage="face", alpha=0.5, seed=0
        )
    surface = p.surface
    faces = np.concatenate([np.asarray(r) for r in p.result.regions])
    missing, gap = _misses(
        surface, faces, np.random.default_rng(0), 1000, _coal_nearest(surface.base.mesh)
    )
    assert missing == 0, f"{missing} of 1000 region contacts touch a face not recorded"
    # flat faces under the curved surface of centres: within 5 % of the radius
    np.testing.assert_allclose(gap, radius, rtol=0.05)


def test_box_sides_touch_their_own_face(box_surface):
    """On a flat side of the box a fingertip touches that side only: one object face, whose
    corner wrenches are those of point contacts there."""
    surface = _fingertip_surface(MODELS / "box.obj", 0.008)
    sizes = (surface.touched >= 0).sum(axis=1)
    flat = np.abs(np.abs(surface.normals).max(axis=1) - 1) < 1e-9  # faces parallel to a side
    assert np.median(sizes[flat & surface.valid]) <= 2
    # the wrench of a face's centroid is the exact contact's: a normal of the box
    n = surface.wrenches[flat & surface.valid, :3]
    np.testing.assert_allclose(np.abs(n).max(axis=1), 1.0, atol=1e-9)
