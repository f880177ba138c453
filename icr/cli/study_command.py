"""``icr study``: the alpha sweep and robustness to positioning errors (a physics command:
imports ``sim``)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import check_range
from .common import (
    add_core_options,
    histogram,
    load,
    mesh_arg,
    nonneg_int,
    out_folder,
    positive_float,
)
from .physics_options import add_sim_options, sim_config


def add_parser(sub):
    st = sub.add_parser(
        "study",
        help="alpha sweep and robustness to positioning errors",
        description="Regions at several alphas, and the fraction of grasps "
        "that survive finger-positioning errors, analytically and in MuJoCo.",
    )
    st.add_argument("mesh", nargs="?", help="mesh file (default: the bundled knight)")
    st.add_argument(
        "--alphas",
        type=float,
        nargs="+",
        default=[0.75, 0.5, 0.25, 1e-5],
        help="alphas of the sweep, each in (0, 1] (default 0.75 0.5 0.25 1e-5)",
    )
    st.add_argument("--alpha", type=float, default=0.5, help="alpha of the error study")
    st.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    st.add_argument(
        "--physics",
        type=nonneg_int,
        default=20,
        help="perturbed grasps simulated per error level (default 20)",
    )
    st.add_argument(
        "--sigmas",
        type=positive_float,
        nargs="+",
        help="positioning errors to test, as multiples of the tolerance "
        "(default 0.1 0.3 0.5 1 2 3.5 5)",
    )
    st.add_argument("--out-dir", help="report folder (default: MESHNAME-icr-study)")
    add_core_options(st, objective="tolerance", finger_radius="shared")
    add_sim_options(st)
    st.set_defaults(func=run, samples=200)


def study_markdown(report) -> str:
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


def run(args) -> int:
    from tqdm import tqdm

    from sim.plots import plot_error_curves
    from sim.study import run_study

    from ..plots import plot_convergence, plot_regions

    mesh = mesh_arg(args)
    alphas = tuple(args.alphas)
    for option, values in (("--alphas", alphas), ("--alpha", (args.alpha,))):
        for a in values:
            check_range(option, a, low=0, high=1, low_open=True)
    folder = out_folder(args.out_dir or f"{mesh.stem}-icr-study")
    with tqdm(
        total=len(set(alphas) | {args.alpha}) + 2, desc="study", leave=False, disable=None
    ) as bar:
        report = run_study(
            load(mesh, args),
            alphas=alphas,
            alpha=args.alpha,
            sigma_factors=tuple(args.sigmas) if args.sigmas else None,
            n=args.samples,
            n_physics=args.physics,
            seed=args.seed,
            config=sim_config(args),
            n_workers=args.workers or 2,
            finger_radius=args.finger_radius,
            objective=args.objective,
            n_starts=args.starts,
            effort=args.effort,
            restarts=args.restarts,
            progress=bar.update,
            stage=bar.set_postfix_str,  # the step of the analysis at hand
        )
    (folder / "study.json").write_text(json.dumps(report.to_dict(), indent=1) + "\n")
    for a, p in report.pipelines.items():
        plot_regions(p.surface, p.result, folder / f"regions_alpha_{a:g}.png")
    main = report.pipelines[args.alpha]
    plot_convergence(main.result, folder / "convergence.png")
    histogram(main, folder / "quality.png", 1_000_000, args.seed)
    plot_error_curves(report, folder / "positioning.png")
    md = study_markdown(report)
    (folder / "study.md").write_text(md + "\n")
    print(md)
    print(
        f"wrote       {folder}/study.json, study.md, positioning.png, regions_alpha_*.png, "
        "convergence.png, quality.png"
    )
    return 0
