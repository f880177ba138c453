"""``icr regions``: Algorithms 1-3 on a mesh (no physics: this module never imports ``sim``)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import IcrError, check_range
from .common import (
    StageLine,
    add_core_options,
    histogram,
    json_out,
    load,
    mesh_arg,
    mm,
    png,
    positive_int,
    summary,
)

TRADEOFF_ALPHAS = (0.9, 0.75, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)
"""Alphas of ``--tradeoff`` when ``--tradeoff-alphas`` is not given."""


def add_parser(sub):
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
        default=None,
        help="guarantee face centroids (paper) or whole faces (default: face with "
        "--finger-radius or --objective tolerance, else centroid)",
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
    add_core_options(r, objective="quality", finger_radius=None)
    r.add_argument(
        "--tradeoff",
        action="store_true",
        help="also write the trade-off of tolerance against Q_r (table and picture)",
    )
    r.add_argument(
        "--tradeoff-alphas",
        type=float,
        nargs="+",
        default=None,
        help="alphas of the trade-off, each in (0, 1]; implies --tradeoff (default: "
        + " ".join(f"{a:g}" for a in TRADEOFF_ALPHAS)
        + ")",
    )
    r.add_argument("--out", help="result file (default: MESHNAME-icr.json)")
    r.add_argument(
        "--plot", help="write pictures: FILE.png, FILE_convergence.png, FILE_quality.png"
    )
    r.add_argument(
        "--histogram-samples",
        type=positive_int,
        default=1_000_000,
        help="grasps scored for the histogram (all when there are fewer)",
    )
    r.set_defaults(func=run)


def _write_tradeoff(p, out: Path, args):
    from ..plots import plot_tradeoff
    from ..widening import tolerance_tradeoff

    # the tolerance objective's own starts (its result is the row at its alpha), else --starts
    n_starts = None if p.widening is not None else args.starts
    with StageLine() as stage:
        rows = tolerance_tradeoff(
            p,
            alphas=args.tradeoff_alphas,
            n_starts=n_starts,
            seed=args.seed,
            effort=args.effort,
            stage=stage,
        )
    table = [
        "| alpha | Q_r | tolerance, objective quality (mm) | tolerance, objective tolerance (mm) |",
        "|---|---|---|---|",
    ]
    borrowed = False

    def cell(row, objective):  # the tolerance, and whose regions give it
        nonlocal borrowed
        value, source = row[f"{objective}_m"], row[f"{objective}_alpha"]
        if source == row["alpha"]:
            return mm(value)
        borrowed = True
        return f"{mm(value)} (alpha {source:g}'s regions)"

    for row in rows:
        table.append(
            f"| {row['alpha']:g} | {row['min_quality']:.4g} | "
            f"{cell(row, 'quality_tolerance')} | {cell(row, 'tolerance')} |"
        )
    if borrowed:
        table.append(
            "\nregions that guarantee a higher Q_r guarantee every lower one: where a higher "
            "alpha's were wider, the row gives them"
        )
    md = out.with_name(out.stem + "-tradeoff.md")
    md.write_text("\n".join(table) + "\n")
    png_path = out.with_name(out.stem + "-tradeoff.png")
    plot_tradeoff(rows, p.result, png_path)
    print("\n".join(table))
    print(f"wrote       {md}, {png_path}")


def run(args) -> int:
    from ..pipeline import analyse

    args.plot = png(args.plot)
    mesh = mesh_arg(args)
    coverage = args.coverage or (
        "face" if args.finger_radius or args.objective == "tolerance" else "centroid"
    )
    asked = "--tradeoff" if args.tradeoff else "--tradeoff-alphas"
    if args.tradeoff_alphas is not None:
        args.tradeoff = True  # asking for its alphas is asking for the trade-off
    else:
        args.tradeoff_alphas = list(TRADEOFF_ALPHAS)
    if args.tradeoff:
        if coverage != "face":
            raise IcrError(
                f"{asked} needs --coverage face: with centroid coverage only face centroids "
                "are guaranteed, so no positioning tolerance is stated"
            )
        for a in args.tradeoff_alphas:
            check_range("--tradeoff-alphas", a, low=0, high=1, low_open=True)
    out = json_out(args.out or f"{mesh.stem}-icr.json")
    t0 = time.perf_counter()
    surface = load(mesh, args, torque_length=args.torque_length)
    with StageLine() as stage:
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
            effort=args.effort,
            restarts=args.restarts,
            stage=stage,
        )
    wall = time.perf_counter() - t0
    print(summary(p, wall))
    for w in p.result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    p.save(out)
    extra = f" and {out.with_name(out.stem + '.surface.obj')}" if p.surface.kind != "mesh" else ""
    print(f"wrote       {out}{extra}")
    if args.tradeoff:
        _write_tradeoff(p, out, args)
    if args.plot:
        from ..plots import plot_convergence, plot_regions  # matplotlib: 1 s to import

        base = Path(args.plot)
        base.parent.mkdir(parents=True, exist_ok=True)
        stem = base.with_suffix("")
        plot_regions(p.surface, p.result, base)
        plot_convergence(p.result, f"{stem}_convergence.png")
        _, q = histogram(p, Path(f"{stem}_quality.png"), args.histogram_samples, args.seed)
        print(f"wrote       {base}, {stem}_convergence.png, {stem}_quality.png")
        print(
            f"check       lowest quality among {len(q):,} region grasps: {q.min():.4g} "
            f"(Q_r = {p.result.min_quality:.4g})"
        )
    return 0
