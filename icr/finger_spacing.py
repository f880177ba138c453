"""Fingertips that do not overlap: which grasp moves keep spherical fingertips apart.

Two fingertips of radius ``r`` centred at ``x`` and ``y`` on the surface of centres overlap
when ``|x - y| < 2 r``: no hand can place them both. Algorithm 2 knows nothing of this and on a
small object may put two contacts side by side (on ``models/box.obj`` with 8 mm fingertips,
seed 0, two centres 7.25 mm apart, under the 16 mm needed). Such an optimum is searched for
again (:func:`icr.optimize_grasp`) with restricted moves (:class:`Spacing`): a move may not
bring the least distance between the grasp's centres below ``2 r``, nor below what it already
is when the grasp starts closer (a start from Algorithm 1 is not spaced; moves may mend it,
never worsen it). The paper's unrestricted moves are kept wherever their optimum is spaced:
restricting every run changes the path, and so the optimum, where no restriction was needed.
Point contacts have no size and no restriction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import cdist, pdist


@dataclass(frozen=True)
class Spacing:
    """The fingertip centres of a surface's faces (their centroids) and the least distance
    ``gap = 2 r`` between two of a grasp's."""

    points: np.ndarray
    gap: float

    @classmethod
    def of(cls, surface) -> Spacing | None:
        """The spacing of a surface of fingertip centres; None for point contacts."""
        if surface.kind != "fingertip" or not surface.finger_radius > 0:
            return None
        return cls(np.asarray(surface.points, dtype=float), 2.0 * float(surface.finger_radius))

    def least(self, faces) -> float:
        """The least distance between the centres of a grasp's faces."""
        return float(pdist(self.points[np.asarray(faces, dtype=np.int64)]).min())

    def spaced(self, faces) -> bool:
        """Whether no two of the grasp's fingertips overlap."""
        return self.least(faces) >= self.gap

    def allowed(self, candidates, faces, replaced) -> np.ndarray:
        """``(c, m) bool``: may candidate face ``candidates[a]`` replace the grasp's finger
        ``replaced[b]``? Yes when its centre is at least ``min(gap, least(faces))`` from every
        other finger's."""
        faces = np.asarray(faces, dtype=np.int64)
        need = min(self.gap, self.least(faces))
        d = cdist(self.points[np.asarray(candidates, dtype=np.int64)], self.points[faces])
        out = np.empty((d.shape[0], len(replaced)), dtype=bool)
        for b, i in enumerate(np.asarray(replaced, dtype=np.int64)):
            others = np.delete(d, i, axis=1)
            out[:, b] = others.min(axis=1) >= need
        return out
