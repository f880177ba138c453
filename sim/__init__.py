"""The MuJoCo physics harness that validates ICR results (built on :mod:`icr`).

Seven frictionless point fingers (small spheres on slide joints, driven by position actuators)
are placed on the real mesh with coal, hold the object with balanced preloads, and resist one
perturbation wrench per trial; the object is held when it barely moves and every finger keeps
contact. Negative controls (grasps that are not force closure) go through the same harness.
"""

from .config import SimConfig
from .placement import ObjectProximity, Placement, reachable_faces
from .sampling import SampledGrasp, sample_controls, sample_region_grasps
from .scene import Scene, build_scene, object_mass, preload_forces, resolve_config
from .trials import (
    FrictionalContactError,
    TrialResult,
    direction_set,
    recorded_mujoco_warnings,
    run_trials,
)
from .validate import GraspOutcome, ValidationReport, simulate_grasps, surface_for_result, validate

__all__ = [
    "FrictionalContactError",
    "GraspOutcome",
    "ObjectProximity",
    "Placement",
    "SampledGrasp",
    "Scene",
    "SimConfig",
    "TrialResult",
    "ValidationReport",
    "build_scene",
    "direction_set",
    "object_mass",
    "preload_forces",
    "reachable_faces",
    "recorded_mujoco_warnings",
    "resolve_config",
    "run_trials",
    "sample_controls",
    "sample_region_grasps",
    "simulate_grasps",
    "surface_for_result",
    "validate",
]
