"""Algorithm 3: the guarantee checked independently with qhull, and the regions' structure."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import MODELS, shared_mesh
from reference import quality_qhull
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import icr
from icr.sampling import region_grasps

N_SAMPLES = 10_000
# qhull's facet offsets on order-one wrenches carry ~1e-15 rounding: far below any Q_r here
QHULL_SLACK = 1e-12


def _optimum(surface, seed, n_fingers=7, max_iterations=10_000, coverage="centroid"):
    rng = np.random.default_rng(seed)
    start = icr.find_force_closure_grasp(surface, n_fingers=n_fingers, rng=rng).grasp
    return icr.optimize_grasp(
        surface, start, rng=rng, max_iterations=max_iterations, coverage=coverage
    ).grasp


def _sample_points_on_regions(surface, regions, rng, n):
    """Wrenches of n grasps whose fingers are anywhere on their region's faces: half at random
    interior points, half at face corners (the extreme points of a face's wrench set)."""
    fingers = []
    for region in regions:
        faces = np.asarray(region)[rng.integers(0, len(region), size=n)]
        bary = rng.dirichlet(np.ones(3), size=n)
        corner = np.eye(3)[rng.integers(0, 3, size=n)]
        bary[: n // 2] = corner[: n // 2]
        tri = surface.mesh.vertices[surface.mesh.faces[faces]]
        points = np.einsum("nk,nkd->nd", bary, tri)
        fingers.append(surface.wrenches_at(points, faces))
    return np.stack(fingers, axis=1)  # (n, k, 6)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("coverage", ["centroid", "face"])
def test_every_region_grasp_keeps_min_quality(model_surface, coverage, seed):
    grasp = _optimum(model_surface, seed, coverage=coverage)
    alpha = 0.5
    reg = icr.compute_regions(model_surface, grasp, alpha=alpha, coverage=coverage)
    basis = grasp.quality if coverage == "centroid" else grasp.face_quality
    assert reg.min_quality == pytest.approx(alpha * basis, rel=1e-9)
    if coverage == "centroid":
        faces = region_grasps(reg.faces, limit=N_SAMPLES, rng=seed)
        wrenches = model_surface.wrenches[faces]
    else:
        wrenches = _sample_points_on_regions(
            model_surface, reg.faces, np.random.default_rng(seed), N_SAMPLES
        )
    worst = min(quality_qhull(w) for w in wrenches)
    assert worst >= reg.min_quality - QHULL_SLACK, (worst, reg.min_quality)
    assert max(reg.sizes) > 1, "regions of one face each would test only the optimum"


def test_face_coverage_with_more_fingers():
    # a subdivided box: qhull leaves some of the fingers off every facet (coplanar wrenches)
    mesh = trimesh.creation.box((1, 1.5, 2)).subdivide().subdivide()
    surface = icr.load_surface(mesh)
    for seed in (0, 2):
        grasp = _optimum(surface, seed, n_fingers=8, coverage="face")
        reg = icr.compute_regions(surface, grasp, alpha=0.5, coverage="face")
        w = _sample_points_on_regions(surface, reg.faces, np.random.default_rng(seed), 1000)
        assert min(quality_qhull(x) for x in w) >= reg.min_quality - QHULL_SLACK


def test_coarse_mesh_is_refined_not_refused():
    path = shared_mesh("robosuite/can.obj")  # 956 large faces
    can = icr.load_surface(path)
    # Algorithm 3 alone refuses the faces, with a message that says why
    with pytest.raises(icr.RegionError, match="too large for a guarantee at every point"):
        icr.run_pipeline(can, alpha=0.5, coverage="face", seed=0)
    # the pipeline refines them instead
    result = icr.compute_icr(path, alpha=0.5, coverage="face", seed=0)
    assert result.surface["kind"] == "refined" and result.tolerance["min_m"] > 0


def test_guarantee_holds_with_more_fingers(box_surface):
    # qhull-based optimisation is slow (seconds on the box): a few improvements suffice here
    grasp = _optimum(box_surface, 0, n_fingers=8, max_iterations=6)
    reg = icr.compute_regions(box_surface, grasp, alpha=0.5)
    faces = region_grasps(reg.faces, limit=2000, rng=0)
    worst = min(quality_qhull(box_surface.wrenches[f]) for f in faces)
    assert worst >= reg.min_quality - QHULL_SLACK
    assert max(reg.sizes) > 1, "regions of one face each would test nothing"


def test_guarantee_at_alpha_one(box_surface):
    grasp = _optimum(box_surface, 1)
    reg = icr.compute_regions(box_surface, grasp, alpha=1.0)
    faces = region_grasps(reg.faces, limit=N_SAMPLES, rng=1)
    worst = min(quality_qhull(box_surface.wrenches[f]) for f in faces)
    assert worst >= grasp.quality - QHULL_SLACK


def test_face_guarantee_at_alpha_one(knight_surface):
    grasp = _optimum(knight_surface, 2, coverage="face")
    reg = icr.compute_regions(knight_surface, grasp, alpha=1.0, coverage="face")
    wrenches = _sample_points_on_regions(knight_surface, reg.faces, np.random.default_rng(2), 3000)
    worst = min(quality_qhull(w) for w in wrenches)
    assert worst >= grasp.face_quality - QHULL_SLACK


def test_face_quality_is_a_lower_bound_and_below_the_quality(knight_surface):
    grasp = _optimum(knight_surface, 6, coverage="face")
    facets = icr.hull_facets(knight_surface.wrenches[list(grasp.faces)])
    vw = knight_surface.vertex_wrenches[list(grasp.faces)]
    # an independent computation from the facets, and the rank-one bookkeeping, agree
    np.testing.assert_allclose(icr.face_quality(facets, vw), grasp.face_quality, atol=1e-12)
    assert 0 < grasp.face_quality <= grasp.quality
    rng = np.random.default_rng(6)
    bary = rng.dirichlet(np.ones(3), size=(2000, 7))
    worst = min(quality_qhull(np.einsum("kv,kvd->kd", b, vw)) for b in bary)
    assert worst >= grasp.face_quality - QHULL_SLACK


def _component_reference(surface, member, seed):
    """The connected component of seed among member faces, by scipy's labelling."""
    a = surface.adjacency
    keep = member[a[:, 0]] & member[a[:, 1]]
    e = a[keep]
    n = surface.n_faces
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return set(np.flatnonzero((labels == labels[seed]) & member).tolist())


@pytest.mark.parametrize("coverage", ["centroid", "face"])
def test_regions_are_the_connected_zone_components(knight_surface, coverage):
    grasp = _optimum(knight_surface, 5, coverage=coverage)
    reg = icr.compute_regions(knight_surface, grasp, alpha=0.5, coverage=coverage)
    for i, region in enumerate(reg.faces):
        assert region[0] == grasp.faces[i]
        assert len(set(region)) == len(region)
        if coverage == "centroid":
            member = reg.in_zone(i, knight_surface.wrenches)
        else:
            member = reg.in_zone(i, knight_surface.vertex_wrenches).all(axis=1)
        assert member[grasp.faces[i]]
        assert set(region) == _component_reference(knight_surface, member, grasp.faces[i])
    flat = [f for r in reg.faces for f in r]
    assert len(flat) == len(set(flat)), "seven-finger zones are disjoint"


def test_regions_nest(box_surface):
    grasp = _optimum(box_surface, 3)
    wide = icr.compute_regions(box_surface, grasp, alpha=0.25)
    mid = icr.compute_regions(box_surface, grasp, alpha=0.5)
    for w, m in zip(wide.faces, mid.faces, strict=True):
        assert set(m) <= set(w)
    assert mid.n_grasps == np.prod(mid.sizes, dtype=object)
    # at the same Q_r, whole faces are a stricter test than centroids
    grasp = _optimum(box_surface, 3, coverage="face")
    face = icr.compute_regions(box_surface, grasp, alpha=0.5, coverage="face")
    centroid = icr.compute_regions(box_surface, grasp, alpha=face.min_quality / grasp.quality)
    for f, c in zip(face.faces, centroid.faces, strict=True):
        assert set(f) <= set(c)


def test_face_coverage_refuses_a_grasp_with_no_face_guarantee(knight_surface):
    # centroid-optimised grasps on the coarse knight often have a face too large for any
    # point-wise guarantee; find one and check the refusal
    for seed in range(20):
        grasp = _optimum(knight_surface, seed)
        facets = icr.hull_facets(knight_surface.wrenches[list(grasp.faces)])
        if icr.face_quality(facets, knight_surface.vertex_wrenches[list(grasp.faces)]) <= 0:
            break
    else:
        pytest.fail("no centroid-optimised grasp without face guarantee in 20 seeds")
    with pytest.raises(icr.RegionError, match="too large for a guarantee at every point"):
        icr.compute_regions(knight_surface, grasp, alpha=0.5, coverage="face")


@pytest.mark.parametrize("alpha", [0.0, -0.5, 1.5, float("nan")])
def test_alpha_out_of_range(box_surface, alpha):
    grasp = _optimum(box_surface, 0)
    with pytest.raises(icr.ParameterError, match=r"alpha must be in \(0, 1\]"):
        icr.compute_regions(box_surface, grasp, alpha=alpha)


def test_unknown_coverage(box_surface):
    grasp = _optimum(box_surface, 0)
    with pytest.raises(icr.ParameterError, match="coverage"):
        icr.compute_regions(box_surface, grasp, coverage="vertex")


@pytest.mark.parametrize("membership", ["face", "centroid"])
def test_regions_grown_ring_by_ring_are_the_connected_zones(membership):
    """The regions grown ring by ring, computing a face's reach only when reached, are the
    connected components of the zone members holding each seed (every face tested, scipy's
    labelling): on the box's fingertip surface, whose generators come from several features."""
    from reference import regions_by_components

    from icr.quality import hull_facets
    from icr.regions import grow_zone_regions

    surface = icr.prepare_surface(
        icr.load_surface(MODELS / "box.obj"), finger_radius=0.008, coverage="face"
    )
    p = icr.run_pipeline(surface, alpha=0.5, seed=0, coverage="face")
    surface = p.surface  # the certified one: faces split about the regions, sampled again
    faces = np.asarray(p.result.grasp.faces)
    facets = hull_facets(surface.wrenches[faces])
    normals = [facets.normals[facets.incident(i)] for i in range(7)]
    for q_r in (p.result.min_quality, 0.5 * p.result.min_quality):
        grown = grow_zone_regions(surface, faces, normals, q_r, membership=membership)
        reference = regions_by_components(surface, faces, normals, q_r, membership)
        assert [set(r) for r in grown] == reference
        assert all(r[0] == f for r, f in zip(grown, faces, strict=True))
        assert sum(len(r) for r in grown) > 7 * 20  # regions, not lone seeds
