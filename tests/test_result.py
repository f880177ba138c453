"""The icr-result/2 file: round trip, and a check of it from the file and the mesh alone."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from conftest import MODELS
from scipy.spatial import ConvexHull

import icr


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    result = icr.compute_icr(MODELS / "box.obj", alpha=0.5, seed=5, coverage="face")
    path = result.save(tmp_path_factory.mktemp("r") / "box.json")
    return result, path


def test_round_trip(saved):
    result, path = saved
    loaded = icr.load_result(path)
    # saving names the analysed surface's file and hash; all else comes back as it was
    assert loaded.surface["path"] == "box.surface.obj" and len(loaded.surface["sha256"]) == 64
    assert loaded == replace(result, surface=loaded.surface)


def test_contract_fields(saved):
    _, path = saved
    d = json.loads(path.read_text())
    assert d["schema"] == "icr-result/2"
    for key in (
        "mesh",
        "reference_point",
        "torque_length",
        "n_fingers",
        "alpha",
        "seed",
        "coverage",
        "initial_grasp",
        "grasp",
        "min_quality",
        "regions",
        "history",
        "timings_s",
    ):
        assert key in d
    assert d["mesh"]["n_faces"] == 3422
    assert d["objective"] == "quality" and len(d["aim_points"]) == 7
    assert d["mesh"]["sha256"] == hashlib.sha256((MODELS / "box.obj").read_bytes()).hexdigest()
    assert set(d["timings_s"]) == {"fc_search", "optimization", "regions", "certification"}
    # face coverage: the second phase of Algorithm 2 maximises the face quality
    assert set(d["history"]) == {"fc_search_distance", "optimization_quality", "face_quality"}
    assert d["history"]["face_quality"][-1] == pytest.approx(d["grasp"]["face_quality"], rel=1e-9)


def test_refined_surface_from_files_knows_each_pieces_input_face(saved):
    """Read back, a refined surface maps each face to the input face it lies in (as built)."""
    result, path = saved
    built = icr.load_analysed_surface(result)  # the in-memory surface the result carries
    read = icr.load_analysed_surface(icr.load_result(path), path)
    assert read.kind == "refined" and read.n_faces == built.n_faces
    box = read.input_mesh
    # each piece's centroid lies in the plane of, and inside, the input face recorded for it
    src = read.source_faces
    gap = np.einsum("fd,fd->f", read.points - box.triangles_center[src], box.face_normals[src])
    assert np.abs(gap).max() < 1e-12
    bary = trimesh.triangles.points_to_barycentric(box.triangles[src], read.points)
    assert bary.min() > -1e-9
    # where the centroid is inside one input face only, it is the face the piece was cut from
    inner = bary.min(axis=1) > 1e-9
    assert inner.mean() > 0.5
    np.testing.assert_array_equal(src[inner], built.source_faces[inner])


def test_point_contacts_are_aimed_where_they_touch(saved):
    """With point contacts each finger touches at its aim point, on a face of its region
    that holds it, pushing along that face's inward normal (outward in the file)."""
    _, path = saved
    d = json.loads(path.read_text())
    analysed = trimesh.load(path.parent / d["surface"]["path"], force="mesh")
    for aim, region, contact in zip(d["aim_points"], d["regions"], d["aim_contacts"], strict=True):
        assert contact["point"] == aim == contact["centre"]
        assert contact["face"] in region
        on = trimesh.triangles.closest_point(analysed.triangles[[contact["face"]]], [aim])
        assert np.linalg.norm(on - aim) < 1e-12
        np.testing.assert_allclose(
            contact["normal"], -analysed.face_normals[contact["face"]], atol=1e-12
        )


def test_checkable_without_the_library(saved):
    """Rebuild the wrenches from the file and the mesh with trimesh and qhull only."""
    _, path = saved
    d = json.loads(path.read_text())
    # the regions index the surface named in the file (here the box refined for face coverage)
    assert d["surface"]["kind"] == "refined"
    analysed = path.parent / d["surface"]["path"]
    assert hashlib.sha256(analysed.read_bytes()).hexdigest() == d["surface"]["sha256"]
    mesh = trimesh.load(analysed, force="mesh")
    assert len(mesh.faces) == d["surface"]["n_faces"]
    c = np.array(d["reference_point"])
    lam = d["torque_length"]

    def wrench(points, faces):
        n = -mesh.face_normals[faces]
        return np.hstack([n, np.cross(points - c, n) / lam])

    def quality(w):
        return -ConvexHull(w).equations[:, -1].max()

    faces = np.array(d["grasp"]["faces"])
    np.testing.assert_allclose(
        quality(wrench(mesh.triangles_center[faces], faces)), d["grasp"]["quality"], atol=1e-12
    )
    # face coverage: every corner of every region face; one corner per finger at random
    rng = np.random.default_rng(0)
    for _ in range(300):
        picks = [rng.choice(r) for r in d["regions"]]
        corners = mesh.vertices[mesh.faces[picks, rng.integers(0, 3, size=7)]]
        assert quality(wrench(corners, np.array(picks))) >= d["min_quality"] - 1e-12


def test_bad_result_files(tmp_path):
    with pytest.raises(icr.ResultFileError, match="not found"):
        icr.load_result(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(icr.ResultFileError, match="not JSON"):
        icr.load_result(bad)
    bad.write_text(json.dumps({"schema": "other/2"}))
    with pytest.raises(icr.ResultFileError, match="icr-result/2"):
        icr.load_result(bad)
    bad.write_text(json.dumps({"schema": "icr-result/1", "mesh": {}}))
    with pytest.raises(icr.ResultFileError, match="lacks the fields"):
        icr.load_result(bad)


def _check_tolerance(d, analysed):
    """The tolerance from the files alone: each radius is the aim point's distance to its
    region's boundary edges (edges of one region face only; trimesh's segment closest points),
    ``apart_m`` half the least distance between aim points less the fingertip radius (scipy's
    pdist), and ``min_m`` the least of them."""
    from scipy.spatial.distance import pdist

    tol = d["tolerance"]
    for aim, region, radius in zip(d["aim_points"], d["regions"], tol["radii_m"], strict=True):
        edges = np.sort(analysed.faces[region][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        uniq, count = np.unique(edges, axis=0, return_counts=True)
        seg = analysed.vertices[uniq[count == 1]]
        ab = seg[:, 1] - seg[:, 0]
        t = np.clip(
            np.einsum("kd,kd->k", aim - seg[:, 0], ab) / np.einsum("kd,kd->k", ab, ab), 0, 1
        )
        far = np.linalg.norm(seg[:, 0] + t[:, None] * ab - aim, axis=1).min()
        assert radius == pytest.approx(far, abs=1e-12)
    r = d["surface"]["finger_radius_m"]
    apart = pdist(np.array(d["aim_points"])).min() / 2 - r
    assert tol["apart_m"] == pytest.approx(max(apart, 0.0), abs=1e-12)
    assert tol["min_m"] == pytest.approx(min(min(tol["radii_m"]), tol["apart_m"]), abs=1e-15)


@pytest.mark.parametrize("objective", ["quality", "tolerance"])
def test_fingertip_result_checkable_from_its_files(tmp_path, objective):
    """A fingertip result names its surface of centres and the object as analysed: with trimesh
    and qhull alone, a grasp of seven fingertips centred anywhere on the regions (a third at
    region face corners), each touching the object at its nearest point (found by brute force
    over every object triangle), keeps Q_r; and the regions' contact patches hold the object
    faces those fingertips touch; no two fingertips centred in two regions overlap. The
    tolerance objective's regions are those of fitted zones."""
    result = icr.compute_icr(
        MODELS / "box.obj",
        alpha=0.5,
        seed=0,
        coverage="face",
        finger_radius=0.008,
        objective=objective,
        n_starts=0,
    )
    path = result.save(tmp_path / "box.json")
    d = json.loads(path.read_text())
    assert d["history"].get("zones", "hull") == ("fitted" if objective == "tolerance" else "hull")
    assert d["surface"]["kind"] == "fingertip" and d["surface"]["finger_radius_m"] == 0.008
    analysed = trimesh.load(path.parent / d["surface"]["path"], force="mesh")
    assert len(analysed.faces) == d["surface"]["n_faces"]
    # the aim points lie on the analysed surface, on faces of their regions
    for aim, region in zip(d["aim_points"], d["regions"], strict=True):
        tri = analysed.triangles[region]
        near = trimesh.triangles.closest_point(tri, np.tile(aim, (len(tri), 1)))
        assert np.linalg.norm(near - aim, axis=1).min() < 1e-12
    _check_tolerance(d, analysed)
    # fingertips centred anywhere in two regions never overlap: corners and random points of
    # the regions' faces, every pair of regions (scipy's cdist); the grasp's own faces are
    # never cut (Algorithm 2's grasp on the box puts fingertips 0 and 5 6.4 mm apart); the
    # least distance between two point sets by scipy's KD-tree (exact nearest neighbours; all
    # pairs by cdist took 74 s of the box's 40,000-point regions)
    from scipy.spatial import cKDTree

    gen = np.random.default_rng(1)
    points = []
    for region, seed in zip(d["regions"], d["grasp"]["faces"], strict=True):
        assert region[0] == seed
        tri = analysed.triangles[region[1:]]
        inner = np.einsum("nk,nkd->nd", gen.dirichlet(np.ones(3), len(tri)), tri)
        points.append(np.vstack([tri.reshape(-1, 3), inner]))
    for i in range(len(points)):
        tree = cKDTree(points[i])
        for j in range(i + 1, len(points)):
            assert tree.query(points[j])[0].min() >= 2 * 0.008 * (1 - 1e-9), (i, j)
    # the patches index the object's faces as analysed: the box refined, written beside
    solid = path.parent / d["surface"]["object_path"]
    assert hashlib.sha256(solid.read_bytes()).hexdigest() == d["surface"]["object_sha256"]
    mesh = trimesh.load(solid, force="mesh")
    box = trimesh.load(MODELS / "box.obj", force="mesh")
    np.testing.assert_allclose(mesh.area, box.area, rtol=1e-12)  # the same solid
    c, lam = np.array(d["reference_point"]), d["torque_length"]
    rng = np.random.default_rng(0)
    worst = np.inf
    triangles = mesh.triangles
    # a finger aimed at each aim point touches the object at its nearest point (brute force
    # over every object triangle), on the face named, pushing along the unit vector to it
    assert len(d["aim_contacts"]) == len(d["aim_points"])
    for aim, contact in zip(d["aim_points"], d["aim_contacts"], strict=True):
        near = trimesh.triangles.closest_point(triangles, np.tile(aim, (len(triangles), 1)))
        gap = np.linalg.norm(near - aim, axis=1)
        k = int(np.argmin(gap))
        np.testing.assert_allclose(contact["point"], near[k], atol=1e-12)
        assert gap[contact["face"]] <= gap[k] + 1e-12  # the named face holds that point
        n = (near[k] - np.asarray(aim)) / gap[k]
        np.testing.assert_allclose(contact["normal"], n, atol=1e-12)
        # the centre touching there is the aim point moved along the normal; the analysed faces
        # are chords of the curved surface of centres, on the convex box inside it by at most
        # h^2 / (8 r) for faces of edges up to h
        np.testing.assert_allclose(contact["centre"], near[k] - 0.008 * n, atol=1e-12)
        moved = np.asarray(contact["centre"]) - aim
        assert np.linalg.norm(np.cross(moved, n)) < 1e-12
        h = analysed.edges_unique_length.max()
        assert 0.008 - h**2 / (8 * 0.008) <= gap[k] <= 0.008 * (1 + 1e-9)
    for trial in range(40):
        w = []
        for region, patch in zip(d["regions"], d["contact_patches"], strict=True):
            face = analysed.triangles[rng.choice(region)]
            bary = np.eye(3)[rng.integers(0, 3)] if trial % 3 == 0 else rng.dirichlet(np.ones(3))
            x = bary @ face
            near = trimesh.triangles.closest_point(triangles, np.tile(x, (len(triangles), 1)))
            k = int(np.argmin(np.linalg.norm(near - x, axis=1)))
            n = (near[k] - x) / np.linalg.norm(near[k] - x)
            assert k in patch or np.isclose(
                np.linalg.norm(near[patch] - x, axis=1).min(), np.linalg.norm(near[k] - x)
            )
            w.append(np.concatenate([n, np.cross(x - c, n) / lam]))
        worst = min(worst, -ConvexHull(np.array(w)).equations[:, -1].max())
    assert worst >= d["min_quality"] - 1e-12, (worst, d["min_quality"])


def _edited(path, tmp_path, name, edit):
    """A copy of a result file (and the files beside it) with one field edited."""
    import shutil

    d = json.loads(path.read_text())
    edit(d)
    for side in path.parent.glob(path.stem + ".*.obj"):
        target = tmp_path / side.name.replace(path.stem, name, 1)
        if not target.exists():
            shutil.copy(side, target)
    for key in ("path", "object_path"):
        if d["surface"].get(key):
            d["surface"][key] = d["surface"][key].replace(path.stem, name, 1)
    out = tmp_path / f"{name}.json"
    out.write_text(json.dumps(d))
    return out


def test_audit_accepts_a_result_and_refuses_edited_copies(tmp_path):
    """``icr check``'s audit holds on a fingertip result as written (its sampled grasps keep
    Q_r, its tolerance re-measured equals the file's), and every kind of edit a reader could
    make to the claims is refused with a ResultFileError naming it, by the audit and by reading
    the surface back (what ``icr validate`` does before any physics)."""
    from icr.errors import ResultFileError
    from icr.result_audit import audit

    result = icr.compute_icr(
        MODELS / "box.obj", alpha=0.5, seed=0, coverage="face", finger_radius=0.008
    )
    path = result.save(tmp_path / "box.json")
    report = audit(path, samples=150)
    assert report.holds and report.lowest >= result.min_quality
    assert report.tolerance_m == pytest.approx(result.tolerance["min_m"], rel=1e-12)
    assert report.grasp_quality == pytest.approx(result.grasp.quality, rel=1e-9)

    def scale(key, k):
        return lambda d: d.__setitem__(key, d[key] * k)

    def radius(d):
        d["tolerance"]["radii_m"][2] = d["tolerance"]["radii_m"][2] * 4 + 0.004
        d["tolerance"]["min_m"] = min(d["tolerance"]["radii_m"])

    edits = {
        "min_quality": (scale("min_quality", 3), "min_quality"),
        "alpha": (scale("alpha", 1.5), "alpha"),
        "aim": (lambda d: d["aim_points"].__setitem__(0, [0.1, 0.1, 0.1]), "aim point 0"),
        "radius": (radius, "finger 2"),
        "minimum": (lambda d: d["tolerance"].__setitem__("min_m", 0.05), "min_m"),
        "index": (lambda d: d["regions"][1].append(10**7), "outside"),
        "grasp": (lambda d: d["grasp"]["faces"].__setitem__(0, d["regions"][1][0]), "region 0"),
        "quality": (lambda d: d["grasp"].__setitem__("quality", 0.5), "grasp's quality"),
        "tip": (lambda d: d["surface"].__setitem__("finger_radius_m", 0.016), "fingertip radius"),
        "summary": (lambda d: d["summary"].__setitem__("n_grasps", 10**40), "n_grasps"),
        "push": (
            lambda d: d["aim_contacts"][3].__setitem__("normal", [0.0, 0.0, 1.0]),
            "aim contact 3",
        ),
        "touch": (
            lambda d: d["aim_contacts"][4].__setitem__(
                "point", [x + 0.002 for x in d["aim_contacts"][4]["point"]]
            ),
            "aim contact 4",
        ),
    }

    # every zone turned inside out: still a positively spanning fan (so the zones still imply
    # Q_r), but no contact reaches Q_r along the normals: found by sampling
    def inside_out(d):
        d["zone_normals"] = [[[-x for x in a] for a in z] for z in d["zone_normals"]]

    bad = _edited(path, tmp_path, "zones", inside_out)
    flipped = audit(bad, samples=20)
    assert report.zones_shown == flipped.zones_shown == "fan"
    assert report.zone_lowest >= result.min_quality * (1 - 1e-6)
    assert not flipped.holds and flipped.zone_lowest < 0 < flipped.lowest  # zones, not grasps

    def replaced(d):  # the reviewer's edit: one normal of zone 0 swapped for another unit one
        d["zone_normals"][0][2] = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]

    def one_zone_flipped(d):
        d["zone_normals"][0] = [[-x for x in a] for a in d["zone_normals"][0]]

    def not_spanning(d):  # the seventh normal along the sum of two others: the one dependency
        # of the seven then has weights -1, -1, 0, 0, 0, 0 and |a_1 + a_2|, not all positive
        z = np.array(d["zone_normals"], dtype=float)
        fan = [z[1][0], *z[0]]  # zone 0 lacks normal 0, which zone 1 has first
        bent = fan[1] + fan[2]
        fan[6] = list(bent / np.linalg.norm(bent))
        d["zone_normals"] = [[list(a) for j, a in enumerate(fan) if j != k] for k in range(7)]

    edits |= {
        "zone": (replaced, "zone normals"),
        "flip": (one_zone_flipped, "zone normals"),
        "span": (not_spanning, "positively span"),
    }
    for name, (edit, says) in edits.items():
        bad = _edited(path, tmp_path, name, edit)
        with pytest.raises(ResultFileError, match=says):
            audit(bad, samples=5)
        if name != "summary":  # the summary is derived; reading the surface ignores it
            with pytest.raises(ResultFileError, match=says):
                icr.load_analysed_surface(icr.load_result(bad), bad)


def _zones_of(points):
    """Zones of Algorithm 3 for wrenches ``points``: the unit normals of the hull facets
    (brute force: every 6 of the points whose plane has all others on one side) at each."""
    from itertools import combinations

    n = len(points)
    zones = [[] for _ in range(n)]
    for six in combinations(range(n), 6):
        p = points[list(six)]
        normal = np.linalg.svd(p[1:] - p[0])[2][-1]
        side = (points - p[0]) @ normal
        if side.max() > 1e-12:
            normal, side = -normal, -side
        if side.max() <= 1e-12:  # a facet, outward normal
            for k in six:
                zones[k].append(normal)
    return zones


@pytest.mark.parametrize("n_fingers", [7, 8, 9])
def test_zones_are_shown_to_imply_the_guarantee_or_refused(n_fingers):
    """check_zones against brute force: the facets of random grasps' hulls, found by trying
    every six of their wrenches, are accepted (a fan with seven, a hull's facets with more);
    a zone without one of its facets, or with its normals turned, is refused. And the claim
    itself: random grasps with each wrench in its zone keep the quality."""
    from types import SimpleNamespace

    from icr.result_audit import check_zones, qhull_quality

    rng = np.random.default_rng(n_fingers)
    checked = 0
    while checked < 5:
        w = rng.normal(size=(n_fingers, 6))
        q = qhull_quality(w)
        if q <= 0.05:
            continue  # no force closure: draw again
        checked += 1
        zones = _zones_of(w)
        result = SimpleNamespace(zone_normals=zones, regions=[[0]] * n_fingers)
        assert check_zones(result, w) == ("fan" if n_fingers == 7 else "hull")
        # the claim the check stands for, by sampling: each wrench moved within its zone
        q_r = 0.5 * q
        moves = 0
        for _ in range(100):  # each wrench moved to a random point of its zone near it
            moved = w.copy()
            for i, z in enumerate(zones):
                for _try in range(20):
                    m = w[i] + rng.normal(scale=0.3, size=6)
                    if len(z) == 0 or (np.array(z) @ m >= q_r).all():
                        moved[i] = m
                        moves += 1
                        break
            assert qhull_quality(moved) >= q_r - 1e-12
        assert moves >= 20 * n_fingers  # the wrenches did move: the claim was tested
        k = next(i for i, z in enumerate(zones) if len(z) > 1)
        fewer = [list(z) for z in zones]
        fewer[k] = fewer[k][1:]
        with pytest.raises(icr.ResultFileError, match="zone normals"):
            check_zones(SimpleNamespace(zone_normals=fewer, regions=result.regions), w)
        turned = [list(z) for z in zones]
        turned[k] = [-a for a in turned[k]]
        with pytest.raises(icr.ResultFileError, match="zone normals"):
            check_zones(SimpleNamespace(zone_normals=turned, regions=result.regions), w)
