"""The whole pipeline in one call: mesh -> Algorithm 1 -> Algorithm 2 -> Algorithm 3 -> result."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .grasp import as_rng
from .numerics import DEFAULT_TOLERANCES, Tolerances
from .optimize import OptimizationResult, optimize_grasp
from .regions import Regions, compute_regions
from .result import IcrResult
from .search import SearchResult, find_force_closure_grasp
from .surface import ContactSurface, load_surface


@dataclass(frozen=True)
class Pipeline:
    """The three phases' full outcomes, beside the result file's content."""

    surface: ContactSurface
    search: SearchResult
    optimization: OptimizationResult
    regions: Regions
    result: IcrResult


def _tolerance(surface, grasp, regions) -> dict:
    from .positioning import region_tolerances

    radii = region_tolerances(surface, grasp.faces, regions.faces)
    finite = [float(r) if np.isfinite(r) else None for r in radii]
    return {"radii_m": finite, "min_m": float(radii.min()) if np.isfinite(radii.min()) else None}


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
    contact_filter: dict | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Pipeline:
    """Run Algorithms 1-3 on a loaded surface; see :func:`compute_icr`.

    ``contact_filter`` describes how ``surface`` was restricted (:meth:`ContactSurface.restricted`)
    and is recorded in the result.
    """
    from .errors import ParameterError, check_range
    from .regions import COVERAGES

    # fail on bad settings before any work
    check_range("alpha", alpha, low=0, low_open=True, high=1)
    if coverage not in COVERAGES:
        raise ParameterError(f"coverage must be one of {COVERAGES}; got {coverage!r}")
    rng = as_rng(seed)
    search = find_force_closure_grasp(surface, n_fingers=n_fingers, rng=rng, tolerances=tolerances)
    opt = optimize_grasp(
        surface, search.grasp, method=method, coverage=coverage, rng=rng, tolerances=tolerances
    )
    regions = compute_regions(
        surface, opt.grasp, alpha=alpha, coverage=coverage, tolerances=tolerances
    )
    notes = list(surface.warnings)
    if surface.symmetry.near_symmetric(tolerances):
        notes.append(surface.symmetry.warning())
    result = IcrResult(
        mesh={"path": surface.path, "n_faces": surface.n_faces, "sha256": surface.sha256},
        reference_point=tuple(float(x) for x in surface.reference_point),
        torque_length=surface.torque_length,
        n_fingers=len(opt.grasp.faces),
        alpha=float(alpha),
        seed=seed,
        coverage=coverage,
        method=method,
        initial_grasp=search.grasp,
        grasp=opt.grasp,
        min_quality=regions.min_quality,
        regions=regions.faces,
        history={
            "fc_search_distance": list(search.distances),
            "optimization_quality": list(opt.qualities),
            **({"face_quality": list(opt.face_qualities)} if coverage == "face" else {}),
        },
        iterations={"fc_search": search.iterations, "optimization": opt.iterations},
        timings_s={
            "fc_search": search.seconds,
            "optimization": opt.seconds,
            "regions": regions.seconds,
        },
        warnings=tuple(notes),
        version=_version(),
        contact_filter=contact_filter,
        tolerance=_tolerance(surface, opt.grasp, regions) if coverage == "face" else None,
    )
    return Pipeline(surface, search, opt, regions, result)


def compute_icr(
    mesh_or_path,
    *,
    n_fingers: int = 7,
    alpha: float = 0.75,
    seed: int | None = 0,
    coverage: str = "centroid",
    method: str = "first",
    torque_length: float | None = None,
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
    return run_pipeline(
        surface,
        n_fingers=n_fingers,
        alpha=alpha,
        seed=seed,
        coverage=coverage,
        method=method,
        tolerances=tolerances,
    ).result
