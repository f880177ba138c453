"""The grasp: one contact face per finger, and its quality."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError


@dataclass(frozen=True)
class Grasp:
    """A frictionless grasp on a contact surface.

    Attributes
    ----------
    faces : tuple of int
        Face index of each finger's contact (the face centroid is the contact point).
    quality : float
        Distance from the origin to the nearest facet of the hull of the primitive wrenches in the
        scaled wrench space; 0 when the grasp is not force closure.
    face_quality : float or None
        Quality guaranteed wherever on its faces each finger touches
        (:func:`icr.quality.face_quality`); set when the grasp was optimised for
        ``coverage="face"``.
    """

    faces: tuple[int, ...]
    quality: float
    face_quality: float | None = None

    @property
    def n_fingers(self) -> int:
        return len(self.faces)


def as_rng(rng) -> np.random.Generator:
    """A ``numpy.random.Generator`` from a Generator, an int seed or None (fresh entropy)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)):
        if rng is not None and rng < 0:
            raise ParameterError(f"seed must be a non-negative integer; got {rng}")
        return np.random.default_rng(rng)
    raise ParameterError(f"rng must be a numpy Generator, an int seed or None; got {rng!r}")


def check_n_fingers(n_fingers, n_candidates: int) -> int:
    """Validate a finger count against the surface's number of candidate faces."""
    if isinstance(n_fingers, bool) or not isinstance(n_fingers, int | np.integer) or n_fingers < 7:
        raise ParameterError(
            f"n_fingers must be an integer >= 7 (seven frictionless contacts are the fewest that "
            f"can hold a 3D object); got {n_fingers!r}"
        )
    if n_candidates < n_fingers:
        raise ParameterError(
            f"the mesh has {n_candidates} usable faces, fewer than n_fingers={n_fingers}; "
            + (
                "give a finer mesh or fewer fingers (at least 7)"
                if n_fingers > 7
                else "give a finer mesh, or use face coverage (--coverage face), which refines it"
            )
        )
    return int(n_fingers)
