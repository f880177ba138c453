"""The ``icr`` command line: parse, call the library, print, write files; no algorithm here."""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

from .errors import IcrError

DEFAULT_MODEL = Path(__file__).resolve().parents[1] / "models" / "knight.obj"


def _default_mesh() -> Path:
    if not DEFAULT_MODEL.is_file():
        raise IcrError(
            f"the bundled default model {DEFAULT_MODEL} is missing (install from a source checkout "
            "with 'pip install -e .'); pass a MESH path instead"
        )
    return DEFAULT_MODEL


def _load(mesh, torque_length):
    from .surface import load_surface

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kept in surface.warnings, printed with the result
        return load_surface(mesh, torque_length=torque_length)


def _tolerance_line(r) -> str:
    if r.tolerance is None:
        return "tolerance   none stated: with centroid coverage only face centroids are guaranteed"
    m = r.tolerance["min_m"]
    if m is None:
        return "tolerance   unbounded: every region covers its whole surface"
    tip = (
        f" with fingertips of radius {r.finger_radius * 1e3:.3g} mm"
        if r.finger_radius > 0
        else " (point contacts)"
    )
    lines = [
        f"tolerance   aim at these points; each finger may miss by up to {m * 1e3:.3g} mm{tip}"
    ]
    radii = r.tolerance["radii_m"]
    for i, (p, rad) in enumerate(zip(r.aim_points or (), radii, strict=False)):
        far = "unbounded" if rad is None else f"{rad * 1e3:.3g} mm"
        xyz = ", ".join(f"{x * 1e3:.1f}" for x in p)
        lines.append(f"  finger {i}  aim ({xyz}) mm, may miss by {far}")
    return "\n".join(lines)


def _surface_line(s) -> str:
    if s.kind == "fingertip":
        return (
            f"surface     fingertip centres for radius {s.finger_radius * 1e3:.3g} mm: "
            f"{s.n_faces} faces ({int(s.valid.sum())} usable)"
        )
    if s.kind == "refined":
        return f"surface     refined for face coverage: {s.n_faces} faces"
    return f"surface     the mesh's own {s.n_faces} faces"


def _summary(p, wall: float) -> str:
    r, s = p.result, p.surface
    t = r.timings_s
    sizes = " ".join(str(n) for n in r.region_sizes)
    lines = [
        f"mesh        {s.path}: {r.mesh['n_faces']} faces"
        f" ({'watertight' if s.watertight else 'NOT watertight'}),"
        f" torque length {s.torque_length:.4g} m",
        _surface_line(s),
        f"phase 1     force-closure search: {r.iterations['fc_search']} iterations, "
        f"{t['fc_search'] * 1e3:.1f} ms, Q = {r.initial_grasp.quality:.4g}",
        f"phase 2     optimisation ({r.method}): {r.iterations['optimization']} iterations, "
        f"{t['optimization'] * 1e3:.1f} ms, Q = {r.grasp.quality:.4g} "
        f"(improvement x{r.improvement_factor:.1f})"
        + (f", face quality {r.grasp.face_quality:.4g}" if r.coverage == "face" else ""),
        f"phase 3     regions ({r.coverage}, alpha = {r.alpha:g}): "
        f"{t['regions'] * 1e3:.1f} ms, Q_r = {r.min_quality:.4g}",
        *(
            [
                f"objective   tolerance: {p.widening.evaluations} grasps scored from "
                f"{len(p.widening.start_tolerances)} starts in "
                f"{t['tolerance_search'] * 1e3:.0f} ms; smallest tolerance "
                f"{_mm(r.history['certified_tolerance_m']['algorithm_2'])} mm about Algorithm 2's "
                f"grasp -> {_mm(r.history['certified_tolerance_m']['chosen'])} mm, same Q_r"
            ]
            if p.widening is not None
            else []
        ),
        f"regions     faces per finger: {sizes}",
        f"grasps      {r.n_grasps:,} distinct guaranteed grasps (quality >= Q_r)",
        _tolerance_line(r),
        f"total       {sum(t.values()) * 1e3:.1f} ms in the three phases, {wall:.2f} s wall",
    ]
    return "\n".join(lines)


def _histogram(p, plot_path: Path, samples: int, seed: int):
    from tqdm import tqdm

    from .plots import plot_quality_histogram
    from .sampling import grasp_qualities, region_grasps

    grasps = region_grasps(p.result.regions, limit=samples, rng=seed)
    with tqdm(
        total=len(grasps), desc="grasp qualities", unit="grasp", leave=False, disable=None
    ) as bar:
        q = grasp_qualities(p.surface, grasps, progress=bar.update)
    sampled = p.result.n_grasps > samples
    return plot_quality_histogram(q, p.result, plot_path, sampled=sampled), q


def _png(path):
    """The picture path of a --plot option: PNG, the suffix added when missing."""
    if path is None:
        return None
    p = Path(path)
    if p.suffix == "":
        return p.with_suffix(".png")
    if p.suffix.lower() != ".png":
        raise IcrError(f"--plot must name a .png file; got {path}")
    return p


def _write_tradeoff(p, out: Path, args):
    from .plots import plot_tradeoff
    from .widening import tolerance_tradeoff

    rows = tolerance_tradeoff(p, alphas=args.tradeoff_alphas, n_starts=args.starts, seed=args.seed)
    table = [
        "| alpha | Q_r | tolerance, objective quality (mm) | tolerance, objective tolerance (mm) |",
        "|---|---|---|---|",
    ]
    for row in rows:
        table.append(
            f"| {row['alpha']:g} | {row['min_quality']:.4g} | "
            f"{_mm(row['quality_tolerance_m'])} | {_mm(row['tolerance_m'])} |"
        )
    md = out.with_name(out.stem + "-tradeoff.md")
    md.write_text("\n".join(table) + "\n")
    png = out.with_name(out.stem + "-tradeoff.png")
    plot_tradeoff(rows, p.result, png)
    print("\n".join(table))
    print(f"wrote       {md}, {png}")


def _mm(x) -> str:
    return "unbounded" if x is None else f"{x * 1e3:.3g}"


def cmd_regions(args) -> int:
    from .pipeline import analyse
    from .plots import plot_convergence, plot_regions

    args.plot = _png(args.plot)
    mesh = Path(args.mesh) if args.mesh else _default_mesh()
    t0 = time.perf_counter()
    surface = _load(mesh, args.torque_length)
    coverage = "face" if args.finger_radius or args.objective == "tolerance" else args.coverage
    p = analyse(
        surface,
        finger_radius=args.finger_radius or 0.0,
        n_fingers=args.fingers,
        alpha=args.alpha,
        seed=args.seed,
        coverage=coverage,
        method=args.method,
        objective=args.objective,
        n_starts=args.starts,
    )
    wall = time.perf_counter() - t0
    print(_summary(p, wall))
    for w in p.result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    out = Path(args.out) if args.out else Path(f"{mesh.stem}-icr.json")
    p.save(out)
    extra = f" and {out.stem}.surface.obj" if p.surface.kind != "mesh" else ""
    print(f"wrote       {out}{extra}")
    if args.tradeoff:
        _write_tradeoff(p, out, args)
    if args.plot:
        base = Path(args.plot)
        base.parent.mkdir(parents=True, exist_ok=True)
        stem = base.with_suffix("")
        plot_regions(p.surface, p.result, base)
        plot_convergence(p.result, f"{stem}_convergence.png")
        _, q = _histogram(p, Path(f"{stem}_quality.png"), args.histogram_samples, args.seed)
        print(f"wrote       {base}, {stem}_convergence.png, {stem}_quality.png")
        print(
            f"check       lowest quality among {len(q):,} region grasps: {q.min():.4g} "
            f"(Q_r = {p.result.min_quality:.4g})"
        )
    return 0


def _sim_config(args):
    from sim import SimConfig

    overrides = {
        k: v
        for k, v in {
            "finger_radius": args.finger_radius,
            "grip_force": args.grip_force,
            "beta": args.beta,
            "hold_time": args.hold_time,
            "n_directions": args.directions,
            "density": args.density,
        }.items()
        if v is not None
    }
    if args.gravity:
        overrides["gravity"] = True
    return SimConfig(**overrides)


def _validation_table(report) -> str:
    s = report.summary()
    lines = [
        f"{'':9s} {'sampled':>8s} {'placed':>7s} {'held all':>9s} {'escaped':>8s} "
        f"{'not placed':>11s}"
    ]
    for kind in ("icr", "control"):
        c = s[kind]
        lines.append(
            f"{kind:9s} {c['sampled']:8d} {c['placed']:7d} "
            f"{c['held_all_directions']:9d} {c['escaped']:8d} {c['not_placed']:11d}"
        )
    lines.append(
        f"trials    {s['trials']} in {s['wall_time_s']:.1f} s "
        f"({s['trials_per_second']:.0f} per second), largest contact dim "
        f"{s['max_contact_dim']}"
    )
    return "\n".join(lines)


def _run_validation(result, surface, args, result_path=None):
    from tqdm import tqdm

    from sim import validate

    config = _sim_config(args)
    total = args.samples + args.controls
    with tqdm(total=total, desc="grasps", unit="grasp", leave=False, disable=None) as bar:
        return validate(
            result,
            surface=surface,
            config=config,
            n_samples=args.samples,
            n_controls=args.controls,
            seed=args.seed,
            n_threads=args.threads,
            n_workers=args.workers,
            result_path=result_path,
            progress=bar.update,
        )


def _export_xml(report, surface, path):
    from sim import build_scene

    outcome = next((o for o in report.outcomes if o.placed and o.grasp.kind == "icr"), None)
    if outcome is None:
        raise IcrError("no ICR grasp could be placed: nothing to export")
    g = outcome.grasp
    centres = g.points - report.config.finger_radius * g.normals
    scene = build_scene(surface, g.points, g.normals, centres, g.faces, report.config, visual=True)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(scene.spec.to_xml())
    return path


def _write_validation(report, surface, out: Path, plot: Path | None, export_xml):
    from sim.plots import plot_displacements, plot_held_grasp

    report.save(out)
    print(f"wrote       {out}")
    if plot:
        stem = plot.with_suffix("")
        plot.parent.mkdir(parents=True, exist_ok=True)
        plot_displacements(report, plot)
        plot_held_grasp(surface, report, f"{stem}_grasp.png")
        print(f"wrote       {plot}, {stem}_grasp.png")
    if export_xml:
        print(f"wrote       {_export_xml(report, surface, export_xml)} (MJCF, meshes inline)")


def cmd_validate(args) -> int:
    from sim import surface_for_result

    from .result import load_result

    args.plot = _png(args.plot)
    result = load_result(args.result)
    surface = surface_for_result(result, result_path=args.result)
    report = _run_validation(result, surface, args, result_path=str(args.result))
    print(_validation_table(report))
    out = Path(args.out) if args.out else Path(args.result).with_suffix(".validation.json")
    _write_validation(report, surface, out, args.plot, args.export_xml)
    return 0


def cmd_run(args) -> int:
    from .pipeline import analyse, default_finger_radius
    from .plots import plot_convergence, plot_regions

    mesh = Path(args.mesh) if args.mesh else _default_mesh()
    folder = Path(args.out_dir) if args.out_dir else Path(f"{mesh.stem}-icr-run")
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    surface = _load(mesh, None)
    radius = (
        args.finger_radius if args.finger_radius is not None else default_finger_radius(surface)
    )
    p = analyse(
        surface,
        finger_radius=radius,
        n_fingers=args.fingers,
        alpha=args.alpha,
        seed=args.seed,
        coverage="face",
        objective=args.objective,
        n_starts=args.starts,
    )
    print(_summary(p, time.perf_counter() - t0))
    for w in p.result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    p.save(folder / "result.json")
    plot_regions(p.surface, p.result, folder / "regions.png")
    plot_convergence(p.result, folder / "convergence.png")
    _histogram(p, folder / "quality.png", 1_000_000, args.seed)
    print(
        f"wrote       {folder}/result.json, result.surface.obj, regions.png, convergence.png, "
        "quality.png"
    )
    report = _run_validation(p.result, p.surface, args, result_path=str(folder / "result.json"))
    print(_validation_table(report))
    _write_validation(
        report, p.surface, folder / "validation.json", folder / "displacements.png", args.export_xml
    )
    return 0


def _study_markdown(report) -> str:
    lines = [
        f"# ICR study of `{Path(report.mesh).name}`",
        "",
        f"Seed {report.settings['seed']}; versions {report.versions}.",
        "",
        f"## Alpha sweep (face coverage, fingertips of radius "
        f"{report.settings['finger_radius_m'] * 1e3:.3g} mm, objective "
        f"{report.settings['objective']})",
        "",
        "| alpha | Q_r | region sizes | region areas (mm^2) | guaranteed grasps | tolerance (mm) |",
        "|---|---|---|---|---|---|",
    ]
    for a in report.alpha_sweep:
        tol = "unbounded" if a["tolerance_m"] is None else f"{a['tolerance_m'] * 1e3:.3g}"
        areas = " ".join(f"{x * 1e6:.3g}" for x in a["region_areas_m2"])
        lines.append(
            f"| {a['alpha']:g} | {a['min_quality']:.4g} | "
            f"{' '.join(map(str, a['region_sizes']))} | {areas} | {a['n_grasps']:,} | "
            f"{tol} |"
        )
    lines += [
        "",
        f"## Positioning errors (alpha {report.settings['alpha']:g}, "
        f"{report.settings['n']} perturbed grasps per level, "
        f"{report.settings['n_physics']} simulated)",
        "",
    ]
    for name, curve in report.curves.items():
        lines += [
            f"### {name.replace('_', ' ')}",
            "",
            "| sigma (mm) | force closure | quality >= Q_r | inside regions | held | "
            "within tolerance (of them below Q_r) |",
            "|---|---|---|---|---|---|",
        ]
        for p in curve:
            held = "-" if p.held is None else f"{p.held:.2f} ({p.n_held_tested})"
            inside = "-" if p.inside_regions != p.inside_regions else f"{p.inside_regions:.2f}"
            lines.append(
                f"| {p.sigma * 1e3:.3g} | {p.force_closure:.2f} | "
                f"{p.above_min_quality:.2f} | {inside} | {held} | "
                f"{p.within_tolerance} ({p.within_tolerance_below_min}) |"
            )
        lines.append("")
    return "\n".join(lines)


def cmd_study(args) -> int:
    from tqdm import tqdm

    from sim.plots import plot_error_curves
    from sim.study import run_study

    from .plots import plot_convergence, plot_regions

    mesh = Path(args.mesh) if args.mesh else _default_mesh()
    folder = Path(args.out_dir) if args.out_dir else Path(f"{mesh.stem}-icr-study")
    folder.mkdir(parents=True, exist_ok=True)
    alphas = tuple(args.alphas)
    with tqdm(
        total=len(set(alphas) | {args.alpha}) + 2, desc="study", leave=False, disable=None
    ) as bar:
        report = run_study(
            mesh,
            alphas=alphas,
            alpha=args.alpha,
            n=args.samples,
            n_physics=args.physics,
            seed=args.seed,
            config=_sim_config(args),
            n_workers=args.workers,
            finger_radius=args.finger_radius,
            objective=args.objective,
            progress=bar.update,
        )
    (folder / "study.json").write_text(json.dumps(report.to_dict(), indent=1) + "\n")
    for a, p in report.pipelines.items():
        plot_regions(p.surface, p.result, folder / f"regions_alpha_{a:g}.png")
    main = report.pipelines[args.alpha]
    plot_convergence(main.result, folder / "convergence.png")
    _histogram(main, folder / "quality.png", 1_000_000, args.seed)
    plot_error_curves(report, folder / "positioning.png")
    md = _study_markdown(report)
    (folder / "study.md").write_text(md + "\n")
    print(md)
    print(
        f"wrote       {folder}/study.json, study.md, positioning.png, regions_alpha_*.png, "
        "convergence.png, quality.png"
    )
    return 0


def _add_core_options(p, *, objective: str, finger_radius):
    p.add_argument(
        "--objective",
        choices=("quality", "tolerance"),
        default=objective,
        help="grow regions around Algorithm 2's optimum (quality, the paper) or find the "
        f"grasp with the largest positioning tolerance at the same Q_r (default {objective})",
    )
    p.add_argument(
        "--starts",
        type=_nonneg_int,
        default=2,
        help="further random starts of the tolerance objective (default 2)",
    )
    if finger_radius is None:
        p.add_argument(
            "--finger-radius",
            type=float,
            default=None,
            help="spherical fingertip radius in metres: regions of fingertip centres "
            "(default: point contacts)",
        )


def _add_sim_options(p):
    p.add_argument("--samples", type=_nonneg_int, default=200, help="ICR grasps to test")
    p.add_argument(
        "--controls", type=_nonneg_int, default=200, help="random non-force-closure grasps to test"
    )
    p.add_argument(
        "--directions",
        type=int,
        default=None,
        help="perturbation directions per grasp (default 32)",
    )
    p.add_argument(
        "--workers",
        type=_positive_int,
        default=2,
        help="processes testing grasps in parallel (default 2)",
    )
    p.add_argument(
        "--threads", type=_positive_int, default=1, help="rollout threads per worker (default 1)"
    )
    p.add_argument(
        "--finger-radius",
        type=float,
        default=None,
        help="fingertip radius in metres (run: 8 mm or 6%% of the diagonal if smaller; "
        "validate: the result's, or 2%% of the torque length for point-contact results)",
    )
    p.add_argument("--grip-force", type=float, default=None, help="total preload in newtons")
    p.add_argument(
        "--beta",
        type=float,
        default=None,
        help="perturbation as a fraction of Q_r times the grip force (default 0.5)",
    )
    p.add_argument("--hold-time", type=float, default=None, help="seconds per trial")
    p.add_argument("--density", type=float, default=None, help="object density, kg/m^3")
    p.add_argument("--gravity", action="store_true", help="turn gravity on")
    p.add_argument("--export-xml", help="write the scene of one ICR grasp as MJCF")


def _nonneg_int(text):
    v = int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text}")
    return v


def _positive_int(text):
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="icr", description="Independent contact regions for frictionless grasps."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "regions",
        help="find a grasp, optimise it and grow its regions",
        description="Algorithms 1-3 on a triangle mesh; writes an icr-result/2 file.",
    )
    r.add_argument("mesh", nargs="?", help="mesh file (default: the bundled knight)")
    r.add_argument("--alpha", type=float, default=0.75, help="guaranteed fraction of Q, in (0, 1]")
    r.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    r.add_argument("--fingers", type=int, default=7, help="number of fingers, >= 7 (default 7)")
    r.add_argument(
        "--coverage",
        choices=("centroid", "face"),
        default="centroid",
        help="guarantee face centroids (paper) or whole faces",
    )
    r.add_argument(
        "--method",
        choices=("first", "steepest"),
        default="first",
        help="improvement rule of Algorithm 2 (default: first)",
    )
    r.add_argument(
        "--torque-length",
        type=float,
        default=None,
        help="torque scale in metres (default: largest vertex distance)",
    )
    _add_core_options(r, objective="quality", finger_radius=None)
    r.add_argument(
        "--tradeoff",
        action="store_true",
        help="also write the trade-off of tolerance against Q_r (table and picture)",
    )
    r.add_argument(
        "--tradeoff-alphas",
        type=float,
        nargs="+",
        default=[0.9, 0.75, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1],
        help="alphas of the trade-off",
    )
    r.add_argument("--out", help="result file (default: MESHNAME-icr.json)")
    r.add_argument(
        "--plot", help="write pictures: FILE.png, FILE_convergence.png, FILE_quality.png"
    )
    r.add_argument(
        "--histogram-samples",
        type=_positive_int,
        default=1_000_000,
        help="grasps scored for the histogram (all when there are fewer)",
    )
    r.set_defaults(func=cmd_regions)

    v = sub.add_parser(
        "validate",
        help="test grasps from a result in MuJoCo",
        description="Sample grasps from the regions and negative controls, hold "
        "the object with frictionless fingers in MuJoCo, perturb, judge.",
    )
    v.add_argument("result", help="an icr-result/2 file")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--out", help="report file (default: RESULT.validation.json)")
    v.add_argument("--plot", help="write FILE.png (displacements) and FILE_grasp.png")
    _add_sim_options(v)
    v.set_defaults(func=cmd_validate)

    run = sub.add_parser(
        "run",
        help="the main job: regions for real fingertips, then physics",
        description="Regions of fingertip centres for spherical fingertips (default "
        "radius 8 mm, or 6%% of the object's diagonal if smaller), widened for positioning "
        "tolerance, then validation in MuJoCo; writes a report folder.",
    )
    run.add_argument("mesh", nargs="?", help="mesh file (default: the bundled knight)")
    run.add_argument("--alpha", type=float, default=0.5)
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--fingers", type=int, default=7)
    run.add_argument("--out-dir", help="report folder (default: MESHNAME-icr-run)")
    _add_core_options(run, objective="tolerance", finger_radius="shared")
    _add_sim_options(run)
    run.set_defaults(func=cmd_run)

    st = sub.add_parser(
        "study",
        help="alpha sweep and robustness to positioning errors",
        description="Regions at several alphas, and the fraction of grasps "
        "that survive finger-positioning errors, analytically and in MuJoCo.",
    )
    st.add_argument("mesh", nargs="?", help="mesh file (default: the bundled knight)")
    st.add_argument("--alphas", type=float, nargs="+", default=[0.75, 0.5, 0.25, 1e-5])
    st.add_argument("--alpha", type=float, default=0.5, help="alpha of the error study")
    st.add_argument("--seed", type=int, default=0)
    st.add_argument(
        "--physics",
        type=_nonneg_int,
        default=20,
        help="perturbed grasps simulated per error level (default 20)",
    )
    st.add_argument("--out-dir", help="report folder (default: MESHNAME-icr-study)")
    _add_core_options(st, objective="tolerance", finger_radius="shared")
    _add_sim_options(st)
    st.set_defaults(func=cmd_study, samples=200)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except IcrError as exc:
        print(f"icr: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(
            f"icr: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr
        )
        return 2
    except KeyboardInterrupt:
        print("icr: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
