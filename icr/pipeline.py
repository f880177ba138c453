"""The whole pipeline in one call: mesh -> analysed surface -> Algorithm 1 -> Algorithm 2 ->
Algorithm 3 (-> the tolerance objective) -> result."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .grasp import as_rng
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .optimize import OptimizationResult, optimize_grasp
from .regions import Regions, compute_regions
from .result import IcrResult
from .search import SearchResult, find_force_closure_grasp
from .surface import ContactSurface, load_surface

OBJECTIVES = ("quality", "tolerance")
DEFAULT_STARTS = 4  # further starts of the tolerance objective (see scripts/benchmark_icr.py)
AUTO_EDGE_FRACTION = 1 / 60  # face coverage refines faces longer than this times the diagonal


@dataclass(frozen=True)
class Pipeline:
    """The phases' full outcomes, beside the result file's content.

    ``regions`` are the result's regions (those of the widened grasp with
    ``objective="tolerance"``); ``widening`` is None for ``objective="quality"``.
    """

    surface: ContactSurface
    search: SearchResult
    optimization: OptimizationResult
    regions: Regions
    result: IcrResult
    widening: object | None = None

    def save(self, path) -> Path:
        """Write the result file and the analysed surface beside it (:meth:`IcrResult.save`)."""
        return self.result.save(path)


def _aims(surface, regions):
    from .positioning import aim_points

    return aim_points(surface, regions.faces)


def prepare_surface(
    surface: ContactSurface,
    *,
    finger_radius: float = 0.0,
    coverage: str = "face",
    max_edge: float | str | None = "auto",
    spacing: float | None = None,
) -> ContactSurface:
    """The surface to analyse: the surface of fingertip centres for ``finger_radius > 0``, else
    with ``coverage="face"`` the mesh refined so that no edge exceeds ``max_edge`` ("auto":
    1/60 of the object's diagonal; None: never), else the mesh itself."""
    from .errors import check_range

    check_range("finger_radius", finger_radius, low=0)
    if finger_radius > 0:
        return surface.with_fingertips(finger_radius, spacing=spacing)
    if coverage != "face" or max_edge is None:
        return surface
    if max_edge == "auto":
        max_edge = AUTO_EDGE_FRACTION * float(np.linalg.norm(surface.mesh.extents))
    edges = surface.mesh.edges_unique_length
    if edges.size and float(edges.max()) > max_edge:
        return surface.refined(max_edge)
    return surface


def _version() -> str:
    from . import __version__

    return __version__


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
    contact_filter: dict | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Pipeline:
    """Run Algorithms 1-3 (and the tolerance objective) on a loaded surface; see
    :func:`compute_icr`.

    ``contact_filter`` describes how ``surface`` was restricted (:meth:`ContactSurface.restricted`)
    and is recorded in the result.
    """
    from .errors import ParameterError, check_range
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
        raise ParameterError(
            f"objective='tolerance' is for seven fingers; got n_fingers={n_fingers}"
        )
    check_range("n_starts", n_starts, low=0, high=1000)
    rng = as_rng(seed)
    search = find_force_closure_grasp(surface, n_fingers=n_fingers, rng=rng, tolerances=tolerances)
    opt = optimize_grasp(
        surface, search.grasp, method=method, coverage=coverage, rng=rng, tolerances=tolerances
    )
    regions = compute_regions(
        surface, opt.grasp, alpha=alpha, coverage=coverage, tolerances=tolerances
    )
    widening = None
    grasp, final = opt.grasp, regions
    timings = {"fc_search": search.seconds, "optimization": opt.seconds, "regions": regions.seconds}
    if objective == "tolerance":
        from .widening import extra_starts, widen_regions

        t0 = time.perf_counter()
        starts = [
            opt.grasp,
            *extra_starts(surface, n_starts, rng, method=method, tolerances=tolerances),
        ]
        widening = widen_regions(surface, starts, regions.min_quality, tolerances=tolerances)
        grasp = widening.grasp
        final = replace(widening.regions, alpha=float(alpha))
        timings["tolerance_search"] = time.perf_counter() - t0
        aims = widening.aims
    elif coverage == "face":
        aims = _aims(surface, regions)
    else:
        aims = None
    notes = list(surface.warnings)
    if surface.symmetry.near_symmetric(tolerances):
        notes.append(surface.symmetry.warning())
    history = {
        "fc_search_distance": list(search.distances),
        "optimization_quality": list(opt.qualities),
        **({"face_quality": list(opt.face_qualities)} if coverage == "face" else {}),
    }
    if widening is not None:
        history["start_tolerance_m"] = list(widening.start_tolerances)
        history["tolerance_m"] = list(widening.history)
    margins = patches = bounds = None
    if surface.margins is not None:
        m = surface.face_margins
        margins = tuple(tuple(float(m[f]) for f in r) for r in final.faces)
    if surface.normal_bounds is not None:
        b = surface.normal_bounds
        bounds = tuple(tuple(float(b[f]) for f in r) for r in final.faces)
    if surface.kind == "fingertip":
        patches = tuple(
            tuple(int(f) for f in surface.fingertip.contact_patch(np.asarray(r)))
            for r in final.faces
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
            "path": surface.path,
            "n_faces": len(surface.solid.faces),
            "sha256": surface.sha256,
        },
        reference_point=tuple(float(x) for x in surface.reference_point),
        torque_length=surface.torque_length,
        n_fingers=len(grasp.faces),
        alpha=float(alpha),
        seed=seed,
        coverage=coverage,
        method=method,
        initial_grasp=search.grasp,
        grasp=grasp,
        min_quality=final.min_quality,
        regions=final.faces,
        history=history,
        iterations={"fc_search": search.iterations, "optimization": opt.iterations},
        timings_s=timings,
        warnings=tuple(notes),
        version=_version(),
        contact_filter=contact_filter,
        tolerance=None if aims is None else aims.to_dict(),
        surface=described,
        objective=objective,
        aim_points=None if aims is None else tuple(tuple(float(x) for x in p) for p in aims.points),
        optimal_grasp=opt.grasp if objective == "tolerance" else None,
        region_margins=margins,
        contact_patches=patches,
        region_normal_bounds=bounds,
        analysed=surface if surface.kind != "mesh" else None,
    )
    return Pipeline(surface, search, opt, final, result, widening)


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
    tolerances: Tolerances = DEFAULT_TOLERANCES,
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
    tolerances : Tolerances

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
        surface = load_surface(mesh_or_path, torque_length=torque_length, tolerances=tolerances)
    surface = prepare_surface(
        surface, finger_radius=finger_radius, coverage=coverage, max_edge=max_edge
    )
    return run_pipeline(
        surface,
        objective=objective,
        n_starts=n_starts,
        n_fingers=n_fingers,
        alpha=alpha,
        seed=seed,
        coverage=coverage,
        method=method,
        tolerances=tolerances,
    ).result
