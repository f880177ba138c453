"""Independent contact regions (ICRs) of frictionless grasps on triangle meshes.

Roa & Suarez, "Determination of Independent Contact Regions on Discretized 3D Objects": find a
force-closure grasp (Algorithm 1), improve it to a locally optimal one (Algorithm 2) and grow the
regions (Algorithm 3) in which fingers may be placed independently while the grasp keeps a
guaranteed minimum quality.
"""

from .errors import (
    IcrError,
    MeshError,
    MeshWarning,
    NearSymmetryError,
    NoForceClosureError,
    ParameterError,
    RegionError,
    ResultFileError,
    UnsuitableObjectError,
)
from .grasp import Grasp
from .numerics import Tolerances
from .optimize import OptimizationResult, optimize_grasp
from .pipeline import Pipeline, analyse, compute_icr, prepare_surface, run_pipeline
from .positioning import AimPoints, aim_points
from .quality import face_quality, grasp_quality, hull_facets, is_force_closure
from .regions import Regions, compute_regions
from .result import IcrResult, load_result
from .search import SearchResult, find_force_closure_grasp
from .surface import ContactSurface, load_analysed_surface, load_surface
from .symmetry import SymmetryReport, assess_symmetry
from .widening import WideningResult, widen_regions
from .wrench import contact_wrenches

__version__ = "0.1.0"

__all__ = [
    "AimPoints",
    "ContactSurface",
    "Grasp",
    "IcrError",
    "IcrResult",
    "MeshError",
    "MeshWarning",
    "NearSymmetryError",
    "NoForceClosureError",
    "OptimizationResult",
    "ParameterError",
    "Pipeline",
    "RegionError",
    "Regions",
    "ResultFileError",
    "SearchResult",
    "SymmetryReport",
    "Tolerances",
    "UnsuitableObjectError",
    "WideningResult",
    "__version__",
    "aim_points",
    "analyse",
    "assess_symmetry",
    "compute_icr",
    "compute_regions",
    "contact_wrenches",
    "face_quality",
    "find_force_closure_grasp",
    "grasp_quality",
    "hull_facets",
    "is_force_closure",
    "load_analysed_surface",
    "load_result",
    "load_surface",
    "optimize_grasp",
    "prepare_surface",
    "run_pipeline",
    "widen_regions",
]
