"""The surface of fingertip centres: exact on the box, orientation, contacts, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from icr.errors import ParameterError
from icr.fingertip import FingertipSurface, fingertip_surface

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
BOX_HALF = np.array([0.06, 0.075, 0.125])  # models/box.obj: a centred 0.12 x 0.15 x 0.25 m box


def _load(path):
    return trimesh.load(path, force="mesh")


@pytest.fixture(scope="module")
def box():
    return _load(MODELS / "box.obj")


@pytest.fixture(scope="module")
def box_tip(box):
    return fingertip_surface(box, 0.008)


@pytest.fixture(scope="module")
def knight():
    return _load(MODELS / "knight.obj")


@pytest.fixture(scope="module")
def knight_tip(knight):
    return fingertip_surface(knight, 0.004)


def _box_distance(points):
    """Distance from outside points to the box, analytically."""
    return np.linalg.norm(np.maximum(np.abs(points) - BOX_HALF, 0.0), axis=1)


# --- the box: every answer known exactly ---------------------------------------------------------


def test_box_vertices_lie_on_the_offset(box_tip):
    r = box_tip.finger_radius
    assert isinstance(box_tip, FingertipSurface) and box_tip.n_faces > 10_000
    # snapping is exact to rounding (1e-15 relative measured); inner offset vertices would be at
    # analytic distance 0, so this also shows that only the outer offset was kept
    np.testing.assert_allclose(_box_distance(box_tip.vertices), r, rtol=1e-6)
    np.testing.assert_allclose(
        np.linalg.norm(box_tip.vertices - box_tip.vertex_contacts, axis=1), r, rtol=1e-6
    )
    contact_on_box = np.abs(box_tip.vertex_contacts) <= BOX_HALF + 1e-12
    assert contact_on_box.all()


def test_box_flat_sides_are_exact(box, box_tip):
    """Faces over a side of the box: normal the side's, centroid contact on that side."""
    r = box_tip.finger_radius
    corners = box_tip.vertices[box_tip.faces]  # (f, 3, 3)
    side_normals = np.asarray(box.face_normals)
    n_flat = 0
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            on_plane = np.abs(corners[..., axis] - sign * (BOX_HALF[axis] + r)) < 1e-12
            within = np.all(np.abs(corners[..., others]) <= BOX_HALF[others], axis=-1)
            flat = np.flatnonzero(np.all(on_plane & within, axis=1))
            expected = np.zeros(3)
            expected[axis] = -sign  # inward: towards the box
            # the corners are snapped onto the plane to rounding, so the normal of a
            # face a step wide is the side's to about 1e-14; the box's own normals are exact
            assert box_tip.usable[flat].all(), (axis, sign)
            np.testing.assert_allclose(
                box_tip.inward_normals[flat], np.broadcast_to(expected, (len(flat), 3)), atol=1e-12
            )
            # the centroid lies over the inside of the side: the face it touches is the side's
            np.testing.assert_allclose(
                side_normals[box_tip.contact_faces[flat]],
                np.broadcast_to(-expected, (len(flat), 3)),
                atol=1e-12,
            )
            n_flat += len(flat)
    # the sides hold 86 % of the offset's area (0.171 of 0.198 m^2); faces are not all that small
    assert n_flat > 0.5 * box_tip.n_faces


def test_box_area_matches_steiner(box_tip):
    """A + M r + 4 pi r^2 with M = sum of edge length x exterior angle = 4 (a + b + c) pi / 2.

    The triangles are inscribed in the quarter-cylinders along the edges (chords of angle about
    h / r = 1/2 rad lose 1 - sin(x) / x, 1 % of that area) and the corner spheres: the rounded
    parts are 13 % of the area, so the total is low by about 0.1 %; 0.5 % leaves room.
    """
    a, b, c = 2 * BOX_HALF
    r = box_tip.finger_radius
    expected = 2 * (a * b + b * c + c * a) + 2 * np.pi * r * (a + b + c) + 4 * np.pi * r**2
    area = box_tip.to_trimesh().area
    assert area < expected  # inscribed in a convex surface
    np.testing.assert_allclose(area, expected, rtol=5e-3)


def test_custom_inside_gives_the_same_surface(box, box_tip):
    """``inside`` decides only the sign far from the surface: the analytic box test must give
    the winding-number answer exactly."""

    def inside(points):
        return np.all(np.abs(points) < BOX_HALF, axis=1)

    other = fingertip_surface(box, box_tip.finger_radius, inside=inside)
    np.testing.assert_array_equal(other.faces, box_tip.faces)
    np.testing.assert_array_equal(other.vertices, box_tip.vertices)


# --- orientation and bookkeeping -------------------------------------------------------------


@pytest.mark.parametrize("name", ["box", "knight"])
def test_face_normals_point_away_from_the_object(name, request):
    import igl

    mesh = request.getfixturevalue(name)
    tip = request.getfixturevalue(f"{name}_tip")
    surface = tip.to_trimesh()
    centres = surface.triangles_center
    _, _, contacts = igl.point_mesh_squared_distance(
        centres, np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)
    )
    outward = np.einsum("ij,ij->i", centres - contacts, surface.face_normals)
    # the box is convex: every face sees its contact behind it (smallest cosine measured 0.46).
    # Where the knight's concavities crease S_r, a face spanning the crease can look away from
    # its centroid's contact: 2 of its 25k faces measured; a thousandth leaves room
    if name == "box":
        assert np.all(outward > 0)
    else:
        assert np.mean(outward > 0) > 0.999
    # usable faces have a unit normal; nodes kept off the level leave no degenerate face here
    normals = tip.inward_normals[tip.usable]
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-12)
    assert tip.usable.mean() > 0.999  # measured 1.0 on both


def test_contact_patch(knight, knight_tip):
    """Each face records the object face nearest its centroid; a patch gathers those."""
    import igl

    tip = knight_tip
    ov = np.asarray(knight.vertices, dtype=float)
    centroids = tip.vertices[tip.faces].mean(axis=1)
    nearest, _, _ = igl.point_mesh_squared_distance(centroids, ov, np.asarray(knight.faces))
    on_face = trimesh.triangles.closest_point(knight.triangles[tip.contact_faces], centroids)
    # the recorded face is a nearest one (ties along shared edges give the same distance): both
    # are exact closest points at 4 mm, equal to rounding (1e-18 m; measured equal)
    np.testing.assert_allclose(
        np.linalg.norm(centroids - on_face, axis=1), np.sqrt(nearest), rtol=0, atol=1e-12
    )
    faces = np.flatnonzero(tip.usable)[:50]
    patch = tip.contact_patch(faces)
    np.testing.assert_array_equal(patch, np.unique(tip.contact_faces[faces]))
    assert patch.ndim == 1 and np.all(np.diff(patch) > 0)
    assert tip.contact_patch([]).shape == (0,)
    # the contact of each vertex lies on the object face recorded for it
    tri = knight.triangles[tip.vertex_contact_faces]
    bary = trimesh.triangles.points_to_barycentric(tri, tip.vertex_contacts)
    assert np.all(bary > -1e-6)
    with pytest.raises(ParameterError, match=r"^face_ids must be integers in \[0, \d+\)"):
        tip.contact_patch([tip.n_faces])
    with pytest.raises(ParameterError, match=r"^face_ids must be integers"):
        tip.contact_patch([0.5])


# --- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [-0.004, 0.0, float("nan"), float("inf"), 0.2, "4 mm"])
def test_bad_finger_radius(box, radius):
    # a quarter of the box's diagonal is 78.82 mm
    large = isinstance(radius, float) and radius > 0
    expected = (
        r"^finger_radius .* is too large for this object .* 78\.82 mm, is accepted"
        if large
        else r"^finger_radius must be in \(0, inf\)"
    )
    with pytest.raises(ParameterError, match=expected) as info:
        fingertip_surface(box, radius)
    assert "\n" not in str(info.value) and repr(radius) in str(info.value)


@pytest.mark.parametrize("spacing", [-0.001, 0.0, float("nan")])
def test_bad_spacing(box, spacing):
    with pytest.raises(ParameterError, match=r"^spacing must be in \(0, ") as info:
        fingertip_surface(box, 0.008, spacing=spacing)
    assert "\n" not in str(info.value)


def test_too_fine_spacing(box):
    with pytest.raises(ParameterError, match=r"^spacing must be at least .* got 1e-05$"):
        fingertip_surface(box, 0.008, spacing=1e-5)


def test_inside_must_be_callable(box):
    with pytest.raises(ParameterError, match=r"^inside must be a callable or None; got str$"):
        fingertip_surface(box, 0.008, inside="winding")
