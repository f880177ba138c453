"""Benchmark of the surface of fingertip centres: size, build time and per-face normal bounds.

For the box and the knight of ``models/`` and the YCB mug and drill of ``../shared/meshes`` (skipped
when absent), at each finger radius: the grid step used, the faces of the analysed surface, the
build time (median of ``--repeats`` runs), the median and 95th percentile of ``normal_bound`` over
the usable faces, in degrees, and the fraction of faces that are usable.

    python scripts/benchmark_fingertip.py
    python scripts/benchmark_fingertip.py --radii 0.008 --spacing-per-radius 0.25 0.333
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import trimesh

from icr.errors import ParameterError
from icr.fingertip import fingertip_surface

ROOT = Path(__file__).resolve().parents[1]
MESHES = {
    "box": ROOT / "models" / "box.obj",
    "knight": ROOT / "models" / "knight.obj",
    "mug": ROOT.parent / "shared" / "meshes" / "ycb" / "025_mug.obj",
    "drill": ROOT.parent / "shared" / "meshes" / "ycb" / "035_power_drill.obj",
}


def _row(name, mesh, r, spacing, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        s = fingertip_surface(mesh, r, spacing=spacing)
        times.append(time.perf_counter() - start)
    bound = np.degrees(s.normal_bound[s.usable])
    median, p95 = (np.median(bound), np.percentile(bound, 95)) if len(bound) else (np.nan, np.nan)
    return (
        f"{name:8s} {len(mesh.faces):7d} {1000 * r:5.1f} {1000 * s.spacing:8.3f} {s.n_faces:9d} "
        f"{statistics.median(times):8.3f} {median:8.2f} {p95:8.2f} {s.usable.mean():7.3f}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", nargs="+", default=list(MESHES), choices=list(MESHES))
    parser.add_argument("--radii", nargs="+", type=float, default=[0.008, 0.004], help="m")
    parser.add_argument(
        "--spacing-per-radius",
        nargs="+",
        type=float,
        default=None,
        help="grid steps as fractions of the radius (default: the library's default step)",
    )
    parser.add_argument("--repeats", type=int, default=3, help="build time is the median")
    args = parser.parse_args(argv)

    print(
        f"{'mesh':8s} {'faces':>7s} {'r mm':>5s} {'step mm':>8s} {'analysed':>9s} "
        f"{'build s':>8s} {'med deg':>8s} {'p95 deg':>8s} {'usable':>7s}"
    )
    for name in args.meshes:
        path = MESHES[name]
        if not path.is_file():
            print(f"{name:8s} skipped: {path} not found")
            continue
        mesh = trimesh.load(path, force="mesh")
        fingertip_surface(mesh, args.radii[0])  # warm up imports and caches
        for r in args.radii:
            steps = [None] if args.spacing_per_radius is None else args.spacing_per_radius
            for fraction in steps:
                spacing = None if fraction is None else fraction * r
                try:
                    print(_row(name, mesh, r, spacing, args.repeats), flush=True)
                except ParameterError as error:
                    print(f"{name:8s} {len(mesh.faces):7d} {1000 * r:5.1f} skipped: {error}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
