"""Finger placement on the real mesh, checked with coal.

Each fingertip is a sphere of radius ``r`` whose centre lies at ``p - r n`` (``n`` the inward
normal), touching the surface at ``p``. coal answers, on the real (non-convex) mesh: where does
the sphere touch and with which normal, does it intersect the object anywhere else (a concavity
narrower than the finger), and do two fingers overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np

# A sphere shrunk by this fraction of its radius must clear the mesh by that much, and touch
# nearest at the contact point: anything closer is another part of the object.
_SHRINK = 0.01
_CLEARANCE_SLACK = 0.05  # of the shrink: rounding of coal's distance on a flat face
_MAX_ANGLE_DEG = 1.0
_INSET = 0.01  # barycentric inset of the corner and edge test points of reachable_faces


@dataclass(frozen=True)
class Placement:
    """Where the fingers go, or why they cannot.

    Attributes
    ----------
    ok : bool
    reason : str
        ``"ok"`` or what went wrong, naming the finger.
    centres : (k, 3) float, m
        Sphere centres.
    coal_points : (k, 3) float, m
        Point of the mesh nearest each sphere, from coal.
    coal_normals : (k, 3) float
        Unit normal at that point, pointing out of the object (towards the finger), from coal.
    """

    ok: bool
    reason: str
    centres: np.ndarray
    coal_points: np.ndarray
    coal_normals: np.ndarray


class ObjectProximity:
    """A coal BVH of the object's mesh, built once, for proximity queries with spheres."""

    def __init__(self, mesh):
        self.mesh = mesh
        verts = coal.StdVec_Vec3s()
        verts.extend(list(np.asarray(mesh.vertices, dtype=float)))
        tris = coal.StdVec_Triangle()
        tris.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in mesh.faces])
        self._bvh = coal.BVHModelOBBRSS()
        self._bvh.beginModel(len(mesh.faces), len(mesh.vertices))
        self._bvh.addSubModel(verts, tris)
        self._bvh.endModel()
        self._identity = coal.Transform3s()

    def sphere_distance(self, centre, radius: float):
        """(signed distance, nearest mesh point, unit normal mesh -> sphere, triangle index)."""
        tf = coal.Transform3s()
        tf.setTranslation(np.asarray(centre, dtype=float))
        res = coal.DistanceResult()
        d = coal.distance(
            self._bvh, self._identity, coal.Sphere(float(radius)), tf, coal.DistanceRequest(), res
        )
        normal = np.asarray(res.normal, dtype=float)
        if d > 0:  # coal's normal may be unset away from contact: use the nearest points
            gap = np.asarray(res.getNearestPoint2()) - np.asarray(res.getNearestPoint1())
            if np.linalg.norm(gap) > 0:
                normal = gap / np.linalg.norm(gap)
        return float(d), np.asarray(res.getNearestPoint1(), dtype=float), normal, int(res.b1)

    def place(self, points, normals, radius: float) -> Placement:
        """Place spheres of ``radius`` touching at ``points`` from outside and check them."""
        points = np.asarray(points, dtype=float)
        normals = np.asarray(normals, dtype=float)
        centres = points - radius * normals
        k = len(points)
        cp, cn = np.zeros((k, 3)), np.zeros((k, 3))
        reasons = []
        tol = 1e-3 * radius + 1e-9
        for i in range(k):
            d, near, normal, _ = self.sphere_distance(centres[i], radius * (1 - _SHRINK))
            cp[i], cn[i] = near, normal
            want = radius * _SHRINK
            if d < want * (1 - _CLEARANCE_SLACK) or np.linalg.norm(near - points[i]) > tol:
                reasons.append(
                    f"finger {i} meets the object elsewhere: a sphere of radius {radius:.3g} m "
                    f"touching at its point comes within {d + want:.3g} m of the surface at "
                    f"{np.round(near, 5).tolist()} (a concavity narrower than the finger)"
                )
                continue
            angle = np.degrees(np.arccos(np.clip(normal @ -normals[i], -1, 1)))
            if angle > _MAX_ANGLE_DEG:
                reasons.append(
                    f"finger {i}: coal's contact normal is {angle:.2f} deg off the face normal"
                )
        gaps = np.linalg.norm(centres[:, None] - centres[None], axis=2) + np.eye(k) * 1e9
        i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
        if gaps[i, j] < 2 * radius:
            reasons.append(
                f"fingers {min(i, j)} and {max(i, j)} overlap (centres "
                f"{gaps[i, j]:.3g} m apart, radius {radius:.3g} m)"
            )
        return Placement(not reasons, "; ".join(reasons) if reasons else "ok", centres, cp, cn)


def reachable_faces(
    proximity: ObjectProximity, surface, radius: float, *, coverage: str = "centroid", progress=None
) -> np.ndarray:
    """Faces a fingertip sphere of ``radius`` can touch without meeting the object elsewhere.

    The test of :meth:`ObjectProximity.place` at each face's centroid; with
    ``coverage="face"`` also near its three corners and three edge midpoints (inset by 1 % in
    barycentric terms), a sampled approximation of "anywhere on the face". ``progress`` is
    called with the number of faces done.

    Returns
    -------
    reachable : (n,) bool
        False for degenerate faces too.
    """
    tri = surface.mesh.triangles
    weights = [np.full(3, 1 / 3)]
    if coverage == "face":  # near the corners and the edge midpoints
        c, e = (1 - 2 * _INSET, _INSET, _INSET), (0.5 - _INSET / 2, 0.5 - _INSET / 2, _INSET)
        for k in range(3):
            weights += [np.roll(c, k), np.roll(e, k)]
    out = np.zeros(surface.n_faces, dtype=bool)
    want = radius * _SHRINK
    tol = 1e-3 * radius + 1e-9
    for k, f in enumerate(surface.candidates):
        ok = True
        for w in weights:
            p = w @ tri[f]
            d, near, _, _ = proximity.sphere_distance(
                p - radius * surface.normals[f], radius * (1 - _SHRINK)
            )
            if d < want * (1 - _CLEARANCE_SLACK) or np.linalg.norm(near - p) > tol:
                ok = False
                break
        out[f] = ok
        if progress and (k + 1) % 1000 == 0:
            progress(1000)
    if progress:
        progress(len(surface.candidates) % 1000)
    return out
