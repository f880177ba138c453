"""The tolerance objective and the certification of regions on split faces: the guarantee
checked with qhull, and the tolerance compared with Algorithm 2's grasp at the same Q_r."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from conftest import MODELS
from reference import quality_qhull

import icr
from icr.pipeline import STAGES
from icr.widening import (
    _never_narrower,
    certify_regions,
    linear_tolerance,
    score_grasp,
    tolerance_tradeoff,
)

# qhull's facet offsets on order-one wrenches carry ~1e-15 rounding: far below any Q_r here
QHULL_SLACK = 1e-12


def _random_region_wrenches(surface, regions, rng, n):
    """Wrenches of n grasps with each finger anywhere on its region (half at face corners,
    the extreme points of a face's wrench set)."""
    fingers = []
    for region in regions:
        faces = np.asarray(region)[rng.integers(0, len(region), size=n)]
        bary = rng.dirichlet(np.ones(3), size=n)
        bary[: n // 2] = np.eye(3)[rng.integers(0, 3, size=n // 2)]
        fingers.append(np.einsum("nk,nkd->nd", bary, surface.vertex_wrenches[faces]))
    return np.stack(fingers, axis=1)


@pytest.fixture(scope="module")
def box_runs():
    surface = icr.prepare_surface(icr.load_surface(MODELS / "box.obj"), coverage="face")
    quality = icr.run_pipeline(surface, alpha=0.5, seed=0, coverage="face")
    tolerance = icr.run_pipeline(
        surface, alpha=0.5, seed=0, coverage="face", objective="tolerance", n_starts=2
    )
    return quality, tolerance


def test_tolerance_objective_keeps_q_r_and_widens(box_runs):
    quality, tolerance = box_runs
    # the same required quality, by construction
    assert tolerance.result.min_quality == quality.result.min_quality
    assert tolerance.result.quality == quality.result.quality
    # never narrower than Algorithm 2's grasp, since that grasp is the search's first start
    assert tolerance.result.tolerance["min_m"] >= quality.result.tolerance["min_m"]
    assert tolerance.result.objective == "tolerance" and quality.result.objective == "quality"


@pytest.mark.parametrize("which", [0, 1])
def test_every_grasp_in_the_certified_regions_keeps_q_r(box_runs, which):
    p = box_runs[which]
    w = _random_region_wrenches(p.surface, p.result.regions, np.random.default_rng(which), 3000)
    worst = min(quality_qhull(x) for x in w)
    assert worst >= p.result.min_quality - QHULL_SLACK, (worst, p.result.min_quality)


def test_quick_effort_keeps_the_guarantee_and_is_never_wider(box_runs):
    """``effort="quick"`` skips the last zone fits, whose regions the full effort keeps only
    where wider: the same Q_r, a tolerance no larger than the full effort's, the effort
    recorded, and the guarantee (qhull on grasps anywhere in its regions)."""
    full = box_runs[1]
    steps = []
    quick = icr.run_pipeline(
        full.searched,
        alpha=0.5,
        seed=0,
        coverage="face",
        objective="tolerance",
        effort="quick",
        stage=steps.append,
    )
    # each step named as it starts, in order (what the command line's progress line shows)
    begun = [next(s for s in STAGES if step.startswith(s)) for step in steps]
    assert begun == sorted(begun, key=STAGES.index) and set(begun) == set(STAGES[:5]), steps
    assert "certification: aim points searched within faces" in steps
    assert quick.result.min_quality == full.result.min_quality
    assert quick.result.history["effort"] == "quick" and full.result.history["effort"] == "full"
    assert 0 < quick.result.tolerance["min_m"] <= full.result.tolerance["min_m"]
    w = _random_region_wrenches(quick.surface, quick.result.regions, np.random.default_rng(4), 3000)
    worst = min(quality_qhull(x) for x in w)
    assert worst >= quick.result.min_quality - QHULL_SLACK, (worst, quick.result.min_quality)
    for bad in (
        lambda: icr.run_pipeline(full.searched, coverage="face", objective="tolerance", effort="-"),
        lambda: tolerance_tradeoff(full, alphas=[0.5], effort="fast"),
    ):
        with pytest.raises(icr.ParameterError, match="effort must be one of"):
            bad()


def test_the_same_seed_gives_the_same_result_bit_for_bit(box_runs):
    """The certification measures its candidates in two threads: the result must not depend on
    which finishes first (the regions, aim points, tolerance and zones, exactly)."""
    first = box_runs[1].result
    again = icr.run_pipeline(
        box_runs[1].searched, alpha=0.5, seed=0, coverage="face", objective="tolerance"
    ).result
    assert again.regions == first.regions and again.grasp == first.grasp
    assert again.aim_points == first.aim_points and again.tolerance == first.tolerance
    assert again.zone_normals == first.zone_normals


def test_aim_points_lie_in_their_regions(box_runs):
    for p in box_runs:
        aims = icr.aim_points(p.surface, p.result.regions)
        for k, region in enumerate(p.result.regions):
            assert aims.faces[k] in set(region)
            tri = p.surface.mesh.triangles[aims.faces[k]]
            # the aim point lies on that face: its nearest point there is itself
            near = trimesh.triangles.closest_point(tri[None], aims.points[k][None])
            assert np.linalg.norm(near - aims.points[k]) < 1e-12
        np.testing.assert_allclose(p.result.aim_points, aims.points, atol=0)


def test_split_faces_keep_their_wrenches(box_surface):
    faces = np.arange(0, box_surface.n_faces, 7)
    keep = faces[:5] + 1  # faces that must keep a child of their centroid
    fine, parent, central = box_surface.subdivided(faces, levels=2, keep=keep)
    assert (np.bincount(parent, minlength=box_surface.n_faces)[faces] == 16).all()
    # no T-junctions: every edge has two faces, so regions cross from split to unsplit faces
    assert fine.mesh.is_watertight == box_surface.mesh.is_watertight
    assert len(fine.mesh.faces) - len(fine.mesh.edges_unique) + len(fine.mesh.vertices) == (
        box_surface.mesh.euler_number
    )
    # the central child has its face's centroid, normal and so wrench; a bisected face has none
    at = central >= 0
    assert at[faces].all() and at[keep].all() and not at.all()
    np.testing.assert_allclose(fine.wrenches[central[at]], box_surface.wrenches[at], atol=1e-15)
    # every child lies in its face's plane, with its normal
    np.testing.assert_array_equal(fine.normals, box_surface.normals[parent])
    d = np.einsum(
        "fkd,fd->fk", fine.mesh.triangles - box_surface.points[parent][:, None], fine.normals
    )
    assert np.abs(d).max() < 1e-15
    np.testing.assert_allclose(fine.mesh.area_faces.sum(), box_surface.mesh.area_faces.sum())


def test_certified_regions_cover_the_whole_face_regions(box_runs):
    """Splitting faces only adds to a region: the whole faces it had stay in it."""
    p = box_runs[0]
    coarse = icr.prepare_surface(icr.load_surface(MODELS / "box.obj"), coverage="face")
    grasp = p.optimization.grasp
    plain = icr.compute_regions(coarse, grasp, coverage="face", min_quality=p.result.min_quality)
    cert = certify_regions(coarse, grasp, p.result.min_quality)
    area = coarse.mesh.area_faces
    fine_area = cert.surface.mesh.area_faces
    for a, b in zip(plain.faces, cert.regions.faces, strict=True):
        assert fine_area[list(b)].sum() >= area[list(a)].sum() * (1 - 1e-12)


def _flat_jacobians(surface, faces):
    """The wrench Jacobian of sliding on a flat face, written from its definition: moving the
    contact by ``dx`` in the face's plane moves only the torque, by ``dx x n / lambda``."""
    out = []
    for f in faces:
        n = surface.normals[f]
        e1 = np.cross(n, np.eye(3)[np.argmin(np.abs(n))])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        cols = [
            np.concatenate([np.zeros(3), np.cross(e, n) / surface.torque_length]) for e in (e1, e2)
        ]
        out.append(np.stack(cols, axis=1))
    return np.array(out)


def test_linear_tolerance_is_the_disc_bound_on_a_flat_side():
    """On flat faces the linearised tolerance is where the first zone boundary cuts the disc
    about a contact: checked against the zone test of points on circles about the contacts.
    The surface's own Jacobians also count the normal turning across the box's edges, next to
    which Algorithm 2 puts contacts: they can only lower it."""
    surface = icr.prepare_surface(icr.load_surface(MODELS / "box.obj"), coverage="face")
    p = icr.run_pipeline(surface, alpha=0.5, seed=1, coverage="face", refine_levels=0)
    faces = np.array(p.optimization.grasp.faces)
    inv = icr.quality.simplex_inverse(surface.wrenches[faces])
    q_r = p.result.min_quality
    rho = float(linear_tolerance(inv, _flat_jacobians(surface, faces), q_r))
    facets = icr.quality.simplex_facets(inv)

    def ring_in_zone(k, scale):
        n = surface.normals[faces[k]]
        u = np.cross(n, np.eye(3)[np.argmin(np.abs(n))])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        t = np.linspace(0, 2 * np.pi, 721)[:, None]
        ring = surface.points[faces[k]] + scale * rho * (np.cos(t) * u + np.sin(t) * v)
        w = icr.contact_wrenches(ring, n, surface.reference_point, surface.torque_length)
        return bool((w @ facets.normals[[j for j in range(7) if j != k]].T >= q_r).all())

    # inside the disc every finger keeps its zone; just beyond it some finger leaves
    assert all(ring_in_zone(k, 0.999) for k in range(7))
    assert not all(ring_in_zone(k, 1.001) for k in range(7))
    turning = float(linear_tolerance(inv, surface.wrench_jacobians[faces], q_r))
    assert turning <= rho * (1 + 1e-9)


def test_wrench_jacobians_follow_the_surface():
    """Inside a flat side the fitted Jacobian is the flat one (neighbours are coplanar, so the
    fit's residual is zero up to rounding); on a sphere of radius R the contact normal turns by
    1/R per metre, which the force part's singular values must show. Three neighbours of an
    icosphere's uneven triangles fit it to within 15 % per direction (measured: 0.92-1.15) and
    7 % in the mean of the two directions (0.94-1.04, median 0.999)."""
    box = icr.load_surface(MODELS / "box.obj")
    mesh = box.mesh
    faces = np.flatnonzero(box.valid)
    # faces whose three neighbours share their normal
    same = np.zeros(box.n_faces, dtype=int)
    a = box.adjacency
    coplanar = (
        np.einsum("kd,kd->k", mesh.face_normals[a[:, 0]], mesh.face_normals[a[:, 1]]) > 1 - 1e-12
    )
    np.add.at(same, a[coplanar].ravel(), 1)
    inner = faces[same[faces] == 3][:50]
    assert inner.size == 50
    fitted, flat = box.wrench_jacobians[inner], _flat_jacobians(box, inner)
    # J J^T: the same whichever orthonormal basis of the plane each was written in
    np.testing.assert_allclose(
        fitted @ fitted.transpose(0, 2, 1), flat @ flat.transpose(0, 2, 1), atol=1e-9
    )

    radius = 0.05
    sphere = icr.load_surface(trimesh.creation.icosphere(subdivisions=4, radius=radius))
    force = np.linalg.svd(sphere.wrench_jacobians[:, :3, :], compute_uv=False)  # (n, 2)
    np.testing.assert_allclose(force * radius, 1.0, rtol=0.2)
    np.testing.assert_allclose(np.sqrt(force.prod(axis=1)) * radius, 1.0, rtol=0.07)
    assert abs(np.median(np.sqrt(force.prod(axis=1)) * radius) - 1.0) < 0.01


def test_score_refuses_grasps_below_the_required_quality(box_surface):
    p = icr.run_pipeline(box_surface, alpha=0.5, seed=0, coverage="face", refine_levels=0)
    g = p.optimization.grasp
    assert score_grasp(box_surface, g.faces, g.face_quality * 1.01) is None
    assert score_grasp(box_surface, g.faces, g.face_quality * 0.99) is not None


def test_low_poly_meshes_get_results():
    """Face coverage refines large faces instead of refusing the mesh."""
    cube = trimesh.creation.box((0.05, 0.06, 0.08))
    assert len(cube.faces) == 12
    r = icr.compute_icr(cube, alpha=0.5, coverage="face", seed=0)
    assert r.surface["kind"] == "refined" and r.tolerance["min_m"] > 0


def test_tolerance_objective_needs_face_coverage(box_surface):
    with pytest.raises(icr.ParameterError, match="coverage='face'"):
        icr.run_pipeline(box_surface, objective="tolerance", coverage="centroid")
    with pytest.raises(icr.ParameterError, match="objective must be one of"):
        icr.run_pipeline(box_surface, objective="size", coverage="face")


@pytest.fixture(scope="module")
def knight_fingertip_run():
    """The bundled knight, 4.36 mm fingertips (the main job's), the tolerance objective."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        surface = icr.load_surface(MODELS / "knight.obj")
    return icr.analyse(
        surface,
        finger_radius=0.00436,
        coverage="face",
        objective="tolerance",
        alpha=0.5,
        seed=0,
    )


def test_every_fingertip_centred_in_a_region_pushes_inside_its_zone(knight_fingertip_run):
    """The guarantee for the real sphere, checked independently of the contact sets: fingertips
    centred at every corner and at random points of every region face touch the object at its
    nearest point (libigl, exact), and each contact's wrench lies in its finger's zone. When
    faces that certification never split were admitted by the contact sets of their central
    sixteenth, 28 region faces of this run failed it, a contact reaching only -0.40 Q_r."""
    import igl

    p = knight_fingertip_run
    s, q_r = p.surface, p.result.min_quality
    obj = s.base.mesh
    ov, of = np.asarray(obj.vertices, dtype=float), np.asarray(obj.faces, dtype=np.int64)
    tri = np.asarray(s.mesh.vertices)[np.asarray(s.mesh.faces)]
    rng = np.random.default_rng(5)
    least = np.inf
    for region, normals in zip(p.result.regions, p.regions.zone_normals, strict=True):
        region = np.asarray(region)
        bary = np.vstack([np.eye(3), rng.dirichlet(np.ones(3), size=6)])  # (9, 3)
        centres = np.einsum("sk,fkd->fsd", bary, tri[region]).reshape(-1, 3)
        _, _, near = igl.point_mesh_squared_distance(centres, ov, of)
        gap = near - centres
        w = icr.contact_wrenches(
            near,
            gap / np.linalg.norm(gap, axis=1, keepdims=True),
            s.reference_point,
            s.torque_length,
        )
        least = min(least, float((w @ np.asarray(normals).T).min() / q_r))
    # the analysis's own margin is nil (a region's boundary faces reach Q_r exactly); libigl's
    # nearest points carry ~1e-15 of rounding
    assert least >= 1 - 1e-9, least


def test_fingertips_within_the_tolerance_never_touch_each_other(knight_fingertip_run):
    """The stated tolerance keeps fingertips apart, checked by brute force: centres at the
    corners and random points of each region's faces that lie within the tolerance of its
    aim point stay at least a fingertip's diameter from every other region's."""
    from scipy.spatial.distance import cdist

    p = knight_fingertip_run
    s, r = p.surface, p.surface.finger_radius
    t = p.result.tolerance["min_m"]
    assert t > 0 and p.result.tolerance["apart_m"] >= t
    tri = np.asarray(s.mesh.vertices)[np.asarray(s.mesh.faces)]
    rng = np.random.default_rng(6)
    bary = np.vstack([np.eye(3), rng.dirichlet(np.ones(3), size=6)])
    near = []
    for region, aim in zip(p.result.regions, np.asarray(p.result.aim_points), strict=True):
        pts = np.einsum("sk,fkd->fsd", bary, tri[np.asarray(region)]).reshape(-1, 3)
        near.append(pts[np.linalg.norm(pts - aim, axis=1) <= t])
    assert all(len(x) for x in near)
    least = min(  # every pair (scipy's brute force, without numpy's (a, b, 3) temporaries)
        float(cdist(a, b).min()) for i, a in enumerate(near) for b in near[i + 1 :]
    )
    assert least >= 2 * r, (least, 2 * r)


def test_tradeoff_never_narrows_as_less_quality_is_asked():
    """Regions guaranteeing a quality guarantee any lower one: a row takes a higher alpha's
    tolerance where its own search found narrower regions, names whose they are, and keeps its
    own otherwise; unbounded (None) is the widest. Rows as measured on the YCB mug (8 mm
    fingertips, quick effort), in the order given."""
    rows = [
        {"alpha": a, "min_quality": 0.1175 * a, "quality_tolerance_m": q, "tolerance_m": t}
        for a, q, t in [
            (0.5, 1.66e-3, 1.99e-3),
            (0.05, 2.33e-3, 3.32e-3),
            (0.1, 2.29e-3, 4.46e-3),
            (0.3, 1.96e-3, None),
            (0.2, 2.10e-3, 2.72e-3),
        ]
    ]
    out = _never_narrower(rows)
    assert [r["alpha"] for r in out] == [0.5, 0.05, 0.1, 0.3, 0.2]
    assert rows[1]["tolerance_m"] == 3.32e-3  # the input rows are left as they were
    assert [r["tolerance_m"] for r in out] == [1.99e-3, None, None, None, None]
    assert [r["tolerance_alpha"] for r in out] == [0.5, 0.3, 0.3, 0.3, 0.3]
    assert [r["quality_tolerance_m"] for r in out] == [1.66e-3, 2.33e-3, 2.29e-3, 1.96e-3, 2.1e-3]
    assert [r["quality_tolerance_alpha"] for r in out] == [0.5, 0.05, 0.1, 0.3, 0.2]
    bounded = _never_narrower([r for r in rows if r["tolerance_m"] is not None])
    assert [(r["alpha"], r["tolerance_m"], r["tolerance_alpha"]) for r in bounded] == [
        (0.5, 1.99e-3, 0.5),
        (0.05, 4.46e-3, 0.1),
        (0.1, 4.46e-3, 0.1),
        (0.2, 2.72e-3, 0.2),
    ]


def test_restarts_keep_the_widest_and_the_first_is_the_one_restart_search(box_runs, monkeypatch):
    """Each restart searches from its own random stream and is certified; the widest is kept.
    The first restart is the one-restart search itself, so more restarts are never narrower;
    the kept regions keep the guarantee (qhull on grasps anywhere in them). Point contacts: no
    proof follows, so the kept tolerance is the largest restart's."""
    import icr.widening as widening

    s = box_runs[1].searched
    settings = dict(alpha=0.5, seed=0, coverage="face", objective="tolerance", effort="quick")
    one = icr.run_pipeline(s, n_starts=0, **settings).result
    streams, search = [], widening.widen_regions

    def spied(*args, rng=None, **kw):
        streams.append(rng)
        return search(*args, rng=rng, **kw)

    monkeypatch.setattr(widening, "widen_regions", spied)
    steps = []
    p = icr.run_pipeline(s, n_starts=0, restarts=2, stage=steps.append, **settings)
    two = p.result
    record = two.history["restarts"]
    assert len(streams) == 2 and streams[0] is not streams[1]  # a stream of its own each
    assert "restarts" not in one.history
    assert record["tolerance_m"][0] == one.tolerance["min_m"]
    assert two.tolerance["min_m"] == max(record["tolerance_m"]) >= one.tolerance["min_m"]
    assert record["tolerance_m"][record["kept"]] == two.tolerance["min_m"]
    assert two.min_quality == one.min_quality
    # every step still begins with its stage's name, the restart after it
    assert all(any(step.startswith(x) for x in STAGES) for step in steps), steps
    assert any(step.endswith("[restart 2 of 2]") for step in steps)
    w = _random_region_wrenches(p.surface, two.regions, np.random.default_rng(5), 3000)
    worst = min(quality_qhull(x) for x in w)
    assert worst >= two.min_quality - QHULL_SLACK, (worst, two.min_quality)


def test_a_restart_that_fails_leaves_the_one_restart_result(box_runs, monkeypatch):
    """A later restart whose certification raises (its surface split about its own grasps) is
    recorded as None and skipped: the result is then the one-restart search's, bit for bit."""
    import icr.pipeline as pipeline

    s = box_runs[1].searched
    settings = dict(alpha=0.5, seed=0, coverage="face", objective="tolerance", effort="quick")
    one = icr.run_pipeline(s, n_starts=0, **settings).result
    calls, certify = [], pipeline._search_and_certify

    def second_fails(*args, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise icr.RegionError("the grasp's faces are too large (a test)")
        return certify(*args, **kw)

    monkeypatch.setattr(pipeline, "_search_and_certify", second_fails)
    two = icr.run_pipeline(s, n_starts=0, restarts=2, **settings).result
    assert two.history["restarts"] == {"tolerance_m": [one.tolerance["min_m"], None], "kept": 0}
    assert two.regions == one.regions and two.grasp == one.grasp
    assert two.aim_points == one.aim_points and two.tolerance == one.tolerance
    assert two.zone_normals == one.zone_normals


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (dict(objective="tolerance", restarts=0), "restarts must be"),
        (dict(objective="tolerance", restarts=1.5), "restarts must be an integer"),
        (dict(objective="quality", restarts=2), "searches of the tolerance objective"),
    ],
)
def test_bad_restarts_are_refused(box_runs, settings, message):
    with pytest.raises(icr.ParameterError, match=message):
        icr.run_pipeline(box_runs[1].searched, coverage="face", **settings)
