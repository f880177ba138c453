"""Grasps drawn from an ICR result, and negative controls, with their exact analytic quality.

On a surface of fingertip centres (``kind == "fingertip"``) the samples are sphere centres on the
region faces; coal then finds where each sphere touches the object (the nearest point of the
mesh) and the true contact normal there, and those contacts are what physics tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import icr
from icr.grasp import as_rng


@dataclass(frozen=True)
class SampledGrasp:
    """One grasp to test in physics.

    Attributes
    ----------
    kind : str
        ``"icr"`` (one contact per region) or ``"control"`` (random, not force closure).
    faces : (k,) int
        Face of each contact.
    points : (k, 3) float, m
        Contact points on those faces.
    normals : (k, 3) float
        Inward unit normals.
    quality : float
        Analytic quality of the wrenches of exactly these points (0: not force closure).
    centres : (k, 3) float or None, m
        With fingertips: the sampled sphere centres on the analysed surface.
    tip_faces : (k,) int or None
        With fingertips: the analysed face of each centre.
    """

    kind: str
    faces: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    quality: float
    centres: np.ndarray | None = None
    tip_faces: np.ndarray | None = None


def _points_on_faces(surface, faces, rng) -> np.ndarray:
    """Uniform random points on the given triangles, ``(k, 3)``."""
    tri = surface.mesh.vertices[surface.mesh.faces[faces]]
    u, v = rng.random(len(faces)), rng.random(len(faces))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    return tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])


def _grasp(surface, kind, faces, points) -> SampledGrasp:
    faces = np.asarray(faces, dtype=np.int64)
    q = icr.grasp_quality(surface.wrenches_at(points, faces))
    return SampledGrasp(kind, faces, np.asarray(points, float), surface.normals[faces].copy(), q)


def fingertip_grasp(proximity, surface, kind, tip_faces, centres) -> SampledGrasp:
    """The contacts of spheres centred at ``centres`` (on ``surface``'s faces ``tip_faces``):
    the nearest object points (coal) and the inward normals towards them."""
    points, normals, faces = [], [], []
    for x in np.asarray(centres, dtype=float):
        _, near, _, tri = proximity.sphere_distance(x, 1e-9)
        gap = near - x
        points.append(near)
        normals.append(gap / np.linalg.norm(gap))
        faces.append(tri)
    points, normals = np.array(points), np.array(normals)
    w = icr.contact_wrenches(points, normals, surface.reference_point, surface.torque_length)
    return SampledGrasp(
        kind,
        np.array(faces, dtype=np.int64),
        points,
        normals,
        icr.grasp_quality(w),
        np.asarray(centres, dtype=float),
        np.asarray(tip_faces, dtype=np.int64),
    )


def sample_region_grasps(surface, result, n: int, rng=None, proximity=None) -> list[SampledGrasp]:
    """Grasps with one contact per region of ``result``.

    When the result has aim points, the first grasp is the one a robot would make: every
    finger at its region's aim point. The others are random: with ``coverage="face"`` each
    contact is uniform by area on its region's faces (every such point carries the
    guarantee); with ``"centroid"`` it is a face centroid, faces drawn by area. On a fingertip
    surface the samples are sphere centres, turned into contacts with ``proximity``
    (:func:`fingertip_grasp`).
    """
    gen = as_rng(rng)
    regions = [np.asarray(r, dtype=np.int64) for r in result.regions]
    area = surface.mesh.area_faces
    tips = surface.kind == "fingertip"
    out = []
    if n and result.aim_points is not None:
        aims = icr.aim_points(surface, result.regions)
        points = np.asarray(result.aim_points, dtype=float)
        if tips:
            out.append(fingertip_grasp(proximity, surface, "icr", aims.faces, points))
        else:
            out.append(_grasp(surface, "icr", aims.faces, points))
    while len(out) < n:
        faces = np.array([gen.choice(r, p=area[r] / area[r].sum()) for r in regions])
        if tips:
            centres = _points_on_faces(surface, faces, gen)
            out.append(fingertip_grasp(proximity, surface, "icr", faces, centres))
        elif result.coverage == "face":
            out.append(_grasp(surface, "icr", faces, _points_on_faces(surface, faces, gen)))
        else:
            out.append(_grasp(surface, "icr", faces, surface.points[faces]))
    return out


def sample_controls(
    surface, n: int, n_fingers: int = 7, rng=None, max_attempts: int = 1000, proximity=None
) -> list[SampledGrasp]:
    """Random grasps over the whole surface (uniform by area) that are not force closure.

    On a fingertip surface they are sphere centres anywhere on it (every one reachable), turned
    into contacts with ``proximity``.

    Raises
    ------
    icr.IcrError
        No grasp of zero quality found in ``max_attempts`` draws per control.
    """
    gen = as_rng(rng)
    cand = surface.candidates
    p = surface.mesh.area_faces[cand] / surface.mesh.area_faces[cand].sum()
    out = []
    for _ in range(n):
        for _ in range(max_attempts):
            faces = gen.choice(cand, size=n_fingers, replace=False, p=p)
            pts = _points_on_faces(surface, faces, gen)
            if surface.kind == "fingertip":
                # centres closer than a diameter are fingers overlapping: no grasp a hand makes
                gaps = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts))
                if gaps.min() < 2 * surface.finger_radius:
                    continue
                g = fingertip_grasp(proximity, surface, "control", faces, pts)
            else:
                g = _grasp(surface, "control", faces, pts)
            if g.quality == 0.0:
                out.append(g)
                break
        else:
            raise icr.IcrError(
                f"no random grasp without force closure in {max_attempts} draws; "
                "controls cannot be made for this object"
            )
    return out
