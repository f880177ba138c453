"""The contact surface: a triangle mesh turned into contact candidates and their wrenches.

Follows the object model of DESIGN.md: candidates are face centroids with inward unit normals,
face indices are those of ``trimesh.load(path, force="mesh")`` in load order, torques are taken
about the centre of mass (the surface centroid for a mesh that is not watertight) and divided by
the torque length.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import trimesh

from .errors import MeshError, MeshWarning, ParameterError, UnsuitableObjectError, check_range
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .wrench import contact_wrenches


@dataclass(frozen=True, eq=False)
class ContactSurface:
    """Contact candidates of a mesh, with their wrenches and neighbourhoods.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The mesh, faces in load order (inward normals are the negated ``mesh.face_normals``).
    path : str or None
        The file it was loaded from.
    sha256 : str or None
        Hash of that file's bytes.
    points : (n, 3) float, metres
        Face centroids.
    normals : (n, 3) float
        Unit inward face normals (zero for degenerate faces).
    valid : (n,) bool
        Faces that may be contacts (not degenerate).
    reference_point : (3,) float, metres
        Centre of mass (watertight) or area-weighted surface centroid.
    torque_length : float, metres
        Torque scale lambda.
    wrenches : (n, 6) float
        Scaled primitive wrench of each face centroid.
    adjacency : (m, 2) int
        Pairs of faces sharing an edge.
    watertight : bool
        Whether inside, outside and the centre of mass are exact.
    warnings : tuple of str
        What was estimated or repaired while loading.
    kind : {"mesh", "refined", "fingertip"}
        What the faces are: the input mesh's, a subdivision of them (:meth:`refined`), or the
        surface of fingertip centres (:meth:`with_fingertips`).
    finger_radius : float, metres
        Radius of the spherical fingertips the surface is for; 0 for point contacts.
    source_faces : (n,) int or None
        Input-mesh face of each face: the face it subdivides (``"refined"``) or the object face
        the fingertip touches from its centroid (``"fingertip"``). None for ``"mesh"``.
    base : ContactSurface or None
        The input mesh's surface, when ``mesh`` is another surface; None: ``mesh`` is it.
    touched : (n, k) int or None
        Fingertip surfaces: the object faces a fingertip centred on each face touches (around
        the features it touches, padded with -1; :mod:`icr.fingertip_field`); the contact
        wrenches lie in the hull of those faces' corner wrenches. Sampled on the whole face.
        None: the face's own corners.
    seedable : (n,) bool or None
        Faces Algorithm 1 and 2 may choose (regions may still grow over the others); None:
        every valid face. On a fingertip surface, those whose contacts' wrenches stay within
        :data:`MAX_CONTACT_SPREAD` of the centroid's.
    fingertip : icr.fingertip.FingertipSurface or None
        The fingertip-centre geometry behind a ``"fingertip"`` surface (vertices' contacts).
    contact_generators : icr.generator_table.GeneratorTable or None
        Fingertip surfaces: wrenches spanning every contact wrench of a fingertip centred
        anywhere on each face, from the features it touches
        (:func:`icr.fingertip_field.feature_generator_table`): each vertex or edge contact with the
        directions it really takes, not the normals of every face around it. None: the corner
        wrenches of the ``touched`` faces.
    core_generators : icr.generator_table.GeneratorTable or None
        Fingertip surfaces as built: the same for a fingertip centred on each face's central
        sixteenth (:data:`SEED_SHRINK`), where a grasp's finger sits once the regions are
        certified; Algorithms 1 and 2 and the tolerance search compare grasps with these
        (:meth:`estimate_generators`), the guarantee never. Faces split by :meth:`subdivided`
        carry their whole sets here too. None: the whole faces'.
    sole_features : (n, 3) int or None
        Fingertip surfaces: the one object feature (``(kind, a, b)``, as in
        :func:`icr.fingertip_field.features_of`) that every sample of each face touched, a row
        of -1 where they touched several (or none); the pieces :meth:`subdivided` splits from
        such a face take it over (:func:`icr.fingertip_field.inherited_sets`). None: every
        piece is sampled again.
    units : str
        The unit of the file's coordinates (``mesh`` is in metres): ``"m"``, ``"cm"``, ...
    body : str or None
        ``"largest"`` when the file held several disjoint bodies and the largest was kept.
    """

    mesh: trimesh.Trimesh
    path: str | None
    sha256: str | None
    points: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    reference_point: np.ndarray
    torque_length: float
    wrenches: np.ndarray
    adjacency: np.ndarray
    watertight: bool
    warnings: tuple[str, ...] = field(default=())
    kind: str = "mesh"
    finger_radius: float = 0.0
    source_faces: np.ndarray | None = None
    base: ContactSurface | None = None
    touched: np.ndarray | None = None
    seedable: np.ndarray | None = None
    fingertip: object | None = None
    contact_generators: np.ndarray | None = None
    core_generators: np.ndarray | None = None
    sole_features: np.ndarray | None = None
    units: str = "m"
    body: str | None = None

    @property
    def root(self) -> ContactSurface:
        """The surface of the mesh as loaded (the root of the chain of surfaces built on it)."""
        root = self
        while root.base is not None:
            root = root.base
        return root

    @property
    def input_mesh(self) -> trimesh.Trimesh:
        """The mesh as loaded."""
        return self.root.mesh

    @property
    def physical(self) -> ContactSurface:
        """The surface the fingers touch in physics: the object's own for a fingertip surface,
        this one otherwise (a refined mesh is the same solid)."""
        return self.base if self.kind == "fingertip" else self

    @property
    def n_generators(self) -> int:
        """Wrenches spanning each face's wrench set (:meth:`generators`)."""
        if self.contact_generators is not None:
            return self.contact_generators.width
        return 3 if self.touched is None else 3 * self.touched.shape[1]

    def generators(self, faces) -> np.ndarray:
        """Wrenches whose convex hull holds every contact wrench of each face,
        ``(k, g, 6) float`` (``g`` at most :attr:`n_generators`): the face's three corner
        wrenches, or on a fingertip surface its feature generators (each face's list padded
        by repeating one of its own, which spans the same hull).

        A zone test passed by a face's generators holds for every contact of that face.
        """
        faces = np.asarray(faces, dtype=np.int64)
        if self.contact_generators is not None:
            return self.contact_generators.padded(faces)
        if self.touched is None:
            return self.vertex_wrenches[faces]
        t = self.touched[faces]
        t = np.where(t < 0, t[:, :1], t)  # pad with the first face: the same hull
        return self.base.vertex_wrenches[t].reshape(len(faces), -1, 6)

    def generator_rows(self, faces, *, estimate: bool = False):
        """The generators of :meth:`generators` (``estimate``: of :meth:`estimate_generators`)
        without the padding, face after face, and the row where each face's begin:
        ``(rows (m, 6), begin (k,) int)``. On a fingertip surface a face has 3 to 38 of them
        (18 on average on the YCB mug): padding every face to the widest doubles the rows."""
        faces = np.asarray(faces, dtype=np.int64)
        table = self.core_generators if estimate else self.contact_generators
        if estimate and table is None:
            table = self.contact_generators
        if table is not None:
            return table.gathered(faces)
        gens = self.estimate_generators(faces) if estimate else self.generators(faces)
        return gens.reshape(-1, 6), np.arange(len(faces), dtype=np.int64) * gens.shape[1]

    def estimate_generators(self, faces) -> np.ndarray:
        """:meth:`generators` as the searches use them: on a fingertip surface as built, those
        of each face's core (:attr:`core_generators`), where the grasp's finger will sit; the
        guarantee uses :meth:`generators`."""
        if self.core_generators is None:
            return self.generators(faces)
        return self.core_generators.padded(np.asarray(faces, dtype=np.int64))

    def generator_affine(self, faces) -> np.ndarray:
        """``[w; 1]`` of the estimate generators of ``faces`` (:meth:`estimate_generators`) as
        columns, face after face, ``(7, k g) float``: Algorithm 2's face objective."""
        g = self.estimate_generators(faces).reshape(-1, 6)
        return np.vstack([g.T, np.ones(len(g))])

    def contact_normals(self, faces) -> list[np.ndarray]:
        """The contact normals each face's analysis allowed, for comparing physics' contact
        normals with it: those of its generators on a fingertip surface built here (every
        contact normal of the face lies in their cone), the normals of the object faces it
        touches on one read from a result's files, its own normal on a flat surface."""
        faces = np.asarray(faces, dtype=np.int64)
        if self.contact_generators is not None:  # the normals the zone test used
            return [np.unique(self.contact_generators.face(f)[:, :3], axis=0) for f in faces]
        if self.touched is None:
            return [self.normals[f][None] for f in faces]
        return [self.base.normals[t[t >= 0]] for t in self.touched[faces]]

    @property
    def n_faces(self) -> int:
        """Number of faces of the mesh, degenerate ones included."""
        return len(self.points)

    @cached_property
    def candidates(self) -> np.ndarray:
        """Indices of the faces Algorithms 1 and 2 may choose, ``(c,) int``."""
        if self.seedable is None:
            return np.flatnonzero(self.valid)
        return np.flatnonzero(self.valid & self.seedable)

    @cached_property
    def candidate_affine(self) -> np.ndarray:
        """``[w; 1]`` of every candidate as columns, ``(7, c) float``, C-contiguous.

        Stored transposed on purpose: ``B @ candidate_affine`` (7x7 by 7xc) runs an order of
        magnitude faster in BLAS than the row layout's ``A @ B.T``, and Algorithms 1 and 2 do it
        at every iteration.
        """
        w = self.wrenches[self.candidates]
        return np.ascontiguousarray(np.vstack([w.T, np.ones(len(w))]))

    @cached_property
    def vertex_wrenches(self) -> np.ndarray:
        """Wrench of each face's three vertices with the face's normal, ``(n, 3, 6) float``.

        Every point of a face is a convex combination of its vertices with the same normal, and
        the torque is linear in the point, so its wrench is the same combination of these three.
        """
        corners = self.mesh.vertices[self.mesh.faces]
        return contact_wrenches(
            corners, self.normals[:, None, :], self.reference_point, self.torque_length
        )

    @cached_property
    def vertex_affine(self) -> np.ndarray:
        """``[w; 1]`` of every face's three vertex wrenches as columns ``3f, 3f+1, 3f+2``,
        ``(7, 3n) float``, C-contiguous (see :attr:`candidate_affine` for the layout)."""
        vw = self.vertex_wrenches.reshape(-1, 6)
        return np.ascontiguousarray(np.vstack([vw.T, np.ones(len(vw))]))

    @cached_property
    def wrench_jacobians(self) -> np.ndarray:
        """How each face's contact wrench changes as the contact slides across the surface,
        ``(n, 6, 2) float``: ``w(x + u_1 e_1 + u_2 e_2) ~ w(x) + J u`` about the face's
        centroid ``x``, in an orthonormal basis ``(e_1, e_2)`` of its plane (per metre).

        Sliding on a flat patch only moves the torque: ``dw = (0, dx x n / lambda)``, exactly.
        Where the contact normal turns (across the edges of a scan's facets, or on the curved
        surface of fingertip centres, a cylinder of radius ``r`` around an object edge) the
        force part changes too; that part is fitted by least squares to the differences of the
        centroid wrenches of the face's edge neighbours, with a small ridge so that a face with
        fewer than two neighbours keeps the flat model. A first-order guide for the tolerance
        search (:func:`icr.widening.linear_tolerance`); no guarantee rests on it.
        """
        n = self.n_faces
        normal = self.wrenches[:, :3]  # the contact normal at the centroid (any kind)
        plane = np.asarray(self.mesh.face_normals, dtype=float)
        helper = np.eye(3)[np.argmin(np.abs(plane), axis=1)]
        e1 = np.cross(plane, helper)
        e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
        e2 = np.cross(plane, e1)
        basis = np.stack([e1, e2], axis=2)  # (n, 3, 2)
        lam = self.torque_length
        flat = np.zeros((n, 6, 2))
        flat[:, 3:, :] = (
            -np.cross(normal[:, None, :], basis.transpose(0, 2, 1)).transpose(0, 2, 1) / lam
        )  # dx x n = -(n x dx)
        a = self.adjacency
        if len(a) == 0:
            return flat
        # both directions of every adjacency: face f sees neighbour g
        f = np.concatenate([a[:, 0], a[:, 1]])
        g = np.concatenate([a[:, 1], a[:, 0]])
        ok = self.valid[f] & self.valid[g]
        f, g = f[ok], g[ok]
        u = np.einsum("kd,kdm->km", self.points[g] - self.points[f], basis[f])  # (k, 2)
        dw = self.wrenches[g] - self.wrenches[f] - np.einsum("kdm,km->kd", flat[f], u)
        # per face: minimise sum |R u_k - dw_k|^2 + ridge |R|^2 over R (6 x 2)
        uu = np.zeros((n, 2, 2))
        np.add.at(uu, f, u[:, :, None] * u[:, None, :])
        wu = np.zeros((n, 6, 2))
        np.add.at(wu, f, dw[:, :, None] * u[:, None, :])
        scale = np.zeros(n)
        np.add.at(scale, f, np.einsum("km,km->k", u, u))
        ridge = 1e-3 * scale / np.maximum(np.bincount(f, minlength=n), 1) + 1e-300
        uu += ridge[:, None, None] * np.eye(2)
        return flat + wu @ np.linalg.inv(uu)

    @cached_property
    def neighbours(self):
        """Face adjacency as a symmetric ``scipy.sparse.csr_matrix`` of shape (n, n)."""
        from scipy.sparse import coo_matrix

        a = self.adjacency
        n = self.n_faces
        rows = np.concatenate([a[:, 0], a[:, 1]])
        cols = np.concatenate([a[:, 1], a[:, 0]])
        return coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n)).tocsr()

    @cached_property
    def neighbour_table(self) -> np.ndarray:
        """The edge neighbours of each face padded with -1, ``(n, w) int``, ``w`` the most
        neighbours of one face (3 on a manifold mesh): for ring-by-ring growth without a sparse
        row lookup per ring."""
        g = self.neighbours
        degree = np.diff(g.indptr)
        width = int(degree.max()) if len(degree) else 0
        table = np.full((self.n_faces, max(width, 1)), -1, dtype=np.int64)
        rows = np.repeat(np.arange(self.n_faces), degree)
        cols = np.arange(len(g.indices)) - np.repeat(g.indptr[:-1], degree)
        table[rows, cols] = g.indices
        return table

    @cached_property
    def symmetry(self):
        """How far the object is from rotational symmetry, :class:`icr.symmetry.SymmetryReport`."""
        from .symmetry import assess_symmetry

        return assess_symmetry(self)

    def restricted(self, allowed) -> ContactSurface:
        """The same surface with contacts allowed only on the faces where ``allowed`` is True.

        Parameters
        ----------
        allowed : (n,) bool
            E.g. the faces a fingertip of some radius can reach (``sim`` computes it with coal).

        Raises
        ------
        ParameterError
            ``allowed`` is not an (n,) boolean array.
        """
        mask = np.asarray(allowed)
        if mask.shape != (self.n_faces,) or mask.dtype != bool:
            raise ParameterError(
                f"allowed must be a boolean array of shape ({self.n_faces},); "
                f"got {mask.dtype} {mask.shape}"
            )
        return replace(self, valid=self.valid & mask)

    def wrenches_at(self, points, faces) -> np.ndarray:
        """Wrenches of arbitrary points on given faces (the face's normal), ``(k, 6) float``."""
        faces = np.asarray(faces, dtype=int)
        return contact_wrenches(
            points, self.normals[faces], self.reference_point, self.torque_length
        )

    def refined(self, max_edge: float):
        """The same object with every face subdivided until no edge is longer than ``max_edge``.

        A subdivided face keeps its plane and normal, so the contact wrenches of every point are
        unchanged; only the pieces that regions are made of get smaller (``coverage="face"``
        then never refuses a mesh because its faces are large). ``source_faces`` records the
        input face of each new face.

        Raises
        ------
        ParameterError
            ``max_edge`` not positive, or the surface is not the input mesh.
        """
        from trimesh.remesh import subdivide_to_size

        check_range("max_edge", max_edge, low=0, low_open=True)
        if self.kind != "mesh":
            raise ParameterError(f"only an input mesh can be refined; this surface is {self.kind}")
        verts, faces, index = subdivide_to_size(
            self.mesh.vertices, self.mesh.faces, float(max_edge), max_iter=16, return_index=True
        )
        mesh = trimesh.Trimesh(verts, faces, process=False)
        mesh.merge_vertices()  # neighbours across the old edges share vertices again
        return _analysed(
            self,
            mesh,
            normals=self.normals[index],
            valid=self.valid[index],
            kind="refined",
            source_faces=np.asarray(index, dtype=np.int64),
            base=self,
        )

    def with_fingertips(self, finger_radius: float, *, spacing: float | None = None):
        """The surface of fingertip centres for spheres of ``finger_radius`` on this object.

        A sphere of radius ``r`` touching the object at ``p`` with inward normal ``n`` has its
        centre at ``x = p - r n`` and the torque of its force is ``(p - c) x n = (x - c) x n``:
        a point contact at ``x`` on the surface of centres :math:`S_r` is the sphere's contact
        exactly (:mod:`icr.fingertip` builds it). Reference point and torque length stay the
        object's.

        The analysed faces are flat while :math:`S_r` is curved (around an edge of the object it
        is a cylinder of radius ``r``), so a face's normal is not the contact normal: each face
        instead carries the object faces a fingertip centred on it touches (``touched``), and
        its contact wrenches lie in the hull of their corner wrenches
        (:mod:`icr.fingertip_field`); Algorithm 3's face test uses those (:meth:`generators`).
        The centroid wrench (Algorithms 1 and 2) is the exact one of the centroid's contact.

        Raises
        ------
        ParameterError
            ``finger_radius`` out of range, or the surface is not the input mesh.
        """
        from concurrent.futures import ThreadPoolExecutor

        from .fingertip import fingertip_surface
        from .fingertip_field import contact_sets, sole_features

        if self.kind not in ("mesh", "refined"):
            raise ParameterError(f"fingertips need the object's mesh; this surface is {self.kind}")
        tips = fingertip_surface(self.mesh, finger_radius, spacing=spacing)
        # what a fingertip centred on the central sixteenth of each face touches: the face
        # that the grasp's finger keeps once regions are certified on faces split twice
        tri = np.asarray(tips.vertices)[np.asarray(tips.faces)]
        centre = tri.mean(axis=1, keepdims=True)
        core = (centre + (tri - centre) * SEED_SHRINK).reshape(-1, 3)
        # in a second thread: the two sets are independent, and numpy and libigl release the
        # interpreter for their large operations
        with ThreadPoolExecutor(1) as pool:
            core_sets = pool.submit(
                contact_sets,
                self.mesh,
                core,
                np.arange(len(core)).reshape(-1, 3),
                coplanar=False,
                reference_point=self.reference_point,
                torque_length=self.torque_length,
            )
            # and on the whole face, for the guarantee: regions grow over faces that
            # certification never splits (fitted zones reach past the split band), and a face
            # admitted by its core's sets alone was no guarantee for the rest of it (on spot,
            # 8 mm fingertips, fingertips centred on 3 of 14,200 region faces touched with
            # wrenches reaching only 0.031 Q_r, and MuJoCo's contact normals left the analysed
            # cones by up to 6.7 degrees)
            whole = contact_sets(
                self.mesh,
                tips.vertices,
                tips.faces,
                vertex_contacts=np.asarray(tips.vertex_contacts, dtype=float),
                vertex_contact_faces=np.asarray(tips.vertex_contact_faces, dtype=np.int64),
                reference_point=self.reference_point,
                torque_length=self.torque_length,
            )
            sets = core_sets.result()
        mesh = tips.to_trimesh()
        normals = -np.asarray(mesh.face_normals, dtype=float)
        area = mesh.area_faces
        valid = (area > 1e-12 * float(tips.spacing) ** 2) & (sets.sizes > 0)
        wrenches = contact_wrenches(
            sets.centroid_contacts, sets.centroid_normals, self.reference_point, self.torque_length
        )
        surface = _analysed(
            self,
            mesh,
            normals=normals,
            valid=valid,
            kind="fingertip",
            source_faces=np.asarray(tips.contact_faces, dtype=np.int64),
            finger_radius=float(tips.finger_radius),
            base=self,
            fingertip=tips,
            touched=whole.touched,
            contact_generators=whole.table,
            core_generators=sets.table,
            sole_features=sole_features(whole.features),
            wrenches=wrenches,
        )
        # faces whose contact wrenches spread far from their centroid's can carry no guarantee:
        # keep Algorithms 1 and 2 off them (the optimum sits where the normal turns fastest)
        every = np.arange(surface.n_faces)
        spread = np.linalg.norm(surface.estimate_generators(every) - wrenches[:, None], axis=2).max(
            axis=1
        )
        return replace(surface, seedable=spread <= MAX_CONTACT_SPREAD)

    def subdivided(self, faces, levels: int = 2, *, keep=None):
        """This surface with the given faces split into four, ``levels`` times over, without
        T-junctions (:func:`icr.refinement.split_conforming`).

        Every child is coplanar with its face and inherits its normal, so the wrenches of every
        point are unchanged (on a fingertip surface the object faces each new face touches are
        sampled again, on the whole new face, or taken over from a face whose samples all
        touched one feature: :attr:`sole_features`), and the medial split keeps each face's
        centroid as the centroid of its central child. The split faces' children are split again at
        each level; a neighbour left with one split edge is bisected (green), with two or three
        it is split too, so faces share whole edges everywhere and regions grow from split to
        unsplit faces. Regions use it to follow the zones' boundaries inside faces.

        Parameters
        ----------
        faces : (k,) int
        levels : int in [0, 6]
        keep : (m,) int, optional
            Faces whose centroid must stay a face's centroid (a grasp's): split into four
            rather than bisected.

        Returns
        -------
        surface : ContactSurface
        parent : (m,) int
            The face of this surface each new face lies in.
        central : (n,) int
            The new face whose centroid is that of each old face (the face itself, at its
            new index, where it was not split); -1 where a bisection moved it off every face's.
        """
        from .refinement import split_conforming

        check_range("levels", levels, low=0, high=6)
        verts = np.asarray(self.mesh.vertices)
        tris = np.asarray(self.mesh.faces)
        n = len(tris)
        parent = np.arange(n)
        central = np.arange(n)
        fresh = np.zeros(n, dtype=bool)  # faces that are not this surface's own
        split = np.zeros(n, dtype=bool)
        split[np.asarray(faces, dtype=np.int64)] = True
        keeping = np.zeros(n, dtype=bool)
        if keep is not None:
            keeping[np.asarray(keep, dtype=np.int64)] = True
        for _ in range(int(levels)):
            if not split.any():
                break
            verts, new_tris, up, middle, red = split_conforming(verts, tris, split, keeping)
            fresh = fresh[up] | (np.bincount(up, minlength=len(tris))[up] > 1)
            parent = parent[up]
            central = np.where(central >= 0, middle[np.maximum(central, 0)], -1)
            split = red[up]  # the children of a split face are split again
            held = middle[keeping]  # a kept face's central child keeps its centroid
            keeping = np.zeros(len(new_tris), dtype=bool)
            keeping[held] = True
            tris = new_tris
        mesh = trimesh.Trimesh(verts, tris, process=False)

        def inherit(values):
            return None if values is None else np.asarray(values)[parent]

        touched = wrenches = generators = cores = None
        sole = inherit(self.sole_features)
        if self.touched is not None:  # each face's sets as its parent's (copies), then ...
            touched, wrenches = self.touched[parent], self.wrenches[parent]
            if self.contact_generators is not None:
                generators = self.contact_generators.take(parent)
            if self.core_generators is not None:
                cores = self.core_generators.take(parent)
        children = np.flatnonzero(fresh)
        if self.touched is not None and children.size:  # ... what the new faces touch
            from .fingertip_field import contact_sets, inherited_sets, sole_features

            def put(at, sets):
                nonlocal generators, cores
                if generators is not None:
                    generators = generators.replaced(at, sets.table)
                if cores is not None:  # a split face's estimate is its whole sets
                    cores = cores.replaced(at, sets.table)
                wrenches[at] = contact_wrenches(
                    sets.centroid_contacts,
                    sets.centroid_normals,
                    self.reference_point,
                    self.torque_length,
                )

            # pieces of a face whose samples all touched one feature take it over; the others
            # are sampled again
            one = np.zeros(len(children), dtype=bool) if sole is None else sole[children, 0] >= 0
            again = children[~one]
            if again.size:
                sets = contact_sets(
                    self.base.mesh,
                    mesh.vertices,
                    mesh.faces[again],
                    reference_point=self.reference_point,
                    torque_length=self.torque_length,
                )
                extra = sets.touched.shape[1] - touched.shape[1]
                if extra > 0:  # widened only if a child touches more
                    touched = np.pad(touched, ((0, 0), (0, extra)), constant_values=-1)
                touched[again] = -1
                touched[again, : sets.touched.shape[1]] = sets.touched
                if sole is not None:
                    sole[again] = sole_features(sets.features)
                put(again, sets)
            taken = children[one]
            if taken.size:
                tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[taken]]
                put(
                    taken,
                    inherited_sets(
                        self.base.mesh,
                        tri,
                        sole[taken][:, None, :],
                        touched[taken],
                        self.reference_point,
                        self.torque_length,
                    ),
                )
        fine = _analysed(
            self,
            mesh,
            normals=self.normals[parent],
            valid=self.valid[parent] & (mesh.area_faces > 0),
            kind=self.kind if self.kind != "mesh" else "refined",
            finger_radius=self.finger_radius,
            source_faces=inherit(self.source_faces)
            if self.source_faces is not None
            else (parent if self.kind == "mesh" else None),
            base=self.base if self.base is not None else self,
            fingertip=self.fingertip,
            touched=touched,
            contact_generators=generators,
            core_generators=cores,
            sole_features=sole,
            seedable=inherit(self.seedable),
            # the central child's centroid is its face's: the same contact, the same wrench,
            # so the grasp's hull is unchanged
            wrenches=wrenches,
        )
        return fine, parent, central

    def save(self, path) -> str:
        """Write the analysed faces as a Wavefront OBJ, faces in order, outward winding (the
        inward contact normals are the negated face normals); returns the file's sha256.

        Only for surfaces other than the input mesh, which is already a file.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        faces = np.asarray(self.mesh.faces)
        # wind every face so that its geometric normal is the outward one
        flip = np.einsum("ij,ij->i", np.asarray(self.mesh.face_normals), -self.normals) < 0
        faces = np.where(flip[:, None], faces[:, ::-1], faces)
        lines = [f"# icr analysed surface: {self.kind}, finger radius {self.finger_radius!r} m"]
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(self.mesh.vertices).tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(path)
        return file_sha256(path)


MAX_CONTACT_SPREAD = 0.05
"""Largest distance (scaled wrench norm) from a fingertip face's centroid wrench to the wrenches
of its contacts for Algorithms 1 and 2 to choose the face. Frictionless qualities here are 0.03
to 0.13, so a face whose contacts stray further spends most of any ``Q_r`` on itself. On the
box with 8 mm fingertips (alpha 0.5, seed 0) Algorithm 2's optimum with no limit sat on the
rounded edges and had no face guarantee (face quality -0.193); with 0.05 it has Q_r 0.042 and
4.5 mm of tolerance (``scripts/tolerance_table.py``). Regions still grow over every face."""

SEED_SHRINK = 0.25
"""A face's central child after two midpoint splits is the face shrunk by this about its
centroid: on fingertip surfaces the faces' contact sets are those of that core, since a
grasp's finger sits there once the regions are certified (``refine_levels=2``)."""


def _analysed(
    origin: ContactSurface, mesh, *, normals, valid, wrenches=None, **fields
) -> ContactSurface:
    """A contact surface on other faces than ``origin``'s, with ``origin``'s reference point,
    torque length and notes."""
    points = np.asarray(mesh.triangles_center, dtype=float)
    normals = np.asarray(normals, dtype=float).copy()
    normals[~valid] = 0.0
    return ContactSurface(
        mesh=mesh,
        path=origin.path,
        sha256=origin.sha256,
        points=points,
        normals=normals,
        valid=np.asarray(valid, dtype=bool),
        reference_point=origin.reference_point,
        torque_length=origin.torque_length,
        wrenches=contact_wrenches(points, normals, origin.reference_point, origin.torque_length)
        if wrenches is None
        else np.asarray(wrenches, dtype=float),
        adjacency=np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2),
        watertight=origin.watertight,
        warnings=origin.warnings,
        units=origin.units,
        body=origin.body,
        **fields,
    )


def file_sha256(path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _read_mesh(path: Path) -> trimesh.Trimesh:
    if not path.exists():
        raise MeshError(
            f"mesh file not found: {path} (give the path of an OBJ, STL, PLY, ... file)"
        )
    if not path.is_file():
        raise MeshError(
            f"mesh path is not a file: {path} (a folder?); give a mesh file such as NAME.obj "
            "(icr batch takes a folder of meshes)"
        )
    try:
        raw = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshError(
            f"cannot read {path} as a triangle mesh ({type(exc).__name__}: {exc}); "
            "give a mesh file trimesh reads (OBJ, STL, PLY, OFF, GLB)"
        ) from None
    if not isinstance(raw, trimesh.Trimesh):
        raise MeshError(f"{path} holds no triangle mesh; give a file with triangle faces")
    return raw


def _checked_mesh(raw: trimesh.Trimesh, where: str) -> trimesh.Trimesh:
    """Reject empty or non-finite meshes, then apply trimesh's default processing."""
    vertices = np.asarray(raw.vertices, dtype=float)
    faces = np.asarray(raw.faces)
    if len(faces) == 0 or faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(f"{where} holds no triangle faces; give a file with a triangle mesh")
    if not np.all(np.isfinite(vertices)):
        bad = int(np.count_nonzero(~np.all(np.isfinite(vertices), axis=1)))
        raise MeshError(
            f"{where} has {bad} vertices with NaN or infinite coordinates; repair or re-export it"
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"{where} has faces that index missing vertices; repair or re-export it")
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    if len(mesh.faces) != len(faces):  # the face order contract would break
        raise MeshError(f"{where}: processing changed the number of faces; repair the mesh first")
    return mesh


def _consistent_winding(mesh: trimesh.Trimesh) -> tuple[np.ndarray, int]:
    """Faces re-wound so that every shared edge runs opposite ways in its two faces, patch by
    patch as most of its faces were (libigl's ``bfs_orient``; face order kept, the global
    orientation settled later by the volume's sign or :func:`closedness`), and how many faces
    were re-wound."""
    import igl

    faces = np.asarray(mesh.faces, dtype=np.int64)
    oriented, patch = igl.bfs_orient(faces)
    oriented, patch = np.asarray(oriented, dtype=np.int64), np.asarray(patch, dtype=np.int64)
    # each patch as most of its faces were wound (the search starts from any face): the faces
    # re-wound are the fewer, and an inside-out mesh is one most of whose faces were
    turned = np.bincount(patch, weights=_reversed_faces(faces, oriented))
    size = np.bincount(patch)
    back = (2 * turned > size)[patch]
    oriented[back] = oriented[back][:, ::-1]
    return oriented, int(np.minimum(turned, size - turned).sum())


def _reversed_faces(faces: np.ndarray, oriented: np.ndarray) -> np.ndarray:
    """Which rows of ``oriented`` run the other way round from the same rows of ``faces``."""
    same = np.zeros(len(faces), dtype=bool)
    for shift in range(3):
        same |= (np.roll(faces, shift, axis=1) == oriented).all(axis=1)
    return ~same


def load_surface(
    mesh_or_path,
    *,
    torque_length: float | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    units: str | None = None,
    body: str | None = None,
) -> ContactSurface:
    """Load a mesh and build its contact surface.

    Parameters
    ----------
    mesh_or_path : str, pathlib.Path or trimesh.Trimesh
        A mesh file trimesh reads, or a mesh (its faces are used in their order).
    torque_length : float, metres, optional
        Torque scale lambda; default the largest distance from the reference point to a vertex.
    tolerances : Tolerances
        Numerical tolerances.
    units : str, optional
        The unit of the coordinates (``"m"``, ``"cm"``, ``"mm"``, ``"in"`` or another of
        trimesh's unit names); default metres. The surface is in metres.
    body : {None, "largest"}
        A file with several disjoint bodies (vertex-connected parts) is refused unless
        ``"largest"``, which keeps the largest by volume (its convex hull's when open).

    Returns
    -------
    ContactSurface

    Raises
    ------
    MeshError
        Missing or unreadable file, no triangle faces, NaN or infinite coordinates, no
        non-degenerate face, a watertight mesh of zero volume, an open mesh that bounds no
        solid (:func:`closedness` under one half), faces whose winding cannot be made
        consistent (one-sided or non-manifold), several disjoint bodies, or a size implausible
        for a hand (see :func:`check_plausible_size`).
    ParameterError
        ``torque_length`` not a positive finite number, unknown ``units`` or ``body``.

    Warns
    -----
    MeshWarning
        The mesh is not watertight (centre of mass and normal orientation are estimates), or
        its faces were re-wound (inconsistent, or inside out).
    """
    path = sha = None
    if isinstance(mesh_or_path, trimesh.Trimesh):
        mesh = _checked_mesh(mesh_or_path, "the mesh")
    elif isinstance(mesh_or_path, str | Path):
        path = Path(mesh_or_path)
        mesh = _checked_mesh(_read_mesh(path), str(path))
        sha = file_sha256(path)
    else:
        raise MeshError(
            "mesh_or_path must be a file path or a trimesh.Trimesh; "
            f"got {type(mesh_or_path).__name__}"
        )
    where = str(path) if path else "the mesh"
    notes = []
    if units is not None:
        mesh.apply_scale(_metres_per_unit(units))
    if body not in (None, "largest"):
        raise ParameterError(f"body must be None or 'largest'; got {body!r}")
    mesh = _single_body(mesh, where, largest=body == "largest")

    areas = mesh.area_faces
    mean_area = float(areas.mean()) if len(areas) else 0.0
    valid = areas > tolerances.degenerate_area * mean_area
    if mean_area <= 0 or not valid.any():
        raise MeshError(f"{where} has no face of non-zero area; it is degenerate")
    check_plausible_size(mesh, where, units or "m")

    scale = float(np.linalg.norm(mesh.extents))
    # a sheet (every vertex in one plane) holds no volume, watertight or not: no mass, and
    # fingers on both sides of it would be holding a surface, not a solid
    centred = np.asarray(mesh.vertices, dtype=float) - np.asarray(mesh.vertices).mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[-1] <= 1e-9 * scale * np.sqrt(len(centred)):
        raise MeshError(
            f"{where} is flat: all its vertices lie in one plane, so it encloses no volume; "
            "give a solid object (a closed mesh with thickness)"
        )
    normals = -np.asarray(mesh.face_normals, dtype=float)
    watertight = bool(mesh.is_watertight)
    if not mesh.is_winding_consistent:
        faces, flipped = _consistent_winding(mesh)
        mesh = trimesh.Trimesh(mesh.vertices, faces, process=False)
        if not mesh.is_winding_consistent:
            raise MeshError(
                f"{where} has faces whose winding cannot be made consistent (a one-sided or "
                "non-manifold surface); repair it into a closed manifold solid"
            )
        notes.append(f"inconsistent winding repaired ({flipped} faces re-wound)")
        normals = -np.asarray(mesh.face_normals, dtype=float)
    if watertight:
        with np.errstate(divide="ignore", invalid="ignore"):  # trimesh divides by the volume
            volume = float(mesh.volume)
        if abs(volume) <= 1e-9 * scale**3:
            raise MeshError(f"{where} encloses zero volume; give a solid object")
        if volume < 0:
            mesh, normals = _rewound(mesh)
            notes.append("watertight mesh had inverted winding; its faces were re-wound")
        reference = np.asarray(mesh.center_mass, dtype=float)
    else:
        closed = closedness(mesh, valid)
        if closed <= -_CLOSED:  # wound inside out, as the watertight case above
            mesh, normals = _rewound(mesh)
            notes.append(
                "open mesh wound inside out (winding number -1 within); its faces were re-wound"
            )
        elif closed < _CLOSED:
            raise MeshError(
                f"{where} is an open surface that bounds no solid: the winding number just "
                f"either side of its faces sums to {closed:.2f} on average (1 for a closed "
                f"surface; at least {_CLOSED} needed); close its holes or give a solid object"
            )
        reference = (mesh.triangles_center * areas[:, None]).sum(axis=0) / areas.sum()
        notes.append(
            "mesh is not watertight: the reference point is the surface centroid, not the "
            "centre of mass, and its inside is where its winding number says (closedness "
            f"{abs(closed):.2f})"
        )
    normals[~valid] = 0.0

    reach = float(np.linalg.norm(mesh.vertices - reference, axis=1).max())
    if torque_length is None:
        torque_length = reach
    else:
        # far from the object's size, torques vanish or swamp the forces: no useful quality
        check_range("torque_length", torque_length, low=1e-3 * reach, high=1e3 * reach)
        torque_length = float(torque_length)

    points = np.asarray(mesh.triangles_center, dtype=float)
    wrenches = contact_wrenches(points, normals, reference, torque_length)
    for note in notes:
        warnings.warn(f"{where}: {note}", MeshWarning, stacklevel=2)
    return ContactSurface(
        mesh=mesh,
        path=str(path) if path else None,
        sha256=sha,
        points=points,
        normals=normals,
        valid=valid,
        reference_point=reference,
        torque_length=torque_length,
        wrenches=wrenches,
        adjacency=np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2),
        watertight=watertight,
        warnings=tuple(notes),
        units=units or "m",
        body=body,
    )


UNITS = ("m", "cm", "mm", "in")
"""The units of ``--units``: trimesh's names for metres, centimetres, millimetres, inches."""

PLAUSIBLE_SIZE = (0.005, 2.0)
"""Smallest and largest object a hand can grasp, metres across (largest bounding-box side)."""


def _metres_per_unit(units: str) -> float:
    try:
        return float(trimesh.units.unit_conversion(units, "meters"))
    except (KeyError, ValueError, TypeError):
        raise ParameterError(
            f"units must be one of {', '.join(UNITS)} (or another unit trimesh knows); "
            f"got {units!r}"
        ) from None


def check_plausible_size(mesh: trimesh.Trimesh, where: str, units: str = "m") -> None:
    """Refuse an object too large or too small for a hand (:data:`PLAUSIBLE_SIZE`), naming
    the units that would make it plausible: a file in millimetres read as metres is 1000
    times too large, and every mass, force and tolerance derived from it is meaningless."""
    size = float(np.max(mesh.extents))
    low, high = PLAUSIBLE_SIZE
    if low <= size <= high:
        return
    given = size / _metres_per_unit(units)  # in the file's own numbers
    fits = [
        (abs(np.log(given * _metres_per_unit(u) / 0.1)), u)
        for u in UNITS
        if u != units and low <= given * _metres_per_unit(u) <= high
    ]
    hint = (
        f"if its coordinates are in {min(fits)[1]}, pass --units {min(fits)[1]}"
        if fits
        else "check its units (--units m|cm|mm|in)"
    )
    raise UnsuitableObjectError(
        f"{where} is {size:.4g} m across, implausible for a hand-held object "
        f"({low * 1e3:g} mm to {high:g} m); {hint}"
    )


def _rewound(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The mesh with every face's winding reversed (faces in their order), and its inward
    normals. The faces themselves, not only the normals: the fingertip surface takes the
    object's inside from the winding number, which inside-out faces make -1 there."""
    turned = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    return turned, -np.asarray(turned.face_normals, dtype=float)


_CLOSED = 0.5
"""Least :func:`closedness` of an open mesh that is analysed. Measured: the YCB mug without
its faces above 99 % to 50 % of its height 0.94 to 0.97 (above 30 %: 0.69), with 400 random
faces removed 0.975; ``models/box.obj`` without its faces above 99 % of its height (its lid)
0.87, above 30 % 0.72; a hemisphere 0.63, a sphere without its faces above a quarter of its
height from the bottom 0.43; two triangles folded at a right angle 0.23; a closed mesh 1."""

_CLOSED_SAMPLES = 4000


def closedness(mesh: trimesh.Trimesh, valid=None) -> float:
    """How nearly ``mesh`` bounds a solid: the area-weighted mean, over faces, of the winding
    numbers (``igl.fast_winding_number``) just behind and just in front of each face's
    centroid, offset by 5 % of the square root of its area. They sum to 1 for a closed surface
    wound outward and to -1 wound inward; an open one loses the share of the view that its
    holes cover (1 - a hole's solid angle / 2 pi), so a sheet gives about 0. At most
    :data:`_CLOSED_SAMPLES` faces, evenly spaced in the face order, are asked; ``valid``: the
    faces that may be (default all)."""
    import igl

    faces = np.flatnonzero(np.ones(len(mesh.faces), bool) if valid is None else valid)
    if faces.size > _CLOSED_SAMPLES:
        faces = faces[np.linspace(0, faces.size - 1, _CLOSED_SAMPLES).astype(np.int64)]
    areas = mesh.area_faces[faces]
    centres = mesh.triangles_center[faces]
    step = (0.05 * np.sqrt(areas))[:, None] * mesh.face_normals[faces]
    vertices = np.asarray(mesh.vertices, dtype=float)
    tris = np.asarray(mesh.faces, dtype=np.int64)
    both = igl.fast_winding_number(vertices, tris, np.vstack([centres - step, centres + step]))
    return float(np.dot(areas, both[: faces.size] + both[faces.size :]) / areas.sum())


def _body_volume(part: trimesh.Trimesh) -> float:
    if part.is_watertight:
        return abs(float(part.volume))
    try:
        return float(part.convex_hull.volume)
    except Exception:  # a flat or degenerate part has no hull: it holds no volume
        return 0.0


def _single_body(mesh: trimesh.Trimesh, where: str, *, largest: bool) -> trimesh.Trimesh:
    """The mesh itself when it is one body (its faces connected through shared vertices);
    the largest body by volume when ``largest``; else a refusal naming ``--body largest``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(mesh.vertices)
    e = np.asarray(mesh.edges, dtype=np.int64)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    face_label = label[mesh.faces[:, 0]]
    bodies = np.unique(face_label)
    if len(bodies) == 1:
        return mesh
    if not largest:
        raise UnsuitableObjectError(
            f"{where} holds {len(bodies)} disjoint bodies; analyse one object per file, "
            "or pass --body largest to keep the largest by volume"
        )
    parts = [mesh.submesh([np.flatnonzero(face_label == b)], append=True) for b in bodies]
    volumes = [_body_volume(p) for p in parts]
    keep = parts[int(np.argmax(volumes))]
    return trimesh.Trimesh(keep.vertices, keep.faces, process=True)


def load_analysed_surface(result, result_path=None, *, mesh=None, check=True) -> ContactSurface:
    """The surface a result's regions index, rebuilt from its files and checked by hash.

    Parameters
    ----------
    result : IcrResult
    result_path : str or Path, optional
        The result file; the analysed surface's path in it is relative to it.
    mesh : str, Path or trimesh.Trimesh, optional
        The object's mesh, if not at the path the result names.
    check : bool
        Check the result's fields against the surface (:func:`icr.result_audit.check_consistency`);
        False for a caller that checks them itself.

    Raises
    ------
    ResultFileError
        A file is missing or is not the one the result was made with (face count, sha256), or
        the result's fields disagree with it or with each other
        (:func:`icr.result_audit.check_consistency`).
    """
    from .errors import ResultFileError

    if getattr(result, "analysed", None) is not None:
        return result.analysed
    source = mesh if mesh is not None else result.mesh.get("path")
    if source is None:
        raise ResultFileError("the result names no mesh file; pass the mesh explicitly")
    if mesh is None and not Path(source).is_file():
        beside = Path(result_path).parent / source if result_path is not None else None
        if beside is not None and beside.is_file():  # a relative path, from the result's folder
            source = beside
        else:
            raise ResultFileError(
                f"the mesh {source} named by the result is not found; pass its path (--mesh)"
            )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = load_surface(
            source,
            torque_length=result.torque_length,
            units=result.mesh.get("units"),
            body=result.mesh.get("body"),
        )
    if base.n_faces != result.mesh.get("n_faces"):
        raise ResultFileError(
            f"the mesh {source} has {base.n_faces} faces, the result was made on "
            f"{result.mesh.get('n_faces')}: not the same mesh"
        )
    sha = result.mesh.get("sha256")
    if sha and base.sha256 and sha != base.sha256:
        raise ResultFileError(f"the mesh {source} differs from the one of the result (sha256)")
    info = result.surface
    if not info:
        return _consistent(result, base, result_path, check)
    if not info.get("path"):
        raise ResultFileError("the result's analysed surface was never written (save the result)")
    folder = Path(result_path).parent if result_path is not None else Path(".")
    obj = folder / info["path"]
    if not obj.is_file():
        raise ResultFileError(
            f"the analysed surface {obj} named by the result is missing; keep it beside the result"
        )
    if info.get("sha256") and file_sha256(obj) != info["sha256"]:
        raise ResultFileError(f"the analysed surface {obj} differs from the result's (sha256)")
    if info.get("object_path"):  # the object refined under the fingertips, as the patches index it
        solid = _checked_file(folder / info["object_path"], info.get("object_sha256"), "object")
        base = _from_file(base, solid, kind="refined", base=base)
    analysed = _checked_file(obj, None, "analysed surface")
    from .result_audit import check_regions

    # before the regions index anything (a face index of 10**7 was an IndexError below)
    check_regions(result, len(analysed.faces), result_path or "the result")
    touched = None
    if info.get("kind") == "fingertip" and result.contact_patches is not None:
        # what each region face touches is not in the files; its region's patch holds it
        width = max(len(p) for p in result.contact_patches)
        touched = np.full((len(analysed.faces), width), -1, dtype=np.int64)
        for region, patch in zip(result.regions, result.contact_patches, strict=True):
            touched[np.asarray(region, dtype=np.int64), : len(patch)] = patch
    kind = str(info.get("kind", "refined"))
    source = None
    if kind == "refined":  # each piece lies in an input face: the one nearest its centroid
        import igl

        _, source, _ = igl.point_mesh_squared_distance(
            np.asarray(analysed.triangles_center, dtype=float),
            np.asarray(base.mesh.vertices, dtype=float),
            np.asarray(base.mesh.faces, dtype=np.int64),
        )
        source = np.asarray(source, dtype=np.int64)
    surface = _from_file(
        base,
        analysed,
        kind=kind,
        finger_radius=float(info.get("finger_radius_m") or 0.0),
        base=base,
        touched=touched,
        source_faces=source,
    )
    return _consistent(result, surface, result_path, check)


def _consistent(result, surface, result_path, check: bool):
    """The surface, once the result's fields are checked against it and each other."""
    if check:
        from .result_audit import check_consistency

        check_consistency(result, surface, result_path or "the result")
    return surface


def _checked_file(path: Path, sha: str | None, what: str) -> trimesh.Trimesh:
    from .errors import ResultFileError

    if not path.is_file():
        raise ResultFileError(
            f"the {what} {path} named by the result is missing; keep it beside it"
        )
    if sha and file_sha256(path) != sha:
        raise ResultFileError(f"the {what} {path} differs from the result's (sha256)")
    return trimesh.load(path, force="mesh", process=False)


def _from_file(origin: ContactSurface, mesh: trimesh.Trimesh, **fields) -> ContactSurface:
    """A surface read from a result's files: outward winding gives the inward normals."""
    valid = mesh.area_faces > DEFAULT_TOLERANCES.degenerate_area * mesh.area_faces.mean()
    return _analysed(
        origin, mesh, normals=-np.asarray(mesh.face_normals, dtype=float), valid=valid, **fields
    )
