"""The ``icr`` command line: parse, call the library, print, write files; no algorithm here."""

from __future__ import annotations

import argparse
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


def _summary(p, wall: float) -> str:
    r, s = p.result, p.surface
    t = r.timings_s
    sizes = " ".join(str(n) for n in r.region_sizes)
    lines = [
        f"mesh        {s.path}: {s.n_faces} faces"
        f" ({'watertight' if s.watertight else 'NOT watertight'}),"
        f" torque length {s.torque_length:.4g} m",
        f"phase 1     force-closure search: {r.iterations['fc_search']} iterations, "
        f"{t['fc_search'] * 1e3:.1f} ms, Q = {r.initial_grasp.quality:.4g}",
        f"phase 2     optimisation ({r.method}): {r.iterations['optimization']} iterations, "
        f"{t['optimization'] * 1e3:.1f} ms, Q = {r.grasp.quality:.4g} "
        f"(improvement x{r.improvement_factor:.1f})"
        + (f", face quality {r.grasp.face_quality:.4g}" if r.coverage == "face" else ""),
        f"phase 3     regions ({r.coverage}, alpha = {r.alpha:g}): "
        f"{t['regions'] * 1e3:.1f} ms, Q_r = {r.min_quality:.4g}",
        f"regions     faces per finger: {sizes}",
        f"grasps      {r.n_grasps:,} distinct guaranteed grasps (quality >= Q_r)",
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


def cmd_regions(args) -> int:
    from .pipeline import run_pipeline
    from .plots import plot_convergence, plot_regions

    mesh = Path(args.mesh) if args.mesh else _default_mesh()
    t0 = time.perf_counter()
    surface = _load(mesh, args.torque_length)
    p = run_pipeline(
        surface,
        n_fingers=args.fingers,
        alpha=args.alpha,
        seed=args.seed,
        coverage=args.coverage,
        method=args.method,
    )
    wall = time.perf_counter() - t0
    print(_summary(p, wall))
    for w in p.result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    out = Path(args.out) if args.out else Path(f"{mesh.stem}-icr.json")
    p.result.save(out)
    print(f"wrote       {out}")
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
        description="Algorithms 1-3 on a triangle mesh; writes an icr-result/1 file.",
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
