"""Algorithm 2: the quality rises to a local optimum that brute force over qhull confirms."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MODELS
from reference import face_quality_qhull, quality_qhull

import icr


def _no_single_replacement_improves(surface, grasp):
    """Brute force with qhull: no candidate beyond the nearest facet, replacing any of its six
    vertices, gives a higher quality."""
    w = surface.wrenches
    faces = np.array(grasp.faces)
    facets = icr.hull_facets(w[faces])
    j = int(np.argmin(facets.distances))
    normal, q = facets.normals[j], facets.distances[j]
    beyond = [c for c in surface.candidates if w[c] @ normal > q + 1e-12 and c not in faces]
    best = 0.0
    for c in beyond:
        for i in facets.vertices[j]:
            trial = faces.copy()
            trial[i] = c
            best = max(best, quality_qhull(w[trial]))
    return best, q


@pytest.mark.parametrize("method", ["first", "steepest"])
def test_reaches_a_local_optimum(model_surface, method):
    start = icr.find_force_closure_grasp(model_surface, rng=2).grasp
    r = icr.optimize_grasp(model_surface, start, method=method, rng=2)
    assert r.qualities[0] == pytest.approx(start.quality)
    assert np.all(np.diff(r.qualities) > 0), "quality must rise strictly at every step"
    assert r.iterations == len(r.qualities) - 1
    np.testing.assert_allclose(
        r.grasp.quality, quality_qhull(model_surface.wrenches[list(r.grasp.faces)]), atol=1e-12
    )
    best, q = _no_single_replacement_improves(model_surface, r.grasp)
    # improvements smaller than the acceptance threshold (1e-9 relative) do not count
    assert best <= q * (1 + 1e-9) + 1e-12


def test_more_fingers_optimise_with_qhull(box_surface):
    start = icr.find_force_closure_grasp(box_surface, n_fingers=8, rng=0).grasp
    r = icr.optimize_grasp(box_surface, start, method="first", rng=0, max_iterations=15)
    assert np.all(np.diff(r.qualities) > 0)
    assert r.grasp.quality > start.quality
    np.testing.assert_allclose(
        r.grasp.quality, quality_qhull(box_surface.wrenches[list(r.grasp.faces)]), atol=1e-12
    )


def test_same_seed_same_optimum(knight_surface):
    start = icr.find_force_closure_grasp(knight_surface, rng=4).grasp
    a = icr.optimize_grasp(knight_surface, start, method="first", rng=4)
    b = icr.optimize_grasp(knight_surface, start, method="first", rng=4)
    assert a.grasp == b.grasp and a.qualities == b.qualities


def test_rejects_bad_grasps(box_surface):
    start = icr.find_force_closure_grasp(box_surface, rng=0).grasp
    with pytest.raises(icr.ParameterError, match="method"):
        icr.optimize_grasp(box_surface, start, method="newton")
    not_fc = icr.Grasp(faces=tuple(range(7)), quality=0.0)  # seven faces of one side
    with pytest.raises(icr.NoForceClosureError, match="not force closure"):
        icr.optimize_grasp(box_surface, not_fc)
    with pytest.raises(icr.ParameterError, match="distinct"):
        icr.optimize_grasp(box_surface, icr.Grasp(faces=(0, 0, 1, 2, 3, 4, 5), quality=0.0))
    with pytest.raises(icr.ParameterError, match=r"in \[0, 3421\]"):
        icr.optimize_grasp(box_surface, icr.Grasp(faces=(0, 1, 2, 3, 4, 5, 99999), quality=0.0))


def test_face_optimum_is_local_by_brute_force(box_surface):
    s = box_surface
    start = icr.find_force_closure_grasp(s, rng=8).grasp
    r = icr.optimize_grasp(s, start, coverage="face", rng=8)
    assert np.all(np.diff(r.qualities) > 0) and np.all(np.diff(r.face_qualities) > 0)
    floor = icr.optimize.FACE_PHASE_FLOOR * r.qualities[-1]
    assert r.grasp.quality > floor
    faces = np.array(r.grasp.faces)
    qf = face_quality_qhull(s.vertex_wrenches[faces], s.wrenches[faces])
    np.testing.assert_allclose(r.grasp.face_quality, qf, atol=1e-12)
    # the limiting facet is the one attaining the face quality; try every candidate face in
    # place of each of its six vertices
    facets = icr.hull_facets(s.wrenches[faces])
    reach = s.vertex_wrenches[faces] @ facets.normals.T
    per_facet = [min(reach[k][:, f].min() for k in facets.vertices[f]) for f in range(7)]
    j = int(np.argmin(per_facet))
    best = -np.inf
    for c in s.candidates[::3]:  # every third face: ~7000 qhull hulls
        if c in faces:
            continue
        for i in facets.vertices[j]:
            trial = faces.copy()
            trial[i] = c
            if quality_qhull(s.wrenches[trial]) <= floor:  # moves the second phase excludes
                continue
            best = max(best, face_quality_qhull(s.vertex_wrenches[trial], s.wrenches[trial]))
    assert best <= qf + 1e-9 * abs(qf) + 1e-12


def test_spacing_mask_agrees_with_brute_force(box_surface):
    """Spacing.allowed against building every replaced grasp and measuring its least pairwise
    distance with numpy: a move is allowed exactly when that is at least min(2 r, the grasp's
    own least distance)."""
    from icr.finger_spacing import Spacing

    rng = np.random.default_rng(5)
    points = rng.uniform(-0.05, 0.05, size=(400, 3))
    spacing = Spacing(points, 0.03)
    for _ in range(20):
        faces = rng.choice(400, size=7, replace=False)
        cands = rng.choice(400, size=50, replace=False)
        verts = rng.choice(7, size=3, replace=False)
        mask = spacing.allowed(cands, faces, verts)
        p = points[faces]
        own = min(np.linalg.norm(p[a] - p[b]) for a in range(7) for b in range(a))
        for ci, c in enumerate(cands):
            for vi, i in enumerate(verts):
                trial = faces.copy()
                trial[i] = c
                q = points[trial]
                least = min(np.linalg.norm(q[a] - q[b]) for a in range(7) for b in range(a))
                expect = least >= min(0.03, own) or c == faces[i]
                if c in np.delete(faces, i):
                    expect = False  # a face twice: distance 0
                assert mask[ci, vi] == expect, (c, i)
    assert Spacing.of(box_surface) is None  # point contacts have no size


def test_algorithm_2_keeps_fingertips_apart(monkeypatch):
    """On the box with 8 mm fingertips Algorithm 2 without the spacing puts two fingertip
    centres nearer than 16 mm for some seed, so the two would overlap (which seed follows the
    last bits of sums: seed 0 at 7.25 mm on one machine, seed 1 at 15.8 mm on another of the
    same kind whose OpenBLAS picks other kernels); with it no two of the 8 mm fingertips do,
    for that seed and three others, and the optimum is still force closure."""
    import warnings

    from scipy.spatial.distance import pdist

    from icr.finger_spacing import Spacing

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        surface = icr.pipeline.prepare_surface(
            icr.load_surface(MODELS / "box.obj"), finger_radius=0.008, coverage="face"
        )

    def optimum(seed):
        rng = np.random.default_rng(seed)
        start = icr.find_force_closure_grasp(surface, rng=rng).grasp
        opt = icr.optimize_grasp(surface, start, coverage="face", rng=rng).grasp
        return opt, float(pdist(surface.points[np.asarray(opt.faces)]).min())

    with monkeypatch.context() as m:
        m.setattr(Spacing, "of", classmethod(lambda cls, s: None))
        overlapping = next((s for s in range(32) if optimum(s)[1] < 0.016), None)
    assert overlapping is not None  # else the test shows nothing
    for seed in sorted({overlapping, 0, 1, 2}):
        opt, least = optimum(seed)
        assert least >= 0.016 and opt.quality > 0 and opt.face_quality > 0, (seed, least)
