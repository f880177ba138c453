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
