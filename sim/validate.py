"""Validation of an ICR result in physics: sample, place, simulate, judge, report.

The report (``"schema": "icr-validation/1"``) holds the result it used, the full config, the
direction set (each grasp is also tried along its own weakest direction: the trial whose index
is the length of the set) and, per grasp, its kind, faces, points, normals, analytic quality,
placement, verdict and every trial, with a summary of the counts.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

import icr
from icr.grasp import as_rng

from .config import DEFAULT_CONFIG, SimConfig
from .placement import ObjectProximity, reachable_faces
from .sampling import SampledGrasp, sample_controls, sample_region_grasps
from .scene import build_scene, resolve_config
from .trials import (
    TrialResult,
    direction_set,
    initial_contact_normals,
    recorded_mujoco_warnings,
    run_trials,
    weakest_direction,
)

SCHEMA = "icr-validation/1"


@dataclass(frozen=True)
class GraspOutcome:
    """One tested grasp: what it was, whether it could be placed, and its trials."""

    grasp: SampledGrasp
    placement: str
    preload: tuple[float, ...] = ()
    balance_residual: float | None = None
    trials: tuple[TrialResult, ...] = ()
    weakest_direction: tuple[float, ...] = ()
    normal_excess_deg: float | None = None

    @property
    def placed(self) -> bool:
        return self.placement == "ok"

    @property
    def held(self) -> bool:
        """Held in every direction (False when not placed)."""
        return self.placed and all(t.held for t in self.trials)

    @property
    def unstable(self) -> bool:
        """MuJoCo went unstable in one of its trials (so it is not held)."""
        return any(t.unstable for t in self.trials)

    def to_dict(self) -> dict:
        g = self.grasp
        return {
            "kind": g.kind,
            "faces": g.faces.tolist(),
            "points": g.points.tolist(),
            "normals": g.normals.tolist(),
            "quality": g.quality,
            "placement": self.placement,
            "preload_N": list(self.preload),
            "balance_residual": self.balance_residual,
            "weakest_direction": list(self.weakest_direction),
            "normal_excess_deg": self.normal_excess_deg,
            **(
                {"centres": g.centres.tolist(), "tip_faces": g.tip_faces.tolist()}
                if g.centres is not None
                else {}
            ),
            "held": self.held if self.placed else None,
            "unstable": self.unstable,
            "trials": [asdict(t) for t in self.trials],
        }


@dataclass(frozen=True)
class ValidationReport:
    """Outcome of :func:`validate`."""

    result: icr.IcrResult
    result_path: str | None
    config: SimConfig
    directions: np.ndarray
    magnitude: float
    outcomes: tuple[GraspOutcome, ...]
    max_contact_dim: int
    seconds: float
    seed: int
    versions: dict = field(default_factory=dict)

    def counts(self, kind: str) -> dict:
        rows = [o for o in self.outcomes if o.grasp.kind == kind]
        placed = [o for o in rows if o.placed]
        return {
            "sampled": len(rows),
            "placed": len(placed),
            "not_placed": len(rows) - len(placed),
            "held_all_directions": sum(o.held for o in placed),
            "escaped": sum(not o.held and not o.unstable for o in placed),
            "unstable": sum(o.unstable for o in placed),
            "trials": sum(len(o.trials) for o in placed),
            "trials_held": sum(t.held for o in placed for t in o.trials),
            "trials_unstable": sum(t.unstable for o in placed for t in o.trials),
        }

    @property
    def n_trials(self) -> int:
        return sum(len(o.trials) for o in self.outcomes)

    @property
    def max_normal_excess_deg(self) -> float | None:
        """Largest angle (degrees) by which a MuJoCo contact normal of a placed ICR grasp, at the
        start of its trials, lay outside the cone of the normals of the object faces the
        analysis had its fingertip face touch (0: inside; None: not measured)."""
        vals = [
            o.normal_excess_deg
            for o in self.outcomes
            if o.placed and o.grasp.kind == "icr" and o.normal_excess_deg is not None
        ]
        return max(vals) if vals else None

    def summary(self) -> dict:
        return {
            "icr": self.counts("icr"),
            "control": self.counts("control"),
            "max_contact_dim": self.max_contact_dim,
            "max_normal_excess_deg": self.max_normal_excess_deg,
            "trials": self.n_trials,
            "unstable_trials": sum(t.unstable for o in self.outcomes for t in o.trials),
            "wall_time_s": self.seconds,
            "trials_per_second": self.n_trials / self.seconds if self.seconds > 0 else 0.0,
        }

    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA,
            "result_path": self.result_path,
            "result": self.result.to_dict(),
            "config": self.config.to_dict(),
            "seed": self.seed,
            "perturbation_magnitude": self.magnitude,
            "directions": self.directions.tolist(),
            "grasps": [o.to_dict() for o in self.outcomes],
            "summary": self.summary(),
            "versions": self.versions,
        }

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return path


def surface_for_result(result: icr.IcrResult, mesh=None, result_path=None) -> icr.ContactSurface:
    """The surface a result's regions index, from its files (checked by hash):
    :func:`icr.load_analysed_surface`."""
    return icr.load_analysed_surface(result, result_path, mesh=mesh)


def _versions() -> dict:
    import coal

    return {
        "icr": icr.__version__,
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "coal": getattr(coal, "__version__", "unknown"),
    }


def simulate_grasps(
    surface,
    grasps,
    config,
    directions,
    magnitude,
    *,
    proximity=None,
    n_threads=1,
    n_workers=1,
    pool="process",
    progress=None,
):
    """Place and simulate given grasps with the direction set (plus each one's weakest).

    With ``pool="ray"`` the grasps are tested as Ray tasks of :data:`RAY_CHUNK` grasps on the
    running Ray (from inside a batch's object task, which waits without holding its CPU), else
    in ``n_workers`` processes (1: in this one). Every grasp's outcome is the same either way.

    Parameters
    ----------
    surface : icr.ContactSurface
    grasps : list of SampledGrasp
    config : SimConfig
        Resolved (:func:`sim.resolve_config`).
    directions : (d, 6) float
    magnitude : float
        Perturbation size in the scaled wrench norm.

    Returns
    -------
    outcomes : list of GraspOutcome
        In the order of ``grasps``.
    max_dim : int
        Largest contact ``dim`` seen.
    """
    job = (surface, config, directions, magnitude, n_threads)
    if pool == "ray":
        results = _test_on_ray(grasps, job, progress)
    elif n_workers == 1:
        proximity = proximity or ObjectProximity(surface.physical.mesh)
        results = _test_grasps(grasps, proximity, job, progress)
    else:
        results = _test_in_pool(grasps, job, n_workers, progress)
    return [o for o, _ in results], max((dim for _, dim in results), default=0)


RAY_CHUNK = 10
"""Grasps per Ray task when validation runs on Ray (about 330 trials, a few seconds)."""


def _ray_chunk(job, grasps):
    return _test_grasps(grasps, ObjectProximity(job[0].physical.mesh), job)  # a BVH per task


def _test_on_ray(grasps, job, progress):
    import ray

    if not ray.is_initialized():
        raise icr.ParameterError("pool='ray' needs a running Ray (ray.init()); or use processes")
    parts = [grasps[i : i + RAY_CHUNK] for i in range(0, len(grasps), RAY_CHUNK)]
    task = ray.remote(num_cpus=1, max_retries=2)(_ray_chunk)
    job_ref = ray.put(job)
    index = {task.remote(job_ref, part): k for k, part in enumerate(parts)}
    out = [None] * len(parts)
    pending = list(index)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            out[index[ref]] = ray.get(ref)
            if progress:
                progress(len(parts[index[ref]]))
    return [x for part in out for x in part]


def _reachable(result, surface, proximity, config):
    """Faces a fingertip can reach: from the result when it was filtered for the same finger
    radius with face tests (``icr run``), else computed with coal (on a refined mesh, for the
    input faces the pieces lie in: the same sampled test, at the input face's points)."""
    cf = result.contact_filter or {}
    if (
        cf.get("faces") is not None
        and cf.get("finger_radius") == config.finger_radius
        and (result.coverage == "face")
    ):
        mask = np.zeros(surface.n_faces, dtype=bool)
        mask[np.asarray(cf["faces"], dtype=np.int64)] = True
        return mask
    if surface.kind == "refined" and surface.source_faces is not None:
        # a refined face lies inside its input face: test the input mesh's faces (on the box's
        # certified surface, 3,422 instead of 56,458) and give each piece its face's answer
        inner = reachable_faces(proximity, surface.root, config.finger_radius, coverage="face")
        return inner[surface.source_faces] & surface.valid
    return reachable_faces(proximity, surface, config.finger_radius, coverage="face")


def _test_grasp(g, proximity, surface, config, directions, magnitude, n_threads):
    """Place, build and simulate one grasp: (GraspOutcome, largest contact dim)."""
    placement = proximity.place(g.points, g.normals, config.finger_radius)
    if not placement.ok:
        return GraspOutcome(g, placement.reason), 0
    scene = build_scene(surface.physical, g.points, g.normals, placement.centres, g.faces, config)
    datas = [mujoco.MjData(scene.model) for _ in range(n_threads)]
    weakest = weakest_direction(
        icr.contact_wrenches(g.points, g.normals, surface.reference_point, surface.torque_length)
    )
    own = np.vstack([directions, weakest])
    trials, dim = run_trials(scene, own, magnitude, surface.torque_length, config, datas)
    excess = None
    if g.tip_faces is not None:  # MuJoCo's contact normals against the cone the analysis used
        seen = initial_contact_normals(scene, len(g.faces))
        cones = surface.contact_normals(g.tip_faces)
        # a surface read from a result's files knows the contacts of region faces only: the
        # fingers of a control elsewhere have no recorded cone to compare with
        angles = [_outside_cone_deg(n, c) for n, c in zip(seen, cones, strict=True) if len(c)]
        excess = float(max(angles)) if angles else None
    outcome = GraspOutcome(
        g,
        "ok",
        tuple(float(f) for f in scene.preload),
        scene.balance_residual,
        tuple(trials),
        tuple(float(x) for x in weakest),
        excess,
    )
    return outcome, dim


def _outside_cone_deg(normal, cone) -> float:
    """Angle (degrees) from ``normal`` to the cone spanned by the unit vectors ``cone``: 0 when
    it lies inside (non-negative least squares finds the nearest point of the cone)."""
    from scipy.optimize import nnls

    if not np.all(np.isfinite(normal)) or len(cone) == 0:  # (scipy's nnls aborts on no column)
        return float("nan")
    mu, _ = nnls(np.asarray(cone, dtype=float).T, np.asarray(normal, dtype=float))
    proj = np.asarray(cone).T @ mu
    if np.linalg.norm(proj) == 0:
        return 180.0
    cos = np.clip(proj @ normal / np.linalg.norm(proj), -1, 1)
    return float(np.degrees(np.arccos(cos)))


_WORKER = {}


def _worker_init(job):
    _WORKER["job"] = job
    # coal's BVH is rebuilt per process
    _WORKER["proximity"] = ObjectProximity(job[0].physical.mesh)


def _worker_run(grasps):
    return _test_grasps(grasps, _WORKER["proximity"], _WORKER["job"])


def _test_grasps(grasps, proximity, job, progress=None):
    """:func:`_test_grasp` for each grasp in turn, MuJoCo's warnings kept from its log file."""
    out = []
    with recorded_mujoco_warnings():
        for g in grasps:
            out.append(_test_grasp(g, proximity, *job))
            if progress:
                progress(1)
    return out


def _test_in_pool(grasps, job, n_workers, progress):
    """Test grasps in worker processes, in small chunks so the progress bar moves; results
    keep the order of ``grasps``. Workers are forked where the platform can (no re-import of
    the caller's main module; nothing runs in threads between rollouts), else spawned."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    chunk = max(1, min(8, len(grasps) // (4 * n_workers) or 1))
    parts = [grasps[i : i + chunk] for i in range(0, len(grasps), chunk)]
    out = [None] * len(parts)
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    with ProcessPoolExecutor(
        n_workers, mp_context=ctx, initializer=_worker_init, initargs=(job,)
    ) as pool:
        futures = {pool.submit(_worker_run, part): k for k, part in enumerate(parts)}
        for fut in as_completed(futures):
            out[futures[fut]] = fut.result()
            if progress:
                progress(len(parts[futures[fut]]))
    return [x for part in out for x in part]


def validate(
    result: icr.IcrResult,
    *,
    surface: icr.ContactSurface | None = None,
    config: SimConfig = DEFAULT_CONFIG,
    n_samples: int = 200,
    n_controls: int = 200,
    seed: int = 0,
    n_threads: int = 1,
    n_workers: int = 2,
    result_path: str | None = None,
    progress=None,
    pool: str = "process",
) -> ValidationReport:
    """Test grasps drawn from an ICR result, and negative controls, in MuJoCo.

    Parameters
    ----------
    result : icr.IcrResult
    surface : icr.ContactSurface, optional
        Default: loaded from the result's mesh file.
    config : SimConfig
    n_samples, n_controls : int
        ICR grasps (one contact per region) and random non-force-closure grasps to test.
    seed : int
        Seeds the samples and the random directions.
    n_threads : int
        Threads of ``mujoco.rollout`` in each worker.
    n_workers : int
        Processes testing grasps in parallel (1: in this process). Placement and scene
        building are Python, so processes scale where rollout threads do not (on the knight,
        2 threads in one process ran 218 trials/s against 180 for one).
    progress : callable, optional
        Called with 1 after each grasp.
    pool : {"process", "ray"}
        Test the grasps in ``n_workers`` processes, or as tasks on the running Ray
        (:func:`simulate_grasps`).

    Returns
    -------
    ValidationReport
    """
    t0 = time.perf_counter()
    icr.errors.check_range("n_samples", n_samples, low=0)
    icr.errors.check_range("n_controls", n_controls, low=0)
    icr.errors.check_range("n_threads", n_threads, low=1, high=64)
    icr.errors.check_range("n_workers", n_workers, low=1, high=64)
    if pool not in ("process", "ray"):
        raise icr.ParameterError(f"pool must be 'process' or 'ray'; got {pool!r}")
    if surface is None:
        surface = surface_for_result(result, result_path=result_path)
    solid = surface.physical
    if surface.kind == "fingertip":  # the regions are for one fingertip size: test that one
        r = surface.finger_radius
        if config.finger_radius is not None and not np.isclose(config.finger_radius, r):
            raise icr.ParameterError(
                f"the result's regions are for fingertips of radius {r:.4g} m; "
                f"finger_radius={config.finger_radius:.4g} cannot test them (leave it unset)"
            )
        config = replace(config, finger_radius=r)
    config = resolve_config(config, solid, result.min_quality)
    rng = as_rng(seed)
    directions = direction_set(config.n_directions, rng)
    magnitude = config.beta * result.min_quality * config.grip_force
    proximity = ObjectProximity(solid.mesh)

    grasps = sample_region_grasps(surface, result, n_samples, rng, proximity)
    if n_controls and surface.kind == "fingertip":  # every centre is reachable
        grasps += sample_controls(
            surface, n_controls, n_fingers=result.n_fingers, rng=rng, proximity=proximity
        )
    elif n_controls:
        reach = _reachable(result, solid, proximity, config)
        grasps += sample_controls(
            solid.restricted(reach), n_controls, n_fingers=result.n_fingers, rng=rng
        )
    outcomes, max_dim = simulate_grasps(
        surface,
        grasps,
        config,
        directions,
        magnitude,
        proximity=proximity,
        n_threads=n_threads,
        n_workers=n_workers,
        pool=pool,
        progress=progress,
    )
    return ValidationReport(
        result=result,
        result_path=result_path,
        config=config,
        directions=directions,
        magnitude=magnitude,
        outcomes=tuple(outcomes),
        max_contact_dim=max_dim,
        seconds=time.perf_counter() - t0,
        seed=seed,
        versions=_versions(),
    )
