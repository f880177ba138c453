"""Benchmark the ICR pipeline: median time of each phase over seeds, on four meshes.

    python scripts/benchmark_icr.py [--seeds 7] [--alpha 0.75] [--coverage centroid]
                                    [--compare-methods]

Meshes: the bundled box (3422 triangles) and knight (4750), the YCB mug scan (16372, from
../shared/meshes/ycb) and the full Staunton knight (62282, ../shared/meshes/knight); missing
shared meshes are skipped with a note. "prepare" is loading the file and building the surface's
caches (wrenches, symmetry check, adjacency), once per mesh; the three phases then run per seed
on the prepared surface, and "pipeline" is their sum. Times are wall-clock medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings
from pathlib import Path

import numpy as np
from tqdm import tqdm

import icr

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "meshes"
MESHES = {
    "box": ROOT / "models" / "box.obj",
    "knight": ROOT / "models" / "knight.obj",
    "ycb mug 16k": SHARED / "ycb" / "025_mug.obj",
    "knight 62k": SHARED / "knight" / "staunton_knight.obj",
}


def prepare(path: Path, coverage: str):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        surface = icr.load_surface(path)
    _ = surface.symmetry, surface.neighbours
    if coverage == "face":
        _ = surface.vertex_wrenches
    return surface, time.perf_counter() - t0


def ms(values) -> str:
    return f"{statistics.median(values) * 1e3:8.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=7)
    parser.add_argument("--alpha", type=float, default=0.75)
    parser.add_argument("--coverage", default="centroid", choices=("centroid", "face"))
    parser.add_argument(
        "--compare-methods",
        action="store_true",
        help="also run Algorithm 2 with both rules and compare the quality",
    )
    args = parser.parse_args()

    print(
        f"cores: {os.cpu_count()}  numpy {np.__version__}  icr {icr.__version__}  "
        f"seeds 0..{args.seeds - 1}  alpha {args.alpha}  coverage {args.coverage}"
    )
    header = (
        f"{'mesh':13s} {'faces':>6s} {'prepare':>8s} {'fc ms':>8s} {'opt ms':>8s} "
        f"{'reg ms':>8s} {'pipe ms':>8s} {'max':>8s} {'it1':>4s} {'it2':>4s} "
        f"{'Q0':>9s} {'Q':>7s}  region sizes (median)"
    )
    rows, comparisons = [], []
    for name, path in MESHES.items():
        if not path.is_file():
            rows.append(f"{name:13s} skipped: {path} not found")
            continue
        surface, t_prep = prepare(path, args.coverage)
        runs = []
        for seed in tqdm(range(args.seeds), desc=name, leave=False):
            try:
                p = icr.run_pipeline(surface, alpha=args.alpha, seed=seed, coverage=args.coverage)
            except icr.RegionError as exc:  # face coverage above max_face_alpha for this seed
                print(f"  {name} seed {seed}: {exc}")
                continue
            runs.append(p.result)
            if args.compare_methods:
                for method in ("first", "steepest"):
                    rng = np.random.default_rng(seed)
                    start = icr.find_force_closure_grasp(surface, rng=rng).grasp
                    opt = icr.optimize_grasp(surface, start, method=method, rng=rng)
                    comparisons.append(
                        (name, method, seed, opt.grasp.quality, opt.iterations, opt.seconds)
                    )
        t = {k: [r.timings_s[k] for r in runs] for k in ("fc_search", "optimization", "regions")}
        total = [sum(r.timings_s.values()) for r in runs]
        sizes = np.median([r.region_sizes for r in runs], axis=0)
        rows.append(
            f"{name:13s} {surface.n_faces:6d} {t_prep * 1e3:8.1f} {ms(t['fc_search'])} "
            f"{ms(t['optimization'])} {ms(t['regions'])} {ms(total)} {max(total) * 1e3:8.1f} "
            f"{statistics.median(r.iterations['fc_search'] for r in runs):4.0f} "
            f"{statistics.median(r.iterations['optimization'] for r in runs):4.0f} "
            f"{statistics.median(r.initial_grasp.quality for r in runs):9.2e} "
            f"{statistics.median(r.quality for r in runs):7.4f}  "
            + " ".join(f"{s:g}" for s in sizes)
        )
    print(header)
    print("\n".join(rows))
    if comparisons:
        print(
            "\nAlgorithm 2 rule: median (min-max) optimal quality, iterations and time over seeds"
        )
        for name in MESHES:
            for method in ("first", "steepest"):
                c = [x for x in comparisons if x[0] == name and x[1] == method]
                if not c:
                    continue
                q = [x[3] for x in c]
                print(
                    f"{name:13s} {method:9s} Q {statistics.median(q):.4f} "
                    f"({min(q):.4f}-{max(q):.4f})  it {statistics.median(x[4] for x in c):.0f}"
                    f"  {statistics.median(x[5] for x in c) * 1e3:.1f} ms"
                )


if __name__ == "__main__":
    main()
