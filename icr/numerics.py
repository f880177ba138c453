"""Every numerical tolerance of the ICR core, in one place, each with what it means."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances. Wrenches are scaled (unit forces, torques divided by the torque
    length), so the quantities compared here are dimensionless and of order one.

    Attributes
    ----------
    degenerate_area : float
        A face whose area is below this fraction of the mean face area is degenerate: it has no
        reliable normal and never becomes a contact candidate.
    simplex_rank : float
        Seven wrenches whose 7x7 matrix ``[[w_0 ... w_6], [1 ... 1]]`` has a (Frobenius)
        condition number above 1 / simplex_rank span less than R^6: not force closure.
    barycentric : float
        The origin is strictly inside a simplex when each of its barycentric coordinates exceeds
        this; a candidate lies strictly beyond a facet when its coordinate is below minus this.
    improvement : float
        Algorithm 2 accepts a candidate only if it raises the quality by more than this fraction,
        so that rounding cannot make it cycle.
    no_closure_quality : float
        If no direction of wrench space has a contact wrench further than this along it, no grasp
        of the object can be force closure in any meaningful sense (an exact body of revolution:
        the torque about its axis vanishes). A grasp of quality 1e-5 resists a disturbance of a
        hundred-thousandth of its grip; the rounding of coordinates written with 8 decimals makes
        spurious torques of about 6e-7 on a 5 cm cone, which must not pass for a grasp.
    near_symmetry_rms : float
        An object whose contact wrenches have an area-weighted RMS below this along their weakest
        principal direction is nearly rotationally symmetric (see :mod:`icr.symmetry` for the
        measured values that place it), and its results carry a warning.
    replacement_pivot : float
        A candidate may replace a vertex of a simplex only if its barycentric coordinate for that
        vertex exceeds this in magnitude; smaller gives a (nearly) flat simplex.
    """

    degenerate_area: float = 1e-8
    simplex_rank: float = 1e-10
    barycentric: float = 1e-12
    improvement: float = 1e-9
    no_closure_quality: float = 1e-5
    near_symmetry_rms: float = 0.02
    replacement_pivot: float = 1e-9


DEFAULT_TOLERANCES = Tolerances()
