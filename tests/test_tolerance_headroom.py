"""The headroom of a result's tolerance: distances across the surface, and real counterexamples."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import MODELS
from scipy.spatial import ConvexHull, cKDTree

import icr
from icr.result_audit import accepted_floor
from icr.tolerance_headroom import _disc_points, tolerance_headroom


def _folded_sheet(n=12):
    """A 2 x 1 grid of squares folded up by 90 degrees along x = 1, and its unfolded
    coordinates: distances across it are straight lines in the unfolding (a rectangle)."""
    xs, ys = np.linspace(0, 2, 2 * n + 1), np.linspace(0, 1, n + 1)
    flat = np.array([(x, y) for y in ys for x in xs])
    folded = np.column_stack([np.minimum(flat[:, 0], 1), flat[:, 1], np.maximum(flat[:, 0] - 1, 0)])
    w = len(xs)
    faces = []
    for j in range(n):
        for i in range(2 * n):
            a, b, c, d = j * w + i, j * w + i + 1, (j + 1) * w + i + 1, (j + 1) * w + i
            faces += [(a, b, c), (a, c, d)]
    return trimesh.Trimesh(folded * 0.01, np.array(faces), process=False), flat * 0.01


WHERE = {
    "inside": [0.2, 0.3, 0.5],
    "on an edge": [0.5, 0.5, 0.0],
    "at a corner": [1.0, 0.0, 0.0],
    "next to an edge": [0.5, 0.5 - 4e-7, 4e-7],  # within _with_source's tolerance of it
    "next to a corner": [1 - 4e-7, 2e-7, 2e-7],
}


@pytest.mark.parametrize("where", list(WHERE))
def test_distances_are_those_across_the_surface(where):
    """On a folded sheet the distance across the surface is the straight line of the unfolding:
    libigl's exact geodesics give it at every vertex (to rounding), the small faces' centroids
    are never counted nearer than it, and nothing beyond the limit comes back. A source next to
    an edge or a corner is moved onto it, and the way there added: never understated, and at a
    vertex at most twice that way too long (the triangle inequality both ways)."""
    mesh, flat = _folded_sheet()
    face = 3 * 48 + 16  # a face of the first flap: row 3, x from 0.67 to 0.75 cm
    tri_flat = flat[mesh.faces[face]]
    bary = np.asarray(WHERE[where])
    source_flat = bary @ tri_flat
    tri = mesh.vertices[mesh.faces[face]]
    source = bary @ tri
    moved = 0.0  # the way from the source to where _with_source puts it
    if where == "next to a corner":
        moved = np.linalg.norm(source - tri[0])
    elif where == "next to an edge":
        edge = tri[1] - tri[0]
        foot = tri[0] + (source - tri[0]) @ edge / (edge @ edge) * edge
        moved = np.linalg.norm(source - foot)
    assert (moved > 0) == where.startswith("next")
    limit = 0.012  # crosses the fold (the source is 0.67 cm from it)
    points, faces, dist = _disc_points(mesh, face, source, limit, spacing=0.0015, max_faces=30_000)
    assert (dist <= limit).all() and len(points) > 100
    # unfold each point: the second flap (z > 0) turned down into z = 0 beyond x = 1 cm
    unfolded = np.column_stack([points[:, 0] + points[:, 2], points[:, 1]])
    truth = np.linalg.norm(unfolded - source_flat, axis=1)
    assert (dist >= truth - 1e-12).all()  # never understated
    # exact at the vertices (those of the grid; the split faces' are too, the centroids not)
    gap, _ = cKDTree(mesh.vertices).query(points)
    on_vertex = gap < 1e-12
    assert on_vertex.sum() > 20
    assert (dist[on_vertex] <= truth[on_vertex] + 2 * moved + 1e-12).all()
    # and every point of the surface within the limit is offered: the vertices of the grid
    # within it, by the unfolded distance
    grid_truth = np.linalg.norm(flat - source_flat, axis=1)
    assert on_vertex.sum() == (grid_truth <= limit - 1e-12).sum()
    # the split surface's points lie on the faces they name
    from trimesh.triangles import closest_point

    near = closest_point(mesh.triangles[faces], points)
    assert np.abs(near - points).max() < 1e-12


@pytest.fixture(scope="module")
def box_result(tmp_path_factory):
    result = icr.compute_icr(MODELS / "box.obj", alpha=0.5, seed=0, coverage="face")
    path = result.save(tmp_path_factory.mktemp("h") / "box.json")
    loaded = icr.load_result(path)
    return loaded, icr.load_analysed_surface(loaded, path)


def test_the_bound_is_a_real_counterexample_and_the_tolerance_holds(box_result):
    """On the box (point contacts) the search finds nothing below Q_r within the proven
    tolerance, and finds, beyond it, fingers within the radius of their aim points whose grasp
    is below Q_r: checked here by qhull on wrenches rebuilt from the surface's faces."""
    result, surface = box_result
    h = tolerance_headroom(result, surface, multiples=(1.0, 1.05, 1.25, 1.5, 2.0, 3.0))
    assert not h.contradicts
    assert h.rows[0].radius_m == pytest.approx(h.tolerance_m)
    assert h.rows[0].least_quality >= accepted_floor(result.min_quality)
    assert h.bound_m is not None and h.rows[-1].radius_m == h.bound_m > h.tolerance_m
    placement = h.rows[-1].placement
    aims = np.asarray(result.aim_points)
    # each finger within the bound of its aim point (straight lines are no longer than paths)
    assert (np.linalg.norm(placement - aims, axis=1) <= h.bound_m + 1e-12).all()
    # each on the analysed face it names, pushing along that face's normal (point contacts)
    from trimesh.triangles import closest_point

    faces = h.rows[-1].faces
    on = closest_point(surface.mesh.triangles[faces], placement)
    assert np.abs(on - placement).max() < 1e-12
    normals = -np.asarray(surface.mesh.face_normals)[faces]
    w = icr.contact_wrenches(placement, normals, surface.reference_point, surface.torque_length)
    hull = ConvexHull(w)
    assert -hull.equations[:, -1].max() < result.min_quality
    assert h.rows[-1].least_quality == pytest.approx(-hull.equations[:, -1].max(), abs=1e-9)


def test_a_tolerance_claimed_too_wide_is_contradicted(box_result):
    """A result whose tolerance is edited up to the bound the search found is caught: the
    search is an adversarial check of the guarantee, not only a bound. (It is a new search,
    over the discs of the widened tolerance split as finely as before, with the same seed.)"""
    from dataclasses import replace

    result, surface = box_result
    first = tolerance_headroom(result, surface, multiples=(1.0, 1.05, 1.25, 1.5, 2.0, 3.0))
    bound = first.bound_m
    widened = replace(result, tolerance={**result.tolerance, "min_m": bound})
    h = tolerance_headroom(widened, surface, multiples=(1.0,), spacing=first.tolerance_m / 10)
    assert h.contradicts and h.bound_m == pytest.approx(bound)


def test_a_result_without_tolerance_is_refused(box_surface):
    result = icr.compute_icr(MODELS / "box.obj", alpha=0.5, seed=0)  # centroid coverage
    with pytest.raises(icr.ParameterError, match="no positioning tolerance"):
        tolerance_headroom(result, box_surface)


def test_with_fingertips_the_counterexample_is_a_real_sphere_placement():
    """On the knight with 4 mm fingertips (the quality objective's regions, which leave room):
    nothing below Q_r within the proven tolerance, and the bound's placement is one of real
    spheres. Each centre lies about r from the object, and the wrenches rebuilt from the
    nearest points found by brute force over the object's faces (not libigl's tree, which the
    search used) span a hull that qhull finds below Q_r."""
    r = 0.004
    knight = icr.load_surface(MODELS / "knight.obj")
    p = icr.analyse(knight, finger_radius=r, coverage="face", alpha=0.5, seed=0)
    result, surface = p.result, p.surface
    h = tolerance_headroom(result, surface, multiples=(1.0, 2.0, 3.0))
    assert not h.contradicts and h.rows[0].least_quality >= accepted_floor(result.min_quality)
    assert h.bound_m is not None
    centres = h.rows[-1].placement
    aims = np.asarray(result.aim_points)
    assert (np.linalg.norm(centres - aims, axis=1) <= h.bound_m + 1e-12).all()
    from trimesh.triangles import closest_point

    obj = trimesh.load(MODELS / "knight.obj", force="mesh")
    near = []
    for c in centres:  # brute force: the nearest point of every object face
        each = closest_point(obj.triangles, np.repeat(c[None], len(obj.faces), axis=0))
        near.append(each[np.argmin(np.linalg.norm(each - c, axis=1))])
    near = np.array(near)
    gap = np.linalg.norm(near - centres, axis=1)
    # a sphere centred there touches the object: the flat faces lie on or just under the curved
    # surface of centres (within 5 % of r), and never farther than r plus the way to the
    # nearest vertex of the surface as built, which lies at r (test_fingertip_field's bounds)
    snapped, _ = cKDTree(np.asarray(surface.fingertip.vertices)).query(centres)
    assert gap.min() >= 0.95 * r and np.all(gap <= r + snapped + 1e-9)
    normals = (near - centres) / gap[:, None]
    w = icr.contact_wrenches(centres, normals, surface.reference_point, surface.torque_length)
    q = -ConvexHull(w).equations[:, -1].max()
    assert q < result.min_quality
    assert h.rows[-1].least_quality == pytest.approx(q, abs=1e-6)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: {"tolerance": {**r.tolerance, "min_m": None}}, "unbounded"),
        (lambda r: {"aim_points": [*r.aim_points, r.aim_points[0]]}, "seven-finger"),
    ],
)
def test_what_it_cannot_measure_is_refused(box_result, edit, message):
    from dataclasses import replace

    result, surface = box_result
    with pytest.raises(icr.ParameterError, match=message):
        tolerance_headroom(replace(result, **edit(result)), surface)


@pytest.mark.parametrize("multiples", [(), (1.0, float("nan"), 2.0), (0.0, 1.0), (1.0, -2.0)])
def test_bad_multiples_are_refused(box_result, multiples):
    result, surface = box_result
    with pytest.raises(icr.ParameterError, match="multiples must be positive and finite"):
        tolerance_headroom(result, surface, multiples=multiples)
