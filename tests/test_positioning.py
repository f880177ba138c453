"""Positioning tolerance of the regions, where the answer is known."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import MODELS

import icr
from icr.positioning import region_tolerances


def _top_side(surface):
    """All faces of the box's z = +0.125 m side (0.12 x 0.15 m)."""
    return np.flatnonzero(np.isclose(surface.points[:, 2], 0.125) & (surface.normals[:, 2] < 0))


def test_radius_on_a_box_side_is_the_distance_to_its_edges(box_surface):
    side = _top_side(box_surface)
    assert len(side) == 2 * 12 * 15
    rng = np.random.default_rng(0)
    for seed in rng.choice(side, size=20, replace=False):
        x, y = box_surface.points[seed, :2]
        expected = min(x + 0.06, 0.06 - x, y + 0.075, 0.075 - y)
        (r,) = region_tolerances(box_surface, [seed], [side])
        np.testing.assert_allclose(r, expected, rtol=1e-12)  # flat: geodesic = Euclidean


def test_radius_of_a_single_face_is_a_third_of_its_smallest_height(knight_surface):
    tri = knight_surface.mesh.triangles
    for f in (0, 100, 2000):
        edges = np.linalg.norm(tri[f] - np.roll(tri[f], 1, axis=0), axis=1)
        height = 2 * knight_surface.mesh.area_faces[f] / edges.max()
        (r,) = region_tolerances(knight_surface, [f], [[f]])
        np.testing.assert_allclose(r, height / 3, rtol=1e-9)


def test_a_region_covering_a_closed_surface_is_unbounded(box_surface):
    (r,) = region_tolerances(box_surface, [0], [np.arange(box_surface.n_faces)])
    assert r == np.inf


def test_face_coverage_results_carry_the_tolerance(tmp_path):
    result = icr.compute_icr(MODELS / "box.obj", alpha=0.5, coverage="face", seed=0)
    radii = result.tolerance["radii_m"]
    assert len(radii) == 7 and result.tolerance["min_m"] == pytest.approx(min(radii))
    path = result.save(tmp_path / "r.json")
    assert json.loads(path.read_text())["tolerance"] == result.tolerance
    assert icr.compute_icr(MODELS / "box.obj", seed=0).tolerance is None  # centroid coverage


def _slow_boundary_distance(surface, point, region):
    """Distance from a point to the edges of only one region face, edge by edge in Python."""
    count = {}
    for f in region:
        a, b, c = (int(v) for v in surface.mesh.faces[f])
        for e in ((a, b), (b, c), (c, a)):
            key = tuple(sorted(e))
            count[key] = count.get(key, 0) + 1
    best = np.inf
    for (i, j), k in count.items():
        if k != 1:
            continue
        p, q = surface.mesh.vertices[i], surface.mesh.vertices[j]
        t = np.clip(np.dot(point - p, q - p) / np.dot(q - p, q - p), 0, 1)
        best = min(best, float(np.linalg.norm(p + t * (q - p) - point)))
    return best


def test_aim_point_is_the_farthest_candidate_from_the_boundary(knight_surface):
    """Against brute force over every centroid and corner of the region's faces."""
    rng = np.random.default_rng(3)
    nb = knight_surface.neighbours
    for seed in rng.choice(knight_surface.n_faces, size=4, replace=False):
        region = {int(seed)}
        for _ in range(6):  # a blob of faces around the seed
            region |= set(nb[list(region)].indices.tolist())
        region = sorted(region)
        aims = icr.aim_points(knight_surface, [region])
        cands = np.vstack(
            [
                knight_surface.points[region],
                knight_surface.mesh.vertices[knight_surface.mesh.faces[region]].reshape(-1, 3),
            ]
        )
        slow = max(_slow_boundary_distance(knight_surface, c, region) for c in cands)
        np.testing.assert_allclose(aims.radii[0], slow, rtol=1e-12)  # the same number, exactly
        assert _slow_boundary_distance(knight_surface, aims.points[0], region) == pytest.approx(
            aims.radii[0], rel=1e-12
        )


def test_aim_point_of_a_box_side_is_its_middle(box_surface):
    side = _top_side(box_surface)
    aims = icr.aim_points(box_surface, [side])
    # the side is 0.12 x 0.15 m: the farthest point from its rim is 0.06 m from it
    np.testing.assert_allclose(aims.radii[0], 0.06, rtol=1e-12)
    assert abs(aims.points[0][0]) < 1e-12
