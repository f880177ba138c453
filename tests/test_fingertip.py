"""The surface of fingertip centres: exact on the box, bounds checked against coal, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from icr.errors import ParameterError
from icr.fingertip import MAX_USABLE_NORMAL_BOUND, FingertipSurface, fingertip_surface

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SHARED_MESHES = ROOT.parent / "shared" / "meshes"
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


@pytest.fixture(scope="module")
def mug():
    path = SHARED_MESHES / "ycb" / "025_mug.obj"
    if not path.is_file():
        pytest.skip(f"optional data folder absent: {path} not found (../shared/meshes)")
    return _load(path)


@pytest.fixture(scope="module")
def mug_tip(mug):
    return fingertip_surface(mug, 0.008)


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


def test_box_flat_sides_are_exact(box_tip):
    """Faces over a side of the box: normal bound zero, normal the side's, offset zero."""
    r = box_tip.finger_radius
    corners = box_tip.vertices[box_tip.faces]  # (f, 3, 3)
    n_flat = 0
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            on_plane = np.abs(corners[..., axis] - sign * (BOX_HALF[axis] + r)) < 1e-12
            within = np.all(np.abs(corners[..., others]) <= BOX_HALF[others], axis=-1)
            flat = np.flatnonzero(np.all(on_plane & within, axis=1))
            expected = np.zeros(3)
            expected[axis] = -sign  # inward: towards the box
            # all seven samples see the same side: the bounds are their rounding terms (1e-9 rad,
            # 1e-9 r) and the distances' own rounding (1e-16 m)
            assert np.all(box_tip.normal_bound[flat] < 2e-9), (axis, sign)
            assert np.all(box_tip.offset_bound[flat] < 2e-9 * r), (axis, sign)
            np.testing.assert_allclose(
                box_tip.inward_normals[flat], np.broadcast_to(expected, (len(flat), 3)), atol=1e-12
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
    # snapping can flip a sliver (2 of the knight's 25k faces); it has no normal bound then
    assert np.all(outward[tip.usable] > 0)
    assert np.mean(outward > 0) > 0.999
    assert np.all(tip.normal_bound[outward <= 0] > MAX_USABLE_NORMAL_BOUND)


def test_contact_patch(knight, knight_tip):
    tip = knight_tip
    faces = np.flatnonzero(tip.usable)[:50]
    patch = tip.contact_patch(faces)
    assert patch.ndim == 1 and np.all(np.diff(patch) > 0)
    assert set(tip.contact_faces[faces]) <= set(patch)
    assert set(tip.vertex_contact_faces[tip.faces[faces].ravel()]) <= set(patch)
    assert patch.min() >= 0 and patch.max() < len(knight.faces)
    # the contact of each vertex lies on the object face recorded for it
    tri = knight.triangles[tip.vertex_contact_faces]
    bary = trimesh.triangles.points_to_barycentric(tri, tip.vertex_contacts)
    assert np.all(bary > -1e-6)
    with pytest.raises(ParameterError, match=r"^face_ids must be integers in \[0, \d+\)"):
        tip.contact_patch([tip.n_faces])


def test_usable_faces_have_area_and_bounds(knight_tip):
    tip = knight_tip
    area = tip.to_trimesh().area_faces
    assert np.all(area[tip.usable] > 0)
    assert np.all(tip.normal_bound[tip.usable] <= MAX_USABLE_NORMAL_BOUND)
    assert np.all(np.isfinite(tip.offset_bound[tip.usable]))
    assert tip.usable.mean() > 0.8  # measured 0.87


# --- the bounds against coal ---------------------------------------------------------------


class _CoalObject:
    """coal's BVH of the object mesh, queried with spheres."""

    def __init__(self, mesh):
        import coal

        self._coal = coal
        verts = coal.StdVec_Vec3s()
        verts.extend(list(np.asarray(mesh.vertices, dtype=float)))
        tris = coal.StdVec_Triangle()
        tris.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in mesh.faces])
        self.bvh = coal.BVHModelOBBRSS()
        self.bvh.beginModel(len(mesh.faces), len(mesh.vertices))
        self.bvh.addSubModel(verts, tris)
        self.bvh.endModel()

    def sphere(self, centre, radius):
        """(distance from the sphere to the object, the object's nearest point)."""
        coal = self._coal
        tf = coal.Transform3s()
        tf.setTranslation(np.asarray(centre, dtype=float))
        res = coal.DistanceResult()
        d = coal.distance(
            self.bvh, coal.Transform3s(), coal.Sphere(radius), tf, coal.DistanceRequest(), res
        )
        return d, np.asarray(res.getNearestPoint1(), dtype=float)


@pytest.mark.parametrize("name", ["knight", "mug"])
def test_bounds_hold_against_coal(name, request):
    """A fingertip centred anywhere on a usable face touches the object within ``offset_bound``
    and pushes along a normal within ``normal_bound`` of the face's.

    coal is asked about a sphere of radius r / 2 at the point: its distance is that of the
    fingertip plus r / 2, and being apart from the object its nearest points are exact (1e-17 m,
    1e-14 rad against libigl). A sphere of radius r itself overlaps the object by up to the
    offset bound, and coal's penetration answer is not the mesh's signed distance (measured
    errors: 0.8 % of r in depth, 7 deg in the direction), so it would test coal, not the bounds.
    The tolerances are that exactness: 1e-9 r and 1e-9 rad.
    """
    mesh = request.getfixturevalue(name)
    tip = request.getfixturevalue(f"{name}_tip")
    r = tip.finger_radius
    rng = np.random.default_rng(20240613)
    faces = np.flatnonzero(tip.usable)
    area = tip.to_trimesh().area_faces[faces]
    chosen = rng.choice(faces, size=1000, p=area / area.sum())
    weights = rng.dirichlet(np.ones(3), size=len(chosen))
    points = np.einsum("kj,kjd->kd", weights, tip.vertices[tip.faces[chosen]])

    coal_object = _CoalObject(mesh)
    gap = np.empty(len(points))
    normal = np.empty_like(points)
    for k, point in enumerate(points):
        d, nearest = coal_object.sphere(point, 0.5 * r)
        gap[k] = d + 0.5 * r - r
        normal[k] = (nearest - point) / np.linalg.norm(nearest - point)
    inward = tip.inward_normals[chosen]
    angle = 2 * np.arcsin(np.minimum(0.5 * np.linalg.norm(normal - inward, axis=1), 1.0))

    offset_excess = np.abs(gap) - tip.offset_bound[chosen]
    angle_excess = angle - tip.normal_bound[chosen]
    report = (
        f"{name}: offset within bound at {np.mean(offset_excess <= 1e-9 * r):.1%} of 1000 points "
        f"(largest excess {offset_excess.max():.3g} m), normal within bound at "
        f"{np.mean(angle_excess <= 1e-9):.1%} (largest excess {np.degrees(angle_excess.max()):.3g} "
        f"deg); median bound {np.degrees(np.median(tip.normal_bound[chosen])):.2f} deg, median "
        f"true angle {np.degrees(np.median(angle)):.2f} deg, largest gap "
        f"{np.abs(gap).max() / r:.2%} of r"
    )
    print(report)
    assert np.all(offset_excess <= 1e-9 * r), report
    assert np.all(angle_excess <= 1e-9), report


# --- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [-0.004, 0.0, float("nan"), float("inf"), 0.2, "4 mm"])
def test_bad_finger_radius(box, radius):
    # half the box's diagonal is 0.158 m
    with pytest.raises(ParameterError, match=r"^finger_radius must be in \(0\.0, 0\.15") as info:
        fingertip_surface(box, radius)
    assert "\n" not in str(info.value) and repr(radius) in str(info.value)


@pytest.mark.parametrize("spacing", [-0.001, 0.0, float("nan")])
def test_bad_spacing(box, spacing):
    with pytest.raises(ParameterError, match=r"^spacing must be in \(0\.0, ") as info:
        fingertip_surface(box, 0.008, spacing=spacing)
    assert "\n" not in str(info.value)


def test_too_fine_spacing(box):
    with pytest.raises(ParameterError, match=r"^spacing must be at least .* got 1e-05$"):
        fingertip_surface(box, 0.008, spacing=1e-5)


def test_inside_must_be_callable(box):
    with pytest.raises(ParameterError, match=r"^inside must be a callable or None; got str$"):
        fingertip_surface(box, 0.008, inside="winding")
