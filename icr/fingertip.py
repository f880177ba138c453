"""The surface of fingertip centres: where a spherical fingertip's centre can be.

Geometry
--------
A sphere of radius ``r`` centred at ``x`` outside the object touches it at ``p(x)``, the point of
the object mesh closest to ``x``, when ``d(x) = |x - p(x)| = r``. It pushes along the inward normal
``n(x) = (p(x) - x) / r``, and since ``(p - c) x n = (x - c) x n`` its wrench is that of a point
contact at ``x`` with normal ``n(x)`` (DESIGN.md). The centres form the outer offset surface

    S_r = {x outside the object : d(x) = r}.

Where the sphere touches one feature of a polyhedral object, ``S_r`` is smooth: over a face it is
the face moved out by ``r`` (``n`` constant), around a convex edge a cylinder of radius ``r``,
around a convex vertex a sphere of radius ``r``; so ``n`` turns at the rate ``1 / r`` or not at
all. Where the sphere touches two places (a concavity) ``S_r`` has a crease and ``n`` jumps;
concavities narrower than the finger hold no point of ``S_r``.

Building
--------
1. *Field.* ``u = d`` where ``d <= r`` and the signed distance (negative inside, from ``inside``)
   elsewhere, so that ``u = r`` is the outer offset alone: the unsigned level ``r`` also has a
   component at depth ``r`` inside a thick object. Exact closest points (libigl's AABB tree) are
   computed in a narrow band only, on a hierarchy of grids that halves the step down to
   ``spacing``: a cell of step ``s`` can hold a point at distance ``r`` only if one of its corners
   has ``|u - r| <= sqrt(3) s / 2`` (``d`` is 1-Lipschitz), and only those cells are refined. At
   the finest step a new node is computed only if the Lipschitz bounds from its nearest exact
   nodes leave its side of ``r`` open, or it is a corner of a cell the level crosses (the only
   values marching cubes reads): on the mug, 31k nodes instead of 92k.
2. *Marching cubes* at level ``r`` (scikit-image, Lewiner), wound so that face normals point away
   from the object. Every outer component is kept (the inside of a mug wider than ``2 r``).
3. *Snapping.* A vertex ``y`` with closest object point ``p`` moves to
   ``x = p + r (y - p) / |y - p|``. If ``|y - p| >= r`` this is exact: the ball of radius
   ``|y - p|`` about ``y`` holds no object point, hence neither does the ball of radius ``r``
   about ``x`` inside it, and ``p`` stays closest. A nearer ``y`` may find another point
   closer after the move, and the step repeats until the distance is ``r`` to 1e-12 (one or
   two rounds; measured errors below 1e-14 r).
4. *Contacts.* Each vertex keeps its closest object point and face; each face records the object
   face closest to its centroid (one exact query per face). What a fingertip centred anywhere on
   a face touches is sampled more densely by :mod:`icr.fingertip_field`, which the analysis uses.

Default step
------------
The work grows with the number of faces, about ``2.7 A / h**2`` for a surface of area ``A`` and
step ``h``, and the face count and build time chose the step. Measured
(``scripts/benchmark_fingertip.py``, median of 3 builds, on two cores; the times were taken when
the build also computed per-face bounds, 1.5 more closest points per face and their arithmetic,
and bound the present ones from above)::

    mesh (faces)    r mm  step mm   faces  build s
    mug (16372)     8     2.00      40262  0.82
                    8     2.67      22516  0.50
                    8     4.00       9864  0.35
                    4     1.33      85154  1.54
                    4     2.00      37620  0.65
    drill (16380)   8     2.00      54236  0.94
                    8     2.67      30444  0.69
                    8     4.00      13596  0.34
                    4     1.33     105252  1.81
                    4     2.00      46420  0.97
    knight (4750)   8     2.00       7320  0.35
                    8     2.67       4192  0.17
                    4     1.00      20740  0.57
                    4     1.33      11548  0.39
    box (3422)      8     2.67      57764  1.00
                    8     4.00      25364  0.44
                    4     1.33     210472  5.05

A step of ``r / 3`` keeps the YCB scans at 8 mm near 0.5 to 0.7 s and 20k to 30k faces; ``r / 4``
takes twice the faces and time (the drill then takes 0.94 s, at the limit of the 1 s budget).
A small object gets the finer ``diagonal / 80`` (the knight at 8 mm: 1.04 mm after the face
budget, 27k faces instead of 4k at ``r / 3``), and a large one a coarser step to stay within
about :data:`MAX_FACES` faces (the box at 8 mm: 4 mm, flat sides exact either way), though never
coarser than ``r / 2``: the box at 4 mm then has 94k faces and takes 1.5 to 1.8 s, the drill at
4 mm 46k faces and 0.9 s. Defaults at 8 mm: the mug 2.53 mm, 25k faces, 0.6 to 0.8 s (the host
is shared; times vary by a third); the drill 2.72 mm, 29k faces, 0.6 to 0.8 s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import trimesh

from .errors import MeshError, ParameterError, check_range

SPACING_PER_RADIUS = 1 / 3
"""Default step as a fraction of the finger radius."""

SPACING_PER_DIAGONAL = 1 / 80
"""Default step as a fraction of the object's bounding-box diagonal (the smaller one is taken)."""

MAX_FACES = 30_000
"""Face budget of the default step: it is raised to keep about this many faces."""

MAX_SPACING_PER_RADIUS = 1 / 2
"""The face budget never raises the default step beyond this fraction of the radius."""

FACES_PER_AREA = 2.7
"""Marching-cubes triangles per squared step of surface (measured 2.0 on the box, 2.7 to 2.8 on
curved objects), to turn the face budget into a step."""

MAX_GRID_POINTS = 4_000_000
"""Largest grid (its full size, most of it never evaluated): the step is raised to keep within."""

_COARSEST_GRID_POINTS = 4_000  # the hierarchy's coarsest level is evaluated everywhere
_GRID_PHASE = 0.381966  # of a step: keeps flat axis-aligned offsets (the box's) off grid nodes
_OFF_LEVEL = 1e-5  # of a step: values nearer the level are moved to this distance from it
_SNAP_RTOL = 1e-12  # of r: a vertex this close to distance r is on S_r
_SNAP_ITERATIONS = 8
_DEGENERATE_AREA = 1e-12  # of spacing**2: faces below have no reliable normal
_TINY = 1e-300


@dataclass(frozen=True, eq=False)
class FingertipSurface:
    """A triangle mesh of the surface of centres of a spherical fingertip.

    Attributes
    ----------
    vertices : (v, 3) float, m
        Vertices, each exactly at distance ``finger_radius`` from the object, outside it.
    faces : (f, 3) int
        Triangles, wound so that trimesh's face normals point away from the object.
    finger_radius : float, m
        Radius ``r`` of the fingertip sphere.
    spacing : float, m
        Step of the distance grid the surface was extracted from.
    vertex_contacts : (v, 3) float, m
        Point of the object touched by the sphere centred at each vertex (its closest point).
    vertex_contact_faces : (v,) int
        Object face that point lies on.
    contact_faces : (f,) int
        Object face touched by the sphere centred at each face's centroid (its closest face).
    usable : (f,) bool
        Faces that have a normal: area above ``1e-12 spacing**2``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    finger_radius: float
    spacing: float
    vertex_contacts: np.ndarray
    vertex_contact_faces: np.ndarray
    contact_faces: np.ndarray
    usable: np.ndarray

    @property
    def n_faces(self) -> int:
        """Number of faces, degenerate ones included."""
        return len(self.faces)

    @cached_property
    def inward_normals(self) -> np.ndarray:
        """Unit inward normals of the faces (towards the object), ``(f, 3) float``; zero for
        degenerate faces."""
        normal, _ = _unit_face_normals(self.vertices, self.faces)
        return -normal

    def contact_patch(self, face_ids) -> np.ndarray:
        """Object faces touched from the centroids of the given fingertip faces.

        Parameters
        ----------
        face_ids : (k,) int
            Faces of this surface.

        Returns
        -------
        patch : (m,) int
            Sorted unique ``contact_faces`` of those faces: the centroids' contacts only. The
            object faces touched from anywhere on a face, which the analysis uses, are sampled
            by :func:`icr.fingertip_field.contact_sets`.

        Raises
        ------
        ParameterError
            A face index is not an integer in ``[0, n_faces)``.
        """
        ids = np.asarray(face_ids)
        if ids.size == 0:
            return np.empty(0, dtype=np.int64)
        if not np.issubdtype(ids.dtype, np.integer) or ids.min() < 0 or ids.max() >= self.n_faces:
            raise ParameterError(
                f"face_ids must be integers in [0, {self.n_faces}); got {ids.dtype} values "
                f"from {ids.min()} to {ids.max()}"
            )
        return np.unique(self.contact_faces[ids.reshape(-1)])

    def to_trimesh(self) -> trimesh.Trimesh:
        """The surface as a ``trimesh.Trimesh`` (vertices and faces as they are, no processing)."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False)


MAX_RADIUS_FRACTION = 0.25
"""The largest fingertip radius accepted, as a fraction of the object's bounding-box diagonal:
150 mm fingertips on the 315 mm box (or 30 mm ones on the 73 mm knight) left regions of no
tolerance whose aim points' fingertips overlapped."""


def check_finger_radius(finger_radius, diagonal: float) -> float:
    """``finger_radius`` as a float, or :class:`ParameterError`: not a positive number, or
    above :data:`MAX_RADIUS_FRACTION` of the object's ``diagonal``."""
    r = float(check_range("finger_radius", finger_radius, low=0.0, low_open=True))
    if r > MAX_RADIUS_FRACTION * diagonal:
        raise ParameterError(
            f"finger_radius {r!r} m is too large for this object (its diagonal is "
            f"{diagonal * 1e3:.4g} mm): at most a quarter of it, "
            f"{MAX_RADIUS_FRACTION * diagonal * 1e3:.4g} mm, is accepted; give a smaller radius"
        )
    return r


def fingertip_surface(
    mesh: trimesh.Trimesh,
    finger_radius: float,
    *,
    spacing: float | None = None,
    inside: Callable[[np.ndarray], np.ndarray] | None = None,
) -> FingertipSurface:
    """The outer offset of a mesh by a fingertip's radius, meshed and snapped.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object, in metres.
    finger_radius : float, m
        Radius ``r`` of the spherical fingertip, in ``(0, diagonal / 4]`` with ``diagonal`` that
        of the mesh's bounding box.
    spacing : float or None, m
        Step of the distance grid. ``None``: ``min(r / 3, diagonal / 80)``, raised to keep about
        :data:`MAX_FACES` faces (but not beyond ``r / 2``) and the grid within
        :data:`MAX_GRID_POINTS` (see the module docstring for the measurements).
    inside : callable or None
        ``inside(points)`` takes ``(k, 3)`` points and returns ``(k,)`` bools, True inside the
        object; it is asked only about points farther than ``r`` from the surface. ``None``: the
        generalised winding number exceeds one half (``igl.fast_winding_number``), exact for a
        watertight mesh and an estimate otherwise.

    Returns
    -------
    FingertipSurface

    Raises
    ------
    MeshError
        The mesh has no triangles or non-finite coordinates.
    ParameterError
        ``finger_radius`` is not in ``(0, diagonal / 4]``; ``spacing`` is not positive, is so
        fine that the grid would exceed :data:`MAX_GRID_POINTS`, or so coarse that the grid
        holds no surface; ``inside`` is not callable.

    See Also
    --------
    FingertipSurface.contact_patch : the object faces touched from the centroids of some faces.
    icr.fingertip_field.contact_sets : the object faces touched from anywhere on each face.
    """
    import igl
    from skimage.measure import marching_cubes

    vertices, faces = _checked_mesh(mesh)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    diagonal = float(np.linalg.norm(hi - lo))
    r = check_finger_radius(finger_radius, diagonal)
    if spacing is not None:
        spacing = float(check_range("spacing", spacing, low=0.0, high=diagonal, low_open=True))
        finest = _grid_step(0.0, hi - lo, r, finest=True)
        if spacing < finest:
            raise ParameterError(
                f"spacing must be at least {finest:.3g} m for this mesh and finger_radius "
                f"(a grid of at most {MAX_GRID_POINTS} points); got {spacing!r}"
            )
    if inside is not None and not callable(inside):
        raise ParameterError(f"inside must be a callable or None; got {type(inside).__name__}")

    tree = igl.AABB()
    tree.init(vertices, faces)

    def closest(points):
        sq, face, point = tree.squared_distance(vertices, faces, points)
        return np.sqrt(sq), face, point

    if inside is None:

        def inside(points):
            return igl.fast_winding_number(vertices, faces, points) > 0.5

    h = _grid_step(float(mesh.area), hi - lo, r) if spacing is None else spacing
    origin, shape, levels = _grid(lo, hi, r, h)
    field = _offset_field(origin, shape, levels, h, r, closest, inside)

    volume = ((field - r) / h).astype(np.float32)
    # a node on the level makes degenerate triangles; move it off without changing its side
    volume[(volume > 0) & (volume < _OFF_LEVEL)] = _OFF_LEVEL
    volume[(volume <= 0) & (volume > -_OFF_LEVEL)] = -_OFF_LEVEL
    if not (volume.min() < 0 < volume.max()):
        raise ParameterError(
            f"spacing {h!r} m is too coarse for finger_radius {r!r} m: the grid holds no surface"
        )
    verts, tris, _, _ = marching_cubes(volume, 0.0, gradient_direction="descent")
    verts = origin + verts.astype(float) * h
    tris = tris.astype(np.int64)

    verts, vertex_contacts, vertex_contact_faces = _snap(verts, r, closest)
    _, contact_faces, _ = closest(verts[tris].mean(axis=1))
    _, area = _unit_face_normals(verts, tris)
    return FingertipSurface(
        vertices=verts,
        faces=tris,
        finger_radius=r,
        spacing=float(h),
        vertex_contacts=vertex_contacts,
        vertex_contact_faces=vertex_contact_faces,
        contact_faces=np.asarray(contact_faces, dtype=np.int64),
        usable=area > _DEGENERATE_AREA * h * h,
    )


def _checked_mesh(mesh):
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshError(f"mesh must be a trimesh.Trimesh; got {type(mesh).__name__}")
    vertices = np.ascontiguousarray(mesh.vertices, dtype=float)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0:
        raise MeshError("mesh has no triangles")
    if not np.isfinite(vertices).all():
        raise MeshError("mesh has non-finite vertex coordinates")
    return vertices, faces


def _grid_step(mesh_area, extents, r, *, finest=False):
    """Default step (module docstring): ``min(r / 3, diagonal / 80)``, raised to keep about
    :data:`MAX_FACES` faces but not beyond ``r / 2``; then, as with ``finest`` alone, raised
    until the padded grid has at most :data:`MAX_GRID_POINTS` points."""
    if finest:
        h = float(np.linalg.norm(extents)) * 1e-4
    else:
        h = min(r * SPACING_PER_RADIUS, float(np.linalg.norm(extents)) * SPACING_PER_DIAGONAL)
        # Steiner's formula for the offset of the bounding box: exact for a box, above the
        # measured areas of the knight (+12 %), the mug (+21 %) and the drill (+4 %)
        area = mesh_area + 2 * np.pi * r * float(np.sum(extents)) + 4 * np.pi * r * r
        h = max(h, min(np.sqrt(FACES_PER_AREA * area / MAX_FACES), r * MAX_SPACING_PER_RADIUS))
    for _ in range(100):
        n_points = np.prod(np.ceil((extents + 2 * (r + 3 * h)) / h) + 2)
        if n_points <= MAX_GRID_POINTS:
            break
        h *= 1.001 * (n_points / MAX_GRID_POINTS) ** (1 / 3)
    return h


def _grid(lo, hi, r, h):
    """Origin, shape and hierarchy depth of the grid: ``shape - 1`` is a multiple of ``2**levels``
    and the coarsest level (step ``2**levels * h``) has few points."""
    pad = r + 2 * h
    points = np.ceil((hi - lo + 2 * pad) / h + 1).astype(int)  # per axis, before rounding
    levels = 0
    while np.prod(np.ceil(points / 2**levels) + 1) > _COARSEST_GRID_POINTS:
        levels += 1
    coarse_cells = np.ceil(points / 2**levels).astype(int)
    shape = coarse_cells * 2**levels + 1
    origin = lo - pad - _GRID_PHASE * h
    return origin, shape, levels


def _offset_field(origin, shape, levels, h, r, closest, inside):
    """Distance field ``u`` on the grid, exact wherever marching cubes reads it.

    ``u`` is the unsigned distance where it is at most ``r`` and the signed distance (negative
    inside) elsewhere, so that ``u = r`` is exactly the outer offset: the sign is needed only
    beyond ``r``. A cell of step ``s`` can hold a point at distance ``r`` only if one of its
    corners has ``|u - r| <= sqrt(3) s / 2`` (distance is 1-Lipschitz and every point of the
    cell is that close to a corner); only such cells are refined, the others are interpolated,
    which keeps the sign of ``u - r`` they have throughout. At the finest level a new node at
    ``h sqrt(m)`` from its ``2**m`` nearest exact nodes has ``u`` within that of each of them;
    when that settles the side of ``r`` it is on, its distance is computed only if it is a
    corner of a cell that the level crosses (the only cells whose values marching cubes uses).
    """
    coarse_shape = (shape - 1) // 2**levels + 1
    step = h * 2**levels
    idx = np.indices(coarse_shape).reshape(3, -1).T
    field = _exact(origin + idx * step, r, closest, inside).reshape(coarse_shape)
    for level in reversed(range(levels)):
        flagged = _crossing_cells(field, r, step)
        parent = field
        field = _refine(parent)
        step /= 2
        need = _cell_nodes(flagged)
        need[::2, ::2, ::2] = False  # already exact
        if level > 0 or np.sqrt(3) * step >= r:
            field[need] = _exact(origin + np.argwhere(need) * step, r, closest, inside)
            continue
        odd = sum(np.indices(field.shape, sparse=True)[axis] % 2 for axis in range(3))
        reach = step * np.sqrt(odd)
        low = _refine(parent, np.maximum) - reach
        high = _refine(parent, np.minimum) + reach
        unsure = need & (low <= r) & (high >= r)
        field[unsure] = _exact(origin + np.argwhere(unsure) * step, r, closest, inside)
        settled = need & ~unsure
        field[settled] = np.where(low[settled] > r, low[settled], high[settled])
        late = settled & _cell_nodes_fine(_mixed_cells(field > r))
        field[late] = _exact(origin + np.argwhere(late) * step, r, closest, inside)
    return field


def _exact(points, r, closest, inside):
    """``u`` at points: the distance, negated beyond ``r`` inside the object."""
    d, _, _ = closest(points)
    far = d > r
    if far.any():
        d[np.flatnonzero(far)[np.asarray(inside(points[far]), dtype=bool)]] *= -1
    return d


def _crossing_cells(field, r, step):
    g = np.abs(field - r)
    corner_min = g[:-1, :-1, :-1].copy()
    for a, b, c in np.ndindex(2, 2, 2):
        np.minimum(
            corner_min,
            g[a : a + g.shape[0] - 1, b : b + g.shape[1] - 1, c : c + g.shape[2] - 1],
            out=corner_min,
        )
    return corner_min <= 0.5 * np.sqrt(3) * step * (1 + 1e-6)


def _refine(a, combine=None):
    """Refinement by two of a grid of values: new nodes take the mean of their neighbours along
    each axis in turn (trilinear interpolation), or ``combine`` of them."""
    for axis in range(3):
        a = np.moveaxis(a, axis, 0)
        out = np.empty((2 * len(a) - 1, *a.shape[1:]))
        out[::2] = a
        out[1::2] = 0.5 * (a[:-1] + a[1:]) if combine is None else combine(a[:-1], a[1:])
        a = np.moveaxis(out, 0, axis)
    return a


def _mixed_cells(above):
    """Cells whose eight corners are not all on the same side, ``(n - 1,) * 3 bool``."""
    s = above.shape
    some = np.zeros((s[0] - 1, s[1] - 1, s[2] - 1), dtype=bool)
    every = np.ones_like(some)
    for a, b, c in np.ndindex(2, 2, 2):
        corner = above[a : a + s[0] - 1, b : b + s[1] - 1, c : c + s[2] - 1]
        some |= corner
        every &= corner
    return some & ~every


def _cell_nodes_fine(cells):
    """Corners of the cells marked True, on the same grid."""
    m = cells.shape
    nodes = np.zeros((m[0] + 1, m[1] + 1, m[2] + 1), dtype=bool)
    for a, b, c in np.ndindex(2, 2, 2):
        nodes[a : a + m[0], b : b + m[1], c : c + m[2]] |= cells
    return nodes


def _cell_nodes(cells):
    """Nodes of the twice-finer grid that lie in the closed cells marked True."""
    m = cells.shape
    nodes = np.zeros(tuple(2 * s + 1 for s in m), dtype=bool)
    for a, b, c in np.ndindex(3, 3, 3):
        nodes[a : a + 2 * m[0] : 2, b : b + 2 * m[1] : 2, c : c + 2 * m[2] : 2] |= cells
    return nodes


def _snap(points, r, closest):
    """Move points along their closest-point direction to distance exactly ``r``.

    From ``y`` with closest object point ``p``, ``x = p + r (y - p) / |y - p|``. When
    ``|y - p| >= r`` the ball of radius ``|y - p|`` about ``y`` holds no object point, so neither
    does the ball of radius ``r`` about ``x`` (inside it): ``p`` stays closest and the distance
    is ``r``. When ``y`` is nearer, another object point may come closer, and the step repeats.
    """
    x = points.copy()
    contacts = np.empty_like(x)
    contact_faces = np.empty(len(x), dtype=np.int64)
    todo = np.arange(len(x))
    for _ in range(_SNAP_ITERATIONS):
        d, f, p = closest(x[todo])
        done = d >= r * (1 - _SNAP_RTOL)
        contacts[todo], contact_faces[todo] = p, f
        x[todo] = p + r * (x[todo] - p) / np.maximum(d, _TINY)[:, None]
        todo = todo[~done]
        if len(todo) == 0:
            break
    return x, contacts, contact_faces


def _unit_face_normals(vertices, faces):
    cross = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    norm = np.linalg.norm(cross, axis=1)
    ok = norm > 0
    normal = np.zeros_like(cross)
    normal[ok] = cross[ok] / norm[ok, None]
    return normal, norm / 2
