"""Whether an object admits meaningful frictionless force closure at all.

Two measures on the contact wrenches of a surface:

- A rigorous upper bound on the quality of every grasp. If the ball of radius ``Q`` lies in
  ``CH(W)`` then, for every unit direction ``u``, some contact has ``u . w >= Q``; so
  ``min_u max_i u . w_i`` over any set of directions bounds the quality of every grasp. Along the
  principal directions of the area-weighted wrench matrix it is zero for a sphere, a cone or any
  exact body of revolution (the torque about the axis vanishes at every contact): no
  frictionless force-closure grasp exists.
- The root-mean-square (by area) of the wrenches along the weakest principal direction. It is
  small when the object is *nearly* rotationally symmetric: faceted spheres, cylinders, capsules
  and tori from trimesh measure 0.002 to 0.0195, while the knight measures 0.066, the YCB mug
  0.12, the soup-can scan 0.045 and the low-poly robosuite lemon and can 0.027 and 0.028. Below
  ``Tolerances.near_symmetry_rms`` (0.02) whatever quality a grasp reaches along that direction
  comes from flat facets or small surface detail, and the result carries a warning saying so:
  the facets may be real (a 1 x 1 x 30 cm square bar measures 0.011 as 12 triangles and 0.019
  refined, its four sides the facets of a very coarse cylinder) or an artefact of the mesh (a
  faceted round object).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .numerics import DEFAULT_TOLERANCES, Tolerances
from .surface import ContactSurface

_AXIS_NAMES = ("force x", "force y", "force z", "torque x", "torque y", "torque z")


def describe_direction(direction) -> str:
    """A wrench direction in words: its one or two largest components."""
    d = np.asarray(direction, dtype=float)
    order = np.argsort(-np.abs(d))[:2]
    return " ".join(f"{d[k]:+.2f} {_AXIS_NAMES[k]}" for k in order if abs(d[k]) > 0.05)


@dataclass(frozen=True)
class SymmetryReport:
    """How far a surface is from admitting no frictionless force closure.

    Attributes
    ----------
    quality_bound : float
        No grasp of the surface's candidate faces has a quality above this.
    bound_direction : (6,) float
        Unit wrench direction along which no contact wrench reaches further than the bound.
    weak_rms : float
        Area-weighted RMS of the contact wrenches along ``weak_direction``.
    weak_direction : (6,) float
        Principal direction of the area-weighted wrench matrix with the smallest singular value.
    """

    quality_bound: float
    bound_direction: np.ndarray
    weak_rms: float
    weak_direction: np.ndarray

    def admits_force_closure(self, tolerances: Tolerances = DEFAULT_TOLERANCES) -> bool:
        return self.quality_bound > tolerances.no_closure_quality

    def near_symmetric(self, tolerances: Tolerances = DEFAULT_TOLERANCES) -> bool:
        return self.weak_rms < tolerances.near_symmetry_rms

    def warning(self) -> str:
        return (
            f"object is nearly rotationally symmetric: the contact wrenches along "
            f"[{describe_direction(self.weak_direction)}] have RMS {self.weak_rms:.2g} (< 0.02), "
            "so the quality against that wrench comes from flat facets or small surface detail; "
            "trust this grasp and its regions on the real object only if it has them too (a "
            "square bar does; a round object modelled with facets does not)"
        )


def assess_symmetry(surface: ContactSurface) -> SymmetryReport:
    """Quality bound and weakest direction of a surface's candidate wrenches."""
    cand = surface.candidates
    w = surface.candidate_affine[:6]  # (6, c)
    area = surface.mesh.area_faces[cand]
    # principal directions from the 6x6 weighted Gram matrix: one pass over the faces
    eigval, eigvec = np.linalg.eigh((w * area[None, :]) @ w.T)
    sv = np.sqrt(np.maximum(eigval[::-1], 0.0))
    vt = eigvec[:, ::-1].T
    directions = np.vstack([vt, -vt, np.eye(6), -np.eye(6)])
    reach = (directions @ w).max(axis=1)
    k = int(np.argmin(reach))
    return SymmetryReport(
        quality_bound=float(max(reach[k], 0.0)),
        bound_direction=directions[k],
        weak_rms=float(sv[-1] / np.sqrt(area.sum())),
        weak_direction=vt[-1],
    )
