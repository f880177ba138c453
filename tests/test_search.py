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


def test_thin_plate_with_fingertips_has_force_closure():
    # a 0.5 mm sheet: of its 18,497 usable fingertip faces 1,073 lie on the rim, and 86 of
    # 20,000 random draws of seven spanned R^6, so 1,000 draws failed one start in 75; seed 11
    # was told "the object admits no frictionless force-closure grasp" (with 100 draws before
    # a start is built, about two seeds in three build theirs)
    from icr.pipeline import prepare_surface

    sheet = prepare_surface(
        _surface(trimesh.creation.box((0.1, 0.1, 0.0005))), finger_radius=0.004, coverage="face"
    )
    for seed in range(12):
        r = icr.find_force_closure_grasp(sheet, rng=seed)
        q = quality_qhull(sheet.wrenches[list(r.grasp.faces)])
        assert q > 0
        np.testing.assert_allclose(r.grasp.quality, q, atol=1e-12)


def test_start_built_where_random_draws_do_not_span():
    from icr.numerics import DEFAULT_TOLERANCES
    from icr.quality import simplex_inverse
    from icr.search import _random_start

    rng = np.random.default_rng(0)
    flat = np.zeros((5000, 6))
    flat[:, :3] = rng.normal(size=(5000, 3))  # three dimensions: 4 affinely independent at most
    wrenches = np.vstack([flat + 0.3, rng.normal(size=(10, 6))])
    # a random seven holds three of the ten others once in ~4e6 draws
    faces, inv = _random_start(rng, np.arange(len(wrenches)), wrenches, DEFAULT_TOLERANCES)
    assert len(set(faces.tolist())) == 7
    assert (faces >= 5000).sum() >= 3
    np.testing.assert_array_equal(inv, simplex_inverse(wrenches[faces], DEFAULT_TOLERANCES))
    m = np.vstack([wrenches[faces].T, np.ones(7)])
    assert np.linalg.matrix_rank(m) == 7
    # five dimensions in all: no seven span R^6, and the error says so
    five = rng.normal(size=(300, 6))
    five[:, 5] = 0.2
    with pytest.raises(icr.NoForceClosureError, match="span only 5 of the 6 dimensions"):
        _random_start(rng, np.arange(300), five, DEFAULT_TOLERANCES)


def test_search_restarts_when_it_wanders(monkeypatch):
    # the robosuite bottle with point contacts, seed 7, crept towards the origin for 5,000
    # replacements (its centroid nearest at the 2,386th, 0.0322 away) and gave up ("the object
    # may admit none")
    from conftest import shared_mesh

    from icr import search
    from icr.pipeline import prepare_surface

    bottle = prepare_surface(_surface(shared_mesh("robosuite/bottle.obj")), coverage="face")
    r = icr.find_force_closure_grasp(bottle, rng=7, max_iterations=600)  # 121 with a restart
    assert r.restarts >= 1
    q = quality_qhull(bottle.wrenches[list(r.grasp.faces)])
    assert q > 0
    np.testing.assert_allclose(r.grasp.quality, q, atol=1e-12)
    with monkeypatch.context() as m:  # without the restarts it still creeps at the 600th
        m.setattr(search, "_STALL", 10**9)
        with pytest.raises(icr.NoForceClosureError, match="in 600 iterations"):
            icr.find_force_closure_grasp(bottle, rng=7, max_iterations=600)
