"""The whole pipeline in one call: mesh -> analysed surface -> Algorithm 1 -> Algorithm 2 ->
Algorithm 3 (-> the tolerance objective) -> result."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .fingertip import check_finger_radius
from .grasp import as_rng
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .optimize import OptimizationResult, optimize_grasp
from .positioning import aim_contacts
from .progress import report, within
from .regions import Regions, compute_regions
from .result import IcrResult
from .search import SearchResult, find_force_closure_grasp
from .surface import ContactSurface, load_surface

OBJECTIVES = ("quality", "tolerance")
DEFAULT_STARTS = 2  # further starts of the tolerance objective (scripts/tolerance_table.py)
STAGES = (
    "Algorithm 1",
    "Algorithm 2",
    "Algorithm 3",
    "tolerance objective",
    "certification",
    "fingertips kept apart",
    "proof of every contact",
)
"""How the steps of :func:`run_pipeline` reported to its ``stage`` begin, in order (the
tolerance objective, the separation of fingertips and the proof of their contacts only where
they run)."""
AUTO_EDGE_FRACTION = 1 / 60  # face coverage refines faces longer than this times the diagonal


@dataclass(frozen=True)
class Pipeline:
    """The phases' full outcomes, beside the result file's content.

    ``surface`` is the one the result indexes (with face coverage, ``searched`` split about
    the regions); ``search`` and ``optimization`` index ``searched``. ``regions`` are the
    result's regions (those of the widened grasp with ``objective="tolerance"``);
    ``widening`` is None for ``objective="quality"``.
    """

    surface: ContactSurface
    search: SearchResult
    optimization: OptimizationResult
    regions: Regions
    result: IcrResult
    widening: object | None = None
    searched: ContactSurface | None = None

    def save(self, path) -> Path:
        """Write the result file and the analysed surface beside it (:meth:`IcrResult.save`)."""
        return self.result.save(path)


DEFAULT_FINGER_RADIUS = 0.008  # m
DEFAULT_FINGER_FRACTION = 0.06  # of the object's diagonal, for small objects


def default_finger_radius(surface: ContactSurface) -> float:
    """The fingertip radius ``icr run`` uses: 8 mm (a 16 mm fingertip, as on common robot
    hands and gripper pads), or 6 % of the object's diagonal when that is smaller (a
    6 cm chess knight gets 4.4 mm), so that small objects are not grasped by spheres their
    own size."""
    diagonal = float(np.linalg.norm(surface.mesh.extents))
    return min(DEFAULT_FINGER_RADIUS, DEFAULT_FINGER_FRACTION * diagonal)


def _finite(x):
    return float(x) if np.isfinite(x) else None


def prepare_surface(
    surface: ContactSurface,
    *,
    finger_radius: float = 0.0,
    coverage: str = "face",
    max_edge: float | str | None = "auto",
    spacing: float | None = None,
    stage=None,
) -> ContactSurface:
    """The surface to analyse: with ``coverage="face"`` the mesh refined so that no edge exceeds
    ``max_edge`` ("auto": 1/60 of the object's diagonal; None: never), and for
    ``finger_radius > 0`` the surface of fingertip centres over it (a fingertip face's contacts
    span the corners of the object faces it touches: large object faces make them span far);
    else the mesh itself. ``stage``: called with the name of each step as it starts
    (:func:`run_pipeline`)."""
    from .errors import check_range

    check_range("finger_radius", finger_radius, low=0)
    if finger_radius > 0:  # refused before any refinement when too large for the object
        check_finger_radius(finger_radius, float(np.linalg.norm(surface.mesh.extents)))
    if (coverage == "face" or finger_radius > 0) and max_edge is not None:
        if max_edge == "auto":
            max_edge = AUTO_EDGE_FRACTION * float(np.linalg.norm(surface.mesh.extents))
        edges = surface.mesh.edges_unique_length
        if edges.size and float(edges.max()) > max_edge:
            report(stage, "refining the mesh's large faces")
            surface = surface.refined(max_edge)
    if finger_radius > 0:
        report(stage, f"surface of fingertip centres, radius {1e3 * finger_radius:.3g} mm")
        return surface.with_fingertips(finger_radius, spacing=spacing)
    return surface


def _version() -> str:
    from . import __version__

    return __version__


def _labelled(stage, label: str, labelled: bool):
    """``stage`` with ``[label]`` after each name (``stage`` itself unless ``labelled``)."""
    if stage is None or not labelled:
        return stage
    return lambda name: stage(f"{name} [{label}]")


def _search_and_certify(
    surface,
    opt,
    search,
    regions,
    rng,
    *,
    objective,
    method,
    n_starts,
    effort,
    alpha,
    refine_levels,
    tolerances,
    stage,
) -> dict:
    """The tolerance objective's search from ``rng`` (with ``objective="tolerance"``), the
    certification of its best grasps and Algorithm 2's, and on a fingertip surface the regions
    cut apart: ``{"widening", "cert", "reference", "alone", "separation", "timings"}``."""
    from .widening import certify_best, kept_apart

    widening, separation, alone, timings = None, None, False, {}
    if objective == "tolerance":
        from .widening import extra_starts, widen_regions

        t0 = time.perf_counter()
        report(stage, f"{STAGES[3]}: Algorithm 2 from {n_starts} further starts")
        more = extra_starts(surface, n_starts, rng, method=method, tolerances=tolerances)
        report(stage, f"{STAGES[3]}: search from {n_starts + 1} starts")
        widening = widen_regions(
            surface, [opt.grasp, *more], regions.min_quality, rng=rng, tolerances=tolerances
        )
        timings["tolerance_search"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the search compares grasps by estimates: measure its best few exactly, and
    # Algorithm 2's grasp, and keep the widest (so never narrower than Algorithm 2's)
    ranked = () if widening is None else widening.ranked
    cert, reference = certify_best(
        surface,
        opt.grasp,
        ranked,
        regions.min_quality,
        refine_levels,
        alpha,
        tolerances,
        keep=search.grasp.faces,  # recorded as the initial grasp: keep its centroids
        fit=objective == "tolerance",  # the widest in zones fitted to its regions
        refit=effort == "full",
        stage=within(stage, STAGES[4]),
    )
    timings["certification"] = time.perf_counter() - t0
    if cert.surface.kind == "fingertip":  # no two fingertips may overlap anywhere
        alone = cert is reference  # Algorithm 2's regions are the widest
        t0 = time.perf_counter()
        report(stage, STAGES[5])
        before = cert.aims.min_radius
        cert, removed = kept_apart(cert)
        timings["separation"] = time.perf_counter() - t0
        separation = {
            "faces_removed": removed,
            "tolerance_before_m": _finite(before),
            "tolerance_after_m": _finite(cert.aims.min_radius),
        }
    return {
        "widening": widening,
        "cert": cert,
        "reference": reference,
        "alone": alone,
        "separation": separation,
        "timings": timings,
    }


def _prove(attempt) -> dict:
    """Every contact of an attempt's regions proven in its zone (:func:`icr.widening.proven`),
    Algorithm 2's regions proven too where the proof cuts the attempt's below them (the wider
    kept), and the fingertips kept apart again where faces were removed: ``{"cert", "proof",
    "separation"}``. Raises :class:`RegionError` where a grasp face itself is unproven."""
    from .errors import RegionError
    from .widening import kept_apart, proven

    cert, reference, alone = attempt["cert"], attempt["reference"], attempt["alone"]
    separation = dict(attempt["separation"])
    before = cert.aims.min_radius
    failed = None
    try:
        proved, proof = proven(cert)
    except RegionError as exc:  # a grasp face itself unproven
        proved, proof, failed = None, None, exc
    short = proved is None or (
        proof["faces_removed"] and proved.aims.min_radius < reference.aims.min_radius
    )
    if short and not alone:
        # the proof cut the widest below Algorithm 2's regions: prove those too, and
        # keep the wider (the result is never narrower than Algorithm 2's proven)
        try:
            other, _ = kept_apart(reference)
            other, found = proven(other)
        except RegionError:
            other = None
        if other is not None and (proved is None or other.aims.min_radius > proved.aims.min_radius):
            proved, proof = other, {**found, "kept": "algorithm_2"}
    if proved is None:
        raise failed
    if proof["faces_removed"]:  # aim points searched again: cut apart along them
        proved, more = kept_apart(proved)
        separation["faces_removed"] += more
    proof.pop("seconds")
    proof["tolerance_before_m"] = _finite(before)
    proof["tolerance_after_m"] = _finite(proved.aims.min_radius)
    return {"cert": proved, "proof": proof, "separation": separation}


def run_pipeline(
    surface: ContactSurface,
    *,
    n_fingers: int = 7,
    alpha: float = 0.75,
    seed: int | None = 0,
    coverage: str = "centroid",
    method: str = "first",
    objective: str = "quality",
    n_starts: int = DEFAULT_STARTS,
    effort: str = "full",
    restarts: int = 1,
    refine_levels: int = 2,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    stage=None,
) -> Pipeline:
    """Run Algorithms 1-3 (and the tolerance objective) on a loaded surface; see
    :func:`compute_icr`.

    With face coverage the regions are finally grown on the surface with their neighbourhoods
    split ``refine_levels`` times (:func:`icr.widening.certify_regions`), and the result
    indexes that surface. ``stage``: called with the name of each step as it starts
    (:data:`STAGES` begin them), for a progress display.
    """
    from .errors import ParameterError, RegionError, check_range
    from .regions import COVERAGES

    # fail on bad settings before any work
    check_range("alpha", alpha, low=0, low_open=True, high=1)
    if coverage not in COVERAGES:
        raise ParameterError(f"coverage must be one of {COVERAGES}; got {coverage!r}")
    if objective not in OBJECTIVES:
        raise ParameterError(f"objective must be one of {OBJECTIVES}; got {objective!r}")
    if objective == "tolerance" and coverage != "face":
        raise ParameterError(
            "objective='tolerance' needs coverage='face': a positioning tolerance is only "
            "stated when every point of every region face is guaranteed"
        )
    if objective == "tolerance" and n_fingers != 7:
        from .grasp import check_n_fingers

        check_n_fingers(n_fingers, n_fingers)  # an integer >= 7 first, with its own message
        raise ParameterError(
            f"objective='tolerance' is for seven fingers; got n_fingers={n_fingers}: use 7 "
            "fingers, or objective='quality' (--objective quality) for more"
        )
    check_range("n_starts", n_starts, low=0, high=1000)
    check_range("restarts", restarts, low=1, high=100)
    if restarts != int(restarts):
        raise ParameterError(f"restarts must be an integer; got {restarts}")
    restarts = int(restarts)
    if restarts > 1 and objective != "tolerance":
        raise ParameterError(
            f"restarts={restarts} are searches of the tolerance objective: use "
            "objective='tolerance' (--objective tolerance), or one restart"
        )
    from .widening import check_effort

    check_effort(effort)
    rng = as_rng(seed)
    report(stage, STAGES[0])
    search = find_force_closure_grasp(surface, n_fingers=n_fingers, rng=rng, tolerances=tolerances)
    report(stage, STAGES[1])
    opt = optimize_grasp(
        surface, search.grasp, method=method, coverage=coverage, rng=rng, tolerances=tolerances
    )
    searched = surface
    certified_seeds = coverage == "face" and surface.touched is not None
    if certified_seeds:
        # on a fingertip surface the cores' contact sets only guide the search: Q is the face
        # quality of the optimum's faces split and sampled again (the certified sets; a piece
        # of a face whose samples all touched one feature takes that feature over)
        from .widening import certified_face_quality

        t0 = time.perf_counter()
        report(stage, f"{STAGES[2]}: the optimum's faces split, their contacts found again")
        q_cert = certified_face_quality(surface, opt.grasp, refine_levels, tolerances)
        if q_cert <= tolerances.no_closure_quality:
            raise RegionError(
                f"the grasp's faces are too large for a guarantee at every point of them (face "
                f"quality {q_cert:.3g} with fingertips of radius {surface.finger_radius:g} m: "
                "the object's facets turn the contact normal too far under one fingertip "
                "face); use a smaller finger radius or point contacts"
            )
        opt = replace(opt, grasp=replace(opt.grasp, face_quality=q_cert))
        regions = Regions(
            (), float(alpha) * q_cert, float(alpha), "face", (), time.perf_counter() - t0
        )
    else:
        report(stage, STAGES[2])
        regions = compute_regions(
            surface, opt.grasp, alpha=alpha, coverage=coverage, tolerances=tolerances
        )
    widening = None
    restart_record = None  # the widest of several restarts kept: each one's tolerance
    separation = None  # fingertips' regions cut apart (icr.widening.kept_apart)
    proof = None  # fingertips' contacts proven (icr.widening.proven)
    grasp, final, aims = opt.grasp, regions, None
    timings = {"fc_search": search.seconds, "optimization": opt.seconds, "regions": regions.seconds}
    initial, optimal = search.grasp, opt.grasp
    if coverage == "face":  # follow the zones inside faces, then measure
        # the search, from its own random stream each restart, and its certification: the
        # widest restart is kept; the first is the one-restart search, and is proven too where
        # the proof cuts the widest below it, so restarts are never narrower than one
        streams, first, best, widths = [rng], None, None, []
        for j in range(restarts):
            if j == 1:  # seeded from the first one's stream once it is done: reproducible
                seeds = rng.integers(2**63, size=restarts - 1)
                streams += [np.random.default_rng(int(x)) for x in seeds]
            try:
                attempt = _search_and_certify(
                    surface,
                    opt,
                    search,
                    regions,
                    streams[j],
                    objective=objective,
                    method=method,
                    n_starts=n_starts,
                    effort=effort,
                    alpha=alpha,
                    refine_levels=refine_levels,
                    tolerances=tolerances,
                    stage=_labelled(stage, f"restart {j + 1} of {restarts}", restarts > 1),
                )
            except RegionError:  # a later restart's surface split about its own grasps
                if j == 0:
                    raise
                widths.append(None)
                continue
            attempt["restart"] = j
            widths.append(_finite(attempt["cert"].aims.min_radius))
            for key, value in attempt["timings"].items():
                timings[key] = timings.get(key, 0.0) + value
            if j == 0:
                first = attempt
            if best is None or attempt["cert"].aims.min_radius > best["cert"].aims.min_radius:
                best = attempt
        kept = best
        if best["cert"].surface.kind == "fingertip":
            # every contact of every region face proven in its zone, not only sampled
            t0 = time.perf_counter()
            report(stage, STAGES[6])
            # the widest restart, then the first where the proof cut the widest below it
            done, failed = None, None
            for candidate in (best,) if best is first else (best, first):
                if done is not None and (
                    done["cert"].aims.min_radius >= first["cert"].aims.min_radius
                ):
                    break
                try:
                    found = _prove(candidate)
                except RegionError as exc:  # a grasp face itself unproven
                    failed = exc
                    continue
                if done is None or found["cert"].aims.min_radius > done["cert"].aims.min_radius:
                    done, kept = found, candidate
            if done is None:
                raise failed
            cert, proof, separation = done["cert"], done["proof"], done["separation"]
            timings["proof"] = time.perf_counter() - t0
        else:
            cert = best["cert"]
        widening, reference = kept["widening"], kept["reference"]
        if restarts > 1:
            restart_record = {"tolerance_m": widths, "kept": kept["restart"]}
        surface, grasp, final, aims = cert.surface, cert.grasp, cert.regions, cert.aims
        initial, optimal = cert.moved(initial), cert.moved(optimal)
    notes = list(surface.warnings)
    if surface.symmetry.near_symmetric(tolerances):
        notes.append(surface.symmetry.warning())
    history = {
        "fc_search_distance": list(search.distances),
        "optimization_quality": list(opt.qualities),
        **({"face_quality": list(opt.face_qualities)} if coverage == "face" else {}),
    }
    if widening is not None:
        history["start_tolerance_m"] = list(widening.start_tolerances)  # the search's estimates
        history["tolerance_m"] = list(widening.history)
        history["certified_tolerance_m"] = {
            "algorithm_2": _finite(reference.aims.min_radius),
            **({"hull_zones": _finite(cert.hull_tolerance)} if cert.zones == "fitted" else {}),
            "chosen": _finite(aims.min_radius),
        }
        history["zones"] = cert.zones
        history["effort"] = effort
    if restart_record is not None:
        history["restarts"] = restart_record
    if separation is not None:
        history["separation"] = separation
    if proof is not None:
        history["proof"] = proof
    patches = None
    if surface.touched is not None:  # the object faces each region's fingertip touches
        t = surface.touched
        patches = tuple(
            tuple(int(f) for f in np.unique(t[list(r)][t[list(r)] >= 0])) for r in final.faces
        )
    described = None
    if surface.kind != "mesh":
        described = {
            "path": None,
            "sha256": None,
            "kind": surface.kind,
            "finger_radius_m": float(surface.finger_radius),
            "n_faces": surface.n_faces,
        }
    result = IcrResult(
        mesh={
            # absolute: a result is read from wherever it is run, not where it was made
            "path": None if surface.path is None else str(Path(surface.path).resolve()),
            "n_faces": len(surface.input_mesh.faces),
            "sha256": surface.sha256,
            "units": surface.units,
            **({"body": surface.body} if surface.body else {}),
        },
        reference_point=tuple(float(x) for x in surface.reference_point),
        torque_length=surface.torque_length,
        n_fingers=len(grasp.faces),
        alpha=float(alpha),
        seed=seed,
        coverage=coverage,
        method=method,
        initial_grasp=initial,
        grasp=grasp,
        min_quality=final.min_quality,
        regions=final.faces,
        history=history,
        iterations={"fc_search": search.iterations, "optimization": opt.iterations},
        timings_s=timings,
        warnings=tuple(notes),
        version=_version(),
        tolerance=None if aims is None else aims.to_dict(),
        surface=described,
        objective=objective,
        aim_points=None if aims is None else tuple(tuple(float(x) for x in p) for p in aims.points),
        optimal_grasp=optimal if objective == "tolerance" else None,
        contact_patches=patches,
        zone_normals=tuple(
            tuple(tuple(float(x) for x in a) for a in np.asarray(z)) for z in final.zone_normals
        )
        or None,
        analysed=surface if surface.kind != "mesh" else None,
        aim_contacts=None if aims is None else aim_contacts(surface, aims),
    )
    return Pipeline(surface, search, opt, final, result, widening, searched)


def compute_icr(
    mesh_or_path,
    *,
    n_fingers: int = 7,
    alpha: float = 0.75,
    seed: int | None = 0,
    coverage: str = "centroid",
    method: str = "first",
    torque_length: float | None = None,
    finger_radius: float = 0.0,
    objective: str = "quality",
    max_edge: float | str | None = "auto",
    n_starts: int = DEFAULT_STARTS,
    effort: str = "full",
    restarts: int = 1,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    units: str | None = None,
    body: str | None = None,
    stage=None,
) -> IcrResult:
    """Independent contact regions of a mesh, in one call.

    Parameters
    ----------
    mesh_or_path : str, pathlib.Path or trimesh.Trimesh
        The object.
    n_fingers : int
        Frictionless contacts, at least 7.
    alpha : float in (0, 1]
        Guaranteed fraction of the optimal grasp's quality: ``Q_r = alpha * Q``.
    seed : int or None
        Seed of every random choice; the same seed gives the same result, bit for bit.
    coverage : {"centroid", "face"}
        Guarantee for face centroids (the paper) or for every point of every region face.
    method : {"first", "steepest"}
        Improvement rule of Algorithm 2 (default: the paper's first improvement, which reached
        the higher quality on the bundled models).
    torque_length : float, metres, optional
        Torque scale; default the largest distance from the reference point to a vertex.
    finger_radius : float, metres
        Radius of spherical fingertips: the regions are then regions of fingertip centres on
        the surface of centres (:meth:`ContactSurface.with_fingertips`). 0: point contacts.
    objective : {"quality", "tolerance"}
        Grow the regions around Algorithm 2's optimum (the paper), or find the grasp whose
        regions have the largest positioning tolerance at the same ``Q_r``
        (:mod:`icr.widening`; face coverage only).
    max_edge : float, "auto" or None
        With point contacts and face coverage, faces longer than this are subdivided
        (:func:`prepare_surface`).
    n_starts : int
        Further random starts of the tolerance objective.
    effort : {"full", "quick"}
        How much of the tolerance objective's certification to run: "quick" skips the last
        fits of the zones (:data:`icr.widening.EFFORTS`): 1.6 to 3 times faster with 8 mm
        fingertips on YCB scans, 4 to 18 % narrower (never wider). Ignored by the quality
        objective, which has no such fits.
    restarts : int
        Searches of the tolerance objective (with its ``n_starts``), each from its own random
        stream and each certified; the widest, after its fingertips are kept apart, is kept
        and proven. The first is the one-restart search, so more are never narrower, and take
        about as many times as long. Only with ``objective="tolerance"``.
    tolerances : Tolerances
    units, body : str, optional
        The file's units and which body to keep: see :func:`load_surface`.
    stage : callable, optional
        Called with the name of each step as it starts (those of :func:`prepare_surface`,
        then those :data:`STAGES` begin; the command line shows it on the terminal), e.g.
        ``stage=print``.

    Returns
    -------
    IcrResult

    Raises
    ------
    MeshError, ParameterError, NoForceClosureError, RegionError
        See :func:`load_surface`, :func:`find_force_closure_grasp` and :func:`compute_regions`.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # recorded in the result instead
        surface = load_surface(
            mesh_or_path,
            torque_length=torque_length,
            tolerances=tolerances,
            units=units,
            body=body,
        )
    return analyse(
        surface,
        finger_radius=finger_radius,
        max_edge=max_edge,
        objective=objective,
        n_starts=n_starts,
        effort=effort,
        restarts=restarts,
        n_fingers=n_fingers,
        alpha=alpha,
        seed=seed,
        coverage=coverage,
        method=method,
        tolerances=tolerances,
        stage=stage,
    ).result


_REFINE_RETRIES = 3


def analyse(
    surface: ContactSurface,
    *,
    finger_radius: float = 0.0,
    max_edge: float | str | None = "auto",
    spacing: float | None = None,
    coverage: str = "centroid",
    stage=None,
    **settings,
) -> Pipeline:
    """:func:`prepare_surface`, then :func:`run_pipeline`; with face coverage, a surface whose
    faces are still too large for a guarantee at every point of the optimum's faces is refined
    further (edges halved, up to three times) instead of refused."""
    from .errors import RegionError

    analysed = prepare_surface(
        surface,
        finger_radius=finger_radius,
        coverage=coverage,
        max_edge=max_edge,
        spacing=spacing,
        stage=stage,
    )
    seed = settings.pop("seed", 0)
    notes = []
    for attempt in range(_REFINE_RETRIES + 1):
        try:
            p = run_pipeline(analysed, coverage=coverage, seed=seed, stage=stage, **settings)
        except RegionError as exc:
            if coverage != "face" or attempt == _REFINE_RETRIES or "too large" not in str(exc):
                raise
            if analysed.kind == "fingertip":
                # the facets under a fingertip face turn its contact normal too far for this
                # seed's optimum; the next seed's optimum may sit where they do not
                notes.append(
                    f"seed {seed}'s optimum had no guarantee at every point of its fingertip "
                    f"faces; the regions are those of seed {(seed or 0) + 1}"
                )
                seed = (seed or 0) + 1
                report(stage, f"seed {seed}: the last optimum's fingertip faces had no guarantee")
                continue
            if surface.kind != "mesh":
                raise
            report(stage, "refining the mesh further: the optimum's faces were too large")
            analysed = surface.refined(0.5 * float(analysed.mesh.edges_unique_length.max()))
            continue
        if notes:
            p = replace(p, result=replace(p.result, warnings=(*p.result.warnings, *notes)))
        return p
    raise AssertionError("unreachable")  # the loop returns or raises
