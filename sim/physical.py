"""Regions for real fingertips: ICRs on the faces a sphere of the finger radius can reach."""

from __future__ import annotations

import warnings

import numpy as np

import icr

from .config import DEFAULT_CONFIG, SimConfig
from .placement import ObjectProximity, reachable_faces
from .scene import resolve_config


def physical_icr(
    mesh_or_path,
    *,
    alpha: float = 0.5,
    seed: int = 0,
    coverage: str = "face",
    n_fingers: int = 7,
    config: SimConfig = DEFAULT_CONFIG,
    progress=None,
) -> icr.Pipeline:
    """Algorithms 1-3 with contacts only where a fingertip of ``config.finger_radius`` touches
    the surface without meeting it elsewhere (coal), so that sampled grasps can be placed.

    Returns
    -------
    icr.Pipeline
        Its ``surface`` is the full mesh's; the result records the filter in
        ``contact_filter``.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kept in surface.warnings and the result
        surface = icr.load_surface(mesh_or_path)
    config = resolve_config(config, surface)
    proximity = ObjectProximity(surface.mesh)
    reach = reachable_faces(
        proximity, surface, config.finger_radius, coverage=coverage, progress=progress
    )
    if reach.sum() < n_fingers:
        raise icr.NoForceClosureError(
            f"only {int(reach.sum())} faces can be reached by a fingertip of radius "
            f"{config.finger_radius:.3g} m; use a smaller finger_radius"
        )
    restricted = surface.restricted(reach)
    pipeline = icr.run_pipeline(
        restricted,
        n_fingers=n_fingers,
        alpha=alpha,
        seed=seed,
        coverage=coverage,
        contact_filter={
            "reason": "faces a fingertip sphere can touch without meeting the object elsewhere",
            "finger_radius": config.finger_radius,
            "tested_at": "centroid and near corners and edge midpoints"
            if coverage == "face"
            else "centroid",
            "allowed_faces": int(reach.sum()),
            "faces": np.flatnonzero(reach).tolist(),
        },
    )
    return icr.Pipeline(
        surface, pipeline.search, pipeline.optimization, pipeline.regions, pipeline.result
    )
