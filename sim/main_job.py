"""The main job on one object, as ``icr run`` and each object of ``icr batch`` run it.

Regions of fingertip centres for spherical fingertips (face coverage, by default widened for
positioning tolerance), their pictures, then validation in MuJoCo and its pictures, all written
into one folder: ``result.json`` (with ``result.surface.obj`` and, when the object was refined,
``result.object.obj``), ``regions.png``, ``convergence.png``, ``quality.png``,
``validation.json``, ``displacements.png`` and ``displacements_grasp.png``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import icr
from icr.errors import check_range
from icr.pipeline import DEFAULT_STARTS, Pipeline, analyse, default_finger_radius
from icr.plots import plot_convergence, plot_region_quality, plot_regions
from icr.progress import report as report_stage

from .config import SimConfig
from .plots import plot_displacements, plot_held_grasp
from .scene import build_scene
from .validate import ValidationReport, validate

FILES = (
    "result.json",
    "result.surface.obj",
    "regions.png",
    "convergence.png",
    "quality.png",
    "validation.json",
    "displacements.png",
    "displacements_grasp.png",
)
"""What the main job writes (``result.object.obj`` too when the object was refined)."""


@dataclass(frozen=True)
class JobSettings:
    """Everything the main job's outcome depends on besides the mesh.

    Attributes
    ----------
    finger_radius : float or None, m
        Fingertip radius; None: :func:`icr.pipeline.default_finger_radius`.
    fingers, alpha, seed, objective, starts, effort, restarts
        As :func:`icr.pipeline.analyse` (``n_fingers``, ``n_starts``, ``effort``,
        ``restarts``).
    units, body : str or None
        The file's units and which body to keep (:func:`icr.load_surface`).
    samples, controls : int
        ICR grasps and negative controls tested in physics.
    workers, threads : int
        Processes testing grasps, rollout threads in each (they change the speed only).
    pool : {"process", "ray"}
        Test the grasps in ``workers`` processes or as tasks on the running Ray (a batch).
    config : SimConfig
        The physics settings (its ``finger_radius`` left None: the regions' is tested).
    """

    finger_radius: float | None = None
    fingers: int = 7
    alpha: float = 0.5
    seed: int = 0
    objective: str = "tolerance"
    starts: int = DEFAULT_STARTS
    effort: str = "full"
    restarts: int = 1
    units: str | None = None
    body: str | None = None
    samples: int = 200
    controls: int = 200
    workers: int = 2
    threads: int = 1
    pool: str = "process"
    config: SimConfig = field(default_factory=SimConfig)

    def __post_init__(self):
        if self.finger_radius is not None:
            check_range("finger_radius", self.finger_radius, low=0.0, low_open=True)
        check_range("alpha", self.alpha, low=0.0, high=1.0, low_open=True)
        check_range("samples", self.samples, low=0)
        check_range("controls", self.controls, low=0)
        check_range("workers", self.workers, low=1, high=64)
        check_range("threads", self.threads, low=1, high=64)

    def to_dict(self) -> dict:
        return asdict(self)

    def outcome_dict(self) -> dict:
        """The settings the results depend on (not the speed settings: ``workers``,
        ``threads``, ``pool``)."""
        d = self.to_dict()
        del d["workers"], d["threads"], d["pool"]
        if d["restarts"] == 1:  # the outcome of every batch made before restarts existed
            del d["restarts"]
        return d


@dataclass
class JobOutcome:
    """What the main job made: the analysis, the validation and the folder they are in."""

    pipeline: Pipeline
    report: ValidationReport
    folder: Path
    seconds: float


def load_object(mesh, settings: JobSettings) -> icr.ContactSurface:
    """The object's contact surface in metres (load warnings kept in ``surface.warnings``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return icr.load_surface(mesh, units=settings.units, body=settings.body)


def run_main_job(
    mesh,
    folder,
    settings: JobSettings = JobSettings(),
    *,
    on_analysed=None,
    progress=None,
    histogram_progress=None,
    stage=None,
) -> JobOutcome:
    """Analyse one object, validate it in MuJoCo and write every file into ``folder``.

    Parameters
    ----------
    mesh : str, Path or icr.ContactSurface
        The object (a surface as :func:`load_object` gives, to skip loading).
    folder : str or Path
        Created if needed; the files of :data:`FILES` are written into it.
    settings : JobSettings
    on_analysed : callable, optional
        Called with the pipeline and the seconds since the start once the regions are
        written, before the physics (the command line prints its summary there).
    progress : callable, optional
        Called with 1 after each grasp tested in physics.
    histogram_progress : callable, optional
        Called with the number of region grasps scored for the quality histogram.
    stage : callable, optional
        Called with the name of each step of the analysis as it starts (:func:`icr.analyse`),
        then of the pictures.

    Raises
    ------
    icr.IcrError
        What loading, analysing or validating refuses (see those functions).
    """
    t0 = time.perf_counter()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    surface = mesh if isinstance(mesh, icr.ContactSurface) else load_object(mesh, settings)
    radius = (
        settings.finger_radius
        if settings.finger_radius is not None
        else default_finger_radius(surface)
    )
    p = analyse(
        surface,
        finger_radius=radius,
        n_fingers=settings.fingers,
        alpha=settings.alpha,
        seed=settings.seed,
        coverage="face",
        objective=settings.objective,
        n_starts=settings.starts,
        effort=settings.effort,
        restarts=settings.restarts,
        stage=stage,
    )
    report_stage(stage, "pictures: regions, convergence, the regions' grasp qualities")
    result_path = p.save(folder / "result.json")
    plot_regions(p.surface, p.result, folder / "regions.png")
    plot_convergence(p.result, folder / "convergence.png")
    plot_region_quality(
        p.surface, p.result, folder / "quality.png", seed=settings.seed, progress=histogram_progress
    )
    if on_analysed is not None:
        on_analysed(p, time.perf_counter() - t0)
    report = validate(
        p.result,
        surface=p.surface,
        config=settings.config,
        n_samples=settings.samples,
        n_controls=settings.controls,
        seed=settings.seed,
        n_threads=settings.threads,
        n_workers=settings.workers,
        pool=settings.pool,
        result_path=result_path.name,  # beside validation.json, wherever the folder moves
        progress=progress,
    )
    report.save(folder / "validation.json")
    plot_displacements(report, folder / "displacements.png")
    plot_held_grasp(p.surface, report, folder / "displacements_grasp.png")
    return JobOutcome(p, report, folder, time.perf_counter() - t0)


def export_scene_xml(report: ValidationReport, surface: icr.ContactSurface, path) -> Path:
    """Write the MuJoCo scene (MJCF, meshes inline) of the first placed ICR grasp."""
    outcome = next((o for o in report.outcomes if o.placed and o.grasp.kind == "icr"), None)
    if outcome is None:
        raise icr.IcrError("no ICR grasp could be placed: nothing to export")
    g = outcome.grasp
    centres = g.centres
    if centres is None:  # point contacts: the sphere touches the face at the point
        centres = g.points - report.config.finger_radius * g.normals
    scene = build_scene(
        surface.physical, g.points, g.normals, centres, g.faces, report.config, visual=True
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(scene.spec.to_xml())
    return path
