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
2. From each start, a swap search (Algorithm 2's moves) on the tolerance linearised about the
   contacts (:func:`linear_tolerance`), whose end grasp is a further candidate.
3. Recentring, from each candidate: estimate the regions at ``Q_r``, find each region's aim
   point (the point farthest from its boundary) and move the contact of the finger with the
   smallest tolerance to it, then the next finger, ... A move changes the hull, hence every
   zone; it is kept only if it stays feasible and raises the smallest tolerance (then the
   mean, to break ties). Rounds repeat until no move helps.
4. The search compares estimates (:func:`_estimate`); its best few grasps and Algorithm 2's
   are then measured exactly on faces split about their regions (:func:`certify_many`),
   the widest is kept (:func:`certify_best`), never narrower than Algorithm 2's, and its
   regions are grown further by splitting the faces just outside them
   (:func:`refine_boundary`).
5. Its zones are then fitted to its regions (:func:`fit_zones`, :mod:`icr.zone_fit`): seven
   normals that positively span ``R^6`` bound the seven zones in place of the hull's facets,
   so that a region whose zone was tight grows on the slack of the others; the regions are
   grown again in them and their boundaries split again. Kept when it widens them.

Moving a contact into the middle of its region moves it away from the zone's boundary, where
the slack of the grasp's facets is largest; the new hull's facets pass through that contact,
so the zones shift with it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .arrays import distinct
from .errors import ParameterError, check_range
from .grasp import Grasp, as_rng
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .positioning import AimPoints, aim_points
from .progress import report, within
from .quality import face_quality, hull_facets
from .regions import Regions, face_reach_of, grow_zone_regions, zone_regions
from .surface import ContactSurface

_MAX_ROUNDS = 12
_BLOCK = 256  # candidates scored at once by the linearised search
_MAX_SWAPS = 100  # improvements allowed to the linearised search
_SWAP_POOL = 4096  # random candidates it scores per improvement (a full scan costs 7x more
# on a 26k-face fingertip surface and found no better grasp on the box, knight and mug)
_CERTIFIED = 3  # best grasps of the search measured exactly at the end
BOUNDARY_LEVELS = 3  # further splits of the faces just outside certified regions, at most
_PRE_FIT_LEVELS = 1  # boundary splits of each certified grasp's regions before fitting
_FIT_FINALS = 2  # the widest fitted regions whose boundaries are then split further
_LEVEL_GAIN = 0.01  # ... while each raises the smallest tolerance by more than this fraction
_REFITS = 2  # further fits of the widest fitted regions' zones, at most, ...
_REFIT_LEVELS = 2  # ... each followed by this many boundary splits, at most

EFFORTS = ("full", "quick")
"""How much of the certification the tolerance objective runs: ``"full"``, or ``"quick"``
without the further fits of the zones about the widest fitted regions and their aim points
(:func:`_refit`, :func:`_polished`), whose regions the full effort keeps only where wider: it
is never narrower than the quick one. Measured with 8 mm fingertips at alpha 0.5, seed 0, 2 cores
(``scripts/tolerance_table.py --effort``, surface and objective, full / quick): the YCB mug
2.42 / 1.99 mm in 26.4 / 8.7 s; banana 3.09 / 2.57 mm, 20.2 / 8.2 s; power drill 3.10 / 2.93
mm, 16.2 / 8.5 s; cracker box 3.40 / 3.25 mm, 14.5 / 9.0 s; the knight with 4 mm fingertips
1.33 / 1.26 mm, 17.3 / 12.2 s: 1.4 to 3 times faster, 1 to 18 % narrower (two table runs, one
after the other)."""


def check_effort(effort: str) -> None:
    """Refuse an effort that is not one of :data:`EFFORTS`, naming them."""
    if effort not in EFFORTS:
        raise ParameterError(f"effort must be one of {EFFORTS}; got {effort!r}")


@dataclass(frozen=True)
class Candidate:
    """One grasp scored by the tolerance objective."""

    grasp: Grasp
    regions: tuple[tuple[int, ...], ...]
    zone_normals: tuple[np.ndarray, ...]
    aims: AimPoints

    @property
    def score(self) -> tuple[float, float]:
        """(smallest tolerance, fingertips' clearance included; mean distance of the aim
        points to their regions' boundaries), compared lexicographically."""
        return min(self.aims.min_radius, 1e9), float(np.minimum(self.aims.radii, 1e9).mean())


@dataclass(frozen=True)
class WideningResult:
    """Outcome of :func:`widen_regions`.

    Attributes
    ----------
    grasp : Grasp
        The grasp with the widest estimated regions.
    start_tolerances : tuple of float
        Smallest tolerance of each start before recentring (the first is Algorithm 2's grasp).
    history : tuple of float
        Smallest tolerance after each accepted move, over all starts in order.
    evaluations : int
        Grasps scored.
    seconds : float
    ranked : tuple of Grasp
        The best few grasps met, best first by the estimate, for exact measurement.
    starts : tuple of Grasp
        The grasps the search started from, Algorithm 2's first.
    """

    grasp: Grasp
    start_tolerances: tuple[float, ...]
    history: tuple[float, ...]
    evaluations: int
    seconds: float
    ranked: tuple[Grasp, ...] = ()
    starts: tuple[Grasp, ...] = ()


def score_grasp(
    surface: ContactSurface,
    faces,
    min_quality: float,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    *,
    membership: str = "face",
    feasible: str = "face",
) -> Candidate | None:
    """Regions at ``min_quality`` of a grasp and their aim points, or None when the grasp's face
    quality is below ``min_quality`` (or it is not force closure).

    ``membership="face"`` grows the certified regions (every point of a face in the zone);
    ``"centroid"`` admits a face by its centroid's contact, an estimate of the regions'
    true extent that whole faces cut by a zone boundary would otherwise understate by up to a
    face: the search compares grasps with it, and :func:`certify_regions` measures the one it
    keeps exactly; ``"core"`` by its estimate generators (on a fingertip surface as built,
    those of its core, and the face quality too). ``feasible="face"`` refuses grasps whose
    face quality is below ``min_quality``; ``"centroid"`` only those whose quality is (the
    face quality of a fingertip surface's cores is an estimate; certification decides);
    ``"any"`` none."""
    faces = np.asarray(faces, dtype=np.int64)
    if len(set(faces.tolist())) != len(faces) or not surface.valid[faces].all():
        return None
    facets = hull_facets(surface.wrenches[faces], tolerances)
    if facets is None or facets.quality <= 0:
        return None
    estimate = membership == "core"
    gens = surface.estimate_generators(faces) if estimate else surface.generators(faces)
    fq = face_quality(facets, gens)
    if feasible == "face" and fq < min_quality:
        return None
    if feasible == "centroid" and facets.quality < min_quality:
        return None
    incident = [facets.incident(i) for i in range(len(faces))]
    regions = grow_zone_regions(
        surface,
        faces,
        [facets.normals[inc] for inc in incident],
        min_quality,
        membership=membership,
    )
    grasp = Grasp(tuple(int(f) for f in faces), facets.quality, fq)
    return Candidate(
        grasp,
        tuple(regions),
        tuple(facets.normals[inc] for inc in incident),
        aim_points(surface, regions, within_faces=False),
    )


def linear_tolerance(inverse, jacobians, min_quality) -> np.ndarray:
    """The linearised tolerance of seven-finger grasps (vectorised over leading axes).

    About a contact ``p`` the wrench is ``w(p + E u) ~ w(p) + J u`` (:attr:`ContactSurface.
    wrench_jacobians`), so over the disc of radius ``rho`` about it ``a . w`` is least at
    ``a . w(p) - rho |J^T a|``. Finger ``k`` lies on every facet ``j != k`` of the simplex
    (``a_j . w_k = d_j``), so its zone at ``Q_r`` holds that whole disc while
    ``rho <= (d_j - Q_r) / |J_k^T a_j|``; the smallest over the facets and fingers is the
    tolerance to first order. On a flat patch ``J`` only moves the torque and this is exact
    (``|J^T a| = |n x a_T| / lambda``); where the normal turns (a cylinder of fingertip centres
    around an object edge, the facets of a scan) it also counts the turning, which is what
    limits a region there. It is only the search's guide: every grasp it proposes is then
    scored exactly (regions grown and measured, :func:`score_grasp`).

    Parameters
    ----------
    inverse : (..., 7, 7) float
        Barycentric matrices.
    jacobians : (..., 7, 6, 2) float
        Wrench Jacobians of the contacts' faces.
    min_quality : float

    Returns
    -------
    rho : (...) float, metres
        Negative when a facet is nearer the origin than ``Q_r``.
    """
    g = inverse[..., :6]
    h = inverse[..., 6]
    norm = np.linalg.norm(g, axis=-1)
    d = h / norm  # (..., 7) facet distances
    a = g / norm[..., None]  # (..., 7 facets, 6), up to sign
    # (..., 7 facets, 6) @ (..., 6, 7 fingers x 2): batched matmul, several times einsum's speed
    jac = np.moveaxis(jacobians, -3, -2)  # (..., 6, 7, 2)
    flat = jac.reshape(*jac.shape[:-2], jac.shape[-2] * jac.shape[-1])
    proj = (a @ flat).reshape(*a.shape[:-1], jac.shape[-2], jac.shape[-1])  # (..., j, k, 2)
    sens = np.sqrt(np.sum(proj * proj, axis=-1))
    slack = np.broadcast_to(d[..., :, None] - min_quality, sens.shape)  # (..., facet j, finger k)
    val = slack / np.maximum(sens, 1e-12)
    val = np.where(slack < 0, slack * 1e6, val)  # infeasible: ranked by how far
    eye = np.eye(7, dtype=bool)
    val = np.where(eye, np.inf, val)  # finger j is not on facet j
    return val.min(axis=(-2, -1))


def _linear_search(surface, faces, min_quality, rng, tolerances):
    """Swap search (Algorithm 2's moves, first improvement in random order) on the
    linearised tolerance, from a force-closure grasp; returns the faces reached."""
    from .quality import simplex_inverse

    cand = surface.candidates
    affine = surface.candidate_affine
    jac_all = surface.wrench_jacobians
    faces = np.array(faces, dtype=np.int64)
    inv = simplex_inverse(surface.wrenches[faces], tolerances)
    if inv is None:
        return faces
    value = float(linear_tolerance(inv, jac_all[faces], min_quality))
    for _ in range(_MAX_SWAPS):
        order = rng.permutation(len(cand))[:_SWAP_POOL]
        order = order[~np.isin(cand[order], faces)]
        move = None
        for start in range(0, len(order), _BLOCK):
            block = order[start : start + _BLOCK]
            z = (inv @ affine[:, block]).T  # (c, 7)
            best = (value * (1 + 1e-9) + 1e-15, None)
            for i in range(7):
                zi = z[:, i]
                ok = zi > tolerances.replacement_pivot
                zi = np.where(ok, zi, 1.0)
                ratio = z / zi[:, None]
                ratio[:, i] = 0.0
                new = inv[None] - ratio[:, :, None] * inv[i][None, None, :]
                new[:, i] = inv[i][None, :] / zi[:, None]
                ok &= np.all(new[:, :, 6] > tolerances.barycentric, axis=1)
                jac = np.broadcast_to(jac_all[faces], (len(block), 7, 6, 2)).copy()
                jac[:, i] = jac_all[cand[block]]
                rho = linear_tolerance(new, jac, min_quality)
                rho = np.where(ok, rho, -np.inf)
                k = int(np.argmax(rho))
                if rho[k] > best[0]:
                    best = (float(rho[k]), (int(block[k]), i))
            if best[1] is not None:
                move = best
                break
        if move is None:
            break
        trial = faces.copy()
        trial[move[1][1]] = cand[move[1][0]]
        new_inv = simplex_inverse(surface.wrenches[trial], tolerances)
        if new_inv is None:
            break
        faces, inv = trial, new_inv
        value = float(linear_tolerance(inv, jac_all[faces], min_quality))
    return faces


def _estimate(surface, faces, min_quality, tolerances) -> Candidate | None:
    """The search's estimate of a grasp's regions. On flat faces regions are admitted by their
    centroids (whole faces would understate them by up to a face) and grasps by their face
    quality; on a fingertip surface by the contact sets of the faces' cores (a centroid alone
    ignores how far the contact normal turns under a face) and by their quality (the cores'
    face quality is itself an estimate: certification decides)."""
    tips = surface.touched is not None
    return score_grasp(
        surface,
        faces,
        min_quality,
        tolerances,
        membership="core" if tips else "centroid",
        feasible="centroid" if tips else "face",
    )


def certified_face_quality(
    surface, grasp: Grasp, levels: int, tolerances=DEFAULT_TOLERANCES
) -> float:
    """Face quality of a grasp whose faces are split ``levels`` times and sampled again (pieces
    of a face whose samples all touched one feature take it over; on a fingertip surface the
    children's contact sets are the certification's, as in
    :func:`certify_regions`); ``-inf`` if its wrenches span less than R^6."""
    fine, _, central = surface.subdivided(np.asarray(grasp.faces), levels)
    faces = central[np.asarray(grasp.faces)]
    facets = hull_facets(fine.wrenches[faces], tolerances)
    if facets is None:
        return -np.inf
    return float(face_quality(facets, fine.generators(faces)))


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
            cand = _estimate(surface, trial, min_quality, tolerances)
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
    rng=0,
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
    rng : numpy.random.Generator, int or None
        Candidate order of the linearised search (:func:`linear_tolerance`), whose end grasp
        from each start is recentred as well as the start itself.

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
    kept = []
    gen = as_rng(rng)
    for g in starts:
        counter[0] += 1
        first = _estimate(surface, g.faces, min_quality, tolerances)
        if first is None:
            continue
        start_tol.append(first.score[0])
        tried = [first]
        if len(g.faces) == 7:
            moved = _linear_search(surface, g.faces, min_quality, gen, tolerances)
            counter[0] += 1
            cand = _estimate(surface, moved, min_quality, tolerances)
            if cand is not None:
                tried.append(cand)
        for cand in tried:
            cand = _recentre(surface, cand, min_quality, tolerances, counter, history)
            kept.append(cand)
            if best is None or cand.score > best.score:
                best = cand
    if best is None:
        raise ParameterError(
            f"no start grasp has a face quality of at least min_quality={min_quality:.4g}"
        )
    ranked, seen = [], set()
    for c in sorted(kept, key=lambda c: c.score, reverse=True):
        if c.grasp.faces not in seen:
            seen.add(c.grasp.faces)
            ranked.append(c.grasp)
    return WideningResult(
        grasp=best.grasp,
        start_tolerances=tuple(start_tol),
        history=tuple(history),
        evaluations=counter[0],
        seconds=time.perf_counter() - t0,
        ranked=tuple(ranked[:_CERTIFIED]),
        starts=tuple(starts),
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
        # starting points of the search, not results: the paper's moves, fingertips unspaced
        o = optimize_grasp(
            surface,
            s.grasp,
            method=method,
            coverage="face",
            rng=gen,
            tolerances=tolerances,
            spaced=False,
        )
        out.append(o.grasp)
    return out


def tolerance_tradeoff(
    pipeline,
    *,
    alphas,
    n_starts: int | None = None,
    seed=0,
    levels: int = 2,
    effort: str | None = None,
    stage=None,
):
    """Guaranteed tolerance against ``Q_r``: for each alpha, the smallest tolerance of the
    certified regions of Algorithm 2's grasp (objective "quality") and of the widest grasp the
    tolerance objective finds (objective "tolerance"), both at ``Q_r = alpha * Q``.

    Parameters
    ----------
    pipeline : icr.Pipeline
        A run with face coverage: its searched surface, Algorithm 2's grasp and ``Q``.
    alphas : sequence of float in (0, 1]
    n_starts : int, optional
        Further random starts, made once and shared by every alpha. By default those of the
        pipeline's own tolerance objective, whose result is then the row at its alpha (another
        set of starts gave another width: on the YCB mug, 8 mm fingertips, 2.19 mm at the
        pipeline's alpha 0.5 beside its 1.97), else 2.
    seed : int
    levels : int
        Splits of the faces about the regions when they are measured.
    effort : {"full", "quick"}, optional
        Of the tolerance objective's certification (:data:`EFFORTS`); by default the
        pipeline's own, else "full".
    stage : callable, optional
        Called with the name of each step as it starts (the alpha, then the certification's).

    Returns
    -------
    rows : list of dict
        ``alpha, min_quality, quality_tolerance_m, tolerance_m, seconds`` (tolerances None
        when unbounded), and ``quality_tolerance_alpha``, ``tolerance_alpha``: whose regions
        give each tolerance (:func:`_never_narrower`): a row's own alpha, or a higher one
        whose regions were wider.
    """
    surface = pipeline.searched if pipeline.searched is not None else pipeline.surface
    grasp = pipeline.optimization.grasp
    r = pipeline.result
    q = r.quality
    gen = np.random.default_rng([seed, 7])
    if effort is None:
        effort = r.history.get("effort", "full")
    check_effort(effort)  # before the starts' searches
    own = n_starts is None and pipeline.widening is not None and pipeline.widening.starts
    if own:
        starts = list(pipeline.widening.starts)
    else:
        report(stage, "trade-off: Algorithm 2 from further starts")
        starts = [grasp, *extra_starts(surface, 2 if n_starts is None else n_starts, gen)]
    rows = []
    for alpha in alphas:
        check_range("alpha", alpha, low=0, low_open=True, high=1)
        if own and float(alpha) == r.alpha:  # the pipeline's own run
            t = r.timings_s
            rows.append(
                {
                    "alpha": float(alpha),
                    "min_quality": r.min_quality,
                    "quality_tolerance_m": r.history["certified_tolerance_m"]["algorithm_2"],
                    "tolerance_m": r.tolerance["min_m"],
                    "seconds": t.get("tolerance_search", 0.0) + t.get("certification", 0.0),
                }
            )
            continue
        t0 = time.perf_counter()
        q_r = float(alpha) * q
        here = within(stage, f"trade-off at alpha {float(alpha):g}")
        report(here, "search")
        wide = widen_regions(surface, starts, q_r, rng=gen)
        best, ref = certify_best(
            surface,
            grasp,
            wide.ranked,
            q_r,
            levels,
            alpha,
            DEFAULT_TOLERANCES,
            fit=True,
            refit=effort == "full",
            stage=here,
        )
        if best.surface.kind == "fingertip":  # as the run's own regions are
            report(here, "fingertips kept apart")
            best, _ = kept_apart(best)
        plain, widest = ref.aims.min_radius, best.aims.min_radius
        rows.append(
            {
                "alpha": float(alpha),
                "min_quality": q_r,
                "quality_tolerance_m": plain if np.isfinite(plain) else None,
                "tolerance_m": widest if np.isfinite(widest) else None,
                "seconds": time.perf_counter() - t0,
            }
        )
    return _never_narrower(rows)


def _never_narrower(rows):
    """The rows with each tolerance at least that of every row of higher ``Q_r``: regions that
    guarantee a quality guarantee every lower one, so the regions found at a higher alpha are
    regions for a lower one too. Each search finds its own grasp, and one at a lower alpha
    may end narrower (the YCB mug, 8 mm fingertips, quick effort: 4.46 mm at alpha 0.1 and
    3.32 at 0.05); a trade-off narrowing as less is asked of it misstates what the object
    allows. ``*_alpha`` names the alpha whose regions give the row's value."""
    order = sorted(range(len(rows)), key=lambda i: -rows[i]["min_quality"])
    out = [dict(r) for r in rows]
    for key, named in (
        ("quality_tolerance_m", "quality_tolerance_alpha"),
        ("tolerance_m", "tolerance_alpha"),
    ):
        best, source = -np.inf, None
        for i in order:
            own = np.inf if out[i][key] is None else out[i][key]
            if own >= best:
                best, source = own, out[i]["alpha"]
            out[i][key] = None if not np.isfinite(best) else float(best)
            out[i][named] = source
    return out


@dataclass(frozen=True)
class Certified:
    """Regions measured exactly on a surface refined about their boundaries."""

    surface: ContactSurface
    grasp: Grasp
    regions: Regions
    aims: AimPoints
    central: np.ndarray
    zones: str = "hull"  # "hull": the grasp's facets bound the zones; "fitted": icr.zone_fit
    hull_tolerance: float = float("nan")  # with "fitted": the smallest tolerance before

    def moved(self, grasp: Grasp) -> Grasp:
        """Another grasp of the coarse surface on the refined one (the same points): its faces
        must have been kept whole-centred (``keep``)."""
        if (self.central[np.asarray(grasp.faces)] < 0).any():
            raise ValueError("a face of the grasp was bisected: pass its faces as keep")
        return Grasp(
            tuple(int(self.central[f]) for f in grasp.faces), grasp.quality, grasp.face_quality
        )


def certify_regions(
    surface: ContactSurface,
    grasp: Grasp,
    min_quality: float,
    *,
    levels: int = 2,
    rings: int = 2,
    boundary_levels: int = BOUNDARY_LEVELS,
    keep=(),
    alpha: float = float("nan"),
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Certified:
    """The regions of ``grasp`` at ``min_quality`` (face coverage), with their boundaries
    followed inside faces: the faces of the regions' estimate (centroid membership) and
    ``rings`` rings of neighbours around them are split ``levels`` times
    (:meth:`ContactSurface.subdivided`), the grasp moves to the central children of its faces
    (the same points, so the same wrenches and hull), and the regions are grown there with the
    whole-face test of Algorithm 3 and measured (:func:`icr.aim_points`); then
    ``boundary_levels`` boundary splits (:func:`refine_boundary`). ``keep``: further faces
    whose centroids must stay faces' centroids (:meth:`Certified.moved` maps them).
    """
    from .errors import RegionError

    (cert,) = certify_many(
        surface,
        [grasp],
        min_quality,
        levels=levels,
        rings=rings,
        keep=keep,
        alpha=alpha,
        tolerances=tolerances,
    )
    if isinstance(cert, RegionError):
        raise cert
    if levels > 0 and boundary_levels > 0:
        cert = refine_boundary(cert, boundary_levels, keep=keep)
    return cert


def certify_many(
    surface: ContactSurface,
    grasps,
    min_quality: float,
    *,
    levels: int = 2,
    rings: int = 2,
    keep=(),
    alpha: float = float("nan"),
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> list:
    """:func:`certify_regions` (without the boundary splits) of several grasps on one surface,
    split once about all their regions' estimates: a list of :class:`Certified`, or of the
    :class:`RegionError` a grasp's regions raised, in order. The grasps' faces keep their
    centroids."""
    from scipy.sparse import identity

    from .errors import RegionError
    from .regions import compute_regions

    # the band is cut from the widest estimates (centroids, whatever the face quality)
    band = np.zeros(surface.n_faces, dtype=bool)
    for grasp in grasps:
        estimate = score_grasp(
            surface, grasp.faces, min_quality, tolerances, membership="centroid", feasible="any"
        )
        if estimate is not None:
            band[np.concatenate([np.asarray(r) for r in estimate.regions])] = True
    if levels == 0 or not band.any():
        fine, central = surface, np.arange(surface.n_faces)
    else:
        step = surface.neighbours + identity(surface.n_faces, dtype=np.int8, format="csr")
        for _ in range(rings):
            band = (step @ band.astype(np.int8)) > 0
        held = np.concatenate(
            [np.asarray(keep, dtype=np.int64)] + [np.asarray(g.faces) for g in grasps]
        )
        fine, _, central = surface.subdivided(np.flatnonzero(band), levels, keep=held)
    out = []
    for grasp in grasps:
        g = Grasp(tuple(int(central[f]) for f in grasp.faces), grasp.quality, grasp.face_quality)
        try:
            regions = compute_regions(
                fine, g, coverage="face", min_quality=min_quality, alpha=1.0, tolerances=tolerances
            )
        except RegionError as exc:
            out.append(exc)
            continue
        regions = Regions(
            regions.faces, regions.min_quality, alpha, "face", regions.zone_normals, regions.seconds
        )
        out.append(
            Certified(
                fine, g, regions, aim_points(fine, regions.faces, within_faces=False), central
            )
        )
    return out


def refine_boundary(cert: Certified, levels: int = BOUNDARY_LEVELS, *, keep=()) -> Certified:
    """Certified regions grown further: ``levels`` times, the faces just outside the regions
    are split once more (conforming, :meth:`ContactSurface.subdivided`) and the regions grown
    again with the same zones (the grasp's faces keep their centroids, so the hull is the same).

    A face cut by a zone's boundary fails whole; its children on the zone's side pass, and
    where a face failed only because its contact normals spread too far (a fingertip rolling
    over a vertex of a scan turns its normal by ``h / r`` across a face of size ``h``), so may
    the next ring's. On the YCB mug (8 mm fingertips, alpha 0.5) 0, 2, 4 and 6 levels gave
    0.97, 1.51, 1.68 and 1.71 mm. The splits stop once one raises the smallest tolerance by
    less than 1 % (on the box's flat faces, with point contacts, the first gives 7.13 -> 7.50 mm
    and the next ones nothing but faces). ``keep``: faces of the coarse surface whose centroid must
    stay a face's centroid (:attr:`Certified.central` maps them)."""
    held_coarse = np.asarray(keep, dtype=np.int64)
    for _ in range(int(levels)):
        fine, g, regions, central = cert.surface, cert.grasp, cert.regions, cert.central
        inside = np.zeros(fine.n_faces, dtype=bool)
        inside[np.concatenate([np.asarray(r, dtype=np.int64) for r in regions.faces])] = True
        rings = []
        for region, normals in zip(regions.faces, regions.zone_normals, strict=True):
            here = np.zeros(fine.n_faces, dtype=bool)
            here[np.asarray(region, dtype=np.int64)] = True
            ring = np.flatnonzero(((fine.neighbours @ here.astype(np.int8)) > 0) & ~inside)
            # only faces with a contact in the zone (a generator, or the centroid's) can have
            # children that pass; the others are left whole
            rows, begin = fine.generator_rows(ring)
            passing = (rows @ normals.T >= regions.min_quality).all(axis=1)
            some = np.logical_or.reduceat(passing, begin) if ring.size else passing[:0]
            some |= (fine.wrenches[ring] @ normals.T >= regions.min_quality).all(axis=1)
            rings.append(ring[some & fine.valid[ring]])
        ring = distinct(np.concatenate(rings))
        if ring.size == 0:
            break
        held = np.concatenate([np.asarray(g.faces, dtype=np.int64), central[held_coarse]])
        fine, _, step = fine.subdivided(ring, 1, keep=held[held >= 0])
        central = np.where(central >= 0, step[np.maximum(central, 0)], -1)
        g = Grasp(tuple(int(step[f]) for f in g.faces), g.quality, g.face_quality)
        t0 = time.perf_counter()
        grown = zone_regions(fine, g.faces, regions.zone_normals, regions.min_quality)
        if grown is None:  # a seed's child left its zone: keep the coarser surface
            break
        regions = Regions(
            tuple(grown),
            regions.min_quality,
            cert.regions.alpha,
            "face",
            regions.zone_normals,
            regions.seconds + time.perf_counter() - t0,
        )
        finer = replace(
            cert,
            surface=fine,
            grasp=g,
            regions=regions,
            aims=aim_points(fine, regions.faces, within_faces=False),
            central=central,
        )
        if not finer.aims.min_radius > cert.aims.min_radius * (1 + _LEVEL_GAIN):
            break  # the smallest tolerance no longer grows: keep the smaller surface
        cert = finer
    return cert


def fit_zones(
    cert: Certified, tolerances: Tolerances = DEFAULT_TOLERANCES, *, within_faces: bool = False
) -> Certified:
    """Certified seven-finger regions widened in zones fitted to them (:mod:`icr.zone_fit`), on
    the same surface; ``cert`` itself when fitting does not widen them. The grasp becomes the
    faces the fitted regions grew from (the previous aim points' faces), with its quality and,
    as its face quality, the least reach of its faces' contacts in their fitted zones (at least
    ``Q_r``). ``within_faces``: ``cert``'s aim points were searched within faces, and so are
    the fitted regions' (:func:`icr.aim_points`)."""
    from .quality import grasp_quality
    from .zone_fit import widen_by_fitting

    t0 = time.perf_counter()
    q_r = cert.regions.min_quality
    if len(cert.grasp.faces) != 7:  # a fan has seven zones
        return cert
    fitted = widen_by_fitting(cert.surface, cert.aims, q_r, within_faces=within_faces)
    if fitted is None:
        return cert
    zones = tuple(fitted.fan.zones())
    seeds = np.asarray(fitted.seeds, dtype=np.int64)
    bound = min(
        float(face_reach_of(cert.surface, [s], z).min()) for s, z in zip(seeds, zones, strict=True)
    )
    grasp = Grasp(
        tuple(int(f) for f in seeds),
        grasp_quality(cert.surface.wrenches[seeds], tolerances),
        bound,
    )
    regions = Regions(
        fitted.regions,
        q_r,
        cert.regions.alpha,
        "face",
        zones,
        cert.regions.seconds + time.perf_counter() - t0,
    )
    return Certified(
        cert.surface, grasp, regions, fitted.aims, cert.central, "fitted", cert.aims.min_radius
    )


def _refit(cert: Certified, levels: int, keep, tolerances: Tolerances) -> Certified:
    """Fitted regions fitted again (:func:`fit_zones`) on their split surface, their boundaries
    then split ``levels`` more times, while a cycle raises the smallest tolerance by more than
    1 %, at most ``_REFITS`` times.

    A fit grows discs of whole faces, which reach beyond their radius by up to a face, and each
    disc's every contact must lie in its zone; on faces split about the regions the discs are
    nearer true discs, so the fan fitted to them reaches further. Measured with 8 mm fingertips
    at alpha 0.5 (``scripts/tolerance_table.py``): the YCB mug 1.97 -> 2.34 mm, banana 2.52 ->
    2.96, power drill 2.77 -> 2.91, and no object narrower; two cycles of two splits gave the
    same widths as three of three on the mug, banana and drill, in less time."""
    for _ in range(_REFITS):
        again = fit_zones(cert, tolerances)
        if again is cert:  # the fit found no wider regions
            break
        again = replace(
            refine_boundary(again, levels, keep=keep), hull_tolerance=cert.hull_tolerance
        )
        gained = again.aims.min_radius > cert.aims.min_radius * (1 + _LEVEL_GAIN)
        if again.aims.min_radius > cert.aims.min_radius:
            cert = again
        if not gained:
            break
    return cert


def _polished(
    cert: Certified, levels: int, keep, tolerances: Tolerances, *, measured: bool = False
) -> Certified:
    """Fitted regions, their aim points searched within faces (:func:`icr.aim_points`), fitted
    once more about those points and their boundaries split ``levels`` more times; kept if
    wider, measured the same way. The search compares aim points at centroids and corners only;
    the discs of this last fit start from the true farthest points. With 8 mm fingertips at
    alpha 0.5, seed 0 (``scripts/tolerance_table.py``): the power drill 2.96 -> 3.10 mm, the
    banana 2.97 -> 3.09, the mustard bottle 2.98 -> 3.22, the mug 2.34 -> 2.42. ``measured``:
    ``cert``'s aim points were searched within faces already."""
    if not measured:
        cert = _measured_within_faces(cert)
    again = fit_zones(cert, tolerances, within_faces=True)
    if again is cert:
        return cert
    # the splits compare tolerances as the search does; the result is measured finely again
    again = replace(again, aims=aim_points(again.surface, again.regions.faces, within_faces=False))
    again = replace(
        _measured_within_faces(refine_boundary(again, levels, keep=keep)),
        hull_tolerance=cert.hull_tolerance,
    )
    return again if again.aims.min_radius > cert.aims.min_radius else cert


def _measured_within_faces(c: Certified) -> Certified:
    """``c`` with its aim points searched within faces too (:func:`icr.aim_points`; the search
    compares centroids and corners only): the same regions, at least as wide as measured."""
    return replace(c, aims=aim_points(c.surface, c.regions.faces))


def _widest_of(widest: Certified, reference: Certified, *, measured: bool = False):
    """``(widest, reference)`` measured within faces (``measured``: ``widest`` already is),
    the reference returned as the widest if it is now wider."""
    fine_reference = _measured_within_faces(reference)
    if widest is reference:
        return fine_reference, fine_reference
    if not measured:
        widest = _measured_within_faces(widest)
    if fine_reference.aims.min_radius > widest.aims.min_radius:
        widest = fine_reference
    return widest, fine_reference


def kept_apart(cert: Certified, rounds: int = 4) -> tuple[Certified, int]:
    """Certified regions on a surface of fingertip centres cut apart where fingertips centred
    in two of them could overlap (:func:`icr.positioning.separated_regions`, along the lines of
    their aim points): ``(cert, faces removed)``. The aim points stay where their faces stay,
    their tolerances measured again on the cut regions (:func:`icr.positioning.boundary_distance`),
    so that the cuts lie along the lines of the aim points the result records, as
    :func:`icr.positioning.region_clearance` checks; where an aim point's face was cut, the aim
    points are searched again and the regions cut again (``rounds`` at most). Then every two
    regions that come within a fingertip's diameter are that far apart, unless a grasp's face
    (a region's first, kept) or aim points nearer than a diameter stand in the way. The grasp,
    its zones and ``Q_r`` are unchanged: any grasp of the cut regions is one of the regions'."""
    from .positioning import boundary_distance, separated_regions

    removed = 0
    for _ in range(rounds):
        faces, n = separated_regions(
            cert.surface, cert.regions.faces, cert.aims.points, cert.grasp.faces
        )
        if n == 0:
            break
        removed += n
        regions = replace(cert.regions, faces=faces)
        aims = cert.aims
        fresh = aim_points(cert.surface, faces)
        if all(int(f) in set(r) for f, r in zip(aims.faces, faces, strict=True)):
            radii = [
                boundary_distance(cert.surface, x, r)
                for x, r in zip(aims.points, faces, strict=True)
            ]
            aims = replace(aims, radii=np.array(radii, dtype=float))
            # aim points searched again on the cut regions, where wider and as clearly apart
            # along their own lines (on the knight, 4.36 mm fingertips: 0.910 -> 0.929 mm)
            if fresh.min_radius > aims.min_radius and _apart_beside_seeds(
                cert.surface, faces, fresh
            ) >= min(_apart_beside_seeds(cert.surface, faces, aims), 2 * fresh.finger_radius):
                aims = fresh
            return replace(cert, regions=regions, aims=aims), removed
        cert = replace(cert, regions=regions, aims=fresh)
    return cert, removed


def proven(cert: Certified, *, levels: int | None = None) -> tuple[Certified, dict]:
    """Certified regions on a surface of fingertip centres with the guarantee proven for every
    face: each region face's contacts are bounded over every object feature a fingertip
    centred anywhere on it can touch (:func:`icr.contact_proof.proven_reach`), not only those
    its samples found, and a face whose bound falls below ``Q_r`` in its zone is removed (the
    aim points then measured again, as :func:`kept_apart` does). Returns the regions and what
    the proof found: ``{"faces", "faces_removed", "least_bound_over_q_r", "seconds"}`` (the
    least bound among all faces, removed ones included; each face bounded whole, then split
    where below ``Q_r``, ``levels`` times: :data:`icr.contact_proof.SPLIT_LEVELS` by default,
    or until a piece's own contact falls below ``Q_r``, when no split could prove it).

    Raises
    ------
    RegionError
        A grasp's own face is not proven.
    """
    from .contact_proof import SPLIT_LEVELS, proven_reach
    from .errors import RegionError
    from .positioning import boundary_distance

    levels = SPLIT_LEVELS if levels is None else levels

    t0 = time.perf_counter()
    surface, regions = cert.surface, cert.regions
    tri = np.asarray(surface.mesh.vertices)[np.asarray(surface.mesh.faces)]
    q_r = float(regions.min_quality)

    def bound(k, faces):
        return proven_reach(
            surface.base.mesh,
            tri[faces],
            np.asarray(regions.zone_normals[k]),
            surface.reference_point,
            surface.torque_length,
            target=q_r,
            levels=levels,
        )

    for k, region in enumerate(regions.faces):  # the grasp's own faces first
        seed = bound(k, [region[0]])[0]
        if seed < q_r:
            raise RegionError(
                f"the contacts of finger {k}'s own face reach only {seed / q_r:.4g} Q_r once "
                "every object feature a fingertip centred on it can touch is counted; use a "
                "smaller finger radius or point contacts"
            )
    kept, removed, least, total = [], 0, np.inf, 0
    for k, region in enumerate(regions.faces):
        r = np.asarray(region, dtype=np.int64)
        reach = bound(k, r)
        total += len(r)
        least = min(least, float(np.nan_to_num(reach, nan=-np.inf).min()) / q_r)
        ok = reach >= q_r
        ok[0] = True  # proven above (bounded alone, the same)
        removed += int((~ok).sum())
        kept.append(tuple(int(f) for f in r[ok]))
    found = {
        "faces": total,
        "faces_removed": removed,
        "least_bound_over_q_r": least,
        "seconds": time.perf_counter() - t0,
    }
    if removed == 0:
        return cert, found
    aims = cert.aims
    if all(int(f) in set(r) for f, r in zip(aims.faces, kept, strict=True)):
        radii = [boundary_distance(surface, x, r) for x, r in zip(aims.points, kept, strict=True)]
        aims = replace(aims, radii=np.array(radii, dtype=float))
    else:
        aims = aim_points(surface, kept)
    found["seconds"] = time.perf_counter() - t0
    return replace(cert, regions=replace(regions, faces=tuple(kept)), aims=aims), found


def _apart_beside_seeds(surface, faces, aims) -> float:
    """The clearance's lower bound of the regions beside their first faces, along the lines of
    ``aims`` (:func:`icr.positioning.clearance_beside_seeds`)."""
    from .positioning import clearance_beside_seeds

    c = clearance_beside_seeds(surface, faces, aims.points)
    return np.inf if c is None else c.lower


def certify_best(
    surface,
    reference: Grasp,
    others,
    min_quality,
    levels,
    alpha,
    tolerances,
    *,
    boundary_levels: int = BOUNDARY_LEVELS,
    keep=(),
    fit: bool = False,
    refit: bool = True,
    stage=None,
):
    """:func:`certify_regions` of ``reference`` and of each of ``others``, then
    :func:`refine_boundary` of the widest and of ``reference``'s: ``(widest, reference's)``.
    ``keep``: further faces whose centroids must stay faces' centroids (:meth:`Certified.moved`).

    ``reference`` (Algorithm 2's grasp) must certify: a :class:`RegionError` from it is
    raised; the others are skipped when their faces do not keep ``min_quality`` once split.
    ``fit``: every certified grasp's zones are fitted to its regions (:func:`fit_zones`) and the
    widest of those, or the reference's, is returned; ``refit``: the widest fitted regions'
    zones are then fitted again, and once more about their aim points (:data:`EFFORTS`).
    ``stage``: called with the name of each step as it starts.
    """
    from .errors import RegionError

    # one split surface for all, keeping every grasp's centroids (the reference's recorded)
    keep = np.concatenate([np.asarray(keep, dtype=np.int64), np.asarray(reference.faces)])
    grasps, seen = [reference], {tuple(reference.faces)}
    for g in others:
        if tuple(g.faces) not in seen:
            seen.add(tuple(g.faces))
            grasps.append(g)
    report(stage, f"{len(grasps)} grasps' regions on faces split about them")
    found = certify_many(
        surface,
        grasps,
        min_quality,
        levels=levels,
        keep=keep,
        alpha=float(alpha),
        tolerances=tolerances,
    )
    if isinstance(found[0], RegionError):
        raise found[0]
    first = found[0]
    splits = levels > 0 and boundary_levels > 0
    if fit:
        # which grasp widens most in fitted zones is not the one widest in its hull's zones
        # (on the YCB mustard bottle Algorithm 2's own grasp, the narrowest, gave the widest):
        # each is fitted once its boundary is split once, and the widest few split further
        pre_levels = min(_PRE_FIT_LEVELS, boundary_levels) if splits else 0
        from concurrent.futures import ThreadPoolExecutor

        # the candidates are measured in two threads: each splits its own surfaces, and the
        # large numpy and libigl operations of one run while the other's Python runs (12
        # paired runs of the tolerance objective on the YCB mug, knight and spot, both
        # efforts, 2 cores: 223 s against 252 s in one thread, 9 of 12 faster); results are
        # taken in order, so they are the same bit for bit whichever finishes first

        def prefit(c):
            pre = refine_boundary(c, pre_levels, keep=keep)
            ref = None
            if c is first:  # the reference's own splits go on from there
                ref = refine_boundary(pre, boundary_levels - pre_levels, keep=keep)
            return fit_zones(pre, tolerances), ref

        with ThreadPoolExecutor(2) as pool:
            report(stage, "boundaries split, zones fitted to the regions")
            done = list(pool.map(prefit, [c for c in found if not isinstance(c, RegionError)]))
            refined = done[0][1]
            fitted = [d[0] for d in done]
            fitted.sort(key=lambda c: c.aims.min_radius, reverse=True)
            report(
                stage,
                f"the widest {min(_FIT_FINALS, len(fitted))} fitted regions' boundaries split",
            )
            # three further splits, not two: the fitted regions' boundaries are new (on the
            # banana two gave 2.28 mm, three 2.52)
            finals = list(
                pool.map(
                    lambda c: refine_boundary(c, boundary_levels, keep=keep),
                    fitted[:_FIT_FINALS],
                )
            )
        widest = refined
        for c in finals:
            if c.aims.min_radius > widest.aims.min_radius:
                widest = c
        if widest.zones == "fitted" and splits and refit:
            levels_after = min(_REFIT_LEVELS, boundary_levels)
            report(stage, "aim points searched within faces")
            # the quick effort's answer, measured within faces: the refits compare tolerances
            # at centroids and corners only, so one they keep may measure narrower within faces
            before = _measured_within_faces(widest)
            report(stage, "zones fitted again about the widest regions")
            refitted = _refit(widest, levels_after, keep, tolerances)
            if refitted is widest:
                refitted = before
            report(stage, "zones fitted about aim points searched within faces")
            polished = _polished(
                refitted, levels_after, keep, tolerances, measured=refitted is before
            )
            if before.aims.min_radius > polished.aims.min_radius:
                polished = before
            return _widest_of(polished, refined, measured=True)
        report(stage, "aim points searched within faces")
        return _widest_of(widest, refined)
    best = first
    for c in found[1:]:
        if not isinstance(c, RegionError) and c.aims.min_radius > best.aims.min_radius:
            best = c
    report(stage, "aim points searched within faces" if not splits else "region boundaries split")
    if not splits:
        return _widest_of(best, first)
    refined = refine_boundary(first, boundary_levels, keep=keep)
    # the boundary splits cost more than the rest of the certification: only for the widest
    # and for the reference (whose tolerance the result compares the widest with)
    best = refine_boundary(best, boundary_levels, keep=keep) if best is not first else refined
    return _widest_of(best, refined)
