"""Positioning tolerance of the regions, where the answer is known."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import MODELS

import icr
from icr.positioning import AimPoints, region_tolerances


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


def _slow_boundary_edges(surface, region):
    """The edges of only one region face, counted edge by edge in Python, as ``(a, b)``."""
    count = {}
    for f in region:
        a, b, c = (int(v) for v in surface.mesh.faces[f])
        for e in ((a, b), (b, c), (c, a)):
            key = tuple(sorted(e))
            count[key] = count.get(key, 0) + 1
    ends = np.array([key for key, k in count.items() if k == 1]).reshape(-1, 2)
    return surface.mesh.vertices[ends[:, 0]], surface.mesh.vertices[ends[:, 1]]


def _slow_boundary_distance(surface, point, region):
    """Distance from a point to the edges of only one region face, edge by edge in Python."""
    best = np.inf
    for p, q in zip(*_slow_boundary_edges(surface, region), strict=True):
        t = np.clip(np.dot(point - p, q - p) / np.dot(q - p, q - p), 0, 1)
        best = min(best, float(np.linalg.norm(p + t * (q - p) - point)))
    return best


def _farthest_on_grid(surface, region, divisions=12):
    """The largest distance to the region's boundary over a barycentric grid on every face,
    against every boundary edge at once (trimesh's closest points on degenerate triangles)."""
    p, q = _slow_boundary_edges(surface, region)
    segments = np.stack([p, q, q], axis=1)  # a segment is a triangle with two equal corners
    n = divisions
    grid = np.array([(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)]) / n
    points = np.einsum("gk,fkd->fgd", grid, surface.mesh.triangles[region]).reshape(-1, 3)
    best = 0.0
    for chunk in np.array_split(points, -(-len(points) // 200)):
        x = np.repeat(chunk, len(segments), axis=0)
        near = trimesh.triangles.closest_point(np.tile(segments, (len(chunk), 1, 1)), x)
        d = np.linalg.norm(near - x, axis=1).reshape(len(chunk), len(segments))
        best = max(best, float(d.min(axis=1).max()))
    return best


def test_aim_point_is_the_farthest_point_from_the_boundary(knight_surface):
    """Against brute force over every centroid and corner of the region's faces, and over a
    grid of 91 points on each of them: the aim point is at least as far from the boundary as
    every one of them (the search is finer only about the best candidates, so this fails if
    the farthest point lies elsewhere), and its radius is its distance, measured slowly;
    without the search within faces it is the best centroid or corner."""
    rng = np.random.default_rng(3)
    nb = knight_surface.neighbours
    gained = []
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
        fine = _farthest_on_grid(knight_surface, region)
        assert slow <= fine * (1 + 1e-12) and fine <= aims.radii[0] * (1 + 1e-12)
        # the search's own measure, over centroids and corners only, is their best exactly
        coarse = icr.aim_points(knight_surface, [region], within_faces=False)
        np.testing.assert_allclose(coarse.radii[0], slow, rtol=1e-12)
        gained.append(aims.radii[0] / slow)
        assert _slow_boundary_distance(knight_surface, aims.points[0], region) == pytest.approx(
            aims.radii[0], rel=1e-12
        )
    print("farther than the best centroid or corner by", np.round(gained, 4))
    assert max(gained) > 1.01  # the finer search finds a farther point on some blob


def test_aim_point_of_a_box_side_is_its_middle(box_surface):
    side = _top_side(box_surface)
    aims = icr.aim_points(box_surface, [side])
    # the side is 0.12 x 0.15 m: the farthest point from its rim is 0.06 m from it
    np.testing.assert_allclose(aims.radii[0], 0.06, rtol=1e-12)
    assert abs(aims.points[0][0]) < 1e-12


def test_clearance_of_two_strips_of_a_box_side(box_surface):
    """Two strips of the box's top side 3 cm apart (x < -0.02 m and x > 0.01 m): the vertices
    of both lie on the lines x = -0.02 and x = 0.01, so the least vertex distance is the true
    distance, 0.03 m; the lower bound stays below it by at most two face edges."""
    from icr.positioning import region_clearance

    side = _top_side(box_surface)
    x = box_surface.mesh.triangles[side][:, :, 0]
    left = side[(x <= -0.02 + 1e-12).all(axis=1)]
    right = side[(x >= 0.01 - 1e-12).all(axis=1)]
    third = side[(x >= 0.05 - 1e-12).all(axis=1)]  # inside the right strip's reach: nearer it
    c = region_clearance(box_surface, [left, right])
    assert c.pair == (0, 1)
    np.testing.assert_allclose(c.upper, 0.03, rtol=1e-12)
    edge = np.linalg.norm(np.diff(box_surface.mesh.triangles[side], axis=1), axis=2).max()
    assert 0.03 - 2 * edge - 1e-12 <= c.lower <= 0.03
    assert region_clearance(box_surface, [left]) is None
    c = region_clearance(box_surface, [left, third, right])
    assert c.pair == (1, 2) and c.upper == 0.0  # the third strip lies inside the right one


def test_clearance_bounds_the_distance_between_region_points(knight_surface):
    """Against brute force: ``upper`` is the least distance between the two regions' vertices
    (scipy's cdist over every pair), and no two points sampled in the two regions are nearer
    than ``lower``."""
    from scipy.spatial.distance import cdist

    from icr.positioning import region_clearance

    rng = np.random.default_rng(4)
    fine = knight_surface.refined(0.001)  # faces of at most 1 mm: a lower bound above zero
    tri = fine.mesh.triangles
    gap = np.linalg.norm(tri - knight_surface.points[100], axis=2)  # corners to a centroid
    a = np.flatnonzero(gap.max(axis=1) < 0.005)  # a patch, and faces 10 to 14 mm from it
    b = np.flatnonzero((gap.min(axis=1) > 0.010) & (gap.max(axis=1) < 0.014))
    c = region_clearance(fine, [a, b])
    assert c.lower > 0.002
    va = tri[a].reshape(-1, 3)
    vb = tri[b].reshape(-1, 3)
    assert c.upper == pytest.approx(cdist(va, vb).min(), abs=1e-15)
    wa = rng.dirichlet(np.ones(3), (4000,))
    pa = np.einsum("nk,nkd->nd", wa, tri[rng.choice(a, 4000)])
    pb = np.einsum("nk,nkd->nd", wa[::-1], tri[rng.choice(b, 4000)])
    assert cdist(pa, pb).min() >= c.lower


def test_clearance_and_cuts_of_many_regions_equal_searching_every_pair(knight_surface):
    """Seven patches of the knight, some overlapping, some far apart: the clearance's pair,
    ``upper`` and ``lower`` (against tests/reference.py), and the faces ``separated_regions``
    keeps, equal exactly those of searching every pair's vertices whole, with and without aim
    points, although the searches stop at their caps; and two pairs exactly as near, the later
    one in index order met first, give the first."""
    import types

    from reference import clearance_every_pair

    from icr import positioning
    from icr.positioning import region_clearance, separated_regions

    def whole(tree, points, cap=np.inf):  # every pair's nearest vertices searched whole
        return float(tree.query(points)[0].min())

    rng = np.random.default_rng(7)
    tri = knight_surface.mesh.triangles
    tips = types.SimpleNamespace(kind="fingertip", finger_radius=0.004, mesh=knight_surface.mesh)
    cut = 0
    for trial in range(6):
        centres = knight_surface.points[rng.choice(knight_surface.n_faces, 7, replace=False)]
        sizes = rng.uniform(0.003, 0.012, 7)
        regions = []
        for c, size in zip(centres, sizes, strict=True):
            faces = np.flatnonzero(np.linalg.norm(tri - c, axis=2).max(axis=1) < size)
            regions.append(faces if faces.size else np.array([0]))
        aims = centres if trial % 2 else None
        got = region_clearance(knight_surface, regions, aims)
        assert (got.pair, got.upper, got.lower) == clearance_every_pair(
            knight_surface, regions, aims
        )
        seeds = [int(r[0]) for r in regions]
        kept, removed = separated_regions(tips, regions, centres, seeds)
        with pytest.MonkeyPatch.context() as m:
            m.setattr(positioning, "_nearest_within", whole)
            assert (kept, removed) == separated_regions(tips, regions, centres, seeds)
        cut += removed
    assert cut > 0  # some patches came within two radii and were cut
    # a tie: regions 0-1 and 2-3 are exactly as far apart tip to tip (the same x, y shifted by
    # 0.5); region 3's far second face widens its bounding sphere, so the pair (2, 3) is met
    # first, and the sizes are ones (found by search) whose bounding spheres' gap for the pair
    # (0, 1) rounds above the true distance
    c, d, x0 = 0.0034056417361549235, 0.018700012716318982, -0.023386972770770745
    h = 0.3 * c
    one = [[x0, 0, 0], [x0 - c, h, 0], [x0 - c, -h, 0]]
    two = [[x0 + d, 0, 0], [x0 + d + c, h, 0], [x0 + d + c, -h, 0]]
    up = [[x, y + 0.5, z] for x, y, z in one + two]
    far = [[x0 + d + 4 * c, 0.5, 0], [x0 + d + 5 * c, 0.5 + h, 0], [x0 + d + 5 * c, 0.5 - h, 0]]
    # and two long faces far above, whose long edges bring the lower bound to 0 (so that the
    # cap is the least distance found)
    long = [[0, 0, 1], [0, 5 * d, 1], [1e-3, 0, 1]]
    long += [[0, 2.5 * d, 1 + 2 * d], [0, 7.5 * d, 1 + 2 * d], [1e-3, 2.5 * d, 1 + 2 * d]]
    verts = np.array(one + two + up + far + long, dtype=float)
    tie = types.SimpleNamespace(
        mesh=trimesh.Trimesh(verts, np.arange(len(verts)).reshape(-1, 3), process=False)
    )
    regions = [[0], [1], [2], [3, 4], [5], [6]]
    got = region_clearance(tie, regions)
    assert got.pair == (0, 1)
    assert (got.pair, got.upper, got.lower) == clearance_every_pair(tie, regions)


def test_fingertips_within_the_tolerance_keep_apart():
    """Spheres of radius r centred within t of aim points at least d apart keep their centres
    d - 2 t apart: the tolerance is at most (d - 2 r) / 2, and nil when the aim points are
    closer than a fingertip's diameter; point contacts never collide."""
    points = np.array([[0.0, 0, 0], [0.030, 0, 0], [0.0, 0.020, 0]])
    radii = np.array([0.004, 0.005, 0.006])
    aims = AimPoints(points, np.arange(3), radii, finger_radius=0.008)
    assert aims.apart == pytest.approx(0.002)  # (20 mm - 16 mm) / 2
    assert aims.region_radius == 0.004 and aims.min_radius == pytest.approx(0.002)
    assert aims.to_dict()["min_m"] == pytest.approx(0.002)
    assert aims.to_dict()["apart_m"] == pytest.approx(0.002)
    touching = AimPoints(points, np.arange(3), radii, finger_radius=0.011)
    assert touching.apart == 0.0 and touching.min_radius == 0.0
    point_contacts = AimPoints(points, np.arange(3), radii)
    assert point_contacts.apart == np.inf and point_contacts.min_radius == 0.004
    assert point_contacts.to_dict()["apart_m"] is None


def test_aim_points_move_apart_when_fingertips_would_touch(box_surface):
    """Two strips of the box's top side, 40 and 50 mm wide (x < -0.02 m, x > 0.01 m), with
    fingertips of 30 mm: the strips' middles are 20 and 25 mm from their rims but 75 mm or less
    apart, so fingertips aimed there leave at most 7.5 mm of clearance; aiming them apart along
    the strips (y) reaches the left strip's own 20 mm, the best any pair of aim points gives."""
    from dataclasses import replace

    side = _top_side(box_surface)
    x = box_surface.mesh.triangles[side][:, :, 0]
    left = side[(x <= -0.02 + 1e-12).all(axis=1)]
    right = side[(x >= 0.01 - 1e-12).all(axis=1)]
    tips = replace(box_surface, kind="fingertip", finger_radius=0.03)
    aims = icr.aim_points(tips, [left, right])
    assert aims.min_radius == pytest.approx(0.02, abs=1e-12)
    assert aims.apart >= aims.min_radius
    assert np.linalg.norm(aims.points[0] - aims.points[1]) >= 2 * (0.03 + aims.min_radius)


def test_regions_are_cut_apart_where_fingertips_would_overlap(box_surface):
    """Two strips of the box's top side 30 mm apart (x < -0.02 m, x > 0.01 m) with fingertips
    of 20 mm, whose centres must stay 40 mm apart. Against brute force: after the cut, no two
    points sampled on the two regions' faces (corners included) are nearer than 40 mm, each cut
    region is a subset of its region that keeps every face lying inside the tolerance disc
    about its aim point (the cut never reaches the discs), faces were removed (the strips'
    near corners: the aim points lie apart along the strips), the clearance's lower bound
    along the aim points' line sees the 40 mm, and a seed face across the cut stays."""
    from dataclasses import replace

    from scipy.spatial.distance import cdist

    from icr.positioning import region_clearance, separated_regions

    r = 0.02
    side = _top_side(box_surface)
    x = box_surface.mesh.triangles[side][:, :, 0]
    left = side[(x <= -0.02 + 1e-12).all(axis=1)]
    right = side[(x >= 0.01 - 1e-12).all(axis=1)]
    tips = replace(box_surface, kind="fingertip", finger_radius=r)
    aims = icr.aim_points(tips, [left, right])
    assert region_clearance(tips, [left, right], aims.points).upper < 2 * r  # they overlap
    cut, removed = separated_regions(tips, [left, right], aims.points)
    assert removed == len(left) + len(right) - len(cut[0]) - len(cut[1]) > 0
    tri = tips.mesh.triangles
    rng = np.random.default_rng(3)
    samples = []
    for before, after, aim in zip([left, right], cut, aims.points, strict=True):
        after = np.asarray(after)
        assert set(after.tolist()) < set(before.tolist())
        inside = before[(np.linalg.norm(tri[before] - aim, axis=2) <= aims.min_radius).all(axis=1)]
        assert inside.size and set(inside.tolist()) <= set(after.tolist())
        bary = np.vstack([np.eye(3), rng.dirichlet(np.ones(3), size=3000)])
        picks = np.concatenate([np.repeat(after, 3), rng.choice(after, 3000)])
        w = np.vstack([np.tile(np.eye(3), (len(after), 1)), bary[3:]])
        samples.append(np.einsum("nk,nkd->nd", w, tri[picks]))
    assert cdist(samples[0], samples[1]).min() >= 2 * r - 1e-12
    assert region_clearance(tips, cut, aims.points).lower >= 2 * r - 1e-12
    # the seed stays where it crosses the cut
    crossing = int(left[np.argmax(x[np.isin(side, left)].max(axis=1))])
    seeded, _ = separated_regions(tips, [left, right], aims.points, seeds=[crossing, right[0]])
    assert crossing in seeded[0] and seeded[0] != cut[0]
    # point contacts are never cut
    assert separated_regions(box_surface, [left, right], aims.points) == (
        (tuple(left.tolist()), tuple(right.tolist())),
        0,
    )
