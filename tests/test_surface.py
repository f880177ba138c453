"""Loading meshes into contact surfaces: the object model of DESIGN.md and every bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from conftest import MODELS, shared_mesh

import icr


def test_box_object_model(box_surface):
    s = box_surface
    assert s.n_faces == 3422 and s.watertight and s.valid.all()
    # a centred 0.12 x 0.15 x 0.25 box: centre of mass at the origin, lambda = half diagonal
    np.testing.assert_allclose(s.reference_point, 0.0, atol=1e-12)
    np.testing.assert_allclose(
        s.torque_length, 0.5 * np.linalg.norm([0.12, 0.15, 0.25]), rtol=1e-12
    )
    # inward normals: from every centroid, a step along the normal enters the box
    inside = s.points + 1e-4 * s.normals
    assert np.all(np.abs(inside) < np.array([0.06, 0.075, 0.125]))
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, rtol=1e-12)


def test_faces_keep_trimesh_load_order(knight_surface):
    mesh = trimesh.load(MODELS / "knight.obj", force="mesh")
    np.testing.assert_array_equal(knight_surface.mesh.faces, mesh.faces)
    np.testing.assert_allclose(knight_surface.points, mesh.triangles_center)
    np.testing.assert_allclose(knight_surface.normals, -mesh.face_normals)


def test_wrench_convention(knight_surface):
    s = knight_surface
    k = 123
    torque = np.cross(s.points[k] - s.reference_point, s.normals[k]) / s.torque_length
    np.testing.assert_allclose(s.wrenches[k], np.concatenate([s.normals[k], torque]))
    assert s.torque_length == pytest.approx(
        np.linalg.norm(s.mesh.vertices - s.reference_point, axis=1).max()
    )


def test_torque_length_override():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = icr.load_surface(MODELS / "box.obj", torque_length=0.5)
    assert s.torque_length == 0.5
    with pytest.raises(icr.ParameterError, match="torque_length"):
        icr.load_surface(MODELS / "box.obj", torque_length=-1.0)
    with pytest.raises(icr.ParameterError, match="torque_length"):
        icr.load_surface(MODELS / "box.obj", torque_length=float("nan"))


def test_inverted_winding_is_reoriented_with_a_warning():
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    flipped = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    with pytest.warns(icr.MeshWarning, match="inverted winding"):
        s = icr.load_surface(flipped)
    np.testing.assert_allclose(s.normals, -box.face_normals)
    # the faces are re-wound, not only the normals: the fingertip surface reads the inside from
    # the winding number (models/box.obj inverted had 42,480 fingertip faces, an inner shell
    # among them, for 25,364)
    np.testing.assert_allclose(s.mesh.face_normals, box.face_normals)
    assert s.mesh.volume > 0


def test_open_surfaces_that_bound_no_solid_are_refused_and_inside_out_ones_rewound():
    from icr.surface import closedness

    # two triangles folded at a right angle: not flat, but no inside to hold
    folded = trimesh.Trimesh(
        [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], [[0, 1, 2], [0, 3, 1]]
    )
    assert abs(closedness(folded)) < 0.3
    with pytest.raises(icr.MeshError, match="open surface that bounds no solid"):
        icr.load_surface(folded)
    sphere = trimesh.creation.icosphere(4).apply_scale(0.05)
    z = sphere.triangles_center[:, 2]
    cap = trimesh.Trimesh(sphere.vertices, sphere.faces[z < -0.025], process=False)
    assert closedness(cap) < 0.5  # three quarters of the sphere gone
    with pytest.raises(icr.MeshError, match="close its holes"):
        icr.load_surface(cap)
    # a sphere with a small hole, wound inside out: re-wound, its normals point inward
    holed = sphere.faces[z < 0.045]
    assert closedness(trimesh.Trimesh(sphere.vertices, holed, process=False)) > 0.9
    inverted = trimesh.Trimesh(sphere.vertices, holed[:, ::-1], process=False)
    assert closedness(inverted) < -0.9
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = icr.load_surface(inverted)
    assert any("wound inside out" in str(w.message) for w in caught)
    outward = s.points / np.linalg.norm(s.points, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", s.normals, outward) < -0.99).all()


def test_inconsistent_winding_is_repaired_with_a_warning():
    mesh = trimesh.creation.icosphere(3).apply_scale([0.1, 0.2, 0.3])
    faces = mesh.faces.copy()
    faces[::3] = faces[::3, ::-1]  # a third of the faces wound the wrong way
    bad = trimesh.Trimesh(mesh.vertices, faces, process=False)
    assert bad.is_watertight and not bad.is_winding_consistent
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = icr.load_surface(bad)
    assert any("inconsistent winding repaired" in str(w.message) for w in caught)
    np.testing.assert_allclose(s.normals, -mesh.face_normals, atol=1e-12)
    np.testing.assert_allclose(s.reference_point, 0.0, atol=1e-12)


def test_open_mesh_with_inconsistent_winding_is_repaired_and_a_one_sided_one_refused():
    from icr.surface import closedness

    sphere = trimesh.creation.icosphere(4).apply_scale(0.05)
    holed = sphere.faces[sphere.triangles_center[:, 2] < 0.045].copy()
    holed[::3] = holed[::3, ::-1]  # a third of the faces wound the wrong way
    bad = trimesh.Trimesh(sphere.vertices, holed, process=False)
    # unrepaired, its faces cancel each other's winding numbers: it would be refused as a
    # surface with holes
    assert not bad.is_winding_consistent and closedness(bad) < 0.5
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = icr.load_surface(bad)
    messages = " ".join(str(w.message) for w in caught)
    assert f"inconsistent winding repaired ({len(holed[::3])} faces re-wound)" in messages
    assert "inside out" not in messages  # most of its faces were wound outward
    outward = s.points / np.linalg.norm(s.points, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", s.normals, outward) < -0.99).all()
    # a Moebius band has one side: no winding makes every shared edge run opposite ways
    n = 40
    t = np.repeat(np.linspace(0, 2 * np.pi, n, endpoint=False), 2)
    w = np.tile([-0.3, 0.3], n)
    vertices = 0.05 * np.column_stack(
        [
            (1 + w * np.cos(t / 2)) * np.cos(t),
            (1 + w * np.cos(t / 2)) * np.sin(t),
            w * np.sin(t / 2),
        ]
    )
    i = np.arange(n)
    a, b = 2 * i, 2 * i + 1
    c, d = 2 * ((i + 1) % n), 2 * ((i + 1) % n) + 1
    c[-1], d[-1] = 1, 0  # the half twist: the last strip joins the first edge reversed
    band = trimesh.Trimesh(
        vertices, np.vstack([np.column_stack([a, b, c]), np.column_stack([b, d, c])]), process=False
    )
    with pytest.raises(icr.MeshError, match="winding cannot be made consistent"):
        icr.load_surface(band)


def test_not_watertight_mesh_works_with_a_warning():
    path = shared_mesh("robosuite/bottle.obj")
    with pytest.warns(icr.MeshWarning, match="not watertight"):
        s = icr.load_surface(path)
    assert not s.watertight
    area = s.mesh.area_faces
    np.testing.assert_allclose(
        s.reference_point, (s.mesh.triangles_center * area[:, None]).sum(0) / area.sum()
    )


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_missing_file(tmp_path):
    with pytest.raises(icr.MeshError, match="not found"):
        icr.load_surface(tmp_path / "nope.obj")


def test_directory_is_not_a_mesh(tmp_path):
    with pytest.raises(icr.MeshError, match="not a file"):
        icr.load_surface(tmp_path)


def test_file_without_triangles(tmp_path):
    with pytest.raises(icr.MeshError, match="no triangle"):
        icr.load_surface(_write(tmp_path, "junk.obj", "hello world\n"))
    with pytest.raises(icr.MeshError, match="no triangle"):
        icr.load_surface(_write(tmp_path, "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"))


def test_unreadable_format(tmp_path):
    with pytest.raises(icr.MeshError, match=r"cannot read .* as a triangle mesh"):
        icr.load_surface(_write(tmp_path, "mesh.xyz123", "1 2 3\n"))


def test_nan_coordinates(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 nan\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
    with pytest.raises(icr.MeshError, match="NaN or infinite"):
        icr.load_surface(_write(tmp_path, "nan.obj", text))
    text = text.replace("nan", "inf")
    with pytest.raises(icr.MeshError, match="NaN or infinite"):
        icr.load_surface(_write(tmp_path, "inf.obj", text))


def test_zero_volume_mesh(tmp_path):
    # two triangles back to back: closed, but flat; and an open flat square (once analysed with
    # fingertips and reported as guaranteed, then a traceback in MuJoCo for its NaN inertia)
    closed = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n"
    square = "v 0 0 0\nv 0.05 0 0\nv 0.05 0.05 0\nv 0 0.05 0\nf 1 2 3\nf 1 3 4\n"
    for name, text in (("flat.obj", closed), ("square.obj", square)):
        with pytest.raises(icr.MeshError, match=r"is flat.*encloses no volume"):
            icr.load_surface(_write(tmp_path, name, text))


def test_all_faces_degenerate(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n"
    with pytest.raises(icr.MeshError, match="no face of non-zero area"):
        icr.load_surface(_write(tmp_path, "line.obj", text))


def test_not_a_path_or_mesh():
    with pytest.raises(icr.MeshError, match="file path or a trimesh"):
        icr.load_surface(42)


def test_degenerate_faces_are_never_candidates():
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    # a zero-area sliver appended: vertices 0 and 1 and the midpoint of their segment
    v = np.vstack([box.vertices, (box.vertices[0] + box.vertices[1]) / 2])
    faces = np.vstack([box.faces, [[0, 1, len(v) - 1]]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = icr.load_surface(trimesh.Trimesh(v, faces, process=False))
    assert s.n_faces == len(faces)
    assert not s.valid[-1] and s.valid[:-1].all()
    assert len(s.candidates) == len(faces) - 1


# ---- units, size and bodies: meshes as datasets hold them ----


def test_millimetre_mesh_is_refused_naming_units_and_loads_with_them(tmp_path, knight_surface):
    path = tmp_path / "knight_mm.obj"
    trimesh.load(MODELS / "knight.obj", force="mesh").apply_scale(1000.0).export(path)
    with pytest.raises(icr.MeshError, match=r"59\.\d+ m across.*--units mm"):
        icr.load_surface(path)
    s = icr.load_surface(path, units="mm")
    # the same solid in metres: the same reference point and torque length to rounding of
    # the OBJ's printed digits (trimesh writes 8 significant digits: 1e-8 relative)
    np.testing.assert_allclose(s.reference_point, knight_surface.reference_point, atol=1e-9)
    assert s.torque_length == pytest.approx(knight_surface.torque_length, rel=1e-7)
    assert s.units == "mm"


def test_tiny_and_huge_objects_are_refused():
    tiny = trimesh.creation.box((0.002, 0.003, 0.004))
    with pytest.raises(icr.MeshError, match=r"0\.004 m across.*--units"):
        icr.load_surface(tiny)
    huge = trimesh.creation.box((1.0, 2.0, 3.0))
    with pytest.raises(icr.MeshError, match=r"implausible for a hand-held object.*--units"):
        icr.load_surface(huge)
    # an inch box 4 x 5 x 6 is 0.1524 m across once read in inches
    inches = icr.load_surface(trimesh.creation.box((4.0, 5.0, 6.0)), units="in")
    assert np.max(inches.mesh.extents) == pytest.approx(6 * 0.0254, rel=1e-12)


def test_unknown_units_are_a_parameter_error():
    with pytest.raises(icr.ParameterError, match=r"units must be one of m, cm, mm, in"):
        icr.load_surface(trimesh.creation.box((0.1, 0.1, 0.1)), units="furlong")


def _two_bodies():
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    ball = trimesh.creation.icosphere(2, radius=0.02).apply_translation([0.1, 0, 0])
    return trimesh.util.concatenate([ball, box]), box, ball


def test_two_bodies_are_refused_unless_the_largest_is_asked_for():
    both, box, _ = _two_bodies()
    with pytest.raises(icr.MeshError, match=r"2 disjoint bodies.*--body largest"):
        icr.load_surface(both)
    s = icr.load_surface(both, body="largest")
    # the box (125 cm^3) is larger than the ball (about 33 cm^3): its 12 faces are kept
    assert s.n_faces == len(box.faces) and s.body == "largest"
    np.testing.assert_allclose(s.reference_point, 0.0, atol=1e-12)
    with pytest.raises(icr.ParameterError, match=r"body must be None or 'largest'"):
        icr.load_surface(both, body="all")


def test_faces_touching_at_one_vertex_are_one_body(tmp_path):
    # two tetrahedra of a bow tie share vertex 0 only: one body, not two
    a = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.05]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    both = trimesh.Trimesh(
        np.vstack([a, -a[1:]]),
        np.vstack([faces, np.where(faces > 0, faces + 3, 0)[:, ::-1]]),
        process=False,
    )
    path = tmp_path / "bowtie.obj"
    both.export(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = icr.load_surface(path)
    assert s.n_faces == 8
