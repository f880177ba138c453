"""Zones fitted to the regions (icr.zone_fit): the max-margin normal against an optimality
certificate from linear programming, the theorem itself on random fans, and the guarantee of
fitted regions checked with qhull."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from reference import quality_qhull
from scipy.optimize import linprog

import icr
from icr.numerics import DEFAULT_TOLERANCES
from icr.quality import hull_facets
from icr.zone_fit import ZoneFan, fit_fan, max_margin_normal, spanning_weight

# qhull's facet offsets on order-one wrenches carry ~1e-15 rounding: far below any Q_r here
QHULL_SLACK = 1e-12


def _in_hull(points, q) -> bool:
    """Whether q is a convex combination of points (a linear programme, not the NNLS)."""
    n = len(points)
    eq = np.vstack([np.asarray(points).T, np.ones(n)])
    res = linprog(np.zeros(n), A_eq=eq, b_eq=np.append(q, 1.0), bounds=(0, None), method="highs")
    return res.status == 0


@pytest.mark.parametrize("n", [40, 300, 3000])  # 3000: more than one working set
def test_max_margin_normal_is_optimal(n):
    rng = np.random.default_rng(n)
    points = rng.normal(size=(n, 6)) * 0.3 + rng.normal(size=6)
    a, m = max_margin_normal(points)
    assert abs(np.linalg.norm(a) - 1) < 1e-12
    # feasible: no point reaches less than m along a
    assert (points @ a).min() >= m - 1e-12
    # optimal: m a is a point of the hull (to the programme's 1e-7 feasibility), so no unit
    # direction reaches further than |m a| = m; and no point of the hull is nearer the origin
    assert _in_hull(points, m * a)
    assert not _in_hull(points, m * a * (1 - 1e-5))


def test_no_margin_when_the_origin_is_in_the_hull():
    points = np.random.default_rng(1).normal(size=(200, 6))
    assert max_margin_normal(points) is None


def test_spanning_weight_tells_positive_spanning():
    rng = np.random.default_rng(2)
    grasp = rng.normal(size=(7, 6))
    grasp -= grasp.mean(axis=0)  # the origin inside the simplex: force closure
    facets = hull_facets(grasp)
    assert facets is not None and facets.quality > 0
    assert spanning_weight(facets.normals) > 0
    half = np.abs(rng.normal(size=(7, 6)))  # all in the positive orthant: a half-space
    assert spanning_weight(half) < 0
    flat = rng.normal(size=(7, 6))
    flat[:, 5] = 0  # rank 5
    assert spanning_weight(flat) == -np.inf


def test_the_fitted_zone_theorem_on_random_fans():
    """Any grasp with each wrench in its zone of a positively spanning fan keeps Q_r (qhull)."""
    rng = np.random.default_rng(3)
    checked = 0
    while checked < 300:
        normals = rng.normal(size=(7, 6))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        if spanning_weight(normals) <= 0.02:
            continue
        fan = ZoneFan(normals, np.ones(7))
        q_r = rng.uniform(0.05, 1.0)
        grasp = []
        for zone in fan.zones():  # x with zone @ x = q_r + s, s >= 0: a point of the zone
            slack = rng.exponential(0.5, size=6) * (rng.random(6) < 0.7)
            grasp.append(np.linalg.solve(zone, q_r + slack))
        assert quality_qhull(np.array(grasp)) >= q_r * (1 - 1e-9)
        checked += 1


@pytest.fixture(scope="module")
def ellipsoid_surface(tmp_path_factory):
    """A smooth 5 x 4 x 3 cm ellipsoid, point contacts: its regions are limited by their zones
    (not by scan noise), so fitting them widens them."""
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.apply_scale([0.05, 0.04, 0.03])
    path = tmp_path_factory.mktemp("ellipsoid") / "ellipsoid.obj"
    mesh.export(path)
    return icr.prepare_surface(icr.load_surface(path), coverage="face")


@pytest.fixture(scope="module")
def ellipsoid_fitted(ellipsoid_surface):
    return icr.run_pipeline(
        ellipsoid_surface, alpha=0.5, seed=0, coverage="face", objective="tolerance", n_starts=1
    )


@pytest.fixture(scope="module")
def ellipsoid_refits(ellipsoid_surface):
    """Algorithm 2's grasp of the ellipsoid certified at alpha 0.5 (boundary split once), its
    zones fitted and split twice, then fitted again (``_refit``): ``(certified, fitted,
    refitted)``."""
    from icr.optimize import optimize_grasp
    from icr.search import find_force_closure_grasp
    from icr.widening import _refit, certify_regions, fit_zones, refine_boundary

    s = ellipsoid_surface
    start = find_force_closure_grasp(s, n_fingers=7, rng=0).grasp
    grasp = optimize_grasp(s, start, coverage="face", rng=0).grasp
    cert = certify_regions(s, grasp, 0.5 * grasp.face_quality, boundary_levels=1)
    fitted = refine_boundary(fit_zones(cert), 2)
    return cert, fitted, _refit(fitted, 2, keep=(), tolerances=DEFAULT_TOLERANCES)


def _assert_fitted_zone_premises(c, q_r):
    """The fitted-zone theorem's premises: one positively spanning fan, finger ``k``'s zone
    every normal but its own, and every corner wrench of every region face in its zone."""
    zones = c.regions.zone_normals
    fan = np.vstack([zones[1][:1], zones[0]])
    assert spanning_weight(fan) > 0
    for k, region in enumerate(c.regions.faces):
        np.testing.assert_array_equal(np.delete(fan, k, axis=0), zones[k])
        corners = c.surface.vertex_wrenches[np.asarray(region)].reshape(-1, 6)
        assert (corners @ zones[k].T).min() >= q_r


def test_refitting_on_split_faces_never_narrows_and_keeps_the_premises(ellipsoid_refits):
    """Fitted regions fitted again once their boundaries are split (``_refit``) are never
    narrower, still record the hull zones' tolerance from before any fit, and meet the fitted
    zone theorem's premises: a positively spanning fan, every corner of every region face in
    its finger's zone."""
    cert, fitted, again = ellipsoid_refits
    assert fitted.zones == "fitted" and fitted.hull_tolerance == cert.aims.min_radius
    # here the second fit is kept (1.642 -> 1.644 mm, deterministic): the premises checked
    # below are the refitted regions', not the first fit's again
    assert again is not fitted
    assert again.zones == "fitted" and again.hull_tolerance == cert.aims.min_radius
    assert again.aims.min_radius > fitted.aims.min_radius
    _assert_fitted_zone_premises(again, cert.regions.min_quality)


def test_polishing_about_the_farthest_points_never_narrows_and_keeps_the_premises(
    ellipsoid_refits,
):
    """The last fit (``_polished``) starts its discs from aim points searched within faces: its
    regions are measured the same way, never narrower than the refitted ones so measured, still
    record the hull zones' tolerance, and meet the fitted-zone theorem's premises."""
    from icr.widening import _polished

    cert, _, refitted = ellipsoid_refits
    before = icr.aim_points(refitted.surface, refitted.regions.faces)
    assert before.min_radius > refitted.aims.min_radius  # the finer search finds farther points
    polished = _polished(refitted, 2, keep=(), tolerances=DEFAULT_TOLERANCES)
    # here the last fit is kept (1.666 -> 1.683 mm, deterministic): the premises checked below
    # are its regions'
    assert polished.regions is not refitted.regions
    assert polished.aims.min_radius > before.min_radius
    assert polished.zones == "fitted" and polished.hull_tolerance == cert.aims.min_radius
    np.testing.assert_array_equal(
        polished.aims.points, icr.aim_points(polished.surface, polished.regions.faces).points
    )
    _assert_fitted_zone_premises(polished, cert.regions.min_quality)


def test_fitted_zones_widen_the_ellipsoid(ellipsoid_fitted):
    tol = ellipsoid_fitted.result.history["certified_tolerance_m"]
    # the fit is kept only when it widens the hull zones' regions, and never narrower than
    # Algorithm 2's grasp
    assert ellipsoid_fitted.result.history["zones"] == "fitted"
    assert tol["chosen"] > tol["hull_zones"] > 0
    assert tol["chosen"] >= tol["algorithm_2"] > 0
    assert ellipsoid_fitted.result.tolerance["min_m"] == tol["chosen"]


def test_every_grasp_in_fitted_regions_keeps_q_r(ellipsoid_fitted):
    p = ellipsoid_fitted
    s, regions, q_r = p.surface, p.result.regions, p.result.min_quality
    rng = np.random.default_rng(4)
    n = 3000
    fingers = []
    for region in regions:  # anywhere on the region's faces, half at their corners
        faces = np.asarray(region)[rng.integers(0, len(region), size=n)]
        bary = rng.dirichlet(np.ones(3), size=n)
        bary[: n // 2] = np.eye(3)[rng.integers(0, 3, size=n // 2)]
        fingers.append(np.einsum("nk,nkd->nd", bary, s.vertex_wrenches[faces]))
    w = np.stack(fingers, axis=1)
    worst = min(quality_qhull(x) for x in w)
    assert worst >= q_r - QHULL_SLACK, (worst, q_r)


def test_fitted_zones_bound_their_regions(ellipsoid_fitted):
    """The regions' zone normals positively span, and every corner of every region face is in
    its finger's zone: the theorem's premises, checked directly."""
    p = ellipsoid_fitted
    zones = p.regions.zone_normals
    # zone k holds every normal but k's: zone 0 has normals 1..6, zone 1 starts with normal 0;
    # recover the seven, and check every zone is that fan less its own normal
    fan = np.vstack([zones[1][:1], zones[0]])
    for k in range(7):
        np.testing.assert_array_equal(np.delete(fan, k, axis=0), zones[k])
    assert spanning_weight(fan) > 0
    for k, region in enumerate(p.result.regions):
        corners = p.surface.vertex_wrenches[np.asarray(region)].reshape(-1, 6)
        assert (corners @ zones[k].T).min() >= p.result.min_quality


def test_fit_fan_refuses_regions_around_the_origin(knight_surface):
    # seven regions that are one and the same patch reach no direction beyond 0 on its far side
    everything = np.flatnonzero(knight_surface.valid)
    assert fit_fan(knight_surface, [everything] * 7) is None


def test_fitted_result_checks_from_its_files(ellipsoid_fitted, tmp_path):
    """From the result file and the analysed surface it names alone (trimesh and scipy, no icr):
    the seven zone normals positively span R^6, and every corner wrench of every region face
    reaches Q_r along each normal of its zone."""
    import json

    path = ellipsoid_fitted.save(tmp_path / "ellipsoid.json")
    d = json.loads(path.read_text())
    assert d["history"]["zones"] == "fitted"
    zones = [np.array(z) for z in d["zone_normals"]]
    fan = np.unique(np.vstack(zones).round(15), axis=0)
    assert len(fan) == 7 and all(len(z) == 6 for z in zones)
    # positively spanning: some lam >= 1 (any positive scale) with sum lam_f a_f = 0
    res = linprog(np.zeros(7), A_eq=fan.T, b_eq=np.zeros(6), bounds=(1, None), method="highs")
    assert res.status == 0
    mesh = trimesh.load(tmp_path / d["surface"]["path"], process=False)
    c, lam = np.array(d["reference_point"]), d["torque_length"]
    q_r = d["min_quality"]
    for region, zone in zip(d["regions"], zones, strict=True):
        faces = np.asarray(region)
        n = -np.asarray(mesh.face_normals)[faces]  # inward contact normals
        for corner in range(3):
            p = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[faces, corner]]
            w = np.hstack([n, np.cross(p - c, n) / lam])
            assert (w @ zone.T).min() >= q_r - 1e-12


def test_tradeoff_fits_zones_and_never_narrows(ellipsoid_fitted):
    """The trade-off's tolerance objective is the pipeline's (fitted zones): at the pipeline's own
    alpha and starts it finds at least Algorithm 2's tolerance, and at each alpha no less."""
    from icr.widening import tolerance_tradeoff

    rows = tolerance_tradeoff(ellipsoid_fitted, alphas=[0.5, 0.25], n_starts=0)
    assert [r["alpha"] for r in rows] == [0.5, 0.25]
    for row in rows:
        assert row["tolerance_m"] >= row["quality_tolerance_m"] > 0
    # the trade-off reports the objective the pipeline runs: at alpha 0.5 fitted zones gave
    # 1.66x Algorithm 2's tolerance here, the hull's zones of the same search 1.11x (deterministic)
    assert rows[0]["tolerance_m"] > 1.3 * rows[0]["quality_tolerance_m"]
    assert rows[0]["min_quality"] == pytest.approx(ellipsoid_fitted.result.min_quality, rel=1e-12)


def test_tradeoff_at_the_pipelines_alpha_is_its_result(ellipsoid_fitted):
    """By default the trade-off uses the tolerance objective's own starts, and its row at the
    pipeline's alpha is the pipeline's result (random starts of their own gave another width
    at the same alpha, which a user reads as a contradiction); other alphas are measured."""
    from icr.widening import tolerance_tradeoff

    r = ellipsoid_fitted.result
    rows = tolerance_tradeoff(ellipsoid_fitted, alphas=[0.5, 0.25])
    assert rows[0]["tolerance_m"] == r.tolerance["min_m"]
    assert rows[0]["quality_tolerance_m"] == r.history["certified_tolerance_m"]["algorithm_2"]
    assert rows[1]["min_quality"] == pytest.approx(0.5 * r.min_quality, rel=1e-12)
    assert rows[1]["tolerance_m"] >= rows[1]["quality_tolerance_m"] > 0


def test_disc_radii_match_growing_each_disc(knight_surface):
    """The bottleneck radii against their definition: for each radius t, the faces reached from
    the seed over edge neighbours through valid faces with a vertex within t (the seed always)."""
    from icr.zone_fit import _disc_radii

    s = knight_surface
    seed = int(np.flatnonzero(s.valid)[100])
    point = s.mesh.triangles[seed].mean(axis=0)
    radii = _disc_radii(s, seed, point, limit=0.02)
    near = np.linalg.norm(s.mesh.triangles - point, axis=2).min(axis=1)
    for t in (0.002, 0.005, 0.01, 0.02):
        ok = (near <= t) & s.valid
        reached, frontier = {seed}, [seed]
        while frontier:  # plain breadth-first search, one face at a time
            f = frontier.pop()
            for g in s.neighbours[f].indices:
                if ok[g] and g not in reached:
                    reached.add(int(g))
                    frontier.append(int(g))
        assert set(np.flatnonzero(radii <= t).tolist()) == reached


def test_disc_radii_equal_a_relaxation_over_the_graph(knight_surface):
    """The spanning tree's bottleneck radii equal, bit for bit, those of relaxing the
    neighbour graph ring by ring (tests/reference.py), for seeds and limits across the knight
    and on its fingertip surface split about a patch (invalid faces, faces of several sizes)."""
    import warnings

    from reference import disc_radii_relaxed

    from icr.zone_fit import _disc_radii

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tips = knight_surface.with_fingertips(0.0044)
    fine, _, _ = tips.subdivided(np.flatnonzero(tips.valid)[:300], 2)
    rng = np.random.default_rng(2)
    for s in (knight_surface, fine):
        for seed in rng.choice(np.flatnonzero(s.valid), 6, replace=False):
            point = s.mesh.triangles[seed].mean(axis=0)
            for limit in (0.003, 0.012, 1.0):
                got = _disc_radii(s, int(seed), point, limit)
                np.testing.assert_array_equal(got, disc_radii_relaxed(s, int(seed), point, limit))
