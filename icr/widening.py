"""The tolerance objective: the grasp whose regions a misplaced finger is least likely to leave.

Algorithm 2 drives contacts to extreme places (edges, ridges, narrow bumps): the quality is
highest there, but the regions grown around such a contact are slivers, and the contact sits at
their rim. A robot that places fingers with millimetres of error needs the opposite: for a
*given* required quality ``Q_r`` (the paper's ``alpha * Q`` of the locally optimal grasp), the
grasp and regions whose smallest positioning tolerance (:mod:`icr.positioning`) is largest.

Any force-closure grasp whose face quality is at least ``Q_r`` carries regions with that same
guarantee (Algorithm 3 with the level ``Q_r``: the zone argument of :mod:`icr.regions` holds for
any force-closure grasp), so the search may move among such grasps freely; each one it scores is
checked exactly, as Algorithm 3 checks any grasp. The search:

1. Starts: the locally optimal grasp of Algorithm 2, and further locally optimal grasps from
   other random starts (each is a different trade-off: different faces, different slack in the
   hull's facets).
2. Recentring, from each start: grow the regions at ``Q_r``, find each region's aim point (the
   point farthest from its boundary) and move the contact of the finger with the smallest
   tolerance to it, then the next finger, ... A move changes the hull, hence every zone; it is
   kept only if it keeps face quality >= ``Q_r`` and raises the smallest tolerance (then the
   mean, to break ties). Rounds repeat until no move helps.

Moving a contact into the middle of its region moves it away from the zone's boundary, where
the slack of the grasp's facets is largest; the new hull's facets pass through that contact,
so the zones shift with it. Recentring is a fixed-point search on this; the result is the best
grasp met, never worse than the start by construction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, check_range
from .grasp import Grasp, as_rng
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .positioning import AimPoints, aim_points
from .quality import hull_facets
from .regions import Regions, face_reach, grow_region
from .surface import ContactSurface

_MAX_ROUNDS = 12


@dataclass(frozen=True)
class Candidate:
    """One grasp scored by the tolerance objective."""

    grasp: Grasp
    regions: tuple[tuple[int, ...], ...]
    zone_normals: tuple[np.ndarray, ...]
    aims: AimPoints

    @property
    def score(self) -> tuple[float, float]:
        """(smallest tolerance, mean tolerance), compared lexicographically."""
        r = np.minimum(self.aims.radii, 1e9)
        return float(r.min()), float(r.mean())


@dataclass(frozen=True)
class WideningResult:
    """Outcome of :func:`widen_regions`.

    Attributes
    ----------
    grasp : Grasp
        The chosen grasp (its ``face_quality`` is at least ``regions.min_quality``).
    regions : Regions
        Its regions at the required quality.
    aims : AimPoints
        Aim points of the regions and the tolerance about each.
    start_tolerances : tuple of float
        Smallest tolerance of each start before recentring (the first is Algorithm 2's grasp).
    history : tuple of float
        Smallest tolerance after each accepted move, over all starts in order.
    evaluations : int
        Grasps scored.
    seconds : float
    """

    grasp: Grasp
    regions: Regions
    aims: AimPoints
    start_tolerances: tuple[float, ...]
    history: tuple[float, ...]
    evaluations: int
    seconds: float


def score_grasp(
    surface: ContactSurface,
    faces,
    min_quality: float,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Candidate | None:
    """Regions at ``min_quality`` of a grasp and their aim points, or None when the grasp's face
    quality is below ``min_quality`` (or it is not force closure)."""
    faces = np.asarray(faces, dtype=np.int64)
    if len(set(faces.tolist())) != len(faces) or not surface.valid[faces].all():
        return None
    facets = hull_facets(surface.wrenches[faces], tolerances)
    if facets is None or facets.quality <= 0:
        return None
    reach = face_reach(surface, facets.normals)
    incident = [facets.incident(i) for i in range(len(faces))]
    terms = [reach[f, inc].min() for f, inc in zip(faces, incident, strict=True) if inc.size]
    fq = float(min(terms, default=np.inf))
    if fq < min_quality:
        return None
    regions = []
    for i, seed in enumerate(faces):
        member = np.all(reach[:, incident[i]] >= min_quality, axis=1) & surface.valid
        member[seed] = True
        regions.append(grow_region(surface, int(seed), member))
    grasp = Grasp(tuple(int(f) for f in faces), facets.quality, fq)
    return Candidate(
        grasp,
        tuple(regions),
        tuple(facets.normals[inc] for inc in incident),
        aim_points(surface, regions),
    )


def _recentre(surface, start: Candidate, min_quality, tolerances, counter, history):
    best = start
    for _ in range(_MAX_ROUNDS):
        improved = False
        order = np.argsort(best.aims.radii, kind="stable")
        for i in order.tolist():
            target = int(best.aims.faces[i])
            if target == best.grasp.faces[i]:
                continue
            trial = np.array(best.grasp.faces)
            trial[i] = target
            counter[0] += 1
            cand = score_grasp(surface, trial, min_quality, tolerances)
            if cand is not None and cand.score > best.score:
                best = cand
                history.append(best.score[0])
                improved = True
                break  # the worst finger may have changed: start the round again
        if not improved:
            break
    return best


def widen_regions(
    surface: ContactSurface,
    starts,
    min_quality: float,
    *,
    coverage: str = "face",
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> WideningResult:
    """Among grasps of face quality at least ``min_quality``, the one whose regions have the
    largest smallest positioning tolerance (a local search from each start).

    Parameters
    ----------
    surface : ContactSurface
    starts : sequence of Grasp
        Force-closure grasps to start from; the first is the reference (Algorithm 2's). Starts
        whose face quality is below ``min_quality`` are skipped.
    min_quality : float
        The quality every grasp with one contact per region must keep, ``Q_r``.
    coverage : {"face"}
        Only face coverage states a positioning tolerance.

    Returns
    -------
    WideningResult

    Raises
    ------
    ParameterError
        ``coverage`` is not "face", ``min_quality`` not positive, no usable start.
    """
    t0 = time.perf_counter()
    if coverage != "face":
        raise ParameterError(
            f"the tolerance objective needs coverage='face' (a tolerance is only stated for "
            f"whole faces); got coverage={coverage!r}"
        )
    check_range("min_quality", min_quality, low=0, low_open=True)
    counter, history, start_tol = [0], [], []
    best = None
    for g in starts:
        counter[0] += 1
        cand = score_grasp(surface, g.faces, min_quality, tolerances)
        if cand is None:
            continue
        start_tol.append(cand.score[0])
        cand = _recentre(surface, cand, min_quality, tolerances, counter, history)
        if best is None or cand.score > best.score:
            best = cand
    if best is None:
        raise ParameterError(
            f"no start grasp has a face quality of at least min_quality={min_quality:.4g}"
        )
    regions = Regions(
        faces=best.regions,
        min_quality=float(min_quality),
        alpha=float("nan"),
        coverage="face",
        zone_normals=best.zone_normals,
        seconds=time.perf_counter() - t0,
    )
    return WideningResult(
        grasp=best.grasp,
        regions=regions,
        aims=best.aims,
        start_tolerances=tuple(start_tol),
        history=tuple(history),
        evaluations=counter[0],
        seconds=time.perf_counter() - t0,
    )


def extra_starts(surface, n_starts: int, rng, *, method="first", tolerances=DEFAULT_TOLERANCES):
    """``n_starts`` further locally optimal grasps (face objective) from random starts."""
    from .optimize import optimize_grasp
    from .search import find_force_closure_grasp

    check_range("n_starts", n_starts, low=0)
    gen = as_rng(rng)
    out = []
    for _ in range(int(n_starts)):
        s = find_force_closure_grasp(surface, n_fingers=7, rng=gen, tolerances=tolerances)
        o = optimize_grasp(
            surface, s.grasp, method=method, coverage="face", rng=gen, tolerances=tolerances
        )
        out.append(o.grasp)
    return out
