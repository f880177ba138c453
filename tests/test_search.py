"""Algorithm 1: force closure found, checked by qhull, repeatably; no grasp, no answer."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from reference import quality_qhull

import icr


@pytest.mark.parametrize("seed", range(4))
def test_finds_force_closure_on_models(model_surface, seed):
    r = icr.find_force_closure_grasp(model_surface, rng=seed)
    faces = list(r.grasp.faces)
    assert len(set(faces)) == 7
    q = quality_qhull(model_surface.wrenches[faces])
    assert q > 0
    np.testing.assert_allclose(r.grasp.quality, q, atol=1e-12)  # qhull rounding on O(1) data
    assert len(r.distances) == r.iterations + 1


def test_same_seed_same_grasp(knight_surface):
    a = icr.find_force_closure_grasp(knight_surface, rng=7)
    b = icr.find_force_closure_grasp(knight_surface, rng=np.random.default_rng(7))
    assert a.grasp == b.grasp and a.distances == b.distances


def test_more_fingers_stay_force_closure(box_surface):
    r = icr.find_force_closure_grasp(box_surface, n_fingers=9, rng=1)
    assert len(set(r.grasp.faces)) == 9
    np.testing.assert_allclose(
        r.grasp.quality, quality_qhull(box_surface.wrenches[list(r.grasp.faces)]), atol=1e-12
    )
    assert r.grasp.quality > 0


def _surface(mesh):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return icr.load_surface(mesh)


def test_body_of_revolution_has_no_force_closure():
    # every cone side triangle is symmetric about its meridian: no torque about the axis
    cone = _surface(trimesh.creation.cone(0.05, 0.1, sections=64))
    with pytest.raises(icr.NoForceClosureError, match="body of revolution"):
        icr.find_force_closure_grasp(cone, rng=0)


def test_faceted_sphere_is_flagged_near_symmetric():
    sphere = _surface(trimesh.creation.icosphere(3))
    assert sphere.symmetry.near_symmetric()
    result = icr.compute_icr(trimesh.creation.icosphere(3), seed=0)
    assert any("nearly rotationally symmetric" in w for w in result.warnings)


def test_models_are_not_flagged_near_symmetric(model_surface):
    assert not model_surface.symmetry.near_symmetric()
    assert model_surface.symmetry.admits_force_closure()


def test_quality_bound_is_an_upper_bound(knight_surface):
    bound = knight_surface.symmetry.quality_bound
    for seed in range(3):
        p = icr.run_pipeline(knight_surface, seed=seed)
        assert p.result.quality <= bound


def test_bad_parameters(box_surface):
    with pytest.raises(icr.ParameterError, match="n_fingers must be an integer >= 7"):
        icr.find_force_closure_grasp(box_surface, n_fingers=6)
    with pytest.raises(icr.ParameterError, match="n_fingers"):
        icr.find_force_closure_grasp(box_surface, n_fingers=7.5)
    with pytest.raises(icr.ParameterError, match="rng"):
        icr.find_force_closure_grasp(box_surface, rng="zero")
    with pytest.raises(icr.ParameterError, match="max_iterations"):
        icr.find_force_closure_grasp(box_surface, max_iterations=0)


def test_fewer_faces_than_fingers():
    box = _surface(trimesh.creation.box((0.1, 0.2, 0.3)))  # 12 faces
    with pytest.raises(icr.ParameterError, match="fewer than n_fingers=13"):
        icr.find_force_closure_grasp(box, n_fingers=13)
