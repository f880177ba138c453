"""Algorithm 3 of the paper: grow the independent contact regions around an optimal grasp.

With ``Q`` the grasp's quality and ``Q_r = alpha * Q``, each hull facet ``f`` (outward unit
normal ``a_f``) gets a hyperplane ``a_f . x = Q_r`` parallel to it and tangent to the ball of
radius ``Q_r``. The search zone of finger ``i`` is ``S_i = {x : a_f . x >= Q_r for every facet f
that contains w_i}``. If every finger's wrench lies in its zone, the new hull still contains the
ball of radius ``Q_r``: for any unit ``u``, write it as a non-negative combination
``sum mu_f a_f`` of the normals of the facets at the vertex ``w_k`` that ``u`` maximises over the
old hull; then ``u . w'_k = sum mu_f a_f . w'_k >= Q_r sum mu_f >= Q_r`` since
``sum mu_f >= |u| = 1``. So every such grasp has quality at least ``Q_r``.

Each region grows breadth-first over edge neighbours from the grasp face, through faces whose
wrench lies in the zone. ``coverage="centroid"`` tests the face centroid (the paper);
``coverage="face"`` tests the wrenches of the three vertices with the face normal, so that every
point of every region face carries the guarantee (the zone is convex and the wrench is affine in
the point on a face).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .errors import NoForceClosureError, ParameterError, RegionError, check_range
from .grasp import Grasp
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .optimize import check_grasp_faces
from .quality import hull_facets
from .surface import ContactSurface

COVERAGES = ("centroid", "face")


@dataclass(frozen=True)
class Regions:
    """Independent contact regions of a grasp.

    Attributes
    ----------
    faces : tuple of tuple of int
        Face indices of each finger's region, in breadth-first order from the grasp face.
    min_quality : float
        ``Q_r = alpha * Q``: every grasp with one contact in each region has at least this quality.
        ``Q`` is the grasp's quality, or with ``coverage="face"`` its face quality (guaranteed
        wherever on its faces each finger touches, :func:`icr.quality.face_quality`).
    alpha : float
        Fraction of the grasp's quality that is guaranteed.
    coverage : str
        ``"centroid"`` (face centroids guaranteed) or ``"face"`` (every point of the faces).
    zone_normals : tuple of (m_i, 6) float arrays
        Outward unit normals ``a`` of each finger's zone: the zone is ``a . x >= min_quality``.
    seconds : float
        Wall time.
    """

    faces: tuple[tuple[int, ...], ...]
    min_quality: float
    alpha: float
    coverage: str
    zone_normals: tuple[np.ndarray, ...]
    seconds: float

    @property
    def sizes(self) -> tuple[int, ...]:
        """Number of faces in each region."""
        return tuple(len(r) for r in self.faces)

    @property
    def n_grasps(self) -> int:
        """Number of distinct guaranteed grasps: the product of the region sizes (exact)."""
        return math.prod(self.sizes)

    def in_zone(self, finger: int, wrenches) -> np.ndarray:
        """Whether wrenches ``(k, 6)`` lie in the zone of ``finger``, ``(k,) bool``."""
        return np.all(
            np.asarray(wrenches) @ self.zone_normals[finger].T >= self.min_quality, axis=-1
        )


def face_reach_of(surface: ContactSurface, faces, normals, *, estimate=False) -> np.ndarray:
    """Least reach of the given faces along each normal, ``(k, f) float``: the smallest
    ``a . w`` over each face's generators (:meth:`ContactSurface.generators`), so that every
    contact of the face reaches at least that far; ``estimate``: over the searches' estimate
    generators instead (:meth:`ContactSurface.estimate_generators`), which prove nothing."""
    faces = np.asarray(faces, dtype=np.int64)
    normals = np.asarray(normals, dtype=float)
    if faces.size == 0:
        return np.zeros((0, len(normals)))
    rows, begin = surface.generator_rows(faces, estimate=estimate)
    return np.minimum.reduceat(rows @ normals.T, begin, axis=0)


def grow_zone_regions(
    surface: ContactSurface, seeds, zone_normals, min_quality: float, *, membership="face"
) -> list[tuple[int, ...]]:
    """Algorithm 3's regions, grown ring by ring: for each finger, the faces reached from its
    seed over edge neighbours through faces in its zone (the seed first, then each ring of
    neighbours).

    A face's reach is computed only when the region reaches it: the regions of a grasp cover a
    few percent of a 25k-face surface, and the reach of every face along every zone normal was
    most of the tolerance search's time.

    Parameters
    ----------
    seeds : (k,) int
        The grasp's faces (always members of their regions).
    zone_normals : sequence of (m_i, 6) float
        The normals of the facets bounding each finger's zone.
    membership : {"face", "centroid", "core"}
        A face is in a zone when every one of its generators (every contact on it) is, or when
        its centroid's wrench is, or (an estimate) when its estimate generators are
        (:meth:`ContactSurface.estimate_generators`: on a fingertip surface as built, those of
        the face's core).
    """
    table = surface.neighbour_table
    valid = surface.valid
    out = []
    for seed, normals in zip(seeds, zone_normals, strict=True):
        normals = np.asarray(normals, dtype=float)
        seen = np.zeros(surface.n_faces, dtype=bool)
        seen[seed] = True
        stamp = np.zeros(surface.n_faces, dtype=np.int64)
        rings = [np.array([int(seed)])]
        frontier = rings[0]
        while frontier.size:
            near = table[frontier].ravel()
            near = near[near >= 0]
            near = near[~seen[near]]
            # distinct (each face's last occurrence kept), then in index order
            stamp[near] = np.arange(len(near))
            near = np.sort(near[stamp[near] == np.arange(len(near))])
            seen[near] = True
            near = near[valid[near]]
            if near.size and len(normals):  # a finger on no facet: its zone is everything
                if membership == "centroid":
                    reach = (surface.wrenches[near] @ normals.T).min(axis=1)
                else:
                    core = membership == "core"
                    reach = face_reach_of(surface, near, normals, estimate=core).min(axis=1)
                near = near[reach >= min_quality]
            frontier = near
            rings.append(frontier)
        out.append(tuple(int(f) for f in np.concatenate(rings)))
    return out


def zone_regions(surface, seeds, zone_normals, min_quality):
    """Regions grown from ``seeds`` in the given zones with the whole-face test, or None when a
    seed is not itself in its zone (a region's seed joins it untested)."""
    for seed, normals in zip(seeds, zone_normals, strict=True):
        if len(normals) and face_reach_of(surface, [seed], normals).min() < min_quality:
            return None
    return grow_zone_regions(surface, seeds, zone_normals, min_quality, membership="face")


def compute_regions(
    surface: ContactSurface,
    grasp: Grasp,
    *,
    alpha: float = 0.75,
    coverage: str = "centroid",
    min_quality: float | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Regions:
    """Independent contact regions around a force-closure grasp (Algorithm 3).

    Parameters
    ----------
    surface : ContactSurface
    grasp : Grasp
        A force-closure grasp, normally the locally optimal one of :func:`icr.optimize_grasp`.
    alpha : float in (0, 1]
        Guaranteed fraction of the grasp's quality.
    coverage : {"centroid", "face"}
        What the guarantee covers: face centroids (the paper) or every point of every face.
    min_quality : float, optional
        The guaranteed quality ``Q_r`` itself, instead of ``alpha * Q`` (at most ``Q``): how
        :func:`icr.widen_regions` keeps one required quality across grasps.

    Returns
    -------
    Regions

    Raises
    ------
    ParameterError
        ``alpha`` outside (0, 1], unknown ``coverage``, bad face indices.
    NoForceClosureError
        ``grasp`` is not force closure.
    RegionError
        With ``coverage="face"``, the grasp's face quality is not positive: its faces are too
        large for a guarantee at every point (optimise it with ``coverage="face"``).
    """
    t0 = time.perf_counter()
    check_range("alpha", alpha, low=0, low_open=True, high=1)
    if coverage not in COVERAGES:
        raise ParameterError(f"coverage must be one of {COVERAGES}; got {coverage!r}")
    faces = check_grasp_faces(surface, grasp.faces)
    facets = hull_facets(surface.wrenches[faces], tolerances)
    if facets is None or facets.quality <= 0:
        raise NoForceClosureError(f"grasp {faces.tolist()} is not force closure; it has no regions")

    incident = [facets.incident(i) for i in range(len(faces))]
    if coverage == "centroid":
        q = facets.quality
    else:  # the face quality, from the very numbers the membership test compares
        # a finger on no facet (an interior point of a hull of more than seven) is unconstrained
        reach = face_reach_of(surface, faces, facets.normals)  # (k, f)
        q = float(
            min(
                (reach[i, inc].min() for i, inc in enumerate(incident) if inc.size),
                default=np.inf,
            )
        )
        if q <= tolerances.no_closure_quality:  # no guarantee worth the name
            raise RegionError(
                f"the grasp's faces are too large for a guarantee at every point of them (face "
                f"quality {q:.3g}; compute_icr and 'icr regions' optimise for it with "
                "coverage='face'): use a finer mesh (subdivide it) or coverage='centroid'"
            )
    if min_quality is None:
        q_r = float(alpha) * q
    else:
        check_range("min_quality", min_quality, low=0, low_open=True)
        if min_quality > q * (1 + 1e-12):
            raise RegionError(
                f"min_quality {min_quality:.6g} is above the quality {q:.6g} that the grasp "
                "guarantees; no region can carry it"
            )
        q_r = float(min(min_quality, q))
    regions = grow_zone_regions(
        surface, faces, [facets.normals[inc] for inc in incident], q_r, membership=coverage
    )
    zone_normals = [facets.normals[inc] for inc in incident]
    return Regions(
        faces=tuple(regions),
        min_quality=q_r,
        alpha=float(alpha),
        coverage=coverage,
        zone_normals=tuple(zone_normals),
        seconds=time.perf_counter() - t0,
    )
