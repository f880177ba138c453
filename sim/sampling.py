"""Grasps drawn from an ICR result, and negative controls, with their exact analytic quality."""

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
    """

    kind: str
    faces: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    quality: float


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


def sample_region_grasps(surface, result, n: int, rng=None) -> list[SampledGrasp]:
    """Grasps with one contact per region of ``result``.

    With ``coverage="face"`` each contact is uniform by area on its region's faces (every such
    point carries the guarantee); with ``"centroid"`` it is a face centroid, faces drawn by area.
    """
    gen = as_rng(rng)
    regions = [np.asarray(r, dtype=np.int64) for r in result.regions]
    area = surface.mesh.area_faces
    out = []
    for _ in range(n):
        faces = np.array([gen.choice(r, p=area[r] / area[r].sum()) for r in regions])
        if result.coverage == "face":
            points = _points_on_faces(surface, faces, gen)
        else:
            points = surface.points[faces]
        out.append(_grasp(surface, "icr", faces, points))
    return out


def sample_controls(
    surface, n: int, n_fingers: int = 7, rng=None, max_attempts: int = 1000
) -> list[SampledGrasp]:
    """Random grasps over the whole surface (uniform by area) that are not force closure.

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
            g = _grasp(surface, "control", faces, _points_on_faces(surface, faces, gen))
            if g.quality == 0.0:
                out.append(g)
                break
        else:
            raise icr.IcrError(
                f"no random grasp without force closure in {max_attempts} draws; "
                "controls cannot be made for this object"
            )
    return out
