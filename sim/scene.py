"""The MuJoCo model of one grasp, built in code with ``mujoco.MjSpec``.

- The object is a free body with the mass, centre of mass and inertia of the mesh at the given
  density (from trimesh). Its full mesh is a visual geom only.
- MuJoCo collides a mesh geom as its convex hull, which fills the knight's concavities. So the
  collision geometry is exact near the contacts instead: the object's surface is split (once)
  into groups each of which is the top of a thin convex piece (the group's vertices and
  their copies moved inward, inside the object: :class:`_SurfacePieces`), and each finger
  collides only with the pieces under its patch, through explicit contact pairs with ``condim=1``
  (frictionless). The patch holds every face the fingertip can touch while the object moves
  as far as a held object may (:meth:`SimConfig.patch_radius`).
- Each finger is a sphere on a slide joint along its contact's inward normal, driven by a
  position actuator whose target sits ``preload / kp`` beyond the surface, so that it pushes
  with its preload force while the object stays put.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict, deque
from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from scipy.optimize import nnls
from scipy.spatial import cKDTree

import icr
from icr.errors import IcrError

from .config import CONTACT_IMPEDANCE, SimConfig, contact_compliance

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
# rounds of faces added with one to fill the notches it makes in its group's outline
_FILL_ROUNDS = 4


class SceneError(IcrError):
    """MuJoCo refused a grasp's scene."""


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


def finger_compliances(model: mujoco.MjModel, config: SimConfig, k: int) -> np.ndarray:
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
    return contact_compliance(a, config.contact_timeconst, config.contact_dampratio)


def resolve_config(config: SimConfig, surface, min_quality: float | None = None) -> SimConfig:
    """``config`` with the finger radius, finger mass and hold time that depend on the object
    (and on the result's ``Q_r``) filled in."""
    mass, _, inertia = _mass_properties(surface.mesh, config.density)
    if not (np.isfinite(mass) and mass > 0 and np.isfinite(inertia).all()):
        raise SceneError(
            f"the object has no usable mass ({mass!r} kg at density {config.density!r}): its "
            "mesh (or its convex hull, when open) encloses no volume; give a solid object"
        )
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


def _convex_clusters(surface, tol):
    """Split the surface's valid faces into groups of edge-connected faces, each the top of one
    convex piece (:class:`_SurfacePieces`), with the direction its piece extends inward.

    A group's surface is convex (every vertex lies on the inner side, within ``tol``, of every
    face of the group), its faces are turned within 60 degrees of its direction, and its
    outline is convex seen along the direction (every vertex lies on the inner side, within
    ``tol``, of the wall through each outline edge along it). Then the hull of the group's
    vertices and their copies moved inward along the direction has exactly the group's faces
    on top: without the outline's convexity a facet spanned each notch of the outline, above
    faces that are not the group's (on 10 grasps of the knight, pieces' tops covered up to 3.6
    times their faces' area and stood up to 0.75 mm out of the object; now at most 0.1 um).

    The direction is the seed face's inward normal. A group grows ring by ring
    from its seed; a face that would make a notch comes with the faces across the outline
    edges it makes one at (faces no group holds yet), for a few rounds (one face at a time,
    a flat grid grew no further than a strip: each triangle on a straight outline makes a
    notch that its neighbour fills). Concave creases split groups.

    Returns
    -------
    list of (faces, direction)
        ``faces`` a list of face indices, ``direction`` an inward unit ``(3,)``.
    """
    verts = np.asarray(surface.mesh.vertices, dtype=float)
    tris = np.asarray(surface.mesh.faces)
    normals = surface.normals
    nb = surface.neighbours
    faces = np.flatnonzero(surface.valid)
    left = set(faces.tolist())
    clusters = []
    for seed in faces.tolist():
        if seed not in left:
            continue
        left.discard(seed)
        m = normals[seed]
        grp = _Group(verts, tris, normals, nb, seed, m, tol)
        queue = deque([seed])
        while queue and len(grp.faces) < _GROUP_FACES:
            f = queue.popleft()
            for g in nb.indices[nb.indptr[f] : nb.indptr[f + 1]].tolist():
                if g in left:
                    added = grp.add(g, left)
                    left.difference_update(added)
                    queue.extend(added)
        clusters.append((grp.faces, m))
    return clusters


_COS_60 = 0.5
# faces of a group, at most (the rest of a flat side seeds further groups): a growing group
# checks each new face against all of its own; on the refined box (56k faces, flat sides)
# 'icr validate' of four grasps took 91 s without the cap, 70 s with it
_GROUP_FACES = 256


class _Group:
    """A group of :func:`_convex_clusters` being grown: its faces (and their planes), its
    vertices and its outline, each outline edge with the wall through it along the direction
    ``m`` (unit normal to the group's side and offset) and the group's face on it."""

    def __init__(self, verts, tris, normals, nb, seed, m, tol):
        self.verts, self.tris, self.normals, self.nb = verts, tris, normals, nb
        self.m, self.tol = m, tol
        self.m_xyz = [float(x) for x in m]
        self.faces, self.vids = [], []
        self.vset = set()
        self.outline = {}  # edge -> (wall normal, offset, face)
        self._commit([seed], [int(v) for v in tris[seed]], set(), self._walls(seed, {}, {}))

    def _walls(self, face, deleted, added):
        """Toggle ``face``'s edges on the tentative outline (committed outline less
        ``deleted``, plus ``added``); returns ``added``."""
        mx, my, mz = self.m_xyz
        a, b, c = self.tris[face].tolist()
        for u, v, w in ((a, b, c), (b, c, a), (a, c, b)):
            e = (u, v) if u < v else (v, u)
            if e in added:
                del added[e]
            elif e in self.outline and e not in deleted:
                deleted.add(e)
            else:  # the wall's normal: (v - u) x m, never 0 (m is within 60 deg of the face)
                (ux, uy, uz), (vx, vy, vz), (wx, wy, wz) = self.verts[[u, v, w]].tolist()
                dx, dy, dz = vx - ux, vy - uy, vz - uz
                nx, ny, nz = dy * mz - dz * my, dz * mx - dx * mz, dx * my - dy * mx
                k = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
                if nx * (wx - ux) + ny * (wy - uy) + nz * (wz - uz) < 0:
                    k = -k
                nx, ny, nz = nx * k, ny * k, nz * k
                added[e] = ((nx, ny, nz), nx * ux + ny * uy + nz * uz, face)
        return added

    def _commit(self, faces, new_vids, deleted, added):
        self.faces += faces
        self.vids += new_vids
        self.vset.update(new_vids)
        for e in deleted:
            del self.outline[e]
        self.outline.update(added)
        self.planes_n = self.normals[self.faces]
        self.planes_a = self.verts[self.tris[self.faces, 0]]
        self.points = self.verts[self.vids]
        self.keys = list(self.outline)
        self.wall_n = np.array([self.outline[e][0] for e in self.keys])
        self.wall_off = np.array([self.outline[e][1] for e in self.keys])

    def _fits(self, h, faces, new_vids) -> bool:
        """Face ``h`` is turned within 60 degrees of the direction and keeps the surface
        convex, with the tentative ``faces`` and vertices ``new_vids`` besides the group's."""
        verts, tris, normals, tol = self.verts, self.tris, self.normals, self.tol
        n_h = normals[h]
        if n_h @ self.m <= _COS_60:
            return False
        new = [v for v in tris[h].tolist() if v not in self.vset and v not in new_vids]
        if new:
            p = verts[new]
            if (
                p @ self.planes_n.T - np.einsum("fd,fd->f", self.planes_n, self.planes_a)
            ).min() < -tol:
                return False
            for f in faces:
                if ((p - verts[tris[f, 0]]) @ normals[f]).min() < -tol:
                    return False
        a_h = verts[tris[h, 0]]
        if ((self.points - a_h) @ n_h).min() < -tol:
            return False
        return not new_vids or ((verts[new_vids] - a_h) @ n_h).min() >= -tol

    def add(self, g, free) -> list:
        """Add face ``g`` if the group stays one convex piece's top, with the faces across the
        outline edges it would make a notch at (up to a few rounds), from ``free`` (those no
        group holds yet); the faces added (none when refused)."""
        verts, tris, tol = self.verts, self.tris, self.tol
        faces, new_vids, deleted, added = [], [], set(), {}
        todo = [g]
        for _ in range(_FILL_ROUNDS):
            for h in todo:
                if not self._fits(h, faces, new_vids):
                    return []
                faces.append(h)
                new_vids += [
                    v for v in tris[h].tolist() if v not in self.vset and v not in new_vids
                ]
                self._walls(h, deleted, added)
            bad = []  # outline edges a vertex lies outside the wall of
            if new_vids:
                p = verts[new_vids]
                out = (p @ self.wall_n.T - self.wall_off).min(axis=0) < -tol
                bad += [self.keys[k] for k in np.flatnonzero(out) if self.keys[k] not in deleted]
            if added:
                fresh = list(added)
                wn = np.array([added[e][0] for e in fresh])
                wo = np.array([added[e][1] for e in fresh])
                out = (self.points @ wn.T - wo).min(axis=0) < -tol
                if new_vids:
                    out |= (verts[new_vids] @ wn.T - wo).min(axis=0) < -tol
                bad += [fresh[k] for k in np.flatnonzero(out)]
            if not bad:
                self._commit(faces, new_vids, deleted, added)
                return faces
            todo = []
            for e in bad:
                f = added[e][2] if e in added else self.outline[e][2]
                across = self._across(e, f)
                if across is None or across in faces or across in self.faces:
                    return []
                if across not in free:
                    return []
                if across not in todo:
                    todo.append(across)
        return []

    def _across(self, edge, f):
        """The face across ``edge`` from face ``f`` (None on a border of the mesh)."""
        nb, tris = self.nb, self.tris
        for h in nb.indices[nb.indptr[f] : nb.indptr[f + 1]].tolist():
            corners = tris[h].tolist()
            if edge[0] in corners and edge[1] in corners:
                return h
        return None


class _FaceIndex:
    """Where a mesh's faces are, for the inward copies of :class:`_SurfacePieces`: KD-trees
    of the centroids of the faces up to the 99th percentile of their circumradius (about the
    centroid; at least ``reach``) and of the larger ones."""

    def __init__(self, mesh, reach):
        # plain arrays: each access to a trimesh attribute hashes the mesh
        self.vertices = np.asarray(mesh.vertices, dtype=float)
        self.faces = np.asarray(mesh.faces)
        self.vertex_faces = np.asarray(mesh.vertex_faces)  # padded with -1
        tri = self.vertices[self.faces]
        self.triangles = tri
        centroids = tri.mean(axis=1)
        radius = np.linalg.norm(tri - centroids[:, None], axis=2).max(axis=1)
        self.reach = max(float(reach), float(np.quantile(radius, 0.99)))
        small = radius <= self.reach
        self.sets = [(np.flatnonzero(small), self.reach)]
        if not small.all():
            self.sets.append((np.flatnonzero(~small), float(radius.max())))
        self.trees = [cKDTree(centroids[f]) for f, _ in self.sets]

    def near_segments(self, starts, direction, length):
        """Per segment ``start + [0, length] direction`` (a row each), the faces that may
        cross it (those whose centroid lies within their circumradius of it)."""
        mid = starts + 0.5 * length * direction
        found = [[] for _ in range(len(starts))]
        for tree, (faces, reach) in zip(self.trees, self.sets, strict=True):
            for i, f in enumerate(tree.query_ball_point(mid, r=0.5 * length + reach)):
                found[i].append(faces[np.asarray(f, dtype=np.int64)])
        return [np.concatenate(f) for f in found]


def _inward_depths(surface, index, vids, m, thickness, floor):
    """How far each vertex ``vids`` can be copied along its inward unit ``m`` (a row each) and
    stay inside the object, between ``floor`` and ``thickness``: half the way to where the
    segment first leaves it through a face turned against ``m``; ``floor`` where a face at the
    vertex is turned against ``m`` (the vertex is on an edge the copy would leave by, as on a
    thin fin). Copies by the full thickness went out through the knight's thin fins: on 10
    grasps, piece vertices up to 0.21 mm outside the object (now at most 0.43 um)."""
    normals = surface.normals
    starts = index.vertices[vids]
    depth = np.full(len(vids), float(thickness))
    at = index.vertex_faces[vids]
    against = (np.einsum("vfd,vd->vf", normals[np.where(at >= 0, at, 0)], m) < -1e-9) & (at >= 0)
    depth[against.any(axis=1)] = floor
    cand = index.near_segments(starts, m, thickness)
    rows = np.repeat(np.arange(len(vids)), [len(c) for c in cand])
    faces = np.concatenate(cand) if len(rows) else np.zeros(0, dtype=np.int64)
    d = m[rows]
    keep = (np.einsum("pd,pd->p", normals[faces], d) < -1e-9) & ~(
        index.faces[faces] == vids[rows][:, None]
    ).any(axis=1)
    rows, faces, d = rows[keep], faces[keep], d[keep]
    tri = index.triangles[faces]  # Moller-Trumbore, segment against triangle
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("pd,pd->p", e1, p)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = starts[rows] - tri[:, 0]
    u = np.einsum("pd,pd->p", s, p) * inv
    q = np.cross(s, e1)
    v = np.einsum("pd,pd->p", q, d) * inv
    t = np.einsum("pd,pd->p", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= thickness)
    first = np.full(len(vids), np.inf)
    np.minimum.at(first, rows[hit], t[hit])
    depth = np.minimum(depth, 0.5 * first)
    return np.maximum(depth, floor)


class _SurfacePieces:
    """The object's surface split once into the tops of thin convex pieces, for every finger of
    every grasp: each group of faces (:func:`_convex_clusters`, over every valid face) with its
    vertices copied inward along the group's direction. The hull has exactly the group's faces
    on top: every vertex, moved or not, lies on the inner side of every face, and the walls
    through the outline's edges along the direction bound it. Each copy stays inside the object
    (:func:`_inward_depths`), at most ``thickness`` deep; side and bottom walls stay inside the
    object but near the piece's rim, where they may leave it by up to ``thickness`` (hence thin
    pieces). Concave creases split groups, so they are reproduced exactly.

    A finger collides with the pieces whose tops hold a face of its patch. Splitting each
    finger's patch anew took 1.3 of the 1.6 s of a knight scene; the whole 44k-face knight
    splits once in 5 s (per process), and a scene then only looks its pieces up."""

    def __init__(self, surface, thickness, tol):
        self.index = _FaceIndex(surface.mesh, thickness)
        self.surface, self.thickness, self.tol = surface, float(thickness), float(tol)
        self.groups = _convex_clusters(surface, tol)
        self.tree = cKDTree(surface.mesh.vertices)
        self.longest = float(surface.mesh.edges_unique_length.max())
        self.group_of = np.full(surface.n_faces, -1, dtype=np.int64)
        for g, (faces, _) in enumerate(self.groups):
            self.group_of[faces] = g
        self._vertices = {}  # group -> its piece's vertices, made on first use

    def patch(self, face, centre, reach) -> np.ndarray:
        """The faces a fingertip centred at ``centre`` can touch once it has moved ``reach - r``
        relative to the object: those that come within ``reach`` of the centre (every point a
        sphere of radius ``r`` centred within ``reach - r`` of ``centre`` touches is within
        ``reach`` of it), with the contact face and its edge neighbours; only faces turned
        towards the finger: the far side of a thin wall is within reach, and its pieces would
        poke through the wall under the finger. A ball about the contact point of radius
        ``reach`` held 2 to 5 times more faces (a flat surface: radius ``sqrt(reach^2 - r^2)``
        about the contact, not ``reach``), all beyond the fingertip's reach."""
        surface = self.surface
        mesh = surface.mesh
        # a face within reach has a vertex within reach plus the longest edge
        verts = self.tree.query_ball_point(centre, r=reach + self.longest)
        cand = np.flatnonzero(np.isin(mesh.faces, verts).any(axis=1))
        tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[cand]]
        closest = trimesh.triangles.closest_point(tri, np.broadcast_to(centre, (len(cand), 3)))
        near = np.zeros(surface.n_faces, dtype=bool)
        near[cand[np.linalg.norm(closest - centre, axis=1) <= reach]] = True
        nb = surface.neighbours
        near[nb.indices[nb.indptr[face] : nb.indptr[face + 1]]] = True
        near &= surface.valid & (surface.normals @ surface.normals[face] > 0)
        near[face] = True
        return np.flatnonzero(near)

    def covering(self, patch) -> np.ndarray:
        """The groups holding a face of ``patch``, ascending."""
        g = self.group_of[np.asarray(patch, dtype=np.int64)]
        return np.unique(g[g >= 0])

    def vertices(self, groups) -> list[np.ndarray]:
        """Each group's piece: its vertices and their inward copies, ``(2 v, 3)``."""
        todo = [int(g) for g in groups if int(g) not in self._vertices]
        if todo:
            index = self.index
            vids = [np.unique(index.faces[self.groups[g][0]]) for g in todo]
            dirs = np.repeat(
                np.array([self.groups[g][1] for g in todo]), [len(v) for v in vids], axis=0
            )
            depth = _inward_depths(
                self.surface, index, np.concatenate(vids), dirs, self.thickness, self.tol
            )
            split = np.cumsum([len(v) for v in vids])[:-1]
            for g, v, d in zip(todo, vids, np.split(depth, split), strict=True):
                verts = index.vertices[v]
                self._vertices[g] = np.vstack([verts, verts + d[:, None] * self.groups[g][1]])
        return [self._vertices[int(g)] for g in groups]


_PIECES: OrderedDict = OrderedDict()  # content key -> _SurfacePieces, the latest few
# a Ray worker of a batch takes grasp tasks of whichever objects run, and with only two splits
# kept it may split an object again for each task (the 62k-face knight's refined surface took
# 25 s; the knight's row took 26.9 min of a 27 min batch, a re-split suspected, not traced)
_PIECES_KEPT = 6


def surface_pieces(surface, thickness, tol) -> _SurfacePieces:
    """The :class:`_SurfacePieces` of a surface, made once per process and object: keyed by the
    surface's content, so that a Ray worker, which receives a fresh copy of the surface with
    every task, splits it only once too."""
    digest = hashlib.sha1()
    for a in (surface.mesh.vertices, surface.mesh.faces, surface.normals, surface.valid):
        digest.update(np.ascontiguousarray(a).tobytes())
    key = (digest.hexdigest(), float(thickness), float(tol))
    if key in _PIECES:
        _PIECES.move_to_end(key)
    else:
        _PIECES[key] = _SurfacePieces(surface, thickness, tol)
        while len(_PIECES) > _PIECES_KEPT:
            _PIECES.popitem(last=False)
    return _PIECES[key]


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
    if surface.kind == "refined" and surface.source_faces is not None:
        # the same solid as its input mesh, whose faces hold the refined ones: collide with
        # those (splitting the box's refined surface, 56,458 faces, into pieces took 38 s;
        # 'icr validate' of four box grasps went from 70 s to 6.7 s with its 3,422 faces)
        faces = surface.source_faces[np.asarray(faces, dtype=np.int64)]
        surface = surface.root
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
    # how far a fingertip's centre may come relative to the object: the largest motion of a
    # held object, and the finger's travel to its target once the surface gives way (the
    # target's sink, with twice the free bodies' inverse weights: MuJoCo's are approximate)
    sink = preload * (
        1 / config.finger_kp
        + contact_compliance(
            2 * (1 / mass + 1 / config.finger_mass),
            config.contact_timeconst,
            config.contact_dampratio,
        )
    )
    reach = config.patch_radius(surface.torque_length) + sink
    pieces = surface_pieces(surface, thickness, _CONVEX_TOL * r)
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
        patch = pieces.patch(int(faces[i]), centres[i], reach[i])
        groups = pieces.covering(patch)
        for g, verts in zip(groups, pieces.vertices(groups), strict=True):
            name = f"patch{i}_{g}"
            # a piece under a thin fin is nearly flat (its copies stop inside the fin): MuJoCo
            # refuses its volume, and the object's inertia is explicit anyway
            spec.add_mesh(
                name=name,
                uservert=verts.ravel().tolist(),
                inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL,
            )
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
    try:
        model = spec.compile()
    except ValueError as exc:  # MuJoCo's compiler: one line, not a traceback
        raise SceneError(
            f"MuJoCo could not compile the scene of a grasp ({exc}); please report it with the "
            "mesh and the command"
        ) from exc
    ctrl = preload * (1 / config.finger_kp + finger_compliances(model, config, k))
    return Scene(
        spec=spec,
        model=model,
        preload=preload,
        balance_residual=residual,
        ctrl=ctrl,
        mass=mass,
        com=com,
    )
