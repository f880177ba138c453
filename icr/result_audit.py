"""Checking a result file against its own files: ``icr check`` and the checks before physics.

A result claims that any grasp taking one contact from each region has quality at least
``min_quality`` and that each finger may miss its aim point by its tolerance radius. These
claims, and the fields they rest on, are checked here from the result's files alone: the mesh,
the analysed surface and the object as analysed, read back and checked by hash
(:func:`icr.load_analysed_surface`).

- :func:`check_consistency` (cheap, run before every validation): face indices in range,
  region ``i`` starting with ``grasp.faces[i]``, ``min_quality = alpha * Q``, the grasp's
  quality rebuilt from its faces, the aim points on their regions, no tolerance radius beyond
  the exact distance to its region's boundary, the fingertip radius that of the surface.
- :func:`check_zones` (part of the above): the zone normals imply the guarantee, whatever the
  contacts in them (a positively spanning fan, or the facets of the grasp's hull at each
  finger).
- :func:`audit`: that, and grasps sampled from the regions (region face corners and random
  points of them), each contact's wrench rebuilt the way the README states the guarantee
  (point contacts: the face's normal; fingertips: the nearest object point, libigl), each
  grasp's quality from qhull's hull, and each contact checked against its region's zone
  normals (``a . w >= min_quality``).
- :func:`prove_zones` (part of :func:`audit`, face coverage): that every contact of every
  region face lies in its zone, proven rather than sampled. With the zones shown to imply the
  guarantee, that proves it: any grasp with one contact in each region has quality at least
  ``min_quality``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .errors import ResultFileError

RELATIVE = 1e-6
"""Relative agreement asked of rebuilt qualities (qhull against the library's own hull code,
and the centroid contacts found again: rounding is about 1e-12)."""

RADIUS_SPREAD = 0.25
"""How far from the fingertip radius a region vertex of a surface of centres may lie, as a
fraction of it. Vertices of the built surface lie at the radius exactly (most of a region's:
their median must be within 1 %); vertices added by splitting faces lie on the flat faces, off
the curved surface by their sagitta, inside it where the surface is convex and outside where it
is concave (up to 8 % on the knight's 4 mm fingertips, tolerance objective). A fingertip
centred there and closed along its normal touches the same nearest point with the same
wrench, so the guarantee is unchanged."""


@dataclass(frozen=True)
class AuditReport:
    """What :func:`audit` checked and found.

    Attributes
    ----------
    grasp_quality : float
        The grasp's quality rebuilt from its faces' centroid contacts.
    tolerance_m : float or None
        The smallest tolerance radius re-measured about the aim points.
    samples : int
        Grasps sampled from the regions.
    lowest : float
        The lowest quality among them.
    min_quality : float
        ``Q_r``, the claim.
    zone_lowest : float or None
        The least ``a . w`` over the sampled contacts ``w`` and their regions' zone normals
        ``a`` (None when the file has no zones): each zone claims at least ``Q_r``.
    finger_radius_m : float
        The fingertips' radius the regions are for (0: point contacts).
    zones_shown : str or None
        How the zone normals were shown to imply the guarantee (:func:`check_zones`):
        ``"fan"`` or ``"hull"``; None when the file has no zones.
    aims_checked : int
        The fingers whose ``aim_contacts`` (contact point, push direction, touching centre)
        were checked against the aim points (0 when the file has none).
    proven_lowest : float or None
        The least ``a . w`` proven over every contact of every region face and its region's
        zone normals (:func:`prove_zones`); None when the file has no zones.
    proven_faces : int
        The region faces it was proven over.
    """

    grasp_quality: float
    tolerance_m: float | None
    samples: int
    lowest: float
    min_quality: float
    zone_lowest: float | None = None
    finger_radius_m: float = 0.0
    zones_shown: str | None = None
    aims_checked: int = 0
    proven_lowest: float | None = None
    proven_faces: int = 0

    @property
    def holds(self) -> bool:
        floor = accepted_floor(self.min_quality)
        zones = self.zone_lowest is None or self.zone_lowest >= floor
        proof = self.proven_lowest is None or self.proven_lowest >= floor
        return self.lowest >= floor and zones and proof


def accepted_floor(min_quality: float) -> float:
    """The least reach or quality the audit accepts for a claimed ``Q_r``: ``Q_r`` less the
    rounding of rebuilt qualities (:data:`RELATIVE`, and ``1e-12``)."""
    return float(min_quality) * (1 - RELATIVE) - 1e-12


def qhull_quality(wrenches) -> float:
    """Radius of the largest ball about the origin inside the hull of the wrenches (negative
    outside), by qhull; 0 for a flat hull."""
    try:
        hull = ConvexHull(np.asarray(wrenches, dtype=float))
    except QhullError:
        return 0.0
    return float(-hull.equations[:, -1].max())


class StatedWrenches:
    """Contact wrenches at points of the analysed surface, as the README states them."""

    def __init__(self, surface):
        self.surface = surface
        self.c = np.asarray(surface.reference_point, dtype=float)
        self.lam = float(surface.torque_length)
        self.tips = surface.kind == "fingertip"
        if self.tips:
            import igl

            obj = surface.base.mesh
            self.tree = igl.AABB()
            self.v = np.asarray(obj.vertices, dtype=float)
            self.f = np.asarray(obj.faces, dtype=np.int64)
            self.tree.init(self.v, self.f)

    def distances(self, points) -> np.ndarray:
        sq, _, _ = self.tree.squared_distance(self.v, self.f, np.asarray(points, dtype=float))
        return np.sqrt(sq)

    def __call__(self, points, faces) -> np.ndarray:
        points = np.asarray(points, dtype=float)
        if self.tips:  # the fingertip touches the object at its nearest point
            _, _, near = self.tree.squared_distance(self.v, self.f, points)
            n = near - points
            n /= np.linalg.norm(n, axis=1, keepdims=True)
        else:
            n = self.surface.normals[np.asarray(faces, dtype=np.int64)]
        return np.hstack([n, np.cross(points - self.c, n) / self.lam])


def _fail(path, what: str):
    raise ResultFileError(f"{path}: {what}; the file does not match its own data (edited?)")


def check_regions(result, n_faces: int, path="the result") -> None:
    """Raise :class:`ResultFileError` unless every region lists faces of a surface of
    ``n_faces``, none twice, starting with its grasp face, one region per finger."""
    grasp = tuple(result.grasp.faces)
    if not (len(grasp) == len(result.regions) == result.n_fingers):
        _fail(
            path,
            f"{len(grasp)} grasp faces, {len(result.regions)} regions, "
            f"n_fingers {result.n_fingers}",
        )
    for i, region in enumerate(result.regions):
        r = np.asarray(region, dtype=np.int64)
        if r.size == 0 or r.min() < 0 or r.max() >= n_faces:
            _fail(path, f"region {i} names faces outside the analysed surface's {n_faces}")
        if int(r[0]) != grasp[i]:
            _fail(path, f"region {i} does not start with the grasp's face {grasp[i]}")
        if len(np.unique(r)) != len(r):
            _fail(path, f"region {i} lists a face twice")


def check_consistency(result, surface, path="the result") -> tuple[float, float | None, str | None]:
    """Raise :class:`ResultFileError` where the result's fields disagree with each other or
    with its analysed surface, or its zones do not imply its guarantee (:func:`check_zones`);
    returns the grasp's quality rebuilt from its faces, the smallest tolerance radius
    re-measured about the aim points (None without aim points) and how the zones were shown
    to imply the guarantee."""
    check_regions(result, surface.n_faces, path)
    grasp = tuple(result.grasp.faces)
    if not (0 < result.alpha <= 1):
        _fail(path, f"alpha {result.alpha!r} is outside (0, 1]")
    q = result.quality
    if not math.isclose(result.min_quality, result.alpha * q, rel_tol=1e-9, abs_tol=1e-15):
        _fail(path, f"min_quality {result.min_quality!r} is not alpha * Q = {result.alpha * q!r}")
    wrench = StatedWrenches(surface)
    faces = np.asarray(grasp, dtype=np.int64)
    centroids = wrench(surface.points[faces], faces)
    rebuilt = qhull_quality(centroids)
    if not math.isclose(rebuilt, result.grasp.quality, rel_tol=RELATIVE, abs_tol=1e-12):
        _fail(
            path,
            f"the grasp's quality is {rebuilt:.6g} at its faces, "
            f"the file says {result.grasp.quality!r}",
        )
    if wrench.tips:
        r = float(surface.finger_radius)
        verts = np.unique(np.asarray(surface.mesh.faces)[np.concatenate(result.regions)])
        d = wrench.distances(np.asarray(surface.mesh.vertices)[verts])
        if abs(np.median(d) / r - 1) > 0.01 or np.abs(d / r - 1).max() > RADIUS_SPREAD:
            _fail(
                path,
                f"the regions lie {d.min() * 1e3:.3g} to {d.max() * 1e3:.3g} mm (median "
                f"{np.median(d) * 1e3:.3g}) from the object, not at the fingertip radius "
                f"{r * 1e3:.3g} mm",
            )
    shown = check_zones(result, centroids, path)
    return rebuilt, _check_aims(result, surface, path), shown


ZONE_MATCH = 1e-6
"""How near (largest component) a zone normal must be to the unit normal it stands for: a fan
normal named in six zones (written from one array, so equal), or a facet normal of the
grasp's hull rebuilt by qhull (on the knight with 8 and 9 fingers the file's zones and qhull's
facets agreed to 0 and 7.2e-14)."""


def check_zones(result, grasp_wrenches, path="the result") -> str | None:
    """Raise :class:`ResultFileError` unless the zone normals imply the guarantee: any grasp
    with each contact ``w_k`` in its zone (``a . w_k >= Q_r`` for every ``a`` of zone ``k``) has
    quality at least ``Q_r``. Returns how that was shown (None when the file has no zones):

    - ``"fan"``: seven zones of six unit normals, seven distinct normals in all, each left out
      of exactly one zone, of rank 6 and positively spanning ``R^6`` (a linear programme finds
      weights ``lam >= t > 0`` of unit sum with ``sum lam_f a_f = 0``): the theorem of
      :mod:`icr.zone_fit`, of which the paper's zones of a seven-finger grasp are a case;
    - ``"hull"``: every facet of the hull of ``grasp_wrenches`` (qhull) that contains a finger's
      wrench has its unit normal among that finger's zone normals: the argument of
      :mod:`icr.regions` (the facets at each vertex span its normal cone, and these cones
      cover every direction); any further normals only narrow a zone.
    """
    from scipy.optimize import linprog

    if result.zone_normals is None:
        return None
    zones = [np.asarray(z, dtype=float).reshape(-1, 6) for z in result.zone_normals]
    if len(zones) != len(result.regions):
        _fail(path, "the zone normals are not one set per region")
    for k, z in enumerate(zones):
        if len(z) and np.abs(np.linalg.norm(z, axis=1) - 1).max() > ZONE_MATCH:
            _fail(path, f"zone {k} has a normal that is not of unit length")
    not_fan = "they are no fan (seven zones of six normals)"
    if len(zones) == 7 and all(z.shape == (6, 6) for z in zones):
        rows = np.vstack(zones)
        distinct = []
        for a in rows:
            if not any(np.abs(a - b).max() <= ZONE_MATCH for b in distinct):
                distinct.append(a)
        not_fan = f"they are no fan of seven normals ({len(distinct)} distinct)"
        if len(distinct) == 7:
            not_fan = "they are no fan (a normal bounds other than six zones)"
            fan = np.array(distinct)
            named = np.array(
                [[np.abs(z - a).max(axis=1).min() <= ZONE_MATCH for z in zones] for a in fan]
            )  # named[f, k]: normal f bounds zone k
            left_out = [np.flatnonzero(~row) for row in named]
            once = all(len(k) == 1 for k in left_out)
            if once and len({int(k[0]) for k in left_out}) == 7:
                # maximise t: sum lam_f a_f = 0, sum lam = 1, lam_f >= t
                c = np.zeros(8)
                c[-1] = -1.0
                a_eq = np.zeros((7, 8))
                a_eq[:6, :7] = fan.T
                a_eq[6, :7] = 1.0
                a_ub = np.hstack([-np.eye(7), np.ones((7, 1))])
                lp = linprog(
                    c,
                    A_ub=a_ub,
                    b_ub=np.zeros(7),
                    A_eq=a_eq,
                    b_eq=np.r_[np.zeros(6), 1.0],
                    bounds=[(0, None)] * 7 + [(None, None)],
                )
                if np.linalg.matrix_rank(fan, tol=1e-9) == 6 and lp.success and -lp.fun > 1e-9:
                    return "fan"
                _fail(path, "the zone normals do not positively span R^6: no guarantee follows")
    try:
        hull = ConvexHull(np.asarray(grasp_wrenches, dtype=float))
    except QhullError:
        _fail(path, "the grasp's wrenches span no hull, so its zones guarantee nothing")
    for eq, simplex in zip(hull.equations, hull.simplices, strict=True):
        for k in simplex:
            if len(zones[k]) == 0 or np.abs(zones[k] - eq[:6]).max(axis=1).min() > ZONE_MATCH:
                _fail(
                    path,
                    f"the zone normals do not imply the guarantee: {not_fan}, and zone {k} "
                    "leaves out a facet of the grasp's hull at its wrench",
                )
    return "hull"


def _check_aims(result, surface, path) -> float | None:
    """The aim points lie on their regions and no radius exceeds the exact distance to the
    region's boundary; returns the smallest re-measured radius."""
    import trimesh

    from .positioning import boundary_distance

    tol = result.tolerance
    if result.aim_points is None or tol is None:
        return None
    radii = tol.get("radii_m") or []
    if len(result.aim_points) != len(result.regions) or len(radii) != len(result.regions):
        _fail(path, "the aim points or their radii are not one per region")
    tri = np.asarray(surface.mesh.vertices)[np.asarray(surface.mesh.faces)]
    size = float(np.linalg.norm(np.ptp(np.asarray(surface.mesh.vertices), axis=0)))
    measured = []
    for i, (aim, region, rad) in enumerate(
        zip(result.aim_points, result.regions, radii, strict=True)
    ):
        aim = np.asarray(aim, dtype=float)
        t = tri[np.asarray(region, dtype=np.int64)]
        near = trimesh.triangles.closest_point(t, np.tile(aim, (len(t), 1)))
        if np.linalg.norm(near - aim, axis=1).min() > 1e-9 * size:
            _fail(path, f"aim point {i} is not on its region's faces")
        exact = boundary_distance(surface, aim, region)
        measured.append(exact)
        if rad is not None and rad > exact * (1 + 1e-9) + 1e-12:
            _fail(
                path,
                f"finger {i} is said to miss by up to {rad * 1e3:.4g} mm, but its "
                f"region's boundary is {exact * 1e3:.4g} mm from its aim point",
            )
        if rad is not None and rad < 0:
            _fail(path, f"finger {i}'s tolerance radius is negative")
    _check_aim_contacts(result, surface, path)
    finite = [r for r in radii if r is not None]
    low = tol.get("min_m")
    if finite and low is not None and not math.isclose(low, min(finite), rel_tol=1e-12):
        _fail(path, f"tolerance min_m {low!r} is not the smallest radius {min(finite)!r}")
    return min(measured) if measured else None


def _check_aim_contacts(result, surface, path) -> None:
    """Each finger aimed at its aim point touches the object where ``aim_contacts`` says,
    pushing along its normal, its centre then at ``point - r normal``: with fingertips at the
    aim point's nearest object point (no nearer one, to 1e-9 of the object's size) along the
    unit vector towards it, on the face named; with point contacts at the aim point itself,
    along its face's inward normal."""
    import trimesh

    contacts = result.aim_contacts
    if contacts is None:
        return
    if len(contacts) != len(result.aim_points):
        _fail(path, "the aim contacts are not one per aim point")
    aims = np.asarray(result.aim_points, dtype=float)
    point = np.array([c["point"] for c in contacts], dtype=float)
    normal = np.array([c["normal"] for c in contacts], dtype=float)
    face = np.array([c["face"] for c in contacts], dtype=np.int64)
    centre = np.array([c["centre"] for c in contacts], dtype=float)
    tips = surface.kind == "fingertip"
    touched = surface.base.mesh if tips else surface.mesh  # the faces "face" indexes
    tri = np.asarray(touched.vertices, dtype=float)[np.asarray(touched.faces)]
    size = float(np.linalg.norm(np.ptp(tri.reshape(-1, 3), axis=0)))
    if (face < 0).any() or (face >= len(tri)).any():
        _fail(path, "an aim contact names no face of the surface the fingers touch")
    off_face = np.linalg.norm(trimesh.triangles.closest_point(tri[face], point) - point, axis=1)
    if tips:
        from .fingertip_field import closest_points  # the object's tree, built once

        _, nearest = closest_points(touched, aims)
        gap = np.linalg.norm(nearest - aims, axis=1)  # to the nearest object point
        expected = (point - aims) / np.linalg.norm(point - aims, axis=1, keepdims=True)
        farther = np.linalg.norm(point - aims, axis=1) > gap + 1e-9 * size
    else:
        expected = surface.normals[face]
        farther = np.linalg.norm(point - aims, axis=1) > 0
    touching = point - float(result.finger_radius) * normal  # the centre when it touches there
    bad = (
        (off_face > 1e-9 * size)
        | farther
        | (np.linalg.norm(normal - expected, axis=1) > 1e-9)
        | (np.linalg.norm(centre - touching, axis=1) > 1e-9 * size)
    )
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        _fail(path, f"aim contact {i} is not where a finger aimed at aim point {i} touches")


def prove_zones(result, surface) -> tuple[float, int]:
    """The least ``a . w`` over every contact ``w`` of every region face and every normal ``a``
    of its region's zone, bounded below exactly, and the number of faces: with fingertips over
    every object feature a fingertip centred anywhere on the face can touch
    (:func:`icr.contact_proof.proven_reach`); with point contacts over the face's corners (its
    normal is fixed and its torque linear across it)."""
    tri = np.asarray(surface.mesh.vertices)[np.asarray(surface.mesh.faces)]
    c = np.asarray(surface.reference_point, dtype=float)
    lam = float(surface.torque_length)
    lowest, n = math.inf, 0
    for region, zone in zip(result.regions, result.zone_normals, strict=True):
        faces = np.asarray(region, dtype=np.int64)
        a = np.asarray(zone, dtype=float).reshape(-1, 6)
        if surface.kind == "fingertip":
            from .contact_proof import proven_reach

            # split where below what the audit accepts: a face whose own contact falls below
            # that stops there (no split could prove it), whatever its bound would become
            reach = proven_reach(
                surface.base.mesh, tri[faces], a, c, lam, target=accepted_floor(result.min_quality)
            )
        else:
            n_f = np.repeat(surface.normals[faces], 3, axis=0)
            x = tri[faces].reshape(-1, 3)
            w = np.hstack([n_f, np.cross(x - c, n_f) / lam])
            reach = (w @ a.T).min(axis=1)
        lowest = min(lowest, float(np.nan_to_num(reach, nan=-np.inf).min()))
        n += len(faces)
    return lowest, n


def audit(path, *, samples: int = 200, seed: int = 0, mesh=None) -> AuditReport:
    """Check a result file from its files: :func:`check_consistency`, the summary, and
    ``samples`` grasps from the regions (a third at face corners, the rest at random points of
    the faces; centroids only with centroid coverage).

    Raises
    ------
    ResultFileError
        The files are missing, do not match, or disagree with each other.
    """
    from .result import load_result
    from .surface import load_analysed_surface

    path = Path(path)
    result = load_result(path)
    surface = load_analysed_surface(result, path, mesh=mesh, check=False)  # checked here:
    rebuilt, tolerance, shown = check_consistency(result, surface, path)
    summary = json.loads(path.read_text()).get("summary") or {}
    if summary.get("n_grasps") not in (None, result.n_grasps):
        _fail(
            path, f"summary.n_grasps is {summary['n_grasps']!r}, the regions give {result.n_grasps}"
        )
    wrench = StatedWrenches(surface)
    tri = np.asarray(surface.mesh.vertices)[np.asarray(surface.mesh.faces)]
    rng = np.random.default_rng(seed)
    regions = [np.asarray(r, dtype=np.int64) for r in result.regions]
    zones = None
    if result.zone_normals is not None:  # one set per region: check_zones
        zones = [np.asarray(z, dtype=float).reshape(-1, 6) for z in result.zone_normals]
    lowest = zone_lowest = math.inf
    for k in range(int(samples)):
        faces = np.array([rng.choice(r) for r in regions])
        if result.coverage != "face":
            points = surface.points[faces]
        elif k % 3 == 0:
            points = tri[faces, rng.integers(0, 3, size=len(faces))]
        else:
            bary = rng.dirichlet(np.ones(3), size=len(faces))
            points = np.einsum("fk,fkd->fd", bary, tri[faces])
        w = wrench(points, faces)
        lowest = min(lowest, qhull_quality(w))
        if zones is not None:  # each contact inside its region's zone: a . w >= Q_r
            zone_lowest = min(
                zone_lowest, min(float((z @ wi).min()) for z, wi in zip(zones, w, strict=True))
            )
    proven_lowest, proven_faces = None, 0
    if zones is not None and result.coverage == "face":
        proven_lowest, proven_faces = prove_zones(result, surface)
    return AuditReport(
        grasp_quality=rebuilt,
        tolerance_m=tolerance,
        samples=int(samples),
        lowest=lowest if samples else math.nan,
        min_quality=result.min_quality,
        zone_lowest=None if zones is None or not samples else zone_lowest,
        finger_radius_m=float(result.finger_radius),
        zones_shown=shown,
        aims_checked=len(result.aim_contacts or ()),  # by check_consistency, or it raised
        proven_lowest=proven_lowest,
        proven_faces=proven_faces,
    )
