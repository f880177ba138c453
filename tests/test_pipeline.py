"""The one-call pipeline: determinism, invariance under rigid motions and finger order."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import MODELS
from scipy.spatial.transform import Rotation

import icr


def _comparable(result):
    d = result.to_dict()
    d.pop("timings_s")
    return d


def test_same_seed_same_result_bit_for_bit():
    a = icr.compute_icr(MODELS / "knight.obj", seed=3)
    b = icr.compute_icr(MODELS / "knight.obj", seed=3)
    assert _comparable(a) == _comparable(b)


def test_other_seed_other_start():
    a = icr.compute_icr(MODELS / "box.obj", seed=1)
    b = icr.compute_icr(MODELS / "box.obj", seed=2)
    assert a.initial_grasp.faces != b.initial_grasp.faces


def test_result_summary(knight_surface):
    r = icr.run_pipeline(knight_surface, alpha=0.5, seed=0).result
    assert r.min_quality == pytest.approx(0.5 * r.quality, rel=1e-12)
    assert r.improvement_factor == pytest.approx(r.quality / r.initial_grasp.quality)
    assert r.n_grasps == int(np.prod(r.region_sizes))
    assert [reg[0] for reg in r.regions] == list(r.grasp.faces)
    assert r.history["optimization_quality"][-1] == r.quality
    assert r.iterations["optimization"] == len(r.history["optimization_quality"]) - 1


def _moved(mesh, seed):
    rng = np.random.default_rng(seed)
    t = np.eye(4)
    t[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    t[:3, 3] = rng.normal(scale=0.5, size=3)
    moved = mesh.copy()
    moved.apply_transform(t)
    return moved


@pytest.mark.parametrize("seed", range(3))
def test_quality_and_regions_invariant_under_rigid_motion(seed):
    mesh = trimesh.load(MODELS / "knight.obj", force="mesh")
    a = icr.load_surface(mesh)
    b = icr.load_surface(_moved(mesh, seed))
    np.testing.assert_allclose(b.torque_length, a.torque_length, rtol=1e-9)
    grasp = icr.run_pipeline(a, alpha=0.5, seed=seed).result.grasp
    # forces and scaled torques rotate alike: the wrench space moves by an orthogonal map.
    # Coordinates of order 0.5 m against features of 1e-4 m keep ~1e-12 relative rounding.
    np.testing.assert_allclose(
        icr.grasp_quality(b.wrenches[list(grasp.faces)]), grasp.quality, rtol=1e-8
    )
    ra = icr.compute_regions(a, grasp, alpha=0.5)
    rb = icr.compute_regions(b, grasp, alpha=0.5)
    assert ra.faces == rb.faces


def test_quality_and_regions_follow_finger_order(box_surface):
    grasp = icr.run_pipeline(box_surface, alpha=0.5, seed=4).result.grasp
    base = icr.compute_regions(box_surface, grasp, alpha=0.5)
    rng = np.random.default_rng(0)
    for _ in range(3):
        perm = rng.permutation(7)
        shuffled = icr.Grasp(tuple(grasp.faces[k] for k in perm), grasp.quality)
        reg = icr.compute_regions(box_surface, shuffled, alpha=0.5)
        np.testing.assert_allclose(
            icr.grasp_quality(box_surface.wrenches[list(shuffled.faces)]),
            grasp.quality,
            rtol=1e-12,
        )
        assert reg.faces == tuple(base.faces[k] for k in perm)
        assert reg.min_quality == pytest.approx(base.min_quality, rel=1e-12)


def test_bad_settings_fail_before_any_work():
    with pytest.raises(icr.ParameterError, match="alpha"):
        icr.compute_icr(MODELS / "box.obj", alpha=2)
    with pytest.raises(icr.ParameterError, match="coverage"):
        icr.compute_icr(MODELS / "box.obj", coverage="edges")
    with pytest.raises(icr.ParameterError, match="seed"):
        icr.compute_icr(MODELS / "box.obj", seed=-1)
