"""The proof of which object features a fingertip centred on a face can touch, against brute
force: libigl's exact nearest points at many points of each face."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from conftest import MODELS, shared_mesh

import icr
from icr.contact_proof import proven_reach, touchable_features
from icr.convex_polygons import clip, least_excess, polygon_distance, segment_distance
from icr.fingertip_field import closest_points, contact_sets, features_of


def _rows(features):
    return [set(map(tuple, f[f[:, 0] >= 0].tolist())) for f in features]


def _dense(obj, tri, rng, m):
    """The features touched at ``m`` random points of each triangle and its corners."""
    bary = rng.dirichlet(np.ones(3), size=(len(tri), m))
    bary[:, :3] = np.eye(3)
    x = np.einsum("fmk,fkd->fmd", bary, tri).reshape(-1, 3)
    faces, near = closest_points(obj, x)
    return x, near, features_of(obj, near, faces).reshape(len(tri), m, 3)


def _faces_in_random_zones(tips, rng, n):
    """``n`` random valid faces of a fingertip surface, each with three unit zone normals
    about its centroid's wrench: ``(object mesh, triangles, normals (n, 3, 6), c, lambda)``."""
    faces = rng.choice(np.flatnonzero(tips.valid), size=n, replace=False)
    tri = np.asarray(tips.mesh.vertices)[np.asarray(tips.mesh.faces)][faces]
    w0 = tips.wrenches[faces]
    a = w0[:, None] / np.linalg.norm(w0, axis=1)[:, None, None] + 0.2 * rng.normal(size=(n, 3, 6))
    a /= np.linalg.norm(a, axis=2, keepdims=True)
    return tips.base.mesh, tri, a, tips.reference_point, tips.torque_length


def _dense_reach(obj, tri, a, c, lam, rng, m=200):
    """The least reach along each triangle's normals of the exact contact wrenches of
    fingertips centred at ``m`` points of it (corners included)."""
    x, near, _ = _dense(obj, tri, rng, m)
    n = (near - x) / np.linalg.norm(near - x, axis=1, keepdims=True)
    w = icr.contact_wrenches(x, n, c, lam).reshape(len(tri), -1, 6)
    return np.einsum("fmd,fzd->fmz", w, a).min(axis=(1, 2))


@pytest.fixture(scope="module")
def knight_tips():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return icr.load_surface(MODELS / "knight.obj").with_fingertips(0.0044)


@pytest.mark.parametrize("name", ["knight", "mug"])
def test_every_feature_touched_is_proven_touchable(name, knight_tips):
    """At 300 points of each of 300 random faces of the surface of centres (corners included),
    the feature of the exact nearest object point is always among the proven ones; the
    13-sample sets miss some (the reason for the proof: 97 and 248 features of 300 faces when
    written), and the proof adds few beyond what the dense points find (0.28 and 0.59 per face
    then, of 3.2 and 4.8 found: fewer than one, or it would be too loose to certify)."""
    if name == "knight":
        tips = knight_tips
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tips = icr.load_surface(shared_mesh("ycb/025_mug.obj")).with_fingertips(0.008)
    obj = tips.base.mesh
    rng = np.random.default_rng(1)
    faces = rng.choice(np.flatnonzero(tips.valid), size=300, replace=False)
    tri = np.asarray(tips.mesh.vertices)[np.asarray(tips.mesh.faces)][faces]
    proven = _rows(touchable_features(obj, tri))
    sampled = _rows(contact_sets(obj, tri.reshape(-1, 3), np.arange(900).reshape(-1, 3)).features)
    _, _, dense = _dense(obj, tri, rng, 300)
    truth = [set(map(tuple, d.tolist())) for d in dense]
    assert all(t <= p for t, p in zip(truth, proven, strict=True))
    assert sum(len(t - s) for t, s in zip(truth, sampled, strict=True)) > 0
    extra = sum(len(p - t) for t, p in zip(truth, proven, strict=True)) / len(tri)
    assert extra < 1, extra


def _plate_with_spike(height):
    """A 100 mm plate (top at z = 0) with a thin pyramid of the given height on it."""
    plate = trimesh.creation.box((0.1, 0.1, 0.01))
    plate.apply_translation((0, 0, -0.005))
    w = 0.0004
    spike = trimesh.Trimesh(
        [(-w, -w, 0), (w, -w, 0), (w, w, 0), (-w, w, 0), (0, 0, height)],
        [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4), (0, 2, 1), (0, 3, 2)],
    )
    spike.apply_translation((0.002, 0.0015, 0))
    return trimesh.util.concatenate([plate, spike])


def test_a_spike_between_the_samples_is_found():
    """A 0.1 mm spike under a 20 mm face of fingertip centres 8 mm above a plate, between its
    13 samples: a fingertip centred above it touches the spike's apex. The samples see only the
    plate; the proof finds the apex and every spike feature the dense samples find, and the
    proven reach along a zone normal that penalises the apex's tilted normals falls below the
    samples' claim."""
    obj = _plate_with_spike(0.0001)
    r = 0.008
    tri = np.array([[(-0.01, -0.008, r), (0.012, -0.006, r), (0.0, 0.012, r)]])
    sampled = _rows(contact_sets(obj, tri.reshape(-1, 3), np.arange(3).reshape(1, 3)).features)[0]
    apex = (2, int(np.argmax(np.asarray(obj.vertices)[:, 2])), -1)
    assert apex not in sampled
    _, _, dense = _dense(obj, tri, np.random.default_rng(0), 20000)
    truth = set(map(tuple, dense[0].tolist()))
    assert apex in truth
    proven = _rows(touchable_features(obj, tri))[0]
    assert truth <= proven
    # a zone normal: pushing down (z force) and no sideways force; the apex pushes sideways too
    a = np.array([[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]])
    c, lam = np.zeros(3), 0.1
    bound = proven_reach(obj, tri, a, c, lam)[0]
    # the plate alone pushes straight down (reach 1); the apex's normals tilt by up to
    # atan(1.26 / 7.9) = 9 degrees, so cos 9 deg = 0.988 or less
    assert 0 < bound < 0.99, bound


def test_proven_reach_bounds_every_true_contact(knight_tips):
    """The proven least reach of each face along three unit zone normals about its centroid's
    wrench is never above the reach of the exact contact wrench at 200 points of it (corners
    included), whole or split into 64 pieces (tighter on many faces)."""
    rng = np.random.default_rng(3)
    obj, tri, a, c, lam = _faces_in_random_zones(knight_tips, rng, 400)
    bound = proven_reach(obj, tri, a, c, lam)
    split = proven_reach(obj, tri, a, c, lam, target=np.inf)  # each face in 64 pieces
    true = _dense_reach(obj, tri, a, c, lam, rng)
    # generators bound normalised wrenches through combinations whose weights sum to >= 1,
    # which only lengthens a positive reach: compare where it is positive (rounding 1e-12)
    positive = true > 0
    assert positive.sum() > 300
    assert np.all(bound[positive] <= true[positive] + 1e-12)
    # the pieces' least bound is tighter, and still a bound
    assert np.all(split >= bound - 1e-12) and (split > bound + 1e-9).mean() > 0.1
    assert np.all(split[positive] <= true[positive] + 1e-12)
    # split only where below a target, pieces that reach it stop there: still a bound
    target = float(np.median(true[positive]))
    aimed = proven_reach(obj, tri, a, c, lam, target=target)
    assert np.all(aimed >= bound - 1e-12) and ((bound < target) & (aimed >= target)).any()
    assert np.all(aimed[positive] <= true[positive] + 1e-12)


def test_polygon_helpers_against_brute_force():
    """Clipping, segment distances and the least of a quadratic over a polygon, against dense
    points of the triangles and segments."""
    rng = np.random.default_rng(0)
    n = 300
    tri = rng.normal(size=(n, 3, 3))
    normal = rng.normal(size=(n, 3))
    offset = rng.normal(size=n) * 0.3
    poly, count = clip(tri, np.full(n, 3), normal, offset)
    bary = rng.dirichlet(np.ones(3), size=(n, 4000))
    pts = np.einsum("fmk,fkd->fmd", bary, tri)
    kept = np.einsum("fmd,fd->fm", pts, normal) + offset[:, None] >= 0
    assert np.all((count > 0) >= kept.any(axis=1))
    # every kept point lies in the clipped polygon: its distance to it is zero
    plane = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    plane /= np.linalg.norm(plane, axis=1, keepdims=True)
    a, b = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    dist = polygon_distance(poly, count, plane, a, b, 1e-12)
    s = np.linspace(0, 1, 200)
    seg = a[:, None] + s[None, :, None] * (b - a)[:, None]
    for i in range(0, n, 7):
        if kept[i].any():
            inside = pts[i][kept[i]]
            brute = np.linalg.norm(inside[:, None] - seg[i][None], axis=2).min()
            assert dist[i] <= brute + 1e-12
            assert dist[i] >= brute - 0.05  # the grids' spacing
    d = segment_distance(a, b, a[::-1], a[::-1])  # segments against points
    brute = np.linalg.norm(seg - a[::-1][:, None], axis=2).min(axis=1)
    assert np.all(d <= brute + 1e-12) and np.all(d >= brute - 0.02)
    # nearly parallel segments, where the interior formula cancels: a 20 mm side and a 5 mm
    # edge 8 mm from it, 5e-7 rad apart, nearest at the edge's far end
    tilt = 5e-7
    near_parallel = segment_distance(
        np.array([0.0, 0, 0]),
        np.array([0.02, 0, 0]),
        np.array([0.0075, 0.008, 0]),
        np.array([0.0125, 0.008 - 0.005 * tilt, 0]),
    )
    assert abs(near_parallel - (0.008 - 0.005 * tilt)) < 1e-15
    # a polygon whose first corner is repeated (clipping through a corner emits it twice):
    # |x - (0.5, 0.5, 1)|^2 - 0.5^2 over the unit square is least, 0.75, at its centre
    square = np.array([[[0.0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]])
    low = least_excess(
        square,
        np.array([5]),
        np.array([[0.0, 0, 1]]),
        np.array([[0.5, 0.5, 1]]),
        np.zeros((1, 3)),
        np.zeros((1, 3)),
        np.array([0.5]),
        1e-12,
    )
    assert abs(low[0] - 0.75) < 1e-12
    # the least of |P (x - q)|^2 - (g . x + g0)^2 over each clipped polygon
    g = rng.normal(size=(n, 3)) * 0.3
    g0 = rng.normal(size=n)
    line = np.zeros((n, 3))
    line[::2] = rng.normal(size=(n // 2, 3))
    line[::2] /= np.linalg.norm(line[::2], axis=1, keepdims=True)
    low = least_excess(poly, count, plane, a, line, g, g0, 1e-12)
    for i in range(0, n, 7):
        if kept[i].any():
            x = pts[i][kept[i]]
            y = x - a[i]
            q = (y**2).sum(axis=1) - (y @ line[i]) ** 2 - (x @ g[i] + g0[i]) ** 2
            assert low[i] <= q.min() + 1e-9
            assert low[i] >= q.min() - 0.05 * (1 + abs(q).max())


def _piece_centroids(levels=3):
    """Barycentric centroids of a triangle and of its pieces split by midpoints as
    :func:`proven_reach` splits them, ``levels`` levels deep (1 + 4 + 16 for three)."""
    level, out = [np.eye(3)], []
    for _ in range(levels):
        out += [t.mean(axis=0) for t in level]
        split = []
        for t in level:
            m01, m12, m20 = (t[0] + t[1]) / 2, (t[1] + t[2]) / 2, (t[2] + t[0]) / 2
            split += [np.array(x) for x in ([t[0], m01, m20], [m01, t[1], m12], [m20, m12, t[2]])]
            split.append(np.array([m01, m12, m20]))
        level = split
    return np.array(out)


def test_splitting_stops_where_a_true_contact_falls_short(knight_tips, monkeypatch):
    """Aimed at a target, :func:`proven_reach` stops splitting a triangle once one of its
    pieces' centroid contacts reaches less (no split could prove it): the same triangles reach
    the target as when every one is split to the end (its shortcut disabled), with the same
    bounds bit for bit, in fewer pieces bounded; each triangle stopped has a true contact short
    of the target at a piece's centroid (found here with libigl's nearest points directly), and
    its bound still holds at 200 points of it. With one zone per face and with one zone for
    all (a region's, as the pipeline and the audit ask)."""
    import icr.contact_proof as proof

    rng = np.random.default_rng(5)
    obj, tri, a, c, lam = _faces_in_random_zones(knight_tips, rng, 300)
    bounded = []
    counted = proof._bound

    def counting(mesh, pieces, *args):
        bounded.append(len(pieces))
        return counted(mesh, pieces, *args)

    monkeypatch.setattr(proof, "_bound", counting)

    def never_short(mesh, pieces, *args):
        return np.full(len(pieces), np.inf)

    rescued = 0
    for zones in (a, a[0]):
        each = zones if zones.ndim == 3 else np.broadcast_to(zones, a.shape)  # per triangle
        whole = proven_reach(obj, tri, zones, c, lam)
        target = float(np.median(whole[whole > 0]))  # half those reaching 0 below it, whole
        bounded.clear()
        quick = proven_reach(obj, tri, zones, c, lam, target=target)
        n_quick = sum(bounded)
        bounded.clear()
        with monkeypatch.context() as m:
            m.setattr(proof, "_true_reach", never_short)
            full = proven_reach(obj, tri, zones, c, lam, target=target)
        n_full = sum(bounded)
        ok = full >= target
        assert np.array_equal(quick >= target, ok)
        assert np.array_equal(quick[ok], full[ok])
        rescued += int(((whole < target) & ok).sum())
        assert n_quick < 0.2 * n_full  # most stop early: 612 and 348 pieces, not 11,100 and 20,240
        stopped = np.flatnonzero(quick < full)  # a looser bound: stopped before the last split
        assert stopped.size
        x = np.einsum("pk,fkd->fpd", _piece_centroids(), tri[stopped]).reshape(-1, 3)
        _, near = closest_points(obj, x)
        n = (near - x) / np.linalg.norm(near - x, axis=1, keepdims=True)
        w = icr.contact_wrenches(near, n, c, lam).reshape(len(stopped), -1, 6)
        assert np.all(np.einsum("fpd,fzd->fpz", w, each[stopped]).min(axis=(1, 2)) < target)
        true = _dense_reach(obj, tri, each, c, lam, rng)
        positive = true > 0
        assert np.all(quick[positive] <= true[positive] + 1e-12)
    assert rescued  # some proven only by splitting (3 with one zone per face): both paths taken


@pytest.fixture(scope="module")
def knight_certified():
    """The knight's regions for 4.4 mm fingertips (quality objective), as a certificate."""
    from icr.positioning import aim_points
    from icr.widening import Certified

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = icr.analyse(
            icr.load_surface(MODELS / "knight.obj"),
            finger_radius=0.0044,
            coverage="face",
            alpha=0.5,
            seed=0,
        )
    aims = aim_points(p.surface, p.regions.faces)
    return p, Certified(p.surface, p.result.grasp, p.regions, aims, np.zeros(0, dtype=np.int64))


def test_the_pipeline_proves_every_region_face(knight_certified):
    """The result records the proof over every region face (those kept and any removed), and
    each kept face's bound reaches Q_r."""
    p, _ = knight_certified
    proof = p.result.history["proof"]
    kept = sum(len(r) for r in p.result.regions)
    assert proof["faces"] == kept + proof["faces_removed"]
    assert proof["least_bound_over_q_r"] > 0
    assert "proof" in p.result.timings_s
    tri = np.asarray(p.surface.mesh.vertices)[np.asarray(p.surface.mesh.faces)]
    s = p.surface
    for k, region in enumerate(p.result.regions):
        z = np.asarray(p.result.zone_normals[k])
        q = p.result.min_quality
        bound = proven_reach(
            s.base.mesh, tri[list(region)], z, s.reference_point, s.torque_length, target=q
        )
        assert bound.min() >= q


def test_unproven_faces_are_removed(knight_certified):
    """Asked for more than some faces are proven to reach (Q_r raised above the least bounds
    of a few faces, not above the grasp's own faces'), :func:`icr.widening.proven` bounding
    whole faces removes exactly those faces, keeps every other and every grasp face first, and
    measures the aim points again on what is left (splitting keeps at least as many); above a
    grasp face's bound it refuses."""
    from icr.errors import RegionError
    from icr.positioning import boundary_distance
    from icr.widening import proven

    _, cert = knight_certified
    s = cert.surface
    tri = np.asarray(s.mesh.vertices)[np.asarray(s.mesh.faces)]
    bounds = [
        proven_reach(s.base.mesh, tri[list(r)], z, s.reference_point, s.torque_length)
        for r, z in zip(cert.regions.faces, cert.regions.zone_normals, strict=True)
    ]
    seed_low = min(b[0] for b in bounds)
    # a level some faces miss (a few, so that splitting them stays quick)
    level = min(seed_low, float(np.quantile(np.concatenate(bounds), 0.002)))
    below = sum(int((b < level).sum()) for b in bounds)
    assert below > 0  # else the test shows nothing
    raised = replace(cert, regions=replace(cert.regions, min_quality=level))
    cut, found = proven(raised, levels=0)  # whole faces only: exactly those below go
    assert found["faces_removed"] == below
    split, _ = proven(raised)  # split, some of them are proven after all
    assert sum(map(len, split.regions.faces)) >= sum(map(len, cut.regions.faces))
    for region, old, b in zip(cut.regions.faces, cert.regions.faces, bounds, strict=True):
        assert region[0] == old[0]
        assert set(region) >= {f for f, x in zip(old, b, strict=True) if x >= level}
    for x, r, radius in zip(cut.aims.points, cut.regions.faces, cut.aims.radii, strict=True):
        assert radius <= boundary_distance(s, x, r) * (1 + 1e-9)
    too_high = replace(cert, regions=replace(cert.regions, min_quality=seed_low * 1.5))
    with pytest.raises(RegionError, match="own face"):
        proven(too_high)
