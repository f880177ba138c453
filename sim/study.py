"""Robustness to finger-positioning errors, analytic and in physics.

From the aim points of the regions (or any grasp's points), every finger is moved by a random
tangential error (an isotropic Gaussian in the tangent plane of its face, standard deviation
``sigma`` per axis) and projected back onto the analysed surface with coal (nearest point and
its face). With fingertips the analysed surface is that of fingertip centres: the moved centre
then touches the object where coal finds its nearest point, and that true contact is what is
judged: force closure, quality at least ``Q_r``, every finger still inside its region, and (for
a sample) held in the MuJoCo harness.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import icr
from icr.errors import RegionError
from icr.grasp import as_rng

from .placement import ObjectProximity
from .sampling import SampledGrasp, fingertip_grasp


def project_to_surface(proximity: ObjectProximity, points) -> tuple[np.ndarray, np.ndarray]:
    """Nearest points of the mesh to ``points`` and the faces they lie on (coal).

    Returns
    -------
    projected : (k, 3) float, m
    faces : (k,) int
    """
    out, faces = [], []
    for p in np.asarray(points, dtype=float):
        _, near, _, tri = proximity.sphere_distance(p, 1e-9)
        out.append(near)
        faces.append(tri)
    return np.array(out), np.array(faces, dtype=np.int64)


def _tangent_basis(n):
    a = np.eye(3)[np.argmin(np.abs(n))]
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _judged(surface, object_proximity, points, faces) -> SampledGrasp:
    """The grasp a robot makes with fingers at ``points`` of the analysed ``faces``."""
    faces = np.asarray(faces, dtype=np.int64)
    if surface.kind == "fingertip":
        return fingertip_grasp(object_proximity, surface, "perturbed", faces, points)
    q = icr.grasp_quality(surface.wrenches_at(points, faces))
    return SampledGrasp("perturbed", faces, np.asarray(points), surface.normals[faces].copy(), q)


def perturbed_grasps(surface, proximity, points, faces, sigma, n, rng):
    """``n`` grasps with each finger of ``points`` moved by a tangential Gaussian error of
    standard deviation ``sigma`` (m, per axis) and projected back onto the surface."""
    gen = as_rng(rng)
    normals = surface.normals[np.asarray(faces)]
    out = []
    for _ in range(n):
        moved = []
        for p, nrm in zip(points, normals, strict=True):
            u, v = _tangent_basis(nrm)
            e = gen.normal(scale=sigma, size=2)
            moved.append(p + e[0] * u + e[1] * v)
        q, qf = project_to_surface(proximity, moved)
        out.append((q, qf))
    return out


@dataclass(frozen=True)
class ErrorPoint:
    """Fractions of perturbed grasps at one error level."""

    sigma: float
    n: int
    force_closure: float
    above_min_quality: float
    inside_regions: float
    held: float | None
    n_held_tested: int
    within_tolerance: int
    within_tolerance_below_min: int

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def error_curve(
    surface,
    proximity,
    grasp_points,
    grasp_faces,
    regions,
    min_quality,
    tolerance,
    sigmas,
    *,
    n=200,
    n_physics=0,
    physics=None,
    rng=None,
    object_proximity=None,
):
    """Fractions of perturbed grasps that stay force closure, keep ``min_quality``, stay inside
    ``regions`` (None: not judged) and, for ``n_physics`` of them, are held by ``physics``
    (a callable taking a list of SampledGrasp and returning their held flags). ``proximity``
    holds the analysed surface's mesh; with fingertips ``object_proximity`` holds the object's.

    Also counts the perturbed grasps whose fingers all stayed within ``tolerance`` of their
    points, and how many of those fell below ``min_quality`` (the guarantee says none).
    """
    gen = as_rng(rng)
    region_sets = [set(r) for r in regions] if regions is not None else None
    curve = []
    for sigma in sigmas:
        grasps = perturbed_grasps(surface, proximity, grasp_points, grasp_faces, sigma, n, gen)
        judged = [_judged(surface, object_proximity, p, f) for p, f in grasps]
        q = np.array([g.quality for g in judged])
        inside = (
            np.array(
                [all(int(f) in s for f, s in zip(fs, region_sets, strict=True)) for _, fs in grasps]
            )
            if region_sets is not None
            else None
        )
        near = (
            np.array(
                [np.linalg.norm(p - grasp_points, axis=1).max() <= tolerance for p, _ in grasps]
            )
            if tolerance
            else np.zeros(n, dtype=bool)
        )
        held, tested = None, 0
        if physics is not None and n_physics:
            flags = physics(judged[:n_physics])
            tested = sum(f is not None for f in flags)
            held = float(np.mean([f for f in flags if f is not None])) if tested else None
        curve.append(
            ErrorPoint(
                sigma=float(sigma),
                n=n,
                force_closure=float(np.mean(q > 0)),
                above_min_quality=float(np.mean(q >= min_quality)),
                inside_regions=float(np.mean(inside)) if inside is not None else float("nan"),
                held=held,
                n_held_tested=tested,
                within_tolerance=int(near.sum()),
                within_tolerance_below_min=int(np.sum(near & (q < min_quality))),
            )
        )
    return curve


@dataclass(frozen=True)
class StudyReport:
    """Outcome of :func:`run_study`: the alpha sweep and the positioning-error curves."""

    mesh: str
    alpha_sweep: list
    curves: dict
    settings: dict
    versions: dict
    pipelines: dict

    def to_dict(self) -> dict:
        return {
            "schema": "icr-study/1",
            "mesh": self.mesh,
            "settings": self.settings,
            "alpha_sweep": self.alpha_sweep,
            "positioning": {k: [p.to_dict() for p in v] for k, v in self.curves.items()},
            "versions": self.versions,
        }


def run_study(
    mesh_or_path,
    *,
    alphas=(0.75, 0.5, 0.25, 1e-5),
    alpha=0.5,
    sigma_factors=None,
    n=200,
    n_physics=20,
    seed=0,
    config=None,
    n_workers=2,
    finger_radius=None,
    objective="tolerance",
    n_starts=None,
    effort="full",
    restarts=1,
    progress=None,
    stage=None,
):
    """The alpha sweep and the positioning-error curves of one object.

    Regions are computed for spherical fingertips (``finger_radius``, default
    :func:`icr.pipeline.default_finger_radius`; 0 for point contacts) with face coverage and
    ``objective`` (with ``n_starts`` further starts, default the pipeline's, ``effort`` and
    ``restarts``: :func:`icr.compute_icr`). For each alpha: ``Q_r``, region sizes and areas,
    number of guaranteed grasps and tolerance. At ``alpha``, the aim points of the regions and
    the first force-closure grasp are perturbed with errors of standard deviation
    ``sigma_factors`` times the tolerance (default 0.1 to 5), ``n`` grasps per level,
    ``n_physics`` of them simulated. ``progress``: called with 1 after each alpha's analysis
    and each error study; ``stage``: with the name of each analysis step as it starts
    (:func:`icr.analyse`).
    """
    import mujoco

    from icr.pipeline import DEFAULT_STARTS, analyse, default_finger_radius
    from icr.progress import report, within

    from .config import DEFAULT_CONFIG
    from .scene import resolve_config
    from .trials import direction_set
    from .validate import _versions, simulate_grasps

    config = config or DEFAULT_CONFIG
    factors = sigma_factors or (0.1, 0.3, 0.5, 1.0, 2.0, 3.5, 5.0)
    if isinstance(mesh_or_path, icr.ContactSurface):
        base = mesh_or_path
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # kept in the surface and its results
            base = icr.load_surface(mesh_or_path)
    radius = default_finger_radius(base) if finger_radius is None else float(finger_radius)
    starts = DEFAULT_STARTS if n_starts is None else int(n_starts)
    sweep, pipelines = [], {}
    for a in sorted(set(alphas) | {alpha}, reverse=True):
        p = analyse(
            base,
            finger_radius=radius,
            coverage="face",
            alpha=a,
            seed=seed,
            objective=objective,
            effort=effort,
            n_starts=starts,
            restarts=restarts,
            stage=within(stage, f"alpha {a:g}"),
        )
        pipelines[a] = p
        r = p.result
        area = p.surface.mesh.area_faces
        sweep.append(
            {
                "alpha": a,
                "min_quality": r.min_quality,
                "quality": r.quality,
                "region_sizes": list(r.region_sizes),
                "region_areas_m2": [float(area[list(reg)].sum()) for reg in r.regions],
                "n_grasps": r.n_grasps,
                "tolerance_m": r.tolerance["min_m"],
            }
        )
        if progress:
            progress(1)
    p = pipelines[alpha]
    r, surface = p.result, p.surface
    solid = surface.physical
    if surface.kind == "fingertip":
        config = replace(config, finger_radius=surface.finger_radius)
    cfg = resolve_config(config, solid, r.min_quality)
    proximity = ObjectProximity(surface.mesh)
    object_proximity = ObjectProximity(solid.mesh)
    tol = r.tolerance["min_m"]
    if tol is None:  # unbounded regions: errors on the object's scale
        tol = float(np.linalg.norm(surface.mesh.extents))
    elif not tol > 0:
        raise RegionError(
            "the regions state no positioning tolerance (fingertips aimed at their aim points "
            "touch each other): try a smaller --finger-radius or the tolerance objective"
        )
    sigmas = [f * tol for f in factors]
    gen = np.random.default_rng(seed)
    directions = direction_set(cfg.n_directions, gen)
    magnitude = cfg.beta * r.min_quality * cfg.grip_force

    def physics(grasps):
        outcomes, _ = simulate_grasps(
            surface,
            grasps,
            cfg,
            directions,
            magnitude,
            proximity=object_proximity,
            n_workers=n_workers,
        )
        return [o.held if o.placed else None for o in outcomes]

    aims = np.asarray(r.aim_points)
    aim_faces = icr.aim_points(surface, r.regions).faces
    first = np.array(r.initial_grasp.faces)
    curves = {}
    for name, points, faces in (
        ("aim_points", aims, aim_faces),
        ("first_force_closure", surface.points[first], first),
    ):
        report(stage, f"positioning errors about the {name.replace('_', ' ')} (physics)")
        curves[name] = error_curve(
            surface,
            proximity,
            points,
            faces,
            r.regions if name == "aim_points" else None,
            r.min_quality,
            tol if name == "aim_points" else 0.0,
            sigmas,
            n=n,
            n_physics=n_physics,
            physics=physics,
            rng=gen,
            object_proximity=object_proximity,
        )
        if progress:
            progress(1)
    settings = {
        "alphas": list(alphas),
        "alpha": alpha,
        "seed": seed,
        "n": n,
        "n_physics": n_physics,
        "finger_radius_m": radius,
        "objective": objective,
        "n_starts": starts,
        "effort": effort,
        "restarts": restarts,
        "sigma_factors": list(factors),
        "sigmas_m": sigmas,
        "tolerance_m": tol,
        "config": cfg.to_dict(),
        "mujoco": mujoco.__version__,
    }
    name = base.path or (mesh_or_path if isinstance(mesh_or_path, str | Path) else "(a mesh)")
    return StudyReport(str(name), sweep, curves, settings, _versions(), pipelines)
