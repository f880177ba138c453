"""The physics harness: known grasps hold or escape, contacts are frictionless and agree with
coal, placement refuses what a finger cannot reach, and a run repeats for a seed."""

from __future__ import annotations

import dataclasses
import warnings

import mujoco
import numpy as np
import pytest
import trimesh
from conftest import MODELS, shared_mesh
from trimesh.triangles import points_to_barycentric

import icr
import sim

CUBE = 0.1  # m
# the hand-built seven-contact form closure of tests/test_quality.py, on a 10 cm cube, in
# units of half the edge
CUBE_CONTACTS = [
    ((-1, -0.5, -0.5), (1, 0, 0)),
    ((1, 0.5, 0.5), (-1, 0, 0)),
    ((0, -1, 0), (0, 1, 0)),
    ((0.5, 1, 0.5), (0, -1, 0)),
    ((-0.5, 0.5, -1), (0, 0, 1)),
    ((0.5, -0.5, -1), (0, 0, 1)),
    ((0.5, 0.5, 1), (0, 0, -1)),
]
# an explicit grip: these tests size their perturbations on it
FAST = sim.SimConfig(n_directions=12, hold_time=0.1, grip_force=10.0)


def _cube_surface():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return icr.load_surface(trimesh.creation.box((CUBE, CUBE, CUBE)))


def _face_of(surface, point):
    tri = surface.mesh.triangles
    bary = points_to_barycentric(tri, np.repeat(point[None], len(tri), axis=0))
    on_plane = np.abs(np.einsum("fd,fd->f", surface.normals, tri[:, 0] - point)) < 1e-12
    inside = np.all(bary >= -1e-12, axis=1) & on_plane
    return int(np.flatnonzero(inside)[0])


def _cube_grasp(surface, drop=None):
    points = np.array([p for p, _ in CUBE_CONTACTS], dtype=float) * CUBE / 2
    normals = np.array([n for _, n in CUBE_CONTACTS], dtype=float)
    keep = [k for k in range(7) if k != drop]
    points, normals = points[keep], normals[keep]
    faces = np.array([_face_of(surface, p) for p in points])
    np.testing.assert_allclose(surface.normals[faces], normals, atol=1e-12)
    return points, normals, faces


def _trials(surface, points, normals, faces, config, magnitude):
    config = sim.resolve_config(config, surface)
    placement = sim.ObjectProximity(surface.mesh).place(points, normals, config.finger_radius)
    assert placement.ok, placement.reason
    scene = sim.build_scene(surface, points, normals, placement.centres, faces, config)
    dirs = sim.direction_set(config.n_directions, np.random.default_rng(0))
    datas = [mujoco.MjData(scene.model)]
    return scene, *sim.run_trials(scene, dirs, magnitude, surface.torque_length, config, datas)


@pytest.mark.parametrize("density", [10.0, 1000.0])
def test_fingers_push_with_their_preloads(density):
    """At rest every finger presses with its preload: the detection band before touching
    pushes nothing (a contact margin would inflate the surface and press every fingertip by
    kp times it), and the targets include the soft contact's own sink, which on a light object
    is as compliant as the actuator (a 10 g cube: the fingers pushed with half their preloads
    before)."""
    surface = _cube_surface()
    points, normals, faces = _cube_grasp(surface)
    config = sim.resolve_config(dataclasses.replace(FAST, density=density), surface)
    placement = sim.ObjectProximity(surface.mesh).place(points, normals, config.finger_radius)
    scene = sim.build_scene(surface, points, normals, placement.centres, faces, config)
    model, data = scene.model, mujoco.MjData(scene.model)
    mujoco.mj_forward(model, data)
    assert data.ncon >= 7  # detected at the start, touching but not pushing:
    assert np.abs(data.efc_force).max(initial=0.0) < 1e-4 * scene.preload.min()
    for _ in range(round(0.1 / config.timestep)):
        data.ctrl[:] = scene.ctrl
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(data.sensordata, scene.preload, rtol=0.02)
    assert np.linalg.norm(data.qpos[:3]) < 1e-6  # balanced: the object stays put


@pytest.mark.parametrize("density", [10.0, 1000.0, 1e5])
def test_default_grip_keeps_the_soft_contacts_near_the_rigid_limit(density):
    """The default grip is MuJoCo's own contact stiffness in the compiled scene times the finger
    radius over RIGID_RATIO (the preload's destabilising stiffness, about preload / radius, a
    small fraction of the contacts'), at most 10 N (a 100 kg cube); with gravity 10 N."""
    surface = _cube_surface()
    points, normals, faces = _cube_grasp(surface)
    config = sim.resolve_config(sim.SimConfig(density=density), surface)
    placement = sim.ObjectProximity(surface.mesh).place(points, normals, config.finger_radius)
    scene = sim.build_scene(surface, points, normals, placement.centres, faces, config)
    stiffness = 1.0 / sim.scene.finger_compliances(scene.model, config, len(faces))
    expected = min(sim.config.MAX_GRIP, stiffness.min() * config.finger_radius / 200.0)
    assert config.grip_force == pytest.approx(expected, rel=1e-9)
    assert (config.grip_force < 10.0) == (density < 1e5)
    heavy = sim.resolve_config(sim.SimConfig(density=density, gravity=True), surface)
    assert heavy.grip_force == 10.0
    given = sim.resolve_config(sim.SimConfig(density=density, grip_force=3.0), surface)
    assert given.grip_force == 3.0


def test_preloads_balance_the_directions_the_fingers_push_along():
    """A fingertip on an object's edge or vertex pushes along neither face's normal: the
    preloads must balance the wrenches along the fingers' own directions (exactly, for a
    force-closure grasp), not those of the faces touched."""
    surface = _cube_surface()
    points, normals, faces = _cube_grasp(surface)
    tilted = normals + 0.1 * np.random.default_rng(0).normal(size=normals.shape)
    tilted /= np.linalg.norm(tilted, axis=1, keepdims=True)
    w = icr.contact_wrenches(points, tilted, surface.reference_point, surface.torque_length)
    assert icr.grasp_quality(w) > 0
    config = sim.resolve_config(FAST, surface)
    centres = points - config.finger_radius * tilted
    scene = sim.build_scene(surface, points, tilted, centres, faces, config)
    net = np.linalg.norm(w.T @ scene.preload) / config.grip_force
    assert net < 1e-9 and scene.balance_residual < 1e-9, (net, scene.balance_residual)


def test_hand_built_form_closure_holds_in_every_direction():
    surface = _cube_surface()
    points, normals, faces = _cube_grasp(surface)
    q = icr.grasp_quality(surface.wrenches_at(points, faces))
    assert q > 0
    magnitude = FAST.beta * q * FAST.grip_force
    scene, trials, max_dim = _trials(surface, points, normals, faces, FAST, magnitude)
    assert scene.balance_residual < 1e-9  # force closure: the preloads balance exactly
    assert all(t.held for t in trials), [(t.direction, t.max_translation) for t in trials]
    assert max_dim == 1


def test_removing_a_finger_lets_the_object_escape():
    """Six of the cube's seven contacts are not force closure: the object escapes in some
    directions, and the only trials held are loads the six can push back (non-negative forces
    along their normals balance the load: a finger may lift off, the object still held)."""
    from scipy.optimize import nnls

    surface = _cube_surface()
    full = _cube_grasp(surface)
    q = icr.grasp_quality(surface.wrenches_at(full[0], full[2]))
    magnitude = FAST.beta * q * FAST.grip_force
    dirs = sim.direction_set(FAST.n_directions, np.random.default_rng(0))
    for drop in (0, 4):
        points, normals, faces = _cube_grasp(surface, drop=drop)
        scene, trials, _ = _trials(surface, points, normals, faces, FAST, magnitude)
        assert scene.balance_residual > 1e-3  # six contacts cannot balance their preloads
        assert not all(t.held for t in trials)
        w = icr.contact_wrenches(points, normals, surface.reference_point, surface.torque_length)
        for t in trials:
            if t.held:  # the fingers' wrenches balance the load with forces >= 0
                _, residual = nnls(w.T, -dirs[t.direction])
                assert residual < 1e-9, (drop, t.direction, residual)


def test_a_grasp_deflected_past_the_thresholds_that_comes_to_rest_is_held():
    """Loaded so that the force-closure cube turns past a tight rotation threshold, every trial
    beyond it still comes to rest with every finger in contact and is held while it stays
    within SETTLED_REACH times the thresholds; the same grasp judged with a threshold a
    quarter as large (so beyond that reach) is not, and neither is a grasp without force
    closure that keeps turning."""
    surface = _cube_surface()
    points, normals, faces = _cube_grasp(surface)
    q = icr.grasp_quality(surface.wrenches_at(points, faces))
    magnitude = FAST.beta * q * FAST.grip_force
    _, loose, _ = _trials(surface, points, normals, faces, FAST, magnitude)
    worst = max(t.max_rotation_deg for t in loose)
    assert worst > 0
    # a threshold the deflection passes, but within reach of it
    tight = dataclasses.replace(FAST, max_rotation_deg=0.75 * worst)
    _, trials, _ = _trials(surface, points, normals, faces, tight, magnitude)
    past = [t for t in trials if t.max_rotation_deg >= tight.max_rotation_deg]
    assert past and all(t.held and t.contacts_kept for t in past)
    tighter = dataclasses.replace(FAST, max_rotation_deg=worst / (2 * sim.trials.SETTLED_REACH))
    _, trials, _ = _trials(surface, points, normals, faces, tighter, magnitude)
    assert not all(t.held for t in trials)
    dropped = _cube_grasp(surface, drop=0)
    _, trials, _ = _trials(surface, *dropped, tight, magnitude)
    assert not any(t.held for t in trials)


def test_frictional_contact_is_refused():
    surface = _cube_surface()
    points, normals, faces = _cube_grasp(surface)
    config = sim.resolve_config(FAST, surface)
    placement = sim.ObjectProximity(surface.mesh).place(points, normals, config.finger_radius)
    scene = sim.build_scene(surface, points, normals, placement.centres, faces, config)
    scene.model.pair_dim[:] = 3  # as if a pair had been given friction
    dirs = sim.direction_set(12, np.random.default_rng(0))
    with pytest.raises(sim.FrictionalContactError, match="dim=3"):
        sim.run_trials(
            scene, dirs, 0.0, surface.torque_length, config, [mujoco.MjData(scene.model)]
        )


def test_unstable_trials_are_never_held_and_leave_no_log(tmp_path, monkeypatch):
    # A push of 1e12 N on a cube of about a kilogram is far past anything MuJoCo can
    # integrate: it meets a huge acceleration, resets the state (the cube back at its start
    # pose, which alone would look held) and warns. A zero push is the stable reference.
    monkeypatch.chdir(tmp_path)
    surface = _cube_surface()
    points, normals, faces = _cube_grasp(surface)
    config = sim.resolve_config(FAST, surface)
    placement = sim.ObjectProximity(surface.mesh).place(points, normals, config.finger_radius)
    scene = sim.build_scene(surface, points, normals, placement.centres, faces, config)
    datas = [mujoco.MjData(scene.model)]
    dirs = sim.direction_set(12, np.random.default_rng(0))
    with sim.recorded_mujoco_warnings() as seen:
        calm, _ = sim.run_trials(scene, dirs, 0.0, surface.torque_length, config, datas)
        wild, _ = sim.run_trials(scene, dirs, 1e12, surface.torque_length, config, datas)
    assert all(t.held and not t.unstable for t in calm)
    assert all(t.unstable and not t.held for t in wild)
    assert any("unstable" in m for m in seen)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def _contact_agreement(analysed, result, config, n):
    surface = analysed.physical
    config = sim.resolve_config(
        dataclasses.replace(config, finger_radius=analysed.finger_radius), surface
    )
    prox = sim.ObjectProximity(surface.mesh)
    worst_pos, worst_deg, checked = 0.0, 0.0, 0
    for g in sim.sample_region_grasps(analysed, result, n, rng=0, proximity=prox):
        pl = prox.place(g.points, g.normals, config.finger_radius)
        if not pl.ok:
            continue
        scene = sim.build_scene(surface, g.points, g.normals, pl.centres, g.faces, config)
        data = mujoco.MjData(scene.model)
        data.ctrl[:] = scene.ctrl
        mujoco.mj_forward(scene.model, data)
        for i in range(len(g.points)):
            finger = scene.model.geom(f"finger{i}").id
            con = [c for c in data.contact[: data.ncon] if finger in (c.geom1, c.geom2)]
            assert con, f"finger {i} has no MuJoCo contact at the initial state"
            # a fingertip in a crease of the scan touches it twice: compare coal's contact
            # with MuJoCo's contact there, not with the other one
            best = None
            for c in con:
                normal = c.frame[:3] * (1 if c.geom2 == finger else -1)  # object -> finger
                surface_point = c.pos - normal * c.dist / 2  # MuJoCo's pos is the midpoint
                gap = np.linalg.norm(surface_point - pl.coal_points[i])
                if best is None or gap < best[0]:
                    best = (gap, normal)
            worst_pos = max(worst_pos, best[0])
            cos = np.clip(best[1] @ pl.coal_normals[i], -1, 1)
            worst_deg = max(worst_deg, np.degrees(np.arccos(cos)))
            checked += 1
    return worst_pos, worst_deg, checked


def _fingertip_result(path, radius):
    return icr.compute_icr(path, alpha=0.5, seed=0, coverage="face", finger_radius=radius)


@pytest.mark.parametrize("name", ["knight", "mug"])
def test_mujoco_contacts_agree_with_coal(name):
    path = MODELS / "knight.obj" if name == "knight" else shared_mesh("ycb/025_mug.obj")
    result = _fingertip_result(path, 0.004 if name == "knight" else 0.008)
    analysed = icr.load_analysed_surface(result)
    surface = analysed.physical
    worst_pos, worst_deg, checked = _contact_agreement(analysed, result, FAST, 5)
    assert checked >= 21
    # 1 degree, and 0.5 % of the torque length: fingertip contacts land on the scan's edges
    # and vertices, where MuJoCo's convex pieces put the contact point up to 0.37 % of it
    # (0.27 mm on the mug) from coal's nearest point; that moves a scaled torque by 0.004,
    # a tenth of Q_r
    assert worst_pos < 5e-3 * surface.torque_length, worst_pos
    assert worst_deg < 1.0, worst_deg


def _voxel_plate(cells, pitch, height):
    """A watertight plate: the exposed faces of the filled ``cells`` (a 2D boolean array)
    extruded by ``height``, each face a square of two triangles."""
    filled = np.pad(np.asarray(cells, dtype=bool), 1)[:, :, None]
    filled = np.concatenate([np.zeros_like(filled), filled, np.zeros_like(filled)], axis=2)
    quads = []
    for axis in range(3):
        for side in (0, 1):
            step = np.zeros(3, dtype=int)
            step[axis] = 1 if side else -1
            for c in np.argwhere(filled):
                if filled[tuple(c + step)]:
                    continue
                u, v = [(axis + 1) % 3, (axis + 2) % 3]
                base = c.astype(float) + (step > 0)
                du, dv = np.eye(3)[u], np.eye(3)[v]
                quad = [base, base + du, base + du + dv, base + dv]
                quads.append(quad if side else quad[::-1])
    tris = [[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]
    verts = np.array(tris).reshape(-1, 3) * [pitch, pitch, height]
    mesh = trimesh.Trimesh(verts, np.arange(len(verts)).reshape(-1, 3), process=True)
    mesh.merge_vertices()
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def test_collision_pieces_lie_inside_the_object_and_their_tops_are_its_faces():
    # a U-shaped plate thinner than the pieces: the hull of the top's faces spanned the notch of
    # the U (above no face of the object), and the copies moved inward by the thickness came out
    # below the plate
    import igl
    from scipy.spatial import ConvexHull

    from sim import scene

    cells = np.ones((5, 5), dtype=bool)
    cells[2, 2:] = False
    mesh = _voxel_plate(cells, 0.002, 0.0001)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        surface = icr.load_surface(mesh)
    r = 0.004
    thickness, tol = r / 16, scene._CONVEX_TOL * r
    assert thickness > 0.0001
    top = np.flatnonzero(surface.normals @ [0, 0, -1] > 0.99)  # the faces turned up
    verts = np.asarray(surface.mesh.vertices, dtype=float)
    faces = np.asarray(surface.mesh.faces, dtype=np.int64)
    split = scene.surface_pieces(surface, thickness, tol)
    pieces = split.vertices(split.covering(top))
    i, j = np.mgrid[0:9, 0:9].reshape(2, -1)
    grid = np.stack([i, j, 8 - i - j], axis=1)[i + j <= 8] / 8  # barycentric samples
    assert pieces
    for piece in pieces:
        outside = igl.signed_distance(piece, verts, faces)[0]  # > 0 outside
        assert outside.max() <= 1.01 * tol, outside.max()
        hull = ConvexHull(piece)
        on_top = (hull.simplices < len(piece) // 2).all(axis=1)  # the original vertices only
        points = np.einsum("sk,tkd->tsd", grid, piece[hull.simplices[on_top]]).reshape(-1, 3)
        off = np.abs(igl.signed_distance(points, verts, faces)[0])
        assert off.max() <= tol, off.max()  # on the object's faces, not above its notch


def test_a_fingertip_patch_holds_exactly_the_faces_within_its_reach(knight_surface):
    # the faces a fingertip can touch while it moves reach - r about its centre: every face with
    # a point within reach of the centre (sampled densely on the mesh: a subset of the true ones)
    # is in the patch, and every face of the patch but the contact face's neighbours has a point
    # within reach (up to the barycentric grid's spacing, an eighth of an edge)
    from sim import scene

    surface = knight_surface
    mesh = surface.mesh
    pieces = scene.surface_pieces(surface, 0.004 / 16, scene._CONVEX_TOL * 0.004)
    tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    samples, owner = trimesh.sample.sample_surface(mesh, 400_000, seed=1)
    i, j = np.mgrid[0:9, 0:9].reshape(2, -1)
    grid = np.stack([i, j, 8 - i - j], axis=1)[i + j <= 8] / 8
    r, reach = 0.004, 0.0055
    rng = np.random.default_rng(3)
    for face in rng.choice(np.flatnonzero(surface.valid), size=5, replace=False):
        centre = surface.points[face] - r * surface.normals[face]
        patch = pieces.patch(int(face), centre, reach)
        facing = surface.valid & (surface.normals @ surface.normals[face] > 0)
        near = np.unique(owner[np.linalg.norm(samples - centre, axis=1) <= reach])
        near = near[facing[near]]
        assert near.size > 0
        assert np.isin(near, patch).all(), np.setdiff1d(near, patch)
        own = np.concatenate([[face], surface.neighbours[face].indices])
        rest = np.setdiff1d(patch, own)
        points = np.einsum("sk,tkd->tsd", grid, tris[rest])
        least = np.linalg.norm(points - centre, axis=2).min(axis=1)
        edge = np.linalg.norm(tris[rest] - np.roll(tris[rest], 1, axis=1), axis=2).max(axis=1)
        assert (least <= reach + edge / 8).all()


def test_the_surface_is_split_into_pieces_once_per_process_whatever_copy_comes(box_surface):
    # a Ray worker receives a fresh copy of the surface with every task of ten grasps
    import pickle

    from sim import scene

    first = scene.surface_pieces(box_surface, 1e-4, 1e-7)
    assert scene.surface_pieces(pickle.loads(pickle.dumps(box_surface)), 1e-4, 1e-7) is first
    assert scene.surface_pieces(box_surface, 2e-4, 1e-7) is not first  # other pieces
    covered = np.concatenate([first.groups[g][0] for g in first.covering(range(10))])
    assert np.isin(np.arange(10), covered).all()


def test_placement_refuses_a_finger_in_a_narrow_concavity(knight_surface):
    config = sim.resolve_config(FAST, knight_surface)
    prox = sim.ObjectProximity(knight_surface.mesh)
    reach = sim.reachable_faces(prox, knight_surface, config.finger_radius)
    blocked = np.flatnonzero(~reach & knight_surface.valid)
    assert blocked.size > 0, "the knight has creases narrower than a 0.8 mm fingertip"
    f = int(blocked[0])
    others = np.flatnonzero(reach)[[0, 500, 1000, 1500, 2000, 2500]]
    faces = np.concatenate([[f], others])
    pl = prox.place(
        knight_surface.points[faces], knight_surface.normals[faces], config.finger_radius
    )
    assert not pl.ok
    assert pl.reason.startswith("finger 0 meets the object elsewhere")


def test_overlapping_fingers_are_refused(box_surface):
    config = sim.resolve_config(FAST, box_surface)
    prox = sim.ObjectProximity(box_surface.mesh)
    # two neighbouring 1 cm cells of the same side: centres 1 cm apart, fingers 6.5 mm wide
    a = 0
    b = int(box_surface.neighbours.indices[box_surface.neighbours.indptr[a]])
    pts = box_surface.points[[a, b]]
    r = 0.75 * np.linalg.norm(pts[0] - pts[1])
    pl = prox.place(pts, box_surface.normals[[a, b]], r)
    assert not pl.ok and "overlap" in pl.reason
    assert config.finger_radius < r


def test_validation_repeats_for_a_seed_in_one_or_two_processes():
    # the regions index the box refined for face coverage, which the result carries
    result = icr.compute_icr(MODELS / "box.obj", alpha=0.5, coverage="face", seed=1)
    assert result.surface["kind"] == "refined"
    # the default hold (three times the time an unresisted load takes to pass a threshold):
    # the 4.5 kg box, not force closure, stays under the thresholds for 0.1 s
    config = dataclasses.replace(FAST, hold_time=None)
    runs = [
        sim.validate(
            result,
            config=config,
            n_samples=2,
            n_controls=2,
            seed=3,
            n_threads=1,
            n_workers=workers,
        ).to_dict()
        for workers in (1, 2)
    ]
    for r in runs:
        r["summary"].pop("wall_time_s")
        r["summary"].pop("trials_per_second")
    assert runs[0] == runs[1]
    s = runs[0]["summary"]
    assert s["icr"]["held_all_directions"] == s["icr"]["placed"] == 2
    assert s["control"]["held_all_directions"] == 0
    assert s["max_contact_dim"] == 1


def test_preload_balances_force_closure_exactly(knight_surface):
    result = icr.run_pipeline(knight_surface, seed=0).result
    w = knight_surface.wrenches[list(result.grasp.faces)]
    f, residual = sim.preload_forces(w, 10.0)
    assert residual < 1e-9 and np.all(f >= 0)
    np.testing.assert_allclose(f.sum(), 10.0, rtol=1e-12)
    # seven wrenches in R^6 balance along one direction only: the origin's barycentric coords
    inv = icr.quality.simplex_inverse(w)
    np.testing.assert_allclose(f / f.sum(), inv[:, 6], atol=1e-9)


def test_config_rejects_bad_values():
    with pytest.raises(icr.ParameterError, match="grip_force"):
        sim.SimConfig(grip_force=-1)
    with pytest.raises(icr.ParameterError, match="n_directions"):
        sim.SimConfig(n_directions=4)
    with pytest.raises(icr.ParameterError, match="contact_timeconst"):
        sim.SimConfig(timestep=0.01)
    resolved = dataclasses.replace(FAST, finger_radius=None).resolved(0.5, 4.0)
    assert resolved.finger_radius == 0.01 and resolved.finger_mass == 2.0
    assert FAST.resolved(0.5, 1e-3).finger_mass == FAST.finger_kp * FAST.timestep**2


def test_weakest_direction_is_unresisted_for_a_grasp_without_force_closure():
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.normal(size=(7, 6)) + 1.5  # shifted: the origin is outside the hull
        assert icr.grasp_quality(w) == 0
        u = sim.trials.weakest_direction(w)
        # balancing a perturbation along u needs contact wrenches summing to -u; but every
        # contact wrench points away from -u, so no non-negative forces can do it
        assert np.all(w @ -u < 0), w @ -u


def test_weakest_direction_of_force_closure_meets_the_nearest_facet():
    w = np.array(
        [
            icr.contact_wrenches(np.array(p, float), np.array(n, float), np.zeros(3), 1.0)
            for p, n in CUBE_CONTACTS
        ]
    )
    u = sim.trials.weakest_direction(w)
    facets = icr.hull_facets(w)
    # along -u the hull extends exactly Q from the origin
    np.testing.assert_allclose((w @ -u).max(), facets.quality, rtol=1e-9)


def test_the_aim_grasp_touches_where_the_result_says(knight_surface):
    """With fingertips the simulated aim grasp finds its contacts with coal; the result's
    ``aim_contacts`` were found with libigl: the same points (to 1e-9 of the fingertip radius)
    and normals, on faces that hold them, and coal finds a fingertip centred at each
    ``centre`` touching there (gap under 1e-9 m)."""
    result = icr.compute_icr(
        MODELS / "knight.obj", alpha=0.5, coverage="face", finger_radius=0.0044, seed=0
    )
    analysed = result.analysed
    prox = sim.ObjectProximity(analysed.physical.mesh)
    (aimed,) = sim.sample_region_grasps(analysed, result, 1, rng=0, proximity=prox)
    contacts = result.aim_contacts
    point = np.array([c["point"] for c in contacts])
    normal = np.array([c["normal"] for c in contacts])
    np.testing.assert_allclose(aimed.points, point, atol=1e-9 * 0.0044)
    np.testing.assert_allclose(aimed.normals, normal, atol=1e-9)
    # the faces each names hold the point (two may, at an edge of the object)
    triangles = analysed.physical.mesh.triangles
    for faces in ([c["face"] for c in contacts], aimed.faces):
        on = trimesh.triangles.closest_point(triangles[np.asarray(faces)], point)
        assert np.linalg.norm(on - point, axis=1).max() < 1e-12
    for c in contacts:
        gap, near, _, _ = prox.sphere_distance(c["centre"], 0.0044)
        assert abs(gap) < 1e-9 and np.linalg.norm(near - c["point"]) < 1e-9


def test_the_first_sampled_grasp_is_aimed_at_the_aim_points():
    result = icr.compute_icr(MODELS / "box.obj", alpha=0.5, coverage="face", seed=1)
    surface = icr.load_analysed_surface(result)
    grasps = sim.sample_region_grasps(surface, result, 3, rng=0)
    np.testing.assert_array_equal(grasps[0].points, np.asarray(result.aim_points))
    # the aim grasp is one of the guaranteed ones
    assert grasps[0].quality >= result.min_quality
    assert not np.array_equal(grasps[1].points, grasps[0].points)
