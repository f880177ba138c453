"""Benchmark of the surface of fingertip centres: size and build time, with its contact sets.

For the box and the knight of ``models/``, the YCB mug and drill and the 62k-face Staunton
knight of ``../shared/meshes`` (skipped when absent; 4.7k, 16k and 62k faces give the
scaling), at each finger radius: the grid step used, the faces of the analysed surface, the
time to build it (median of ``--repeats`` runs), the time of the whole analysed surface (the
surface and the object faces each face touches, :meth:`icr.ContactSurface.with_fingertips`), the
median number of object faces a face touches and the fraction of faces Algorithm 2 may seed.

    python scripts/benchmark_fingertip.py
    python scripts/benchmark_fingertip.py --radii 0.008 --spacing-per-radius 0.25 0.333
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

import numpy as np
import trimesh

import icr
from icr.errors import ParameterError
from icr.fingertip import fingertip_surface

ROOT = Path(__file__).resolve().parents[1]
MESHES = {
    "box": ROOT / "models" / "box.obj",
    "knight": ROOT / "models" / "knight.obj",
    "mug": ROOT.parent / "shared" / "meshes" / "ycb" / "025_mug.obj",
    "drill": ROOT.parent / "shared" / "meshes" / "ycb" / "035_power_drill.obj",
    "knight62k": ROOT.parent / "shared" / "meshes" / "knight" / "staunton_knight.obj",
}


def _row(name, mesh, r, spacing, repeats):
    times, full = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        surface = icr.load_surface(mesh)
    for _ in range(repeats):
        start = time.perf_counter()
        s = fingertip_surface(mesh, r, spacing=spacing)
        times.append(time.perf_counter() - start)
        start = time.perf_counter()
        a = surface.with_fingertips(r, spacing=spacing)
        full.append(time.perf_counter() - start)
    sizes = (a.touched[a.valid] >= 0).sum(axis=1)
    return (
        f"{name:9s} {len(mesh.faces):7d} {1000 * r:5.1f} {1000 * s.spacing:8.3f} {s.n_faces:9d} "
        f"{statistics.median(times):8.3f} {statistics.median(full):8.3f} "
        f"{np.median(sizes):8.0f} {a.seedable.mean():8.3f}"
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
        f"{'mesh':9s} {'faces':>7s} {'r mm':>5s} {'step mm':>8s} {'analysed':>9s} "
        f"{'build s':>8s} {'total s':>8s} {'touched':>8s} {'seedable':>8s}"
    )
    for name in args.meshes:
        path = MESHES[name]
        if not path.is_file():
            print(f"{name:9s} skipped: {path} not found")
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
                    print(f"{name:9s} {len(mesh.faces):7d} {1000 * r:5.1f} skipped: {error}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
