"""Positioning-error study: projection onto the surface, and the guarantee within tolerance."""

from __future__ import annotations

import numpy as np

import icr
import sim
from sim.study import error_curve, project_to_surface


def test_projection_onto_a_box_side(box_surface):
    prox = sim.ObjectProximity(box_surface.mesh)
    rng = np.random.default_rng(0)
    pts = np.column_stack(
        [rng.uniform(-0.05, 0.05, 10), rng.uniform(-0.07, 0.07, 10), np.full(10, 0.125)]
    )
    lifted = pts + np.array([0, 0, 0.003])  # 3 mm above the top side
    proj, faces = project_to_surface(prox, lifted)
    np.testing.assert_allclose(proj, pts, atol=1e-12)
    np.testing.assert_allclose(box_surface.normals[faces], [[0, 0, -1]] * 10, atol=1e-12)


def test_fingers_within_the_tolerance_keep_the_guarantee(box_surface):
    p = icr.pipeline.analyse(box_surface, alpha=0.5, coverage="face", seed=2, max_edge=None)
    result, surface = p.result, p.surface
    prox = sim.ObjectProximity(surface.mesh)
    aims = icr.aim_points(surface, result.regions)
    tol = result.tolerance["min_m"]
    curve = error_curve(
        surface,
        prox,
        aims.points,
        aims.faces,
        result.regions,
        result.min_quality,
        tol,
        [0.3 * tol, tol, 5 * tol],
        n=150,
        rng=0,
    )
    assert curve[0].within_tolerance > 0
    assert all(c.within_tolerance_below_min == 0 for c in curve)
    # larger errors leave the regions more often
    assert curve[0].inside_regions >= curve[-1].inside_regions
    assert curve[-1].inside_regions < 1
