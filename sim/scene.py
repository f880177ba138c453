"""The MuJoCo model of one grasp, built in code with ``mujoco.MjSpec``.

- The object is a free body with the mass, centre of mass and inertia of the mesh at the given
  density (from trimesh). Its full mesh is a visual geom only.
- MuJoCo collides a mesh geom as its convex hull, which fills the knight's concavities. So the
  collision geometry is exact near the contacts instead: every mesh triangle near a contact
  becomes a thin convex prism (the triangle and
  its copy moved inward), and each finger collides only with its own prisms, through explicit
  contact pairs with ``condim=1`` (frictionless). The patch reaches as far as a held object may
  move (:meth:`SimConfig.patch_radius`).
- Each finger is a sphere on a slide joint along its contact's inward normal, driven by a
  position actuator whose target sits ``preload / kp`` beyond the surface, so that it pushes
  with its preload force while the object stays put.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from scipy.optimize import nnls
from scipy.spatial import cKDTree

import icr

from .config import CONTACT_IMPEDANCE, SimConfig
from .config import contact_compliance as contact_compliance_of

# contacts are detected this fraction of the finger radius before touching, so that the
# initial state already has them; they push only once touching. (A contact ``margin`` is an
# inflation of the surface, not a detection distance: with margin 5 % of the radius and no
# gap, every knight fingertip started 0.22 mm inside its inflated surface and pushed with
# 3-6 times its preload, 28-40 N in all for a 10 N grip and as much for 1 N, off balance.)
_DETECT = 0.05
# MuJoCo 3.9 redefined margin and gap: margin inflates, gap adds detection beyond it; before,
# margin was the detection distance and margin - gap the force distance
_NEW_MARGIN_GAP = tuple(int(x) for x in mujoco.__version__.split(".")[:2]) >= (3, 9)
# solimp: stiff, nearly constant impedance (d0, dwidth, width as a fraction of the radius)
_SOLIMP = (CONTACT_IMPEDANCE, CONTACT_IMPEDANCE, 0.01)
# faces count as one convex piece when no vertex lies more than this fraction of the finger
# radius outside a face's plane: the piece then misplaces the surface by at most that much
_CONVEX_TOL = 1e-4


@dataclass(frozen=True)
class Scene:
    """A compiled grasp scene.

    Attributes
    ----------
    spec : mujoco.MjSpec
        The specification (for XML export).
    model : mujoco.MjModel
    preload : (k,) float, N
        Each finger's preload force.
    balance_residual : float
        Norm of the net scaled wrench of the preloads over the grip force (0 for force closure).
    ctrl : (k,) float, m
        Actuator targets that produce the preloads.
    mass : float, kg
    com : (3,) float, m
        Centre of mass in the object frame.
    """

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    preload: np.ndarray
    balance_residual: float
    ctrl: np.ndarray
    mass: float
    com: np.ndarray


def preload_forces(wrenches, grip_force: float) -> tuple[np.ndarray, float]:
    """Non-negative finger forces summing to ``grip_force`` that best balance the wrenches.

    Solves ``min |W^T f|`` subject to ``f >= 0`` and ``sum f = grip_force`` (the sum enforced
    by a heavily weighted row in a non-negative least-squares problem). Exact balance exists
    exactly when the grasp is force closure.

    Returns
    -------
    forces : (k,) float, N
    residual : float
        ``|W^T f| / grip_force``.
    """
    w = np.asarray(wrenches, dtype=float)
    weight = 1e3
    a = np.vstack([w.T, weight * np.ones(len(w))])
    b = np.concatenate([np.zeros(6), [weight * grip_force]])
    f, _ = nnls(a, b, maxiter=1000)
    f *= grip_force / f.sum()
    return f, float(np.linalg.norm(w.T @ f) / grip_force)


def contact_compliance(model: mujoco.MjModel, config: SimConfig, k: int) -> np.ndarray:
    """Static compliance (m/N) of each finger's contact in MuJoCo's soft-contact model
    (:func:`sim.config.contact_compliance`, with the model's own inverse weights).

    On the knight (16 g, 50 g fingers) the contacts are 1.9e4 N/m stiff, on the lemon (35 g)
    3.2e4 N/m, as stiff as the fingers' actuators (5e4 N/m): in series with them, a target
    ``preload / kp`` beyond the surface pushed with only 32 % (knight) and 47 % (lemon) of the
    preload (measured), so the perturbation, sized on the grip force, unloaded fingers. The
    targets add this sink (the fingers then push with their preloads within 2 %: tested).
    """
    inv = model.body_invweight0[:, 0]
    obj = model.body("object").id
    a = np.array([inv[obj] + inv[model.body(f"finger{i}").id] for i in range(k)])
    return contact_compliance_of(a, config.contact_timeconst, config.contact_dampratio)


def resolve_config(config: SimConfig, surface, min_quality: float | None = None) -> SimConfig:
    """``config`` with the finger radius, finger mass and hold time that depend on the object
    (and on the result's ``Q_r``) filled in."""
    mass, _, inertia = _mass_properties(surface.mesh, config.density)
    return config.resolved(
        surface.torque_length, mass, min_quality, float(np.linalg.eigvalsh(inertia).max())
    )


def object_mass(mesh: trimesh.Trimesh, density: float) -> float:
    """Mass (kg) of the object at ``density`` (its convex hull's if it is not watertight)."""
    return _mass_properties(mesh, density)[0]


def _mass_properties(mesh: trimesh.Trimesh, density: float):
    body = mesh if mesh.is_watertight and mesh.volume > 0 else mesh.convex_hull
    props = body.copy()
    props.density = density
    return float(props.mass), np.asarray(props.center_mass), np.asarray(props.moment_inertia)


def _patch_faces(surface, tree, face, point, radius) -> np.ndarray:
    """The contact face, its edge neighbours, and the faces with a vertex within ``radius``
    of ``point`` (a large face under the finger has no vertex near it, but is the contact);
    only faces turned towards the finger: the far side of a thin wall is within reach of the
    radius, and its prisms would poke through the wall under the finger."""
    mesh = surface.mesh
    verts = tree.query_ball_point(point, r=radius)
    near = np.isin(mesh.faces, verts).any(axis=1)
    nb = surface.neighbours
    near[nb.indices[nb.indptr[face] : nb.indptr[face + 1]]] = True
    near &= surface.valid & (surface.normals @ surface.normals[face] > 0)
    near[face] = True
    return np.flatnonzero(near)


def _convex_clusters(surface, patch, tol):
    """Split the patch into groups of edge-connected faces whose surface is convex: every
    vertex of a group lies on the inner side (within ``tol``) of every face of the group, and
    the normals stay within 60 degrees of their mean. Grown face by face, each addition
    checked incrementally (its new vertices against the group's planes, the group's vertices
    against its plane)."""
    verts = np.asarray(surface.mesh.vertices, dtype=float)
    tris = np.asarray(surface.mesh.faces)
    normals = surface.normals
    nb = surface.neighbours
    left = set(int(f) for f in patch)
    clusters = []
    for seed in (int(f) for f in patch):
        if seed not in left:
            continue
        left.discard(seed)
        group, queue = [seed], [seed]
        gverts = list(tris[seed])
        nsum = normals[seed].copy()
        while queue:
            f = queue.pop()
            for g in nb.indices[nb.indptr[f] : nb.indptr[f + 1]].tolist():
                if g not in left:
                    continue
                new = [v for v in tris[g] if v not in gverts]
                n_g, a_g = normals[g], verts[tris[g, 0]]
                planes_n = normals[group]
                planes_a = verts[tris[group, 0]]
                ok = (
                    not new
                    or (
                        np.einsum("fd,vfd->vf", planes_n, verts[new][:, None] - planes_a) >= -tol
                    ).all()
                ) and ((verts[gverts] - a_g) @ n_g >= -tol).all()
                if ok:
                    mean = nsum + n_g
                    mean /= np.linalg.norm(mean)
                    ok = (planes_n @ mean > 0.5).all() and n_g @ mean > 0.5
                if ok:
                    group.append(g)
                    gverts.extend(new)
                    nsum += n_g
                    left.discard(g)
                    queue.append(g)
        clusters.append(group)
    return clusters


def _collision_pieces(surface, patch, finger, thickness, tol):
    """Convex pieces whose outer surface is the patch: each convex group of faces
    (:func:`_convex_clusters`) with its vertices copied inward along the group's mean normal,
    whose hull has exactly the group's faces on top (every vertex, moved or not, lies on the
    inner side of every face); side and bottom walls stay inside the object but near the
    piece's rim, where they may leave it by up to ``thickness`` (hence thin pieces). Concave
    creases split groups, so they are reproduced exactly."""
    mesh = surface.mesh
    for k, group in enumerate(_convex_clusters(surface, patch, tol)):
        verts = mesh.vertices[np.unique(mesh.faces[group])]
        mean = surface.normals[group].sum(axis=0)
        mean /= np.linalg.norm(mean)
        yield f"patch{finger}_{k}", np.vstack([verts, verts + thickness * mean])


def build_scene(
    surface, points, normals, centres, faces, config: SimConfig, *, wrenches=None, visual=False
) -> Scene:
    """Build the MuJoCo scene of one grasp.

    Parameters
    ----------
    surface : icr.ContactSurface
    points, normals : (k, 3) float
        Contact points (m) and inward unit normals.
    centres : (k, 3) float, m
        Finger sphere centres (from :meth:`sim.placement.ObjectProximity.place`).
    faces : (k,) int
        Contact faces.
    config : SimConfig
        Resolved (:meth:`SimConfig.resolved`: finger radius and mass set).
    wrenches : (k, 6) float, optional
        Scaled contact wrenches for the preload; by default those of ``points`` and
        ``normals``, the directions the fingers push along. (Not the contact faces' normals: a
        fingertip touching an object's edge or vertex pushes along neither face's normal, and a
        preload balanced for the faces' normals left the knight's fingertips pushing off
        balance, two fingers with no preload at all.)
    visual : bool
        Also add the whole mesh as a visual geom (for the MJCF export and viewers); it plays
        no part in the dynamics.
    """
    mesh = surface.mesh
    r = float(config.finger_radius)
    k = len(points)
    if wrenches is None:
        wrenches = icr.contact_wrenches(
            points, normals, surface.reference_point, surface.torque_length
        )
    preload, residual = preload_forces(wrenches, config.grip_force)

    spec = mujoco.MjSpec()
    spec.modelname = "icr_grasp"
    spec.option.timestep = config.timestep
    spec.option.gravity = [0, 0, -9.81] if config.gravity else [0, 0, 0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # the object's inertia is explicit (from trimesh); the fingers' comes from their spheres
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO
    spec.visual.global_.offwidth = 1280
    spec.stat.extent = float(np.linalg.norm(mesh.extents))
    spec.stat.center = mesh.bounds.mean(axis=0).tolist()

    mass, com, inertia = _mass_properties(mesh, config.density)
    obj = spec.worldbody.add_body(name="object")
    obj.add_freejoint(name="object")
    obj.explicitinertial = True
    obj.mass = mass
    obj.ipos = com.tolist()
    obj.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]
    if visual:  # compiling the full mesh costs more than the rest of the scene
        spec.add_mesh(
            name="object_visual",
            uservert=mesh.vertices.ravel().tolist(),
            userface=mesh.faces.ravel().tolist(),
        )
        obj.add_geom(
            name="object_visual",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname="object_visual",
            contype=0,
            conaffinity=0,
            group=1,
            rgba=[0.75, 0.75, 0.78, 1],
            mass=0,
        )

    solref = [config.contact_timeconst, config.contact_dampratio]
    solimp = [_SOLIMP[0], _SOLIMP[1], _SOLIMP[2] * r, 0.5, 2]
    # Thin pieces: a piece's side walls leave the object's surface where the surface beyond
    # the piece curves away faster than the piece's mean normal, by up to the thickness. With
    # the thickness r, pieces near the knight's ridges poked out under a finger by up to 0.83 mm
    # and MuJoCo's contact normal lay up to 75 degrees from coal's (10 of 200 ICR grasps
    # escaped); at r / 16 those grasps' normals agree within 3.6 degrees. The finger never
    # sinks that deep (its contacts are stiff: solimp width 1 % of r).
    thickness = r / 16
    patch_radius = config.patch_radius(surface.torque_length)
    tree = cKDTree(mesh.vertices)
    kv = 2 * config.finger_damping_ratio * np.sqrt(config.finger_kp * config.finger_mass)
    for i in range(k):
        n = normals[i]
        finger = spec.worldbody.add_body(name=f"finger{i}", pos=centres[i].tolist())
        finger.add_joint(name=f"finger{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=n.tolist())
        finger.add_geom(
            name=f"finger{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[r, 0, 0],
            mass=config.finger_mass,
            contype=0,
            conaffinity=0,
            rgba=[0.85, 0.25, 0.2, 1],
        )
        finger.add_site(
            name=f"touch{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[1.2 * r, 0, 0],
            rgba=[0, 0, 0, 0],
        )
        act = spec.add_actuator(
            name=f"finger{i}", target=f"finger{i}", trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.set_to_position(kp=config.finger_kp, kv=kv)
        spec.add_sensor(
            name=f"touch{i}",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"touch{i}",
        )
        patch = _patch_faces(surface, tree, int(faces[i]), points[i], patch_radius)
        for name, verts in _collision_pieces(surface, patch, i, thickness, _CONVEX_TOL * r):
            spec.add_mesh(name=name, uservert=verts.ravel().tolist())
            obj.add_geom(
                name=name,
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=name,
                contype=0,
                conaffinity=0,
                group=3,
                rgba=[0.2, 0.5, 0.9, 0.4],
            )
            spec.add_pair(
                geomname1=name,
                geomname2=f"finger{i}",
                condim=1,
                solref=solref,
                solimp=solimp,
                margin=0.0 if _NEW_MARGIN_GAP else _DETECT * r,
                gap=_DETECT * r,
            )
    model = spec.compile()
    ctrl = preload * (1 / config.finger_kp + contact_compliance(model, config, k))
    return Scene(
        spec=spec,
        model=model,
        preload=preload,
        balance_residual=residual,
        ctrl=ctrl,
        mass=mass,
        com=com,
    )
